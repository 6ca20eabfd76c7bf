//! Verification tests against analytic solutions: observed convergence orders under mesh
//! refinement (log-log slope over ≥ 3 meshes), conservation, the Newton Jacobian against
//! finite differences, Frank-Kamenetskii criticality and step control.

use crate::bc::Value;
use crate::chemistry::GAS_CONSTANT;
use crate::config::*;
use crate::model::tests::{base, bc, model};
use crate::newton::Field;
use crate::FlowModel;
use mesh::{shape, CellKind, MAX_DIM, MAX_NODES_PER_CELL};

fn rect(cell: CellKind, x: [f64; 2], y: [f64; 2], nx: usize, ny: usize) -> MeshConfig {
    MeshConfig::Rectangle { cell, x, y, nx, ny }
}

/// L2 norm of `u_h − exact` over the mesh (cell quadrature), for a nodal field `u`.
pub(crate) fn l2_error(m: &FlowModel, u: &[f64], exact: &dyn Fn(&[f64]) -> f64) -> f64 {
    let mesh = m.mesh();
    let kind = mesh.kind;
    let npc = kind.nodes_per_cell();
    let mut coords = [0.0; MAX_NODES_PER_CELL * MAX_DIM];
    let mut g = [0.0; MAX_NODES_PER_CELL * MAX_DIM];
    let mut n = [0.0; MAX_NODES_PER_CELL];
    let mut sum = 0.0;
    for c in 0..mesh.num_cells() {
        mesh.cell_coords(c, &mut coords);
        for (xi, w) in shape::quadrature(kind) {
            let det = shape::physical_gradients(kind, &coords, xi, &mut g);
            shape::values(kind, xi, &mut n);
            let x = shape::map_point(kind, &coords, xi);
            let uh: f64 = (0..npc)
                .map(|a| n[a] * u[mesh.cell_nodes(c)[a] as usize])
                .sum();
            sum += w * det * (uh - exact(&x[..mesh.dim])).powi(2);
        }
    }
    sum.sqrt()
}

/// Least-squares slope of log(err) against log(h).
pub(crate) fn slope(h: &[f64], e: &[f64]) -> f64 {
    let n = h.len() as f64;
    let (lx, ly): (Vec<f64>, Vec<f64>) = h.iter().zip(e).map(|(h, e)| (h.ln(), e.ln())).unzip();
    let (mx, my) = (lx.iter().sum::<f64>() / n, ly.iter().sum::<f64>() / n);
    let sxy: f64 = lx.iter().zip(&ly).map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = lx.iter().map(|x| (x - mx).powi(2)).sum();
    sxy / sxx
}

fn all_tags_flux(m: &FlowModel) -> f64 {
    m.mesh()
        .boundary_names()
        .iter()
        .map(|t| m.boundary_flux(t).unwrap())
        .sum()
}

#[test]
fn steady_1d_darcy_with_source_converges_at_order_2_and_conserves() {
    // −p'' = q on [0, 1], p(0) = p(1) = 0: p = q x (1 − x) / 2 (k/μ = 1).
    let q = 3.0;
    let exact = |x: &[f64]| 0.5 * q * x[0] * (1.0 - x[0]);
    for cell in [CellKind::Tri3, CellKind::Quad4] {
        let (mut hs, mut es) = (vec![], vec![]);
        for nx in [4, 8, 16, 32] {
            let mut cfg = base(
                rect(cell, [0.0, 1.0], [0.0, 0.1], nx, 2),
                vec![
                    bc("left", BcKind::Dirichlet, 0.0),
                    bc("right", BcKind::Dirichlet, 0.0),
                ],
            );
            cfg.rock.source = q;
            let mut m = model(&cfg).unwrap();
            m.solve_steady().unwrap();
            hs.push(1.0 / nx as f64);
            es.push(l2_error(&m, m.pressure(), &exact));
            // Conservation: outflow = total source, to round-off.
            let total = q * 0.1;
            let bal = (all_tags_flux(&m) - total).abs() / total;
            assert!(bal < 1e-10, "{cell:?} nx {nx}: {bal:e}");
        }
        let s = slope(&hs, &es);
        eprintln!("1D source {cell:?}: L2 errors {es:?}, order {s:.3}");
        assert!(s > 1.9 && s < 2.1, "{cell:?}: order {s}");
    }
}

