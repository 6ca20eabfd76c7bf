//! Traction and pressure boundaries, and the `reaction` / `strain` QoIs, against closed
//! forms: total applied force = traction × area on lattice faces, bars under an end
//! traction (quasi-static ADR), a thick cylinder under internal pressure (Lamé), the time
//! tables with Verlet and across a snapshot / restore.

use super::*;
use crate::test_support::model;

fn qoi(m: &SolidModel, name: &str) -> f64 {
    m.qois()
        .into_iter()
        .find(|q| q.name == name)
        .unwrap_or_else(|| panic!("no qoi `{name}`"))
        .value
}

/// Σ_i V_i b_i of the loads alone (body force excluded), `dim` values, N (N/m in 2D).
fn applied(m: &SolidModel) -> Vec<f64> {
    let l = m.loads();
    let t = m.state().load_time;
    (0..l.terms.len()).fold(vec![0.0; m.dim()], |acc, k| {
        let f = l.term_force(k, t, m.volumes());
        acc.iter().zip(&f).map(|(a, b)| a + b).collect()
    })
}

fn boundary(name: &str, region: &str, body: &str) -> String {
    format!("[[boundary]]\nname = \"{name}\"\nregion = {region}\n{body}")
}

/// A bar along x, `n` cells long and `w` × `w` (2D plane stress: `w` high) in section: the
/// first layer on an x roller (`left`, free to contract laterally), the last layer pulled
/// by `load` (`pull`); QoIs `u_end` (mean u_x of the last layer), `eps` (strain
/// between gauge boxes 2a long at L/4 and 3L/4), `r` (x reaction of `left`). Returns the
/// model after one ADR load step, L − a (the distance between the two end layers) and the
/// end area A.
fn bar(dim: usize, n: usize, w: usize, load: &str, correction: &str) -> (SolidModel, f64, f64) {
    let (l, h) = (n as f64 * A, w as f64 * A);
    let bx = |x0: f64, x1: f64| {
        let z = if dim == 3 {
            format!(", z = [0.0, {h:e}]")
        } else {
            String::new()
        };
        format!("{{ x = [{x0:e}, {x1:e}], y = [0.0, {h:e}]{z} }}")
    };
    let extra = format!(
        "correction = \"{correction}\"\n\
         [integrator]\nkind = \"adr\"\ntolerance = 1.0e-9\nmax_iterations = 400000\n{}{}\
         [[qoi]]\nkind = \"region\"\nname = \"u_end\"\nfield = \"displacement_x\"\n\
         stat = \"mean\"\nregion = {}\n\
         [[qoi]]\nkind = \"strain\"\nname = \"eps\"\ncomponent = \"x\"\n\
         region_a = {}\nregion_b = {}\n\
         [[qoi]]\nkind = \"reaction\"\nname = \"r\"\nboundary = \"left\"\ncomponent = \"x\"\n",
        boundary(
            "left",
            &bx(0.0, A),
            "kind = \"roller\"\ncomponent = \"x\"\n"
        ),
        boundary("pull", &bx(l - A, l), load),
        bx(l - A, l),
        bx(0.25 * l, 0.25 * l + 2.0 * A),
        bx(0.75 * l - 2.0 * A, 0.75 * l),
    );
    let cfg = if dim == 3 {
        let mut c = cube(n, "one", &extra);
        let lat = c.lattice.as_mut().expect("lattice");
        lat.y = [0.0, h];
        lat.z = Some([0.0, h]);
        c
    } else {
        plate(n, w, "stress", &extra)
    };
    let mut m = model(&cfg).expect("model");
    let st = m.advance(0.0, 1.0).expect("adr converges");
    eprintln!("bar {dim}D {n} × {w} ({correction}): {st:?}");
    let area = if dim == 3 { h * h } else { h };
    (m, l - A, area)
}

