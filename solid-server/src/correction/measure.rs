//! Apparent elastic constants of a model, measured through its public API (the unit
//! tests of [`crate::correction`] and `bench/src/lps_constants.rs` use them).
//!
//! * [`bulk_stiffness`]: the Voigt stiffness (engineering shears) of one particle from its
//!   energy density W_i under uniform strains, each probe averaged over ±ε so that the
//!   cubic geometric term cancels. For a particle more than δ from every surface this is
//!   the bulk stiffness of the lattice; [`Apparent::from_stiffness`] derives E, ν along an
//!   axis and the Young's modulus along the cube (square) diagonal.
//! * [`bar`]: a bar along x with free lateral faces: u_x = ε x is imposed on every particle
//!   (the state of a bar periodic along x, whose axial displacement is affine by symmetry),
//!   the lateral displacements relax to equilibrium by conjugate gradients on the
//!   linearised forces, and E_app = 2 W̄/ε², ν_app = −(lateral strain)/ε over the particles of
//!   a gauge slab away from the ends (W̄ the volume mean of W_i there).
//!
//! 2D results are the 2D model's constants; [`to_3d`] converts plane-strain ones to the E, ν
//! of the material (plane stress needs nothing).

use crate::SolidModel;
use nalgebra::DMatrix;

/// Uniform strain `eps` (`dim` × `dim`, symmetric) applied about `center` to every particle.
fn affine(m: &SolidModel, eps: &[[f64; 3]; 3], center: &[f64]) -> Vec<f64> {
    let d = m.dim();
    let x = m.positions();
    let mut u = vec![0.0; x.len()];
    for (ui, xi) in u.chunks_exact_mut(d).zip(x.chunks_exact(d)) {
        for r in 0..d {
            ui[r] = (0..d).map(|c| eps[r][c] * (xi[c] - center[c])).sum();
        }
    }
    u
}

/// Voigt components: (xx, yy, zz, yz, xz, xy) in 3D, (xx, yy, xy) in 2D; shears are
/// engineering (γ = 2ε).
fn voigt_tensor(dim: usize, v: &[f64]) -> [[f64; 3]; 3] {
    let mut e = [[0.0; 3]; 3];
    if dim == 3 {
        e[0][0] = v[0];
        e[1][1] = v[1];
        e[2][2] = v[2];
        e[1][2] = 0.5 * v[3];
        e[2][1] = 0.5 * v[3];
        e[0][2] = 0.5 * v[4];
        e[2][0] = 0.5 * v[4];
        e[0][1] = 0.5 * v[5];
        e[1][0] = 0.5 * v[5];
    } else {
        e[0][0] = v[0];
        e[1][1] = v[1];
        e[0][1] = 0.5 * v[2];
        e[1][0] = 0.5 * v[2];
    }
    e
}

/// W_i of particle `i` under the uniform Voigt strain `v` (about i), averaged over ±v.
pub fn probe_energy(m: &mut SolidModel, i: usize, v: &[f64]) -> f64 {
    let d = m.dim();
    let center = m.positions()[i * d..(i + 1) * d].to_vec();
    let mut w = 0.0;
    for sign in [1.0, -1.0] {
        let vs: Vec<f64> = v.iter().map(|x| sign * x).collect();
        let u = affine(m, &voigt_tensor(d, &vs), &center);
        m.set_displacement(&u).expect("finite displacement");
        w += 0.5 * m.strain_energy_density()[i];
    }
    w
}

/// Voigt stiffness of particle `i` (engineering shears), Pa, from energy probes of size
/// `eps` (1e-6 is a good size: the ±ε average leaves O(ε²) relative).
pub fn bulk_stiffness(m: &mut SolidModel, i: usize, eps: f64) -> DMatrix<f64> {
    let nv = if m.dim() == 3 { 6 } else { 3 };
    let unit = |k: usize| -> Vec<f64> { (0..nv).map(|l| if l == k { eps } else { 0.0 }).collect() };
    let diag: Vec<f64> = (0..nv).map(|k| probe_energy(m, i, &unit(k))).collect();
    let mut c = DMatrix::zeros(nv, nv);
    for k in 0..nv {
        c[(k, k)] = 2.0 * diag[k] / (eps * eps);
        for l in k + 1..nv {
            let v: Vec<f64> = (0..nv)
                .map(|q| if q == k || q == l { eps } else { 0.0 })
                .collect();
            let w = probe_energy(m, i, &v);
            let ckl = (w - diag[k] - diag[l]) / (eps * eps);
            c[(k, l)] = ckl;
            c[(l, k)] = ckl;
        }
    }
    c
}

/// E and ν along an axis, and E along the diagonal (\[111\] or \[11\]) over E along the axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Apparent {
    /// Young's modulus along x, Pa.
    pub e: f64,
    /// Poisson's ratio ν_xy.
    pub nu: f64,
    /// E along the diagonal / E along x.
    pub e_diag_ratio: f64,
}

impl Apparent {
    /// From a Voigt stiffness (3×3: the 2D model's constants; 6×6: 3D).
    pub fn from_stiffness(c: &DMatrix<f64>) -> Apparent {
        let s = c.clone().try_inverse().expect("a positive stiffness");
        let n = c.nrows();
        let p = nalgebra::DVector::from_element(n, if n == 6 { 1.0 / 3.0 } else { 0.5 });
        let e = 1.0 / s[(0, 0)];
        Apparent {
            e,
            nu: -s[(0, 1)] / s[(0, 0)],
            e_diag_ratio: 1.0 / (p.dot(&(&s * &p))) / e,
        }
    }
}