#[test]
fn manufactured_2d_solution_converges_at_order_2() {
    // p = sin(πx) sin(πy) on the unit square, p = 0 on the boundary, q = 2π² p.
    use std::f64::consts::PI;
    let exact = |x: &[f64]| (PI * x[0]).sin() * (PI * x[1]).sin();
    for cell in [CellKind::Tri3, CellKind::Quad4] {
        let (mut hs, mut es) = (vec![], vec![]);
        for n in [8, 16, 32] {
            let cfg = base(
                rect(cell, [0.0, 1.0], [0.0, 1.0], n, n),
                ["left", "right", "bottom", "top"]
                    .iter()
                    .map(|t| bc(t, BcKind::Dirichlet, 0.0))
                    .collect(),
            );
            let mut m = model(&cfg).unwrap();
            m.set_source_density(&|x| 2.0 * PI * PI * exact(x));
            m.solve_steady().unwrap();
            hs.push(1.0 / n as f64);
            es.push(l2_error(&m, m.pressure(), &exact));
        }
        let s = slope(&hs, &es);
        eprintln!("2D MMS {cell:?}: L2 errors {es:?}, order {s:.3}");
        assert!(s > 1.9, "{cell:?}: order {s}");
    }
}

fn boxm(cell: CellKind, nx: usize, ny: usize, nz: usize) -> MeshConfig {
    MeshConfig::Box {
        cell,
        x: [0.0, 1.0],
        y: [0.0, 0.5],
        z: [0.0, 0.25],
        nx,
        ny,
        nz,
    }
}

#[test]
fn steady_3d_linear_is_exact_quadratic_converges_and_conserves() {
    for cell in [CellKind::Tet4, CellKind::Hex8] {
        // Linear: p = 1 − x, exact to round-off; flux k/μ Δp/L × area.
        let cfg = base(
            boxm(cell, 3, 2, 2),
            vec![
                bc("left", BcKind::Dirichlet, 1.0),
                bc("right", BcKind::Dirichlet, 0.0),
            ],
        );
        let mut m = model(&cfg).unwrap();
        m.solve_steady().unwrap();
        for i in 0..m.mesh().num_nodes() {
            let x = m.mesh().point(i)[0];
            assert!((m.pressure()[i] - (1.0 - x)).abs() < 1e-12, "{cell:?}");
        }
        let q = m.boundary_flux("right").unwrap();
        assert!((q - 0.125).abs() < 1e-12, "{cell:?}: {q}");
        assert!(all_tags_flux(&m).abs() < 1e-12 * q);
        let v = m.darcy_velocity();
        assert!((v[0] - 1.0).abs() < 1e-12 && v[1].abs() < 1e-12 && v[2].abs() < 1e-12);

        // Quadratic with a source: order 2; flux balance closes.
        let src = 2.0;
        let (mut hs, mut es) = (vec![], vec![]);
        for nx in [4, 8, 16] {
            let mut cfg = base(
                boxm(cell, nx, 2, 1),
                vec![
                    bc("left", BcKind::Dirichlet, 0.0),
                    bc("right", BcKind::Dirichlet, 0.0),
                ],
            );
            cfg.rock.source = src;
            let mut m = model(&cfg).unwrap();
            m.solve_steady().unwrap();
            hs.push(1.0 / nx as f64);
            es.push(l2_error(&m, m.pressure(), &|x| {
                0.5 * src * x[0] * (1.0 - x[0])
            }));
            let total = src * 0.125;
            let bal = (all_tags_flux(&m) - total).abs() / total;
            assert!(bal < 1e-10, "{cell:?}: {bal:e}");
        }
        let s = slope(&hs, &es);
        eprintln!("3D source {cell:?}: L2 errors {es:?}, order {s:.3}");
        assert!(s > 1.8, "{cell:?}: order {s}");
    }
}