/// 2D plane-strain lattice annulus centred at (c, c), c = 24a: particles with
/// R < r < b (R = 8a, b = 24a; staircase circles cut with `lattice.remove` rows), internal
/// pressure `p` on a box of half-width R + 4a around the hole (`normal = "particle"`).
fn annulus(p: f64, extra: &str) -> (SolidConfig, f64, f64, f64) {
    let (r_in, r_out, c) = (8.0 * A, 24.0 * A, 24.0 * A);
    let w = r_in + 4.0 * A;
    let load = boundary(
        "borehole",
        &format!(
            "{{ x = [{:e}, {:e}], y = [{:e}, {:e}] }}",
            c - w,
            c + w,
            c - w,
            c + w
        ),
        &format!("kind = \"pressure\"\nvalue = {p:e}\nnormal = \"particle\"\n"),
    );
    let mut cfg = plate(48, 48, "strain", &format!("{extra}{load}"));
    let lat = cfg.lattice.as_mut().expect("lattice");
    for j in 0..48 {
        let y = (j as f64 + 0.5) * A - c;
        let row = [y + c - 0.25 * A, y + c + 0.25 * A];
        if y.abs() < r_in {
            let h = (r_in * r_in - y * y).sqrt();
            lat.remove.push(crate::config::RegionConfig {
                x: [c - h, c + h],
                y: row,
                z: None,
                r: None,
            });
        }
        let h = (r_out * r_out - y * y).sqrt() + 1.0e-9 * A;
        lat.remove.push(crate::config::RegionConfig {
            x: [c + h, 2.0 * c],
            y: row,
            z: None,
            r: None,
        });
        lat.remove.push(crate::config::RegionConfig {
            x: [0.0, c - h],
            y: row,
            z: None,
            r: None,
        });
    }
    (cfg, r_in, r_out, c)
}

/// Young's modulus of the 3D (`tests3d` cube) and 2D materials, Pa.
fn young(dim: usize) -> f64 {
    let (k, mu) = if dim == 3 { (K3, MU3) } else { (K2, MU2) };
    9.0 * k * mu / (3.0 * k + mu)
}

#[test]
fn traction_and_face_pressure_total_traction_times_area_on_lattice_faces() {
    // Layer scheme: b = t/d on the set, d = layers × a, so Σ V b = t × (Σ V / d) = t × A
    // for whole lattice layers (to round-off).
    let close = |got: &[f64], want: &[f64]| {
        let scale = want.iter().fold(0.0f64, |m, w| m.max(w.abs()));
        got.iter()
            .zip(want)
            .all(|(g, w)| (g - w).abs() <= 1e-12 * scale)
    };
    let t = [1.0e6, -3.0e5];
    let p = 2.0e6;
    let extra = format!(
        "{}{}{}",
        boundary(
            "end",
            "{ x = [10.0e-3, 12.0e-3], y = [0.0, 8.0e-3] }",
            &format!("kind = \"traction\"\nvector = [{:e}, {:e}]\n", t[0], t[1]),
        ),
        boundary(
            "top",
            "{ x = [0.0, 12.0e-3], y = [7.0e-3, 8.0e-3] }",
            &format!("kind = \"pressure\"\nvalue = {p:e}\n"),
        ),
        boundary(
            "g",
            "{ x = [11.0e-3, 12.0e-3], y = [7.0e-3, 8.0e-3] }",
            "kind = \"body_force\"\nvector = [5.0e8, 0.0]\n",
        ),
    );
    let m = model(&plate(12, 8, "stress", &extra)).expect("model");
    let loads = m.loads();
    assert_eq!(loads.terms.len(), 2);
    assert_eq!(loads.terms[0].normal.as_deref(), Some(&[1.0, 0.0][..]));
    assert_eq!(loads.terms[0].thickness, Some(2.0 * A));
    assert_eq!(loads.terms[1].normal.as_deref(), Some(&[0.0, 1.0][..]));
    assert_eq!(loads.terms[1].thickness, Some(A));
    let f0 = loads.term_force(0, 0.0, m.volumes());
    let f1 = loads.term_force(1, 0.0, m.volumes());
    eprintln!("end traction total {f0:?} N/m, top pressure total {f1:?} N/m");
    assert!(close(&f0, &[t[0] * 8.0 * A, t[1] * 8.0 * A]), "{f0:?}");
    assert!(close(&f1, &[0.0, -p * 12.0 * A]), "{f1:?}");
    // The corner particle carries the body force and both loads.
    let i = (0..m.num_particles())
        .find(|&i| m.positions()[2 * i] > 11.0e-3 && m.positions()[2 * i + 1] > 7.0e-3)
        .expect("corner");
    let b = m.external_force_density().expect("loads");
    let want = [5.0e8 + t[0] / (2.0 * A), t[1] / (2.0 * A) - p / A];
    assert!(
        close(&b[2 * i..2 * i + 2], &want),
        "{:?}",
        &b[2 * i..2 * i + 2]
    );

    // 3D: a component traction from a table on the top face (normal +z, one layer).
    let extra = boundary(
        "top",
        "{ x = [0.0, 6.0e-3], y = [0.0, 6.0e-3], z = [5.0e-3, 6.0e-3] }",
        "kind = \"traction\"\ncomponent = \"z\"\ntable = [[0.0, 2.0e6], [1.0, 4.0e6]]\n",
    );
    let m = model(&cube(6, "one", &extra)).expect("model");
    assert_eq!(
        m.loads().terms[0].normal.as_deref(),
        Some(&[0.0, 0.0, 1.0][..])
    );
    for (time, tz) in [(0.0, 2.0e6), (0.25, 2.5e6), (2.0, 4.0e6)] {
        let f = m.loads().term_force(0, time, m.volumes());
        assert!(close(&f, &[0.0, 0.0, tz * 36.0 * A * A]), "{time}: {f:?}");
    }
    assert!(close(&applied(&m), &[0.0, 0.0, 2.0e6 * 36.0 * A * A]));
}

