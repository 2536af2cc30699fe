//! Design sweeps: shard union, resume, infeasible rows, bad space files.

use quadtail_study::sweep::{self, hash16, Shard, Space};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

fn models() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models")
}

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("quadtail-sweep-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A space file in `d` over the shipped PT, with `params` as its [[parameter]] tables.
fn space_file(d: &Path, name: &str, params: &str, experiment: &str) -> PathBuf {
    let p = d.join(name);
    let text = format!(
        "model = \"{}\"\n{params}\n[experiment]\n{experiment}\n",
        models().join("pendulum.toml").display()
    );
    std::fs::write(&p, text).unwrap();
    p
}

const E2_SHORT: &str = "kind = \"e2\"\nangle_deg = 40.0\nduration = 0.05";

/// 2 lengths × 3 masses, E2 over 0.05 s.
fn small(d: &Path) -> Space {
    let params = "[[parameter]]\npath = \"tail.length\"\nvalues = [0.4, 0.48]\n\
                  [[parameter]]\npath = \"tail.mass\"\nrange = [0.5, 1.5]\ncount = 3\n";
    Space::read(&space_file(d, "space.toml", params, E2_SHORT)).unwrap()
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap()
}

fn data_rows(results: &str) -> Vec<String> {
    results.lines().skip(1).map(String::from).collect()
}

#[test]
fn ids_depend_on_the_parameters_alone() {
    // SHA-256 of "tail.length=0.48\n" (sha256sum), first 16 hex digits
    assert_eq!(hash16("tail.length=0.48\n"), "6ea76951503d257e");
    let d = dir("ids");
    let a = small(&d);
    let params = "[[parameter]]\npath = \"tail.length\"\nvalues = [0.48, 0.4, 0.3]\n\
                  [[parameter]]\npath = \"tail.mass\"\nvalues = [1.5, 1.0, 0.5]\n";
    let b = Space::read(&space_file(&d, "b.toml", params, E2_SHORT)).unwrap();
    let ids = |s: &Space| {
        let mut v: Vec<(Vec<String>, String)> = s
            .points()
            .into_iter()
            .map(|p| (p.values.iter().map(|x| x.to_string()).collect(), p.id))
            .collect();
        v.sort();
        v
    };
    let (ia, ib) = (ids(&a), ids(&b));
    assert_eq!(ia.len(), 6);
    // the canonical order: the first parameter varies slowest
    let order: Vec<Vec<f64>> = a.points().into_iter().map(|p| p.values).collect();
    assert_eq!(
        order[..4],
        [
            vec![0.4, 0.5],
            vec![0.4, 1.0],
            vec![0.4, 1.5],
            vec![0.48, 0.5]
        ]
    );
    assert!(ia.iter().all(|x| ib.contains(x)), "{ia:?} vs {ib:?}");
    let mut uniq: Vec<_> = ia.iter().map(|x| &x.1).collect();
    uniq.dedup();
    assert_eq!(uniq.len(), 6);
}

#[test]
fn shards_together_are_the_unsharded_sweep_and_resume_computes_nothing() {
    let d = dir("shards");
    let space = small(&d);
    let count = AtomicUsize::new(0);
    let tick = |_: &sweep::Point| {
        count.fetch_add(1, Ordering::Relaxed);
    };
    let all = d.join("all");
    let s = sweep::sweep(&space, &all, Shard::default(), Some(2), &tick).unwrap();
    assert_eq!(
        (s.points, s.in_shard, s.computed, s.skipped, s.rows),
        (6, 6, 6, 0, 6)
    );
    assert_eq!(s.ok, 6, "{}", read(&all.join("results.csv")));
    let whole = read(&all.join("results.csv"));

    let (s1, s2) = (d.join("s1"), d.join("s2"));
    let a = sweep::sweep(&space, &s1, "1/2".parse().unwrap(), Some(1), &tick).unwrap();
    let b = sweep::sweep(&space, &s2, "2/2".parse().unwrap(), Some(1), &tick).unwrap();
    assert_eq!((a.in_shard, b.in_shard), (3, 3));
    let mut union = data_rows(&read(&s1.join("results.csv")));
    union.extend(data_rows(&read(&s2.join("results.csv"))));
    union.sort();
    assert_eq!(union, data_rows(&whole));

    let merged = d.join("merged");
    let m = sweep::merge(&[s1.clone(), s2.clone()], &merged).unwrap();
    assert_eq!((m.rows, m.points), (6, 6));
    assert_eq!(read(&merged.join("results.csv")), whole);
    // two different rows for one design are not merged
    let row = std::fs::read_dir(s1.join("rows"))
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    let edited = read(&row).replace(",ok,", ",ok,x");
    std::fs::write(&row, edited).unwrap();
    let e = sweep::merge(&[s1.clone(), s2.clone()], &merged).unwrap_err();
    assert!(
        e.contains("differs from") && e.contains("for the same design"),
        "{e}"
    );
    // nor the folders of another sweep
    let other = d.join("other");
    let params = "[[parameter]]\npath = \"tail.length\"\nvalues = [0.48]\n";
    let o = Space::read(&space_file(&d, "o.toml", params, E2_SHORT)).unwrap();
    sweep::sweep(&o, &other, Shard::default(), Some(1), &tick).unwrap();
    let e = sweep::merge(&[s2.clone(), other.clone()], &d.join("m2")).unwrap_err();
    assert!(e.contains("holds another sweep"), "{e}");

    // resume: nothing new, rows unchanged; one row removed is the only one recomputed
    let before = count.load(Ordering::Relaxed);
    let r = sweep::sweep(&space, &all, Shard::default(), None, &tick).unwrap();
    assert_eq!((r.computed, r.skipped), (0, 6));
    assert_eq!(count.load(Ordering::Relaxed), before);
    assert_eq!(read(&all.join("results.csv")), whole);
    let one = std::fs::read_dir(all.join("rows"))
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    std::fs::remove_file(&one).unwrap();
    let r = sweep::sweep(&space, &all, Shard::default(), None, &tick).unwrap();
    assert_eq!((r.computed, r.skipped), (1, 5));
    assert_eq!(read(&all.join("results.csv")), whole);
}

#[test]
fn an_out_of_limits_design_is_an_infeasible_row() {
    let d = dir("infeasible");
    let params = "[[parameter]]\npath = \"tail.length\"\nvalues = [-0.1, 0.48, 0.58]\n";
    let space = Space::read(&space_file(&d, "space.toml", params, E2_SHORT)).unwrap();
    let s = sweep::sweep(&space, &d.join("out"), Shard::default(), Some(1), &|_| {}).unwrap();
    assert_eq!((s.rows, s.ok, s.infeasible), (3, 2, 1));
    let text = read(&d.join("out/results.csv"));
    let row = text.lines().find(|l| l.contains(",infeasible,")).unwrap();
    assert!(
        row.contains("tail.length = -0.1") && row.contains(",-0.1,"),
        "{row}"
    );
    let ok = text.lines().find(|l| l.contains(",ok,")).unwrap();
    // the shipped design keeps the folded generated code, another length
    // runs on the parametric code
    assert!(ok.contains(",generated,"), "{ok}");
    let other = text.lines().find(|l| l.contains(",0.58,")).unwrap();
    assert!(
        other.contains(",ok,") && other.contains(",generated-parametric,"),
        "{other}"
    );
}

/// A design whose coordinates or inputs differ from those its scenario is
/// written for is an infeasible row that says so. (A sweep's model files
/// carry controller gains sized per input, so such a design is refused by
/// its file's checks first; the row's own check stands behind them.)
#[test]
fn a_design_the_scenario_does_not_fit_is_an_infeasible_row() {
    let sc = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/r3-roll.toml");
    let scenario = quadtail::scenario::Scenario::read(&sc).unwrap();
    let r3 = read(&models().join("r3.toml"));
    let three = r3[..r3.find("[control]").unwrap()].replace("segments = 2", "segments = 3");
    assert!(three.contains("segments = 3"));
    let label = Path::new("three segments");
    let row = sweep::evaluate_scenario(&three, label, &scenario);
    assert_eq!(row.status, "infeasible", "{}", row.reason);
    assert!(
        row.reason
            .contains("the design has 4 tail coordinates and 16 inputs")
            && row.reason.contains("written for 3 and 15"),
        "{}",
        row.reason
    );
    let two = sweep::evaluate_scenario(&r3[..r3.find("[control]").unwrap()], label, &scenario);
    // the controller is not traced: the folded code still serves
    assert_eq!(
        (two.status, two.engine.as_str()),
        ("ok", "generated"),
        "{}",
        two.reason
    );
}

#[test]
fn a_folder_of_another_sweep_or_with_other_files_is_refused() {
    let d = dir("claim");
    let space = small(&d);
    let out = d.join("out");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    let e = sweep::sweep(&space, &out, Shard::default(), Some(1), &|_| {}).unwrap_err();
    assert!(e.contains("neither empty nor a sweep folder"), "{e}");
    assert_eq!(read(&out.join("notes.txt")), "mine");

    let params = "[[parameter]]\npath = \"tail.length\"\nvalues = [0.48]\n";
    let other = Space::read(&space_file(&d, "o.toml", params, E2_SHORT)).unwrap();
    let out2 = d.join("out2");
    sweep::sweep(&other, &out2, Shard::default(), Some(1), &|_| {}).unwrap();
    let e = sweep::sweep(&space, &out2, Shard::default(), Some(1), &|_| {}).unwrap_err();
    assert!(e.contains("holds another sweep"), "{e}");
    let e = sweep::merge(&[out2.clone(), d.join("out")], &d.join("m")).unwrap_err();
    assert!(e.contains("not a sweep folder"), "{e}");
}

#[test]
fn shard_arguments() {
    assert_eq!("2/3".parse::<Shard>(), Ok(Shard { k: 2, n: 3 }));
    for bad in ["0/2", "3/2", "1", "a/2", "1/0", "-1/2"] {
        assert!(bad.parse::<Shard>().is_err(), "{bad}");
    }
}

/// The error of a space file with `params` and `experiment`.
fn bad(name: &str, params: &str, experiment: &str) -> String {
    let d = dir(&format!("bad-{name}"));
    let p = space_file(&d, &format!("{name}.toml"), params, experiment);
    let e = Space::read(&p).unwrap_err();
    assert!(
        e.contains(&format!("{name}.toml")),
        "does not name the file: {e}"
    );
    e
}

#[test]
fn bad_space_files_name_the_file_the_field_and_the_value() {
    let length = "[[parameter]]\npath = \"tail.length\"\n";
    let cases: &[(&str, String, &str, &[&str])] = &[
        ("unknown", format!("{length}values = [0.4]\nstep = 2\n"), E2_SHORT, &["parameter[0]", "step"]),
        ("type", format!("{length}values = \"0.4\"\n"), E2_SHORT, &["parameter[0].values", "string"]),
        ("nopath", "[[parameter]]\npath = \"tail.lenght\"\nvalues = [1.0]\n".into(), E2_SHORT, &["parameter[0].path", "tail.lenght", "no such field"]),
        ("string", "[[parameter]]\npath = \"tail.kind\"\nvalues = [1.0]\n".into(), E2_SHORT, &["parameter[0].path", "tail.kind", "string"]),
        ("range", format!("{length}range = [0.5, 0.4]\ncount = 3\n"), E2_SHORT, &["parameter[0].range", "[0.5, 0.4]"]),
        ("range3", format!("{length}range = [0.1, 0.4, 0.5]\ncount = 3\n"), E2_SHORT, &["parameter[0].range", "[0.1, 0.4, 0.5]"]),
        ("count", format!("{length}range = [0.1, 0.4]\ncount = 0\n"), E2_SHORT, &["parameter[0].count = 0"]),
        ("nocount", format!("{length}range = [0.1, 0.4]\n"), E2_SHORT, &["parameter[0].path", "count"]),
        ("both", format!("{length}values = [0.4]\nrange = [0.1, 0.4]\ncount = 2\n"), E2_SHORT, &["parameter[0]", "either"]),
        ("twice", format!("{length}values = [0.4, 0.4]\n"), E2_SHORT, &["parameter[0].values = 0.4", "twice"]),
        ("empty", String::new(), E2_SHORT, &["parameter = []", "at least one"]),
        ("emptyvalues", format!("{length}values = []\n"), E2_SHORT, &["parameter[0].values = []"]),
        ("many", format!("{length}range = [0.1, 0.4]\ncount = 1000\n[[parameter]]\npath = \"tail.mass\"\nrange = [0.1, 1.0]\ncount = 1000\n"), E2_SHORT, &["1000 × 1000 points", "100000"]),
        ("kind", format!("{length}values = [0.4]\n"), "kind = \"e4\"\nangle_deg = 20.0", &["experiment.kind = \"e4\"", "pendulum"]),
        ("kind5", format!("{length}values = [0.4]\n"), "kind = \"e5\"\nangle_deg = 20.0", &["experiment.kind = \"e5\""]),
        ("noangle", format!("{length}values = [0.4]\n"), "kind = \"e2\"", &["experiment.angle_deg", "missing"]),
        ("duration", format!("{length}values = [0.4]\n"), "kind = \"e2\"\nangle_deg = 40.0\nduration = -1.0", &["experiment.duration = -1"]),
        ("mode", format!("{length}values = [0.4]\n"), "kind = \"e2\"\nangle_deg = 40.0\nmode = \"fast\"", &["experiment.mode", "fast"]),
    ];
    for (name, params, experiment, wants) in cases {
        let e = bad(name, params, experiment);
        for w in *wants {
            assert!(e.contains(w), "{name}: `{w}` not in: {e}");
        }
    }
    // a missing model file is named with the field
    let d = dir("bad-model");
    let p = d.join("space.toml");
    std::fs::write(&p, format!("model = \"nowhere.toml\"\n[[parameter]]\npath = \"tail.length\"\nvalues = [0.4]\n[experiment]\n{E2_SHORT}\n")).unwrap();
    let e = Space::read(&p).unwrap_err();
    assert!(
        e.contains("space.toml")
            && e.contains("model = \"nowhere.toml\"")
            && e.contains("nowhere.toml: cannot read"),
        "{e}"
    );
}

#[test]
fn the_shipped_example_space_is_small() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../sweeps/pt_length_mass.toml");
    let s = Space::read(&p).unwrap();
    assert!(s.len() <= 50 && s.len() >= 20, "{}", s.len());
    // the paper's PT (0.48 m, 1 kg) is one of its designs
    assert!(s.points().iter().any(|p| p.values == [0.48, 1.0]));
}