#[test]
fn thiem_radial_flow_converges_and_gives_the_well_flux() {
    let (rw, re, pw, pe) = (0.1, 1.0, 1.0e6, 0.0);
    let exact = |x: &[f64]| {
        let r = (x[0] * x[0] + x[1] * x[1]).sqrt();
        pw + (pe - pw) * (r / rw).ln() / (re / rw).ln()
    };
    let q_exact = 2.0 * std::f64::consts::PI * (pw - pe) / (re / rw).ln() / 4.0;
    for cell in [CellKind::Tri3, CellKind::Quad4] {
        let (mut hs, mut es, mut qs) = (vec![], vec![], vec![]);
        for n in [8, 16, 32] {
            let cfg = base(
                MeshConfig::QuarterAnnulus {
                    cell,
                    r_inner: rw,
                    r_outer: re,
                    n_radial: n,
                    n_angular: n,
                    radial_grading: None,
                    radial_ratio: None,
                },
                vec![
                    bc("inner", BcKind::Dirichlet, pw),
                    bc("outer", BcKind::Dirichlet, pe),
                ],
            );
            let mut m = model(&cfg).unwrap();
            m.solve_steady().unwrap();
            hs.push(1.0 / n as f64);
            es.push(l2_error(&m, m.pressure(), &exact));
            let q_in = -m.boundary_flux("inner").unwrap();
            qs.push((q_in - q_exact).abs() / q_exact);
            assert!(all_tags_flux(&m).abs() < 1e-10 * q_exact);
        }
        let s = slope(&hs, &es);
        let sq = slope(&hs, &qs);
        eprintln!("Thiem {cell:?}: L2 {es:?} order {s:.3}; flux rel. errors {qs:?} order {sq:.3}");
        assert!(s > 1.8, "{cell:?}: order {s}");
        assert!(qs[2] < qs[1] && qs[1] < qs[0] && qs[2] < 1e-2, "{qs:?}");
    }
}

fn thermal_cfg(nx: usize, length: f64) -> FlowConfig {
    let mut cfg = base(
        rect(CellKind::Quad4, [0.0, length], [0.0, 0.1 * length], nx, 1),
        vec![],
    );
    cfg.thermal = Some(ThermalConfig {
        density: 1.0,
        heat_capacity: 1.0,
        conductivity: 1.0,
        heat_source: None,
    });
    cfg.initial.temperature = Some(300.0);
    cfg
}

/// erf via erfc with fractional error < 1.2e-7 (Numerical Recipes).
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
fn transient_heat_conduction_matches_erf_with_first_order_in_time() {
    // T = T1 + (T0 − T1) erf(x / (2 sqrt(D t))), D = κ/(ρ C_p) = 1.
    let (t0, t1, t_end): (f64, f64, f64) = (300.0, 400.0, 0.01);
    let exact = |x: &[f64]| t1 + (t0 - t1) * (1.0 - erfc(x[0] / (2.0 * t_end.sqrt())));
    let (mut dts, mut es) = (vec![], vec![]);
    for n in [8, 16, 32] {
        let mut cfg = thermal_cfg(400, 1.0);
        cfg.boundary = vec![BoundaryConfig {
            field: BcField::Temperature,
            ..bc("left", BcKind::Dirichlet, t1)
        }];
        cfg.time.max_step = Some(t_end / n as f64);
        let mut m = model(&cfg).unwrap();
        let s = m.advance(0.0, t_end).unwrap();
        assert_eq!(s.substeps, n);
        assert_eq!(s.rejected_steps, 0);
        assert_eq!(
            s.newton_iterations, n,
            "linear: one Newton iteration per step"
        );
        dts.push(t_end / n as f64);
        es.push(l2_error(&m, m.temperature().unwrap(), &exact));
        // p stays 0, heat enters through the left: heat flux out of `left` < 0.
        assert!(m.pressure().iter().all(|&p| p == 0.0));
    }
    let s = slope(&dts, &es);
    eprintln!("erf heat: L2 errors {es:?}, order in dt {s:.3}");
    assert!(s > 0.9, "order {s}");
}

