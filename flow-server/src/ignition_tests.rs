//! Reactive runs with the default time settings, against closed forms: ignition of a
//! slab heated at its boundary past Frank-Kamenetskii criticality to burn-out with a closed
//! energy balance; uniform insulated bodies (lumped capacity) that stay uniform, under the
//! adiabatic bound, and ignite at the time of the adiabatic (Semenov) integral; a
//! zeroth-order reaction that stops when its reactant is used up.

use crate::chemistry::GAS_CONSTANT;
use crate::config::*;
use crate::model::tests::{base, bc, model};

use crate::FlowModel;
use mesh::CellKind;

/// Material of the tests: ρ = 1800 kg/m³, C_p = 1200 J/(kg K), κ = 0.5 W/(m K),
/// q̇ = 2 MJ/kg (adiabatic rise q̇ X0 / C_p = 1666.7 K), E = 1.2e5 J/mol.
const RHO: f64 = 1800.0;
const CP: f64 = 1200.0;
const KAPPA: f64 = 0.5;
const QDOT: f64 = 2.0e6;
const E_ACT: f64 = 1.2e5;

fn thermal() -> ThermalConfig {
    ThermalConfig {
        density: RHO,
        heat_capacity: CP,
        conductivity: KAPPA,
        heat_source: None,
    }
}

fn reaction(prefactor: f64, order: f64, a: f64, m: f64) -> ReactionConfig {
    ReactionConfig {
        prefactor,
        activation_energy: E_ACT,
        pressure_exponent: 0.0,
        reference_pressure: 1e5,
        order,
        coefficient_a: a,
        exponent_m: m,
        heat_of_reaction: QDOT,
        gas_generation: 0.0,
        depletion_scale: None,
    }
}

/// [`base`] with a tight rock (k0 = 1e-15 m², μ = 1e-3 Pa s, S_s = 1e-9 1/Pa): the
/// pressure (no source) stays 0 and its block stays well conditioned.
fn rock(mesh: MeshConfig, boundary: Vec<BoundaryConfig>) -> FlowConfig {
    let mut cfg = base(mesh, boundary);
    cfg.fluid.viscosity = 1e-3;
    cfg.rock.permeability = 1e-15;
    cfg.rock.fractured_permeability = 1e-14;
    cfg
}

fn mean_conversion(m: &FlowModel) -> f64 {
    m.qois()
        .iter()
        .find(|q| q.name == MEAN_CONVERSION)
        .expect("reaction on")
        .value
}

/// `(stored − released − boundary − source) / max(|terms|)`.
fn energy_residual(m: &FlowModel) -> f64 {
    let b = m.heat_budget().expect("thermal");
    let stored = m.heat_stored().unwrap();
    let scale = [stored, b.reaction, b.boundary_total(), b.source]
        .iter()
        .fold(0.0f64, |s, v| s.max(v.abs()));
    (stored - b.reaction - b.boundary_total() - b.source).abs() / scale
}

/// A slab of half-width L = 1 cm (symmetry at x = 0, the heated wall at x = L), 20 Q4
/// cells, initially at 300 K; the wall at `t_wall` (Dirichlet, or Robin with h = 500
/// W/m²/K, Biot number 10). First order, the prefactor set so that the FK parameter at the
/// wall temperature is δ = E/(R T_w²) ρ q̇ A e^{−E/(R T_w)} L²/κ = 3 > δc = 0.878.
fn ignition_cfg(kind: BcKind) -> FlowConfig {
    let (l, tw, delta) = (0.01, 520.0, 3.0);
    let theta = GAS_CONSTANT * tw * tw / E_ACT;
    let a = delta * KAPPA * theta * (E_ACT / (GAS_CONSTANT * tw)).exp() / (RHO * QDOT * l * l);
    let wall = BoundaryConfig {
        field: BcField::Temperature,
        heat_transfer_coefficient: (kind == BcKind::Robin).then_some(500.0),
        ..bc("right", kind, tw)
    };
    let mesh = MeshConfig::Rectangle {
        cell: CellKind::Quad4,
        x: [0.0, l],
        y: [0.0, l / 10.0],
        nx: 20,
        ny: 1,
    };
    let mut cfg = rock(mesh, vec![wall]);
    cfg.thermal = Some(thermal());
    cfg.reaction = Some(reaction(a, 1.0, 0.0, 0.0));
    cfg.initial.temperature = Some(300.0);
    cfg.qoi = vec![
        QoiConfig::HeatStored {
            name: "stored".into(),
        },
        QoiConfig::ReactionHeat {
            name: "released".into(),
        },
        QoiConfig::BoundaryHeat {
            name: "wall".into(),
            tag: Some("right".into()),
        },
    ];
    cfg
}

