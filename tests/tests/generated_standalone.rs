//! `quadtail_codegen::write_standalone_crate` (behind `quadtail codegen`)
//! writes a crate that builds on its own, `no_std` with only libm, without
//! warnings, the same bytes every time; and the workspace's generated crate
//! is `no_std` by default.

use std::path::{Path, PathBuf};
use std::process::Command;

use quadtail_codegen::write_standalone_crate;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_owned()
}

fn files(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut v = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.file_name().unwrap() == "target" {
            continue;
        }
        if p.is_dir() {
            v.extend(files(&p));
        } else {
            v.push((
                p.strip_prefix(dir).unwrap().to_owned(),
                std::fs::read(&p).unwrap(),
            ));
        }
    }
    v.sort();
    v
}

#[test]
fn standalone_crate_builds_on_its_own_and_is_deterministic() {
    let base = std::env::temp_dir().join(format!("quadtail-standalone-{}", std::process::id()));
    let (a, b) = (base.join("a"), base.join("b"));
    let model = root().join("models/pendulum.toml");
    assert_eq!(
        write_standalone_crate(&model, &a, false, false).unwrap(),
        "pendulum-dynamics"
    );
    write_standalone_crate(&model, &b, false, false).unwrap();
    assert_eq!(files(&a), files(&b), "two runs wrote different bytes");

    let manifest = std::fs::read_to_string(a.join("Cargo.toml")).unwrap();
    assert!(manifest.contains("[dependencies]\nlibm = "), "{manifest}");
    assert!(
        !manifest.contains("path ="),
        "depends on the workspace: {manifest}"
    );
    let lib = std::fs::read_to_string(a.join("src/lib.rs")).unwrap();
    assert!(lib.contains("#![no_std]"));

    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    // default features: no_std, math through libm
    let out = Command::new(cargo)
        .args(["build", "--offline", "--quiet"])
        .current_dir(&a)
        .env("CARGO_TARGET_DIR", a.join("target"))
        .env("RUSTFLAGS", "-D warnings")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn generated_crate_is_no_std_by_default() {
    let dir = root().join("generated");
    let lib = std::fs::read_to_string(dir.join("src/lib.rs")).unwrap();
    assert!(lib.contains("\n#![no_std]\n"), "{lib}");
    // std only behind the feature
    let std_lines: Vec<&str> = lib
        .lines()
        .filter(|l| l.contains("extern crate std"))
        .collect();
    assert_eq!(std_lines.len(), 1);
    assert!(lib.contains("#[cfg(feature = \"std\")]\nextern crate std;"));
    let manifest: toml::Table = std::fs::read_to_string(dir.join("Cargo.toml"))
        .unwrap()
        .parse()
        .unwrap();
    let default = manifest["features"]["default"].as_array().unwrap();
    assert!(default.is_empty(), "default features {default:?}");
    // libm, and nalgebra only behind its feature and without std
    let deps = manifest["dependencies"].as_table().unwrap();
    let required: Vec<&String> = (deps.iter())
        .filter(|(_, d)| {
            !d.get("optional")
                .and_then(toml::Value::as_bool)
                .unwrap_or(false)
        })
        .map(|(k, _)| k)
        .collect();
    assert_eq!(required, ["libm"]);
    let na = &deps["nalgebra"];
    assert_eq!(na["default-features"].as_bool(), Some(false), "{na}");
}
