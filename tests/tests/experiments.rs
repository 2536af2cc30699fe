//! Sect. 5's experiments: tracking within 0.5°, and the pieces of E1–E4.

use quadtail::generated::EngineKind;
use quadtail::trajectory::arc_angle;
use quadtail_model::{BaseMode, Model, TailKind};
use quadtail_study::experiments::{
    all_runs, r3_chain_com_angle, r3_exact_beta, run, Experiment, RunSpec, Variant,
};

fn spec(experiment: Experiment, variant: Variant, angle_deg: f64) -> RunSpec {
    RunSpec {
        experiment,
        variant,
        mode: BaseMode::Exact,
        angle_deg,
        duration: 0.3,
        fixed_torso: false,
        integrator: quadtail::ode::Integrator::Dopri5,
        cable: quadtail::control::CableLaw::Loose,
    }
}

fn go(s: &RunSpec) -> quadtail_study::experiments::RunResult {
    let e = EngineKind::Generated
        .build(Model::builtin(s.variant.tail()), s.mode)
        .unwrap();
    run(s, e.as_ref()).unwrap()
}

#[test]
fn pd_tracking_error_stays_under_half_a_degree_on_a_subset_of_e1_to_e3() {
    for s in [
        spec(Experiment::E1, Variant::Pt, 80.0),
        spec(Experiment::E1, Variant::R3, 80.0),
        spec(Experiment::E2, Variant::Pt, 50.0),
        spec(Experiment::E2, Variant::R3, 80.0),
        spec(Experiment::E3, Variant::Pt, 0.0),
        spec(Experiment::E3, Variant::R3, 0.0),
    ] {
        let r = go(&s);
        assert!(r.completed(), "{}: {:?}", s.id(), r.failure);
        let worst = r.max_tracking_error_deg().into_iter().fold(0.0, f64::max);
        println!("{}: largest tracking error {worst:.3}°", s.id());
        assert!(worst < 0.5, "{}: {worst}°", s.id());
    }
}

#[test]
fn r3_and_pt_reach_the_same_com_direction_in_e2() {
    // The PT's tail and the R3's COM point the same way at the end of E2 (θ_com = 40°).
    let (p, r) = (
        go(&spec(Experiment::E2, Variant::Pt, 40.0)),
        go(&spec(Experiment::E2, Variant::R3d, 40.0)),
    );
    let dir = |res: &quadtail_study::experiments::RunResult| {
        let m = Model::builtin(res.spec.variant.tail());
        let q = res.q.last().unwrap();
        let t = m.skeleton(q).tail[0];
        let c = nalgebra::Vector3::from(*res.tail_com.last().unwrap()) - t;
        c / c.norm()
    };
    let (a, b) = (dir(&p), dir(&r));
    assert!((a - b).norm() < 0.02, "{a} vs {b}");
}

#[test]
fn r3d_matches_the_chain_com_angle_exactly_and_eq86_overshoots() {
    let m = Model::builtin(TailKind::R3);
    let th = 10f64.to_radians();
    let eq86 = r3_chain_com_angle(&m, arc_angle(th).unwrap() / 12.0).to_degrees();
    assert!(
        (eq86 - 11.5).abs() < 0.3,
        "EXPERIMENTS.md: about 11.5° for 10°, got {eq86}"
    );
    let b = r3_exact_beta(&m, th).unwrap();
    assert!((r3_chain_com_angle(&m, b) - th).abs() < 1e-12);
}

#[test]
fn reproduce_lists_every_run_of_e1_to_e4() {
    let runs = all_runs(BaseMode::Exact);
    let count = |e| runs.iter().filter(|s| s.experiment == e).count();
    assert_eq!(
        (
            count(Experiment::E1),
            count(Experiment::E2),
            count(Experiment::E3),
            count(Experiment::E4)
        ),
        (24, 24, 3, 7)
    );
    let mut ids: Vec<String> = runs.iter().map(|s| s.id()).collect();
    ids.sort();
    ids.dedup();
    assert_eq!(
        ids.len(),
        runs.len(),
        "run ids are unique (they name the CSVs)"
    );
}

#[test]
fn usrt_e4_starts_at_its_passive_equilibrium_and_cables_only_pull() {
    let mut s = spec(Experiment::E4, Variant::Usrt, 20.0);
    s.duration = 0.05;
    let r = go(&s);
    assert!(r.completed(), "{:?}", r.failure);
    assert!(
        (r.q[0][7].to_degrees() - 1.825).abs() < 0.05,
        "φ1 at t = 0: {}",
        r.q[0][7].to_degrees()
    );
    assert!(
        r.net_deg(3) < 0.0,
        "bending the tail down pitches the torso nose-down"
    );
}

#[test]
fn net_rotations_are_set_by_the_plan_not_the_gains() {
    // EXPERIMENTS.md: over a fourfold range of gains the net rotations change by about 1 %.
    for (e, v) in [(Experiment::E1, Variant::Pt), (Experiment::E2, Variant::R3)] {
        let s = spec(e, v, 40.0);
        let net = |f: f64| {
            let mut m = Model::builtin(v.tail());
            let c = m.file.control.as_mut().unwrap();
            c.kp.iter_mut().for_each(|k| *k *= f);
            c.kd.iter_mut().for_each(|k| *k *= f.sqrt());
            let eng = EngineKind::Generated.build(m, s.mode).unwrap();
            let r = run(&s, eng.as_ref()).unwrap();
            [r.net_deg(3), r.net_deg(4), r.net_deg(5)]
        };
        let (lo, hi) = (net(0.5), net(2.0));
        for k in 0..3 {
            let rel = (hi[k] - lo[k]).abs() / hi[k].abs().max(1.0);
            assert!(
                rel < 0.02,
                "{}: angle {k} moves {rel:.3} between gains ×0.5 and ×2 ({} vs {})",
                s.id(),
                lo[k],
                hi[k]
            );
        }
    }
}
