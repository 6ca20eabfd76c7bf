//! The fixed-point update of the implicit scheme: the fields the solid gives the flow
//! (x, one vector per exchange into the flow) are iterated to x = H(x), H = S∘F the two
//! servers' windows, with r = H(x) − x the residual. Pure numerics, no IPC: the coupling
//! loop runs the servers.
//!
//! Three updates ([`Accelerator`]): a constant ω, Aitken's dynamic ω, and IQN-ILS
//! (Degroote, Bathe and Vierendeels 2009), the interface quasi-Newton method preCICE
//! uses: it learns the inverse Jacobian of r from the differences of earlier residuals
//! (this window's and those of a few earlier windows) by least squares.

use std::collections::VecDeque;

use crate::config::{Acceleration, ImplicitSection};

/// ‖a‖₂ over every field.
fn norm(fields: &[Vec<f64>]) -> f64 {
    fields
        .iter()
        .flat_map(|f| f.iter())
        .map(|v| v * v)
        .sum::<f64>()
        .sqrt()
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(a, b)| a * b).sum()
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
/// Each window starts again from the configured ω.
pub struct Relaxation {
    kind: Acceleration,
    omega0: f64,
    omega: f64,
    previous: Option<Vec<Vec<f64>>>,
}

impl Relaxation {
    pub fn new(kind: Acceleration, omega0: f64) -> Self {
        Self {
            kind,
            omega0,
            omega: omega0,
            previous: None,
        }
    }

