//! The acceptance of issue 10 in small: with the correction, E and ν within 2 % of the
//! input in the bulk and within 5 % on a bar 4δ wide with free lateral faces (plain LPS
//! printed beside). `scripts/bench-lps-constants.sh` runs the full table.

use super::measure::{bar, bulk_stiffness, to_3d, Apparent};
use super::tests::{build, central, e0, Body, A, NU};

/// (E/E0, ν) of the bulk and of a bar 4δ wide, 12δ long, gauge = its middle 4δ.
fn measure(case: &str, m: f64, correction: &str) -> ((f64, f64), (f64, f64)) {
    let mi = m as usize;
    let n = 2 * mi + 3;
    let body = |cells| Body {
        case,
        cells,
        m,
        influence: "one",
        pv: "none",
        correction,
    };
    let mut blk = build(&body([n, n, n]));
    let i = central(&blk);
    let a = Apparent::from_stiffness(&bulk_stiffness(&mut blk, i, 1e-6));
    let strain = case == "strain";
    let (eb, nb) = to_3d(strain, a.e, a.nu);
    let (w, l) = (4 * mi, 12 * mi);
    let mut bm = build(&body([l, w, w]));
    let delta = m * A;
    let r = bar(&mut bm, 1e-6, [4.0 * delta, 8.0 * delta], 1e-9, 5000);
    let (es, ns) = to_3d(strain, r.e, r.nu);
    eprintln!(
        "{case} m={m} {correction}: bulk E/E0 {:.4} ν {:.4}; bar 4δ E/E0 {:.4} ν {:.4} ({} CG iterations)",
        eb / e0(),
        nb,
        es / e0(),
        ns,
        r.iterations
    );
    ((eb / e0(), nb), (es / e0(), ns))
}

fn check(case: &str, m: f64) {
    let ((eb, nb), (es, ns)) = measure(case, m, "position_aware");
    assert!(
        (eb - 1.0).abs() < 0.02 && (nb / NU - 1.0).abs() < 0.02,
        "{case} bulk"
    );
    assert!(
        (es - 1.0).abs() < 0.05 && (ns / NU - 1.0).abs() < 0.05,
        "{case} bar"
    );
    // Plain LPS is off in the bulk or on the bar (the test can fail).
    let ((pe, pn), (qe, qn)) = measure(case, m, "none");
    let off = [pe - 1.0, pn / NU - 1.0, qe - 1.0, qn / NU - 1.0]
        .iter()
        .fold(0.0f64, |a, b| a.max(b.abs()));
    assert!(
        off > 0.05,
        "{case}: plain LPS within 5 % everywhere ({off})"
    );
}

#[test]
fn plane_stress_bulk_and_bar_within_tolerance() {
    check("stress", 3.0);
}

#[test]
fn three_d_bulk_and_bar_within_tolerance() {
    check("3d", 3.0);
}
