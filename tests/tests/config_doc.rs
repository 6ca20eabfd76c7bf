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

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Duration;

use toml::{Table, Value};

/// The key no table accepts.
const UNKNOWN: &str = "zz_not_a_key";
/// The tag value no tagged table accepts.
const UNKNOWN_VARIANT: &str = "zz_not_a_variant";
/// The entry name used for a map of tables (`[flow.regions.<name>]`).
const ENTRY: &str = "zz_name";

fn doc_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/config.md")
}

// ------------------------------------------------------------------ what the code accepts

/// How a key holds the table below it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Via {
    /// `key = { ... }`: a table.
    Field,
    /// `key = [{ ... }]`: an array of tables.
    Elem,
    /// `key = { name = { ... } }`: a map of tables.
    Entry,
}

/// One step down from a table: the key, how it holds the table, and the tag (`generator =
/// "box"`) that selects the table's keys.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Level {
    key: String,
    via: Via,
    tag: Option<(String, String)>,
}

/// A table the code accepts: where it is, and its keys.
#[derive(Debug, Clone, Default)]
struct Found {
    /// Dotted path as the doc writes it (`flow.regions.<name>`; `""` for the top level).
    label: String,
    /// An array of tables (`[[flow.boundary]]`).
    array: bool,
    /// The tag (key, value) that selects these keys, for a tagged table.
    tag: Option<(String, String)>,
    /// Every key the table accepts.
    keys: Vec<String>,
    /// Keys whose value is an enum, with its allowed names.
    enums: BTreeMap<String, Vec<String>>,
}

impl Found {
    fn heading(&self) -> String {
        heading(&self.label, self.array)
    }
    fn describe(&self) -> String {
        if self.label.is_empty() {
            return "the top level".to_string();
        }
        match &self.tag {
            Some((k, v)) => format!("`{}` with `{k} = \"{v}\"`", self.heading()),
            None => format!("`{}`", self.heading()),
        }
    }
}

fn heading(label: &str, array: bool) -> String {
    if array {
        format!("[[{label}]]")
    } else {
        format!("[{label}]")
    }
}

/// Everything discovered: the tables, and the tag key and names of each tagged table.
#[derive(Debug, Default)]
struct Model {
    tables: Vec<Found>,
    /// label → (tag key, tag values).
    tagged: BTreeMap<String, (String, Vec<String>)>,
    /// Tables that accepted the unknown key (they do not deny unknown fields).
    lax: Vec<String>,
}

fn label_of(path: &[Level]) -> String {
    let mut parts = Vec::new();
    for l in path {
        parts.push(l.key.clone());
        if l.via == Via::Entry {
            parts.push("<name>".to_string());
        }
    }
    parts.join(".")
}

/// What one `orchestrator check` said.
#[derive(Debug, Clone, PartialEq)]
enum Outcome {
    /// The table refused the unknown key and accepts these.
    Fields(Vec<String>),
    /// An enum refused the unknown name and accepts these.
    Variants(Vec<String>),
    /// A tagged table: the tag key is missing.
    Tag(String),
    /// A map refused the value `1` of the unknown key: a map of something.
    Map,
    /// A sequence was expected.
    Sequence,
    /// The config passed.
    Accepted,
    /// Something else (a scalar key).
    Other,
}

/// The rest of the line after `marker`, if `text` has it.
fn after<'a>(text: &'a str, marker: &str) -> Option<&'a str> {
    let at = text.find(marker)?;
    let rest = &text[at + marker.len()..];
    Some(rest.lines().next().unwrap_or(""))
}

/// The names serde lists after "expected": "expected one of `a`, `b`", "expected `a`", or
/// none ("there are no fields").
fn expected_names(rest: &str) -> Vec<String> {
    let Some(at) = rest.find("expected") else {
        return Vec::new();
    };
    rest[at..]
        .split('`')
        .skip(1)
        .step_by(2)
        .map(str::to_string)
        .collect()
}

