//! Mandel's problem (configs/mandel.toml): the two-way Biot coupling of the two real
//! servers in 2D plane strain, with rigid plates, against the series solution
//! (Abousleiman et al. 1996), and the Mandel-Cryer rise of the centre pressure above its
//! undrained value.

mod common;

use common::*;

const K: f64 = 5.5e9;
const G: f64 = 6.0e9;
const ALPHA: f64 = 1.0;
const STORAGE: f64 = 4.4444444444444444e-11;
const MOBILITY: f64 = 1.0e-15 / 1.0e-3;
/// Half-width a (m) and the plate stress σ = F/a (Pa).
const A: f64 = 0.0105;
const SIGMA: f64 = 1.0e6;
/// Height of the plate row above the mid-plane, m.
const Y_PLATE: f64 = 0.010;

struct Constants {
    nu: f64,
    nu_u: f64,
    b: f64,
    c: f64,
    p0: f64,
    roots: Vec<f64>,
}

fn constants() -> Constants {
    let ku = K + ALPHA * ALPHA / STORAGE;
    let b = ALPHA / (STORAGE * ku);
    let poisson = |k: f64| (3.0 * k - 2.0 * G) / (2.0 * (3.0 * k + G));
    let (nu, nu_u) = (poisson(K), poisson(ku));
    let c = 2.0 * MOBILITY * b * b * G * (1.0 - nu) * (1.0 + nu_u).powi(2)
        / (9.0 * (1.0 - nu_u) * (nu_u - nu));
    // tan α = C α, one root in each ((n−1)π, (n−1)π + π/2), by bisection.
    let cc = (1.0 - nu) / (nu_u - nu);
    let roots = (0..300)
        .map(|n| {
            let (mut lo, mut hi) = (
                n as f64 * std::f64::consts::PI + 1e-12,
                (n as f64 + 0.5) * std::f64::consts::PI - 1e-12,
            );
            for _ in 0..200 {
                let m = 0.5 * (lo + hi);
                if m.tan() - cc * m < 0.0 {
                    lo = m;
                } else {
                    hi = m;
                }
            }
            0.5 * (lo + hi)
        })
        .collect();
    Constants {
        nu,
        nu_u,
        b,
        c,
        p0: b * (1.0 + nu_u) * SIGMA / 3.0,
        roots,
    }
}

impl Constants {
    fn decay(&self, an: f64, t: f64) -> f64 {
        (-an * an * self.c * t / (A * A)).exp()
    }

    /// Pore pressure at x (m from the centre) and t (s).
    fn pressure(&self, x: f64, t: f64) -> f64 {
        let s: f64 = self
            .roots
            .iter()
            .map(|&an| {
                an.sin() / (an - an.sin() * an.cos())
                    * ((an * x / A).cos() - an.cos())
                    * self.decay(an, t)
            })
            .sum();
        2.0 * self.p0 * s
    }

    /// Vertical displacement of the plate row (y = `Y_PLATE`) at t.
    fn plate_displacement(&self, t: f64) -> f64 {
        let s: f64 = self
            .roots
            .iter()
            .map(|&an| an.sin() * an.cos() / (an - an.sin() * an.cos()) * self.decay(an, t))
            .sum();
        let strain = -SIGMA * (1.0 - self.nu) / (2.0 * G) + SIGMA * (1.0 - self.nu_u) / G * s;
        strain * Y_PLATE
    }
}

