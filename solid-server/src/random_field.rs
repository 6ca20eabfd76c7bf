//! Karhunen–Loève (KL) expansion of a stationary Gaussian random field with unit variance,
//! and its mapping to a bounded range (e.g. a per-bond critical stretch in 2 %–8 %).
//!
//! # Covariance convention
//! Unit variance, isotropic, with `r = |x − y|` (Euclidean, `dim` components):
//! - [`Covariance::Exponential`]: `C(r) = exp(−r/ℓ)`;
//! - [`Covariance::SquaredExponential`]: `C(r) = exp(−r²/ℓ²)` (note: ℓ², not 2ℓ²).
//!
//! # Method (Nyström)
//! On a coarse grid of points `x_j` with quadrature weights `w_j` (cell volumes), the
//! eigenproblem `∫ C(x, y) φ(y) dy = λ φ(x)` becomes the symmetric matrix eigenproblem
//! `A u = λ u` with `A_ij = √w_i C(x_i, x_j) √w_j`, and `φ(x_j) = u_j / √w_j`
//! (so `Σ_j w_j φ_k(x_j)² = 1`). The eigenpairs are sorted by descending λ and truncated at
//! the smallest number of terms `M` whose eigenvalue sum reaches `captured_variance × tr A`
//! (`tr A = Σ_j w_j` = the domain volume, for unit variance), capped at `max_terms`.
//! Anywhere else the eigenfunctions are interpolated by the Nyström formula
//! `φ_k(x) = (1/λ_k) Σ_j w_j C(x, x_j) φ_k(x_j)`.
//!
//! A sample is `g(x) = Σ_k √λ_k ξ_k φ_k(x)` with `ξ_k ~ N(0, 1)` independent. Substituting
//! the Nyström formula, `g(x) = Σ_j C(x, x_j) b_j` with
//! `b_j = √w_j Σ_k u_jk ξ_k / √λ_k`, so evaluating a sample costs `O(points × coarse)`
//! whatever the number of terms. Every point is evaluated independently in a fixed order,
//! so the result does not depend on the rayon thread count.
//!
//! The normals come from a [`ChaCha20Rng`] seeded with `seed_from_u64(seed)` and a
//! Box–Muller transform written here (no dependence on `rand_distr`'s algorithm choices);
//! the stream is platform independent, and the only platform sensitivity left is the
//! last-ulp behaviour of the system `ln`/`sin`/`cos`/`exp`.

// Index loops mirror the formulas here; `!(a > b)` is the NaN-safe check.
#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]

use faer::{Mat, Side};
use rand_chacha::rand_core::{RngCore, SeedableRng};
use rand_chacha::ChaCha20Rng;
use rayon::prelude::*;

/// Unit-variance isotropic covariance functions (see the module docs for the convention).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Covariance {
    /// `C(r) = exp(−r/ℓ)`.
    Exponential {
        /// ℓ, m.
        correlation_length: f64,
    },
    /// `C(r) = exp(−r²/ℓ²)`.
    SquaredExponential {
        /// ℓ, m.
        correlation_length: f64,
    },
}

impl Covariance {
    /// Covariance at distance `r ≥ 0`.
    #[inline]
    pub fn at(&self, r: f64) -> f64 {
        match *self {
            Covariance::Exponential { correlation_length } => (-r / correlation_length).exp(),
            Covariance::SquaredExponential { correlation_length } => {
                let q = r / correlation_length;
                (-q * q).exp()
            }
        }
    }

    fn correlation_length(&self) -> f64 {
        match *self {
            Covariance::Exponential { correlation_length }
            | Covariance::SquaredExponential { correlation_length } => correlation_length,
        }
    }
}

/// Errors of [`KlField::new`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RandomFieldError {
    /// Inconsistent or non-physical input.
    #[error("invalid random-field input: {0}")]
    Invalid(String),
    /// The dense eigensolver failed to converge.
    #[error("eigen-decomposition of the covariance matrix failed")]
    Eigen,
}