fn outcome(passed: bool, text: &str) -> Outcome {
    if passed {
        return Outcome::Accepted;
    }
    if let Some(rest) = after(text, &format!("unknown field `{UNKNOWN}`")) {
        return Outcome::Fields(expected_names(rest));
    }
    for name in [UNKNOWN, UNKNOWN_VARIANT] {
        if let Some(rest) = after(text, &format!("unknown variant `{name}`")) {
            return Outcome::Variants(expected_names(rest));
        }
    }
    if let Some(rest) = after(text, "missing field `") {
        if let Some((tag, _)) = rest.split_once('`') {
            return Outcome::Tag(tag.to_string());
        }
    }
    if text.contains("invalid type: integer `1`") {
        return Outcome::Map;
    }
    if text.contains("sequence") || text.contains("an array") {
        return Outcome::Sequence;
    }
    Outcome::Other
}

fn unknown_leaf() -> Table {
    let mut t = Table::new();
    t.insert(UNKNOWN.to_string(), Value::Integer(1));
    t
}

/// Writes probe configs into its own directory and runs `orchestrator check` on them.
struct Prober {
    dir: PathBuf,
    /// A valid run config of both servers (the example, without its recorder).
    base: Table,
    probes: AtomicUsize,
}

impl Prober {
    fn new(dir: &Path) -> Prober {
        let base: Table = toml::from_str(&common::variant(1, "")).expect("the example parses");
        Prober {
            dir: dir.to_path_buf(),
            base,
            probes: AtomicUsize::new(0),
        }
    }

    /// The valid config a table under top-level key `key` is probed in: without the other
    /// server's table, so that only the server concerned is asked.
    fn base_for(&self, key: &str) -> Table {
        let mut base = self.base.clone();
        match key {
            "flow" => base.remove("solid"),
            "solid" => base.remove("flow"),
            _ => None,
        };
        base
    }

    fn check(&self, root: &Table) -> (bool, String) {
        let n = self.probes.fetch_add(1, Ordering::SeqCst);
        let file = self.dir.join(format!("probe-{n}.toml"));
        std::fs::write(&file, toml::to_string(root).expect("a probe serialises")).unwrap();
        let mut cmd = common::orchestrator();
        cmd.arg("check").arg(&file);
        let out = common::output_within(cmd, Duration::from_secs(120));
        (
            out.status.success(),
            format!(
                "{}{}",
                String::from_utf8_lossy(&out.stdout),
                String::from_utf8_lossy(&out.stderr)
            ),
        )
    }

    /// The config whose table at `path` holds `leaf` (and its tag), everything else valid.
    fn config(&self, path: &[Level], leaf: Table) -> Table {
        let mut inner = leaf;
        for (i, level) in path.iter().enumerate().rev() {
            if let Some((k, v)) = &level.tag {
                inner.insert(k.clone(), Value::String(v.clone()));
            }
            let value = match level.via {
                Via::Field => Value::Table(inner),
                Via::Elem => Value::Array(vec![Value::Table(inner)]),
                Via::Entry => {
                    let mut map = Table::new();
                    map.insert(ENTRY.to_string(), Value::Table(inner));
                    Value::Table(map)
                }
            };
            let mut parent = if i == 0 {
                self.base_for(&level.key)
            } else {
                Table::new()
            };
            parent.insert(level.key.clone(), value);
            inner = parent;
        }
        if path.is_empty() {
            let mut root = self.base.clone();
            root.extend(inner);
            root
        } else {
            inner
        }
    }

    fn probe(&self, path: &[Level], leaf: Table) -> Outcome {
        let (passed, text) = self.check(&self.config(path, leaf));
        outcome(passed, &text)
    }
}

/// What exploring one key found.
enum Explored {
    /// Tables below the key (several for a tagged table: one per tag value).
    Tables(Vec<(Vec<Level>, Vec<String>)>),
    /// A tagged table: its label, tag key and tag values (the tables come with it).
    Tagged(String, String, Vec<String>, Vec<(Vec<Level>, Vec<String>)>),
    Enum(Vec<String>),
    Lax(String),
    Scalar,
}

