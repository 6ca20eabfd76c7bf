//! Critical bond stretch from the fracture energy G0 by energy equivalence: G0 equals the
//! work needed to break every bond crossing a unit area of crack surface, with the
//! bond-based (constant micromodulus) energy `w = c s0² ξ / 2` per bond.
//!
//! - 3D (Silling & Askari 2005, Comput. Struct. 83:1526): `G0 = π c s0² δ⁵ / 10` with
//!   `c = 18 K / (π δ⁴)`, hence **`s0 = √(5 G0 / (9 K δ))`**.
//! - 2D plane stress (Ha & Bobaru 2010, Int. J. Fract. 162:229): per unit thickness h,
//!   `G0 = h c s0² δ⁴ / 4` with `c = 9 E / (π h δ³)`, hence **`s0 = √(4π G0 / (9 E δ))`**.
//! - 2D plane strain: same integral with the plane-strain bond-based micromodulus
//!   `c = 48 E / (5π h δ³)` (ν = 1/4), hence **`s0 = √(5π G0 / (12 E δ))`**. This is our
//!   derivation by the same route as Ha & Bobaru's plane-stress result (I found no primary
//!   source to cite); equivalently `s0 = √(π G0 / (3 κ δ))` with the 2D bulk modulus κ,
//!   which reproduces both 2D formulas at their bond-based Poisson ratios.
//!
//! E is computed from the given moduli, `E = 9Kμ/(3K + μ)`; the bond-based formulas are
//! exact only at the bond-based Poisson ratio (1/4 in 3D and plane strain, 1/3 in plane
//! stress) and are the customary approximation otherwise (the LPS material keeps its own ν).

/// Critical stretch s0 from fracture energy `fracture_energy` (G0, J/m²), bulk and shear
/// moduli (Pa) and horizon δ (m); `dim` is 2 or 3, `plane_stress` only matters in 2D.
/// See the module docs for the formulas and sources. Panics on `dim ∉ {2, 3}`.
pub fn critical_stretch_from_energy(
    dim: usize,
    plane_stress: bool,
    fracture_energy: f64,
    bulk_modulus: f64,
    shear_modulus: f64,
    horizon: f64,
) -> f64 {
    let (g0, k, mu, d) = (fracture_energy, bulk_modulus, shear_modulus, horizon);
    match dim {
        3 => (5.0 * g0 / (9.0 * k * d)).sqrt(),
        2 => {
            let e = 9.0 * k * mu / (3.0 * k + mu);
            let pi = std::f64::consts::PI;
            if plane_stress {
                (4.0 * pi * g0 / (9.0 * e * d)).sqrt()
            } else {
                (5.0 * pi * g0 / (12.0 * e * d)).sqrt()
            }
        }
        _ => panic!("dim must be 2 or 3"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_computed_values() {
        // E = 10 GPa, ν = 1/4: K = 6.667 GPa, μ = 4 GPa; G0 = 50 J/m², δ = 1 mm.
        let (k, mu) = (1.0e10 / 1.5, 4.0e9);
        let rel = |a: f64, b: f64| ((a - b) / b).abs();
        let s3 = critical_stretch_from_energy(3, false, 50.0, k, mu, 1e-3);
        assert!(rel(s3, 0.0020412414523193153) < 1e-14, "{s3}");
        let ps = critical_stretch_from_energy(2, true, 50.0, k, mu, 1e-3);
        assert!(rel(ps, 0.002642218198404007) < 1e-14, "{ps}");
        let pe = critical_stretch_from_energy(2, false, 50.0, k, mu, 1e-3);
        assert!(rel(pe, 0.0025583167698662213) < 1e-14, "{pe}");
        // κ form of the 2D formulas at their bond-based Poisson ratios.
        let pi = std::f64::consts::PI;
        let kappa_strain = k + mu / 3.0; // ν = 1/4
        assert!(rel(pe, (pi * 50.0 / (3.0 * kappa_strain * 1e-3)).sqrt()) < 1e-14);
        let (e, nu) = (1.0e10, 1.0 / 3.0);
        let (k3, mu3) = (e / (3.0 * (1.0 - 2.0 * nu)), e / (2.0 * (1.0 + nu)));
        let kappa_stress = 9.0 * k3 * mu3 / (3.0 * k3 + 4.0 * mu3);
        let ps3 = critical_stretch_from_energy(2, true, 50.0, k3, mu3, 1e-3);
        assert!(rel(ps3, (pi * 50.0 / (3.0 * kappa_stress * 1e-3)).sqrt()) < 1e-14);
        // Scaling: s0 ∝ √(G0/δ).
        let s3b = critical_stretch_from_energy(3, false, 200.0, k, mu, 1e-3);
        assert!(rel(s3b, 2.0 * s3) < 1e-14);
    }
}
