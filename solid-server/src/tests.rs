//! Model-level tests (the kernel tests live next to their kernels).

use crate::config::tests::example;
use crate::config::{
    BoundaryConfig, BoundaryKind, Component, Influence, IntegratorConfig, LatticeConfig,
    MaterialConfig, ModelConfig, Plane, RegionConfig, SolidConfig,
};
use crate::test_support::on_threads;
use crate::SolidError;

pub(crate) fn plate(nx: usize, ny: usize, h: f64) -> SolidConfig {
    SolidConfig {
        lattice: Some(LatticeConfig {
            x: [0.0, nx as f64 * h],
            y: [0.0, ny as f64 * h],
            z: None,
            spacing: h,
            remove: Vec::new(),
        }),
        mesh: None,
        material: material(),
        block: Vec::new(),
        model: ModelConfig {
            plane: Some(Plane::Strain),
            horizon: 3.015 * h,
            influence: Influence::One,
            partial_volume: Default::default(),
            interface: Default::default(),
            correction: Default::default(),
            fluid_in_cracks: false,
        },
        integrator: IntegratorConfig::default(),
        initial: None,
        notch: Vec::new(),
        crack_path: Vec::new(),
        boundary: Vec::new(),
        qoi: Vec::new(),
    }
}

pub(crate) fn material() -> MaterialConfig {
    MaterialConfig {
        density: 2500.0,
        bulk_modulus: 1.0e10,
        shear_modulus: 6.0e9,
        biot_coefficient: 0.8,
        critical_stretch: Some(f64::INFINITY),
        fracture_energy: None,
        random_critical_stretch: None,
        thermal_expansion: 0.0,
        reference_temperature: None,
    }
}

fn bc(
    name: &str,
    x: [f64; 2],
    y: [f64; 2],
    kind: BoundaryKind,
    comp: Option<Component>,
    rate: Option<f64>,
) -> BoundaryConfig {
    BoundaryConfig {
        name: name.into(),
        region: Some(RegionConfig {
            x,
            y,
            z: None,
            r: None,
        }),
        block: None,
        kind,
        component: comp,
        value: None,
        rate,
        table: None,
        vector: None,
        normal: None,
        pore_pressure_of: None,
    }
}

/// Deterministic pseudo-random numbers in [-0.5, 0.5).
pub(crate) fn noise(n: usize, seed: u64) -> Vec<f64> {
    let mut uniform = crate::test_support::lcg(seed);
    (0..n).map(|_| uniform() - 0.5).collect()
}

#[test]
fn example_config_builds() {
    let m = crate::test_support::model(&example()).expect("model");
    assert_eq!(m.dim(), 2);
    assert_eq!(m.num_particles(), 5000);
    assert_eq!(m.positions().len(), 10_000);
    assert_eq!(m.volumes().len(), 5000);
    assert!(m.block_ids().iter().all(|&b| b == 0));
    // Notch from (0.05, 0) to (0.05, 0.005): five rows of straddling bonds plus those
    // touching its tip.
    assert!(m.broken_bonds() > 0);
    let dt = m.stable_time_step();
    assert!(dt > 1.0e-7 && dt < 1.0e-6, "{dt}");
    let q = m.qois();
    let names: Vec<&str> = q.iter().map(|q| q.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "max_damage",
            "mean_damage",
            "broken_bonds",
            "strain_energy",
            "kinetic_energy"
        ]
    );
    assert_eq!(q[2].value, m.broken_bonds() as f64);
    assert!(q[0].value > 0.0 && q[0].value <= 1.0);
}