#[test]
fn loads_on_mesh_particles_use_the_documented_estimates() {
    // Particles at the centroids of a 30 × 12 quad mesh of 1 mm squares: the layer
    // scheme's thickness (spread along N + mean particle size) and the first-moment
    // scheme's C (the largest family sum, a bulk particle's) are exact for square cells,
    // so both totals are exact as on the lattice.
    let to_mesh = |mut cfg: SolidConfig| {
        cfg.lattice = None;
        cfg.mesh = Some(mesh::MeshSpec::Rectangle {
            cell: mesh::CellKind::Quad4,
            x: [0.0, 30.0e-3],
            y: [0.0, 12.0e-3],
            nx: 30,
            ny: 12,
        });
        cfg
    };
    let t = 1.0e6;
    let extra = format!(
        "{}{}",
        boundary(
            "end",
            "{ x = [28.0e-3, 30.0e-3], y = [0.0, 12.0e-3] }",
            &format!("kind = \"traction\"\ncomponent = \"x\"\nvalue = {t:e}\n"),
        ),
        boundary(
            "top",
            "{ x = [10.0e-3, 20.0e-3], y = [8.0e-3, 12.0e-3] }",
            &format!("kind = \"pressure\"\nvalue = {t:e}\nnormal = \"particle\"\n"),
        ),
    );
    let m = model(&to_mesh(plate(30, 12, "strain", &extra))).expect("model");
    let loads = m.loads();
    let f0 = loads.term_force(0, 0.0, m.volumes());
    let f1 = loads.term_force(1, 0.0, m.volumes());
    let thickness = loads.terms[0].thickness.expect("layer scheme");
    eprintln!(
        "mesh particles: traction total {f0:?} (d = {:.6} a), particle-normal pressure total \
         {f1:?} = {:.6} p·10a",
        thickness / A,
        -f1[1] / (t * 10.0 * A)
    );
    assert!((thickness - 2.0 * A).abs() < 1e-9 * A);
    assert!((f0[0] - t * 12.0 * A).abs() < 1e-9 * t * 12.0 * A, "{f0:?}");
    assert!((-f1[1] / (t * 10.0 * A) - 1.0).abs() < 1e-9, "{f1:?}");
}

