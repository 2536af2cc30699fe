//! Bad input gets a clear error naming the file, the field and the value.

use quadtail::scenario::Scenario;
use quadtail_model::file::builtin;
use quadtail_model::{BaseMode, Model, ModelError, ModelFile, TailKind};
use std::path::Path;

fn model_err(base: &str, from: &str, to: &str) -> String {
    assert!(
        base.contains(from),
        "test setup: `{from}` not in the model file"
    );
    let text = base.replacen(from, to, 1);
    let e = ModelFile::parse(&text, Path::new("my/model.toml")).unwrap_err();
    let msg = e.to_string();
    assert!(msg.starts_with("my/model.toml: "), "names the file: {msg}");
    msg
}

#[test]
fn missing_field_is_named() {
    let msg = model_err(builtin::PENDULUM, "mass = 1.0 ", "# no mass ");
    assert!(msg.contains("missing field `mass`"), "{msg}");
}

#[test]
fn negative_or_zero_length_and_mass_are_named_with_their_value() {
    let msg = model_err(builtin::PENDULUM, "length = 0.48", "length = -0.48");
    assert!(
        msg.contains("tail.length = -0.48: must be positive"),
        "{msg}"
    );
    let msg = model_err(builtin::R3, "mass = 0.0759", "mass = 0.0");
    assert!(
        msg.contains("tail.link.mass = 0: must be positive"),
        "{msg}"
    );
    let msg = model_err(builtin::USRT, "thigh_length = 0.25", "thigh_length = 0");
    assert!(
        msg.contains("quadruped.thigh_length = 0: must be positive"),
        "{msg}"
    );
}

#[test]
fn non_positive_definite_inertia_is_named() {
    let msg = model_err(
        builtin::USRT,
        "inertia = [17.41e-5, 8.3e-5, 16.6e-5]",
        "inertia = [17.41e-5, -8.3e-5, 16.6e-5]",
    );
    assert!(
        msg.contains("tail.link.inertia") && msg.contains("positive definite"),
        "{msg}"
    );
}

#[test]
fn nan_is_rejected() {
    let msg = model_err(builtin::R3, "joint_spacing = 0.04", "joint_spacing = nan");
    assert!(
        msg.contains("tail.joint_spacing = NaN: must be a finite number"),
        "{msg}"
    );
    let msg = model_err(builtin::USRT, "stiffness = [2921.2,", "stiffness = [nan,");
    assert!(
        msg.contains("tail.extension_springs.stiffness[0] = NaN"),
        "{msg}"
    );
}

#[test]
fn unknown_key_is_named() {
    let msg = model_err(
        builtin::PENDULUM,
        "mass = 1.0 ",
        "mass = 1.0\nlenght = 0.5 ",
    );
    assert!(msg.contains("unknown field `lenght`"), "{msg}");
    let msg = model_err(
        builtin::PENDULUM,
        "kind = \"pendulum\"",
        "kind = \"pendulm\"",
    );
    assert!(msg.contains("pendulm"), "{msg}");
}

#[test]
fn wrong_list_lengths_and_cable_links_are_named() {
    let msg = model_err(builtin::USRT, "245.2, 245.2]", "245.2]");
    assert!(
        msg.contains("tail.extension_springs.stiffness") && msg.contains("must have 6 entries"),
        "{msg}"
    );
    let msg = model_err(
        builtin::USRT,
        "end_link = [3, 3, 3, 6, 6, 6]",
        "end_link = [3, 3, 3, 6, 6, 7]",
    );
    assert!(msg.contains("tail.cables.end_link[5] = 7"), "{msg}");
}

#[test]
fn foot_out_of_reach_at_the_initial_pose_is_named() {
    let msg = model_err(
        builtin::PENDULUM,
        "initial_position = [0.0, 0.0, 0.4]",
        "initial_position = [0.0, 0.0, 0.6]",
    );
    assert!(
        msg.contains("quadruped.initial_position") && msg.contains("leg 1"),
        "{msg}"
    );
}

#[test]
fn unreadable_file_is_named() {
    let e = ModelFile::read(Path::new("/nonexistent/model.toml")).unwrap_err();
    assert!(
        e.to_string()
            .starts_with("/nonexistent/model.toml: cannot read"),
        "{e}"
    );
}

#[test]
fn unreachable_pose_is_an_error_value_not_nan() {
    let m = Model::builtin(TailKind::R3);
    let mut q = m.initial_q(&[0.0; 3]);
    q[2] = 0.55; // legs would have to stretch beyond 0.5 m
    let z = vec![0.0; q.len()];
    match m.check_state(BaseMode::Exact, &q, &z) {
        Err(ModelError::Unreachable { leg, reason }) => {
            assert!(leg >= 1 && reason.contains("L_th + L_sh"), "{reason}")
        }
        other => panic!("expected Unreachable, got {other:?}"),
    }
    q[2] = 0.4;
    q[4] = f64::NAN;
    assert!(matches!(
        m.check_state(BaseMode::Exact, &q, &z),
        Err(ModelError::NotFinite { index: 4, .. })
    ));
}

fn scenario_err(text: &str) -> String {
    let e = Scenario::parse(text, Path::new("runs/s.toml")).unwrap_err();
    let msg = e.to_string();
    assert!(msg.starts_with("runs/s.toml: "), "names the file: {msg}");
    msg
}

