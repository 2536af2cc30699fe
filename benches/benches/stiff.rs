//! E4's USRT runs with DOPRI5 against RODAS4 (`quadtail::stiff`), at the
//! tolerances where both end within 1e-6 of a tight-tolerance run, and what
//! one closed-loop Jacobian costs next to one right-hand side.

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::DMatrix;
use quadtail::control::tail_law;
use quadtail::generated::EngineKind;
use quadtail::ode::{Integrator, OdeOptions};
use quadtail::statics::{passive_equilibrium, static_inputs};
use quadtail_benches::engine;
use quadtail_model::{BaseMode, TailKind};
use quadtail_study::experiments::{run_with, Experiment, Plan, RunSpec, Variant};
use std::hint::black_box;
use std::time::Duration;

fn spec(fixed_torso: bool) -> RunSpec {
    RunSpec {
        experiment: Experiment::E4,
        variant: Variant::Usrt,
        mode: BaseMode::Exact,
        angle_deg: 20.0,
        duration: if fixed_torso { 1.2 } else { 0.3 },
        fixed_torso,
    }
}

fn opts(integrator: Integrator, rtol: f64, atol: f64) -> OdeOptions {
    OdeOptions {
        rtol,
        atol,
        integrator,
        ..OdeOptions::default()
    }
}

fn integrators(c: &mut Criterion) {
    let e = engine(EngineKind::Generated, TailKind::Usrt, BaseMode::Exact);
    for fixed in [false, true] {
        let s = spec(fixed);
        let tight = run_with(&s, e.as_ref(), &opts(Integrator::Dopri5, 1e-10, 1e-12)).unwrap();
        let end = |r: &quadtail_study::experiments::RunResult| -> Vec<f64> {
            let (q, qd) = (r.q.last().unwrap(), r.qd.last().unwrap());
            q.iter().chain(qd).copied().collect()
        };
        let x = end(&tight);
        let dev = |r: &quadtail_study::experiments::RunResult| {
            end(r)
                .iter()
                .zip(&x)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max)
        };
        // the accuracy-work trade-off (not timed)
        for rtol in [1e-7, 1e-6, 1e-5, 1e-4] {
            for integrator in Integrator::ALL {
                let r = run_with(&s, e.as_ref(), &opts(integrator, rtol, rtol * 1e-2)).unwrap();
                eprintln!(
                    "{} {integrator} rtol {rtol:e}: final state within {:.2e} of rtol 1e-10; {:?}",
                    s.id(),
                    dev(&r),
                    r.stats
                );
            }
        }
        let mut grp = c.benchmark_group(format!("stiff/{}", s.id()));
        grp.sample_size(10)
            .measurement_time(Duration::from_secs(10))
            .warm_up_time(Duration::from_secs(1));
        for (name, o) in [
            ("dopri5", OdeOptions::default()),
            ("rodas4", opts(Integrator::Rodas4, 1e-6, 1e-8)),
            ("rodas4_rtol1e-5", opts(Integrator::Rodas4, 1e-5, 1e-7)),
            ("rodas4_rtol1e-4", opts(Integrator::Rodas4, 1e-4, 1e-6)),
        ] {
            let r = run_with(&s, e.as_ref(), &o).unwrap();
            eprintln!(
                "{} {name} (timed): final state within {:.2e} of rtol 1e-10; {:?}",
                s.id(),
                dev(&r),
                r.stats
            );
            grp.bench_function(name, |b| b.iter(|| run_with(&s, e.as_ref(), &o).unwrap()));
        }
        grp.finish();
    }
}

/// One right-hand side (law + forward dynamics) against one closed-loop
/// Jacobian's parts (law, its differences, the engine's ∂q̈/∂(q, q̇, u)) at
/// a state of the free-torso run.
fn jacobian_cost(c: &mut Criterion) {
    let e = engine(EngineKind::Generated, TailKind::Usrt, BaseMode::Exact);
    let model = e.model();
    let s = spec(false);
    let plan = Plan::new(&s, model).unwrap();
    let q0 = passive_equilibrium(e.as_ref(), &model.initial_q(&vec![0.0; model.n() - 6])).unwrap();
    let u0: Vec<f64> = static_inputs(e.as_ref(), &q0)
        .unwrap()
        .iter()
        .copied()
        .collect();
    let mut law = tail_law(e.as_ref(), u0, &plan).unwrap();
    let r = run_with(&s, e.as_ref(), &OdeOptions::default()).unwrap();
    let k = r.t.len() / 2;
    let (t, q, qd) = (r.t[k], r.q[k].clone(), r.qd[k].clone());
    let (n, p) = (model.n(), model.n_inputs());
    let mut u = vec![0.0; p];
    let mut qdd = vec![0.0; n];
    let mut grp = c.benchmark_group("stiff/usrt_cost");
    grp.sample_size(30)
        .measurement_time(Duration::from_secs(4))
        .warm_up_time(Duration::from_secs(1));
    grp.bench_function("rhs", |b| {
        b.iter(|| {
            law.inputs(t, &q, &qd, &mut u);
            e.forward_dynamics(&q, &qd, &u, &mut qdd).unwrap();
            black_box(&qdd);
        })
    });
    let (mut dq, mut dqd, mut dt) = (DMatrix::zeros(p, n), DMatrix::zeros(p, n), vec![0.0; p]);
    grp.bench_function("law_jacobian", |b| {
        b.iter(|| {
            law.input_jacobian(t, &q, &qd, &mut dq, &mut dqd, &mut dt);
            black_box(&dq);
        })
    });
    law.inputs(t, &q, &qd, &mut u);
    grp.bench_function("forward_dynamics_derivatives", |b| {
        b.iter(|| black_box(e.forward_dynamics_derivatives(&q, &qd, &u).unwrap()))
    });
    grp.finish();
}

criterion_group!(benches, integrators, jacobian_cost);
criterion_main!(benches);
