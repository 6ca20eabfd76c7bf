//! Tests of the position-aware correction: patch tests (bulk energy = ½ ε:C:ε with the
//! isotropic C of the input E, ν; θ = tr ε at every particle of a free block), the plain
//! numbers with `correction = "none"`, the off switch, conservation, forces as the
//! gradient of the energy, thermal and pore-pressure consistency, the stable step.

use super::measure::{bulk_stiffness, probe_energy, Apparent};
use crate::config::SolidConfig;
use crate::test_support::{lcg, model};
use crate::SolidModel;

/// Lattice spacing, m.
pub(super) const A: f64 = 1.0e-3;
/// Shear modulus and Poisson's ratio of every test body.
pub(super) const MU: f64 = 1.0e9;
pub(super) const NU: f64 = 0.3;

pub(super) fn e0() -> f64 {
    2.0 * MU * (1.0 + NU)
}

fn bulk_modulus() -> f64 {
    e0() / (3.0 * (1.0 - 2.0 * NU))
}

/// A body for the tests.
#[derive(Clone, Copy)]
pub(super) struct Body<'a> {
    /// `"3d"`, `"strain"` or `"stress"`.
    pub case: &'a str,
    /// Cells along x, y, z (z ignored in 2D).
    pub cells: [usize; 3],
    /// Horizon in spacings (δ = m a exactly).
    pub m: f64,
    pub influence: &'a str,
    pub pv: &'a str,
    pub correction: &'a str,
}

pub(super) fn config(b: &Body, extra: &str) -> SolidConfig {
    let [nx, ny, nz] = b.cells;
    let (z, plane) = if b.case == "3d" {
        (format!("z = [0.0, {:e}]", nz as f64 * A), String::new())
    } else {
        (String::new(), format!("plane = \"{}\"", b.case))
    };
    SolidConfig::from_toml_str(&format!(
        r#"[lattice]
x = [0.0, {lx:e}]
y = [0.0, {ly:e}]
{z}
spacing = {A:e}
[material]
density = 2000.0
bulk_modulus = {k:e}
shear_modulus = {MU:e}
biot_coefficient = 0.7
thermal_expansion = 1.0e-5
reference_temperature = 300.0
critical_stretch = inf
[model]
{plane}
horizon = {h:e}
influence = "{infl}"
partial_volume = "{pv}"
correction = "{corr}"
{extra}
"#,
        lx = nx as f64 * A,
        ly = ny as f64 * A,
        k = bulk_modulus(),
        h = b.m * A,
        infl = b.influence,
        pv = b.pv,
        corr = b.correction,
    ))
    .expect("test config")
}

pub(super) fn build(b: &Body) -> SolidModel {
    model(&config(b, "")).expect("model")
}

/// Particle nearest to the centre of the body.
pub(super) fn central(m: &SolidModel) -> usize {
    let d = m.dim();
    let x = m.positions();
    let mut c = vec![0.0; d];
    for p in x.chunks_exact(d) {
        for k in 0..d {
            c[k] += p[k] / m.num_particles() as f64;
        }
    }
    let dist = |i: usize| (0..d).map(|k| (x[i * d + k] - c[k]).powi(2)).sum::<f64>();
    (0..m.num_particles())
        .min_by(|&i, &j| dist(i).total_cmp(&dist(j)))
        .expect("particles")
}

/// ½ ε:C:ε for the isotropic C of E0, ν in the body's idealisation (Voigt `v`,
/// engineering shears).
fn continuum_energy(case: &str, v: &[f64]) -> f64 {
    let (e, nu) = (e0(), NU);
    let mu = e / (2.0 * (1.0 + nu));
    let lambda = e * nu / ((1.0 + nu) * (1.0 - 2.0 * nu));
    match case {
        "3d" => {
            let tr = v[0] + v[1] + v[2];
            let sq = v[0] * v[0]
                + v[1] * v[1]
                + v[2] * v[2]
                + 0.5 * (v[3] * v[3] + v[4] * v[4] + v[5] * v[5]);
            0.5 * lambda * tr * tr + mu * sq
        }
        _ => {
            let l = if case == "stress" {
                2.0 * lambda * mu / (lambda + 2.0 * mu)
            } else {
                lambda
            };
            let tr = v[0] + v[1];
            let sq = v[0] * v[0] + v[1] * v[1] + 0.5 * v[2] * v[2];
            0.5 * l * tr * tr + mu * sq
        }
    }
}