fn explore(p: &Prober, parent: &[Level], key: &str) -> Explored {
    let child = |via| {
        let mut path = parent.to_vec();
        path.push(Level {
            key: key.to_string(),
            via,
            tag: None,
        });
        path
    };
    let mut path = child(Via::Field);
    let mut found = p.probe(&path, unknown_leaf());
    match found {
        Outcome::Sequence => {
            path = child(Via::Elem);
            found = p.probe(&path, unknown_leaf());
        }
        Outcome::Map => {
            path = child(Via::Entry);
            found = p.probe(&path, unknown_leaf());
        }
        _ => {}
    }
    let via = path.last().expect("a child").via;
    match found {
        Outcome::Fields(keys) => Explored::Tables(vec![(path, keys)]),
        Outcome::Tag(tag) => {
            let mut leaf = Table::new();
            leaf.insert(tag.clone(), Value::String(UNKNOWN_VARIANT.to_string()));
            let variants = match p.probe(&path, leaf) {
                Outcome::Variants(v) if !v.is_empty() => v,
                other => panic!(
                    "`{}` looks tagged by `{tag}`, but an unknown `{tag}` gave {other:?}",
                    label_of(&path)
                ),
            };
            let tables = variants
                .iter()
                .map(|v| {
                    let mut tagged = path.clone();
                    tagged.last_mut().expect("a child").tag = Some((tag.clone(), v.clone()));
                    match p.probe(&tagged, unknown_leaf()) {
                        Outcome::Fields(keys) => (tagged, keys),
                        other => panic!(
                            "`{}` with `{tag} = \"{v}\"`: an unknown key gave {other:?}",
                            label_of(&path)
                        ),
                    }
                })
                .collect();
            Explored::Tagged(label_of(&path), tag, variants, tables)
        }
        Outcome::Variants(names) if via == Via::Field => Explored::Enum(names),
        Outcome::Accepted => Explored::Lax(label_of(&path)),
        _ => Explored::Scalar,
    }
}

/// Runs `f` on every item on a few threads, keeping the order.
fn parallel<T: Sync, R: Send>(items: &[T], f: impl Fn(&T) -> R + Sync) -> Vec<R> {
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<R>>> = Mutex::new(items.iter().map(|_| None).collect());
    let workers = std::thread::available_parallelism().map_or(2, |n| n.get().clamp(2, 4));
    std::thread::scope(|s| {
        for _ in 0..workers {
            s.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::SeqCst);
                if i >= items.len() {
                    break;
                }
                let r = f(&items[i]);
                results.lock().unwrap()[i] = Some(r);
            });
        }
    });
    results
        .into_inner()
        .unwrap()
        .into_iter()
        .map(|r| r.expect("every item ran"))
        .collect()
}

fn found(path: &[Level], keys: Vec<String>) -> Found {
    Found {
        label: label_of(path),
        array: path.last().is_some_and(|l| l.via == Via::Elem),
        tag: path.last().and_then(|l| l.tag.clone()),
        keys,
        enums: BTreeMap::new(),
    }
}

/// Every table and key of a run config, from the binaries.
fn discover(p: &Prober) -> Model {
    for key in ["", "flow", "solid"] {
        let (passed, text) = p.check(&p.base_for(key));
        assert!(
            passed,
            "the probes' base config (`{key}`) must pass: {text}"
        );
    }
    let root_keys = match p.probe(&[], unknown_leaf()) {
        Outcome::Fields(keys) => keys,
        other => panic!("an unknown top-level key gave {other:?}"),
    };
    let mut model = Model::default();
    let mut paths: Vec<Vec<Level>> = vec![Vec::new()];
    model.tables.push(found(&[], root_keys));
    let mut frontier = vec![0usize];
    while !frontier.is_empty() {
        let jobs: Vec<(usize, String)> = frontier
            .iter()
            .flat_map(|&i| model.tables[i].keys.iter().map(move |k| (i, k.clone())))
            .collect();
        let results = parallel(&jobs, |(i, key)| explore(p, &paths[*i], key));
        frontier.clear();
        for ((i, key), result) in jobs.into_iter().zip(results) {
            let tables = match result {
                Explored::Tables(t) => t,
                Explored::Tagged(label, tag, variants, t) => {
                    model.tagged.insert(label, (tag, variants));
                    t
                }
                Explored::Enum(names) => {
                    model.tables[i].enums.insert(key, names);
                    Vec::new()
                }
                Explored::Lax(label) => {
                    model.lax.push(label);
                    Vec::new()
                }
                Explored::Scalar => Vec::new(),
            };
            for (path, keys) in tables {
                model.tables.push(found(&path, keys));
                paths.push(path);
                frontier.push(model.tables.len() - 1);
            }
        }
    }
    model
}