/// Frank-Kamenetskii slab: half-width 1 (symmetry at x = 0, wall T_w = 1000 K at x = 1),
/// ρ = C_p = κ = 1 (τ = t), E/(R T_w) = `e_ratio`, B = q̇ E/(C_p R T_w²) = `b`. First order
/// (n = 1) with B = 1e4, so that X changes by < 1e-3 before ignition (no feedback, as n = 0
/// would give) but the reaction still ends when X is used up after a runaway (n = 0 would
/// let X and T run off to infinity).
fn fk_cfg(delta: f64, e_ratio: f64, b: f64) -> (FlowConfig, f64) {
    let tw = 1000.0;
    let e = e_ratio * GAS_CONSTANT * tw;
    let scale = GAS_CONSTANT * tw * tw / e; // K per FK unit θ
    let qdot = b * scale;
    let a = delta * e_ratio.exp() / b;
    let order = 1.0;
    let mut cfg = thermal_cfg(40, 1.0);
    cfg.initial.temperature = Some(tw);
    cfg.boundary = vec![BoundaryConfig {
        field: BcField::Temperature,
        ..bc("right", BcKind::Dirichlet, tw)
    }];
    cfg.reaction = Some(ReactionConfig {
        prefactor: a,
        activation_energy: e,
        pressure_exponent: 0.0,
        reference_pressure: 1e5,
        order,
        coefficient_a: 0.0,
        exponent_m: 0.0,
        heat_of_reaction: qdot,
        gas_generation: 0.0,
        depletion_scale: None,
    });
    (cfg, scale)
}

fn theta_max(m: &FlowModel, scale: f64) -> f64 {
    (m.temperature()
        .unwrap()
        .iter()
        .copied()
        .fold(f64::MIN, f64::max)
        - 1000.0)
        / scale
}

#[test]
fn frank_kamenetskii_subcritical_settles_supercritical_runs_away() {
    // δ = 0.7 < δc = 0.878: steady θ_max ≈ 0.56 (FK: δ = 2 e^{−θm} arccosh²(e^{θm/2})).
    let (mut cfg, scale) = fk_cfg(0.7, 25.0, 1e4);
    cfg.time.max_step = Some(0.05);
    let mut m = model(&cfg).unwrap();
    let mut last = 0.0;
    for k in 0..8 {
        m.advance(f64::from(k), f64::from(k + 1)).unwrap();
        let th = theta_max(&m, scale);
        if k == 7 {
            assert!((th - last).abs() < 1e-3, "settled: {last} → {th}");
        }
        last = th;
    }
    eprintln!("FK δ = 0.7: θ_max = {last:.4}");
    assert!(last > 0.45 && last < 0.65, "θ_max = {last}");
    let q = m.qois();
    assert_eq!(q[1].name, MAX_TEMPERATURE);
    assert_eq!(q[2].name, MEAN_CONVERSION);
    assert!(q[2].value > 0.0 && q[2].value < 0.01, "{}", q[2].value);
    // δ = 1.0 > δc: runaway, criterion θ_max > 10 (T rise > 10 R T_w²/E) within τ = 20.
    let (mut cfg, scale) = fk_cfg(1.0, 25.0, 1e4);
    cfg.time.max_step = Some(0.05);
    let mut m = model(&cfg).unwrap();
    let mut t_run = None;
    for k in 0..200 {
        let (a, b) = (f64::from(k) * 0.1, f64::from(k + 1) * 0.1);
        m.advance(a, b).unwrap();
        if theta_max(&m, scale) > 10.0 {
            t_run = Some(b);
            break;
        }
    }
    eprintln!("FK δ = 1.0: runaway (θ > 10) at τ = {t_run:?}");
    assert!(t_run.is_some(), "δ = 1 must run away");
}

