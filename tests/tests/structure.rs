//! The crate graph a controller author relies on: the runtime builds no
//! plotting code, thread pool or progress bar (those are the study's and
//! the CLI's).

use std::path::Path;

fn dependencies(krate: &str) -> Vec<String> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join(krate)
        .join("Cargo.toml");
    let manifest: toml::Table = std::fs::read_to_string(&p).unwrap().parse().unwrap();
    manifest["dependencies"]
        .as_table()
        .unwrap()
        .keys()
        .cloned()
        .collect()
}

#[test]
fn the_runtime_depends_on_no_plotting_threads_or_progress_bars() {
    let deps = dependencies("crates/quadtail");
    assert!(deps.contains(&"quadtail-generated".to_owned()), "{deps:?}");
    for heavy in ["plotters", "png", "rayon", "indicatif", "quadtail-study"] {
        assert!(
            !deps.iter().any(|d| d == heavy),
            "the runtime depends on {heavy}: {deps:?}"
        );
    }
    let study = dependencies("crates/study");
    for d in ["quadtail", "plotters", "rayon"] {
        assert!(
            study.iter().any(|s| s == d),
            "the study depends on {d}: {study:?}"
        );
    }
}

/// The README's controller snippet is the generated crate's doc test, so
/// `cargo test` compiles and runs what a new user copies.
#[test]
fn the_readme_snippet_is_a_doc_test() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let readme = std::fs::read_to_string(root.join("README.md")).unwrap();
    let lib = std::fs::read_to_string(root.join("generated/src/lib.rs")).unwrap();
    let snippet = readme
        .split("```rust\n")
        .nth(1)
        .and_then(|s| s.split("```").next())
        .expect("a ```rust block in the README");
    let doc: String = snippet
        .lines()
        .map(|l| {
            if l.is_empty() {
                "//!\n".to_owned()
            } else {
                format!("//! {l}\n")
            }
        })
        .collect();
    assert!(
        lib.contains(&doc),
        "README snippet not in generated/src/lib.rs:\n{doc}"
    );
}

#[allow(dead_code)] // its main
#[path = "../../generated/examples/computed_torque.rs"]
mod computed_torque;

/// docs/controllers.md shows the computed-torque example as it is, and the
/// example's loop keeps the PT's torso within 0.5° of level.
#[test]
fn the_computed_torque_example_is_the_docs_and_holds_the_torso() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let doc = std::fs::read_to_string(root.join("docs/controllers.md")).unwrap();
    let ex = std::fs::read_to_string(root.join("generated/examples/computed_torque.rs")).unwrap();
    assert!(
        doc.contains(&format!("```rust\n{ex}```")),
        "docs/controllers.md does not show generated/examples/computed_torque.rs as it is"
    );
    let tilt = computed_torque::run().unwrap();
    println!("computed-torque example: max torso tilt {tilt:.2e} deg");
    assert!(tilt <= 0.5, "{tilt}");
}