/// Bulk cases: (case, m, influence, partial volume).
const BULK: [(&str, f64, &str, &str); 9] = [
    ("3d", 3.0, "one", "none"),
    ("3d", 3.0, "inverse_distance", "lammps"),
    ("3d", 4.0, "gaussian", "none"),
    ("3d", 4.0, "one", "lammps"),
    ("strain", 3.0, "one", "none"),
    ("strain", 4.0, "inverse_distance", "lammps"),
    ("stress", 3.0, "one", "lammps"),
    ("stress", 3.0, "gaussian", "none"),
    ("stress", 4.0, "inverse_distance", "none"),
];

fn block(case: &str, m: f64, influence: &str, pv: &str, correction: &str) -> SolidModel {
    let n = 2 * m as usize + 3;
    build(&Body {
        case,
        cells: [n, n, n],
        m,
        influence,
        pv,
        correction,
    })
}

#[test]
fn bulk_energy_is_the_isotropic_continuum_energy() {
    let mut rnd = lcg(11);
    for (case, m, infl, pv) in BULK {
        let mut body = block(case, m, infl, pv, "position_aware");
        let i = central(&body);
        let nv = if case == "3d" { 6 } else { 3 };
        let eps = 1.0e-6;
        let mut probes: Vec<Vec<f64>> = (0..nv)
            .map(|k| (0..nv).map(|l| if l == k { eps } else { 0.0 }).collect())
            .collect();
        for _ in 0..6 {
            probes.push((0..nv).map(|_| eps * (2.0 * rnd() - 1.0)).collect());
        }
        let mut worst: f64 = 0.0;
        for v in &probes {
            let w = probe_energy(&mut body, i, v);
            let exact = continuum_energy(case, v);
            worst = worst.max(((w - exact) / exact).abs());
        }
        eprintln!("{case} m={m} {infl} pv={pv}: worst relative energy error {worst:.2e}");
        assert!(worst < 1e-10, "{case} m={m} {infl} {pv}: {worst:e}");
    }
}

#[test]
fn dilatation_is_the_trace_at_every_particle_of_a_free_block() {
    let mut rnd = lcg(5);
    for (case, m, infl, pv) in [
        ("3d", 3.0, "one", "none"),
        ("3d", 3.0, "inverse_distance", "lammps"),
        ("stress", 4.0, "gaussian", "lammps"),
        ("strain", 3.0, "one", "none"),
    ] {
        let cells = if case == "3d" { [8, 7, 6] } else { [13, 9, 1] };
        for corr in ["position_aware", "none"] {
            let mut body = build(&Body {
                case,
                cells,
                m,
                influence: infl,
                pv,
                correction: corr,
            });
            let d = body.dim();
            let mut h = [[0.0; 3]; 3];
            for r in 0..d {
                for c in r..d {
                    h[r][c] = 1.0e-7 * (2.0 * rnd() - 1.0);
                    h[c][r] = h[r][c];
                }
            }
            let tr: f64 = (0..d).map(|k| h[k][k]).sum();
            // (θ(ε) − θ(−ε))/2: the linear part, O(ε²) removed.
            let mut th = [Vec::new(), Vec::new()];
            for (s, t) in [1.0, -1.0].iter().zip(th.iter_mut()) {
                let u: Vec<f64> = body
                    .positions()
                    .chunks_exact(d)
                    .flat_map(|x| {
                        (0..d).map(move |r| s * (0..d).map(|c| h[r][c] * x[c]).sum::<f64>())
                    })
                    .collect();
                body.set_displacement(&u).expect("u");
                *t = body.current_dilatation();
            }
            let worst = th[0]
                .iter()
                .zip(&th[1])
                .map(|(a, b)| (0.5 * (a - b) - tr).abs() / tr.abs())
                .fold(0.0, f64::max);
            eprintln!("{case} {infl} {pv} {corr}: worst |θ − tr ε|/|tr ε| = {worst:.2e}");
            if corr == "none" {
                // Plain LPS: exact only in the bulk (the test can fail).
                assert!(worst > 1e-3, "{case}: plain θ at the surface");
            } else {
                assert!(worst < 1e-9, "{case} {infl} {pv}: {worst:e}");
            }
        }
    }
}

