//! The C interface: `write_standalone_crate(…, c = true)` (behind
//! `quadtail codegen --c`) writes a crate whose static library and cbindgen
//! header a C program (tests/c/check_inverse_dynamics.c) compiles against
//! with `cc`, and the program's inverse dynamics equals the Rust values.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use quadtail_codegen::write_standalone_crate;
use quadtail_model::{Model, TailKind};
use quadtail_tests::{random_state, rel_err, rng};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_owned()
}

fn run(cmd: &mut Command) -> std::process::Output {
    let out = cmd.output().unwrap_or_else(|e| panic!("{cmd:?}: {e}"));
    assert!(
        out.status.success(),
        "{cmd:?}\n{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

#[test]
fn a_c_program_links_the_library_and_gets_the_rust_inverse_dynamics() {
    let dir = std::env::temp_dir().join(format!("quadtail-c-{}", std::process::id()));
    let model_file = root().join("models/pendulum.toml");
    let package = write_standalone_crate(&model_file, &dir, false, true).unwrap();
    let header = std::fs::read_to_string(dir.join("include/pendulum.h")).unwrap();
    for want in [
        "#define PENDULUM_N 8",
        "int32_t pendulum_inverse_dynamics(const double *q,",
        "int32_t pendulum_forward_dynamics(",
        "#define QUADTAIL_NOT_FINITE 3",
    ] {
        assert!(
            header.contains(want),
            "the header lacks `{want}`:\n{header}"
        );
    }

    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    run(Command::new(cargo)
        .args(["build", "--offline", "--quiet"])
        .current_dir(&dir)
        .env("CARGO_TARGET_DIR", dir.join("target"))
        .env("RUSTFLAGS", "-D warnings"));
    let lib = dir
        .join("target/debug")
        .join(format!("lib{}.a", package.replace('-', "_")));
    assert!(lib.exists(), "no static library at {}", lib.display());
    let exe = dir.join("check_inverse_dynamics");
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    run(Command::new(cc)
        .args(["-std=c99", "-Wall", "-Wextra", "-Werror", "-O2", "-I"])
        .arg(dir.join("include"))
        .arg(root().join("tests/c/check_inverse_dynamics.c"))
        .arg(&lib)
        .args(["-lm", "-lpthread", "-ldl", "-o"])
        .arg(&exe));

    let model = Model::builtin(TailKind::Pendulum);
    let mut rand = rng(750);
    let states: Vec<_> = (0..50).map(|_| random_state(&model, &mut rand)).collect();
    let input: String = (states.iter())
        .map(|(q, qd, qdd)| {
            let all: Vec<String> = q
                .iter()
                .chain(qd)
                .chain(qdd)
                .map(|x| format!("{x:e}"))
                .collect();
            all.join(" ") + "\n"
        })
        .collect();
    let mut child = Command::new(&exe)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(input.as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut lines = stdout.lines();
    let mut worst = 0.0f64;
    for (q, qd, qdd) in &states {
        let got: Vec<f64> = (lines.next().expect("a line per state").split(' '))
            .map(|x| x.parse().unwrap())
            .collect();
        // `{:e}` prints the shortest digits that read back to the same bits
        let want = model.inverse_dynamics_twist(q, qd, qdd);
        let e = rel_err(&got, &want);
        assert!(e <= 1e-12, "C against Rust: {e:.2e}");
        worst = worst.max(e);
    }
    assert_eq!(lines.next(), Some("checks ok"));
    println!("C inverse dynamics against the model's, worst {worst:.2e}");
    let _ = std::fs::remove_dir_all(&dir);
}