#[test]
fn a_run_that_stops_and_an_unreachable_pose_are_rows_with_their_reasons() {
    // R3 in E3 with the printed base kinematics stops at t = 0.293 s (leg 1
    // straight, README); a torso 0.6 m up is beyond the legs' 0.5 m reach.
    let d = dir("failed");
    let p = d.join("r3.toml");
    std::fs::write(
        &p,
        format!(
            "model = \"{}\"\n[[parameter]]\npath = \"quadruped.initial_position.2\"\nvalues = [0.4, 0.6]\n\
             [[parameter]]\npath = \"tail.links_per_segment\"\nvalues = [6]\n\
             [experiment]\nkind = \"e3\"\nmode = \"paper\"\n",
            models().join("r3.toml").display()
        ),
    )
    .unwrap();
    let space = Space::read(&p).unwrap();
    let s = sweep::sweep(&space, &d.join("out"), Shard::default(), None, &|_| {}).unwrap();
    assert_eq!((s.rows, s.failed, s.infeasible), (2, 1, 1));
    let text = read(&d.join("out/results.csv"));
    let failed = text.lines().find(|l| l.contains(",failed,")).unwrap();
    assert!(
        failed.contains("the run stopped") && failed.contains("0.29"),
        "{failed}"
    );
    let infeasible = text.lines().find(|l| l.contains(",infeasible,")).unwrap();
    assert!(
        infeasible.contains("quadruped.initial_position = [0, 0, 0.6]"),
        "{infeasible}"
    );
    // an integer field takes integers only
    std::fs::write(&p, read(&p).replace("values = [6]", "values = [6.5]")).unwrap();
    let e = Space::read(&p).unwrap_err();
    assert!(
        e.contains("parameter[1].values = 6.5") && e.contains("integer"),
        "{e}"
    );
}

