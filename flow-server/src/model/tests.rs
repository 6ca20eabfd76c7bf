//! Unit tests of the flow model: steady and transient Darcy, fluxes, factorisation reuse,
//! QoIs. Shared helpers (`base`, `config`, `bc`, `model`) are used by other test modules.

use super::*;
use crate::config::{
    BoundaryConfig, FluidConfig, InitialConfig, MeshConfig, QoiConfig, RockConfig, TimeConfig,
};
use crate::FlowConfig;
use mesh::CellKind;

/// Builds the model of `cfg` on its generated mesh (config errors first, as the binary
/// reports them).
pub(crate) fn model(cfg: &FlowConfig) -> Result<FlowModel, FlowError> {
    cfg.validate()?;
    let mesh = cfg.mesh.generate()?;
    FlowModel::new(cfg, mesh)
}

pub(crate) const K0: f64 = 1e-15;
pub(crate) const KF: f64 = 1e-11;
pub(crate) const MU: f64 = 1e-3;
pub(crate) const L: f64 = 0.1;
pub(crate) const H: f64 = 0.05;
pub(crate) const P0: f64 = 1e6;

pub(crate) fn bc(tag: &str, kind: BcKind, value: f64) -> BoundaryConfig {
    BoundaryConfig {
        tag: tag.into(),
        field: BcField::Pressure,
        kind,
        value: value.into(),
        heat_transfer_coefficient: None,
    }
}

/// A Darcy-only config on `mesh` with unit fluid and rock properties (μ = 1 Pa s,
/// k0 = 1 m², kf = 10 m², S_s = 1e-9 1/Pa), no thermal or reaction part.
pub(crate) fn base(mesh: MeshConfig, boundary: Vec<BoundaryConfig>) -> FlowConfig {
    FlowConfig {
        mesh,
        fluid: FluidConfig {
            viscosity: 1.0,
            density: 0.0,
            gravity: vec![],
        },
        rock: RockConfig {
            permeability: 1.0,
            fractured_permeability: 10.0,
            specific_storage: 1e-9,
            permeability_model: Default::default(),
            source: 0.0,
            storage_mass: Default::default(),
            biot_coefficient: 0.0,
        },
        regions: Default::default(),
        thermal: None,
        reaction: None,
        time: TimeConfig::default(),
        initial: InitialConfig::default(),
        boundary,
        qoi: vec![],
    }
}

/// [`base`] on the L × H rectangle with μ = [`MU`], k0 = [`K0`], kf = [`KF`].
pub(crate) fn config(
    cell: CellKind,
    nx: usize,
    ny: usize,
    boundary: Vec<BoundaryConfig>,
) -> FlowConfig {
    let mesh = MeshConfig::Rectangle {
        cell,
        x: [0.0, L],
        y: [0.0, H],
        nx,
        ny,
    };
    let mut c = base(mesh, boundary);
    c.fluid.viscosity = MU;
    c.rock.permeability = K0;
    c.rock.fractured_permeability = KF;
    c
}

fn left_right(cell: CellKind) -> FlowConfig {
    config(
        cell,
        8,
        5,
        vec![
            bc("left", BcKind::Dirichlet, P0),
            bc("right", BcKind::Dirichlet, 0.0),
        ],
    )
}

fn max_rel_error(m: &FlowModel, exact: impl Fn(&[f64]) -> f64, scale: f64) -> f64 {
    (0..m.mesh().num_nodes())
        .map(|i| (m.pressure()[i] - exact(m.mesh().point(i))).abs() / scale)
        .fold(0.0, f64::max)
}

fn flux_sum(m: &FlowModel) -> f64 {
    ["left", "right", "bottom", "top"]
        .iter()
        .map(|t| m.boundary_flux(t).unwrap())
        .sum()
}

#[test]
fn steady_linear_pressure_is_exact_on_tri3_and_quad4() {
    for cell in [CellKind::Tri3, CellKind::Quad4] {
        let mut m = model(&left_right(cell)).unwrap();
        let stats = m.solve_steady().unwrap();
        assert_eq!(stats.counts(), (1, 1, 1, 0, 0));
        let err = max_rel_error(&m, |x| P0 * (1.0 - x[0] / L), P0);
        assert!(err < 1e-9, "{cell:?}: {err:e}");
        // Uniform velocity k/μ Δp/L along +x.
        let v = m.darcy_velocity();
        let vx = K0 / MU * P0 / L;
        for c in 0..m.mesh().num_cells() {
            assert!(
                (v[2 * c] - vx).abs() < 1e-9 * vx && v[2 * c + 1].abs() < 1e-9 * vx,
                "{cell:?}"
            );
        }
    }
}