// ------------------------------------------------------------------ what the doc says

#[derive(Debug, Clone)]
struct Section {
    /// Number of `#`.
    level: usize,
    /// Line of the heading; the section runs to `end` (exclusive).
    start: usize,
    end: usize,
    /// Tables the heading names: (label, array).
    labels: Vec<(String, bool)>,
    /// `key = "value"` named by the heading (a tag's subsection).
    variant: Option<(String, String)>,
    heading: String,
}

struct Doc {
    lines: Vec<String>,
    sections: Vec<Section>,
}

fn code_spans(line: &str) -> Vec<&str> {
    line.split('`').skip(1).step_by(2).collect()
}

fn parse_doc(text: &str) -> Doc {
    let lines: Vec<String> = text.lines().map(str::to_string).collect();
    let mut heads = Vec::new();
    let mut fenced = false;
    for (i, line) in lines.iter().enumerate() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
        } else if !fenced && line.starts_with('#') {
            heads.push((i, line.chars().take_while(|c| *c == '#').count()));
        }
    }
    let sections = heads
        .iter()
        .enumerate()
        .map(|(k, &(start, level))| {
            let end = heads[k + 1..]
                .iter()
                .find(|(_, l)| *l <= level)
                .map_or(lines.len(), |(i, _)| *i);
            let mut labels = Vec::new();
            let mut variant = None;
            for span in code_spans(&lines[start]) {
                if let Some(inner) = span.strip_prefix("[[").and_then(|s| s.strip_suffix("]]")) {
                    labels.push((inner.to_string(), true));
                } else if let Some(inner) = span.strip_prefix('[').and_then(|s| s.strip_suffix(']'))
                {
                    labels.push((inner.to_string(), false));
                } else if let Some((k, v)) = span.split_once(" = ") {
                    variant = Some((k.trim().to_string(), v.trim().trim_matches('"').to_string()));
                }
            }
            Section {
                level,
                start,
                end,
                labels,
                variant,
                heading: lines[start].clone(),
            }
        })
        .collect();
    Doc { lines, sections }
}

impl Doc {
    fn section_of(&self, label: &str, array: bool) -> Option<&Section> {
        self.sections
            .iter()
            .find(|s| s.labels.iter().any(|(l, a)| l == label && *a == array))
    }

    /// A heading names the table `label` (`[label]`, `[[label]]` or `[label.<name>]`).
    fn has_heading(&self, label: &str) -> bool {
        let map = format!("{label}.<");
        self.sections.iter().any(|s| {
            s.labels
                .iter()
                .any(|(l, _)| l == label || l.starts_with(&map))
        })
    }

    fn text(&self, from: usize, to: usize) -> String {
        self.lines[from..to].join("\n")
    }

    /// The subsection of `section` whose heading names `variant`.
    fn subsection(&self, section: &Section, variant: &(String, String)) -> Option<&Section> {
        self.sections.iter().find(|s| {
            s.start > section.start && s.end <= section.end && s.variant.as_ref() == Some(variant)
        })
    }
}

fn join(prefix: &str, key: &str) -> String {
    if prefix.is_empty() {
        key.to_string()
    } else {
        format!("{prefix}.{key}")
    }
}