#[test]
fn a_slab_heated_past_criticality_ignites_and_burns_out_with_default_steps() {
    for (kind, t_end) in [(BcKind::Robin, 3600.0), (BcKind::Dirichlet, 60_000.0)] {
        let cfg = ignition_cfg(kind);
        assert_eq!(cfg.time, TimeConfig::default());
        let mut m = model(&cfg).unwrap();
        // Windows of a minute, then of 10 min: the orchestrator's.
        let (mut t, mut total) = (0.0, crate::FlowStepStats::default());
        let mut t_ignition = None;
        while t < t_end {
            let w = if t < 1800.0 { 60.0 } else { 600.0 };
            let s = m.advance(t, t + w).unwrap();
            t += w;
            total.substeps += s.substeps;
            total.rejected_steps += s.rejected_steps;
            total.newton_iterations += s.newton_iterations;
            let t_max = m.temperature().unwrap().iter().copied().fold(0.0, f64::max);
            if t_ignition.is_none() && t_max > 1000.0 {
                t_ignition = Some(t);
            }
            let x = m.mass_fraction().unwrap();
            assert!(x.iter().all(|&x| (0.0..=1.0).contains(&x)), "{kind:?}");
        }
        let conv = mean_conversion(&m);
        let res = energy_residual(&m);
        let b = m.heat_budget().unwrap().clone();
        let q = m.qois();
        eprintln!(
            "ignition {kind:?}: ignited (T > 1000 K) by t = {t_ignition:?} s; {total:?}; \
             conversion {conv:.6}; stored {:.6e}, released {:.6e}, boundary {:.6e} J/m; \
             balance residual {res:.2e}",
            m.heat_stored().unwrap(),
            b.reaction,
            b.boundary_total()
        );
        assert!(t_ignition.is_some(), "{kind:?} must ignite");
        assert!(conv >= 0.999, "{kind:?}: conversion {conv}");
        assert!(res < 1e-6, "{kind:?}: energy balance {res:e}");
        // Released heat: q̇ ρ per unit volume converted (lumped volume of the X rows).
        let x = m.mass_fraction().unwrap();
        let converted: f64 = x
            .iter()
            .zip(m.lumped_volume())
            .map(|(x, v)| (1.0 - x) * v)
            .sum();
        let rel = (b.reaction - QDOT * RHO * converted).abs() / b.reaction;
        eprintln!("  released vs q̇ ρ ∫(1 − X): {rel:.1e}");
        assert!(rel < 1e-6, "{kind:?}: released vs converted {rel:e}");
        // The QoIs report the same numbers, in J/m.
        let by = |n: &str| q.iter().find(|q| q.name == n).unwrap().clone();
        assert_eq!(by("stored").value, m.heat_stored().unwrap());
        assert_eq!(by("released").value, b.reaction);
        assert_eq!(by("wall").value, b.boundary_total());
        assert_eq!(by("wall").unit, "J/m");
    }
}