#[test]
fn correction_none_gives_the_plain_lattice_constants_of_the_note() {
    // Table 1 of shared/notes/lps-corrections.md (bulk, plain LPS): 3D ω = 1, m = 3, no
    // PV: E_x/E0 = 0.854, ν = 0.329, E[111]/E_x = 1.282; plane stress ν = 0.284,
    // E_x/E0 = 1.023; 3D ω = 1, m = 3, PV: 0.890 / 0.322 / 1.204. The correction makes
    // every cell 1 / 0.3 / 1.
    for (case, pv, want) in [
        ("3d", "none", [0.854, 0.329, 1.282]),
        ("3d", "lammps", [0.890, 0.322, 1.204]),
        ("stress", "none", [1.023, 0.284, 0.955]),
        ("strain", "none", [1.030, 0.293, 0.951]),
    ] {
        for corr in ["none", "position_aware"] {
            let mut body = block(case, 3.0, "one", pv, corr);
            let i = central(&body);
            let c = bulk_stiffness(&mut body, i, 1e-6);
            let a = Apparent::from_stiffness(&c);
            let (e, nu) = super::measure::to_3d(case == "strain", a.e, a.nu);
            let got = [e / e0(), nu, a.e_diag_ratio];
            eprintln!(
                "{case} pv={pv} {corr}: E/E0 {:.4} ν {:.4} E_diag/E {:.4}",
                got[0], got[1], got[2]
            );
            if corr == "none" {
                for k in 0..3 {
                    assert!(
                        (got[k] - want[k]).abs() < 6e-4,
                        "{case} {pv}: {got:?} vs {want:?}"
                    );
                }
            } else {
                for (g, w) in got.iter().zip([1.0, NU, 1.0]) {
                    assert!((g - w).abs() < 1e-9, "{case} {pv} corrected: {got:?}");
                }
            }
        }
    }
}

/// A random displacement of amplitude `amp`·a, with deterministic seed.
fn random_u(m: &SolidModel, amp: f64, seed: u64) -> Vec<f64> {
    let mut r = lcg(seed);
    (0..m.displacement().len())
        .map(|_| amp * A * (2.0 * r() - 1.0))
        .collect()
}