/// The material's (E, ν) from the apparent (E', ν') of a 2D model: plane strain E' =
/// E/(1 − ν²), ν' = ν/(1 − ν); plane stress and 3D unchanged.
pub fn to_3d(plane_strain: bool, e: f64, nu: f64) -> (f64, f64) {
    if plane_strain {
        let n = nu / (1.0 + nu);
        (e * (1.0 - n * n), n)
    } else {
        (e, nu)
    }
}

/// Outcome of [`bar`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BarResult {
    /// Apparent Young's modulus of the d-dimensional model, Pa.
    pub e: f64,
    /// Apparent Poisson's ratio of the d-dimensional model.
    pub nu: f64,
    /// Conjugate-gradient iterations (force evaluations).
    pub iterations: usize,
}

/// The bar measurement (module docs) on model `m` (a bar along x), axial strain `eps`,
/// gauge slab `gauge` = [x0, x1] (m), CG to a relative residual `tol`.
pub fn bar(m: &mut SolidModel, eps: f64, gauge: [f64; 2], tol: f64, max_iter: usize) -> BarResult {
    let d = m.dim();
    let n = m.num_particles();
    let x = m.positions().to_vec();
    let vol = m.volumes().to_vec();
    let nl = d - 1;
    let spacing = (vol.iter().sum::<f64>() / n as f64).powf(1.0 / d as f64);
    // Centre of the cross-section.
    let mut c = vec![0.0; d];
    for xi in x.chunks_exact(d) {
        for k in 0..d {
            c[k] += xi[k] / n as f64;
        }
    }
    // Null space of the lateral problem: translations, and the rotation about x in 3D.
    let mut null: Vec<Vec<f64>> = (0..nl)
        .map(|k| {
            let mut v = vec![0.0; n * nl];
            for p in 0..n {
                v[p * nl + k] = 1.0;
            }
            v
        })
        .collect();
    if d == 3 {
        let mut v = vec![0.0; n * 2];
        for p in 0..n {
            v[p * 2] = -(x[p * 3 + 2] - c[2]);
            v[p * 2 + 1] = x[p * 3 + 1] - c[1];
        }
        null.push(v);
    }
    // Orthonormalise.
    for k in 0..null.len() {
        for l in 0..k {
            let dp: f64 = null[k].iter().zip(&null[l]).map(|(a, b)| a * b).sum();
            let (a, b) = (null[k].clone(), &null[l]);
            null[k] = a.iter().zip(b).map(|(a, b)| a - dp * b).collect();
        }
        let nn = null[k].iter().map(|a| a * a).sum::<f64>().sqrt();
        null[k].iter_mut().for_each(|a| *a /= nn);
    }
    let project = |v: &mut Vec<f64>| {
        for z in &null {
            let dp: f64 = v.iter().zip(z).map(|(a, b)| a * b).sum();
            v.iter_mut().zip(z).for_each(|(a, b)| *a -= dp * b);
        }
    };
    // Lateral forces (V f) for u = (ux, lateral).
    let forces = |m: &mut SolidModel, axial: f64, lat: &[f64]| -> Vec<f64> {
        let mut u = vec![0.0; n * d];
        for p in 0..n {
            u[p * d] = axial * (x[p * d] - c[0]);
            for k in 0..nl {
                u[p * d + 1 + k] = lat[p * nl + k];
            }
        }
        m.set_displacement(&u).expect("finite");
        m.evaluate_forces();
        let f = m.force_density();
        let mut out = vec![0.0; n * nl];
        for p in 0..n {
            for k in 0..nl {
                out[p * nl + k] = vol[p] * f[p * d + 1 + k];
            }
        }
        out
    };
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(a, b)| a * b).sum::<f64>();
    // A v = −V f(0, v), b = V f(ε x, 0).
    let mut b = forces(m, eps, &vec![0.0; n * nl]);
    project(&mut b);
    let bn = dot(&b, &b).sqrt();
    let mut v = vec![0.0; n * nl];
    let mut r = b.clone();
    let mut p = r.clone();
    let mut rs = dot(&r, &r);
    let mut it = 0;
    while rs.sqrt() > tol * bn && it < max_iter {
        // Linear in p: evaluated at an amplitude of 1e-9 spacings (a CG direction has
        // the units of a force).
        let pmax = p.iter().fold(0.0f64, |a, b| a.max(b.abs()));
        let scale = 1e-9 * spacing / pmax;
        let ps: Vec<f64> = p.iter().map(|v| v * scale).collect();
        let mut ap: Vec<f64> = forces(m, 0.0, &ps).iter().map(|f| -f / scale).collect();
        project(&mut ap);
        let alpha = rs / dot(&p, &ap);
        v.iter_mut().zip(&p).for_each(|(a, b)| *a += alpha * b);
        r.iter_mut().zip(&ap).for_each(|(a, b)| *a -= alpha * b);
        let rs_new = dot(&r, &r);
        p = r.iter().zip(&p).map(|(r, p)| r + rs_new / rs * p).collect();
        rs = rs_new;
        it += 1;
    }
    forces(m, eps, &v);
    let w = m.strain_energy_density();
    let in_gauge = |p: usize| (gauge[0]..=gauge[1]).contains(&x[p * d]);
    let (mut wv, mut vv) = (0.0, 0.0);
    let (mut num, mut den) = (0.0, 0.0);
    for p in (0..n).filter(|&p| in_gauge(p)) {
        wv += w[p] * vol[p];
        vv += vol[p];
        for k in 0..nl {
            let y = x[p * d + 1 + k] - c[1 + k];
            num += y * v[p * nl + k];
            den += y * y;
        }
    }
    BarResult {
        e: 2.0 * wv / vv / (eps * eps),
        nu: -num / den / eps,
        iterations: it,
    }
}