    fn start_window(&mut self) {
        self.omega = self.omega0;
        self.previous = None;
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

/// One secant pair of IQN-ILS: ΔR = r_k − r_{k−1} and ΔW = x̃_k − x̃_{k−1}, all fields
/// concatenated, from window `window`.
struct Secant {
    window: u64,
    dr: Vec<f64>,
    dw: Vec<f64>,
}

/// IQN-ILS. With V = [ΔR…] and W = [ΔW…] (newest first), α minimises ‖P(V α + r_k)‖₂ and
/// x_{k+1} = x̃_k + W α; P weighs each field by 1/‖x̃_f‖ of the window's first pass, so
/// fields of different units count alike. Without any pair yet (the first window's first
/// pass) the update is x + ω r. Columns that are nearly dependent on newer ones are dropped
/// (preCICE's QR2 filter: a column whose part orthogonal to the newer ones is below
/// `filter` times its norm).
pub struct QuasiNewton {
    omega0: f64,
    reused_windows: u64,
    max_columns: usize,
    filter: f64,
    window: u64,
    /// Newest first.
    secants: VecDeque<Secant>,
    /// r and x̃ of the last pass of this window.
    last: Option<(Vec<f64>, Vec<f64>)>,
    weights: Vec<f64>,
    /// Columns used by the last update.
    used: usize,
}

impl QuasiNewton {
    pub fn new(omega0: f64, reused_windows: u64, max_columns: usize, filter: f64) -> Self {
        Self {
            omega0,
            reused_windows,
            max_columns,
            filter,
            window: 0,
            secants: VecDeque::new(),
            last: None,
            weights: Vec::new(),
            used: 0,
        }
    }

    fn start_window(&mut self) {
        self.window += 1;
        self.last = None;
        self.weights.clear();
        let oldest = self.window.saturating_sub(self.reused_windows);
        self.secants.retain(|s| s.window >= oldest);
    }

    /// The weight of every concatenated entry.
    fn weigh(&self, v: &[f64], lens: &[usize]) -> Vec<f64> {
        let mut out = Vec::with_capacity(v.len());
        let mut at = 0;
        for (len, w) in lens.iter().zip(&self.weights) {
            out.extend(v[at..at + len].iter().map(|a| a * w));
            at += len;
        }
        out
    }

    pub fn update(&mut self, x: &mut [Vec<f64>], x_new: &[Vec<f64>]) {
        let lens: Vec<usize> = x.iter().map(Vec::len).collect();
        if self.weights.is_empty() {
            self.weights = x_new
                .iter()
                .map(|f| {
                    let n = f.iter().map(|v| v * v).sum::<f64>().sqrt();
                    if n > 0.0 {
                        1.0 / n
                    } else {
                        1.0
                    }
                })
                .collect();
        }
        let xt: Vec<f64> = x_new.iter().flatten().copied().collect();
        let r: Vec<f64> = x.iter().flatten().zip(&xt).map(|(a, b)| b - a).collect();
        if let Some((r_prev, xt_prev)) = self.last.take() {
            let dr: Vec<f64> = r.iter().zip(&r_prev).map(|(a, b)| a - b).collect();
            if dr.iter().any(|d| *d != 0.0) {
                let dw = xt.iter().zip(&xt_prev).map(|(a, b)| a - b).collect();
                self.secants.push_front(Secant {
                    window: self.window,
                    dr,
                    dw,
                });
                self.secants.truncate(self.max_columns);
            }
        }
        let alpha = self.least_squares(&r, &lens);
        self.used = alpha.len();
        let next: Vec<f64> = if alpha.is_empty() {
            x.iter()
                .flatten()
                .zip(&r)
                .map(|(a, d)| a + self.omega0 * d)
                .collect()
        } else {
            let mut next = xt.clone();
            for (a, s) in alpha.iter().zip(&self.secants) {
                for (n, w) in next.iter_mut().zip(&s.dw) {
                    *n += a * w;
                }
            }
            next
        };
        let mut at = 0;
        for xf in x.iter_mut() {
            let len = xf.len();
            xf.copy_from_slice(&next[at..at + len]);
            at += len;
        }
        self.last = Some((r, xt));
    }

    /// α = argmin ‖P (V α + r)‖₂ by modified Gram-Schmidt over the columns, newest first,
    /// dropping (for good) the columns the filter rejects. Empty when no column is left.
    fn least_squares(&mut self, r: &[f64], lens: &[usize]) -> Vec<f64> {
        let mut q: Vec<Vec<f64>> = Vec::new();
        // R, row-major over the kept columns (upper triangle).
        let mut rr: Vec<Vec<f64>> = Vec::new();
        let mut kept = Vec::with_capacity(self.secants.len());
        for s in &self.secants {
            let mut v = self.weigh(&s.dr, lens);
            let original = dot(&v, &v).sqrt();
            let mut column = Vec::with_capacity(q.len() + 1);
            for qi in &q {
                let c = dot(qi, &v);
                for (a, b) in v.iter_mut().zip(qi) {
                    *a -= c * b;
                }
                column.push(c);
            }
            let left = dot(&v, &v).sqrt();
            if original == 0.0 || left < self.filter * original {
                kept.push(false);
                continue;
            }
            kept.push(true);
            column.push(left);
            v.iter_mut().for_each(|a| *a /= left);
            q.push(v);
            rr.push(column);
        }
        let mut flags = kept.into_iter();
        self.secants.retain(|_| flags.next().unwrap_or(false));
        if q.is_empty() {
            return Vec::new();
        }
        // R α = −Qᵀ P r; column j of R is rr[j] (entries 0..=j).
        let pr = self.weigh(r, lens);
        let m = q.len();
        let mut alpha: Vec<f64> = q.iter().map(|qi| -dot(qi, &pr)).collect();
        for j in (0..m).rev() {
            alpha[j] /= rr[j][j];
            let aj = alpha[j];
            for (i, a) in alpha.iter_mut().enumerate().take(j) {
                *a -= rr[j][i] * aj;
            }
        }
        alpha
    }
}

/// The update of one run's implicit scheme; it lives across windows (IQN-ILS reuses
/// earlier windows' secants).
pub enum Accelerator {
    Relaxation(Relaxation),
    QuasiNewton(QuasiNewton),
}

impl Accelerator {
    pub fn new(section: &ImplicitSection) -> Self {
        match section.acceleration {
            Acceleration::IqnIls => Self::QuasiNewton(QuasiNewton::new(
                section.relaxation,
                section.reused_windows,
                section.max_columns,
                section.filter,
            )),
            kind => Self::Relaxation(Relaxation::new(kind, section.relaxation)),
        }
    }

    /// Called before a window's first pass.
    pub fn start_window(&mut self) {
        match self {
            Self::Relaxation(r) => r.start_window(),
            Self::QuasiNewton(q) => q.start_window(),
        }
    }

    /// Moves `x` towards `x_new` (the servers' answer to `x`).
    pub fn update(&mut self, x: &mut [Vec<f64>], x_new: &[Vec<f64>]) {
        match self {
            Self::Relaxation(r) => r.update(x, x_new),
            Self::QuasiNewton(q) => q.update(x, x_new),
        }
    }

    /// The diagnostic of the last update: ω (relaxation) or the secant columns used
    /// (IQN-ILS), with its QoI name.
    pub fn diagnostic(&self) -> (&'static str, f64) {
        match self {
            Self::Relaxation(r) => ("omega", r.omega),
            Self::QuasiNewton(q) => ("qn_columns", q.used as f64),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn section(kind: Acceleration) -> ImplicitSection {
        ImplicitSection {
            acceleration: kind,
            relaxation: 0.5,
            ..ImplicitSection::default()
        }
    }

    /// Iterates x = g(x) over `windows` windows (g gains `shift` per window, as a
    /// transient does); returns the iterations of each window.
    fn iterations(
        kind: Acceleration,
        g: impl Fn(&[f64], f64) -> Vec<f64>,
        x0: Vec<f64>,
        windows: usize,
    ) -> Vec<u32> {
        let mut x = vec![x0];
        let mut acc = Accelerator::new(&section(kind));
        let mut counts = Vec::new();
        'window: for w in 0..windows {
            acc.start_window();
            let shift = w as f64 * 0.1;
            for k in 1..=300 {
                let x_new = vec![g(&x[0], shift)];
                if relative_residual(&x[0], &x_new[0]) < 1e-10 {
                    counts.push(k);
                    continue 'window;
                }
                acc.update(&mut x, &x_new);
            }
            panic!("{kind:?} did not converge in window {w}");
        }
        counts
    }

    fn two_by_two(x: &[f64], shift: f64) -> Vec<f64> {
        vec![
            1.0 + shift - 1.8 * x[0] + 0.1 * x[1],
            2.0 - 0.1 * x[0] - 1.5 * x[1],
        ]
    }

    #[test]
    fn aitken_converges_where_plain_iteration_diverges_and_beats_constant_relaxation() {
        // A strongly coupled linear map x ↦ b − A x (spectral radius 1.8 > 1): plain
        // fixed-point iteration diverges; relaxation converges, Aitken in fewer steps.
        let constant = iterations(Acceleration::Constant, two_by_two, vec![0.0, 0.0], 1);
        let aitken = iterations(Acceleration::Aitken, two_by_two, vec![0.0, 0.0], 1);
        assert!(
            aitken[0] < constant[0],
            "Aitken {aitken:?} vs constant {constant:?}"
        );
        // The fixed point itself: x = g(x).
        let mut x = vec![vec![0.0, 0.0]];
        let mut relax = Relaxation::new(Acceleration::Aitken, 0.5);
        for _ in 0..aitken[0] {
            let x_new = vec![two_by_two(&x[0], 0.0)];
            relax.update(&mut x, &x_new);
        }
        let fx = two_by_two(&x[0], 0.0);
        assert!(relative_residual(&x[0], &fx) < 1e-8, "{x:?} vs {fx:?}");
    }

    /// A linear map on n unknowns with a spread spectrum (eigenvalues −0.2 … −3, a
    /// strongly coupled interface): x ↦ b − A x with A tridiagonal.
    fn spread(n: usize) -> impl Fn(&[f64], f64) -> Vec<f64> {
        move |x: &[f64], shift: f64| {
            (0..n)
                .map(|i| {
                    let d = 0.2 + 2.8 * i as f64 / (n - 1) as f64;
                    let left = if i > 0 { 0.05 * x[i - 1] } else { 0.0 };
                    let right = if i + 1 < n { 0.05 * x[i + 1] } else { 0.0 };
                    1.0 + shift + 0.01 * i as f64 - d * x[i] + left + right
                })
                .collect()
        }
    }

    #[test]
    fn iqn_ils_solves_a_linear_interface_in_about_n_passes_and_beats_aitken() {
        let n = 12;
        let qn = iterations(Acceleration::IqnIls, spread(n), vec![0.0; n], 1);
        assert!(
            qn[0] as usize <= n + 4,
            "IQN-ILS took {qn:?} passes on n = {n}"
        );
        let aitken = iterations(Acceleration::Aitken, spread(n), vec![0.0; n], 1);
        assert!(qn[0] < aitken[0], "IQN-ILS {qn:?} vs Aitken {aitken:?}");
    }

    #[test]
    fn iqn_ils_reuses_earlier_windows() {
        // The same Jacobian each window: with the secants of earlier windows the later
        // windows converge in far fewer passes than the first.
        let n = 12;
        let qn = iterations(Acceleration::IqnIls, spread(n), vec![0.0; n], 4);
        assert!(qn[3] * 2 < qn[0], "passes per window {qn:?}");
        let mut no_reuse = section(Acceleration::IqnIls);
        no_reuse.reused_windows = 0;
        let mut acc = Accelerator::new(&no_reuse);
        let g = spread(n);
        let mut x = vec![vec![0.0; n]];
        let mut last = 0;
        for w in 0..4 {
            acc.start_window();
            for k in 1..=300 {
                let x_new = vec![g(&x[0], w as f64 * 0.1)];
                if relative_residual(&x[0], &x_new[0]) < 1e-10 {
                    last = k;
                    break;
                }
                acc.update(&mut x, &x_new);
            }
        }
        assert!(qn[3] < last, "reuse {qn:?} vs none {last}");
    }

    #[test]
    fn iqn_ils_weighs_fields_of_different_units_alike() {
        // Two decoupled fields, one of order 1e-6 and one of order 1: both converge.
        let g = |x: &[f64], _: f64| vec![1e-6 - 1.5 * x[0], 1.0 - 0.5 * x[1]];
        let mut acc = Accelerator::new(&section(Acceleration::IqnIls));
        acc.start_window();
        let mut x = vec![vec![0.0], vec![0.0]];
        for _ in 0..10 {
            let y = g(&[x[0][0], x[1][0]], 0.0);
            let x_new = vec![vec![y[0]], vec![y[1]]];
            acc.update(&mut x, &x_new);
        }
        assert!((x[0][0] - 0.4e-6).abs() < 1e-15, "{x:?}");
        assert!((x[1][0] - 1.0 / 1.5).abs() < 1e-9, "{x:?}");
    }

    #[test]
    fn the_residual_is_relative_to_the_new_values() {
        assert_eq!(relative_residual(&[1.0, 1.0], &[2.0, 2.0]), 0.5);
        assert_eq!(relative_residual(&[0.0], &[0.0]), 0.0);
        assert_eq!(relative_residual(&[3.0], &[0.0]), 3.0);
    }
}