#[test]
fn steady_flux_balance_closes_and_matches_darcy() {
    for cell in [CellKind::Tri3, CellKind::Quad4] {
        let mut m = model(&left_right(cell)).unwrap();
        m.solve_steady().unwrap();
        let expected = K0 / MU * P0 / L * H;
        let out = m.boundary_flux("right").unwrap();
        let inn = m.boundary_flux("left").unwrap();
        assert!(
            (out - expected).abs() < 1e-10 * expected,
            "{cell:?}: {out:e} vs {expected:e}"
        );
        assert!((inn + expected).abs() < 1e-10 * expected);
        assert!(
            flux_sum(&m).abs() < 1e-12 * expected,
            "{cell:?}: {:e}",
            flux_sum(&m)
        );
        assert_eq!(m.boundary_flux("top"), Some(0.0));
        assert_eq!(m.boundary_flux("nowhere"), None);
    }
}

#[test]
fn total_flux_inflow_gives_linear_profile_with_right_slope() {
    let q = 1e-7; // m^2/s into the domain through the left side
    for cell in [CellKind::Tri3, CellKind::Quad4] {
        let cfg = config(
            cell,
            10,
            3,
            vec![
                bc("left", BcKind::TotalFlux, q),
                bc("right", BcKind::Dirichlet, 0.0),
            ],
        );
        let mut m = model(&cfg).unwrap();
        m.solve_steady().unwrap();
        let slope = q / H * MU / K0; // −dp/dx, Pa/m
        let err = max_rel_error(&m, |x| slope * (L - x[0]), slope * L);
        assert!(err < 1e-9, "{cell:?}: {err:e}");
        assert!((m.boundary_flux("right").unwrap() - q).abs() < 1e-10 * q);
        assert_eq!(m.boundary_flux("left"), Some(-q));
        assert!(flux_sum(&m).abs() < 1e-12 * q);
    }
}

#[test]
fn full_damage_scales_flux_by_kf_over_k0() {
    let mut m = model(&left_right(CellKind::Quad4)).unwrap();
    m.solve_steady().unwrap();
    let intact = m.boundary_flux("right").unwrap();
    let n = m.mesh().num_cells();
    m.set_damage(&vec![1.0; n]).unwrap();
    assert!(m.permeability().iter().all(|&k| k == KF));
    assert_eq!(m.solve_steady().unwrap().factorisations, 1);
    let damaged = m.boundary_flux("right").unwrap();
    assert!((damaged / intact - KF / K0).abs() < 1e-9 * KF / K0);
    // Clamping and errors.
    m.set_damage(&vec![7.0; n]).unwrap();
    assert!(m.permeability().iter().all(|&k| k == KF));
    assert_eq!(
        m.set_damage(&[0.0]),
        Err(FlowError::FieldLength {
            field: "damage",
            expected: n,
            got: 1
        })
    );
    let mut bad = vec![0.0; n];
    bad[3] = f64::NAN;
    assert_eq!(
        m.set_damage(&bad),
        Err(FlowError::NonFinite {
            field: "damage",
            index: 3
        })
    );
    assert!(
        m.permeability().iter().all(|&k| k == KF),
        "failed set_damage changes nothing"
    );
    // Half damage is the arithmetic blend.
    m.set_damage(&vec![0.5; n]).unwrap();
    assert!((m.mean_permeability() - 0.5 * (K0 + KF)).abs() < 1e-12 * KF);
}