#[test]
fn forces_conserve_linear_and_angular_momentum() {
    for (case, infl, pv) in [
        ("3d", "one", "lammps"),
        ("3d", "gaussian", "none"),
        ("stress", "inverse_distance", "lammps"),
    ] {
        let cells = if case == "3d" { [8, 7, 7] } else { [14, 11, 1] };
        let mut body = build(&Body {
            case,
            cells,
            m: 3.0,
            influence: infl,
            pv,
            correction: "position_aware",
        });
        let (n, d) = (body.num_particles(), body.dim());
        let u = random_u(&body, 1e-3, 3);
        body.set_displacement(&u).expect("u");
        let mut r = lcg(9);
        let p: Vec<f64> = (0..n).map(|_| 1e6 * r()).collect();
        body.set_pore_pressure(&p).expect("p");
        body.set_temperature_change(&(0..n).map(|_| 10.0 * r()).collect::<Vec<_>>())
            .expect("dT");
        body.evaluate_forces();
        let (f, v, x) = (body.force_density(), body.volumes(), body.positions());
        let mut sum = [0.0; 3];
        let mut torque = [0.0; 3];
        let (mut scale, mut tscale) = (0.0, 0.0);
        for i in 0..n {
            let mut fi = [0.0; 3];
            let mut yi = [0.0; 3];
            for k in 0..d {
                fi[k] = f[i * d + k] * v[i];
                yi[k] = x[i * d + k] + u[i * d + k];
                sum[k] += fi[k];
                scale += fi[k].abs();
            }
            let t = [
                yi[1] * fi[2] - yi[2] * fi[1],
                yi[2] * fi[0] - yi[0] * fi[2],
                yi[0] * fi[1] - yi[1] * fi[0],
            ];
            for k in 0..3 {
                torque[k] += t[k];
            }
            tscale += yi.iter().map(|c| c * c).sum::<f64>().sqrt()
                * fi.iter().map(|c| c.abs()).sum::<f64>();
        }
        let fs = sum.iter().fold(0.0f64, |a, b| a.max(b.abs())) / scale;
        let ts = torque.iter().fold(0.0f64, |a, b| a.max(b.abs())) / tscale;
        eprintln!("{case} {infl} {pv}: |Σf|/Σ|f| = {fs:.1e}, |Σ y×f|/Σ|y||f| = {ts:.1e}");
        assert!(fs < 1e-14 && ts < 1e-14, "{case}: {fs:e} {ts:e}");
    }
}

/// Total strain energy of `m` at displacement `u`.
fn energy_at(m: &mut SolidModel, u: &[f64]) -> f64 {
    m.set_displacement(u).expect("u");
    m.strain_energy()
}

#[test]
fn forces_are_the_gradient_of_the_energy_also_after_breaking() {
    for case in ["3d", "stress"] {
        let cells = if case == "3d" { [7, 7, 6] } else { [12, 10, 1] };
        let b = Body {
            case,
            cells,
            m: 3.0,
            influence: "inverse_distance",
            pv: "lammps",
            correction: "position_aware",
        };
        let mut cfg = config(&b, "");
        cfg.material.critical_stretch = Some(2.0e-4);
        let mut body = model(&cfg).expect("model");
        let (n, d) = (body.num_particles(), body.dim());
        let frozen = body.correction().expect("corrected").clone();
        for broken in [false, true] {
            if broken {
                // Break some bonds with one step from a rough state, then test anew.
                let u = random_u(&body, 4e-4, 21);
                body.set_displacement(&u).expect("u");
                body.advance(0.0, 1e-9).expect("step");
                assert!(body.broken_bonds() > 10, "{}", body.broken_bonds());
                // The weights are frozen: nothing is recomputed when bonds break.
                assert!(body.correction() == Some(&frozen));
            }
            let u = random_u(&body, 1e-5, 8);
            body.set_displacement(&u).expect("u");
            body.evaluate_forces();
            let f = body.force_density().to_vec();
            let fmax = f.iter().fold(0.0f64, |a, b| a.max(b.abs()));
            let h = 1e-7 * A;
            let mut worst: f64 = 0.0;
            for k in (0..n * d).step_by(n * d / 23 + 1) {
                let mut up = u.clone();
                up[k] += h;
                let ep = energy_at(&mut body, &up);
                up[k] -= 2.0 * h;
                let em = energy_at(&mut body, &up);
                let grad = (ep - em) / (2.0 * h);
                let fk = -f[k] * body.volumes()[k / d];
                worst = worst.max((grad - fk).abs() / (fmax * body.volumes()[k / d]));
            }
            eprintln!("{case} broken={broken}: worst |∂E/∂u + V f| / (V max|f|) = {worst:.1e}");
            assert!(worst < 1e-6, "{case} broken={broken}: {worst:e}");
        }
    }
}

