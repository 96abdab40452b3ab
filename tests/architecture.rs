//! The layering of `src/` (docs/architecture.md): every top-level module imports only
//! modules of a lower layer. The imports are read from the sources: each `crate::`
//! path (and `insbench::` in the binary) outside comments, strings and test modules.
//!
//! `cargo test --test architecture -- --nocapture` prints the module graph;
//! `INSBENCH_SRC=DIR` reads another tree instead (an older checkout's `src/`, say).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The layers, lowest first: a module may import the modules of lower layers only.
const LAYERS: &[&[&str]] = &[
    &["error", "axis", "earth"],
    &["imu"],
    &["io", "nav"],
    &["metrics", "sensors", "motion"],
    &["kf", "denoise"],
    &["scenario"],
    &["experiment", "realdata"],
    &["results"],
    &["report"],
    &["python", "main"],
];

/// Names the crate root re-exports, and the module each comes from.
const ROOT_REEXPORTS: &[(&str, &str)] = &[("Error", "error"), ("Result", "error")];

/// The layer of a top-level module, if it is in [`LAYERS`].
fn layer(module: &str) -> Option<usize> {
    LAYERS.iter().position(|l| l.contains(&module))
}

/// The top-level module a source file belongs to (`None`: the crate root).
fn module_of(src: &Path, file: &Path) -> Option<String> {
    let rel = file.strip_prefix(src).expect("a file under src/");
    let first = rel.components().next()?.as_os_str().to_str()?.to_string();
    match first.strip_suffix(".rs") {
        Some("lib") => None,
        Some(stem) => Some(stem.to_string()),
        None => Some(first),
    }
}

/// Every `.rs` file below `dir`.
fn rust_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.extend(rust_files(&p));
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
    out.sort();
    out
}