#[test]
fn scenario_errors_name_the_field() {
    let ok = "tail = \"pendulum\"\nduration = 0.3\nsample = 0.01\n";
    assert!(Scenario::parse(ok, Path::new("s.toml")).is_ok());
    assert!(scenario_err("duration = 0.3\nsample = 0.01\n").contains("tail"));
    assert!(
        scenario_err("tail = \"pendulum\"\nsample = 0.01\n").contains("missing field `duration`")
    );
    assert!(scenario_err(&format!("{ok}durtion = 1\n")).contains("unknown field `durtion`"));
    assert!(
        scenario_err("tail = \"pendulum\"\nduration = -1\nsample = 0.01\n")
            .contains("duration = -1: must be positive")
    );
    assert!(
        scenario_err("tail = \"pendulum\"\nduration = nan\nsample = 0.01\n")
            .contains("duration = NaN")
    );
    assert!(scenario_err("tail = \"dragon\"\nduration = 1\nsample = 0.01\n").contains("dragon"));
    assert!(scenario_err(&format!("{ok}tail_initial_deg = [1.0]\n")).contains("tail_initial_deg"));
    assert!(scenario_err(&format!("{ok}[inputs]\nlegs = \"statik\"\n"))
        .contains("inputs.legs = \"statik\""));
    assert!(scenario_err(&format!("{ok}[inputs]\nlegs = [1.0, 2.0]\n"))
        .contains("must have 12 entries"));
    assert!(
        scenario_err(&format!("{ok}[inputs]\ncables = [1, 1, 1, 1, 1, 1]\n"))
            .contains("only the USRT has cables")
    );
    let usrt =
        "tail = \"usrt\"\nduration = 0.3\nsample = 0.01\n[inputs]\ncables = [0, 0, -1, 0, 0, 0]\n";
    assert!(scenario_err(usrt).contains("inputs.cables[2] = -1: a cable only pulls"));
    assert!(
        scenario_err("model = \"nowhere.toml\"\nduration = 1\nsample = 0.1\n")
            .contains("runs/nowhere.toml: cannot read")
    );
}

#[test]
fn tracking_input_errors_name_the_field() {
    let base = "tail = \"pendulum\"\nduration = 0.3\nsample = 0.01\n[inputs]\n";
    let ok = format!("{base}[inputs.track]\nshape = \"cubic\"\nto_deg = [0, 40]\nover = 0.3\n");
    assert!(Scenario::parse(&ok, Path::new("s.toml"))
        .unwrap()
        .track
        .is_some());
    assert!(scenario_err(&format!(
        "{base}[inputs.track]\nshape = \"cubic\"\nto_deg = [40]\nover = 0.3\n"
    ))
    .contains("inputs.track.to_deg"));
    assert!(scenario_err(&format!(
        "{base}[inputs.track]\nshape = \"sine\"\namplitude_deg = [0, 20]\nperiod = 0\n"
    ))
    .contains("inputs.track.period = 0"));
    assert!(
        scenario_err(&format!("{base}[inputs.track]\nshape = \"zigzag\"\n")).contains("zigzag")
    );
    let both = format!(
        "{base}tail = [0, 0]\n[inputs.track]\nshape = \"cubic\"\nto_deg = [0, 40]\nover = 0.3\n"
    );
    assert!(scenario_err(&both).contains("a tracked tail takes no"));
}

#[test]
fn the_generator_refuses_constants_that_overflowed() {
    // past validation, as a library user could build it: the torso's
    // inertia D_w²·m_b/12 overflows to infinity
    let mut file = ModelFile::parse(builtin::PENDULUM, Path::new("p.toml")).unwrap();
    file.quadruped.torso_width = 1e200;
    file.quadruped.torso_length = 1e200;
    let e = quadtail_codegen::trace_model(&Model::new(file)).unwrap_err();
    assert!(
        matches!(e, quadtail_codegen::CodegenError::NonFiniteConstant { .. }),
        "{e}"
    );
    assert!(e.to_string().contains("overflow"), "{e}");
}

#[test]
fn a_singular_mass_matrix_names_no_particular_tail() {
    let m = nalgebra::DMatrix::<f64>::zeros(3, 3);
    let e = quadtail::sim::solve_spd(m, &nalgebra::DVector::zeros(3)).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("singular") && !msg.contains("pendulum"),
        "{msg}"
    );
}

#[test]
fn a_run_that_stops_says_when_and_why_in_words() {
    use quadtail::ode::{OdeError, Stats};
    use quadtail::sim::{SimFailure, Trajectory};
    let partial = Trajectory {
        t: vec![],
        q: vec![],
        qd: vec![],
        stats: Stats::default(),
    };
    let f = SimFailure {
        error: OdeError::StepSizeUnderflow { t: 0.0, h: 0.0 },
        partial,
    };
    let msg = f.to_string();
    assert!(
        msg.starts_with("at t = 0.000000 s: the step size fell to h = 0e0 s"),
        "{msg}"
    );
}

#[test]
fn a_long_name_and_a_run_without_end_are_bounded() {
    let long = format!("name = \"{}\"", "x".repeat(65));
    let msg = model_err(builtin::PENDULUM, "name = \"pendulum\"", &long);
    assert!(
        msg.contains("name = \"xxxxxxxxxxxxxxxx…\": must be at most 64 characters"),
        "{msg}"
    );
    let ok = "tail = \"pendulum\"\nduration = 0.3\nsample = 0.01\n";
    let sc = Scenario::parse(ok, Path::new("s.toml")).unwrap();
    assert_eq!(
        sc.opts.max_steps,
        quadtail::scenario::limits::STEPS,
        "a scenario's run stops after a bounded number of steps"
    );
}