/// A truncated KL expansion built on a coarse grid (see the module docs).
#[derive(Debug, Clone)]
pub struct KlField {
    cov: Covariance,
    dim: usize,
    /// Coarse points, `dim` per point.
    coarse: Vec<f64>,
    /// `√w_j`.
    sqrt_w: Vec<f64>,
    /// Retained eigenvalues, descending.
    lambda: Vec<f64>,
    /// `φ_k(x_j)`, term-major: `phi[k * n + j]`.
    phi: Vec<f64>,
    /// Captured fraction `Σ_{k<M} λ_k / tr A`.
    captured: f64,
}

/// Relative floor below which eigenvalues (round-off, possibly negative) are never kept.
const LAMBDA_FLOOR_REL: f64 = 1.0e-12;

impl KlField {
    /// Builds the expansion. `coarse_points` holds `dim` values per point, `weights` one
    /// quadrature weight (cell volume) per point; `captured_variance` in (0, 1];
    /// `max_terms ≥ 1` caps the number of terms (then [`KlField::captured`] may fall short
    /// of the target). Eigenvalues below `1e-12 λ_max` are never retained.
    pub fn new(
        cov: Covariance,
        coarse_points: &[f64],
        dim: usize,
        weights: &[f64],
        captured_variance: f64,
        max_terms: usize,
    ) -> Result<KlField, RandomFieldError> {
        let bad = |m: &str| Err(RandomFieldError::Invalid(m.to_string()));
        if dim == 0 || !coarse_points.len().is_multiple_of(dim) {
            return bad("coarse_points must hold dim > 0 values per point");
        }
        let n = coarse_points.len() / dim;
        if n == 0 || weights.len() != n {
            return bad("need at least one coarse point and one weight per point");
        }
        if weights.iter().any(|w| !(w.is_finite() && *w > 0.0)) {
            return bad("weights must be positive and finite");
        }
        if coarse_points.iter().any(|x| !x.is_finite()) {
            return bad("coarse points must be finite");
        }
        let l = cov.correlation_length();
        if !(l.is_finite() && l > 0.0) {
            return bad("correlation length must be positive and finite");
        }
        if !(captured_variance > 0.0 && captured_variance <= 1.0) {
            return bad("captured_variance must lie in (0, 1]");
        }
        if max_terms == 0 {
            return bad("max_terms must be at least 1");
        }

        let sqrt_w: Vec<f64> = weights.iter().map(|w| w.sqrt()).collect();
        let a = Mat::<f64>::from_fn(n, n, |i, j| {
            let r = dist(dim, &coarse_points[i * dim..], &coarse_points[j * dim..]);
            sqrt_w[i] * cov.at(r) * sqrt_w[j]
        });
        let evd = a
            .self_adjoint_eigen(Side::Lower)
            .map_err(|_| RandomFieldError::Eigen)?;
        let s = evd.S().column_vector();
        let u = evd.U();
        // faer sorts ascending: walk from the top.
        let trace: f64 = weights.iter().sum();
        let lmax = s[n - 1].max(0.0);
        let target = captured_variance * trace;
        let mut lambda = Vec::new();
        let mut phi = Vec::new();
        let mut sum = 0.0;
        for idx in (0..n).rev() {
            if lambda.len() >= max_terms || sum >= target {
                break;
            }
            let lk = s[idx];
            if !(lk > LAMBDA_FLOOR_REL * lmax) {
                break;
            }
            // Fix the sign so the largest-magnitude entry is positive (reproducibility).
            let col = u.col(idx);
            let mut big = 0usize;
            for j in 0..n {
                if col[j].abs() > col[big].abs() {
                    big = j;
                }
            }
            let sgn = if col[big] < 0.0 { -1.0 } else { 1.0 };
            phi.extend((0..n).map(|j| sgn * col[j] / sqrt_w[j]));
            lambda.push(lk);
            sum += lk;
        }
        Ok(KlField {
            cov,
            dim,
            coarse: coarse_points.to_vec(),
            sqrt_w,
            captured: sum / trace,
            lambda,
            phi,
        })
    }

    /// Retained eigenvalues λ_k, descending.
    pub fn eigenvalues(&self) -> &[f64] {
        &self.lambda
    }

    /// Number of retained terms M.
    pub fn terms(&self) -> usize {
        self.lambda.len()
    }

