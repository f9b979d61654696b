//! The layout's rules, checked from the source (docs/ARCHITECTURE.md says why each holds):
//! - one way down: a module imports only from its own layer's module or from lower layers
//!   (scene -> Model -> Engine -> RunResult -> Measures -> Agreement -> Report);
//! - no cycles between the modules of one folder (siblings);
//! - no source file over 700 lines before its tests.
//!
//! Paths are read from `crate::`, `super::` and `self::` references outside comments and test
//! code, with `{...}` groups expanded.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Layers, lowest first. A module may import from a layer at or below its own; two different
/// modules of one layer may not import each other.
const LAYERS: &[&[&str]] = &[
    &["error", "names"],
    &["settings"],
    &["model"],
    &["scene", "result", "theory"],
    &["solver"],
    &["engine"],
    &["measure"],
    &["bbr"],
    &["report"],
    &["crosscheck"],
    &["study"],
    &["cli", "testkit"],
];

const MAX_LINES: usize = 700;

fn layer_of(top: &str) -> Option<usize> {
    LAYERS.iter().position(|l| l.contains(&top))
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// `src/solver/explicit/forces.rs` -> [solver, explicit, forces]; `mod.rs` names its folder.
fn module_path(src: &Path, file: &Path) -> Vec<String> {
    let rel = file.strip_prefix(src).unwrap();
    let mut parts: Vec<String> = rel
        .iter()
        .map(|c| c.to_string_lossy().into_owned())
        .collect();
    let last = parts.pop().unwrap();
    let stem = last.trim_end_matches(".rs");
    if stem != "mod" && stem != "lib" && stem != "main" {
        parts.push(stem.to_string());
    }
    parts
}

/// The code before the first `#[cfg(test)]`, without comments; None for test files.
fn code_of(file: &Path, text: &str) -> Option<String> {
    if file.file_name().is_some_and(|n| n == "tests.rs") {
        return None;
    }
    let mut out = String::new();
    for line in text.lines() {
        if line.trim_start().starts_with("#[cfg(test)]") {
            break;
        }
        let code = match line.find("//") {
            Some(i) => &line[..i],
            None => line,
        };
        out.push_str(code);
        out.push('\n');
    }
    Some(out)
}

/// Expands a use tree `a::{b, c::{d, e}}` into its paths.
fn expand(tree: &str) -> Vec<String> {
    let tree = tree.trim();
    match tree.find('{') {
        None => vec![tree.trim_end_matches("::").to_string()],
        Some(open) => {
            let prefix = &tree[..open];
            let inner = &tree[open + 1..tree.rfind('}').unwrap_or(tree.len())];
            let mut parts = Vec::new();
            let (mut depth, mut start) = (0, 0);
            for (i, c) in inner.char_indices() {
                match c {
                    '{' => depth += 1,
                    '}' => depth -= 1,
                    ',' if depth == 0 => {
                        parts.push(&inner[start..i]);
                        start = i + 1;
                    }
                    _ => {}
                }
            }
            parts.push(&inner[start..]);
            parts
                .into_iter()
                .filter(|p| !p.trim().is_empty())
                .flat_map(|p| expand(&format!("{prefix}{}", p.trim())))
                .collect()
        }
    }
}

/// Every module path the code refers to, resolved against the file's own module path.
fn references(module: &[String], code: &str) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    let bytes = code.as_bytes();
    let mut i = 0;
    while i < bytes.len() {
        if !code.is_char_boundary(i) {
            i += 1;
            continue;
        }
        let rest = &code[i..];
        let starts_word = i == 0 || !(bytes[i - 1].is_ascii_alphanumeric() || bytes[i - 1] == b'_');
        let kw = ["crate::", "super::", "self::"]
            .into_iter()
            .find(|k| starts_word && rest.starts_with(k));
        let Some(kw) = kw else {
            i += 1;
            continue;
        };
        // The path runs over identifiers, `::`, and balanced `{...}` groups.
        let mut end = 0;
        let mut depth = 0i32;
        for (j, c) in rest.char_indices() {
            let ok = c.is_alphanumeric()
                || c == '_'
                || c == ':'
                || c == '*'
                || (depth > 0 && (c == ',' || c.is_whitespace() || c == '}'))
                || c == '{';
            if !ok {
                break;
            }
            if c == '{' {
                depth += 1;
            }
            if c == '}' {
                depth -= 1;
            }
            end = j + c.len_utf8();
            if depth == 0 && c == '}' {
                break;
            }
        }
        for path in expand(&rest[..end]) {
            let mut segs: Vec<&str> = path.split("::").filter(|s| !s.is_empty()).collect();
            let mut base: Vec<String> = match kw {
                "crate::" => {
                    segs.remove(0);
                    Vec::new()
                }
                _ => {
                    let mut b = module.to_vec();
                    // `self::` is the module itself; each `super::` goes one up.
                    if segs.first() == Some(&"self") {
                        segs.remove(0);
                    }
                    while segs.first() == Some(&"super") {
                        segs.remove(0);
                        b.pop();
                    }
                    b
                }
            };
            base.extend(segs.iter().map(|s| s.to_string()));
            out.push(base);
        }
        i += end.max(1);
    }
    out
}