#[test]
fn zero_multipliers_are_plain_lps() {
    // The off switch of the recipe: λ = τ = 0 (u = d/m, b = c_d μ/m) runs the corrected
    // loops as plain LPS, to rounding.
    for case in ["3d", "strain"] {
        let cells = if case == "3d" { [7, 6, 6] } else { [12, 9, 1] };
        let b = Body {
            case,
            cells,
            m: 3.0,
            influence: "gaussian",
            pv: "lammps",
            correction: "position_aware",
        };
        let mut corr = build(&b);
        let mut plain = build(&Body {
            correction: "none",
            ..b
        });
        let mu = MU;
        let m = plain.weighted_volume().to_vec();
        let w: Vec<_> = m
            .iter()
            .map(|mi| super::plain_weights(corr_dim(case), *mi, mu))
            .collect();
        corr.params.correction.as_mut().expect("corrected").weights =
            crate::kernel::WeightTable::from_particles(corr_dim(case), &w);
        let u = random_u(&plain, 1e-4, 4);
        let n = plain.num_particles();
        let p: Vec<f64> = (0..n).map(|i| 1e5 * (i % 7) as f64).collect();
        for body in [&mut corr, &mut plain] {
            body.set_displacement(&u).expect("u");
            body.set_pore_pressure(&p).expect("p");
            body.evaluate_forces();
        }
        let (fc, fp) = (corr.force_density(), plain.force_density());
        let scale = fp.iter().fold(0.0f64, |a, b| a.max(b.abs()));
        let diff = fc
            .iter()
            .zip(fp)
            .fold(0.0f64, |a, (x, y)| a.max((x - y).abs()));
        let (ec, ep) = (corr.strain_energy(), plain.strain_energy());
        eprintln!(
            "{case}: forces differ by {:.1e}, energies by {:.1e}",
            diff / scale,
            (ec - ep).abs() / ep
        );
        // The energies differ by the frozen-m^σ term: plain m uses |ξ|², m^σ the f32 r0².
        assert!(diff < 1e-12 * scale && (ec - ep).abs() < 1e-7 * ep);
    }
}

fn corr_dim(case: &str) -> usize {
    if case == "3d" {
        3
    } else {
        2
    }
}

#[test]
fn free_thermal_and_pore_pressure_expansion_is_force_free_everywhere() {
    // θ exact and e_d = 0 for an isotropic strain, at every particle: the free expansion
    // ε = (α_T ΔT + α' p/(d κ)) I balances ψ = κθ − α'p − τΔT with the corrected p_i
    // (the m^σ and S terms cancel).
    for case in ["3d", "stress", "strain"] {
        let cells = if case == "3d" { [7, 7, 7] } else { [12, 11, 1] };
        let mut body = build(&Body {
            case,
            cells,
            m: 3.0,
            influence: "one",
            pv: "lammps",
            correction: "position_aware",
        });
        let (n, d) = (body.num_particles(), body.dim());
        let (dt, p) = (20.0, 2.0e6);
        let lp = *body.params();
        let mat = body.params.materials[0];
        // Free expansion per direction: α_T ΔT from τΔT = τ... with τ = d κ α_T in the
        // models, plus α'p/(d κ).
        let strain = mat.tau * dt / (d as f64 * lp.kappa) + lp.alpha * p / (d as f64 * lp.kappa);
        let u: Vec<f64> = body.positions().iter().map(|x| strain * x).collect();
        body.set_displacement(&u).expect("u");
        body.set_temperature_change(&vec![dt; n]).expect("dT");
        body.set_pore_pressure(&vec![p; n]).expect("p");
        body.evaluate_forces();
        let f = body.force_density();
        // Scale: the force density of the same strain without the loads.
        let worst = f.iter().fold(0.0f64, |a, b| a.max(b.abs()));
        body.set_temperature_change(&vec![0.0; n]).expect("dT");
        body.set_pore_pressure(&vec![0.0; n]).expect("p");
        body.evaluate_forces();
        let scale = body
            .force_density()
            .iter()
            .fold(0.0f64, |a, b| a.max(b.abs()));
        eprintln!(
            "{case}: free expansion max |f| = {:.1e} of {scale:.2e}",
            worst / scale
        );
        // Not 0 to round-off: e_d = e − θ r0/d uses the f32 r0 (as plain LPS does), so an
        // isotropic stretch s leaves e_d = s (|ξ| − r0) ~ 3e-8 s |ξ|.
        assert!(
            scale > 0.0 && worst < 1e-7 * scale,
            "{case}: {worst} vs {scale}"
        );
    }
}

