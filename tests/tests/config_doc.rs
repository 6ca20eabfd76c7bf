//! `docs/config.md` documents every key the code accepts, and no key it refuses.
//!
//! The keys come from the real binaries, not from a list kept here. Every table of a run
//! config refuses unknown keys, and serde's refusal names every key the table accepts
//! (``unknown field `zz_not_a_key`, expected one of `a`, `b` ``). Starting at the top
//! level, the test writes configs with one unknown key in one table and runs `orchestrator
//! check` on them, which also has each server judge its own table. It reads the accepted
//! keys from the error. A key whose value is a table (or an array or a map of tables, or a
//! table selected by a tag such as `generator`) is explored the same way. A key whose value
//! is an enum yields its allowed names.
//!
//! The doc is then checked. Every table needs a section whose heading names it (`` `[a.b]` ``
//! or `` `[[a.b]]` ``). Every accepted key must appear in that section as its full dotted
//! key (`` `a.b.key` ``), or as a table heading of its own. Every allowed name of an enum
//! key must appear, quoted, on a line that names the key. The other way round, every key
//! row of the doc must be a key the code accepts.

mod common;

// The test crate's root is this file, so its modules are named by path.
#[path = "config_doc/accepted.rs"]
mod accepted;
#[path = "config_doc/doc.rs"]
mod doc;

use std::collections::BTreeSet;

use accepted::*;
use doc::*;

// ------------------------------------------------------------------ tests

#[test]
fn every_key_the_code_accepts_is_in_the_config_reference() {
    let model = discovered("config-doc-keys");
    let doc = parse_doc(&std::fs::read_to_string(doc_path()).expect("docs/config.md"));
    let mut problems = undocumented(&model, &doc);
    let have: BTreeSet<(String, bool)> = model
        .tables
        .iter()
        .map(|t| (t.label.clone(), t.array))
        .collect();
    for (label, array) in example_tables(&model) {
        if !have.contains(&(label.clone(), array)) {
            problems.push(format!(
                "the examples use `{}`, which the probes did not find (a probe is broken)",
                heading(&label, array)
            ));
        }
    }
    assert!(
        problems.is_empty(),
        "docs/config.md is behind the code ({} tables checked):\n  {}",
        model.tables.len(),
        problems.join("\n  ")
    );
}

#[test]
fn every_key_in_the_config_reference_is_accepted_by_the_code() {
    let model = discovered("config-doc-stale");
    let doc = parse_doc(&std::fs::read_to_string(doc_path()).expect("docs/config.md"));
    let problems = stale(&model, &doc);
    assert!(
        problems.is_empty(),
        "docs/config.md documents what the code does not accept:\n  {}",
        problems.join("\n  ")
    );
}

#[test]
fn serde_refusals_are_read_as_lists_of_keys() {
    let text = "error: run.toml: TOML parse error at line 3, column 1\n  |\n3 | zz_not_a_key = 1\n  | ^^^^\nunknown field `zz_not_a_key`, expected one of `name`, `window`\n";
    assert_eq!(
        outcome(false, text),
        Outcome::Fields(vec!["name".into(), "window".into()])
    );
    assert_eq!(
        outcome(
            false,
            "error: f: solid-server refuses its table: `solid.mesh`: unknown field `zz_not_a_key`, expected `file`"
        ),
        Outcome::Fields(vec!["file".into()])
    );
    assert_eq!(
        outcome(false, "unknown field `zz_not_a_key`, there are no fields"),
        Outcome::Fields(vec![])
    );
    assert_eq!(
        outcome(
            false,
            "`flow.mesh`: unknown variant `zz_not_a_variant`, expected one of `rectangle`, `gmsh`"
        ),
        Outcome::Variants(vec!["rectangle".into(), "gmsh".into()])
    );
    assert_eq!(
        outcome(false, "`flow.qoi`: missing field `kind`"),
        Outcome::Tag("kind".into())
    );
    assert_eq!(outcome(true, "ok"), Outcome::Accepted);
}

#[test]
fn a_missing_key_is_reported_with_its_table() {
    let table = |label: &str, array: bool, keys: &[&str]| Found {
        label: label.to_string(),
        array,
        keys: keys.iter().map(|k| k.to_string()).collect(),
        ..Found::default()
    };
    let mut model = Model::default();
    model.tables.push(table("", false, &["run", "coupling"]));
    model
        .tables
        .push(table("run", false, &["name", "zz_new_key"]));
    model
        .tables
        .push(table("coupling.exchange", true, &["source", "target"]));
    model.tables[1]
        .enums
        .insert("name".into(), vec!["a".into(), "b".into()]);
    let doc = parse_doc(
        "# Config\n\n### `[run]`\n\n| key | type |\n|---|---|\n| `run.name` | `\"a\"` |\n\n\
         ```toml\n# [run] in a code block is no heading\n```\n\n\
         ## Other\n\n| `run.zz_new_key` | outside the section: does not count |\n",
    );
    let problems = undocumented(&model, &doc);
    let joined = problems.join("\n");
    assert!(
        problems
            .iter()
            .any(|p| p.contains("`[run]`") && p.contains("`run.zz_new_key`")),
        "{joined}"
    );
    assert!(
        problems
            .iter()
            .any(|p| p.contains("`[[coupling.exchange]]`") && p.contains("no section")),
        "{joined}"
    );
    assert!(
        problems
            .iter()
            .any(|p| p.starts_with("the top level") && p.contains("`coupling`")),
        "the top level's `coupling` has no heading: {joined}"
    );
    assert!(
        problems
            .iter()
            .any(|p| p.contains("`run.name`") && p.contains("\"b\"")),
        "{joined}"
    );
    assert!(
        !problems
            .iter()
            .any(|p| p.contains("`run.name`") && p.contains("not documented")),
        "{joined}"
    );
    let rows = stale(&model, &doc);
    assert!(
        rows.iter()
            .any(|p| p.contains("`run.zz_new_key`") && p.contains("outside")),
        "{rows:?}"
    );
}
