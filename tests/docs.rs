//! Docs that stay true: docs/params.md is generated from the pipeline's `…Params` structs —
//! each field's doc comment (unit and reason) and its default — and this test fails when the
//! two disagree. `REGENERATE=1 cargo test --release --test main docs::` rewrites the file.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

/// `struct name → [(field, doc)]` for every `pub struct …Params` in the pipeline's sources.
fn param_docs(root: &Path) -> BTreeMap<String, Vec<(String, String)>> {
    let mut out = BTreeMap::new();
    let mut files: Vec<_> = std::fs::read_dir(root.join("src/pipeline"))
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "rs"))
        .collect();
    files.sort();
    for path in files {
        let text = std::fs::read_to_string(&path).unwrap();
        let mut lines = text.lines().peekable();
        while let Some(line) = lines.next() {
            let Some(name) = line
                .strip_prefix("pub struct ")
                .and_then(|r| r.strip_suffix(" {"))
                .filter(|n| n.ends_with("Params"))
            else {
                continue;
            };
            let mut fields = Vec::new();
            let mut doc = String::new();
            for l in lines.by_ref() {
                let l = l.trim();
                if l == "}" {
                    break;
                }
                if let Some(d) = l.strip_prefix("///") {
                    if !doc.is_empty() {
                        doc.push(' ');
                    }
                    doc.push_str(d.trim());
                } else if let Some(f) = l.strip_prefix("pub ").and_then(|r| r.split(':').next()) {
                    fields.push((f.trim().to_owned(), std::mem::take(&mut doc)));
                }
            }
            out.insert(name.to_owned(), fields);
        }
    }
    out
}

fn render(root: &Path) -> String {
    let docs = param_docs(root);
    let defaults = serde_json::to_value(sumie::pipeline::Params::default()).unwrap();
    let mut md = String::from(
        "# Pipeline parameters\n\n\
         Every number that decides a result, with its default, its unit and the reason for it.\n\
         A TOML file given as `--params FILE` sets any of them (`sumie params` prints them all as\n\
         such a file); `session.json` records the values a run used. Generated from the doc\n\
         comments in `src/pipeline/` by `tests/docs.rs` (`REGENERATE=1` rewrites it).\n",
    );
    let top = &docs["Params"];
    for (table, _) in top {
        let Some(value) = defaults.get(table) else {
            continue;
        };
        let Some(obj) = value.as_object() else {
            let _ = write!(md, "\n`{table} = {value}`: {}\n", doc_of(top, table));
            continue;
        };
        let name = docs
            .iter()
            .find(|(n, fields)| {
                n.as_str() != "Params"
                    && fields.len() == obj.len()
                    && fields.iter().all(|(f, _)| obj.contains_key(f))
            })
            .map(|(n, _)| n.clone())
            .unwrap_or_default();
        let _ = write!(
            md,
            "\n## `[{table}]` ({name})\n\n| key | default | meaning |\n|---|---|---|\n"
        );
        for (field, doc) in docs.get(&name).into_iter().flatten() {
            let _ = writeln!(
                md,
                "| `{field}` | `{}` | {} |",
                shown(&obj[field]),
                doc.replace('|', "\\|")
            );
        }
    }
    md
}

/// A default as `sumie params` prints it: an `f32` field's value (JSON holds it widened, as
/// 0.8999999761581421) in its own shortest digits, 0.9.
fn shown(value: &serde_json::Value) -> String {
    match value.as_f64() {
        Some(x) if value.is_f64() && f64::from(x as f32).to_bits() == x.to_bits() => {
            format!("{:?}", x as f32)
        }
        _ => value.to_string(),
    }
}

fn doc_of(fields: &[(String, String)], name: &str) -> String {
    fields
        .iter()
        .find(|(f, _)| f == name)
        .map(|(_, d)| d.clone())
        .unwrap_or_default()
}

#[test]
fn docs_params_md_lists_every_parameter_with_its_default_and_reason() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let want = render(root);
    let path = root.join("docs/params.md");
    if std::env::var_os("REGENERATE").is_some() {
        std::fs::write(&path, &want).unwrap();
    }
    let got = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        got == want,
        "docs/params.md is out of date with src/pipeline's Params; run REGENERATE=1 cargo test --release --test main docs::"
    );
    // Every field is documented.
    for (name, fields) in param_docs(root) {
        for (f, d) in fields {
            assert!(!d.is_empty(), "{name}::{f} has no doc comment");
        }
    }
}