#[test]
fn factorisation_is_reused_until_permeability_or_dt_changes() {
    let mut cfg = left_right(CellKind::Tri3);
    cfg.time.max_step = Some(1e-4);
    let mut m = model(&cfg).unwrap();
    let s = m.advance(0.0, 1e-3).unwrap();
    assert_eq!(s.counts(), (10, 1, 10, 0, 0));
    let s = m.advance(1e-3, 2e-3).unwrap();
    assert_eq!(s.counts(), (10, 0, 10, 0, 0));
    // Float jitter in the window bounds does not refactorise.
    let s = m.advance(0.1 + 0.2, 0.1 + 0.2 + 1e-3).unwrap();
    assert_eq!(s.factorisations, 0);
    // Same damage again: no change, no refactorisation.
    let n = m.mesh().num_cells();
    m.set_damage(&vec![0.0; n]).unwrap();
    assert_eq!(m.advance(2e-3, 3e-3).unwrap().factorisations, 0);
    // Changed damage: refactorise once.
    let mut d = vec![0.0; n];
    d[0] = 0.3;
    m.set_damage(&d).unwrap();
    assert_eq!(m.advance(3e-3, 4e-3).unwrap().factorisations, 1);
    assert_eq!(m.advance(4e-3, 5e-3).unwrap().factorisations, 0);
    // Changed Δt: refactorise once.
    assert_eq!(m.advance(5e-3, 5.05e-3).unwrap().counts(), (1, 1, 1, 0, 0));
    // Bad intervals.
    assert!(matches!(
        m.advance(1.0, 1.0),
        Err(FlowError::InvalidTime { .. })
    ));
    assert!(matches!(
        m.advance(0.0, f64::INFINITY),
        Err(FlowError::InvalidTime { .. })
    ));
}

/// erfc with fractional error < 1.2e-7 (Numerical Recipes, Chebyshev fit).
fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let poly = -z * z - 1.265_512_23
        + t * (1.000_023_68
            + t * (0.374_091_96
                + t * (0.096_784_18
                    + t * (-0.186_288_06
                        + t * (0.278_868_07
                            + t * (-1.135_203_98
                                + t * (1.488_515_87 + t * (-0.822_152_23 + t * 0.170_872_77))))))));
    let r = t * poly.exp();
    if x >= 0.0 {
        r
    } else {
        2.0 - r
    }
}

#[test]
fn transient_diffusion_matches_erfc_and_conserves_mass() {
    // Pressure step at x = 0, no flow at x = L: p = P0 erfc(x / (2 sqrt(D t))) while the
    // front is far from x = L. D = k/(μ S_s) = 1e-3 m^2/s.
    let d = K0 / (MU * 1e-9);
    let t = 0.5;
    let mut errors = vec![];
    for max_step in [1e-2, 1e-3] {
        let mut cfg = config(
            CellKind::Quad4,
            200,
            1,
            vec![bc("left", BcKind::Dirichlet, P0)],
        );
        cfg.time.max_step = Some(max_step);
        let mut m = model(&cfg).unwrap();
        m.advance(0.0, t).unwrap();
        let err = max_rel_error(&m, |x| P0 * erfc(x[0] / (2.0 * (d * t).sqrt())), P0);
        errors.push(err);
        // Monotone profile, decreasing away from the source.
        let bottom = m.mesh().boundary_nodes("bottom").unwrap();
        for w in bottom.windows(2) {
            assert!(m.pressure()[w[1] as usize] <= m.pressure()[w[0] as usize] + 1e-9 * P0);
        }
        // Last step: inflow through the left equals the storage rate.
        let inflow = -m.boundary_flux("left").unwrap();
        let c = &m.cache;
        let pat = &c.pattern;
        let p = m.pressure();
        let storage_rate: f64 = (0..m.mesh().num_nodes())
            .map(|i| {
                (pat.col_ptr[i]..pat.col_ptr[i + 1])
                    .map(|pos| c.m_full[pos] * (p[pat.row_idx[pos]] - c.p_old[pat.row_idx[pos]]))
                    .sum::<f64>()
            })
            .sum::<f64>()
            * c.last_inv_dt;
        assert!(
            (inflow - storage_rate).abs() < 1e-9 * inflow.abs(),
            "{inflow:e} vs {storage_rate:e}"
        );
        assert!(inflow > 0.0);
    }
    assert!(errors[1] < 5e-3, "{errors:?}");
    assert!(
        errors[1] < errors[0],
        "refining Δt reduces the error: {errors:?}"
    );
}