#[test]
fn the_series_solution_is_what_the_config_says() {
    let k = constants();
    assert!((k.nu - 0.1).abs() < 1e-9 && (k.nu_u - 0.4).abs() < 1e-9);
    assert!((k.b / 0.80357 - 1.0).abs() < 1e-4 && (k.p0 / 3.75e5 - 1.0).abs() < 1e-9);
    // Mandel's c is the one-dimensional consolidation coefficient of the same material.
    let cv = MOBILITY / (STORAGE + ALPHA * ALPHA / (K + 4.0 * G / 3.0));
    assert!((k.c / cv - 1.0).abs() < 1e-9, "{} {cv}", k.c);
    // Undrained and uniform at t = 0 (the series converges slowly there), drained late;
    // the plate moves from the undrained to the drained plane-strain strain.
    assert!((k.pressure(0.0, 0.0) / k.p0 - 1.0).abs() < 3e-3);
    assert!((k.pressure(0.5 * A, 1e-9) / k.p0 - 1.0).abs() < 3e-3);
    assert!(k.pressure(0.0, 1.0) < 1e-6 * k.p0);
    let undrained = -SIGMA * (1.0 - k.nu_u) / (2.0 * G) * Y_PLATE;
    assert!((k.plate_displacement(0.0) / undrained - 1.0).abs() < 1e-3);
    let drained = -SIGMA * (1.0 - k.nu) / (2.0 * G) * Y_PLATE;
    assert!((k.plate_displacement(1.0) / drained - 1.0).abs() < 1e-9);
    // The Mandel-Cryer effect: the centre rises about 9 % above p0 near t c/a² = 0.07.
    let t = 0.07 * A * A / k.c;
    assert!(k.pressure(0.0, t) > 1.08 * k.p0);
}

#[test]
fn implicit_coupling_matches_mandel_and_shows_the_mandel_cryer_rise() {
    let text = std::fs::read_to_string(configs_dir().join("mandel.toml")).unwrap();
    let case = Case::new("mandel-implicit");
    let out = case.run(&case.write_config(&text));
    assert!(out.status.success(), "{}", stderr(&out));
    let (_, q) = read_qoi(&case.out());
    let k = constants();
    let times = &q["time [s]"];
    assert_eq!(times.len(), 40);
    let probes = [
        ("flow.p_centre [Pa]", 0.0, 0.03),
        ("flow.p_half [Pa]", 0.5 * A, 0.045),
        // Two cells from the drained side, where the early front is least resolved.
        ("flow.p_edge [Pa]", 0.0084, 0.07),
    ];
    // The table of the docs (`cargo test --test mandel -- --nocapture`): computed /
    // series over p0, and the plate displacement's error.
    eprintln!("| t c/a² | centre | x = a/2 | x = 8.4 mm | plate displacement |");
    for w in [0usize, 1, 3, 5, 7, 9, 19, 39] {
        let t = times[w];
        let cells: Vec<String> = probes
            .iter()
            .map(|(key, x, _)| {
                format!("{:.3} / {:.3}", q[*key][w] / k.p0, k.pressure(*x, t) / k.p0)
            })
            .collect();
        let plate = q["solid.plate_displacement [m]"][w] / k.plate_displacement(t) - 1.0;
        eprintln!(
            "| {:.3} | {} | {:+.1} % |",
            t * k.c / (A * A),
            cells.join(" | "),
            100.0 * plate
        );
    }
    for (key, x, tol) in probes {
        for (w, &t) in times.iter().enumerate() {
            let err = (q[key][w] - k.pressure(x, t)) / k.p0;
            assert!(
                err.abs() < tol,
                "{key} window {}: {} against {} ({err:+.4} of p0)",
                w + 1,
                q[key][w],
                k.pressure(x, t)
            );
        }
    }
    for (w, &t) in times.iter().enumerate() {
        let (got, want) = (
            q["solid.plate_displacement [m]"][w],
            k.plate_displacement(t),
        );
        assert!(
            (got / want - 1.0).abs() < 0.02,
            "plate window {}: {got} against {want}",
            w + 1
        );
    }
    // The centre pressure rises above its first-window value, peaks near t c/a² = 0.07
    // above the undrained p0, then falls.
    let centre = &q["flow.p_centre [Pa]"];
    let (peak_w, peak) = centre
        .iter()
        .copied()
        .enumerate()
        .fold((0, f64::MIN), |b, (w, p)| if p > b.1 { (w, p) } else { b });
    let peak_time = times[peak_w] * k.c / (A * A);
    assert!(peak > 1.03 * centre[0], "no rise: {centre:?}");
    assert!(peak > 1.07 * k.p0, "peak {peak} of p0 {}", k.p0);
    assert!(
        (0.03..0.12).contains(&peak_time),
        "peak at t c/a² = {peak_time}"
    );
    assert!(centre[39] < 0.7 * peak);
}
