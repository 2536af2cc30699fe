//! The generator's whole output for the generated crate: deterministic,
//! rerun on exactly its inputs, and simplification at least halves the
//! USRT's operation counts.

use std::path::{Path, PathBuf};

use quadtail_codegen::{generate_out_dir, trace_model, ModuleOptions};
use quadtail_model::{Model, TailKind};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_owned()
}

fn read_dir(dir: &Path) -> Vec<(String, String)> {
    let mut v: Vec<(String, String)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let p = e.unwrap().path();
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            (name, std::fs::read_to_string(&p).unwrap())
        })
        .collect();
    v.sort();
    v
}

#[test]
fn build_output_is_deterministic_and_names_exactly_its_inputs() {
    let base = std::env::temp_dir().join(format!("quadtail-outdir-{}", std::process::id()));
    let list = root().join("generated/models.toml");
    let opts = ModuleOptions::default();
    let read = generate_out_dir(&list, &base.join("a"), &opts).unwrap();
    generate_out_dir(&list, &base.join("b"), &opts).unwrap();
    let (a, b) = (read_dir(&base.join("a")), read_dir(&base.join("b")));
    assert_eq!(a, b, "two runs wrote different bytes");
    let names: Vec<&str> = a.iter().map(|(n, _)| n.as_str()).collect();
    for want in [
        "math.rs",
        "models.rs",
        "table.rs",
        "report.txt",
        "usrt.rs",
        "r3.rs",
        "pendulum.rs",
    ] {
        assert!(names.contains(&want), "{names:?}");
    }
    // the list file, then each model file it names
    assert_eq!(read[0], list);
    let models: Vec<String> = read[1..]
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert!(
        models.contains(&"usrt.toml".to_owned()) && models.len() >= 3,
        "{models:?}"
    );
    let _ = std::fs::remove_dir_all(&base);
}

/// The bar: the USRT's operation count after simplification at most
/// half of before. Per function the inverse dynamics is near the bar (its
/// link-coordinate source multiplies by few zeros and ones, so there is less
/// to fold), the mass matrix far below; the bar holds for the model's code as
/// a whole, and no function grows.
#[test]
fn simplification_at_least_halves_the_usrt_operation_counts() {
    let code = trace_model(&Model::builtin(TailKind::Usrt)).unwrap();
    let (mut before, mut after) = (0, 0);
    for f in &code.functions {
        let r = f.report();
        println!("{}: {} → {} ops", r.name, r.before.ops(), r.after.ops());
        assert!(r.after.ops() < r.before.ops(), "{r}");
        before += r.before.ops();
        after += r.after.ops();
    }
    println!("all: {before} → {after} ops");
    assert!(2 * after <= before, "{after} of {before}");
}

#[test]
fn the_report_is_in_the_generated_crate() {
    let report = quadtail_generated::REPORT;
    for name in [
        "model pendulum",
        "model r3",
        "model usrt",
        "fn inverse_dynamics",
        "fn mass_matrix",
    ] {
        assert!(report.contains(name), "{report}");
    }
    assert!(quadtail_generated::usrt::REPORT.starts_with("model usrt: n = 18"));
}
