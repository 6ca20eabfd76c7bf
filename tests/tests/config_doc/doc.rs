//! What the doc says, and how it is compared with what the code accepts.

use std::collections::BTreeSet;
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use toml::{Table, Value};

use super::accepted::*;

#[derive(Debug, Clone)]
pub(crate) struct Section {
    /// Number of `#`.
    pub(crate) level: usize,
    /// Line of the heading; the section runs to `end` (exclusive).
    pub(crate) start: usize,
    pub(crate) end: usize,
    /// Tables the heading names: (label, array).
    pub(crate) labels: Vec<(String, bool)>,
    /// `key = "value"` named by the heading (a tag's subsection).
    pub(crate) variant: Option<(String, String)>,
    pub(crate) heading: String,
}

pub(crate) struct Doc {
    pub(crate) lines: Vec<String>,
    pub(crate) sections: Vec<Section>,
}

pub(crate) fn code_spans(line: &str) -> Vec<&str> {
    line.split('`').skip(1).step_by(2).collect()
}

pub(crate) fn parse_doc(text: &str) -> Doc {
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
    pub(crate) fn section_of(&self, label: &str, array: bool) -> Option<&Section> {
        self.sections
            .iter()
            .find(|s| s.labels.iter().any(|(l, a)| l == label && *a == array))
    }

    /// A heading names the table `label` (`[label]`, `[[label]]` or `[label.<name>]`).
    pub(crate) fn has_heading(&self, label: &str) -> bool {
        let map = format!("{label}.<");
        self.sections.iter().any(|s| {
            s.labels
                .iter()
                .any(|(l, _)| l == label || l.starts_with(&map))
        })
    }

    pub(crate) fn text(&self, from: usize, to: usize) -> String {
        self.lines[from..to].join("\n")
    }

    /// The subsection of `section` whose heading names `variant`.
    pub(crate) fn subsection(
        &self,
        section: &Section,
        variant: &(String, String),
    ) -> Option<&Section> {
        self.sections.iter().find(|s| {
            s.start > section.start && s.end <= section.end && s.variant.as_ref() == Some(variant)
        })
    }
}

pub(crate) fn join(prefix: &str, key: &str) -> String {
    if prefix.is_empty() {
        key.to_string()
    } else {
        format!("{prefix}.{key}")
    }
}

/// Every key (and enum name, and tag value) of `model` that the doc does not document,
/// one message per table, naming the table and the full keys.
pub(crate) fn undocumented(model: &Model, doc: &Doc) -> Vec<String> {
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
pub(crate) fn stale(model: &Model, doc: &Doc) -> Vec<String> {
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
pub(crate) fn example_tables(model: &Model) -> BTreeSet<(String, bool)> {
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
    let mut files: Vec<PathBuf> = std::fs::read_dir(crate::common::configs_dir())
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

pub(crate) fn discovered(name: &str) -> Model {
    let case = crate::common::Case::new(name);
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