#[test]
fn e1_on_the_r3_and_e4_on_the_usrt_run() {
    let d = dir("kinds");
    for (model, experiment) in [
        (
            "r3.toml",
            "kind = \"e1\"\nangle_deg = 40.0\nduration = 0.05",
        ),
        (
            "usrt.toml",
            "kind = \"e4\"\nangle_deg = 20.0\nduration = 0.05",
        ),
    ] {
        let p = d.join(format!("space-{model}"));
        std::fs::write(
            &p,
            format!(
                "model = \"{}\"\n[[parameter]]\npath = \"gravity\"\nvalues = [9.8]\n[experiment]\n{experiment}\n",
                models().join(model).display()
            ),
        )
        .unwrap();
        let space = Space::read(&p).unwrap();
        let out = d.join(format!("out-{model}"));
        let s = sweep::sweep(&space, &out, Shard::default(), None, &|_| {}).unwrap();
        assert_eq!(s.ok, 1, "{model}: {}", read(&out.join("results.csv")));
    }
}

#[test]
fn the_inputs_start_static_and_the_pt_power_is_torque_times_rate() {
    use quadtail::generated::EngineKind;
    use quadtail_study::experiments::{run, Experiment, RunSpec, Variant};
    let model = quadtail_model::Model::builtin(quadtail_model::TailKind::Pendulum);
    let e = EngineKind::Generated
        .build(model, quadtail_model::BaseMode::Exact)
        .unwrap();
    let spec = RunSpec {
        experiment: Experiment::E2,
        variant: Variant::Pt,
        mode: quadtail_model::BaseMode::Exact,
        angle_deg: 40.0,
        duration: 0.3,
        fixed_torso: false,
        integrator: quadtail::ode::Integrator::Dopri5,
        cable: quadtail::control::CableLaw::Loose,
    };
    let r = run(&spec, e.as_ref()).unwrap();
    let q0 = &r.q[0];
    let u0 = quadtail::statics::static_inputs(e.as_ref(), q0).unwrap();
    assert_eq!(r.inputs.len(), r.t.len());
    // at rest on the plan's start: the static inputs (the tail's up to the
    // D term on the plan's numerical rate)
    for (i, (a, b)) in r.inputs[0].iter().zip(u0.iter()).enumerate() {
        let tol = if i < 12 { 1e-9 } else { 1e-2 };
        assert!((a - b).abs() < tol, "input {i}: {a} vs {b}");
    }
    // the PT's torques act on its own two joint angles alone
    let by_hand = (r.inputs.iter().zip(&r.qd))
        .map(|(u, qd)| (u[12] * qd[6] + u[13] * qd[7]).abs())
        .fold(0.0, f64::max);
    let p = sweep::peak_tail_power(&r, e.as_ref());
    assert!(
        p > 0.0 && (p - by_hand).abs() < 1e-9 * p,
        "{p} vs {by_hand}"
    );
    let peak = sweep::peak_tail_input(&r);
    assert!(peak >= u0[12].abs().max(u0[13].abs()) && peak.is_finite());
}