#[test]
fn particle_normal_pressure_is_exact_on_a_flat_face_away_from_edges() {
    // First-moment scheme b_i = p M_i / C: the columns of a flat lattice face receive
    // exactly p × their area along −N (Σ_k Σ_{p ≥ k+1} p = Σ_p p², cubic symmetry), as
    // long as the set holds the whole δ-deep layer and no other surface is within δ.
    // Particles deeper than δ get nothing.
    let p = 3.0e6;
    let cases = [
        (
            plate(
                30,
                12,
                "strain",
                &boundary(
                    "top",
                    "{ x = [10.0e-3, 20.0e-3], y = [8.0e-3, 12.0e-3] }",
                    &format!("kind = \"pressure\"\nvalue = {p:e}\nnormal = \"particle\"\n"),
                ),
            ),
            vec![0.0, -p * 10.0 * A],
            vec![30.0 * A, 12.0 * A],
        ),
        (
            cube(
                12,
                "one",
                &boundary(
                    "top",
                    "{ x = [4.0e-3, 8.0e-3], y = [4.0e-3, 8.0e-3], z = [8.0e-3, 12.0e-3] }",
                    &format!("kind = \"pressure\"\nvalue = {p:e}\nnormal = \"particle\"\n"),
                ),
            ),
            vec![0.0, 0.0, -p * 16.0 * A * A],
            vec![12.0 * A; 3],
        ),
    ];
    for (cfg, want, extent) in cases {
        let m = model(&cfg).expect("model");
        let d = m.dim();
        let f = applied(&m);
        let err = f
            .iter()
            .zip(&want)
            .map(|(g, w)| (g - w).abs())
            .fold(0.0, f64::max)
            / want[d - 1].abs();
        let term = &m.loads().terms[0];
        let layers = term.particles.len() / if d == 3 { 16 } else { 10 };
        let deepest = term
            .particles
            .iter()
            .map(|&i| depth(&m, i as usize, &extent))
            .fold(0.0, f64::max);
        eprintln!(
            "{d}D particle-normal pressure: total {f:?}, relative error {err:.2e}, {} loaded \
             particles ({layers} layers), deepest {:.2} a",
            term.particles.len(),
            deepest / A
        );
        assert!(err < 1e-12, "{err}");
        assert_eq!(layers, 3, "the layers within δ = 3.015 a");
        assert!(deepest < DELTA);
    }
}

#[test]
fn bars_under_an_end_traction_stretch_by_sigma_l_over_e() {
    // Uniaxial stress σ: ε = σ/E and the end layer moves σ(L − a)/E (the roller layer
    // stays at u_x = 0; the two end layers are L − a apart). With the default LPS
    // correction bars come within a few % of E (measured: 2D plane stress 40 × 6:
    // u_end 1.0046, ε 1.0050; 3D 24 × 4 × 4: 1.0170, 1.0188); plain LPS (`correction =
    // "none"`, ω = 1, δ = 3.015a) is 18–21 % stiffer (0.831 / 0.814 and 0.820 / 0.795), so
    // the bounds are 1 % (2D) and 2.5 % (3D) with the correction, and plain LPS must come
    // out at least 10 % stiff (else this bar would not show what the correction does).
    // Equilibrium is exact whatever the model: the roller's reaction is −σA to the ADR
    // tolerance (measured < 1e-8 relative).
    let sigma = 1.0e6;
    let cases = [
        (2, 40, 6, "position_aware", 0.99..1.01),
        (3, 24, 4, "position_aware", 0.975..1.025),
        (2, 40, 6, "none", 0.75..0.90),
    ];
    for (dim, n, w, corr, range) in cases {
        let t = if dim == 3 { ", 0.0, 0.0" } else { ", 0.0" };
        let load = format!("kind = \"traction\"\nvector = [{sigma:e}{t}]\n");
        let (m, len, area) = bar(dim, n, w, &load, corr);
        let e = young(dim);
        let u_end = qoi(&m, "u_end") / (sigma * len / e);
        let eps = qoi(&m, "eps") / (sigma / e);
        let r = qoi(&m, "r") / (-sigma * area) - 1.0;
        let f = applied(&m)[0] / (sigma * area) - 1.0;
        eprintln!(
            "  u_end/(σ(L−a)/E) = {u_end:.4}, ε/(σ/E) = {eps:.4}, r/(−σA) − 1 = {r:.2e}, \
             applied/(σA) − 1 = {f:.2e}"
        );
        assert!(range.contains(&u_end), "{dim}D {corr}: u_end {u_end}");
        assert!(range.contains(&eps), "{dim}D {corr}: ε {eps}");
        assert!(r.abs() < 1e-7, "{dim}D {corr}: reaction {r}");
        assert!(f.abs() < 1e-12, "{dim}D {corr}: applied {f}");
        assert_eq!(
            m.qois()
                .iter()
                .find(|q| q.name == "r")
                .map(|q| q.unit.as_str()),
            Some(if dim == 3 { "N" } else { "N/m" })
        );
    }
    // A pressure p on the end face compresses: u_end = −p(L − a)/E, reaction +pA.
    let p = 2.0e6;
    let (m, len, area) = bar(
        2,
        40,
        6,
        &format!("kind = \"pressure\"\nvalue = {p:e}\n"),
        "position_aware",
    );
    let u_end = qoi(&m, "u_end") / (-p * len / young(2));
    let r = qoi(&m, "r") / (p * area) - 1.0;
    eprintln!("  pressure: u_end/(−p(L−a)/E) = {u_end:.4}, r/(pA) − 1 = {r:.2e}");
    assert!((u_end - 1.0).abs() < 0.02, "{u_end}");
    assert!(r.abs() < 1e-7, "{r}");
}