struct Source {
    module: Vec<String>,
    file: PathBuf,
    refs: Vec<Vec<String>>,
    lines_before_tests: usize,
}

fn sources() -> Vec<Source> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    files.sort();
    files
        .into_iter()
        .filter_map(|f| {
            let text = std::fs::read_to_string(&f).unwrap();
            let code = code_of(&f, &text)?;
            let module = module_path(&src, &f);
            Some(Source {
                refs: references(&module, &code),
                lines_before_tests: code.lines().count(),
                module,
                file: f,
            })
        })
        .collect()
}

#[test]
fn the_reference_reader_resolves_paths_groups_and_super() {
    let m: Vec<String> = ["solver", "explicit", "forces"].map(String::from).to_vec();
    let refs = references(
        &m,
        "use crate::model::{law::{self, BondForce}, Model};\nuse super::integrate::Rule;\nlet x = super::super::failure::run();\n",
    );
    let refs: BTreeSet<String> = refs.iter().map(|r| r.join("::")).collect();
    for want in [
        "model::law::self",
        "model::law::BondForce",
        "model::Model",
        "solver::explicit::integrate::Rule",
        "solver::failure::run",
    ] {
        assert!(refs.contains(want), "{want} not in {refs:?}");
    }
}

#[test]
fn every_module_imports_only_from_its_layer_or_below() {
    let mut wrong = Vec::new();
    for s in sources() {
        let Some(top) = s.module.first() else {
            continue;
        };
        let Some(own) = layer_of(top) else {
            wrong.push(format!(
                "{}: module `{top}` is in no layer",
                s.file.display()
            ));
            continue;
        };
        for r in &s.refs {
            let Some(to) = r.first() else { continue };
            let Some(theirs) = layer_of(to) else { continue };
            if theirs > own || (theirs == own && to != top) {
                wrong.push(format!(
                    "{} ({top}, layer {own}) uses {} (layer {theirs})",
                    s.file.display(),
                    r.join("::")
                ));
            }
        }
    }
    assert!(
        wrong.is_empty(),
        "imports against the layers:\n{}",
        wrong.join("\n")
    );
}

#[test]
fn no_two_modules_of_one_folder_import_each_other() {
    // Edges between siblings: a reference from a::b::.. to a::c::.. is the edge b -> c in a.
    let all = sources();
    let modules: BTreeSet<&Vec<String>> = all.iter().map(|s| &s.module).collect();
    let mut edges: BTreeMap<Vec<String>, BTreeSet<(String, String)>> = BTreeMap::new();
    for s in &all {
        for r in &s.refs {
            let common = s.module.iter().zip(r).take_while(|(a, b)| a == b).count();
            if common < s.module.len() && common < r.len() {
                let parent = s.module[..common].to_vec();
                // A reference to an item of the parent module itself is no sibling edge: only
                // references that name a module (a file or folder that exists) count.
                let target: Vec<String> = r[..=common].to_vec();
                if modules.contains(&target) {
                    edges
                        .entry(parent)
                        .or_default()
                        .insert((s.module[common].clone(), r[common].clone()));
                }
            }
        }
    }
    let mut cycles = Vec::new();
    for (parent, es) in &edges {
        for (a, b) in es {
            // a -> b; is there a path b -> a?
            let mut seen = BTreeSet::new();
            let mut stack = vec![b.clone()];
            while let Some(x) = stack.pop() {
                if &x == a {
                    cycles.push(format!("in {}: {a} <-> {b}", parent.join("::")));
                    break;
                }
                if seen.insert(x.clone()) {
                    stack.extend(es.iter().filter(|(f, _)| *f == x).map(|(_, t)| t.clone()));
                }
            }
        }
    }
    assert!(cycles.is_empty(), "import cycles:\n{}", cycles.join("\n"));
}

#[test]
fn no_source_file_is_over_700_lines_before_its_tests() {
    let long: Vec<String> = sources()
        .iter()
        .filter(|s| s.lines_before_tests > MAX_LINES)
        .map(|s| format!("{} ({} lines)", s.file.display(), s.lines_before_tests))
        .collect();
    assert!(
        long.is_empty(),
        "files over {MAX_LINES} lines:\n{}",
        long.join("\n")
    );
}
