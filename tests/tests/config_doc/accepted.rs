//! What the code accepts: probing the real binaries with unknown keys.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Duration;
use toml::{Table, Value};

/// The key no table accepts.
pub(crate) const UNKNOWN: &str = "zz_not_a_key";
/// The tag value no tagged table accepts.
pub(crate) const UNKNOWN_VARIANT: &str = "zz_not_a_variant";
/// The entry name used for a map of tables (`[flow.regions.<name>]`).
pub(crate) const ENTRY: &str = "zz_name";

pub(crate) fn doc_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/config.md")
}

/// How a key holds the table below it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Via {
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
pub(crate) struct Level {
    pub(crate) key: String,
    pub(crate) via: Via,
    pub(crate) tag: Option<(String, String)>,
}

/// A table the code accepts: where it is, and its keys.
#[derive(Debug, Clone, Default)]
pub(crate) struct Found {
    /// Dotted path as the doc writes it (`flow.regions.<name>`; `""` for the top level).
    pub(crate) label: String,
    /// An array of tables (`[[flow.boundary]]`).
    pub(crate) array: bool,
    /// The tag (key, value) that selects these keys, for a tagged table.
    pub(crate) tag: Option<(String, String)>,
    /// Every key the table accepts.
    pub(crate) keys: Vec<String>,
    /// Keys whose value is an enum, with its allowed names.
    pub(crate) enums: BTreeMap<String, Vec<String>>,
}

impl Found {
    pub(crate) fn heading(&self) -> String {
        heading(&self.label, self.array)
    }
    pub(crate) fn describe(&self) -> String {
        if self.label.is_empty() {
            return "the top level".to_string();
        }
        match &self.tag {
            Some((k, v)) => format!("`{}` with `{k} = \"{v}\"`", self.heading()),
            None => format!("`{}`", self.heading()),
        }
    }
}

pub(crate) fn heading(label: &str, array: bool) -> String {
    if array {
        format!("[[{label}]]")
    } else {
        format!("[{label}]")
    }
}

/// Everything discovered: the tables, and the tag key and names of each tagged table.
#[derive(Debug, Default)]
pub(crate) struct Model {
    pub(crate) tables: Vec<Found>,
    /// label → (tag key, tag values).
    pub(crate) tagged: BTreeMap<String, (String, Vec<String>)>,
    /// Tables that accepted the unknown key (they do not deny unknown fields).
    pub(crate) lax: Vec<String>,
}

pub(crate) fn label_of(path: &[Level]) -> String {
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
pub(crate) enum Outcome {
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
pub(crate) fn after<'a>(text: &'a str, marker: &str) -> Option<&'a str> {
    let at = text.find(marker)?;
    let rest = &text[at + marker.len()..];
    Some(rest.lines().next().unwrap_or(""))
}

/// The names serde lists after "expected": "expected one of `a`, `b`", "expected `a`", or
/// none ("there are no fields").
pub(crate) fn expected_names(rest: &str) -> Vec<String> {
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

pub(crate) fn outcome(passed: bool, text: &str) -> Outcome {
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

pub(crate) fn unknown_leaf() -> Table {
    let mut t = Table::new();
    t.insert(UNKNOWN.to_string(), Value::Integer(1));
    t
}

/// Writes probe configs into its own directory and runs `orchestrator check` on them.
pub(crate) struct Prober {
    pub(crate) dir: PathBuf,
    /// A valid run config of both servers (the example, without its recorder).
    pub(crate) base: Table,
    pub(crate) probes: AtomicUsize,
}

impl Prober {
    pub(crate) fn new(dir: &Path) -> Prober {
        let base: Table =
            toml::from_str(&crate::common::variant(1, "")).expect("the example parses");
        Prober {
            dir: dir.to_path_buf(),
            base,
            probes: AtomicUsize::new(0),
        }
    }

    /// The valid config a table under top-level key `key` is probed in: without the other
    /// server's table, so that only the server concerned is asked.
    pub(crate) fn base_for(&self, key: &str) -> Table {
        let mut base = self.base.clone();
        match key {
            "flow" => base.remove("solid"),
            "solid" => base.remove("flow"),
            _ => None,
        };
        base
    }

    pub(crate) fn check(&self, root: &Table) -> (bool, String) {
        let n = self.probes.fetch_add(1, Ordering::SeqCst);
        let file = self.dir.join(format!("probe-{n}.toml"));
        std::fs::write(&file, toml::to_string(root).expect("a probe serialises")).unwrap();
        let mut cmd = crate::common::orchestrator();
        cmd.arg("check").arg(&file);
        let out = crate::common::output_within(cmd, Duration::from_secs(120));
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
    pub(crate) fn config(&self, path: &[Level], leaf: Table) -> Table {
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

    pub(crate) fn probe(&self, path: &[Level], leaf: Table) -> Outcome {
        let (passed, text) = self.check(&self.config(path, leaf));
        outcome(passed, &text)
    }
}

/// What exploring one key found.
pub(crate) enum Explored {
    /// Tables below the key (several for a tagged table: one per tag value).
    Tables(Vec<(Vec<Level>, Vec<String>)>),
    /// A tagged table: its label, tag key and tag values (the tables come with it).
    Tagged(String, String, Vec<String>, Vec<(Vec<Level>, Vec<String>)>),
    Enum(Vec<String>),
    Lax(String),
    Scalar,
}

pub(crate) fn explore(p: &Prober, parent: &[Level], key: &str) -> Explored {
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
pub(crate) fn parallel<T: Sync, R: Send>(items: &[T], f: impl Fn(&T) -> R + Sync) -> Vec<R> {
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

pub(crate) fn found(path: &[Level], keys: Vec<String>) -> Found {
    Found {
        label: label_of(path),
        array: path.last().is_some_and(|l| l.via == Via::Elem),
        tag: path.last().and_then(|l| l.tag.clone()),
        keys,
        enums: BTreeMap::new(),
    }
}

/// Every table and key of a run config, from the binaries.
pub(crate) fn discover(p: &Prober) -> Model {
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