#[test]
fn runaway_needs_step_cuts_and_lands_on_the_window_end() {
    // First order (X → 0 ends the reaction), δ = 3: ignition inside one window of τ = 3
    // tried as a single step.
    let (cfg, _) = fk_cfg(3.0, 20.0, 100.0);
    let mut m = model(&cfg).unwrap();
    let s = m.advance(0.0, 3.0).unwrap();
    eprintln!("runaway window: {s:?}");
    assert!(s.rejected_steps > 0, "{s:?}");
    assert!(s.substeps > 1);
    assert_eq!(m.time(), 3.0);
    let x = m.mass_fraction().unwrap();
    assert!(x.iter().all(|&x| (-1e-6..=1.0 + 1e-6).contains(&x)));
    let conv = m
        .qois()
        .iter()
        .find(|q| q.name == MEAN_CONVERSION)
        .unwrap()
        .value;
    assert!(conv > 0.5, "burnt: {conv}");
    assert!(m.temperature().unwrap().iter().all(|t| t.is_finite()));
    // A min_step that forbids cutting fails naming time and Δt.
    let (mut cfg, _) = fk_cfg(3.0, 20.0, 100.0);
    cfg.time.min_step = Some(1.0);
    cfg.time.max_newton_iterations = Some(2);
    let mut m = model(&cfg).unwrap();
    match m.advance(0.0, 3.0) {
        Err(crate::FlowError::StepFailed { time, dt, .. }) => {
            assert!(time >= 0.0 && dt > 0.0)
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn newton_jacobian_matches_finite_differences() {
    let mut cfg = thermal_cfg(3, 1.0);
    if let MeshConfig::Rectangle { ny, y, .. } = &mut cfg.mesh {
        *ny = 2;
        *y = [0.0, 0.7];
    }
    cfg.fluid.density = 800.0;
    cfg.fluid.gravity = vec![0.3, -9.81];
    cfg.rock.permeability = 1e-12;
    cfg.rock.specific_storage = 1e-9;
    cfg.fluid.viscosity = 1e-3;
    cfg.reaction = Some(ReactionConfig {
        prefactor: 1e6,
        activation_energy: 6e4,
        pressure_exponent: 0.8,
        reference_pressure: 1e5,
        order: 1.5,
        coefficient_a: 0.5,
        exponent_m: 1.2,
        heat_of_reaction: 1e5,
        gas_generation: 0.3,
        depletion_scale: None,
    });
    cfg.boundary = vec![
        bc("left", BcKind::TotalFlux, 1e-6),
        BoundaryConfig {
            field: BcField::Temperature,
            heat_transfer_coefficient: Some(25.0),
            ..bc("top", BcKind::Robin, 350.0)
        },
    ];
    let mut m = model(&cfg).unwrap();
    let nn = m.mesh().num_nodes();
    // Deterministic pseudo-random states.
    let mut seed = 12345u64;
    let mut rnd = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    {
        for i in 0..nn {
            *m.coupled_unknown(i) = 1e5 + 4e5 * rnd();
            *m.coupled_unknown(nn + i) = 500.0 + 200.0 * rnd();
            *m.coupled_unknown(2 * nn + i) = 0.2 + 0.7 * rnd();
        }
        for k in 0..3 * nn {
            let u = *m.coupled_unknown(k);
            m.cache.coupled.as_mut().unwrap().u_old[k] = u * (1.0 - 0.01 * rnd());
        }
    }
    let inv_dt = 10.0;
    m.assemble_coupled(inv_dt, false);
    let n = 3 * nn;
    let c = m.cache.coupled.as_ref().unwrap();
    let mut jac = vec![0.0; n * n];
    for j in 0..n {
        for pos in c.col_ptr[j]..c.col_ptr[j + 1] {
            jac[c.row_idx[pos] * n + j] = c.values[pos];
        }
    }
    let mut checked = 0;
    for j in 0..n {
        let u0 = *m.coupled_unknown(j);
        let h = 1e-6 * u0.abs().max(1e-3);
        let mut eval = |v: f64| {
            *m.coupled_unknown(j) = v;
            m.assemble_coupled(inv_dt, false);
            m.cache.coupled.as_ref().unwrap().res.clone()
        };
        let (rp, rm) = (eval(u0 + h), eval(u0 - h));
        *m.coupled_unknown(j) = u0;
        for i in 0..n {
            let fd = (rp[i] - rm[i]) / (2.0 * h);
            let row_max = (0..n).map(|k| jac[i * n + k].abs()).fold(0.0, f64::max);
            let an = jac[i * n + j];
            if an.abs() > 1e-8 * row_max {
                checked += 1;
            }
            assert!(
                (an - fd).abs() <= 1e-5 * an.abs() + 1e-8 * row_max,
                "J[{i}][{j}] = {an:e}, FD {fd:e}"
            );
        }
    }
    assert!(checked > 100, "{checked}");
    // The reaction couples the fields: dR_p/dT, dR_T/dX and dR_X/dT at node 0.
    assert!(jac[nn] != 0.0 && jac[nn * n + 2 * nn] != 0.0 && jac[2 * nn * n + nn] != 0.0);
    assert_eq!(
        m.cache.coupled.as_ref().unwrap().fields,
        [Field::P, Field::T, Field::X]
    );
}

#[test]
fn hydrostatic_column_is_exact_with_zero_velocity() {
    for cell in [CellKind::Tri3, CellKind::Quad4] {
        let mut cfg = base(
            rect(cell, [0.0, 1.0], [0.0, 10.0], 2, 5),
            vec![bc("top", BcKind::Dirichlet, 0.0)],
        );
        cfg.fluid.density = 1000.0;
        cfg.fluid.gravity = vec![0.0, -9.81];
        let mut m = model(&cfg).unwrap();
        m.solve_steady().unwrap();
        for i in 0..m.mesh().num_nodes() {
            let y = m.mesh().point(i)[1];
            let p = 1000.0 * 9.81 * (10.0 - y);
            assert!((m.pressure()[i] - p).abs() < 1e-8 * 1e5, "{cell:?}");
        }
        assert!(m.darcy_velocity().iter().all(|v| v.abs() < 1e-9));
        assert!(m.boundary_flux("top").unwrap().abs() < 1e-9);
    }
}

#[test]
fn layered_regions_in_series_give_the_harmonic_flux() {
    let mut cfg = base(
        MeshConfig::LayeredRectangle {
            cell: CellKind::Quad4,
            x: [0.0, 1.0],
            y0: 0.0,
            nx: 2,
            layers: vec![
                LayerConfig {
                    name: "aquifer".into(),
                    thickness: 1.0,
                    cells: 3,
                },
                LayerConfig {
                    name: "caprock".into(),
                    thickness: 0.5,
                    cells: 2,
                },
            ],
        },
        vec![
            bc("bottom", BcKind::Dirichlet, 1.0),
            bc("top", BcKind::Dirichlet, 0.0),
        ],
    );
    cfg.regions.insert(
        "caprock".into(),
        RegionConfig {
            permeability: Some(0.01),
            ..Default::default()
        },
    );
    let mut m = model(&cfg).unwrap();
    m.solve_steady().unwrap();
    let q = 1.0 / (1.0 / 1.0 + 0.5 / 0.01);
    assert!((m.boundary_flux("top").unwrap() - q).abs() < 1e-12, "{q}");
    // Unknown region names the key and lists the mesh's regions.
    cfg.regions.insert("salt".into(), RegionConfig::default());
    match model(&cfg) {
        Err(crate::FlowError::Config(e)) => {
            assert_eq!(e.key, "regions.salt");
            assert!(e.reason.contains("aquifer, caprock"), "{e}");
        }
        other => panic!("{other:?}"),
    }
    cfg.regions.remove("salt");
    cfg.boundary[0].tag = "inner".into();
    match model(&cfg) {
        Err(crate::FlowError::Config(e)) => {
            assert_eq!(e.key, "boundary[0].tag");
            assert!(e.reason.contains("left, right, bottom, top"), "{e}");
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn cubic_law_biot_and_time_tables() {
    // Cubic law.
    let mut cfg = base(
        rect(CellKind::Quad4, [0.0, 1.0], [0.0, 1.0], 2, 2),
        vec![bc("left", BcKind::Dirichlet, 0.0)],
    );
    cfg.rock.permeability = 1e-15;
    cfg.rock.permeability_model = PermeabilityModel::CubicLaw;
    let mut m = model(&cfg).unwrap();
    m.set_crack_opening(&[0.0, 1e-4, -1.0, 1e-9]).unwrap();
    // k = k0 + w³/(12 h), cells of width h = 0.5 m.
    let k = m.permeability();
    assert_eq!(k[0], 1e-15);
    let k1 = 1e-15 + 1e-12 / 6.0;
    assert!((k[1] - k1).abs() < 1e-12 * k1, "{}", k[1]);
    assert_eq!(k[2], 1e-15, "a negative opening counts as closed");
    let k3 = 1e-15 + 1e-27 / 6.0;
    assert!((k[3] - k3).abs() < 1e-12 * k3, "{}", k[3]);
    m.set_damage(&[1.0; 4]).unwrap();
    assert_eq!(
        m.permeability()[0],
        1e-15,
        "damage does not change the cubic law"
    );

    // Biot, no flow anywhere: S_s Δp = −α Δε_v, uniform.
    let mut cfg = base(rect(CellKind::Tri3, [0.0, 1.0], [0.0, 1.0], 3, 3), vec![]);
    cfg.rock.biot_coefficient = 0.8;
    cfg.rock.permeability = 1e-15; // well-conditioned without a Dirichlet boundary
    let mut m = model(&cfg).unwrap();
    let nc = m.mesh().num_cells();
    m.set_volumetric_strain(&vec![-1e-6; nc]).unwrap();
    m.advance(0.0, 1.0).unwrap();
    let dp = 0.8 * 1e-6 / 1e-9;
    assert!(
        m.pressure().iter().all(|p| (p - dp).abs() < 1e-9 * dp),
        "{:?}",
        &m.pressure()[..3]
    );
    m.advance(1.0, 2.0).unwrap(); // no further strain change: pressure stays
    assert!(m.pressure().iter().all(|p| (p - dp).abs() < 1e-9 * dp));

    // Time table on a Dirichlet pressure: value at each window end.
    let mut cfg = base(
        rect(CellKind::Quad4, [0.0, 1.0], [0.0, 1.0], 2, 2),
        vec![BoundaryConfig {
            value: Value::Table(vec![[0.0, 0.0], [10.0, 1e6]]),
            ..bc("left", BcKind::Dirichlet, 0.0)
        }],
    );
    cfg.time.max_step = Some(1.0);
    let mut m = model(&cfg).unwrap();
    m.advance(0.0, 5.0).unwrap();
    let left = m.mesh().boundary_nodes("left").unwrap();
    assert!(left.iter().all(|&n| m.pressure()[n as usize] == 5e5));
    m.advance(5.0, 20.0).unwrap();
    assert!(left.iter().all(|&n| m.pressure()[n as usize] == 1e6));
}

#[test]
fn config_tables_and_keys_are_validated() {
    let text = r#"
[mesh]
generator = "rectangle"
cell = "quad4"
x = [0.0, 1.0]
y = [0.0, 0.1]
nx = 4
ny = 1

[fluid]
viscosity = 1.0e-3

[rock]
permeability = 1.0e-15
fractured_permeability = 1.0e-11
specific_storage = 1.0e-9

[thermal]
density = 1800.0
heat_capacity = 1000.0
conductivity = 0.5

[reaction]
prefactor = 1.0e10
activation_energy = 1.2e5
heat_of_reaction = 1.0e6

[initial]
temperature = 300.0

[[boundary]]
tag = "left"
field = "temperature"
kind = "dirichlet"
value = [[0.0, 300.0], [3600.0, 500.0]]

[[boundary]]
tag = "right"
field = "temperature"
kind = "robin"
value = 300.0
heat_transfer_coefficient = 10.0

[[boundary]]
tag = "left"
kind = "dirichlet"
value = 0.0

[[qoi]]
name = "heat_right"
kind = "boundary_heat_flux"
tag = "right"
"#;
    let cfg = FlowConfig::from_toml_str(text).unwrap();
    let back = FlowConfig::from_toml_str(&cfg.to_toml_string().unwrap()).unwrap();
    assert_eq!(back, cfg);
    let mut m = model(&cfg).unwrap();
    m.advance(0.0, 60.0).unwrap();
    let names: Vec<_> = m.qois().into_iter().map(|q| q.name).collect();
    assert_eq!(
        names,
        [
            "heat_right",
            MEAN_PERMEABILITY,
            MAX_TEMPERATURE,
            MEAN_CONVERSION
        ]
    );
    // Unknown keys in the new tables.
    for (bad, key) in [
        (
            text.replace("conductivity = 0.5", "conductivityy = 0.5"),
            "conductivityy",
        ),
        (text.replace("prefactor =", "prefactr ="), "prefactr"),
    ] {
        let e = FlowConfig::from_toml_str(&bad).unwrap_err();
        assert!(e.reason.contains(key), "{e}");
    }
    // A non-increasing time table names its key.
    let e =
        FlowConfig::from_toml_str(&text.replace("[3600.0, 500.0]", "[0.0, 500.0]")).unwrap_err();
    assert_eq!(e.key, "boundary[0].value", "{e}");
    // Robin on pressure, missing h, temperature without thermal.
    let e = FlowConfig::from_toml_str(&text.replace(
        "field = \"temperature\"\nkind = \"robin\"",
        "kind = \"robin\"",
    ))
    .unwrap_err();
    assert_eq!(e.key, "boundary[1].kind");
    let e = FlowConfig::from_toml_str(&text.replace("heat_transfer_coefficient = 10.0", ""))
        .unwrap_err();
    assert_eq!(e.key, "boundary[1].heat_transfer_coefficient");
    let e = FlowConfig::from_toml_str(&text.replace("temperature = 300.0", "")).unwrap_err();
    assert_eq!(e.key, "initial.temperature");
}