/// Every key (and enum name, and tag value) of `model` that the doc does not document,
/// one message per table, naming the table and the full keys.
fn undocumented(model: &Model, doc: &Doc) -> Vec<String> {
    let mut problems = Vec::new();
    for t in &model.tables {
        let section = doc.section_of(&t.label, t.array);
        if section.is_none() && !t.label.is_empty() {
            problems.push(format!(
                "{} has no section: add a heading naming `{}`",
                t.describe(),
                t.heading()
            ));
        }
        let scope = section.map(|s| {
            let sub = t
                .tag
                .as_ref()
                .and_then(|v| doc.subsection(s, v))
                .unwrap_or(s);
            (s, sub, doc.text(sub.start, sub.end))
        });
        let missing: Vec<String> = t
            .keys
            .iter()
            .filter(|k| {
                let in_section = scope.as_ref().is_some_and(|(s, _, text)| {
                    s.labels
                        .iter()
                        .any(|(l, _)| text.contains(&format!("`{}`", join(l, k))))
                });
                !in_section && !doc.has_heading(&join(&t.label, k))
            })
            .map(|k| format!("`{}`", join(&t.label, k)))
            .collect();
        if !missing.is_empty() {
            problems.push(format!(
                "{}: key(s) {} not documented{}",
                t.describe(),
                missing.join(", "),
                scope.as_ref().map_or(String::new(), |(_, sub, _)| format!(
                    " under `{}`",
                    sub.heading
                ))
            ));
        }
        if let Some(s) = section {
            for (key, names) in &t.enums {
                let lines: Vec<&String> = doc.lines[s.start..s.end]
                    .iter()
                    .filter(|line| {
                        s.labels
                            .iter()
                            .any(|(l, _)| line.contains(&format!("`{}`", join(l, key))))
                    })
                    .collect();
                let unlisted: Vec<String> = names
                    .iter()
                    .filter(|n| !lines.iter().any(|l| l.contains(&format!("\"{n}\""))))
                    .map(|n| format!("\"{n}\""))
                    .collect();
                if !unlisted.is_empty() {
                    problems.push(format!(
                        "{}: `{}` takes {}, not listed on its line",
                        t.describe(),
                        join(&t.label, key),
                        unlisted.join(", ")
                    ));
                }
            }
        }
    }
    for (label, (tag, values)) in &model.tagged {
        let array = model.tables.iter().any(|t| &t.label == label && t.array);
        let Some(s) = doc.section_of(label, array) else {
            continue; // reported above
        };
        let text = doc.text(s.start, s.end);
        let key_named = s
            .labels
            .iter()
            .any(|(l, _)| text.contains(&format!("`{}`", join(l, tag))));
        if !key_named {
            problems.push(format!(
                "`{}`: the tag key `{}` is not documented",
                heading(label, array),
                join(label, tag)
            ));
        }
        let unlisted: Vec<String> = values
            .iter()
            .filter(|v| !text.contains(&format!("\"{v}\"")))
            .map(|v| format!("`{tag} = \"{v}\"`"))
            .collect();
        if !unlisted.is_empty() {
            problems.push(format!(
                "`{}`: {} not mentioned",
                heading(label, array),
                unlisted.join(", ")
            ));
        }
    }
    problems
}

