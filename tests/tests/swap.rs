//! Swapping a solver build for real: the bond-based `solid-server-pmb` runs the example in
//! place of the LPS `solid-server`, through the config alone.

mod common;

use common::*;

#[test]
fn the_pmb_build_runs_the_example_in_place_of_the_lps_build() {
    let case = Case::new("swap-pmb");
    let pmb = bin_dir().join("solid-server-pmb");
    assert!(pmb.exists(), "{} is not built", pmb.display());
    let text = format!(
        "{}\n[servers.solid]\nexecutable = \"{}\"\n",
        example_config(),
        pmb.display()
    );
    let out = case.run(&case.write_config(&text));
    assert!(out.status.success(), "{}", stderr(&out));
    let s = summary(&case.out());
    assert_eq!(s["status"], "completed");
    let solid = s["servers"]
        .as_array()
        .unwrap()
        .iter()
        .find(|v| v["role"] == "solid-server")
        .expect("a solid-server entry")
        .clone();
    assert!(
        solid["build_id"]
            .as_str()
            .unwrap()
            .starts_with("solid-server-pmb "),
        "{solid}"
    );
    assert!(solid["executable"]
        .as_str()
        .unwrap()
        .ends_with("solid-server-pmb"));
    // The model says what shear modulus its fixed Poisson ratio gave: ν = 1/4, μ = 3K/5.
    assert_eq!(
        s["derived"]["solid.bond_based_shear_modulus"]["value"],
        0.6 * 1.0e10
    );
    // It is another model: the crack still forms and leaks, with other numbers than the
    // LPS gold file.
    let (_, qoi) = read_qoi(&case.out());
    let damage = &qoi["solid.max_damage [-]"];
    assert!(*damage.last().unwrap() > 0.5, "{damage:?}");
    let gold = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("gold/caprock_tension_qoi.csv"),
    )
    .unwrap();
    let ours = std::fs::read_to_string(case.out().join("qoi.csv")).unwrap();
    assert_ne!(ours, gold);
}