/// λ_max of M⁻¹H by power iteration on the model's forces (uniform density).
fn lambda_max(m: &mut SolidModel, iters: usize) -> f64 {
    let rho = m.params.materials[0].density;
    let mut v = random_u(m, 1.0, 17);
    let mut lam = 0.0;
    for _ in 0..iters {
        let nv = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        v.iter_mut().for_each(|x| *x *= 1e-9 / nv);
        m.set_displacement(&v).expect("v");
        m.evaluate_forces();
        let w: Vec<f64> = m.force_density().iter().map(|f| -f / rho).collect();
        lam = v.iter().zip(&w).map(|(a, b)| a * b).sum::<f64>()
            / v.iter().map(|a| a * a).sum::<f64>();
        v = w;
    }
    lam
}

#[test]
fn stable_step_estimate_follows_the_corrected_stiffness() {
    // 3D bar one horizon wide (the note's worst case, dt/dt_plain = 0.84 by power
    // iteration) and a block 4δ wide: the corrected estimate shrinks at least as much as
    // the critical step 2/ω_max does, and stays below it.
    for (cells, name) in [([24, 3, 3], "bar δ wide"), ([12, 12, 12], "block 4δ")] {
        let b = Body {
            case: "3d",
            cells,
            m: 3.0,
            influence: "one",
            pv: "lammps",
            correction: "position_aware",
        };
        let mut corr = build(&b);
        let mut plain = build(&Body {
            correction: "none",
            ..b
        });
        let (lc, lp) = (lambda_max(&mut corr, 400), lambda_max(&mut plain, 400));
        let (ec, ep) = (
            corr.stable_time_step_estimate(),
            plain.stable_time_step_estimate(),
        );
        let crit = 2.0 / lc.sqrt();
        eprintln!(
            "{name}: λ_max ratio {:.3} (critical dt ratio {:.3}), estimate ratio {:.3}; \
             corrected estimate / critical = {:.3}",
            lc / lp,
            (lp / lc).sqrt(),
            ec / ep,
            ec / crit
        );
        assert!(ec <= ep && ec / ep <= 1.01 * (lp / lc).sqrt(), "{name}");
        assert!(
            ec < crit,
            "{name}: estimate {ec} above the critical step {crit}"
        );
    }
}

#[test]
fn the_correction_key_defaults_to_position_aware_and_takes_the_pals_alias() {
    let b = Body {
        case: "stress",
        cells: [8, 8, 1],
        m: 3.0,
        influence: "one",
        pv: "none",
        correction: "none",
    };
    use crate::config::Correction;
    let text = config(&b, "").to_toml_string().expect("toml");
    let with = |line: &str| {
        let t = text.replace("correction = \"none\"\n", line);
        SolidConfig::from_toml_str(&t)
            .expect("parses")
            .model
            .correction
    };
    assert_eq!(with(""), Correction::PositionAware);
    assert_eq!(with("correction = \"pals\"\n"), Correction::PositionAware);
    assert_eq!(
        with("correction = \"position_aware\"\n"),
        Correction::PositionAware
    );
    assert_eq!(with("correction = \"none\"\n"), Correction::None);
    assert!(SolidConfig::from_toml_str(&text.replace("\"none\"\n", "\"iso\"\n")).is_err());
    assert!(build(&b).correction().is_none());
    let c = build(&Body {
        correction: "position_aware",
        ..b
    });
    let pa = c.correction().expect("corrected");
    assert_eq!(pa.weights.len(), c.num_particles());
    assert!(pa.guard.iter().all(|g| (0.0..=1.0).contains(g)));
    assert!(pa.stiffness_ratio.iter().all(|r| *r >= 1.0));
}

