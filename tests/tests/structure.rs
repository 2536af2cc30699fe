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
