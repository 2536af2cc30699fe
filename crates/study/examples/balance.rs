//! The legs keep the torso level while the tail moves: E1–E4's tail motions
//! (the runs of `quadtail reproduce`, exact base; E4 over its full 1.2 s
//! period with the torso free) under each tail's own law, the legs either
//! holding their static torques (the study's open loop) or by computed
//! torque on the torso through the generated `hybrid_dynamics`
//! (`quadtail_study::balance`, docs/controllers.md).
//!
//! `cargo run --release --example balance`. The last line is the largest
//! tilt of any balanced run.

use std::process::ExitCode;

use quadtail::control::CableLaw;
use quadtail::generated::EngineKind;
use quadtail_model::BaseMode;
use quadtail_study::balance::{open_and_balanced, tilt_deg};
use quadtail_study::experiments::{all_runs, model_for, Experiment, RunResult, RunSpec};

/// The torso's natural frequency under the balance law (rad/s).
const OMEGA: f64 = 30.0;

/// The runs: those of `reproduce` on the study's cable law, E4 with the
/// torso free for 1.2 s.
fn runs() -> Vec<RunSpec> {
    let mut v: Vec<RunSpec> = all_runs(BaseMode::Exact)
        .into_iter()
        .filter(|s| {
            !(s.experiment == Experiment::E4 && s.fixed_torso) && s.cable == CableLaw::Loose
        })
        .collect();
    for s in &mut v {
        if s.experiment == Experiment::E4 {
            s.duration = 1.2;
        }
    }
    v
}

/// `(max tilt, max |yaw|)` over the run (degrees), and when it stopped early.
fn summary(r: &RunResult) -> (f64, f64, Option<f64>) {
    let tilt = r.q.iter().map(|q| tilt_deg(q)).fold(0.0, f64::max);
    let yaw = (r.q.iter())
        .map(|q| (q[5] - r.q[0][5]).abs().to_degrees())
        .fold(0.0, f64::max);
    (
        tilt,
        yaw,
        r.failure.as_ref().map(|_| *r.t.last().unwrap_or(&0.0)),
    )
}

fn main() -> ExitCode {
    let mut worst = 0.0f64;
    println!(
        "run                  open loop: tilt, yaw (deg)                balanced: tilt, yaw (deg)"
    );
    for spec in runs() {
        let model = model_for(spec.variant);
        let engine = match EngineKind::Generated.build(model.clone(), spec.mode) {
            Ok(e) => e,
            Err(e) => {
                eprintln!("error: {e}");
                return ExitCode::FAILURE;
            }
        };
        let result = open_and_balanced(&spec, engine.as_ref(), OMEGA);
        let (open, closed, refused) = match result {
            Ok(r) => r,
            Err(e) => {
                eprintln!("error: {}: {e}", spec.id());
                return ExitCode::FAILURE;
            }
        };
        let show = |(tilt, yaw, fell): (f64, f64, Option<f64>)| match fell {
            Some(t) => format!("{tilt:8.3}, {yaw:8.3} (stops at {t:.3} s)"),
            None => format!("{tilt:8.3}, {yaw:8.3}                  "),
        };
        let fine = |(tilt, yaw, _): (f64, f64, Option<f64>)| format!("{tilt:8.1e}, {yaw:8.1e}");
        let b = summary(&closed);
        if let Some(f) = &closed.failure {
            eprintln!("error: balanced {} stopped: {f}", spec.id());
            return ExitCode::FAILURE;
        }
        if refused > 0 {
            eprintln!("error: balanced {}: {refused} solves refused", spec.id());
            return ExitCode::FAILURE;
        }
        worst = worst.max(b.0);
        println!("{:<20} {}   {}", spec.id(), show(summary(&open)), fine(b));
    }
    println!("max torso tilt: {worst:.1e} deg");
    ExitCode::SUCCESS
}