#[test]
fn mesh_particles_get_exact_dilatation_and_conserve_momentum() {
    // Tri3 centroids (two per square, irregular slots only): θ = tr ε at every particle
    // and Σ V f = 0 with the correction, as on the lattice.
    let b = Body {
        case: "strain",
        cells: [1, 1, 1],
        m: 3.0,
        influence: "inverse_distance",
        pv: "lammps",
        correction: "position_aware",
    };
    let mut cfg = config(&b, "");
    cfg.lattice = None;
    cfg.mesh = Some(mesh::MeshSpec::Rectangle {
        cell: mesh::CellKind::Tri3,
        x: [0.0, 14.0 * A],
        y: [0.0, 10.0 * A],
        nx: 14,
        ny: 10,
    });
    let mut body = model(&cfg).expect("mesh model");
    let (n, d) = (body.num_particles(), body.dim());
    assert_eq!(n, 280);
    let h = [[2e-7, 0.7e-7], [0.7e-7, -1.3e-7]];
    let mut th = [Vec::new(), Vec::new()];
    for (s, t) in [1.0, -1.0].iter().zip(th.iter_mut()) {
        let u: Vec<f64> = body
            .positions()
            .chunks_exact(d)
            .flat_map(|x| (0..d).map(move |r| s * (h[r][0] * x[0] + h[r][1] * x[1])))
            .collect();
        body.set_displacement(&u).expect("u");
        *t = body.current_dilatation();
    }
    let tr = h[0][0] + h[1][1];
    let worst = th[0]
        .iter()
        .zip(&th[1])
        .map(|(a, b)| (0.5 * (a - b) - tr).abs() / tr.abs())
        .fold(0.0, f64::max);
    let u = random_u(&body, 1e-3, 2);
    body.set_displacement(&u).expect("u");
    body.evaluate_forces();
    let (mut sum, mut scale) = ([0.0; 2], 0.0);
    for i in 0..n {
        for k in 0..2 {
            let f = body.force_density()[i * 2 + k] * body.volumes()[i];
            sum[k] += f;
            scale += f.abs();
        }
    }
    let fs = sum[0].abs().max(sum[1].abs()) / scale;
    eprintln!("tri3 mesh: worst |θ − tr ε|/|tr ε| = {worst:.1e}, |Σf|/Σ|f| = {fs:.1e}");
    assert!(worst < 1e-9 && fs < 1e-14, "{worst:e} {fs:e}");
}

/// The correction's site of a model built with it.
fn site_of(m: &SolidModel) -> super::Site<'_> {
    let p = &m.params;
    super::Site {
        dim: p.dim,
        positions: &p.positions,
        volumes: &p.volumes,
        bonds: &m.bonds,
        weight: p.weight,
        block: &p.block_ids,
        materials: &p.materials,
    }
}

