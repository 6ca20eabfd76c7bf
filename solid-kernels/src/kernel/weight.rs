//! Influence function ω and partial volume β of the kernels, as concrete types the
//! block loops are generic over ([`with_weight`] picks them from a [`WeightFn`]).

use serde::{Deserialize, Serialize};

/// Influence function ω(|ξ|).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub enum Influence {
    /// ω = 1.
    One,
    /// ω = 1/|ξ| (LAMMPS peri/lps), 1/m.
    InverseDistance,
    /// ω = exp(−|ξ|²/δ²).
    Gaussian,
}

impl Influence {
    /// ω for a bond of reference length `r0` (m) and horizon `horizon` (m).
    pub fn eval(self, r0: f64, horizon: f64) -> f64 {
        match self {
            Influence::One => 1.0,
            Influence::InverseDistance => 1.0 / r0,
            Influence::Gaussian => (-(r0 * r0) / (horizon * horizon)).exp(),
        }
    }
}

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

pub trait Infl: Copy + Send + Sync {
    fn omega_r0(&self, r0: f64) -> f64;
    /// How the vector loops evaluate it.
    #[cfg(target_arch = "x86_64")]
    fn vector_form(&self) -> super::avx512::InflForm {
        super::avx512::InflForm::Lanes
    }
}
pub trait Beta: Copy + Send + Sync {
    fn beta(&self, r0: f64) -> f64;
    /// `Some((c0, 1/a))` for β = min(c0 − r0/a, 1), `None` for β = 1.
    fn vector_form(&self) -> Option<(f64, f64)>;
}
#[derive(Clone, Copy)]
pub struct One;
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
pub struct Inv;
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
pub struct Gauss {
    pub inv_d2: f64,
}
impl Infl for Gauss {
    #[inline(always)]
    fn omega_r0(&self, r0: f64) -> f64 {
        r0 * (-(r0 * r0) * self.inv_d2).exp()
    }
}
#[derive(Clone, Copy)]
pub struct NoBeta;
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
pub struct Lammps {
    c0: f64,
    inv_a: f64,
}
impl Lammps {
    pub fn new(horizon: f64, a: f64) -> Self {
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
pub struct W<I, B> {
    pub i: I,
    pub b: B,
}
impl<I: Infl, B: Beta> W<I, B> {
    #[inline(always)]
    pub fn wr0(&self, r0: f64) -> f64 {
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
            $crate::kernel::Influence::One => with_beta!($crate::kernel::One),
            $crate::kernel::Influence::InverseDistance => with_beta!($crate::kernel::Inv),
            $crate::kernel::Influence::Gaussian => with_beta!($crate::kernel::Gauss {
                inv_d2: 1.0 / (wf.horizon * wf.horizon),
            }),
        }
    }};
}
pub(crate) use with_weight;