#[test]
fn a_thick_cylinder_under_internal_pressure_follows_lame() {
    // Plane strain annulus R = 8a, b = 24a (staircase circles), internal pressure p with
    // particle normals, quasi-static. Lamé:
    // u(r) = p R² [(1 − 2ν) r + b²/r] / (2μ(b² − R²)).
    // The first-moment scheme is exact on flat faces but overloads a surface curved by
    // radius R by ≈ 0.15 δ/R (continuum integral: +5.5 % at R = 2.65 δ, +1.8 % at 10 δ):
    // the x force on the right half of the hole is p·2R × 1.055 (measured 1.0551), and
    // the net force vanishes. The wall's u_r / Lamé (r from R + δ to b − δ) depends on the
    // model; the bound is loose (15 %), the sign and magnitude are what is checked.
    let p = 1.0e6;
    for correction in ["position_aware", "none"] {
        let (cfg, r_in, r_out, c) = annulus(
            p,
            &format!(
                "correction = \"{correction}\"\n\
                 [integrator]\nkind = \"adr\"\ntolerance = 1.0e-8\nmax_iterations = 400000\n"
            ),
        );
        let mut m = model(&cfg).expect("model");
        let np = m.num_particles();
        let x = m.positions().to_vec();
        let term = m.loads().terms[0].clone();
        let right: f64 = term
            .particles
            .iter()
            .enumerate()
            .filter(|(_, &i)| x[2 * i as usize] > c)
            .map(|(k, &i)| m.volumes()[i as usize] * p * term.unit[2 * k])
            .sum();
        let right = right / (p * 2.0 * r_in);
        let net = applied(&m);
        let st = m.advance(0.0, 1.0).expect("adr converges");
        let nu = (3.0 * K2 - 2.0 * MU2) / (2.0 * (3.0 * K2 + MU2));
        let lame = |r: f64| {
            p * r_in * r_in / (2.0 * MU2 * (r_out * r_out - r_in * r_in))
                * ((1.0 - 2.0 * nu) * r + r_out * r_out / r)
        };
        let u = m.displacement();
        let (mut num, mut den) = (0.0, 0.0);
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        let mut bins = vec![(0.0, 0.0); 16];
        for i in 0..np {
            let (dx, dy) = (x[2 * i] - c, x[2 * i + 1] - c);
            let r = dx.hypot(dy);
            let ur = (u[2 * i] * dx + u[2 * i + 1] * dy) / r;
            let k = ((r - r_in) / (r_out - r_in) * 16.0) as usize;
            bins[k.min(15)].0 += ur;
            bins[k.min(15)].1 += lame(r);
            if r > r_in + DELTA && r < r_out - DELTA {
                num += ur;
                den += lame(r);
            }
        }
        for (a, b) in &bins {
            lo = lo.min(a / b);
            hi = hi.max(a / b);
        }
        eprintln!(
            "thick cylinder, {correction} ({np} particles, {st:?}): right-half force / (p·2R) \
             = {right:.4}, net {net:?} N/m, wall u_r / Lamé = {:.4} (16 radial bins \
             {lo:.4}..{hi:.4})",
            num / den
        );
        assert!(net.iter().all(|f| f.abs() < 1e-9 * p * r_in), "{net:?}");
        assert!((1.03..1.08).contains(&right), "{right}");
        if correction == "position_aware" {
            assert!((num / den - 1.0).abs() < 0.15, "{}", num / den);
            assert!(lo > 0.8 && hi < 1.25, "{lo} {hi}");
        } else {
            assert!(lo > 0.0, "outwards everywhere: {lo}");
        }
    }
}