/// A PT space sampling `tail.length` in [0.3, 0.6] and `tail.mass` in [0.5, 1.5].
fn sampled(d: &Path, name: &str, method: &str, count: usize, seed: u64) -> Space {
    let params = format!(
        "[[parameter]]\npath = \"tail.length\"\nrange = [0.3, 0.6]\n\
         [[parameter]]\npath = \"tail.mass\"\nrange = [0.5, 1.5]\n\
         [sample]\nmethod = \"{method}\"\ncount = {count}\nseed = {seed}\n"
    );
    Space::read(&space_file(d, name, &params, E2_SHORT)).unwrap()
}

fn values(s: &Space) -> Vec<Vec<f64>> {
    s.points().into_iter().map(|p| p.values).collect()
}

#[test]
fn a_latin_hypercube_puts_one_draw_in_each_stratum_and_a_seed_fixes_it() {
    let d = dir("lhs");
    let n = 8;
    let a = sampled(&d, "a.toml", "lhs", n, 7);
    let b = sampled(&d, "b.toml", "lhs", n, 7);
    let c = sampled(&d, "c.toml", "lhs", n, 8);
    assert_eq!(a.len(), n);
    assert_eq!(values(&a), values(&b));
    assert_ne!(values(&a), values(&c));
    for (k, (lo, hi)) in [(0.3, 0.6), (0.5, 1.5)].into_iter().enumerate() {
        let mut strata: Vec<usize> = values(&a)
            .iter()
            .map(|v| {
                assert!(v[k] >= lo && v[k] <= hi, "{v:?}");
                (((v[k] - lo) / (hi - lo) * n as f64) as usize).min(n - 1)
            })
            .collect();
        strata.sort();
        assert_eq!(strata, (0..n).collect::<Vec<_>>(), "parameter {k}");
    }
    // drawn values are short: 6 significant digits
    for v in values(&a).concat() {
        assert!(format!("{v}").trim_start_matches("0.").len() <= 7, "{v}");
    }
    // the signature names the draws, so another seed is another sweep
    assert_ne!(a.signature(), c.signature());
    assert_eq!(a.signature(), b.signature());
}