/// An insulated square body of side `n` × 0.5 mm (n × n cells, Q4 or Tri3; or one Q4
/// cell of 1 mm for `n = 0`, the case of the issue) at a uniform 500 K; the prefactor
/// gives an adiabatic induction time of about 100 s at 500 K.
fn uniform_cfg(cell: CellKind, n: usize, order: f64, a: f64, m: f64) -> FlowConfig {
    let (side, n) = if n == 0 {
        (1e-3, 1)
    } else {
        (5e-4 * n as f64, n)
    };
    let mesh = MeshConfig::Rectangle {
        cell,
        x: [0.0, side],
        y: [0.0, side],
        nx: n,
        ny: n,
    };
    let mut cfg = rock(mesh, vec![]);
    cfg.thermal = Some(thermal());
    cfg.reaction = Some(reaction(3.6e8, order, a, m));
    cfg.initial.temperature = Some(500.0);
    cfg
}

/// `∫_a^b f` by adaptive Simpson (Richardson-corrected) to `tol` relative to a first
/// estimate of the total.
fn simpson(f: &dyn Fn(f64) -> f64, a: f64, b: f64, tol: f64) -> f64 {
    /// `[a, m, b]` with `f` there and the Simpson value of the interval.
    fn rec(
        f: &dyn Fn(f64) -> f64,
        x: [f64; 3],
        fx: [f64; 3],
        whole: f64,
        tol: f64,
        depth: u32,
    ) -> f64 {
        let ([a, m, b], [fa, fm, fb]) = (x, fx);
        let (lm, rm) = (0.5 * (a + m), 0.5 * (m + b));
        let (flm, frm) = (f(lm), f(rm));
        let left = (m - a) / 6.0 * (fa + 4.0 * flm + fm);
        let right = (b - m) / 6.0 * (fm + 4.0 * frm + fb);
        if depth == 0 || (left + right - whole).abs() <= 15.0 * tol {
            left + right + (left + right - whole) / 15.0
        } else {
            rec(f, [a, lm, m], [fa, flm, fm], left, 0.5 * tol, depth - 1)
                + rec(f, [m, rm, b], [fm, frm, fb], right, 0.5 * tol, depth - 1)
        }
    }
    let m = 0.5 * (a + b);
    let fx = [f(a), f(m), f(b)];
    let whole = (b - a) / 6.0 * (fx[0] + 4.0 * fx[1] + fx[2]);
    rec(f, [a, m, b], fx, whole, tol * whole.abs(), 50)
}

