//! Each class of hostile input that once panicked, aborted, hung, printed
//! NaN, overwrote a file, was accepted silently or got an unclear error:
//! a shipped file with one line changed, or an abusive argument. Each now
//! gets a result or a one-line error naming the file or flag, the field and
//! the value. In-process through [`quadtail_cli::main_with`], except where
//! the process's own stdout is the point.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "quadtail-hostile-cli-{}-{name}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Exit code, stdout, stderr.
fn run(args: &[&str]) -> (i32, String, String) {
    let (mut out, mut err) = (Vec::new(), Vec::new());
    let code = quadtail_cli::main_with(
        std::iter::once("quadtail").chain(args.iter().copied()),
        &mut out,
        &mut err,
    );
    (
        code,
        String::from_utf8_lossy(&out).into(),
        String::from_utf8_lossy(&err).into(),
    )
}

/// The one-line error of a command that must fail with exit code 1.
fn error(args: &[&str]) -> String {
    let (code, out, err) = run(args);
    assert_eq!(code, 1, "quadtail {}: {out}{err}", args.join(" "));
    assert!(
        err.starts_with("error: ") && err.lines().count() == 1,
        "not one line: {err}"
    );
    err
}

/// A shipped file (under the repository root) with `from` replaced by `to`,
/// written into `d` as `name`.
fn edited(rel: &str, from: &str, to: &str, d: &Path, name: &str) -> String {
    let text = std::fs::read_to_string(root().join(rel)).unwrap();
    assert!(text.contains(from), "test setup: `{from}` not in {rel}");
    let p = d.join(name);
    std::fs::write(&p, text.replacen(from, to, 1)).unwrap();
    p.to_str().unwrap().to_owned()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn sample_counts_and_sizes_are_bounded_not_panics_or_aborts() {
    let d = dir("counts");
    let yaw = "scenarios/pendulum-yaw.toml";
    let o = d.join("o");
    for (from, to, what) in [
        (
            "duration = 0.3 ",
            "duration = 1e300 ",
            "duration = 1e300: outside the plausible range 0.001 to 60 s",
        ),
        (
            "duration = 0.3 ",
            "duration = 1e9 ",
            "duration = 1000000000: outside",
        ),
        (
            "sample = 0.005 ",
            "sample = 1e-300 ",
            "sample = 1e-300: outside the plausible range 1e-5 to 60 s",
        ),
        (
            "sample = 0.005 ",
            "sample = 1e-9 ",
            "sample = 1e-9: outside",
        ),
        (
            "duration = 0.3 ",
            "duration = 5e-324 ",
            "duration = 5e-324: outside",
        ),
    ] {
        let p = edited(yaw, from, to, &d, "s.toml");
        let e = error(&["simulate", &p, "--out", s(&o)]);
        assert!(e.contains(&format!("{p}: {what}")), "{e}");
    }
    // rows: duration / sample within their ranges, but too many of them
    let p = edited(yaw, "sample = 0.005 ", "sample = 0.00001 ", &d, "s.toml");
    let p2 = std::fs::read_to_string(&p)
        .unwrap()
        .replace("duration = 0.3 ", "duration = 60 ");
    std::fs::write(&p, p2).unwrap();
    let e = error(&["simulate", &p, "--out", s(&o)]);
    assert!(
        e.contains("sample = 1e-5: gives 6000000 rows") && e.contains("at most 100000"),
        "{e}"
    );
    assert!(!o.exists(), "nothing written for a rejected scenario");
}

#[test]
fn tail_sizes_are_bounded_in_every_command() {
    let d = dir("sizes");
    let r3 = "models/r3.toml";
    let big = edited(
        r3,
        "segments = 2 ",
        "segments = 9223372036854775807 ",
        &d,
        "big.toml",
    );
    let what = "big.toml: tail.segments = 9223372036854775807: must be at most 8";
    for args in [
        vec!["statics", "--model", &big],
        vec!["dynamics", "--model", &big],
        vec![
            "codegen",
            "--model",
            &big,
            "--out",
            d.join("c").to_str().unwrap(),
        ],
    ] {
        assert!(error(&args).contains(what), "{args:?}");
    }
    let sc = d.join("s.toml");
    std::fs::write(&sc, "model = \"big.toml\"\nduration = 0.3\nsample = 0.01\n").unwrap();
    assert!(error(&["simulate", s(&sc), "--out", s(&d.join("o"))]).contains(what));
    let links = edited(
        r3,
        "links_per_segment = 6 ",
        "links_per_segment = 10000000 ",
        &d,
        "l.toml",
    );
    assert!(error(&["statics", "--model", &links])
        .contains("tail.links_per_segment = 10000000: must be at most 16"));
    let links = edited(
        r3,
        "links_per_segment = 6 ",
        "links_per_segment = 1000 ",
        &d,
        "l.toml",
    );
    assert!(
        error(&["codegen", "--model", &links, "--out", s(&d.join("c"))])
            .contains("must be at most 16")
    );
    // 2 segments of 16 pass alone, 3 of 16 are too many links in all
    let links = edited(r3, "segments = 2 ", "segments = 3 ", &d, "l.toml");
    let t = std::fs::read_to_string(&links)
        .unwrap()
        .replace("links_per_segment = 6 ", "links_per_segment = 16 ");
    std::fs::write(&links, t).unwrap();
    assert!(error(&["statics", "--model", &links]).contains("make 48 links; at most 32 in all"));
    for j in ["100", "1000"] {
        let u = edited(
            "models/usrt.toml",
            "joints = 6 ",
            &format!("joints = {j} "),
            &d,
            "u.toml",
        );
        assert!(error(&["statics", "--model", &u])
            .contains(&format!("tail.joints = {j}: must be at most 16")));
        assert!(error(&["codegen", "--model", &u, "--out", s(&d.join("c"))])
            .contains("must be at most 16"));
    }
}

#[test]
fn an_endless_or_huge_input_file_is_refused() {
    let e = error(&["statics", "--model", "/dev/zero"]);
    assert!(
        e.contains("/dev/zero: cannot read: larger than 1024 KiB"),
        "{e}"
    );
    let d = dir("files");
    assert!(error(&["statics", "--model", s(&d)]).contains("is a folder, not a file"));
    let bin = d.join("bin.toml");
    std::fs::write(&bin, [0xff, 0xfe, 0x00]).unwrap();
    assert!(error(&["statics", "--model", s(&bin)]).contains("not UTF-8 text"));
    assert!(error(&["simulate", "/dev/zero", "--out", s(&d)]).contains("larger than"));
    // nesting past the parser's depth, on one line of half a megabyte
    let deep = d.join("deep.toml");
    std::fs::write(&deep, format!("name = {}\n", "[".repeat(500_000))).unwrap();
    let e = error(&["statics", "--model", s(&deep)]);
    assert!(
        e.contains("deep.toml: TOML syntax error at line 1, column 88: cannot recurse further")
            && e.len() < 300,
        "{e}"
    );
}

#[test]
fn a_track_too_fast_to_follow_is_refused_before_it_runs() {
    let d = dir("track");
    std::fs::copy(root().join("models/usrt.toml"), d.join("usrt.toml")).unwrap();
    let sc = d.join("s.toml");
    std::fs::write(
        &sc,
        "model = \"usrt.toml\"\nduration = 0.3\nsample = 0.005\n[inputs.track]\nshape = \"sine\"\n\
         amplitude_deg = [0,0,0,0,0,0,0,0,0,0,0,0]\nperiod = 1e-300\n",
    )
    .unwrap();
    let e = error(&[
        "simulate",
        s(&sc),
        "--out",
        s(&d.join("o")),
        "--engine",
        "reference",
    ]);
    assert!(
        e.contains("inputs.track.period = 1e-300: outside the plausible range 0.01 to 60 s"),
        "{e}"
    );
}

#[test]
fn results_that_are_not_finite_are_errors_naming_the_state() {
    for json in [false, true] {
        let mut args = vec![
            "dynamics",
            "--tail",
            "pendulum",
            "--qd",
            "1e308,0,0,0,0,0,0,0",
        ];
        if json {
            args.push("--json");
        }
        let e = error(&args);
        assert!(
            e.contains("the inverse dynamics is not finite") && e.contains("q̇ = [1e308, 0, 0"),
            "{e}"
        );
    }
    for engine in ["generated", "reference"] {
        let e = error(&[
            "dynamics",
            "--tail",
            "usrt",
            "--engine",
            engine,
            "--q",
            "0,0,0.4,0,0,0,0,3.14159265358979,0,0,0,0,0,0,0,0,0,0",
        ]);
        assert!(e.contains("USRT joint 1 is bent by σ = 180.0000°"), "{e}");
    }
    // just short of 180° the joint still has finite dynamics
    let (code, out, err) = run(&[
        "dynamics",
        "--tail",
        "usrt",
        "--engine",
        "reference",
        "--json",
        "--q",
        "0,0,0.4,0,0,0,0,3.14,0,0,0,0,0,0,0,0,0,0",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(!out.contains("null"), "{out}");
}

#[test]
fn absurd_model_values_are_refused_with_their_range() {
    let d = dir("absurd");
    for (file, from, to, what) in [
        (
            "models/pendulum.toml",
            "thigh_mass = 1.2 ",
            "thigh_mass = 1e300 ",
            "quadruped.thigh_mass = 1e300: outside the plausible range 1e-6 to 1000000 kg",
        ),
        (
            "models/pendulum.toml",
            "torso_width = 0.3 ",
            "torso_width = 1e300 ",
            "quadruped.torso_width = 1e300: outside the plausible range 1e-6 to 100 m",
        ),
        (
            "models/pendulum.toml",
            "length = 0.48",
            "length = 1e300",
            "tail.length = 1e300: outside",
        ),
        (
            "models/pendulum.toml",
            "tail_base = [0.0,",
            "tail_base = [1e300,",
            "quadruped.tail_base[0] = 1e300: outside the plausible range -100 to 100 m",
        ),
        (
            "models/r3.toml",
            "joint_spacing = 0.04",
            "joint_spacing = 1e300",
            "tail.joint_spacing = 1e300: outside",
        ),
        (
            "models/r3.toml",
            "com_offset = 0.0327",
            "com_offset = 1e300",
            "tail.com_offset = 1e300: outside the plausible range 0 to 100 m",
        ),
        (
            "models/usrt.toml",
            "angles_deg = [30.0,",
            "angles_deg = [3000.0,",
            "tail.cables.angles_deg[0] = 3000: outside the plausible range -720 to 720 °",
        ),
        (
            "models/usrt.toml",
            "inertia = [17.41e-5, 8.3e-5, 16.6e-5]",
            "inertia = [17.41e-5, 1e-6, 16.6e-5]",
            "tail.link.inertia = [0.0001741, 1e-6, 0.000166]: no body has these moments",
        ),
        (
            "models/usrt.toml",
            "damping = 1.0 ",
            "damping = 1e12 ",
            "tail.damping = 1000000000000: outside",
        ),
    ] {
        let p = edited(file, from, to, &d, "m.toml");
        let e = error(&["statics", "--model", &p]);
        assert!(e.contains(&format!("m.toml: {what}")), "{e}");
        // codegen refuses it the same way, before it writes anything
        let c = d.join("crate");
        assert!(error(&["codegen", "--model", &p, "--out", s(&c)]).contains(what));
        assert!(!c.exists());
    }
}

#[test]
fn codegen_refuses_a_users_folder_and_never_writes_over_its_input() {
    let d = dir("codegen");
    let model = root().join("models/pendulum.toml");
    let user = d.join("user");
    std::fs::create_dir_all(&user).unwrap();
    std::fs::write(user.join("Cargo.toml"), "[package]\nname = \"mine\"\n").unwrap();
    let e = error(&["codegen", "--model", s(&model), "--out", s(&user)]);
    assert!(e.contains("did not write") && e.contains("--force"), "{e}");
    assert_eq!(
        std::fs::read_to_string(user.join("Cargo.toml")).unwrap(),
        "[package]\nname = \"mine\"\n"
    );
    // a folder codegen wrote is written again without --force
    let own = d.join("own");
    assert_eq!(
        run(&["codegen", "--model", s(&model), "--out", s(&own)]).0,
        0
    );
    assert!(own.join(".quadtail-codegen").exists());
    assert_eq!(
        run(&["codegen", "--model", s(&model), "--out", s(&own)]).0,
        0
    );
    // the model file as the crate's own Cargo.toml: refused, even with --force
    let inplace = d.join("inplace");
    std::fs::create_dir_all(&inplace).unwrap();
    std::fs::copy(&model, inplace.join("Cargo.toml")).unwrap();
    let input = inplace.join("Cargo.toml");
    for force in [false, true] {
        let mut args = vec!["codegen", "--model", s(&input), "--out", s(&inplace)];
        if force {
            args.push("--force");
        }
        error(&args);
    }
    let e = error(&[
        "codegen",
        "--model",
        s(&input),
        "--out",
        s(&inplace),
        "--force",
    ]);
    assert!(e.contains("is the model file itself"), "{e}");
    assert_eq!(
        std::fs::read(&input).unwrap(),
        std::fs::read(&model).unwrap()
    );
    // --out naming a file
    let e = error(&["codegen", "--model", s(&model), "--out", s(&input)]);
    assert!(e.contains("is a file, not a folder"), "{e}");
}

#[test]
fn codegen_writes_through_no_planted_link() {
    let d = dir("links");
    let model = root().join("models/pendulum.toml");
    let out = d.join("out");
    assert_eq!(
        run(&["codegen", "--model", s(&model), "--out", s(&out)]).0,
        0
    );
    let victim = d.join("victim.txt");
    std::fs::write(&victim, "keep me\n").unwrap();
    std::fs::remove_file(out.join("src/lib.rs")).unwrap();
    std::os::unix::fs::symlink(&victim, out.join("src/lib.rs")).unwrap();
    assert_eq!(
        run(&["codegen", "--model", s(&model), "--out", s(&out)]).0,
        0
    );
    assert_eq!(std::fs::read_to_string(&victim).unwrap(), "keep me\n");
    assert!(!std::fs::symlink_metadata(out.join("src/lib.rs"))
        .unwrap()
        .file_type()
        .is_symlink());
    // a linked `src` folder is refused outright
    let elsewhere = d.join("elsewhere");
    std::fs::create_dir_all(&elsewhere).unwrap();
    std::fs::remove_dir_all(out.join("src")).unwrap();
    std::os::unix::fs::symlink(&elsewhere, out.join("src")).unwrap();
    let e = error(&["codegen", "--model", s(&model), "--out", s(&out)]);
    assert!(e.contains("`src` is a link"), "{e}");
    assert_eq!(std::fs::read_dir(&elsewhere).unwrap().count(), 0);
}

#[test]
fn model_names_that_collide_with_the_crates_modules_or_keywords_are_refused() {
    let d = dir("names");
    for (name, why) in [
        ("lib", "which the generated crate has already"),
        ("math", "which the generated crate has already"),
        ("libm", "which the generated crate has already"),
        ("fn", "a Rust keyword"),
        ("Self", "a Rust keyword"),
    ] {
        let p = edited(
            "models/pendulum.toml",
            "name = \"pendulum\"",
            &format!("name = \"{name}\""),
            &d,
            "m.toml",
        );
        let out = d.join(format!("c-{name}"));
        let e = error(&["codegen", "--model", &p, "--out", s(&out)]);
        assert!(
            e.contains(&format!("model name `{name}`")) && e.contains(why),
            "{e}"
        );
        assert!(!out.exists());
    }
}

#[test]
fn simulate_never_writes_over_its_scenario_nor_through_a_link() {
    let d = dir("simulate");
    let scenario = root().join("scenarios/pendulum-yaw.toml");
    let text = std::fs::read_to_string(&scenario).unwrap();
    let input = d.join("trajectory.csv");
    std::fs::write(&input, &text).unwrap();
    let e = error(&["simulate", s(&input), "--out", s(&d)]);
    assert!(
        e.contains("the scenario file is the output `trajectory.csv`"),
        "{e}"
    );
    assert_eq!(std::fs::read_to_string(&input).unwrap(), text);

    let out = d.join("out");
    std::fs::create_dir_all(&out).unwrap();
    let victim = d.join("victim.txt");
    std::fs::write(&victim, "keep me\n").unwrap();
    std::os::unix::fs::symlink(&victim, out.join("trajectory.csv")).unwrap();
    let (code, _, err) = run(&["simulate", s(&scenario), "--out", s(&out)]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(std::fs::read_to_string(&victim).unwrap(), "keep me\n");
    let csv = out.join("trajectory.csv");
    assert!(!std::fs::symlink_metadata(&csv)
        .unwrap()
        .file_type()
        .is_symlink());
    assert!(std::fs::read_to_string(&csv).unwrap().starts_with("t,px,"));
    // an ordinary file's mode, not a temporary file's 0600
    use std::os::unix::fs::PermissionsExt;
    assert_ne!(
        std::fs::metadata(&csv).unwrap().permissions().mode() & 0o044,
        0
    );
    let e = error(&["simulate", s(&scenario), "--out", s(&victim)]);
    assert!(e.contains("is a file, not a folder"), "{e}");
}

#[test]
fn values_once_accepted_silently_are_refused() {
    let d = dir("silent");
    for (from, to, what) in [
        (
            "tail_base = [0.0, -0.25, 0.0]",
            "tail_base = [0.0, -0.25, 0.0, 1.0]",
            "quadruped.tail_base: invalid length 4, expected 3 numbers",
        ),
        (
            "initial_position = [0.0, 0.0, 0.4]",
            "initial_position = [0.0, 0.0, 0.4, 1.0]",
            "quadruped.initial_position: invalid length 4",
        ),
    ] {
        let p = edited("models/pendulum.toml", from, to, &d, "m.toml");
        assert!(error(&["statics", "--model", &p]).contains(what));
    }
    let o = d.join("o");
    for (from, to, what) in [
        (
            "tail_initial_deg = [0.0, 0.0]",
            "tail_initial_deg = [1e300, 0]",
            "tail_initial_deg[0] = 1e300: outside the plausible range -720 to 720 °",
        ),
        (
            "rtol = 1e-6",
            "rtol = 1e300",
            "rtol = 1e300: outside the plausible range 1e-14 to 0.1",
        ),
        ("atol = 1e-8", "atol = 0", "atol = 0: must be positive"),
    ] {
        let p = edited("scenarios/pendulum-yaw.toml", from, to, &d, "s.toml");
        assert!(error(&["simulate", &p, "--out", s(&o)]).contains(what));
    }
    let e = error(&["experiment", "e3", "--angle", "40", "--out", s(&o)]);
    assert!(e.contains("--angle 40: e3 has no angles"), "{e}");
    let e = error(&["experiment", "e1", "--modes", "exact,exact", "--out", s(&o)]);
    assert!(e.contains("--modes lists `exact` twice"), "{e}");
    let e = error(&["reproduce", "--modes", "paper,exact,paper", "--out", s(&o)]);
    assert!(e.contains("`paper` twice"), "{e}");
}

#[test]
fn errors_name_the_field_inside_tagged_tables() {
    let d = dir("fields");
    for (file, from, to, what) in [
        (
            "models/pendulum.toml",
            "length = 0.48",
            "length = \"x\"",
            "tail.length: invalid type: string \"x\", expected f64",
        ),
        (
            "models/r3.toml",
            "mass = 0.0759",
            "mass = \"x\"",
            "tail.link.mass: invalid type: string \"x\"",
        ),
        (
            "models/usrt.toml",
            "hole_radius = 0.0325",
            "hole_radius = [1]",
            "tail.cables.hole_radius: invalid type: sequence",
        ),
        (
            "models/usrt.toml",
            "kind = \"usrt\"",
            "kind = 3",
            "tail.kind: must be a string, one of pendulum, r3, usrt; got integer",
        ),
        (
            "models/usrt.toml",
            "angles_deg = [30.0, 150.0, 270.0, 30.0, 150.0, 270.0]",
            "angles_deg = [30.0, 150.0, 270.0, 30.0, 150.0]",
            "tail.cables.angles_deg and tail.cables.end_link = lists of 5 and 6",
        ),
    ] {
        let p = edited(file, from, to, &d, "m.toml");
        let e = error(&["statics", "--model", &p]);
        assert!(e.contains(&format!("m.toml: {what}")), "{e}");
    }
    let o = d.join("o");
    for (from, to, what) in [
        ("over = 0.3 ", "over = \"x\" ", "inputs.track.over: invalid type: string \"x\", expected f64"),
        ("to_deg = [0.0, 40.0]", "to_deg = 40.0", "inputs.track.to_deg: invalid type: floating point `40.0`, expected a sequence"),
        ("legs = \"static\"", "legs = 1.0", "inputs.legs: invalid type: floating point `1.0`, expected \"static\" or a list of numbers"),
    ] {
        let p = edited("scenarios/pendulum-track.toml", from, to, &d, "s.toml");
        let e = error(&["simulate", &p, "--out", s(&o)]);
        assert!(e.contains(&format!("s.toml: {what}")), "{e}");
    }
}

#[test]
fn huge_values_are_echoed_in_exponent_form() {
    let d = dir("echo");
    let p = edited(
        "models/pendulum.toml",
        "thigh_mass = 1.2 ",
        "thigh_mass = 1.5e300 ",
        &d,
        "m.toml",
    );
    let e = error(&["statics", "--model", &p]);
    assert!(e.contains("= 1.5e300:") && e.len() < 200, "{e}");
    let p = edited(
        "models/pendulum.toml",
        "thigh_mass = 1.2 ",
        "thigh_mass = -3e-200 ",
        &d,
        "m.toml",
    );
    assert!(error(&["statics", "--model", &p]).contains("= -3e-200: must be positive"));
}

#[test]
fn a_closed_pipe_ends_quietly_and_a_full_disk_says_so() {
    let bin = env!("CARGO_BIN_EXE_quadtail");
    // the reader goes away before the first line is written
    let mut child = Command::new(bin)
        .args(["dynamics", "--tail", "usrt"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        out.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .unwrap();
    let out = Command::new(bin)
        .arg("statics")
        .stdout(full)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.starts_with("error: cannot write to stdout: No space left on device"),
        "{err}"
    );
    assert_eq!(err.lines().count(), 1, "{err}");
}

#[test]
fn usage_errors_exit_2_and_help_exits_0() {
    let (code, _, err) = run(&["dynamics", "--tail"]);
    assert_eq!(code, 2, "{err}");
    let (code, _, err) = run(&["frobnicate"]);
    assert_eq!(code, 2, "{err}");
    let (code, out, _) = run(&["--help"]);
    assert_eq!(code, 0);
    assert!(out.contains("Usage: quadtail"), "{out}");
}

#[test]
fn a_degenerate_pose_is_an_error_not_a_hang() {
    // the torso on the ground: every leg folded flat, hip on foot (the SVD
    // of statics once looped forever on the NaN this gave)
    let d = dir("folded");
    let p = edited(
        "models/usrt.toml",
        "initial_position = [0.0, 0.0, 0.4]",
        "initial_position = [0.0, 0.0, 1.683775693166035e-17]",
        &d,
        "m.toml",
    );
    let e = error(&["statics", "--model", &p, "--engine", "reference"]);
    assert!(
        e.contains("quadruped.initial_position") && e.contains("leg 1"),
        "{e}"
    );
}

#[test]
fn min_norm_refuses_what_is_not_finite() {
    use nalgebra::{DMatrix, DVector};
    let mut a = DMatrix::<f64>::identity(3, 4);
    a[(1, 2)] = f64::NAN;
    let e = quadtail::statics::min_norm(&a, &DVector::zeros(3)).unwrap_err();
    assert!(e.to_string().contains("not finite (entry"), "{e}");
}

/// A space file in `d` over the shipped PT: `params`, then E2 at 40° for 0.05 s.
fn space(d: &Path, name: &str, params: &str) -> String {
    let p = d.join(name);
    let model = root().join("models/pendulum.toml");
    std::fs::write(
        &p,
        format!(
            "model = \"{}\"\n{params}\n[experiment]\nkind = \"e2\"\nangle_deg = 40.0\nduration = 0.05\n",
            model.display()
        ),
    )
    .unwrap();
    p.to_str().unwrap().to_owned()
}

#[test]
fn sweep_arguments_and_space_files() {
    let d = dir("sweep");
    let good = space(
        &d,
        "good.toml",
        "[[parameter]]\npath = \"tail.mass\"\nvalues = [0.5, 1.0, 2.0]\n",
    );
    let out = d.join("out");
    let out = out.to_str().unwrap();
    // usage errors: a shard out of 1..=N, no --out, --jobs 0, a merge of nothing
    for args in [
        vec!["sweep", &good, "--out", out, "--shard", "0/2"],
        vec!["sweep", &good, "--out", out, "--shard", "3/2"],
        vec!["sweep", &good, "--out", out, "--shard", "1"],
        vec!["sweep", &good, "--out", out, "--jobs", "0"],
        vec!["sweep", &good],
        vec!["sweep-merge", "--out", out],
    ] {
        let (code, _, err) = run(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
    }
    assert!(!d.join("out").exists(), "a usage error wrote output");

    // bad files: exit 1, one line naming the file, the field and the value
    let e = error(&["sweep", "/nonexistent/space.toml", "--out", out]);
    assert!(e.contains("/nonexistent/space.toml"), "{e}");
    let unknown = space(
        &d,
        "unknown.toml",
        "[[parameter]]\npath = \"tail.mass\"\nvalues = [1.0]\nstep = 1\n",
    );
    let e = error(&["sweep", &unknown, "--out", out]);
    assert!(e.contains("unknown.toml: parameter[0].step"), "{e}");
    let wrong = space(
        &d,
        "wrong.toml",
        "[[parameter]]\npath = \"tail.mass\"\nrange = [2.0, 1.0]\ncount = 2\n",
    );
    let e = error(&["sweep", &wrong, "--out", out]);
    assert!(e.contains("wrong.toml: parameter[0].range = [2, 1]"), "{e}");

    // a run, its resume, two shards and their merge
    let (code, o, err) = run(&["sweep", &good, "--out", out, "--jobs", "1"]);
    assert_eq!(code, 0, "{o}{err}");
    assert!(o.contains("3 computed, 0 already done"), "{o}");
    let (code, o, _) = run(&["sweep", &good, "--out", out]);
    assert_eq!(code, 0);
    assert!(o.contains("0 computed, 3 already done"), "{o}");
    let (s1, s2, m) = (d.join("s1"), d.join("s2"), d.join("m"));
    let (s1, s2, m) = (
        s1.to_str().unwrap(),
        s2.to_str().unwrap(),
        m.to_str().unwrap(),
    );
    for (k, dir) in [("1/2", s1), ("2/2", s2)] {
        assert_eq!(run(&["sweep", &good, "--out", dir, "--shard", k]).0, 0);
    }
    let (code, o, err) = run(&["sweep-merge", s1, s2, "--out", m]);
    assert_eq!(code, 0, "{o}{err}");
    let results = |dir: &str| std::fs::read_to_string(Path::new(dir).join("results.csv")).unwrap();
    assert_eq!(results(m), results(out));

    // another sweep into the same folder, or into a folder of the user's files: refused
    let other = space(
        &d,
        "other.toml",
        "[[parameter]]\npath = \"tail.length\"\nvalues = [0.4]\n",
    );
    let e = error(&["sweep", &other, "--out", out]);
    assert!(e.contains("holds another sweep"), "{e}");
    let e = error(&["sweep", &good, "--out", d.to_str().unwrap()]);
    assert!(e.contains("neither empty nor a sweep folder"), "{e}");
}

#[test]
fn optimize_arguments_and_space_files() {
    let d = dir("optimize");
    let out = d.join("out");
    let out = out.to_str().unwrap();
    let good = space(
        &d,
        "good.toml",
        "[[parameter]]\npath = \"tail.length\"\nrange = [0.3, 0.6]\ncount = 4\n",
    );
    // usage errors: no space, --max-iters 0, an unknown objective
    for args in [
        vec!["optimize"],
        vec!["optimize", &good, "--max-iters", "0"],
        vec!["optimize", &good, "--objective", "speed"],
        vec!["optimize", &good, "--start", "x"],
    ] {
        let (code, _, err) = run(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
    }
    // spaces it cannot optimise, each named with what is wrong
    let fixed = space(
        &d,
        "fixed.toml",
        "[[parameter]]\npath = \"tail.length\"\nvalues = [0.4]\n",
    );
    let e = error(&["optimize", &fixed, "--out", out]);
    assert!(
        e.contains("fixed.toml: no continuous parameter to vary"),
        "{e}"
    );
    let r3 = root().join("models/r3.toml");
    let ints = d.join("ints.toml");
    std::fs::write(
        &ints,
        format!(
            "model = \"{}\"\n[[parameter]]\npath = \"tail.links_per_segment\"\nvalues = [4, 6]\n\
             [[parameter]]\npath = \"tail.link.mass\"\nrange = [0.02, 0.08]\ncount = 2\n\
             [experiment]\nkind = \"e2\"\nangle_deg = 40.0\n",
            r3.display()
        ),
    )
    .unwrap();
    let e = error(&["optimize", s(&ints)]);
    assert!(
        e.contains("parameter[0] tail.links_per_segment is an integer (a count)"),
        "{e}"
    );
    let scenario = d.join("scenario.toml");
    std::fs::write(
        &scenario,
        format!(
            "model = \"{}\"\n[[parameter]]\npath = \"tail.mass\"\nrange = [0.5, 2.0]\ncount = 2\n\
             [experiment]\nscenario = \"{}\"\n",
            root().join("models/pendulum.toml").display(),
            root().join("scenarios/pendulum-yaw.toml").display()
        ),
    )
    .unwrap();
    let e = error(&["optimize", s(&scenario)]);
    assert!(
        e.contains("runs the scenario file") && e.contains("optimize runs E1–E4"),
        "{e}"
    );
    let e = error(&["optimize", &good, "--experiment", "e1_40"]);
    assert!(
        e.contains("--experiment e1_40: no such experiment") && e.contains("(it has e2_40)"),
        "{e}"
    );
    let e = error(&["optimize", &good, "--start", "0.7"]);
    assert!(
        e.contains("--start: tail.length = 0.7 is outside its range [0.3, 0.6]"),
        "{e}"
    );
    // a folder of the user's files is refused before any work
    std::fs::write(d.join("mine.txt"), "keep").unwrap();
    let e = error(&["optimize", &good, "--out", s(&d)]);
    assert!(e.contains("neither empty nor an optimize folder"), "{e}");
    assert_eq!(std::fs::read_to_string(d.join("mine.txt")).unwrap(), "keep");
    assert!(!Path::new(out).exists(), "a refused run wrote output");

    // a run: each iteration, the optimum, the result file and the optimum's model file
    let (code, o, err) = run(&["optimize", &good, "--out", out, "--max-iters", "3"]);
    assert_eq!(code, 0, "{o}{err}");
    assert!(
        o.contains("iter   0  J = ") && o.contains("optimum: tail.length = "),
        "{o}"
    );
    let result: toml::Table =
        toml::from_str(&std::fs::read_to_string(Path::new(out).join("result.toml")).unwrap())
            .unwrap();
    assert_eq!(result["parameters"][0].as_str(), Some("tail.length"));
    let j = result["j"].as_float().unwrap();
    assert!(
        j.is_finite() && j >= result["j_start"].as_float().unwrap(),
        "{result}"
    );
    let optimum = Path::new(out).join("optimum.toml");
    let (code, o, err) = run(&["statics", "--model", s(&optimum)]);
    assert_eq!(code, 0, "the optimum's model file: {o}{err}");
    // written by optimize: a second run may write there again; a start on
    // a bound, where the transformed gradient is 0, is moved inside and says so
    let (code, o, err) = run(&[
        "optimize",
        &good,
        "--out",
        out,
        "--max-iters",
        "1",
        "--start",
        "0.3",
    ]);
    assert_eq!(code, 0, "{o}{err}");
    assert!(
        o.contains("note: --start tail.length = 0.3 is within 0.1 % of its range from a bound")
            && o.contains("starting at 0.3003"),
        "{o}"
    );
}

#[test]
fn pareto_of_a_tiny_sweep() {
    let d = dir("pareto");
    // a sampled length × mass, with the shipped length and mass as an extra grid point
    let sampled = space(
        &d,
        "sampled.toml",
        "[[parameter]]\npath = \"tail.length\"\nrange = [0.3, 0.6]\n\
         [[parameter]]\npath = \"tail.mass\"\nrange = [0.5, 1.5]\n\
         [sample]\nmethod = \"sobol\"\ncount = 4\nseed = 2\n",
    );
    let sweep_dir = d.join("sweep");
    let s = sweep_dir.to_str().unwrap();
    let (code, o, err) = run(&["sweep", &sampled, "--out", s, "--jobs", "2"]);
    assert_eq!(code, 0, "{o}{err}");
    assert!(o.contains("4 of 4 points"), "{o}");
    // one infeasible design among them, by hand: pareto counts and skips it
    let rows = sweep_dir.join("results.csv");
    let text = std::fs::read_to_string(&rows).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let mut bad: Vec<String> = lines[1].split(',').map(String::from).collect();
    bad[0] = "ffffffffffffffff".into();
    bad[1] = "infeasible".into();
    let n = bad.len();
    bad[n - 2] = "0000000000000000".into(); // model_sha256: another design
    lines.push(bad.join(","));
    std::fs::write(&rows, lines.join("\n") + "\n").unwrap();

    let (code, o, err) = run(&["pareto", s]);
    assert_eq!(code, 0, "{o}{err}");
    assert!(o.contains("PT: 4 ok designs (1 skipped)"), "{o}");
    let out = sweep_dir.join("pareto");
    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(
        summary.contains("| 4 | 1 (1 infeasible, 0 failed) |"),
        "{summary}"
    );
    assert!(summary.contains("## The shipped tails"), "{summary}");
    // the shipped PT (0.48 m, 1 kg) is not a draw: evaluated and ranked
    assert!(
        summary.contains("models/pendulum.toml (evaluated"),
        "{summary}"
    );
    // and stands on each front: on it, or dominated with a rank
    let shipped = summary
        .lines()
        .find(|l| l.starts_with("| PT | models/pendulum.toml"))
        .unwrap();
    assert_eq!(
        shipped.matches(" of the 4 designs (rank ").count(),
        2,
        "{shipped}"
    );
    let png = std::fs::read(out.join("pareto.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    assert!(std::fs::read_to_string(out.join("pareto.svg"))
        .unwrap()
        .contains("<svg"));
    // again into its own folder: allowed; into a folder of the user's files: refused, untouched
    assert_eq!(run(&["pareto", s]).0, 0);
    let mine = d.join("mine");
    std::fs::create_dir_all(&mine).unwrap();
    std::fs::write(mine.join("summary.md"), "my notes").unwrap();
    let e = error(&["pareto", s, "--out", mine.to_str().unwrap()]);
    assert!(e.contains("neither empty nor a pareto folder"), "{e}");
    assert_eq!(
        std::fs::read_to_string(mine.join("summary.md")).unwrap(),
        "my notes"
    );
    // not a sweep folder, no results.csv, no folder at all: usage or one-line errors
    let e = error(&[
        "pareto",
        mine.to_str().unwrap(),
        "--out",
        d.join("p2").to_str().unwrap(),
    ]);
    assert!(e.contains("not a sweep folder"), "{e}");
    assert!(!d.join("p2").exists(), "an error left an output folder");
    std::fs::remove_file(&rows).unwrap();
    let e = error(&["pareto", s, "--out", d.join("p3").to_str().unwrap()]);
    assert!(e.contains("results.csv: cannot read"), "{e}");
    assert_eq!(run(&["pareto"]).0, 2);
}