#[test]
fn transient_approaches_steady_state() {
    let mut cfg = left_right(CellKind::Quad4);
    cfg.time.max_step = Some(0.5);
    let mut m = model(&cfg).unwrap();
    let exact = |x: &[f64]| P0 * (1.0 - x[0] / L);
    let mut last = f64::INFINITY;
    for k in 0..10 {
        m.advance(f64::from(k) * 4.0, f64::from(k + 1) * 4.0)
            .unwrap();
        let e = max_rel_error(&m, exact, P0);
        assert!(e < last, "error decreases monotonically");
        last = e;
    }
    assert!(last < 1e-8, "{last:e}");
}

#[test]
fn qois_and_point_location_errors() {
    let mut cfg = left_right(CellKind::Quad4);
    cfg.qoi = vec![
        QoiConfig::BoundaryFlux {
            name: "q_right".into(),
            tag: "right".into(),
        },
        QoiConfig::PointPressure {
            name: "p_mid".into(),
            point: vec![0.025, 0.0123],
        },
        QoiConfig::BoundaryMeanPressure {
            name: "p_bottom".into(),
            tag: "bottom".into(),
        },
        QoiConfig::BoundaryFlux {
            name: "q_top".into(),
            tag: "top".into(),
        },
    ];
    let mut m = model(&cfg).unwrap();
    m.solve_steady().unwrap();
    let q = m.qois();
    let names: Vec<_> = q.iter().map(|q| q.name.as_str()).collect();
    assert_eq!(
        names,
        ["q_right", "p_mid", "p_bottom", "q_top", "mean_permeability"]
    );
    let units: Vec<_> = q.iter().map(|q| q.unit.as_str()).collect();
    assert_eq!(units, ["m^2/s", "Pa", "Pa", "m^2/s", "m^2"]);
    assert!((q[0].value - K0 / MU * P0 / L * H).abs() < 1e-10 * q[0].value);
    assert!((q[1].value - 0.75 * P0).abs() < 1e-9 * P0);
    assert!((q[2].value - 0.5 * P0).abs() < 1e-9 * P0);
    assert_eq!(q[3].value, 0.0);
    assert_eq!(q[4].value, K0);

    cfg.qoi[1] = QoiConfig::PointPressure {
        name: "p_out".into(),
        point: vec![0.2, 0.01],
    };
    match model(&cfg) {
        Err(FlowError::Config(e)) => assert_eq!(e.key, "qoi[1].point", "{e}"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn corner_nodes_belong_to_the_first_dirichlet_boundary() {
    // bottom listed first: its corners take its value and its reactions.
    let cfg = config(
        CellKind::Quad4,
        4,
        4,
        vec![
            bc("bottom", BcKind::Dirichlet, P0),
            bc("left", BcKind::Dirichlet, 0.0),
        ],
    );
    let mut m = model(&cfg).unwrap();
    assert_eq!(m.pressure()[0], P0);
    m.solve_steady().unwrap();
    let total = m.boundary_flux("bottom").unwrap() + m.boundary_flux("left").unwrap();
    assert!(total.abs() < 1e-12 * m.boundary_flux("left").unwrap().abs());
    assert!(m.boundary_flux("left").unwrap() > 0.0);
}

#[test]
fn steady_needs_a_dirichlet_boundary() {
    let cfg = config(
        CellKind::Quad4,
        2,
        2,
        vec![bc("left", BcKind::TotalFlux, 1e-7)],
    );
    let mut m = model(&cfg).unwrap();
    assert!(matches!(m.solve_steady(), Err(FlowError::Solve { .. })));
    // Transient with storage is well posed: pressure rises.
    m.advance(0.0, 1.0).unwrap();
    assert!(m.pressure().iter().all(|&p| p > 0.0));
}

#[test]
fn results_are_bit_identical_across_runs() {
    let run = || {
        let mut cfg = left_right(CellKind::Tri3);
        cfg.time.max_step = Some(1e-3);
        let mut m = model(&cfg).unwrap();
        m.advance(0.0, 1e-2).unwrap();
        m.pressure().to_vec()
    };
    assert_eq!(run(), run());
}

#[test]
fn mesh_dependent_config_problems_are_config_errors_at_construction() {
    let key = |cfg: &FlowConfig| match model(cfg) {
        Err(FlowError::Config(e)) => e.key,
        other => panic!("{other:?}"),
    };
    // Storage only in a region override that sets it to 0 everywhere, no Dirichlet: the
    // table alone looks fine, the mesh makes the pressure undetermined.
    let mut cfg = config(
        CellKind::Quad4,
        4,
        2,
        vec![bc("left", BcKind::TotalFlux, 1e-7)],
    );
    cfg.validate().unwrap();
    cfg.regions.insert(
        "domain".into(),
        crate::config::RegionConfig {
            specific_storage: Some(0.0),
            ..Default::default()
        },
    );
    cfg.validate().unwrap();
    assert_eq!(key(&cfg), "boundary");
    // Tags of a layered mesh are known only from the mesh.
    let layered = MeshConfig::LayeredRectangle {
        cell: CellKind::Quad4,
        x: [0.0, 1.0],
        y0: 0.0,
        nx: 2,
        layers: vec![crate::config::LayerConfig {
            name: "rock".into(),
            thickness: 1.0,
            cells: 2,
        }],
    };
    let mut cfg = base(layered, vec![bc("nowhere", BcKind::Dirichlet, 0.0)]);
    cfg.validate().unwrap();
    assert_eq!(key(&cfg), "boundary[0].tag");
    cfg.boundary[0].tag = "left".into();
    cfg.qoi = vec![QoiConfig::BoundaryMeanPressure {
        name: "p".into(),
        tag: "nowhere".into(),
    }];
    assert_eq!(key(&cfg), "qoi[0].tag");
    cfg.qoi = vec![QoiConfig::PointPressure {
        name: "p".into(),
        point: vec![5.0, 0.5],
    }];
    assert_eq!(key(&cfg), "qoi[0].point");
    cfg.qoi.clear();
    cfg.regions.insert("salt".into(), Default::default());
    assert_eq!(key(&cfg), "regions.salt");
}

/// An injected conductive layer under a seal of negligible conductivity: with the
/// consistent storage mass the seal's nodes undershoot (they follow the layer's rate
/// through the off-diagonal mass), with the lumped one they stay at the initial
/// pressure; late, both give the layer the same pressures (the seal itself takes
/// 10^9 s to reach its steady state).
#[test]
fn lumped_storage_keeps_a_seal_beside_an_injected_layer_from_undershooting() {
    let text = |mass: &str| {
        format!(
            r#"
[mesh]
generator = "layered_rectangle"
cell = "quad4"
x = [0.0, 100.0]
y0 = 0.0
nx = 10
layers = [{{ name = "aquifer", thickness = 20.0, cells = 4 }}, {{ name = "seal", thickness = 20.0, cells = 4 }}]

[fluid]
viscosity = 1.0e-3

[rock]
permeability = 1.0e-20
fractured_permeability = 1.0e-20
specific_storage = 1.0e-10
storage_mass = "{mass}"

[regions.aquifer]
permeability = 1.0e-12
source = 1.0e-7

[[boundary]]
tag = "right"
kind = "dirichlet"
value = 0.0
"#
        )
    };
    let seal_min = |m: &FlowModel| {
        let mesh = m.mesh();
        (0..mesh.num_nodes())
            .filter(|&n| mesh.point(n)[1] > 22.0)
            .map(|n| m.pressure()[n])
            .fold(f64::INFINITY, f64::min)
    };
    let mut finals = Vec::new();
    for mass in ["consistent", "lumped"] {
        let cfg = FlowConfig::from_toml_str(&text(mass)).unwrap();
        let mut m = model(&cfg).unwrap();
        m.advance(0.0, 100.0).unwrap();
        let p_max = m.pressure().iter().copied().fold(0.0, f64::max);
        let low = seal_min(&m);
        if mass == "consistent" {
            assert!(low < -0.05 * p_max, "consistent: {low} against {p_max}");
        } else {
            assert!(low >= -1e-9 * p_max, "lumped: {low} against {p_max}");
        }
        // Late: the layer's steady state, whatever the mass.
        m.advance(100.0, 1.0e6).unwrap();
        let mesh = m.mesh();
        let layer: Vec<f64> = (0..mesh.num_nodes())
            .filter(|&n| mesh.point(n)[1] < 20.0)
            .map(|n| m.pressure()[n])
            .collect();
        finals.push(layer);
    }
    let scale = finals[0].iter().copied().fold(0.0, f64::max);
    for (a, b) in finals[0].iter().zip(&finals[1]) {
        assert!((a - b).abs() < 1e-4 * scale, "{a} {b}");
    }
}
