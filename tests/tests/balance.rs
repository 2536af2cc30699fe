//! The balance controller (`quadtail_study::balance`): with the legs on
//! computed torque through the generated hybrid dynamics, E4's USRT runs its
//! full 1.2 s with the torso free and E1's R3 and E2's PT swing at 80°,
//! all with the torso within 0.5° of level (its pose held to 1e-12), where
//! the static leg torques tilt it by degrees or let it fall.

use quadtail::control::CableLaw;
use quadtail::generated::EngineKind;
use quadtail_model::BaseMode;
use quadtail_study::balance::{open_and_balanced, tilt_deg};
use quadtail_study::experiments::{all_runs, model_for, start, Experiment, RunSpec, Variant};

fn spec(experiment: Experiment, variant: Variant, angle: f64) -> RunSpec {
    let mut s = *all_runs(BaseMode::Exact)
        .iter()
        .find(|s| {
            s.experiment == experiment
                && s.variant == variant
                && s.angle_deg == angle
                && !s.fixed_torso
                && s.cable == CableLaw::Loose
        })
        .expect("a run of reproduce");
    if experiment == Experiment::E4 {
        s.duration = 1.2;
    }
    s
}

#[test]
fn the_legs_keep_the_torso_level_while_the_tail_moves() {
    for (experiment, variant, angle) in [
        (Experiment::E4, Variant::Usrt, 20.0),
        (Experiment::E1, Variant::R3, 80.0),
        (Experiment::E2, Variant::Pt, 80.0),
    ] {
        let spec = spec(experiment, variant, angle);
        let model = model_for(variant);
        let engine = EngineKind::Generated.build(model, spec.mode).unwrap();
        let q0 = start(&spec, engine.as_ref()).unwrap().q0;
        let (open, closed, refused) = open_and_balanced(&spec, engine.as_ref(), 30.0).unwrap();
        assert!(
            closed.failure.is_none(),
            "{}: {:?}",
            spec.id(),
            closed.failure
        );
        assert_eq!(refused, 0);
        assert!((closed.t.last().unwrap() - spec.duration).abs() < 1e-9);
        let max = |r: &quadtail_study::experiments::RunResult| {
            r.q.iter().map(|q| tilt_deg(q)).fold(0.0, f64::max)
        };
        let (tilt_open, tilt) = (max(&open), max(&closed));
        let q0 = &q0;
        let drift = (closed.q.iter())
            .flat_map(|q| (0..6).map(move |k| (q[k] - q0[k]).abs()))
            .fold(0.0, f64::max);
        // computed torque on the exact model: the torso stays put to round-off
        assert!(
            drift <= 1e-12,
            "{}: the torso drifts by {drift:.2e}",
            spec.id()
        );
        println!(
            "{}: torso tilt open loop {tilt_open:.3}° (stopped: {}), balanced {tilt:.1e}°, drift {drift:.1e}",
            spec.id(),
            open.failure.is_some()
        );
        assert!(tilt <= 0.5, "{}: balanced tilt {tilt}°", spec.id());
        assert!(
            tilt_open >= 10.0,
            "{}: open-loop tilt {tilt_open}°",
            spec.id()
        );
        if experiment == Experiment::E4 {
            assert!(open.failure.is_some(), "E4's open loop runs its 1.2 s");
        }
    }
}
