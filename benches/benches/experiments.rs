//! One full experiment run each: E1 yaw bending 40° (PT, R3) and E4 (USRT),
//! 0.3 s with ode45's tolerances, generated against reference.

use criterion::{criterion_group, criterion_main, Criterion};
use quadtail::generated::EngineKind;
use quadtail_benches::engine;
use quadtail_model::BaseMode;
use quadtail_study::experiments::{run, Experiment, RunSpec, Variant};
use std::time::Duration;

fn experiments(c: &mut Criterion) {
    let runs = [
        ("e1_pt_40", Experiment::E1, Variant::Pt, 40.0),
        ("e1_r3_40", Experiment::E1, Variant::R3, 40.0),
        ("e4_usrt_20", Experiment::E4, Variant::Usrt, 20.0),
    ];
    for (name, experiment, variant, angle_deg) in runs {
        let spec = RunSpec {
            experiment,
            variant,
            mode: BaseMode::Exact,
            angle_deg,
            duration: 0.3,
            fixed_torso: false,
            integrator: quadtail::ode::Integrator::Dopri5,
            cable: quadtail::control::CableLaw::Loose,
        };
        let mut grp = c.benchmark_group(format!("experiment/{name}"));
        grp.sample_size(10)
            .measurement_time(Duration::from_secs(8))
            .warm_up_time(Duration::from_secs(1));
        for kind in [EngineKind::Generated, EngineKind::Reference] {
            let e = engine(kind, variant.tail(), BaseMode::Exact);
            let r = run(&spec, e.as_ref()).unwrap();
            eprintln!(
                "{name} {kind}: {} right-hand-side evaluations, {} steps",
                r.stats.rhs_evals, r.stats.accepted_steps
            );
            grp.bench_function(kind.to_string(), |b| {
                b.iter(|| run(&spec, e.as_ref()).unwrap())
            });
        }
        grp.finish();
    }
}

criterion_group!(benches, experiments);
criterion_main!(benches);