    /// Captured variance fraction `Σ_{k<M} λ_k / Σ_j w_j` (domain-averaged variance of the
    /// truncated field).
    pub fn captured(&self) -> f64 {
        self.captured
    }

    /// Spatial dimension of the points.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Nyström-interpolated eigenfunction `φ_k(x)` at one point `x` (`dim` values).
    pub fn eigenfunction(&self, k: usize, x: &[f64]) -> f64 {
        let n = self.sqrt_w.len();
        let dim = self.dim;
        let phi = &self.phi[k * n..(k + 1) * n];
        let mut s = 0.0;
        for j in 0..n {
            let w = self.sqrt_w[j] * self.sqrt_w[j];
            s += w * self.cov.at(dist(dim, x, &self.coarse[j * dim..])) * phi[j];
        }
        s / self.lambda[k]
    }

    /// Variance of the truncated field at `x`: `Σ_k λ_k φ_k(x)²` (≤ 1 up to interpolation
    /// error; its domain average is [`KlField::captured`]).
    pub fn pointwise_variance(&self, x: &[f64]) -> f64 {
        (0..self.terms())
            .map(|k| {
                let p = self.eigenfunction(k, x);
                self.lambda[k] * p * p
            })
            .sum()
    }

    /// The standard normals ξ_k used by [`KlField::sample`] for `seed` (length M).
    pub fn normals(&self, seed: u64) -> Vec<f64> {
        standard_normals(seed, self.terms())
    }

    /// One realisation `g(x) = Σ_k √λ_k ξ_k φ_k(x)` at `points` (`dim` values per point),
    /// ξ from [`KlField::normals`]`(seed)`. Deterministic for a seed, independent of the
    /// thread count.
    pub fn sample(&self, seed: u64, points: &[f64]) -> Vec<f64> {
        let xi = self.normals(seed);
        self.sample_with(&xi, points)
    }

    /// Like [`KlField::sample`] with given normals `xi` (length M).
    pub fn sample_with(&self, xi: &[f64], points: &[f64]) -> Vec<f64> {
        assert_eq!(xi.len(), self.terms(), "need one normal per KL term");
        let dim = self.dim;
        assert!(
            points.len().is_multiple_of(dim),
            "points must hold dim values per point"
        );
        let n = self.sqrt_w.len();
        // b_j = √w_j Σ_k u_jk ξ_k/√λ_k = w_j Σ_k φ_k(x_j) ξ_k/√λ_k.
        let mut b = vec![0.0; n];
        for (k, (&lk, &x)) in self.lambda.iter().zip(xi).enumerate() {
            let a = x / lk.sqrt();
            let phi = &self.phi[k * n..(k + 1) * n];
            for j in 0..n {
                b[j] += a * phi[j];
            }
        }
        for j in 0..n {
            b[j] *= self.sqrt_w[j] * self.sqrt_w[j];
        }
        points
            .par_chunks_exact(dim)
            .map(|x| {
                let mut g = 0.0;
                for j in 0..n {
                    g += self.cov.at(dist(dim, x, &self.coarse[j * dim..])) * b[j];
                }
                g
            })
            .collect()
    }
}

#[inline]
fn dist(dim: usize, a: &[f64], b: &[f64]) -> f64 {
    let mut s = 0.0;
    for k in 0..dim {
        let d = a[k] - b[k];
        s += d * d;
    }
    s.sqrt()
}

/// `count` independent standard normals from `ChaCha20Rng::seed_from_u64(seed)` by the
/// Box–Muller transform (both outputs of each pair used, in order cos, sin).
pub fn standard_normals(seed: u64, count: usize) -> Vec<f64> {
    let mut rng = ChaCha20Rng::seed_from_u64(seed);
    let scale = 1.0 / (1u64 << 53) as f64;
    let mut out = Vec::with_capacity(count + 1);
    while out.len() < count {
        // u1 in (0, 1], u2 in [0, 1).
        let u1 = ((rng.next_u64() >> 11) + 1) as f64 * scale;
        let u2 = (rng.next_u64() >> 11) as f64 * scale;
        let r = (-2.0 * u1.ln()).sqrt();
        let t = 2.0 * std::f64::consts::PI * u2;
        out.push(r * t.cos());
        out.push(r * t.sin());
    }
    out.truncate(count);
    out
}