/// The text with comments, string and char literals blanked (so a path named in a
/// doc comment or a message is no import).
fn code_only(text: &str) -> String {
    let b = text.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        let rest = &b[i..];
        if rest.starts_with(b"//") {
            while i < b.len() && b[i] != b'\n' {
                i += 1;
            }
        } else if rest.starts_with(b"/*") {
            let mut depth = 0;
            while i < b.len() {
                if b[i..].starts_with(b"/*") {
                    depth += 1;
                    i += 2;
                } else if b[i..].starts_with(b"*/") {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    i += 1;
                }
            }
        } else if let Some(end) = raw_string_end(b, i) {
            i = end;
            out.push(b' ');
        } else if b[i] == b'"' {
            i += 1;
            while i < b.len() && b[i] != b'"' {
                i += if b[i] == b'\\' { 2 } else { 1 };
            }
            i += 1;
            out.push(b' ');
        } else if let Some(end) = char_literal_end(b, i) {
            i = end;
            out.push(b' ');
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// One past the end of a raw string `r#"…"#` starting at `i`, if one starts there.
fn raw_string_end(b: &[u8], i: usize) -> Option<usize> {
    if b[i] != b'r' || (i > 0 && (b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_')) {
        return None;
    }
    let mut j = i + 1;
    while j < b.len() && b[j] == b'#' {
        j += 1;
    }
    if j >= b.len() || b[j] != b'"' {
        return None;
    }
    let hashes = j - i - 1;
    let mut k = j + 1;
    while k < b.len() {
        if b[k] == b'"'
            && b[k + 1..]
                .iter()
                .take(hashes)
                .filter(|&&c| c == b'#')
                .count()
                == hashes
        {
            return Some(k + 1 + hashes);
        }
        k += 1;
    }
    Some(b.len())
}

/// One past the end of a char literal (`'x'`, `'\n'`, `'\u{..}'`) at `i`; a lifetime
/// (`'a`) is none.
fn char_literal_end(b: &[u8], i: usize) -> Option<usize> {
    if b[i] != b'\'' {
        return None;
    }
    if b.get(i + 1) == Some(&b'\\') {
        let close = b[i + 2..].iter().position(|&c| c == b'\'')?;
        return Some(i + 3 + close);
    }
    // One UTF-8 character (its length from its first byte), then the closing quote.
    let len = match *b.get(i + 1)? {
        c if c < 0x80 => 1,
        c if c >= 0xF0 => 4,
        c if c >= 0xE0 => 3,
        _ => 2,
    };
    let end = i + 1 + len;
    (b.get(end) == Some(&b'\'')).then_some(end + 1)
}

/// The code without its `#[cfg(test)] mod … { … }` blocks (a test may reach any layer).
fn without_test_modules(code: &str) -> String {
    let mut out = String::with_capacity(code.len());
    let mut rest = code;
    while let Some(at) = rest.find("#[cfg(test)]") {
        out.push_str(&rest[..at]);
        let after = &rest[at + "#[cfg(test)]".len()..];
        let t = after.trim_start();
        let is_mod = t.starts_with("mod ") || t.starts_with("pub mod ");
        let open = t.find('{');
        let semi = t.find(';');
        match (is_mod, open) {
            (true, Some(o)) if semi.is_none_or(|s| s > o) => {
                let body = &t[o..];
                let mut depth = 0usize;
                let mut end = body.len();
                for (k, ch) in body.char_indices() {
                    match ch {
                        '{' => depth += 1,
                        '}' => {
                            depth -= 1;
                            if depth == 0 {
                                end = k + 1;
                                break;
                            }
                        }
                        _ => {}
                    }
                }
                rest = &body[end..];
            }
            _ => rest = after,
        }
    }
    out.push_str(rest);
    out
}

/// The top-level modules named after `root::` in `code` (`crate` or `insbench`),
/// including every name of a `root::{a, b::c}` group.
fn imported(code: &str, root: &str) -> BTreeSet<String> {
    let pat = format!("{root}::");
    let mut found = BTreeSet::new();
    let mut rest = code;
    while let Some(at) = rest.find(&pat) {
        let before = rest[..at].chars().next_back();
        rest = &rest[at + pat.len()..];
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
            continue;
        }
        let t = rest.trim_start();
        if let Some(group) = t.strip_prefix('{') {
            found.extend(group_names(group));
        } else {
            let name: String = t
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            if !name.is_empty() {
                found.insert(name);
            }
        }
    }
    found
}

/// The first name of each top-level item of a `{a, b::c, d::{e}}` group (the text
/// after its opening brace).
fn group_names(group: &str) -> Vec<String> {
    let mut names = Vec::new();
    let mut depth = 0usize;
    let mut item = String::new();
    for ch in group.chars() {
        match ch {
            '{' => depth += 1,
            '}' if depth == 0 => break,
            '}' => depth -= 1,
            ',' if depth == 0 => {
                names.push(std::mem::take(&mut item));
                continue;
            }
            _ => {}
        }
        if depth == 0 {
            item.push(ch);
        }
    }
    names.push(item);
    names
        .into_iter()
        .filter_map(|s| {
            let n: String = s
                .trim()
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            (!n.is_empty() && n != "self").then_some(n)
        })
        .collect()
}

/// The imports of one file's text, as top-level module names.
fn file_imports(text: &str, binary: bool) -> BTreeSet<String> {
    let code = without_test_modules(&code_only(text));
    let mut all = imported(&code, "crate");
    if binary {
        all.extend(imported(&code, "insbench"));
    }
    all
}

/// Module → the other top-level modules it imports.
fn graph() -> BTreeMap<String, BTreeSet<String>> {
    let src = std::env::var_os("INSBENCH_SRC")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("src"));
    let mut g: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for file in rust_files(&src) {
        let Some(module) = module_of(&src, &file) else {
            continue;
        };
        let text = std::fs::read_to_string(&file).unwrap();
        let deps = file_imports(&text, module == "main").into_iter().map(|d| {
            let root = ROOT_REEXPORTS.iter().find(|(name, _)| *name == d);
            root.map_or(d, |(_, m)| m.to_string())
        });
        let entry = g.entry(module.clone()).or_default();
        entry.extend(deps.filter(|d| *d != module));
    }
    g
}

/// The imports of `g` against the layers, as messages.
fn violations(g: &BTreeMap<String, BTreeSet<String>>) -> Vec<String> {
    let mut bad = Vec::new();
    for (m, deps) in g {
        let Some(lm) = layer(m) else {
            bad.push(format!("module `{m}` is in no layer of LAYERS"));
            continue;
        };
        for d in deps {
            match layer(d) {
                None => bad.push(format!("`{m}` imports `{d}`, which is in no layer")),
                Some(ld) if ld >= lm => bad.push(format!(
                    "`{m}` (layer {lm}) imports `{d}` (layer {ld}): only lower layers may be imported"
                )),
                Some(_) => {}
            }
        }
    }
    bad
}

#[test]
fn every_module_imports_only_lower_layers() {
    let g = graph();
    println!("module graph of src/ (layer: module -> imports)");
    for (m, deps) in &g {
        let l = layer(m).map_or("?".to_string(), |l| l.to_string());
        let d: Vec<&str> = deps.iter().map(String::as_str).collect();
        println!("{l}: {m} -> {}", d.join(", "));
    }
    assert!(g.len() > 10, "the graph was read: {g:?}");
    let bad = violations(&g);
    assert!(
        bad.is_empty(),
        "imports against the layering:\n{}",
        bad.join("\n")
    );
}

#[test]
fn the_reader_sees_imports_in_code_and_groups_only() {
    let text = r#"
//! Uses crate::report in a doc comment only.
use crate::{error::Result, io::{Column, Table}, self};
use crate::nav;
fn f() -> &'static str { let c = 'x'; "crate::results::run" }
fn g() { crate::metrics::registry::MAX_HORIZ; }
#[cfg(test)]
mod tests {
    use crate::report::write_report;
    fn h() { let _ = '{'; }
}
fn after() { crate::kf::fix_epochs(); }
"#;
    let got: Vec<String> = file_imports(text, false).into_iter().collect();
    assert_eq!(got, ["error", "io", "kf", "metrics", "nav"]);
}

#[test]
fn an_import_of_the_same_or_a_higher_layer_is_reported() {
    let mut g = BTreeMap::new();
    g.insert(
        "metrics".to_string(),
        BTreeSet::from(["experiment".to_string(), "nav".to_string()]),
    );
    g.insert("kf".to_string(), BTreeSet::from(["denoise".to_string()]));
    g.insert("nowhere".to_string(), BTreeSet::new());
    let bad = violations(&g);
    assert_eq!(bad.len(), 3, "{bad:?}");
    assert!(
        bad.iter()
            .any(|b| b.contains("`metrics` (layer 3) imports `experiment`"))
    );
    assert!(
        bad.iter()
            .any(|b| b.contains("`kf` (layer 4) imports `denoise` (layer 4)"))
    );
    assert!(bad.iter().any(|b| b.contains("`nowhere` is in no layer")));
}
