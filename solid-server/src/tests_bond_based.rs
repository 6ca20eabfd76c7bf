//! The bond-based force model ([`ForceModel::BondBased`], the `solid-server-pmb` build)
//! against LPS: where the material has the bond-based Poisson ratio the two are the same
//! model (the LPS dilatation terms cancel: κ = c_d μ / d²), for any displacement.

use crate::config::{Correction, Plane, SolidConfig};
use crate::kernel::ForceModel;
use crate::tests::{noise, plate};
use crate::SolidModel;

/// Forces of `model` under the displacement `u` and pore pressure `p`.
fn forces(cfg: &SolidConfig, model: ForceModel, u: &[f64], p: f64) -> (Vec<f64>, f64) {
    let mut m = SolidModel::with_force_model(cfg, None, model).expect("model");
    m.set_displacement(u).expect("u");
    m.set_pore_pressure(&vec![p; m.num_particles()]).expect("p");
    m.evaluate_forces();
    (m.internal_force_density(), m.strain_energy())
}

fn max_abs(a: &[f64]) -> f64 {
    a.iter().fold(0.0, |m, v| m.max(v.abs()))
}

/// Every configuration the check runs on: 2D plane strain and stress, and 3D.
fn configs() -> Vec<(String, SolidConfig)> {
    let h = 1e-3;
    let mut out = Vec::new();
    for plane in [Plane::Strain, Plane::Stress] {
        let mut cfg = plate(12, 10, h);
        cfg.model.plane = Some(plane);
        cfg.model.correction = Correction::None;
        out.push((format!("{plane:?}"), cfg));
    }
    let mut cube = plate(8, 7, h);
    cube.lattice.as_mut().unwrap().z = Some([0.0, 6.0 * h]);
    cube.model.plane = None;
    cube.model.correction = Correction::None;
    out.push(("3D".into(), cube));
    out
}

#[test]
fn bond_based_is_lps_at_the_bond_based_poisson_ratio() {
    for (name, mut cfg) in configs() {
        let dim = if cfg.model.plane.is_some() { 2 } else { 3 };
        // ν at which the LPS dilatation terms cancel: K = 5μ/3 (3D and plane strain),
        // κ' = 2μ in plane stress (9Kμ/(3K + 4μ) = 2μ: K = 8μ/3).
        let mu = 6.0e9;
        cfg.material.shear_modulus = mu;
        cfg.material.bulk_modulus = if cfg.model.plane == Some(Plane::Stress) {
            8.0 * mu / 3.0
        } else {
            5.0 * mu / 3.0
        };
        let n = SolidModel::new(&cfg, None).expect("model").num_particles();
        let u: Vec<f64> = noise(n * dim, 7).iter().map(|v| 1e-6 * v).collect();
        let (f_lps, w_lps) = forces(&cfg, ForceModel::Lps, &u, 2.0e6);
        let (f_bb, w_bb) = forces(&cfg, ForceModel::BondBased, &u, 2.0e6);
        let diff: Vec<f64> = f_lps.iter().zip(&f_bb).map(|(a, b)| a - b).collect();
        assert!(
            max_abs(&diff) < 1e-9 * max_abs(&f_lps),
            "{name}: forces differ by {} of {}",
            max_abs(&diff),
            max_abs(&f_lps)
        );
        assert!(
            (w_lps - w_bb).abs() < 1e-7 * w_lps,
            "{name}: energy {w_lps} vs {w_bb}"
        );
    }
}

#[test]
fn bond_based_keeps_the_bulk_modulus_and_fixes_the_shear_modulus() {
    for (name, mut cfg) in configs() {
        let dim = if cfg.model.plane.is_some() { 2 } else { 3 };
        let n = SolidModel::new(&cfg, None).expect("model").num_particles();
        let u: Vec<f64> = noise(n * dim, 11).iter().map(|v| 1e-6 * v).collect();
        // The given shear modulus does not enter a bond-based model.
        let (f1, _) = forces(&cfg, ForceModel::BondBased, &u, 0.0);
        cfg.material.shear_modulus *= 0.5;
        let (f2, _) = forces(&cfg, ForceModel::BondBased, &u, 0.0);
        assert_eq!(f1, f2, "{name}");
        // An isotropic stretch ε: e = ε|ξ| on every bond, so W = c_d μ_b ε²/2 = κ (dε)²/2
        // exactly at every particle with a full family.
        let m = SolidModel::with_force_model(&cfg, None, ForceModel::BondBased).expect("model");
        let kappa = m.params().kappa;
        let eps = 1e-4;
        let u: Vec<f64> = m.positions().iter().map(|x| eps * x).collect();
        let mut m = m;
        m.set_displacement(&u).expect("u");
        let w = m.strain_energy_density();
        let exact = 0.5 * kappa * (dim as f64 * eps).powi(2);
        let w_max = w.iter().fold(0.0f64, |a, b| a.max(*b));
        // The largest density is an interior particle's; the small-strain energy of the
        // deformed bond length differs from ε|ξ| at O(ε).
        assert!(
            ((w_max - exact) / exact).abs() < 1e-3,
            "{name}: W {w_max} vs κ(dε)²/2 = {exact}"
        );
        let derived = m.derived();
        assert!(
            derived.iter().any(|d| d.name == "bond_based_shear_modulus"),
            "{name}: {derived:?}"
        );
    }
}