#[test]
fn a_uniform_insulated_body_stays_uniform_under_the_adiabatic_bound_and_ignites_on_time() {
    let (t0, x0) = (500.0, 1.0);
    let rise = QDOT * x0 / CP;
    let t_ad = t0 + rise;
    for (label, order, a, mexp) in [
        ("order 0", 0.0, 0.0, 0.0),
        ("order 1", 1.0, 0.0, 0.0),
        ("autocatalytic X(1 - 0.99X)", 1.0, 0.99, 1.0),
    ] {
        for (cell, n) in [
            (CellKind::Quad4, 0),
            (CellKind::Quad4, 4),
            (CellKind::Tri3, 4),
        ] {
            let cfg = uniform_cfg(cell, n, order, a, mexp);
            let rate = crate::chemistry::Rate::from_config(cfg.reaction.as_ref().unwrap());
            // Semenov: dT/dt = (q̇/C_p) S(T, X(T)), X = X0 − (T − T0) C_p / q̇.
            let t1 = t0 + 0.5 * rise;
            let inv = |t: f64| 1.0 / (QDOT / CP * rate.eval(0.0, t, x0 - (t - t0) / (QDOT / CP)).s);
            let t_semenov = simpson(&inv, t0, t1, 1e-10);
            let finer = simpson(&inv, t0, t1, 1e-13);
            assert!((t_semenov - finer).abs() < 1e-8 * finer, "quadrature");
            let mut m = model(&cfg).unwrap();
            let (mut spread, mut over): (f64, f64) = (0.0, f64::MIN);
            let t_end = 20.0 * t_semenov;
            let mut t = 0.0;
            for _ in 0..20 {
                m.advance(t, t + t_semenov).unwrap();
                t += t_semenov;
                let temp = m.temperature().unwrap();
                let (lo, hi) = temp
                    .iter()
                    .fold((f64::MAX, f64::MIN), |(lo, hi), &v| (lo.min(v), hi.max(v)));
                spread = spread.max((hi - lo) / hi);
                over = over.max(hi - t_ad);
                assert!(
                    hi <= t_ad * (1.0 + 1e-12),
                    "{label} {cell:?} {n}: {hi} > {t_ad}"
                );
            }
            assert!(t >= t_end * (1.0 - 1e-12));
            let trace = &m.cache.coupled.as_ref().unwrap().trace;
            let k = trace.iter().position(|&(_, tm)| tm >= t1).expect("ignites");
            let ((ta, ya), (tb, yb)) = (trace[k - 1], trace[k]);
            let t_cross = ta + (t1 - ya) / (yb - ya) * (tb - ta);
            let err = (t_cross - t_semenov) / t_semenov;
            let t_final = m.temperature().unwrap()[0];
            let conv = mean_conversion(&m);
            eprintln!(
                "uniform {label} {cell:?} {n}: T0 + {:.0} K at t = {t_cross:.4} s, Semenov \
                 {t_semenov:.4} s, error {:.3} %; {} steps; spread {spread:.1e}; final T \
                 {t_final:.4} K (max T − bound {over:.1e} K), conversion {conv:.8}",
                0.5 * rise,
                100.0 * err,
                trace.len()
            );
            assert!(
                err.abs() < 0.01,
                "{label} {cell:?} {n}: Semenov error {err}"
            );
            assert!(spread < 1e-10, "{label} {cell:?} {n}: spread {spread:e}");
            assert!(conv > 0.999, "{label} {cell:?} {n}: {conv}");
            assert!(t_ad - t_final < 2.0, "{label} {cell:?} {n}: {t_final}");
            let res = energy_residual(&m);
            eprintln!("  energy balance residual {res:.1e}");
            assert!(res < 1e-7, "{label} {cell:?} {n}: energy balance {res:e}");
        }
    }
}

#[test]
fn a_zeroth_order_reaction_stops_when_its_reactant_is_used_up() {
    // Isothermal (no [thermal]): dX/dt = −k φ(X), k = A e^{−E/(R T)}: X = X0 − k t until the
    // reactant is gone, then X stays at ~0 ≥ 0 (the softplus closed form of `chemistry`).
    let mut cfg = rock(
        MeshConfig::Rectangle {
            cell: CellKind::Quad4,
            x: [0.0, 1.0],
            y: [0.0, 1.0],
            nx: 2,
            ny: 2,
        },
        vec![],
    );
    cfg.reaction = Some(reaction(1e3, 0.0, 0.0, 0.0));
    cfg.initial.temperature = Some(600.0);
    cfg.initial.mass_fraction = Some(0.8);
    let k = 1e3 * (-E_ACT / (GAS_CONSTANT * 600.0)).exp();
    let t_burn = 0.8 / k;
    let mut m = model(&cfg).unwrap();
    m.advance(0.0, 0.5 * t_burn).unwrap();
    let x = m.mass_fraction().unwrap()[0];
    assert!((x - 0.4).abs() < 1e-9, "linear phase: {x}");
    let s = m.advance(0.5 * t_burn, 10.0 * t_burn).unwrap();
    let x = m.mass_fraction().unwrap();
    eprintln!("zeroth order: {s:?}, X after burn-out {:e}", x[0]);
    assert!(x.iter().all(|&x| (0.0..1e-6).contains(&x)), "{x:?}");
    let s = m.advance(10.0 * t_burn, 1000.0 * t_burn).unwrap();
    assert!(s.substeps < 20, "steps grow again once burnt: {s:?}");
    assert!(m.mass_fraction().unwrap().iter().all(|&x| x >= 0.0));
}
