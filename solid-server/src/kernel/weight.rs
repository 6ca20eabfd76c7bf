//! Influence function ω and partial volume β of the kernels, as concrete types the
//! block loops are generic over ([`with_weight`] picks them from a [`WeightFn`]).

use crate::config::Influence;

/// ω(r0)·r0·β(r0) settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WeightFn {
    /// Influence function.
    pub influence: Influence,
    /// Horizon δ, m.
    pub horizon: f64,
    /// Lattice spacing a for the LAMMPS partial volume, or `None` (β = 1).
    pub beta_spacing: Option<f64>,
}

impl WeightFn {
    /// β(r0): 1 if r0 < δ − a/2, (δ + a/2 − r0)/a within a/2 of the horizon (LAMMPS).
    pub fn beta(&self, r0: f64) -> f64 {
        match self.beta_spacing {
            None => 1.0,
            Some(a) => Lammps::new(self.horizon, a).beta(r0),
        }
    }

    /// ω(r0)·r0·β(r0) (no volume).
    pub fn wr0(&self, r0: f64) -> f64 {
        self.influence.eval(r0, self.horizon) * r0 * self.beta(r0)
    }

    /// ω(r0)·r0 (no β) exactly as the block loops evaluate it (1 for ω = 1/r).
    pub fn omega_r0(&self, r0: f64) -> f64 {
        match self.influence {
            Influence::One => One.omega_r0(r0),
            Influence::InverseDistance => Inv.omega_r0(r0),
            Influence::Gaussian => Gauss {
                inv_d2: 1.0 / (self.horizon * self.horizon),
            }
            .omega_r0(r0),
        }
    }
}

pub(crate) trait Infl: Copy + Send + Sync {
    fn omega_r0(&self, r0: f64) -> f64;
    /// How the vector loops evaluate it.
    #[cfg(target_arch = "x86_64")]
    fn vector_form(&self) -> super::avx512::InflForm {
        super::avx512::InflForm::Lanes
    }
}
pub(crate) trait Beta: Copy + Send + Sync {
    fn beta(&self, r0: f64) -> f64;
    /// `Some((c0, 1/a))` for β = min(c0 − r0/a, 1), `None` for β = 1.
    fn vector_form(&self) -> Option<(f64, f64)>;
}
#[derive(Clone, Copy)]
pub(crate) struct One;
impl Infl for One {
    #[inline(always)]
    fn omega_r0(&self, r0: f64) -> f64 {
        r0
    }
    #[cfg(target_arch = "x86_64")]
    fn vector_form(&self) -> super::avx512::InflForm {
        super::avx512::InflForm::R0
    }
}
#[derive(Clone, Copy)]
pub(crate) struct Inv;
impl Infl for Inv {
    #[inline(always)]
    fn omega_r0(&self, _r0: f64) -> f64 {
        1.0
    }
    #[cfg(target_arch = "x86_64")]
    fn vector_form(&self) -> super::avx512::InflForm {
        super::avx512::InflForm::One
    }
}
#[derive(Clone, Copy)]
pub(crate) struct Gauss {
    pub(crate) inv_d2: f64,
}
impl Infl for Gauss {
    #[inline(always)]
    fn omega_r0(&self, r0: f64) -> f64 {
        r0 * (-(r0 * r0) * self.inv_d2).exp()
    }
}
#[derive(Clone, Copy)]
pub(crate) struct NoBeta;
impl Beta for NoBeta {
    #[inline(always)]
    fn beta(&self, _r0: f64) -> f64 {
        1.0
    }
    fn vector_form(&self) -> Option<(f64, f64)> {
        None
    }
}
#[derive(Clone, Copy)]
pub(crate) struct Lammps {
    c0: f64,
    inv_a: f64,
}
impl Lammps {
    pub(crate) fn new(horizon: f64, a: f64) -> Self {
        Lammps {
            c0: (horizon + 0.5 * a) / a,
            inv_a: 1.0 / a,
        }
    }
}
impl Beta for Lammps {
    #[inline(always)]
    fn beta(&self, r0: f64) -> f64 {
        (self.c0 - r0 * self.inv_a).min(1.0)
    }
    fn vector_form(&self) -> Option<(f64, f64)> {
        Some((self.c0, self.inv_a))
    }
}
#[derive(Clone, Copy)]
pub(crate) struct W<I, B> {
    pub(crate) i: I,
    pub(crate) b: B,
}
impl<I: Infl, B: Beta> W<I, B> {
    #[inline(always)]
    pub(crate) fn wr0(&self, r0: f64) -> f64 {
        self.i.omega_r0(r0) * self.b.beta(r0)
    }
}

/// Expands `$body` with `$w` bound to the concrete weight type of `$wf` (3 influence
/// functions × with or without the partial volume).
macro_rules! with_weight {
    ($wf:expr, $w:ident => $body:expr) => {{
        let wf: $crate::kernel::WeightFn = $wf;
        macro_rules! with_beta {
            ($infl:expr) => {
                match wf.beta_spacing {
                    None => {
                        let $w = $crate::kernel::W {
                            i: $infl,
                            b: $crate::kernel::NoBeta,
                        };
                        $body
                    }
                    Some(a) => {
                        let $w = $crate::kernel::W {
                            i: $infl,
                            b: $crate::kernel::Lammps::new(wf.horizon, a),
                        };
                        $body
                    }
                }
            };
        }
        match wf.influence {
            $crate::config::Influence::One => with_beta!($crate::kernel::One),
            $crate::config::Influence::InverseDistance => with_beta!($crate::kernel::Inv),
            $crate::config::Influence::Gaussian => with_beta!($crate::kernel::Gauss {
                inv_d2: 1.0 / (wf.horizon * wf.horizon),
            }),
        }
    }};
}
pub(crate) use with_weight;