#[test]
fn classes_of_equal_families_give_every_particle_its_own_weights_and_stiffness_ratio() {
    // A notched plane-strain plate (two materials) and a 3D block: the weights and the
    // stiffness ratio computed once per class agree with computing them particle by
    // particle to rounding, and the classes are few.
    let body = |case, cells, m| Body {
        case,
        cells,
        m,
        influence: "one",
        pv: "lammps",
        correction: "position_aware",
    };
    let plate = config(
        &body("strain", [40, 24, 0], 3.015),
        "[[notch]]\nfrom = [0.02, 0.0]\nto = [0.02, 0.008]\n\
         [[block]]\nname = \"soft\"\nregion = { x = [0.0, 0.01], y = [0.0, 0.024] }\n\
         [block.material]\ndensity = 2000.0\nbulk_modulus = 1.0e9\nshear_modulus = 5.0e8\n\
         critical_stretch = inf\n",
    );
    let block = config(&body("3d", [14, 13, 12], 3.0), "");
    for (cfg, name) in [(plate, "plate"), (block, "block")] {
        let m = model(&cfg).expect(name);
        let site = site_of(&m);
        let n = m.num_particles();
        let classes = super::family_classes(&site);
        assert!(
            classes.reps.len() * 2 < n,
            "{name}: {} classes of {n}",
            classes.reps.len()
        );
        let own: Vec<(crate::kernel::ParticleWeights, f64)> = (0..n)
            .map(|i| {
                let mu = site.materials[site.block[i] as usize].mu;
                match site.dim {
                    2 => super::particle::<2, 3>(&super::family::<2>(&site, i), mu),
                    _ => super::particle::<3, 6>(&super::family::<3>(&site, i), mu),
                }
            })
            .collect();
        let corr = m.params.correction.as_ref().expect("corrected");
        // What the kernels use: the two weights of every bond, from the member's own
        // bond and the class's multipliers, against its own multipliers.
        for (i, (w, guard)) in own.iter().enumerate() {
            let got = corr.weights.get(i);
            let mut worst = 0.0f64;
            let mut scale = [0.0f64; 2];
            let each = |f: &mut dyn FnMut([f64; 2], [f64; 2])| match site.dim {
                2 => bond_pairs::<2>(&site, i, &got, w, f),
                _ => bond_pairs::<3>(&site, i, &got, w, f),
            };
            each(&mut |_, o| {
                scale[0] = scale[0].max(o[0].abs());
                scale[1] = scale[1].max(o[1].abs());
            });
            each(&mut |g, o| {
                worst = worst.max((g[0] - o[0]).abs() / scale[0]);
                worst = worst.max((g[1] - o[1]).abs() / scale[1]);
            });
            assert!(
                worst < 1e-9,
                "{name} particle {i}: bond weights differ by {worst:e}"
            );
            assert!((corr.guard[i] - guard).abs() < 1e-9, "{name} {i} guard");
        }
        // The stiffness ratio with one class per particle.
        let single = super::Classes {
            of: (0..n as u32).collect(),
            reps: (0..n).collect(),
        };
        let weights: Vec<_> = own.iter().map(|(w, _)| *w).collect();
        let ratio = super::stable::stiffness_ratio(&site, &single, &weights);
        for (i, (a, b)) in ratio.iter().zip(&corr.stiffness_ratio).enumerate() {
            assert!(
                (a - b).abs() < 1e-9 * a,
                "{name} {i}: ratio {a} against {b}"
            );
        }
    }
}

/// `f(got, own)`: the (dilatation, deviatoric) weights of each setup bond of `i` under
/// the multipliers `got` and `own`.
fn bond_pairs<const D: usize>(
    site: &super::Site,
    i: usize,
    got: &crate::kernel::ParticleWeights,
    own: &crate::kernel::ParticleWeights,
    f: &mut dyn FnMut([f64; 2], [f64; 2]),
) {
    use crate::kernel::{basis, bond_weights};
    for b in super::family::<D>(site, i) {
        let (phi, n) = basis::<D>(&b.xi, b.r0);
        let inv = 1.0 / (b.r0 * b.r0);
        let g = bond_weights::<D>(got, b.wr, b.r0, inv, &phi, &n);
        let o = bond_weights::<D>(own, b.wr, b.r0, inv, &phi, &n);
        f([g.0, g.1], [o.0, o.1]);
    }
}
