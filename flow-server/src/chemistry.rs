//! Reaction rate `S = A exp(−E/(R T)) (p/p0)^r X^n (1 − aX)^m φ(X)` and its derivatives.
//!
//! Depletion: `φ(X) = 1 − exp(−X/X_ε)` (`reaction.depletion_scale` = X_ε, default 1e-6)
//! takes the rate smoothly to 0 as the reactant runs out, for every order n, including
//! n = 0, so that a reaction that uses up its reactant simply stops (backward Euler then
//! keeps `0 < X ≤ X_old`: `X_new = X_old − Δt S(X_new)` has its root there because S ≥ 0
//! and S(0) = 0). φ is 1 to double precision for `X > 37 X_ε` (the relative change is
//! `exp(−X/X_ε)`), so closed forms hold unchanged until the last ~40 X_ε of reactant; its
//! effect there: zeroth order at constant T, `dX/dt = −k φ(X)`, integrates to
//! `X(t) = X_ε ln(1 + (exp(X0/X_ε) − 1) exp(−k t/X_ε))`, i.e. `max(X0 − k t, 0)` smoothed
//! over a width X_ε (softplus), burn-out at `t ≈ X0/k` (then an exponential tail of time
//! constant X_ε/k); order n ≥ 1 changes only below X ≈ 40 X_ε, where it decays as
//! `X^(n+1)/X_ε` instead of `X^n`. φ'(0) = 1/X_ε keeps the Jacobian regular at X = 0.
//!
//! Guards (so that no NaN can appear, whatever the state):
//! - pressure: `max(p, 0)` is used; `r = 0` gives the factor 1 even at `p = 0`;
//! - species: `X` is clamped to [0, 1] (so `S = 0` for `X ≤ 0`), and `1 − aX` is clamped to
//!   ≥ 0; `m = 0` gives the factor 1 even at 0;
//! - temperature: `T ≤ 0` (or NaN) gives `S = 0`; `exp(−E/RT)` underflows to 0 harmlessly;
//! - a result that overflows is capped at `f64::MAX` and its derivatives set to 0.
//!
//! Derivatives are those of the guarded function: 0 where an argument is clamped, and 0
//! where the exact derivative is infinite (a fractional power at 0).

use crate::config::ReactionConfig;

/// Gas constant R, J/(mol K).
pub const GAS_CONSTANT: f64 = 8.314_462_618;

/// Default depletion scale X_ε of `φ(X) = 1 − exp(−X/X_ε)`.
pub const DEFAULT_DEPLETION_SCALE: f64 = 1e-6;

/// Rate parameters (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Rate {
    pub(crate) a_pre: f64,
    pub(crate) e_over_r: f64,
    pub(crate) r: f64,
    pub(crate) p0: f64,
    pub(crate) n: f64,
    pub(crate) a: f64,
    pub(crate) m: f64,
    /// Depletion scale X_ε (> 0).
    pub(crate) x_eps: f64,
}

/// Rate and its partial derivatives.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct RateEval {
    pub(crate) s: f64,
    pub(crate) ds_dp: f64,
    pub(crate) ds_dt: f64,
    pub(crate) ds_dx: f64,
}

/// `x^e` and `d(x^e)/dx` for `x ≥ 0`, `e ≥ 0`, with `x^0 = 1` and a derivative of 0 where
/// it would be infinite.
fn power(x: f64, e: f64) -> (f64, f64) {
    if e == 0.0 {
        return (1.0, 0.0);
    }
    let v = x.powf(e);
    let d = if x > 0.0 {
        e * v / x
    } else if e == 1.0 {
        1.0
    } else {
        0.0
    };
    (v, d)
}

impl Rate {
    pub(crate) fn from_config(c: &ReactionConfig) -> Rate {
        Rate {
            a_pre: c.prefactor,
            e_over_r: c.activation_energy / GAS_CONSTANT,
            r: c.pressure_exponent,
            p0: c.reference_pressure,
            n: c.order,
            a: c.coefficient_a,
            m: c.exponent_m,
            x_eps: c.depletion_scale.unwrap_or(DEFAULT_DEPLETION_SCALE),
        }
    }