/// Maps a standard-normal value to `[min, max]`: `min + (max − min) Φ(g)`.
#[inline]
pub fn bounded(g: f64, min: f64, max: f64) -> f64 {
    min + (max - min) * normal_cdf(g)
}

/// Standard normal CDF Φ(x) = ½ erfc(−x/√2), relative accuracy ≈ 1e-15 in both tails.
pub fn normal_cdf(x: f64) -> f64 {
    let z = x * std::f64::consts::FRAC_1_SQRT_2;
    if x < 0.0 {
        0.5 * erfc(-z)
    } else {
        1.0 - 0.5 * erfc(z)
    }
}

/// Complementary error function, `erfc(x)` for any real x.
///
/// For |x| < 1 the all-positive series `erf(x) = (2/√π) e^{−x²} Σ_n 2ⁿ x^{2n+1}/(2n+1)!!`
/// (erfc ≥ 0.157 there, so 1 − erf loses < 3 bits); for x ≥ 1 the continued fraction
/// `erfc(x) = (e^{−x²}/√π) · 1/(x + (1/2)/(x + 1/(x + (3/2)/(x + …))))` by modified Lentz.
/// (≤ ~190 terms, fewer for larger x). Relative accuracy ≈ 1e-15 for x ≥ 0.
pub fn erfc(x: f64) -> f64 {
    if x.is_nan() {
        return f64::NAN;
    }
    if x < 0.0 {
        return 2.0 - erfc(-x);
    }
    if x < 1.0 {
        return 1.0 - erf_series(x);
    }
    if x > 27.3 {
        return 0.0; // below the smallest subnormal
    }
    // Modified Lentz for b0 + a1/(b1 + a2/(b2 + ...)), b_k = x, a_k = k/2.
    let tiny = 1.0e-300;
    let mut f = x;
    let mut c = x;
    let mut d = 0.0;
    for k in 1..500 {
        let a = k as f64 * 0.5;
        d = x + a * d;
        if d == 0.0 {
            d = tiny;
        }
        c = x + a / c;
        if c == 0.0 {
            c = tiny;
        }
        d = 1.0 / d;
        let delta = c * d;
        f *= delta;
        if (delta - 1.0).abs() < 1.0e-16 {
            break;
        }
    }
    (-x * x).exp() / (f * std::f64::consts::PI.sqrt())
}

/// erf(x) for 0 ≤ x ≤ ~1 by the positive series (see [`erfc`]).
fn erf_series(x: f64) -> f64 {
    let x2 = x * x;
    let mut term = x;
    let mut sum = x;
    let mut n = 0.0;
    loop {
        n += 1.0;
        term *= 2.0 * x2 / (2.0 * n + 1.0);
        sum += term;
        if term <= 1.0e-17 * sum {
            break;
        }
    }
    2.0 / std::f64::consts::PI.sqrt() * (-x2).exp() * sum
}