#[test]
fn sobol_draws_are_seeded_spread_and_in_range() {
    let d = dir("sobol");
    let a = sampled(&d, "a.toml", "sobol", 16, 1);
    let b = sampled(&d, "b.toml", "sobol", 16, 1);
    let c = sampled(&d, "c.toml", "sobol", 16, 2);
    assert_eq!(values(&a), values(&b));
    assert_ne!(values(&a), values(&c));
    // 16 (0,2)-sequence points: each half of each range holds 8
    for (k, (lo, hi)) in [(0.3, 0.6), (0.5, 1.5)].into_iter().enumerate() {
        let low = values(&a)
            .iter()
            .inspect(|v| assert!(v[k] >= lo && v[k] <= hi, "{v:?}"))
            .filter(|v| v[k] < (lo + hi) / 2.0)
            .count();
        assert_eq!(low, 8, "parameter {k}");
    }
}

#[test]
fn shards_of_a_sampled_sweep_together_are_the_unsharded_rows() {
    let d = dir("sampled-shards");
    let space = sampled(&d, "s.toml", "lhs", 5, 3);
    let all = d.join("all");
    let s = sweep::sweep(&space, &all, Shard::default(), Some(2), &|_| {}).unwrap();
    assert_eq!((s.rows, s.ok), (5, 5), "{}", read(&all.join("results.csv")));
    let whole = read(&all.join("results.csv"));
    let mut union = Vec::new();
    let mut dirs = Vec::new();
    for k in 1..=3 {
        let out = d.join(format!("s{k}"));
        // the space read anew per shard, as each task of an array job does
        let again = sampled(&d, &format!("s{k}.toml"), "lhs", 5, 3);
        sweep::sweep(
            &again,
            &out,
            format!("{k}/3").parse().unwrap(),
            Some(1),
            &|_| {},
        )
        .unwrap();
        union.extend(data_rows(&read(&out.join("results.csv"))));
        dirs.push(out);
    }
    union.sort();
    assert_eq!(union, data_rows(&whole));
    let m = sweep::merge(&dirs, &d.join("merged")).unwrap();
    assert_eq!(m.rows, 5);
    assert_eq!(read(&d.join("merged/results.csv")), whole);
    // a resume computes nothing
    let r = sweep::sweep(&space, &all, Shard::default(), Some(1), &|_| {}).unwrap();
    assert_eq!((r.computed, r.skipped), (0, 5));
}

#[test]
fn a_grid_parameter_crosses_the_draws() {
    let d = dir("cross");
    let params = "[[parameter]]\npath = \"tail.length\"\nvalues = [0.4, 0.48]\n\
                  [[parameter]]\npath = \"tail.mass\"\nrange = [0.5, 1.5]\n\
                  [[parameter]]\npath = \"quadruped.tail_base.1\"\nrange = [-0.3, -0.2]\n\
                  [sample]\nmethod = \"lhs\"\ncount = 3\nseed = 1\n";
    let s = Space::read(&space_file(&d, "x.toml", params, E2_SHORT)).unwrap();
    let v = values(&s);
    assert_eq!(v.len(), 6);
    // the length varies slowest; each length gets the same three draws
    assert!(v[..3].iter().all(|p| p[0] == 0.4) && v[3..].iter().all(|p| p[0] == 0.48));
    for i in 0..3 {
        assert_eq!(v[i][1..], v[i + 3][1..]);
    }
}

#[test]
fn bad_samples_name_the_file_the_field_and_the_value() {
    let ranges = "[[parameter]]\npath = \"tail.length\"\nrange = [0.3, 0.6]\n";
    let sample = |body: &str| format!("{ranges}[sample]\n{body}\n");
    let cases: &[(&str, String, &[&str])] = &[
        ("method", sample("method = \"grid\"\ncount = 4"), &["sample.method = \"grid\"", "lhs", "sobol"]),
        ("count0", sample("method = \"lhs\"\ncount = 0"), &["sample.count = 0"]),
        ("sobolmany", sample("method = \"sobol\"\ncount = 70000"), &["sample.count = 70000", "65536"]),
        ("seed", sample("method = \"sobol\"\ncount = 4\nseed = 5000000000"), &["sample.seed = 5000000000"]),
        ("nocount", sample("method = \"lhs\""), &["sample", "count"]),
        ("extra", sample("method = \"lhs\"\ncount = 4\nsteps = 2"), &["sample", "steps"]),
        ("norange", "[[parameter]]\npath = \"tail.length\"\n[sample]\nmethod = \"lhs\"\ncount = 4\n".into(), &["parameter[0].range", "missing"]),
        ("nothing", "[[parameter]]\npath = \"tail.length\"\nvalues = [0.4]\n[sample]\nmethod = \"lhs\"\ncount = 4\n".into(), &["sample", "method = \"lhs\", count = 4", "no parameter to sample"]),
        ("flat", "[[parameter]]\npath = \"tail.length\"\nrange = [0.4, 0.4]\n[sample]\nmethod = \"lhs\"\ncount = 4\n".into(), &["parameter[0].range = [0.4, 0.4]", "lo < hi"]),
        ("unsampled", ranges.into(), &["parameter[0].path", "[sample]"]),
        ("repeats", sample("method = \"lhs\"\ncount = 100000").replace("[0.3, 0.6]", "[0.3, 0.30001]"), &["sample.count = 100000", "repeats"]),
    ];
    for (name, params, wants) in cases {
        let e = bad(name, params, E2_SHORT);
        for w in *wants {
            assert!(e.contains(w), "{name}: `{w}` not in: {e}");
        }
    }
    // a count cannot be sampled
    let d = dir("bad-integer");
    let p = d.join("r3.toml");
    std::fs::write(
        &p,
        format!(
            "model = \"{}\"\n[[parameter]]\npath = \"tail.links_per_segment\"\nrange = [4.0, 8.0]\n\
             [sample]\nmethod = \"lhs\"\ncount = 3\n[experiment]\nkind = \"e3\"\n",
            models().join("r3.toml").display()
        ),
    )
    .unwrap();
    let e = Space::read(&p).unwrap_err();
    assert!(
        e.contains("r3.toml") && e.contains("parameter[0].range = [4, 8]") && e.contains("integer"),
        "{e}"
    );
}