#[test]
fn load_tables_follow_time_and_replay_bit_identically_after_restore() {
    // A traction table on the right end of a plate (left end fixed). Verlet: after each
    // window the body force of the loaded layer is table(t_end)/a and the state holds
    // t_end; ADR (a pressure table): one load step per window. Both: snapshot after
    // window 1, run windows 2–3, restore the snapshot (into the same model and into a new
    // one, whose body force starts at t = 0) and run them again: the same bits.
    let left = boundary(
        "left",
        "{ x = [0.0, 1.0e-3], y = [0.0, 6.0e-3] }",
        "kind = \"fixed\"\n",
    );
    let right = "{ x = [19.0e-3, 20.0e-3], y = [0.0, 6.0e-3] }";
    let qois =
        "[[qoi]]\nkind = \"reaction\"\nname = \"r\"\nboundary = \"left\"\ncomponent = \"x\"\n\
                [[qoi]]\nkind = \"strain\"\nname = \"eps\"\ncomponent = \"x\"\n\
                region_a = { x = [4.0e-3, 6.0e-3], y = [0.0, 6.0e-3] }\n\
                region_b = { x = [14.0e-3, 16.0e-3], y = [0.0, 6.0e-3] }\n";
    let table = "table = [[0.0, 0.0], [2.0e-6, 1.0e6], [4.0e-6, 1.0e6]]\n";
    let cases = [
        (
            format!(
                "{left}{}{qois}",
                boundary(
                    "pull",
                    right,
                    &format!("kind = \"traction\"\ncomponent = \"x\"\n{table}")
                )
            ),
            1.0,
        ),
        (
            format!(
                "[integrator]\nkind = \"adr\"\ntolerance = 1.0e-8\n{left}{}{qois}",
                boundary("push", right, &format!("kind = \"pressure\"\n{table}"))
            ),
            -1.0,
        ),
    ];
    let times = [0.0, 1.0e-6, 2.5e-6, 5.0e-6];
    let tab = |t: f64| {
        if t < 2.0e-6 {
            t / 2.0e-6 * 1.0e6
        } else {
            1.0e6
        }
    };
    for (extra, sign) in cases {
        let cfg = plate(20, 6, "strain", &extra);
        let mut m = model(&cfg).expect("model");
        let loaded = m.loads().terms[0].particles[0] as usize;
        let mut snap = Vec::new();
        let mut first = Vec::new();
        for k in 1..times.len() {
            m.advance(times[k - 1], times[k]).expect("advance");
            assert_eq!(m.state().load_time, times[k]);
            let b = m.external_force_density().expect("loads")[2 * loaded];
            let want = sign * tab(times[k]) / A;
            assert!((b - want).abs() <= 1e-12 * 1e6 / A, "{b} vs {want}");
            if k == 1 {
                snap = m.snapshot();
            } else {
                first.push((m.state().clone(), m.qois()));
            }
        }
        // Can fail: the load moves the loaded end along its sign.
        assert!(sign * m.displacement()[2 * loaded] > 0.0);
        assert!(sign * qoi(&m, "r") < 0.0, "the grip holds against the load");
        let mut fresh = model(&cfg).expect("model");
        for target in [&mut m, &mut fresh] {
            target.restore(&snap).expect("restore");
            let b = target.external_force_density().expect("loads")[2 * loaded];
            assert_eq!(b, sign * tab(times[1]) / A);
            for (k, want) in (2..times.len()).zip(&first) {
                target.advance(times[k - 1], times[k]).expect("advance");
                assert!(target.state() == &want.0, "window {k}: state after restore");
                let bits = |q: &[crate::QoiValue]| -> Vec<u64> {
                    q.iter().map(|q| q.value.to_bits()).collect()
                };
                assert_eq!(bits(&target.qois()), bits(&want.1), "window {k}: QoIs");
            }
        }
    }
}

