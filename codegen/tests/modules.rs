//! The generator's modules import each other without cycles, so each stage
//! of the pipeline can be read (and replaced) knowing only the ones before
//! it. Reads `src/`: every `crate::…` and `super::…` path outside comments
//! and test modules is an edge.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// `a/b.rs` and `a/b/mod.rs` → `a::b`; `lib.rs` → the crate root, "".
fn module_of(rel: &Path) -> String {
    let s = rel.with_extension("").to_string_lossy().replace('\\', "/");
    let s = s.strip_suffix("/mod").unwrap_or(&s);
    if s == "lib" {
        String::new()
    } else {
        s.replace('/', "::")
    }
}

fn sources(dir: &Path, root: &Path, out: &mut Vec<(String, String)>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            sources(&path, root, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            let text = std::fs::read_to_string(&path).unwrap();
            out.push((module_of(path.strip_prefix(root).unwrap()), text));
        }
    }
}

/// The code of a file without comments and without its test module.
fn code(text: &str) -> String {
    let text = text.split("#[cfg(test)]").next().unwrap();
    text.lines()
        .map(|l| l.split("//").next().unwrap())
        .collect::<Vec<_>>()
        .join("\n")
}

/// The module paths `text` names: `crate::a::b::Item`, `crate::a::{b, C}`
/// and `super::x`, resolved against `modules` (longest known prefix).
fn edges(module: &str, text: &str, modules: &BTreeSet<String>) -> BTreeSet<String> {
    let parent = module.rsplit_once("::").map_or("", |p| p.0).to_owned();
    let mut out = BTreeSet::new();
    let idents = |s: &str| -> Vec<String> {
        s.split("::")
            .map(|p| {
                p.chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect()
            })
            .collect()
    };
    let mut resolve = |base: &str, rest: &str| {
        // `a::b::{c, D}`: the prefix, then each name in the braces
        let (head, group) = match rest.split_once("::{") {
            Some((h, g)) => (h, g.split('}').next().unwrap_or("")),
            None => (rest, ""),
        };
        let mut path: Vec<String> = if base.is_empty() {
            Vec::new()
        } else {
            vec![base.to_owned()]
        };
        let mut known = (!base.is_empty()).then(|| base.to_owned());
        for p in idents(head) {
            if p.is_empty() {
                break;
            }
            path.push(p);
            let m = path.join("::");
            if modules.contains(&m) {
                known = Some(m);
            } else {
                break;
            }
        }
        if let Some(k) = &known {
            for g in group.split(',') {
                let m = format!("{k}::{}", g.trim());
                if modules.contains(&m) {
                    out.insert(m);
                }
            }
        }
        if let Some(k) = known {
            out.insert(k);
        }
    };
    for (i, _) in text.match_indices("crate::") {
        resolve("", &text[i + "crate::".len()..]);
    }
    for (i, _) in text.match_indices("super::") {
        resolve(&parent, &text[i + "super::".len()..]);
    }
    out.remove(module);
    out
}

#[test]
fn the_modules_import_each_other_without_cycles() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    sources(&root, &root, &mut files);
    let modules: BTreeSet<String> = files.iter().map(|(m, _)| m.clone()).collect();
    for m in [
        "trace",
        "function",
        "passes::lanes",
        "schedule",
        "backend::render",
        "emit",
    ] {
        assert!(modules.contains(m), "no module {m}: {modules:?}");
    }
    let graph: BTreeMap<String, BTreeSet<String>> = files
        .iter()
        .map(|(m, text)| (m.clone(), edges(m, &code(text), &modules)))
        .collect();
    // the checker sees the imports it must see
    assert!(
        graph["emit"].contains("backend::split"),
        "{:?}",
        graph["emit"]
    );
    assert!(graph["backend::split"].contains("backend::render"));
    assert!(graph["backend::render"].contains("backend"));
    // depth-first search for a back edge
    fn visit(
        m: &str,
        graph: &BTreeMap<String, BTreeSet<String>>,
        state: &mut BTreeMap<String, u8>,
        stack: &mut Vec<String>,
    ) {
        match state.get(m) {
            Some(2) => return,
            Some(1) => {
                let from = stack.iter().position(|s| s == m).unwrap();
                panic!("import cycle: {} → {m}", stack[from..].join(" → "));
            }
            _ => {}
        }
        state.insert(m.to_owned(), 1);
        stack.push(m.to_owned());
        for next in &graph[m] {
            // the crate root only re-exports; a path through it is a path to the item
            if !next.is_empty() {
                visit(next, graph, state, stack);
            }
        }
        stack.pop();
        state.insert(m.to_owned(), 2);
    }
    let mut state = BTreeMap::new();
    for m in graph.keys() {
        visit(m, &graph, &mut state, &mut Vec::new());
    }
}