/// Cell-centred grid on the box `[lo, hi]` with `n_per_axis[k]` cells along axis k:
/// returns the cell centres (`dim` values per point, axis 0 fastest) and the cell volumes.
pub fn coarse_grid(lo: &[f64], hi: &[f64], n_per_axis: &[usize]) -> (Vec<f64>, Vec<f64>) {
    let dim = lo.len();
    assert!(
        dim > 0 && hi.len() == dim && n_per_axis.len() == dim,
        "lo, hi and n_per_axis must have the same positive length"
    );
    assert!(n_per_axis.iter().all(|&n| n > 0), "need ≥ 1 cell per axis");
    let h: Vec<f64> = (0..dim)
        .map(|k| (hi[k] - lo[k]) / n_per_axis[k] as f64)
        .collect();
    let vol: f64 = h.iter().product::<f64>().abs();
    let total: usize = n_per_axis.iter().product();
    let mut pts = Vec::with_capacity(total * dim);
    let mut idx = vec![0usize; dim];
    for _ in 0..total {
        for k in 0..dim {
            pts.push(lo[k] + (idx[k] as f64 + 0.5) * h[k]);
        }
        for k in 0..dim {
            idx[k] += 1;
            if idx[k] < n_per_axis[k] {
                break;
            }
            idx[k] = 0;
        }
    }
    (pts, vec![vol; total])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Analytic eigenvalues of exp(−|x−y|/ℓ) on [−a, a], descending (Ghanem & Spanos 1991).
    fn analytic_exponential(l: f64, a: f64, count: usize) -> Vec<f64> {
        let c = 1.0 / l;
        let bisect = |f: &dyn Fn(f64) -> f64, mut lo: f64, mut hi: f64| {
            let flo = f(lo);
            for _ in 0..200 {
                let mid = 0.5 * (lo + hi);
                if (f(mid) > 0.0) == (flo > 0.0) {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            0.5 * (lo + hi)
        };
        let pi = std::f64::consts::PI;
        let mut omegas = Vec::new();
        let even = |w: f64| c * (w * a).cos() - w * (w * a).sin(); // c − ω tan(ωa)
        let odd = |w: f64| w * (w * a).cos() + c * (w * a).sin(); // ω + c tan(ωa)
        for i in 0..count {
            let i = i as f64;
            omegas.push(bisect(
                &even,
                i * pi / a + 1e-14,
                (i + 0.5) * pi / a - 1e-14,
            ));
            omegas.push(bisect(
                &odd,
                (i + 0.5) * pi / a + 1e-14,
                (i + 1.0) * pi / a - 1e-14,
            ));
        }
        omegas.sort_by(|x, y| x.total_cmp(y));
        omegas
            .iter()
            .take(count)
            .map(|w| 2.0 * c / (w * w + c * c))
            .collect()
    }

    fn line_field(n: usize, l: f64, target: f64, max_terms: usize) -> KlField {
        let (p, w) = coarse_grid(&[-1.0], &[1.0], &[n]);
        KlField::new(
            Covariance::Exponential {
                correlation_length: l,
            },
            &p,
            1,
            &w,
            target,
            max_terms,
        )
        .unwrap()
    }

    #[test]
    fn exponential_line_matches_analytic_eigenvalues() {
        let exact = analytic_exponential(1.0, 1.0, 6);
        let mut prev_err = f64::INFINITY;
        for n in [100, 200, 400] {
            let f = line_field(n, 1.0, 1.0, 6);
            assert_eq!(f.terms(), 6);
            let err = f
                .eigenvalues()
                .iter()
                .zip(&exact)
                .map(|(a, b)| ((a - b) / b).abs())
                .fold(0.0, f64::max);
            eprintln!("n = {n}: max rel err of first 6 eigenvalues {err:.3e}");
            if n == 400 {
                assert!(err < 0.01, "n = 400: error {err}");
            }
            assert!(err < prev_err, "error must fall with refinement");
            prev_err = err;
        }
    }

    #[test]
    fn truncation_by_captured_variance() {
        let full = line_field(200, 0.5, 1.0, 200);
        let total = 2.0; // Σ w = |D|
        let target = 0.9;
        let mut sum = 0.0;
        let mut expect = 0;
        for &l in full.eigenvalues() {
            if sum >= target * total {
                break;
            }
            sum += l;
            expect += 1;
        }
        let f = line_field(200, 0.5, target, 200);
        assert_eq!(f.terms(), expect);
        assert!(f.captured() >= target);
        let prev: f64 = f.eigenvalues()[..expect - 1].iter().sum::<f64>() / total;
        assert!(prev < target);
        eprintln!(
            "ℓ = 0.5 on [−1, 1]: {expect} terms capture {:.4}",
            f.captured()
        );
        // Cap by max_terms.
        let capped = line_field(200, 0.5, target, 3);
        assert_eq!(capped.terms(), 3);
        assert!(capped.captured() < target);
        // Squared exponential in 2D builds and captures.
        let (p, w) = coarse_grid(&[0.0, 0.0], &[1.0, 1.0], &[12, 12]);
        let se = KlField::new(
            Covariance::SquaredExponential {
                correlation_length: 0.4,
            },
            &p,
            2,
            &w,
            0.95,
            100,
        )
        .unwrap();
        assert!(se.captured() >= 0.95 && se.terms() < 40);
    }

    #[test]
    fn samples_deterministic_and_variance() {
        let f = line_field(100, 0.5, 0.95, 100);
        let pts: Vec<f64> = (0..37).map(|i| -0.97 + i as f64 * 0.053).collect();
        let a = f.sample(7, &pts);
        let b = f.sample(7, &pts);
        let c = f.sample(8, &pts);
        assert_eq!(a, b);
        assert!(a.iter().zip(&c).any(|(x, y)| x != y));
        // Thread-count independence.
        let d = crate::test_support::on_threads(1, || f.sample(7, &pts));
        assert_eq!(a, d);
        // Sample variance over seeds at x = 0.1 vs Σ λ φ².
        let x = [0.1];
        let m = 4000;
        let vals: Vec<f64> = (0..m).map(|s| f.sample(s as u64, &x)[0]).collect();
        let mean = vals.iter().sum::<f64>() / m as f64;
        let var = vals.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (m - 1) as f64;
        let pv = f.pointwise_variance(&x);
        eprintln!(
            "var at 0.1: sample {var:.4}, Σλφ² {pv:.4}, captured {:.4}",
            f.captured()
        );
        assert!(mean.abs() < 0.08, "mean {mean}");
        assert!((var - pv).abs() < 0.08 * pv, "var {var} vs {pv}");
        assert!((pv - f.captured()).abs() < 0.1);
    }

    #[test]
    fn bounded_field_in_range_and_spans() {
        let (p, w) = coarse_grid(&[0.0, 0.0], &[1.0, 1.0], &[10, 10]);
        let f = KlField::new(
            Covariance::Exponential {
                correlation_length: 0.3,
            },
            &p,
            2,
            &w,
            0.9,
            60,
        )
        .unwrap();
        let (pts, _) = coarse_grid(&[0.0, 0.0], &[1.0, 1.0], &[20, 20]);
        let (lo, hi) = (0.02, 0.08);
        let mut hist = [0usize; 10];
        let mut vmin = f64::INFINITY;
        let mut vmax = f64::NEG_INFINITY;
        for seed in 0..20 {
            for g in f.sample(seed, &pts) {
                let s = bounded(g, lo, hi);
                assert!((lo..=hi).contains(&s));
                vmin = vmin.min(s);
                vmax = vmax.max(s);
                hist[(((s - lo) / (hi - lo)) * 10.0).min(9.0) as usize] += 1;
            }
        }
        eprintln!("bounded range [{vmin:.4}, {vmax:.4}], histogram {hist:?}");
        assert!(vmin < lo + 0.1 * (hi - lo) && vmax > hi - 0.1 * (hi - lo));
        assert!(hist.iter().all(|&c| c > 0));
    }

    #[test]
    fn normal_cdf_accuracy() {
        let rel = |a: f64, b: f64| ((a - b) / b).abs();
        assert_eq!(normal_cdf(0.0), 0.5);
        assert!(rel(normal_cdf(1.0), 0.8413447460685429) < 3e-15);
        assert!(rel(normal_cdf(-1.0), 0.15865525393145707) < 1e-14);
        assert!(rel(normal_cdf(-3.0), 0.0013498980316301) < 1e-13);
        assert!(rel(normal_cdf(-3.0), 0.0013498980316300946) < 1e-14);
        assert!(rel(normal_cdf(-6.0), 9.86587645037698e-10) < 1e-13);
        assert!(rel(erfc(0.5), 0.4795001221869535) < 3e-15);
        assert!(rel(erfc(1.0), 0.15729920705028513) < 3e-15);
        assert!(rel(erfc(2.0), 0.004677734981047265) < 1e-14);
        assert!(rel(erfc(3.0), 2.2090496998585438e-05) < 1e-14);
        assert!(rel(erfc(1.9), 0.0072095707647425325) < 1e-14);
        assert!(rel(erfc(0.99), 0.1614919304446302) < 1e-14);
        assert!(rel(erfc(1.01), 0.1531895037717233) < 1e-14);
        assert!(rel(erfc(-1.5), 1.9661051464753108) < 3e-15);
        assert!(rel(erfc(2.1), 0.002979466656332984) < 1e-14);
        assert_eq!(bounded(0.0, 0.02, 0.08), 0.05);
    }
}