#[test]
fn the_strain_qoi_of_a_linear_field_is_its_gradient() {
    // u_x = 2e-6 x + 1e-6 y (+ const): gauge boxes with the same mean y give exactly
    // H_xx; along y (boxes with the same mean x) H_yy = −3e-6.
    let mut cfg = plate(20, 12, "strain", "");
    #[rustfmt::skip]
    let h = Matrix3::new(
        2e-6, 1e-6, 0.0,
        0.0, -3e-6, 0.0,
        0.0, 0.0, 0.0,
    );
    with_gradient(&mut cfg, &h, &[4.0e-3, 1.0e-3, 0.0]);
    let q = |name: &str, c: &str, a: &str, b: &str| {
        parse(&format!(
            "[lattice]\nx = [0.0, 1.0]\ny = [0.0, 1.0]\nspacing = 1.0\n[material]\ndensity = 1.0\n\
             bulk_modulus = 1.0\nshear_modulus = 1.0\ncritical_stretch = inf\n[model]\n\
             plane = \"strain\"\nhorizon = 1.0\ninfluence = \"one\"\n\
             [[qoi]]\nkind = \"strain\"\nname = \"{name}\"\ncomponent = \"{c}\"\n\
             region_a = {a}\nregion_b = {b}\n"
        ))
        .qoi
        .remove(0)
    };
    cfg.qoi = vec![
        q(
            "exx",
            "x",
            "{ x = [1.0e-3, 4.0e-3], y = [0.0, 12.0e-3] }",
            "{ x = [15.0e-3, 19.0e-3], y = [0.0, 12.0e-3] }",
        ),
        q(
            "eyy",
            "y",
            "{ x = [0.0, 20.0e-3], y = [0.0, 2.0e-3] }",
            "{ x = [0.0, 20.0e-3], y = [9.0e-3, 12.0e-3] }",
        ),
    ];
    let m = model(&cfg).expect("model");
    let units: Vec<_> = m.qois()[5..].iter().map(|q| q.unit.clone()).collect();
    assert_eq!(units, ["-", "-"]);
    let (exx, eyy) = (qoi(&m, "exx"), qoi(&m, "eyy"));
    eprintln!("strain of a linear field: exx {exx:e} (2e-6), eyy {eyy:e} (−3e-6)");
    assert!((exx - 2e-6).abs() < 1e-12 * 2e-6, "{exx}");
    assert!((eyy + 3e-6).abs() < 1e-12 * 3e-6, "{eyy}");
}

#[test]
fn bad_load_sets_and_gauges_are_refused_at_construction() {
    let build = |extra: &str| match model(&plate(12, 8, "strain", extra)) {
        Err(crate::SolidError::Config(e)) => e,
        other => panic!("expected a config error, got {:?}", other.map(|_| ())),
    };
    // A set without a free surface (its families are complete): no normal.
    let e = build(&boundary(
        "inside",
        "{ x = [4.0e-3, 8.0e-3], y = [3.0e-3, 5.0e-3] }",
        "kind = \"traction\"\nvector = [1.0, 0.0]\n",
    ));
    assert_eq!(e.key, "boundary[0].region");
    assert!(e.reason.contains("no free surface"), "{e}");
    let e = build(&boundary(
        "inside",
        "{ x = [4.0e-3, 8.0e-3], y = [3.5e-3, 4.5e-3] }",
        "kind = \"pressure\"\nvalue = 1.0\nnormal = \"particle\"\n",
    ));
    assert_eq!(e.key, "boundary[0].region");
    assert!(e.reason.contains("no free surface"), "{e}");
    // The whole plate: the missing neighbours balance.
    let e = build(&boundary(
        "all",
        "{ x = [0.0, 12.0e-3], y = [0.0, 8.0e-3] }",
        "kind = \"pressure\"\nvalue = 1.0\n",
    ));
    assert_eq!(e.key, "boundary[0].region");
    let e = build(&boundary(
        "off",
        "{ x = [20.0e-3, 30.0e-3], y = [0.0, 8.0e-3] }",
        "kind = \"pressure\"\nvalue = 1.0\n",
    ));
    assert_eq!(e.key, "boundary[0].region");
    assert!(e.reason.contains("selects no particle"), "{e}");
    let gauge = |a: &str, b: &str| {
        format!(
            "[[qoi]]\nkind = \"strain\"\nname = \"e\"\ncomponent = \"x\"\n\
             region_a = {a}\nregion_b = {b}\n"
        )
    };
    let e = build(&gauge(
        "{ x = [30.0e-3, 31.0e-3], y = [0.0, 8.0e-3] }",
        "{ x = [8.0e-3, 9.0e-3], y = [0.0, 8.0e-3] }",
    ));
    assert_eq!(e.key, "qoi[0].region_a");
    assert!(e.reason.contains("selects no particle"), "{e}");
    let e = build(&gauge(
        "{ x = [2.0e-3, 3.0e-3], y = [0.0, 8.0e-3] }",
        "{ x = [2.0e-3, 3.0e-3], y = [0.0, 4.0e-3] }",
    ));
    assert_eq!(e.key, "qoi[0].region_b");
    assert!(e.reason.contains("gauge length is zero"), "{e}");
}