    /// Guarded rate and derivatives at `(p, T, X)`.
    pub(crate) fn eval(&self, p: f64, t: f64, x: f64) -> RateEval {
        if !(t > 0.0) || self.a_pre == 0.0 {
            return RateEval::default();
        }
        // Arrhenius.
        let z = self.e_over_r / t;
        let f_t = (-z).exp();
        if f_t == 0.0 {
            return RateEval::default();
        }
        let df_t = f_t * z / t;
        // Pressure.
        let (f_p, df_p) = if self.r == 0.0 {
            (1.0, 0.0)
        } else if p > 0.0 {
            let (v, d) = power(p / self.p0, self.r);
            (v, d / self.p0)
        } else {
            (power(0.0, self.r).0, 0.0)
        };
        // Species: clamp X to [0, 1] (NaN → 0).
        let inside = (0.0..=1.0).contains(&x);
        let xc = if x > 1.0 {
            1.0
        } else if x > 0.0 {
            x
        } else {
            0.0
        };
        let (f_n, df_n) = power(xc, self.n);
        let g = 1.0 - self.a * xc;
        let (f_m, df_m) = if g > 0.0 {
            let (v, d) = power(g, self.m);
            (v, -self.a * d)
        } else {
            (power(0.0, self.m).0, 0.0)
        };
        // Depletion φ = 1 − exp(−X/X_ε), φ' = exp(−X/X_ε)/X_ε.
        let u = xc / self.x_eps;
        let (f_d, df_d) = (-(-u).exp_m1(), (-u).exp() / self.x_eps);
        let f_x = f_n * f_m * f_d;
        let df_x = if inside {
            (df_n * f_m + f_n * df_m) * f_d + f_n * f_m * df_d
        } else {
            0.0
        };
        let s = self.a_pre * f_t * f_p * f_x;
        let out = RateEval {
            s,
            ds_dp: self.a_pre * f_t * df_p * f_x,
            ds_dt: self.a_pre * df_t * f_p * f_x,
            ds_dx: self.a_pre * f_t * f_p * df_x,
        };
        if out.s.is_finite()
            && out.ds_dp.is_finite()
            && out.ds_dt.is_finite()
            && out.ds_dx.is_finite()
        {
            out
        } else if s.is_nan() {
            RateEval::default()
        } else {
            RateEval {
                s: s.min(f64::MAX),
                ..RateEval::default()
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rate(r: f64, n: f64, a: f64, m: f64) -> Rate {
        Rate {
            a_pre: 1e8,
            e_over_r: 1.2e4,
            r,
            p0: 1e5,
            n,
            a,
            m,
            x_eps: 1e-6,
        }
    }

    #[test]
    fn derivatives_match_finite_differences_inside_the_domain() {
        for (r, n, a, m) in [
            (0.0, 1.0, 0.0, 0.0),
            (0.7, 1.5, 0.6, 2.3),
            (2.0, 0.5, -0.4, 1.0),
        ] {
            let k = rate(r, n, a, m);
            for (p, t, x) in [(3e5, 600.0, 0.4), (8e4, 450.0, 0.9), (2e6, 900.0, 0.05)] {
                let e = k.eval(p, t, x);
                assert!(e.s > 0.0);
                let fd = |f: &dyn Fn(f64) -> f64, v: f64| {
                    let h = 1e-6 * v;
                    (f(v + h) - f(v - h)) / (2.0 * h)
                };
                let cases = [
                    (e.ds_dp, fd(&|v| k.eval(v, t, x).s, p)),
                    (e.ds_dt, fd(&|v| k.eval(p, v, x).s, t)),
                    (e.ds_dx, fd(&|v| k.eval(p, t, v).s, x)),
                ];
                for (an, num) in cases {
                    assert!(
                        (an - num).abs() <= 1e-6 * an.abs().max(1e-12 * e.s),
                        "{an:e} vs {num:e} at {r} {n} {a} {m}"
                    );
                }
            }
        }
    }

    #[test]
    fn hostile_inputs_never_give_nan_and_clamped_derivatives_vanish() {
        let hostile = [
            -1e300,
            -1.0,
            -0.0,
            0.0,
            1e-300,
            0.5,
            1.0,
            1.5,
            1e300,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            f64::MIN_POSITIVE,
        ];
        let rates = [
            rate(0.0, 0.0, 0.0, 0.0),
            rate(0.5, 0.5, 2.0, 0.5),
            rate(3.0, 2.0, 1.0, 3.0),
            Rate {
                a_pre: 1e300,
                e_over_r: 1e-300,
                r: 5.0,
                p0: 1e-300,
                n: 0.3,
                a: -1e300,
                m: 7.0,
                x_eps: 1e-300,
            },
            Rate {
                a_pre: 1.0,
                e_over_r: 1e300,
                ..rate(1.0, 1.0, 0.0, 0.0)
            },
        ];
        for k in rates {
            for &p in &hostile {
                for &t in &hostile {
                    for &x in &hostile {
                        let e = k.eval(p, t, x);
                        for v in [e.s, e.ds_dp, e.ds_dt, e.ds_dx] {
                            assert!(!v.is_nan(), "{k:?} at ({p}, {t}, {x})");
                            assert!(v.is_finite(), "{k:?} at ({p}, {t}, {x})");
                        }
                        assert!(e.s >= 0.0);
                        if !(t > 0.0) {
                            assert_eq!(e.s, 0.0);
                        }
                        if p < 0.0 {
                            assert_eq!(e.ds_dp, 0.0);
                        }
                        if !(0.0..=1.0).contains(&x) {
                            assert_eq!(e.ds_dx, 0.0);
                        }
                    }
                }
            }
        }
        // r = 0 at p = 0 gives the factor 1; r > 0 at p ≤ 0 gives 0.
        assert!(rate(0.0, 1.0, 0.0, 0.0).eval(0.0, 500.0, 1.0).s > 0.0);
        assert_eq!(rate(1.0, 1.0, 0.0, 0.0).eval(-5.0, 500.0, 1.0).s, 0.0);
        // Every order stops at X ≤ 0, zeroth order included (the depletion factor); n = 0
        // has the slope S/X_ε there, n > 0 none.
        for n in [0.0, 0.5, 1.0, 2.0] {
            assert_eq!(rate(0.0, n, 0.0, 0.0).eval(0.0, 500.0, -0.2).s, 0.0);
            assert_eq!(rate(0.0, n, 0.0, 0.0).eval(0.0, 500.0, 0.0).s, 0.0);
        }
        let k = rate(0.0, 0.0, 0.0, 0.0);
        let full = k.eval(0.0, 500.0, 1.0).s;
        assert!((k.eval(0.0, 500.0, 0.0).ds_dx - full / 1e-6).abs() < 1e-12 * full / 1e-6);
        // Far from depletion the factor is 1 to the last bit; at X = X_ε it is 1 − 1/e.
        assert_eq!(k.eval(0.0, 500.0, 40e-6).s, full);
        let r = k.eval(0.0, 500.0, 1e-6).s / full;
        assert!((r - (1.0 - (-1.0f64).exp())).abs() < 1e-15, "{r}");
        // Clamped (1 − aX) ≤ 0 gives 0 for m > 0.
        assert_eq!(rate(0.0, 1.0, 2.0, 1.0).eval(0.0, 500.0, 0.9).s, 0.0);
    }
}
