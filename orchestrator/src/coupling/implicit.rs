//! The fixed-point update of the implicit scheme: the fields the solid gives the flow
//! (x, one vector per exchange into the flow) are iterated to x = S(F(x)), F and S the
//! two servers' windows. Pure numerics, no IPC: the coupling loop runs the servers.

use crate::config::Acceleration;

/// ‖a‖₂ over every field.
fn norm(fields: &[Vec<f64>]) -> f64 {
    fields
        .iter()
        .flat_map(|f| f.iter())
        .map(|v| v * v)
        .sum::<f64>()
        .sqrt()
}

/// The relative residual ‖x̃ − x‖₂ / ‖x̃‖₂ of one field (the absolute one when x̃ = 0).
pub fn relative_residual(x: &[f64], x_new: &[f64]) -> f64 {
    let r: f64 = x.iter().zip(x_new).map(|(a, b)| (b - a) * (b - a)).sum();
    let n: f64 = x_new.iter().map(|b| b * b).sum();
    if n > 0.0 {
        (r / n).sqrt()
    } else {
        r.sqrt()
    }
}

/// The update x ← x + ω r, r = x̃ − x, with ω fixed or by Aitken's Δ² rule
/// ω_k = −ω_{k−1} (r_{k−1} · (r_k − r_{k−1})) / ‖r_k − r_{k−1}‖², over all fields at once.
/// One per window: each window starts again from the configured ω.
pub struct Relaxation {
    kind: Acceleration,
    omega: f64,
    previous: Option<Vec<Vec<f64>>>,
}

impl Relaxation {
    pub fn new(kind: Acceleration, omega0: f64) -> Self {
        Self {
            kind,
            omega: omega0,
            previous: None,
        }
    }

    /// The ω of the last update.
    pub fn omega(&self) -> f64 {
        self.omega
    }

    /// Moves `x` towards `x_new` (the servers' answer to `x`).
    pub fn update(&mut self, x: &mut [Vec<f64>], x_new: &[Vec<f64>]) {
        let r: Vec<Vec<f64>> = x
            .iter()
            .zip(x_new)
            .map(|(a, b)| a.iter().zip(b).map(|(a, b)| b - a).collect())
            .collect();
        if let (Acceleration::Aitken, Some(prev)) = (self.kind, &self.previous) {
            let mut num = 0.0;
            let mut den = 0.0;
            for (rk, rp) in r.iter().zip(prev) {
                for (a, b) in rk.iter().zip(rp) {
                    let d = a - b;
                    num += b * d;
                    den += d * d;
                }
            }
            if den > 0.0 {
                self.omega = -self.omega * num / den;
            }
        }
        for (xf, rf) in x.iter_mut().zip(&r) {
            for (a, d) in xf.iter_mut().zip(rf) {
                *a += self.omega * d;
            }
        }
        if norm(&r) > 0.0 {
            self.previous = Some(r);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Iterates x = g(x) with the given acceleration; returns the iterations to converge.
    fn iterations(kind: Acceleration, g: impl Fn(&[f64]) -> Vec<f64>, x0: Vec<f64>) -> u32 {
        let mut x = vec![x0];
        let mut relax = Relaxation::new(kind, 0.5);
        for k in 1..=200 {
            let x_new = vec![g(&x[0])];
            if relative_residual(&x[0], &x_new[0]) < 1e-10 {
                return k;
            }
            relax.update(&mut x, &x_new);
        }
        panic!("{kind:?} did not converge");
    }

    #[test]
    fn aitken_converges_where_plain_iteration_diverges_and_beats_constant_relaxation() {
        // A strongly coupled linear map x ↦ b − A x (spectral radius 1.8 > 1): plain
        // fixed-point iteration diverges; relaxation converges, Aitken in fewer steps.
        let g = |x: &[f64]| vec![1.0 - 1.8 * x[0] + 0.1 * x[1], 2.0 - 0.1 * x[0] - 1.5 * x[1]];
        let constant = iterations(Acceleration::Constant, g, vec![0.0, 0.0]);
        let aitken = iterations(Acceleration::Aitken, g, vec![0.0, 0.0]);
        assert!(aitken < constant, "Aitken {aitken} vs constant {constant}");
        // The fixed point itself: x = g(x).
        let mut x = vec![vec![0.0, 0.0]];
        let mut relax = Relaxation::new(Acceleration::Aitken, 0.5);
        for _ in 0..aitken {
            let x_new = vec![g(&x[0])];
            relax.update(&mut x, &x_new);
        }
        let fx = g(&x[0]);
        assert!(relative_residual(&x[0], &fx) < 1e-8, "{x:?} vs {fx:?}");
    }

    #[test]
    fn the_residual_is_relative_to_the_new_values() {
        assert_eq!(relative_residual(&[1.0, 1.0], &[2.0, 2.0]), 0.5);
        assert_eq!(relative_residual(&[0.0], &[0.0]), 0.0);
        assert_eq!(relative_residual(&[3.0], &[0.0]), 3.0);
    }
}