#[test]
fn several_experiments_per_design_have_prefixed_columns_equal_to_their_own_sweeps() {
    let d = dir("several");
    let r3 = models().join("r3.toml");
    let param = "[[parameter]]\npath = \"tail.link.mass\"\nvalues = [0.0759, 0.1]\n";
    let e2 = "kind = \"e2\"\nangle_deg = 40.0\nduration = 0.05\n";
    let e4 = "kind = \"e4\"\nangle_deg = 20.0\nduration = 0.05\n";
    let write = |name: &str, body: String| {
        let p = d.join(name);
        std::fs::write(&p, format!("model = \"{}\"\n{param}{body}", r3.display())).unwrap();
        p
    };
    let both = write(
        "both.toml",
        format!("[[experiment]]\n{e2}[[experiment]]\n{e4}"),
    );
    let space = Space::read(&both).unwrap();
    let out = d.join("both");
    let s = sweep::sweep(&space, &out, Shard::default(), Some(2), &|_| {}).unwrap();
    assert_eq!((s.rows, s.ok), (2, 2), "{}", read(&out.join("results.csv")));
    let text = read(&out.join("results.csv"));
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    for c in [
        "e2_40_net_phi_y_deg",
        "e4_20_net_phi_x_deg",
        "e4_20_peak_tail_input",
    ] {
        assert!(header.contains(&c), "{header:?}");
    }
    // each experiment's columns are the row of a sweep of that experiment alone
    for (name, body) in [("e2_40", e2), ("e4_20", e4)] {
        let one = Space::read(&write(
            &format!("{name}.toml"),
            format!("[experiment]\n{body}"),
        ))
        .unwrap();
        let o = d.join(name);
        sweep::sweep(&one, &o, Shard::default(), Some(2), &|_| {}).unwrap();
        let single = read(&o.join("results.csv"));
        let h1: Vec<&str> = single.lines().next().unwrap().split(',').collect();
        for (a, b) in text.lines().skip(1).zip(single.lines().skip(1)) {
            let (a, b): (Vec<&str>, Vec<&str>) = (a.split(',').collect(), b.split(',').collect());
            assert_eq!(a[0], b[0], "the same design, the same id");
            for m in sweep::METRICS {
                let i = header
                    .iter()
                    .position(|h| *h == format!("{name}_{m}"))
                    .unwrap();
                let j = h1.iter().position(|h| *h == m).unwrap();
                assert_eq!(a[i], b[j], "{name}_{m}");
            }
        }
    }
    // pareto reads the experiment asked for, and asks when it is not said
    let e = quadtail_study::pareto::read(std::slice::from_ref(&out), None).unwrap_err();
    assert!(
        e.contains("several experiments (e2_40, e4_20)") && e.contains("--experiment"),
        "{e}"
    );
    let (spec, groups) =
        quadtail_study::pareto::read(std::slice::from_ref(&out), Some("e4_20")).unwrap();
    let sweep::Signed::Run(spec) = spec else {
        panic!("{spec:?}")
    };
    assert_eq!((spec.experiment.name(), groups[0].designs.len()), ("e4", 2));
    let e = quadtail_study::pareto::read(&[out], Some("e1_40")).unwrap_err();
    assert!(
        e.contains("--experiment e1_40") && e.contains("no such experiment"),
        "{e}"
    );

    // two experiments of one name, a bad name, a bad kind in the array
    let twice = write(
        "twice.toml",
        format!("[[experiment]]\n{e2}[[experiment]]\n{e2}"),
    );
    let e = Space::read(&twice).unwrap_err();
    assert!(
        e.contains("twice.toml: experiment[1].name = \"e2_40\""),
        "{e}"
    );
    let named = write(
        "named.toml",
        format!("[[experiment]]\nname = \"Roll!\"\n{e2}[[experiment]]\n{e4}"),
    );
    let e = Space::read(&named).unwrap_err();
    assert!(e.contains("experiment[0].name = \"Roll!\""), "{e}");
    let kind = write(
        "kind.toml",
        format!(
            "[[experiment]]\n{e2}[[experiment]]\n{}",
            e4.replace("e4", "e5")
        ),
    );
    let e = Space::read(&kind).unwrap_err();
    assert!(e.contains("experiment[1].kind = \"e5\""), "{e}");
    let extra = write(
        "extra.toml",
        format!("[[experiment]]\n{e2}[[experiment]]\n{e4}speed = 2\n"),
    );
    let e = Space::read(&extra).unwrap_err();
    assert!(
        e.contains("extra.toml") && e.contains("experiment[1]") && e.contains("speed"),
        "{e}"
    );
}

#[test]
fn the_example_spaces_read_with_their_documented_sizes() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/spaces");
    let pt = Space::read(&root.join("pt_tradeoff.toml")).unwrap();
    let r3 = Space::read(&root.join("r3_tradeoff.toml")).unwrap();
    assert_eq!((pt.len(), r3.len()), (400, 96));
    // one experiment, so pareto compares them
    let (pt_spec, r3_spec) = (pt.spec().unwrap(), r3.spec().unwrap());
    assert_eq!(pt_spec.experiment, r3_spec.experiment);
    assert_eq!(pt_spec.angle_deg, r3_spec.angle_deg);
    // the shipped PT is not a draw: pareto evaluates it
    assert!(!pt.points().iter().any(|p| p.values == [0.48, 1.0]));
}

