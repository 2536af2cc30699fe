//! The USRT's cable laws on E4's plan (20°, torso free 0.3 s and held
//! 1.2 s): the tracking law (computed torque on the segments' bending)
//! keeps the mean curvature error of each segment within 0.05 m⁻¹ with
//! tensions ≥ 0, where the study's loose law lags; the switching
//! (bang-bang) law oscillates, the smooth ones do not.

use quadtail::control::CableLaw;
use quadtail::generated::EngineKind;
use quadtail_model::BaseMode;
use quadtail_study::experiments::{all_runs, model_for, Experiment, RunResult, RunSpec, Variant};
use quadtail_study::report::{curvature_error, swings};

fn e4(variant: Variant, fixed: bool) -> RunSpec {
    *all_runs(BaseMode::Exact)
        .iter()
        .find(|s| {
            s.experiment == Experiment::E4
                && s.variant == variant
                && s.fixed_torso == fixed
                && s.cable == CableLaw::Loose
        })
        .expect("E4 runs of reproduce")
}

fn run(spec: &RunSpec, cable: CableLaw) -> RunResult {
    let engine = EngineKind::Generated
        .build(model_for(spec.variant), spec.mode)
        .unwrap();
    quadtail_study::experiments::run(&RunSpec { cable, ..*spec }, engine.as_ref()).unwrap()
}

/// Mean |error| of each segment's curvature (m⁻¹).
fn mean_abs(r: &RunResult) -> Vec<f64> {
    (0..2)
        .map(|s| {
            let e = curvature_error(r, s);
            e.iter().map(|x| x.abs()).sum::<f64>() / e.len() as f64
        })
        .collect()
}

#[test]
fn the_tracking_law_tracks_and_the_bang_bang_law_oscillates() {
    for fixed in [false, true] {
        let spec = e4(Variant::Usrt, fixed);
        let loose = run(&spec, CableLaw::Loose);
        let tracking = run(&spec, CableLaw::Tracking);
        let bang = run(&spec, CableLaw::BangBang);
        let r3 = run(&e4(Variant::R3, fixed), CableLaw::Loose);
        for (name, r) in [
            ("loose", &loose),
            ("tracking", &tracking),
            ("bang-bang", &bang),
            ("R3", &r3),
        ] {
            assert!(r.completed(), "{name} {}: {:?}", r.spec.id(), r.failure);
        }
        let tension_min = (tracking.inputs.iter())
            .flat_map(|u| u[12..].iter().copied())
            .fold(f64::INFINITY, f64::min);
        assert!(tension_min >= 0.0, "a cable pushes: {tension_min}");
        let (et, el, er) = (mean_abs(&tracking), mean_abs(&loose), mean_abs(&r3));
        // the same hysteresis band as the summary's: 1 % of the planned amplitude
        let model = model_for(Variant::Usrt);
        let amp = (tracking.target.iter())
            .map(|d| quadtail_study::experiments::curvatures(&model, d)[0].abs())
            .fold(0.0, f64::max);
        let count = |r: &RunResult| {
            (0..2)
                .map(|s| swings(&curvature_error(r, s), 0.01 * amp))
                .sum::<usize>()
        };
        let pitch = |r: &RunResult| r.net_deg(3);
        println!(
            "{}: mean |curvature error| (m⁻¹) tracking {et:.4?}, loose {el:.4?}, R3 {er:.4?}; swings tracking {}, loose {}, bang-bang {}, R3 {}; net torso pitch tracking {:.2}°, loose {:.2}°, R3 {:.2}°",
            spec.id(),
            count(&tracking),
            count(&loose),
            count(&bang),
            count(&r3),
            pitch(&tracking),
            pitch(&loose),
            pitch(&r3),
        );
        assert!(et.iter().all(|e| *e <= 0.05), "tracking {et:?}");
        assert!(el.iter().any(|e| *e > 0.05), "the loose law tracks: {el:?}");
        if fixed {
            // the paper's oscillation claim, on its 1.2 s held runs
            assert!(
                count(&bang) > 2 * count(&tracking).max(1),
                "bang-bang {} against {}",
                count(&bang),
                count(&tracking)
            );
        }
    }
}