/// Every heading that names a table the code does not have, and every key row (`` | `a.b.c` | ``)
/// that is not a key of the table its section names.
fn stale(model: &Model, doc: &Doc) -> Vec<String> {
    let mut problems = Vec::new();
    for s in &doc.sections {
        for (label, array) in &s.labels {
            if !model
                .tables
                .iter()
                .any(|t| &t.label == label && t.array == *array)
            {
                problems.push(format!(
                    "heading `{}` names `{}`, which is not a table of the code",
                    s.heading,
                    heading(label, *array)
                ));
            }
        }
    }
    for (i, line) in doc.lines.iter().enumerate() {
        if !line.starts_with("| `") {
            continue;
        }
        let key = code_spans(line)[0];
        if !key.contains('.') || key.contains(' ') || key.contains('"') {
            continue;
        }
        let inside = |s: &&Section| s.start < i && i < s.end;
        let Some(owner) = doc
            .sections
            .iter()
            .filter(inside)
            .filter(|s| !s.labels.is_empty())
            .max_by_key(|s| s.level)
        else {
            problems.push(format!(
                "line {}: `{key}` is outside any table's section",
                i + 1
            ));
            continue;
        };
        let variant = doc
            .sections
            .iter()
            .filter(inside)
            .filter(|s| s.start > owner.start && s.variant.is_some())
            .max_by_key(|s| s.level)
            .and_then(|s| s.variant.clone());
        let known = owner.labels.iter().any(|(label, array)| {
            let Some(k) = key.strip_prefix(&format!("{label}.")) else {
                return false;
            };
            let tag_key = model.tagged.get(label).map(|(tag, _)| tag.as_str());
            model.tables.iter().any(|t| {
                &t.label == label
                    && t.array == *array
                    && variant.as_ref().is_none_or(|v| t.tag.as_ref() == Some(v))
                    && (t.keys.iter().any(|tk| tk == k) || tag_key == Some(k))
            })
        });
        if !known {
            problems.push(format!(
                "line {}: `{key}` is not a key the code accepts in {}{}",
                i + 1,
                owner
                    .labels
                    .iter()
                    .map(|(l, a)| format!("`{}`", heading(l, *a)))
                    .collect::<Vec<_>>()
                    .join(", "),
                variant.map_or(String::new(), |(k, v)| format!(" with `{k} = \"{v}\"`"))
            ));
        }
    }
    problems
}

/// The tables the example configs use: (label, array).
fn example_tables(model: &Model) -> BTreeSet<(String, bool)> {
    fn walk(model: &Model, t: &Table, prefix: &str, out: &mut BTreeSet<(String, bool)>) {
        for (key, value) in t {
            let label = join(prefix, key);
            let map = format!("{label}.<name>");
            let is_map = model.tables.iter().any(|t| t.label == map);
            match value {
                Value::Table(sub) if is_map => {
                    for entry in sub.values() {
                        if let Value::Table(e) = entry {
                            out.insert((map.clone(), false));
                            walk(model, e, &map, out);
                        }
                    }
                }
                Value::Table(sub) => {
                    out.insert((label.clone(), false));
                    walk(model, sub, &label, out);
                }
                Value::Array(items) if !items.is_empty() && items.iter().all(Value::is_table) => {
                    out.insert((label.clone(), true));
                    for item in items {
                        if let Value::Table(e) = item {
                            walk(model, e, &label, out);
                        }
                    }
                }
                _ => {}
            }
        }
    }
    let mut out = BTreeSet::new();
    let mut files: Vec<PathBuf> = std::fs::read_dir(common::configs_dir())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    assert!(files.len() >= 4, "the example configs moved: {files:?}");
    for file in files {
        let text = std::fs::read_to_string(&file).unwrap();
        let table: Table = toml::from_str(&text).unwrap_or_else(|e| panic!("{file:?}: {e}"));
        walk(model, &table, "", &mut out);
    }
    out
}

fn discovered(name: &str) -> Model {
    let case = common::Case::new(name);
    let prober = Prober::new(case.dir.path());
    let model = discover(&prober);
    assert!(
        model.lax.is_empty(),
        "these tables accept an unknown key (they must deny unknown fields): {:?}",
        model.lax
    );
    let keys: usize = model.tables.iter().map(|t| t.keys.len()).sum();
    let enums: usize = model.tables.iter().map(|t| t.enums.len()).sum();
    eprintln!(
        "{} probes found {} tables ({} tagged), {keys} keys, {enums} enum keys",
        prober.probes.load(Ordering::SeqCst),
        model.tables.len(),
        model.tagged.len()
    );
    // Far below today's counts, far above what a broken probe finds (the top level only).
    assert!(
        model.tables.len() >= 40 && keys >= 200 && enums >= 15 && model.tagged.len() >= 3,
        "the probes found too little ({} tables, {keys} keys, {enums} enum keys, {} tagged \
         tables in {} probes): is `orchestrator check` still refusing unknown keys with \
         serde's \"expected one of\" list?",
        model.tables.len(),
        model.tagged.len(),
        prober.probes.load(Ordering::SeqCst)
    );
    model
}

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