#[test]
fn a_scenario_file_is_an_experiment_with_the_design_s_model_in_place() {
    use quadtail::sim::{sample_times, simulate, InputLaw};
    let d = dir("scenario");
    let sc = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/pendulum-track.toml");
    let text = read(&sc).replace("duration = 0.3", "duration = 0.1");
    std::fs::write(d.join("track.toml"), &text).unwrap();
    let params = "[[parameter]]\npath = \"tail.mass\"\nvalues = [0.5, 1.0]\n";
    let p = d.join("space.toml");
    std::fs::write(
        &p,
        format!(
            "model = \"{}\"\n{params}[[experiment]]\nscenario = \"track.toml\"\n[[experiment]]\n{E2_SHORT}\n",
            models().join("pendulum.toml").display()
        ),
    )
    .unwrap();
    let space = Space::read(&p).unwrap();
    let out = d.join("out");
    let s = sweep::sweep(&space, &out, Shard::default(), Some(2), &|_| {}).unwrap();
    let results = read(&out.join("results.csv"));
    assert_eq!(s.ok, 2, "{results}");
    let header: Vec<&str> = results.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    // the 1 kg row is the shipped PT: its yaw is that of the scenario run as is
    let row: Vec<&str> = results
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect::<Vec<_>>())
        .find(|r| r[col("tail.mass")] == "1")
        .unwrap();
    let scenario = quadtail::scenario::Scenario::parse(&text, &d.join("track.toml")).unwrap();
    let e = quadtail::generated::EngineKind::Generated
        .build(scenario.model.clone(), scenario.mode)
        .unwrap();
    let u = scenario.constant_inputs(e.as_ref()).unwrap();
    let track = scenario.track.clone().unwrap();
    let mut law: Box<dyn InputLaw + '_> =
        quadtail::control::tail_law(e.as_ref(), u, &track).unwrap();
    let q0 = scenario.q0();
    let times = sample_times(scenario.duration, scenario.sample);
    let tr = simulate(
        e.as_ref(),
        &q0,
        &vec![0.0; q0.len()],
        law.as_mut(),
        &times,
        &scenario.opts,
    )
    .unwrap();
    let yaw = (tr.q.last().unwrap()[5] - q0[5]).to_degrees();
    let got: f64 = row[col("track_net_phi_z_deg")].parse().unwrap();
    assert!(
        yaw.abs() > 0.1 && (got - yaw).abs() < 1e-9 * yaw.abs(),
        "{got} vs {yaw}"
    );
    // a tracked scenario has a tracking error; the E2 columns are there too
    assert!(
        row[col("track_max_tracking_error_deg")]
            .parse::<f64>()
            .unwrap()
            < 0.5
    );
    assert!(row[col("e2_40_net_phi_y_deg")].parse::<f64>().is_ok());
    // pareto reads it; the shipped PT is its row
    let (signed, groups) =
        quadtail_study::pareto::read(std::slice::from_ref(&out), Some("track")).unwrap();
    assert!(
        matches!(signed, sweep::Signed::Scenario { .. }),
        "{signed:?}"
    );
    assert!(matches!(
        groups[0].shipped,
        quadtail_study::pareto::Shipped::Row(_)
    ));

    // a scenario with kind, of another tail, or missing: named errors
    let bad = |name: &str, body: &str| {
        let p = d.join(format!("{name}.toml"));
        std::fs::write(
            &p,
            format!(
                "model = \"{}\"\n{params}[experiment]\n{body}\n",
                models().join("pendulum.toml").display()
            ),
        )
        .unwrap();
        Space::read(&p).unwrap_err()
    };
    let e = bad("both", "scenario = \"track.toml\"\nkind = \"e2\"");
    assert!(e.contains("both.toml: experiment.kind = (given)"), "{e}");
    let r3 = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/r3-roll.toml");
    std::fs::write(d.join("r3.toml"), read(&r3)).unwrap();
    let e = bad("other", "scenario = \"r3.toml\"");
    assert!(
        e.contains("experiment.scenario = \"r3.toml\"") && e.contains("r3 tail"),
        "{e}"
    );
    let e = bad("missing", "scenario = \"nowhere.toml\"");
    assert!(
        e.contains("experiment.scenario = \"nowhere.toml\"") && e.contains("cannot read"),
        "{e}"
    );
    let e = bad("neither", "angle_deg = 40.0");
    assert!(e.contains("experiment.kind = (missing)"), "{e}");
}