#[test]
fn empty_boundary_region_is_an_error() {
    let mut cfg = example();
    cfg.boundary[1].region.as_mut().expect("box").y = [0.06, 0.07];
    match crate::test_support::model(&cfg) {
        Err(SolidError::Config(e)) => assert_eq!(e.key, "boundary[1].region"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn field_length_and_non_finite_pressure_rejected() {
    let mut m = crate::test_support::model(&plate(6, 5, 1e-3)).expect("model");
    assert_eq!(
        m.set_pore_pressure(&[0.0; 3]),
        Err(SolidError::FieldLength {
            field: "pore_pressure",
            expected: 30,
            got: 3
        })
    );
    let mut p = vec![1.0; 30];
    p[7] = f64::NAN;
    assert!(matches!(
        m.set_pore_pressure(&p),
        Err(SolidError::NonFiniteField { index: 7, .. })
    ));
    assert!(matches!(
        m.advance(1.0, 0.0),
        Err(SolidError::InvalidWindow { .. })
    ));
    assert_eq!(m.advance(1.0, 1.0).expect("empty").substeps, 0);
}

#[test]
fn window_is_divided_exactly() {
    let mut cfg = plate(10, 4, 1e-3);
    cfg.boundary.push(bc(
        "pull",
        [0.0, 1e-3],
        [0.0, 4e-3],
        BoundaryKind::Displacement,
        Some(Component::X),
        Some(-1e-3),
    ));
    cfg.boundary[0].value = Some(1.0e-7);
    let mut m = crate::test_support::model(&cfg).expect("model");
    let dt = m.stable_time_step();
    let (t0, t1) = (0.3e-6, 0.3e-6 + 7.5 * dt);
    let s = m.advance(t0, t1).expect("advance");
    assert_eq!(s.substeps, 8);
    assert_eq!(m.displacement()[0], 1.0e-7 - 1e-3 * t1);
    assert_eq!(m.velocity()[0], -1e-3);
}

#[test]
fn stretched_bond_breaks_and_stays_broken_in_model() {
    // Two particles 1 mm apart, one bond (δ = 1.5 mm); left fixed, right pulled along x.
    let mut cfg = plate(2, 1, 1e-3);
    cfg.model.horizon = 1.5e-3;
    cfg.material.critical_stretch = Some(1.0e-3);
    cfg.boundary.push(bc(
        "left",
        [0.0, 1e-3],
        [0.0, 1e-3],
        BoundaryKind::Fixed,
        None,
        None,
    ));
    cfg.boundary.push(bc(
        "right",
        [1e-3, 2e-3],
        [0.0, 1e-3],
        BoundaryKind::Displacement,
        Some(Component::X),
        Some(1e-3),
    ));
    // Both boxes contain x = 1 mm exactly? Centres are at 0.5 and 1.5 mm: no overlap.
    let mut m = crate::test_support::model(&cfg).expect("model");
    assert_eq!(m.bonds().num_directed(), 2);
    // Stretch 0.9e-3 at t = 0.9 ms: intact.
    m.advance(0.0, 0.9e-3).expect("advance");
    assert_eq!(m.broken_bonds(), 0);
    assert!(
        m.force_density()[2] < 0.0,
        "stretched bond pulls the right particle back"
    );
    // Stretch 1.1e-3: breaks, both copies, in one step.
    let s = m.advance(0.9e-3, 1.1e-3).expect("advance");
    assert_eq!((s.newly_broken, m.broken_bonds()), (1, 1));
    assert_eq!(m.intact(), vec![false, false]);
    assert_eq!(m.damage(), &[1.0, 1.0]);
    // Bring the particle back to the reference position (u = 2.2e-6 − 1e-3·t → 0 at 2.2 ms).
    m.params.constraints.prescribe(2, 2.2e-6, -1e-3);
    let s = m.advance(1.1e-3, 2.2e-3).expect("advance");
    assert!(m.displacement()[2].abs() < 1e-18);
    assert_eq!((s.newly_broken, m.broken_bonds()), (0, 1));
    assert_eq!(m.intact(), vec![false, false]);
    assert_eq!(m.damage(), &[1.0, 1.0]);
    assert_eq!(m.force_density(), &[0.0; 4]);
}

#[test]
fn broken_bonds_are_always_symmetric() {
    let mut cfg = plate(30, 20, 1e-3);
    cfg.material.critical_stretch = Some(2.0e-4);
    cfg.notch.push(crate::config::NotchConfig {
        from: [0.0, 0.01],
        to: [0.008, 0.01],
    });
    cfg.boundary.push(bc(
        "bottom",
        [0.0, 0.03],
        [0.0, 2e-3],
        BoundaryKind::Fixed,
        None,
        None,
    ));
    cfg.boundary.push(bc(
        "top",
        [0.0, 0.03],
        [0.018, 0.02],
        BoundaryKind::Displacement,
        Some(Component::Y),
        Some(0.5),
    ));
    let mut m = crate::test_support::model(&cfg).expect("model");
    let notch = m.broken_bonds();
    let mut total = 0;
    for k in 0..40 {
        let dt = m.stable_time_step();
        total += m
            .advance(k as f64 * 5.0 * dt, (k + 1) as f64 * 5.0 * dt)
            .expect("advance")
            .newly_broken;
    }
    assert!(total > 0, "the test must break bonds");
    assert_eq!(m.broken_bonds(), notch + total);
    // Both directions of every bond break together.
    let bonds = m.bonds();
    for i in 0..bonds.num_particles() {
        for b in bonds.family(i) {
            let twin = bonds
                .family(b.j)
                .into_iter()
                .find(|t| t.j == i)
                .expect("twin bond");
            assert_eq!(b.intact, twin.intact, "bond {i}-{}", b.j);
            assert_eq!(b.r0.to_bits(), twin.r0.to_bits());
        }
    }
    assert_eq!(m.bonds().count_broken(), 2 * m.broken_bonds());
}

fn loaded_run() -> (Vec<u64>, Vec<u64>, u64) {
    let mut cfg = plate(40, 25, 1e-3);
    cfg.material.critical_stretch = Some(1.0e-4);
    cfg.model.influence = Influence::InverseDistance;
    cfg.integrator.damping = 1.0e4;
    cfg.boundary.push(bc(
        "left",
        [0.0, 2e-3],
        [0.0, 0.025],
        BoundaryKind::Fixed,
        None,
        None,
    ));
    cfg.boundary.push(bc(
        "right",
        [0.038, 0.04],
        [0.0, 0.025],
        BoundaryKind::Displacement,
        Some(Component::X),
        Some(2.0),
    ));
    let mut m = crate::test_support::model(&cfg).expect("model");
    let n = m.num_particles();
    let p: Vec<f64> = noise(n, 7).iter().map(|r| 1.0e6 * (1.0 + r)).collect();
    m.set_pore_pressure(&p).expect("p");
    let u0: Vec<f64> = noise(2 * n, 11).iter().map(|r| 1.0e-8 * r).collect();
    m.set_displacement(&u0).expect("u");
    let dt = m.stable_time_step();
    m.advance(0.0, 30.0 * dt).expect("advance");
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<u64>>();
    let mut out = bits(m.displacement());
    out.extend(bits(m.velocity()));
    (out, bits(m.damage()), m.broken_bonds())
}

#[test]
fn bit_identical_for_one_and_two_threads() {
    let a = on_threads(1, loaded_run);
    let b = on_threads(2, loaded_run);
    assert!(a.2 > 0, "the run should break bonds");
    assert!(a == b, "results differ between 1 and 2 threads");
}

#[test]
fn stable_step_keeps_energy_bounded() {
    for safety in [0.5, 1.0] {
        let mut cfg = plate(20, 20, 1e-3);
        cfg.integrator.safety_factor = safety;
        let mut m = crate::test_support::model(&cfg).expect("model");
        let n = m.num_particles();
        let u0: Vec<f64> = noise(2 * n, 3).iter().map(|r| 1.0e-7 * r).collect();
        m.set_displacement(&u0).expect("u");
        let e0 = m.strain_energy() + m.kinetic_energy();
        assert!(e0 > 0.0);
        let dt = m.stable_time_step();
        let mut emax: f64 = 0.0;
        for k in 0..2000 {
            let s = m
                .advance(k as f64 * dt, (k + 1) as f64 * dt)
                .expect("advance");
            assert_eq!(s.substeps, 1);
            if k % 50 == 49 {
                emax = emax.max(m.strain_energy() + m.kinetic_energy());
            }
        }
        let e1 = m.strain_energy() + m.kinetic_energy();
        // Velocity Verlet conserves a shadow energy; the measured one (v at full steps)
        // sits below it by O((ω Δt)²), large near the limit, so only bound it from below
        // loosely: there is no physical dissipation here.
        assert!(
            emax <= 1.02 * e0 && e1 >= 0.75 * e0,
            "safety {safety}: e0 {e0}, max {emax}, end {e1}"
        );
    }
}

#[test]
fn too_large_step_is_reported_as_unstable() {
    let mut m = crate::test_support::model(&plate(12, 12, 1e-3)).expect("model");
    let u0: Vec<f64> = noise(2 * 144, 5).iter().map(|r| 1.0e-7 * r).collect();
    m.set_displacement(&u0).expect("u");
    m.params.dt_stable *= 20.0;
    let dt = m.stable_time_step();
    let mut err = None;
    for k in 0..5000 {
        if let Err(e) = m.advance(k as f64 * dt, (k + 1) as f64 * dt) {
            err = Some(e);
            break;
        }
    }
    assert!(matches!(err, Some(SolidError::Unstable { .. })), "{err:?}");
}

#[test]
fn pore_pressure_expands_free_lattice() {
    for plane in [Plane::Strain, Plane::Stress] {
        let h = 1e-3;
        let (nx, ny) = (24, 24);
        let mut cfg = plate(nx, ny, h);
        cfg.model.plane = Some(plane);
        cfg.integrator.damping = 4.0e5;
        let mut m = crate::test_support::model(&cfg).expect("model");
        let p = 1.0e6;
        m.set_pore_pressure(&vec![p; nx * ny]).expect("p");
        m.advance(0.0, 3.0e-4).expect("advance");
        let expected = m.params().alpha * p / m.params().kappa;
        let delta = cfg.model.horizon;
        let (lx, ly) = (nx as f64 * h, ny as f64 * h);
        let x = m.positions();
        let mut checked = 0;
        for i in 0..nx * ny {
            let (px, py) = (x[2 * i], x[2 * i + 1]);
            let depth = px.min(lx - px).min(py).min(ly - py);
            let th = m.dilatation()[i];
            assert!(th > 0.0, "{plane:?}: particle {i} θ = {th}");
            if depth > 2.0 * delta {
                assert!(
                    (th - expected).abs() < 0.05 * expected,
                    "{plane:?}: θ {th} vs {expected}"
                );
                checked += 1;
            }
        }
        assert!(checked > 20);
        // At rest.
        assert!(m.kinetic_energy() < 1e-12 * m.strain_energy());
    }
}
