//! The generator's whole output for the generated crate: deterministic,
//! rerun on exactly its inputs, and simplification at least halves the
//! USRT's operation counts.

use std::path::{Path, PathBuf};

use quadtail_codegen::{trace_model, Builder, Flavour};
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
    let build = |dir: &str| {
        (Builder::new().model_list(&list).out_dir(base.join(dir)))
            .cargo_metadata(false)
            .compile()
            .unwrap()
    };
    let read = build("a");
    build("b");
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
        "quadtail.rs",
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

/// A selection of functions and one flavour: only those functions, and no
/// table entry when the entry's functions are not all there.
#[test]
fn the_builder_emits_what_it_is_asked_for() {
    let base = std::env::temp_dir().join(format!("quadtail-builder-{}", std::process::id()));
    let model = root().join("models/pendulum.toml");
    let read = Builder::new()
        .model(&model)
        .out_dir(&base)
        .functions(&["inverse_dynamics", "leg_angles"])
        .flavour(Flavour::Folded)
        .cargo_metadata(false)
        .compile()
        .unwrap();
    assert_eq!(read, vec![model]);
    let src = std::fs::read_to_string(base.join("pendulum.rs")).unwrap();
    for (f, want) in [
        ("pub fn inverse_dynamics(", true),
        ("pub fn leg_angles_slice(", true),
        ("pub fn mass_matrix(", false),
        ("pub const MODULE", false),
    ] {
        assert_eq!(src.contains(f), want, "{f}");
    }
    assert!(!base.join("pendulum_parametric.rs").exists());
    let models = std::fs::read_to_string(base.join("models.rs")).unwrap();
    assert!(
        models.contains("pub static MODULES: &[Module] = &[];"),
        "{models}"
    );
    let _ = std::fs::remove_dir_all(&base);
}

/// Errors name what is wrong: the function, the model file and its field,
/// a missing file, a missing output folder.
#[test]
fn the_builders_errors_name_what_is_wrong() {
    let dir = std::env::temp_dir().join(format!("quadtail-builder-err-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let model = root().join("models/pendulum.toml");
    let err = |b: Builder| b.cargo_metadata(false).compile().unwrap_err().to_string();
    let out = dir.join("out");
    let e = err(Builder::new()
        .model(&model)
        .out_dir(&out)
        .functions(&["inverse_dynamic"]));
    assert!(
        e.contains("`inverse_dynamic`") && e.contains("inverse_dynamics"),
        "{e}"
    );
    let bad = dir.join("bad.toml");
    let text = std::fs::read_to_string(&model).unwrap();
    let mass = text
        .lines()
        .find(|l| l.trim_start().starts_with("mass"))
        .unwrap();
    std::fs::write(&bad, text.replacen(mass, "mass = -1.0", 1)).unwrap();
    let e = err(Builder::new().model(&bad).out_dir(&out));
    assert!(e.contains("bad.toml") && e.contains("mass"), "{e}");
    let e = err(Builder::new().model(dir.join("missing.toml")).out_dir(&out));
    assert!(e.contains("missing.toml"), "{e}");
    let e = err(Builder::new().out_dir(&out));
    assert!(e.contains("no model files"), "{e}");
    if std::env::var_os("OUT_DIR").is_none() {
        let e = err(Builder::new().model(&model));
        assert!(e.contains("no output folder"), "{e}");
    }
    assert!(!out.exists(), "a failed build wrote files");
    let _ = std::fs::remove_dir_all(&dir);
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