#[test]
fn an_experiment_s_integrator_runs_its_designs_and_is_part_of_the_sweep() {
    use quadtail::ode::Integrator;
    let d = dir("integrator");
    let usrt = |name: &str, extra: &str| {
        let p = d.join(name);
        std::fs::write(
            &p,
            format!(
                "model = \"{}\"\n[[parameter]]\npath = \"gravity\"\nvalues = [9.8]\n\
                 [experiment]\nkind = \"e4\"\nangle_deg = 20.0\nduration = 0.1\n{extra}",
                models().join("usrt.toml").display()
            ),
        )
        .unwrap();
        Space::read(&p).unwrap()
    };
    let (dopri5, given, rodas4) = (
        usrt("dopri5.toml", ""),
        usrt("given.toml", "integrator = \"dopri5\"\n"),
        usrt("rodas4.toml", "integrator = \"rodas4\"\n"),
    );
    assert_eq!(dopri5.spec().unwrap().integrator, Integrator::Dopri5);
    assert_eq!(rodas4.spec().unwrap().integrator, Integrator::Rodas4);
    // DOPRI5's signature is that of before the key (old folders resume);
    // RODAS4's names it, so the two never share a folder
    assert_eq!(given.signature(), dopri5.signature());
    assert!(!dopri5.signature().contains("integrator"));
    assert!(
        rodas4.signature().contains(
            "experiment = e4 usrt angle_deg=20 duration=0.1 mode=exact integrator=rodas4\n"
        ),
        "{}",
        rodas4.signature()
    );
    let (a, b) = (d.join("out-dopri5"), d.join("out-rodas4"));
    sweep::sweep(&dopri5, &a, Shard::default(), Some(1), &|_| {}).unwrap();
    let e = sweep::sweep(&rodas4, &a, Shard::default(), Some(1), &|_| {}).unwrap_err();
    assert!(e.contains("holds another sweep"), "{e}");
    let s = sweep::sweep(&rodas4, &b, Shard::default(), Some(1), &|_| {}).unwrap();
    assert_eq!(s.ok, 1, "{}", read(&b.join("results.csv")));
    let again = sweep::sweep(&rodas4, &b, Shard::default(), Some(1), &|_| {}).unwrap();
    assert_eq!((again.computed, again.skipped), (0, 1));
    // the folder's marker reads back with its integrator (pareto, merge)
    let spec = sweep::spec_of_signature(&read(&b.join(sweep::MARKER))).unwrap();
    assert_eq!(spec.integrator, Integrator::Rodas4);
    assert_eq!(
        sweep::spec_of_signature(&read(&a.join(sweep::MARKER)))
            .unwrap()
            .integrator,
        Integrator::Dopri5
    );
    // both at rtol 1e-6, atol 1e-8, where each ends within 1e-6 rad of a
    // tight run (tests/tests/stiff.rs): the net rotations agree within
    // 2e-6 rad, and differ (another method ran)
    let (ra, rb) = (read(&a.join("results.csv")), read(&b.join("results.csv")));
    let header: Vec<&str> = ra.lines().next().unwrap().split(',').collect();
    let row = |t: &str| -> Vec<String> {
        t.lines()
            .nth(1)
            .unwrap()
            .split(',')
            .map(String::from)
            .collect()
    };
    let (xa, xb) = (row(&ra), row(&rb));
    for m in ["net_phi_x_deg", "net_phi_y_deg", "net_phi_z_deg"] {
        let i = header.iter().position(|h| *h == m).unwrap();
        let (p, q): (f64, f64) = (xa[i].parse().unwrap(), xb[i].parse().unwrap());
        let diff = (p - q).abs().to_radians();
        eprintln!("{m}: dopri5 {p}, rodas4 {q}, |Δ| = {diff:.1e} rad");
        assert!(diff < 2e-6, "{m}: {p} vs {q}");
        // the pitch is the motion; roll and yaw stay near 0 by symmetry
        assert!(
            m != "net_phi_x_deg" || diff > 0.0,
            "{m}: the same number twice"
        );
    }
    // optimize's sensitivities are DOPRI5's: it refuses a RODAS4 experiment
    let e = match quadtail_study::optimize::Design::new(
        &rodas4,
        None,
        quadtail_study::optimize::Objective::NetRotation,
    ) {
        Err(e) => e,
        Ok(_) => panic!("optimize took a RODAS4 experiment"),
    };
    assert!(
        e.contains("integrator = \"rodas4\"") && e.contains("DOPRI5"),
        "{e}"
    );
}

#[test]
fn a_bad_integrator_names_the_field_and_the_allowed_values() {
    let length = "[[parameter]]\npath = \"tail.length\"\nvalues = [0.4]\n";
    for (name, experiment, wants) in [
        (
            "rk4",
            format!("{E2_SHORT}\nintegrator = \"rk4\""),
            &[
                "experiment.integrator = \"rk4\"",
                "must be one of \"dopri5\", \"rodas4\"",
            ][..],
        ),
        (
            "case",
            format!("{E2_SHORT}\nintegrator = \"RODAS4\""),
            &["experiment.integrator = \"RODAS4\"", "\"rodas4\""],
        ),
        (
            "number",
            format!("{E2_SHORT}\nintegrator = 4"),
            &["experiment.integrator", "string"],
        ),
    ] {
        let e = bad(name, length, &experiment);
        for w in wants {
            assert!(e.contains(w), "{name}: `{w}` not in: {e}");
        }
    }
    // in an array of experiments: its index; with a scenario file: its own key
    let d = dir("bad-integrator-array");
    let sc = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/pendulum-track.toml");
    for (file, tables, wants) in [
        (
            "array.toml",
            format!("[[experiment]]\n{E2_SHORT}\n[[experiment]]\nkind = \"e3\"\nintegrator = \"euler\"\n"),
            &["array.toml", "experiment[1].integrator = \"euler\"", "\"dopri5\", \"rodas4\""][..],
        ),
        (
            "scenario.toml",
            format!(
                "[experiment]\nscenario = \"{}\"\nintegrator = \"rodas4\"\n",
                sc.display()
            ),
            &["scenario.toml", "experiment.integrator = (given)", "from the scenario file"],
        ),
    ] {
        let p = d.join(file);
        std::fs::write(
            &p,
            format!(
                "model = \"{}\"\n{length}{tables}",
                models().join("pendulum.toml").display()
            ),
        )
        .unwrap();
        let e = Space::read(&p).unwrap_err();
        for w in wants {
            assert!(e.contains(w), "{file}: `{w}` not in: {e}");
        }
    }
}
