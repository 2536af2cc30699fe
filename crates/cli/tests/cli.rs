//! The `quadtail` binary end to end.

use std::path::PathBuf;
use std::process::Command;

fn quadtail(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_quadtail"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("quadtail-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn statics_prints_eq85_for_the_pendulum() {
    let (ok, out, err) = quadtail(&["statics", "--tail", "pendulum", "--json"]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let u: Vec<f64> = v[0]["values"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    let eq85 = [
        0.0, 1.629, 7.694, 0.0, 1.629, 7.694, 0.0, 1.899, 7.153, 0.0, 1.899, 7.153,
    ];
    for (a, b) in u.iter().zip(eq85) {
        assert!((a - b).abs() < 1e-3, "{a} vs {b}");
    }
}

#[test]
fn statics_without_a_tail_prints_all_three() {
    let (ok, out, err) = quadtail(&["statics"]);
    assert!(ok, "{err}");
    for name in ["pendulum", "r3", "usrt"] {
        assert!(out.contains(&format!("{name} — base exact")), "{out}");
    }
}

#[test]
fn dynamics_at_rest_is_the_static_load() {
    let (ok, out, err) = quadtail(&["dynamics", "--tail", "pendulum", "--json"]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let id = v["inverse_dynamics"].as_array().unwrap();
    // pz row at rest carries the whole weight: 12 + 8·1.2 + 1 kg
    let w = (12.0 + 8.0 * 1.2 + 1.0) * 9.8;
    let pz = id[2].as_f64().unwrap();
    assert!(pz > 0.4 * w && pz < w, "pz row {pz} vs weight {w}");
    assert_eq!(v["mass_matrix"].as_array().unwrap().len(), 8);
}

#[test]
fn dynamics_rejects_a_wrong_length_and_an_unreachable_pose() {
    let (ok, _, err) = quadtail(&["dynamics", "--tail", "r3", "--q", "0,0,0.4"]);
    assert!(
        !ok && err.contains("--q has 3 numbers, the model has 9"),
        "{err}"
    );
    let (ok, _, err) = quadtail(&["dynamics", "--tail", "pendulum", "--q", "0,0,0.7,0,0,0,0,0"]);
    assert!(!ok && err.contains("cannot reach"), "{err}");
    let (ok, _, err) = quadtail(&["statics", "--tail", "dragon"]);
    assert!(!ok && err.contains("dragon"), "{err}");
}

#[test]
fn simulate_writes_the_trajectory_csv() {
    let dir = tmp("sim");
    let scenario = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenarios/pendulum-yaw.toml"
    );
    let (ok, out, err) = quadtail(&["simulate", scenario, "--out", dir.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(out.contains("yaw φz"), "{out}");
    let csv = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next().unwrap(),
        "t,px,py,pz,phi_x,phi_y,phi_z,theta_ta,theta_tb"
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 61);
    assert_eq!(rows.last().unwrap()[0], 0.3);
    assert!(
        rows.last().unwrap()[8] > 0.0,
        "the yaw torque swings the tail to the right"
    );
}

#[test]
fn simulate_reports_a_bad_scenario_and_keeps_partial_output() {
    let dir = tmp("bad");
    std::fs::create_dir_all(&dir).unwrap();
    let s = dir.join("s.toml");
    std::fs::write(&s, "tail = \"pendulum\"\nduration = 0.3\nsample = 0.01\n[inputs]\nlegs = [0,0,0,0,0,0,0,0,0,0,0]\n").unwrap();
    let (ok, _, err) = quadtail(&[
        "simulate",
        s.to_str().unwrap(),
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(
        !ok && err.contains("inputs.legs") && err.contains("12 entries"),
        "{err}"
    );
    // no leg torques: the robot collapses; the run stops with the samples before
    std::fs::write(&s, "tail = \"pendulum\"\nduration = 2.0\nsample = 0.01\n[inputs]\nlegs = [0,0,0,0,0,0,0,0,0,0,0,0]\n").unwrap();
    let (ok, _, err) = quadtail(&[
        "simulate",
        s.to_str().unwrap(),
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(
        !ok && err.contains("leg") && err.contains("samples before it"),
        "{err}"
    );
    let csv = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
    assert!(csv.lines().count() > 10, "partial output kept");
}

#[test]
fn simulate_tracks_a_planned_tail_motion_under_the_model_files_controller() {
    let dir = tmp("track");
    let scenario = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenarios/pendulum-track.toml"
    );
    let (ok, _, err) = quadtail(&["simulate", scenario, "--out", dir.to_str().unwrap()]);
    assert!(ok, "{err}");
    let csv = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
    let last: Vec<f64> = csv
        .lines()
        .last()
        .unwrap()
        .split(',')
        .map(|x| x.parse().unwrap())
        .collect();
    assert!(
        (last[8].to_degrees() - 40.0).abs() < 0.5,
        "θ_tb ends at the planned 40°: {}",
        last[8].to_degrees()
    );
}

#[test]
fn codegen_writes_a_standalone_crate_and_rejects_a_bad_model() {
    let dir = tmp("codegen");
    let model = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/pendulum.toml");
    let (ok, out, err) = quadtail(&["codegen", "--model", model, "--out", dir.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(out.contains("pendulum-dynamics"), "{out}");
    let cargo = std::fs::read_to_string(dir.join("Cargo.toml")).unwrap();
    assert!(cargo.contains("libm"), "{cargo}");
    let lib = std::fs::read_to_string(dir.join("src/lib.rs")).unwrap();
    let code = std::fs::read_to_string(dir.join("src/pendulum.rs")).unwrap();
    assert!(
        lib.contains("#![no_std]") && code.contains("pub fn inverse_dynamics("),
        "no_std crate with the dynamics"
    );
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "name = \"x\"\n").unwrap();
    let (ok, _, err) = quadtail(&[
        "codegen",
        "--model",
        bad.to_str().unwrap(),
        "--out",
        dir.join("b").to_str().unwrap(),
    ]);
    assert!(!ok && err.contains("bad.toml"), "{err}");
}

/// An edited model file keeps the generated engine: its parametric code,
/// which `--verbose` names and which gives the reference engine's values.
#[test]
fn an_edited_model_file_runs_on_the_parametric_code() {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/usrt.toml");
    let (ok, _, err) = quadtail(&["dynamics", "--model", root, "--verbose"]);
    assert!(
        ok && err.contains("engine: generated: the folded code of model `usrt`"),
        "{err}"
    );
    let dir = tmp("parametric");
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(root).unwrap();
    let edited = text
        .replace("joint_spacing = 0.08 ", "joint_spacing = 0.09 ")
        .replace("mass = 0.17", "mass = 0.25");
    assert_ne!(edited, text);
    let file = dir.join("heavier.toml");
    std::fs::write(&file, edited).unwrap();
    let f = file.to_str().unwrap();
    let run = |engine: &str| {
        let (ok, out, err) = quadtail(&[
            "dynamics",
            "--model",
            f,
            "--json",
            "--verbose",
            "--engine",
            engine,
        ]);
        assert!(ok, "{err}");
        (
            serde_json::from_str::<serde_json::Value>(&out).unwrap(),
            err,
        )
    };
    let ((g, gerr), (r, rerr)) = (run("generated"), run("reference"));
    assert!(
        gerr.contains("engine: generated-parametric: the parametric code of model `usrt`"),
        "{gerr}"
    );
    assert!(rerr.contains("engine: reference"), "{rerr}");
    let flat = |v: &serde_json::Value| -> Vec<f64> {
        let id = v["inverse_dynamics"].as_array().unwrap();
        id.iter().map(|x| x.as_f64().unwrap()).collect()
    };
    let (a, b) = (flat(&g), flat(&r));
    assert_eq!(a.len(), 18);
    for (x, y) in a.iter().zip(&b) {
        assert!((x - y).abs() <= 1e-12 * y.abs().max(1.0), "{x} vs {y}");
    }
    let (ok, out, err) = quadtail(&["dynamics", "--tail", "usrt", "--json"]);
    assert!(ok, "{err}");
    let shipped = flat(&serde_json::from_str(&out).unwrap());
    assert!(
        a[2] > shipped[2],
        "the heavier tail loads the legs more: {} vs {}",
        a[2],
        shipped[2]
    );
}

/// `derivatives --json`: the five matrices under their keys, of their
/// shapes, with M·∂q̈/∂u = A (the `dynamics` command's M and A); a bad `--u`
/// is an error naming it.
#[test]
fn derivatives_prints_the_five_jacobians() {
    let q = "0.01,0,0.39,0.05,-0.03,0.02,0.3,-0.2";
    let (ok, out, err) = quadtail(&[
        "derivatives",
        "--tail",
        "pendulum",
        "--json",
        "--q",
        q,
        "--qd",
        "0.1,0,0,0.2,0,0,1,0",
        "--u",
        "0,1.6,7.7,0,1.6,7.7,0,1.9,7.2,0,1.9,7.2,0.1,0",
    ]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let mat = |k: &str| -> Vec<Vec<f64>> {
        (v[k].as_array().unwrap_or_else(|| panic!("no {k}")).iter())
            .map(|r| {
                r.as_array()
                    .unwrap()
                    .iter()
                    .map(|x| x.as_f64().unwrap())
                    .collect()
            })
            .collect()
    };
    for (k, cols) in [
        ("dtau_dq", 8),
        ("dtau_dqd", 8),
        ("dqdd_dq", 8),
        ("dqdd_dqd", 8),
        ("dqdd_du", 14),
    ] {
        let m = mat(k);
        assert!(
            m.len() == 8 && m.iter().all(|r| r.len() == cols),
            "{k}: {m:?}"
        );
    }
    let (ok, out, err) = quadtail(&["dynamics", "--tail", "pendulum", "--json", "--q", q]);
    assert!(ok, "{err}");
    let d: serde_json::Value = serde_json::from_str(&out).unwrap();
    let get = |k: &str| -> Vec<Vec<f64>> {
        (d[k].as_array().unwrap().iter())
            .map(|r| {
                r.as_array()
                    .unwrap()
                    .iter()
                    .map(|x| x.as_f64().unwrap())
                    .collect()
            })
            .collect()
    };
    let (m, a, du) = (get("mass_matrix"), get("actuation"), mat("dqdd_du"));
    for r in 0..8 {
        for j in 0..14 {
            let ma: f64 = (0..8).map(|k| m[r][k] * du[k][j]).sum();
            assert!(
                (ma - a[r][j]).abs() <= 1e-10 * a[r][j].abs().max(1.0),
                "{ma} vs {}",
                a[r][j]
            );
        }
    }
    let (ok, _, err) = quadtail(&["derivatives", "--tail", "pendulum", "--u", "1,2"]);
    assert!(
        !ok && err.contains("--u has 2 numbers, the model has 14 inputs"),
        "{err}"
    );
    let (ok, out, err) = quadtail(&["derivatives", "--tail", "r3"]);
    assert!(
        ok && out.contains("∂q̈/∂u") && out.contains("derivatives by generated code"),
        "{err}"
    );
    let (ok, out, err) = quadtail(&["derivatives", "--tail", "r3", "--engine", "reference"]);
    assert!(ok && out.contains("derivatives by dual numbers"), "{err}");
}

/// The generated engine's derivatives equal the reference's duals through
/// the CLI too, at a moving state.
#[test]
fn derivatives_of_both_engines_agree() {
    let run = |engine: &str| -> serde_json::Value {
        let (ok, out, err) = quadtail(&[
            "derivatives",
            "--tail",
            "usrt",
            "--json",
            "--engine",
            engine,
            "--qd",
            "0.1,-0.2,0.05,0.3,-0.1,0.2,0.5,-0.4,0.3,0.2,-0.1,0.6,0.2,0.1,-0.3,0.4,0.1,-0.2",
            "--qdd",
            "1,0,0,0,2,0,0,0,0,1,0,0,0,0,0,0,3,0",
        ]);
        assert!(ok, "{err}");
        serde_json::from_str(&out).unwrap()
    };
    let (g, r) = (run("generated"), run("reference"));
    assert_eq!(
        (g["derivatives"].as_str(), r["derivatives"].as_str()),
        (Some("generated code"), Some("dual numbers"))
    );
    for key in ["dtau_dq", "dtau_dqd", "dqdd_dq", "dqdd_dqd", "dqdd_du"] {
        let rows = |v: &serde_json::Value| -> Vec<Vec<f64>> {
            (v[key].as_array().unwrap().iter())
                .map(|r| {
                    r.as_array()
                        .unwrap()
                        .iter()
                        .map(|x| x.as_f64().unwrap())
                        .collect()
                })
                .collect()
        };
        for (gr, rr) in rows(&g).iter().zip(&rows(&r)) {
            let scale = rr.iter().fold(1.0f64, |m, y| m.max(y.abs()));
            for (x, y) in gr.iter().zip(rr) {
                assert!((x - y).abs() <= 1e-12 * scale, "{key}: {x} vs {y}");
            }
        }
    }
}

/// `linearize --json`: A = [0 I; ∂q̈/∂q ∂q̈/∂q̇] and B = [0; ∂q̈/∂u] of
/// `derivatives` at the same point; by default the point is the initial
/// pose at rest under its static inputs, an equilibrium (q̈ ≈ 0).
#[test]
fn linearize_stacks_the_derivatives_about_an_equilibrium() {
    let json = |args: &[&str]| -> serde_json::Value {
        let (ok, out, err) = quadtail(args);
        assert!(ok, "{err}");
        serde_json::from_str(&out).unwrap()
    };
    let l = json(&["linearize", "--tail", "pendulum", "--json"]);
    let qdd: Vec<f64> = (l["qdd"].as_array().unwrap().iter())
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert!(qdd.iter().all(|x| x.abs() < 1e-9), "not at rest: {qdd:?}");
    let u: Vec<String> = (l["u"].as_array().unwrap().iter())
        .map(|x| x.as_f64().unwrap().to_string())
        .collect();
    let d = json(&[
        "derivatives",
        "--tail",
        "pendulum",
        "--json",
        "--u",
        &u.join(","),
    ]);
    let (a, b) = (&l["A"], &l["B"]);
    let f = |v: &serde_json::Value| v.as_f64().unwrap();
    // u went through JSON and back (serde_json's parse may be 1 ulp off)
    let near = |x: &serde_json::Value, y: &serde_json::Value| {
        let (x, y) = (f(x), f(y));
        assert!((x - y).abs() <= 1e-12 * y.abs().max(1.0), "{x} vs {y}");
    };
    for i in 0..8 {
        for j in 0..8 {
            assert_eq!(f(&a[i][j]), 0.0);
            assert_eq!(f(&a[i][8 + j]), f64::from(u8::from(i == j)));
            near(&a[8 + i][j], &d["dqdd_dq"][i][j]);
            near(&a[8 + i][8 + j], &d["dqdd_dqd"][i][j]);
        }
        for j in 0..14 {
            assert_eq!(f(&b[i][j]), 0.0);
            near(&b[8 + i][j], &d["dqdd_du"][i][j]);
        }
    }
    let (ok, _, err) = quadtail(&["linearize", "--tail", "usrt", "--u", "1"]);
    assert!(
        !ok && err.contains("--u has 1 numbers, the model has 18 inputs"),
        "{err}"
    );
}

/// A run CSV's columns `t` and the coordinates q (they come before the
/// first target column `…_d`) on its last row.
fn last_state(csv: &std::path::Path) -> Vec<f64> {
    let text = std::fs::read_to_string(csv).unwrap();
    let head: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let n = head.iter().position(|h| h.ends_with("_d")).unwrap();
    let last = text.lines().last().unwrap();
    last.split(',')
        .take(n)
        .map(|x| x.parse().unwrap())
        .collect()
}

#[test]
fn experiment_runs_on_rodas4_and_ends_where_dopri5_does() {
    // E4's USRT runs (0.3 s free, 1.2 s torso held): the stiff ones
    let (d5, r4) = (tmp("e4-dopri5"), tmp("e4-rodas4"));
    let e4 = [
        "experiment",
        "e4",
        "--tail",
        "usrt",
        "--cable",
        "loose",
        "--out",
    ];
    let (ok, out, err) = quadtail(&[&e4[..], &[d5.to_str().unwrap()]].concat());
    assert!(ok, "{err}");
    // the default says what it always said
    assert!(
        out.contains("2 runs (0 stopped early)")
            && out.contains("with the generated engine →")
            && !out.contains("RODAS4"),
        "{out}"
    );
    let (ok, out, err) =
        quadtail(&[&e4[..], &[r4.to_str().unwrap(), "--integrator", "rodas4"]].concat());
    assert!(ok, "{err}");
    assert!(
        out.contains("2 runs (0 stopped early)")
            && out.contains("with the generated engine and RODAS4 (rtol 1e-6, atol 1e-8) →"),
        "{out}"
    );
    for id in ["e4_usrt_20_exact", "e4_usrt_20_exact_fixed"] {
        let csv = format!("runs/{id}.csv");
        let (a, b) = (last_state(&d5.join(&csv)), last_state(&r4.join(&csv)));
        assert_eq!(
            (a.len(), a[0]),
            (1 + 18, b[0]),
            "{id}: t, then the 18 coordinates"
        );
        // both at rtol 1e-6, atol 1e-8, where each ends within 1e-6 of a
        // DOPRI5 run at rtol 1e-10 (tests/tests/stiff.rs): within 2e-6 of
        // each other; and not equal, or the flag changed nothing
        let dev = (a[1..].iter().zip(&b[1..]))
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        eprintln!("{id}: final q of rodas4 within {dev:.1e} of dopri5's");
        assert!(dev < 2e-6 && dev > 0.0, "{id}: {dev:e}");
    }
}

#[test]
fn experiment_e4_on_the_tracking_cable_law_reports_equal_tracking() {
    let d = tmp("e4-tracking");
    let (ok, out, err) = quadtail(&[
        "experiment",
        "e4",
        "--cable",
        "tracking",
        "--out",
        d.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    // the R3's two runs and the USRT's two on the tracking law
    assert!(out.contains("4 runs (0 stopped early)"), "{out}");
    for id in [
        "e4_usrt_20_exact_tracking",
        "e4_usrt_20_exact_fixed_tracking",
    ] {
        assert!(d.join(format!("runs/{id}.csv")).is_file(), "{id}");
    }
    assert!(!d.join("runs/e4_usrt_20_exact.csv").exists());
    let summary = std::fs::read_to_string(d.join("summary.md")).unwrap();
    let row = |start: &str| {
        summary
            .lines()
            .find(|l| l.starts_with(&format!("| {start}")))
            .unwrap_or_else(|| panic!("no row `{start}` in\n{summary}"))
            .to_string()
    };
    // within the bound, and the pitch comparison made (R3 and USRT both ran)
    let errors = row("E4 at equal tracking: mean curvature");
    assert!(errors.ends_with("| yes |"), "{errors}");
    let pitch = row("E4 at equal tracking: R3 gives more");
    assert!(
        pitch.contains("USRT -") && !pitch.contains("missing"),
        "{pitch}"
    );
    // the study's rows need the loose USRT runs, which did not run
    assert!(row("E4: R3 gives more").contains("run missing or failed"));
}

#[test]
fn a_bad_integrator_is_clap_s_error_naming_the_flag() {
    let o = tmp("bad-integrator");
    for args in [
        &["experiment", "e4", "--integrator", "rk4", "--out"][..],
        &["experiment", "e4", "--integrator", "RODAS4", "--out"],
        &["reproduce", "--integrator", "ode45", "--out"],
    ] {
        let run = Command::new(env!("CARGO_BIN_EXE_quadtail"))
            .args(args)
            .arg(&o)
            .output()
            .unwrap();
        let (out, err) = (
            String::from_utf8_lossy(&run.stdout),
            String::from_utf8_lossy(&run.stderr),
        );
        let bad = args[args.len() - 2];
        assert!(
            run.status.code() == Some(2)
                && out.is_empty()
                && err.contains(&format!("invalid value '{bad}' for '--integrator"))
                && err.contains("[possible values: dopri5, rodas4]"),
            "{args:?}: {err}"
        );
        assert!(!o.exists(), "a usage error writes nothing");
    }
    // reproduce takes the flag (the run stops at its own check, exit 1)
    let (ok, _, err) = quadtail(&[
        "reproduce",
        "--integrator",
        "rodas4",
        "--modes",
        "exact,exact",
        "--out",
        o.to_str().unwrap(),
    ]);
    assert!(!ok && err.contains("--modes lists `exact` twice"), "{err}");
}
