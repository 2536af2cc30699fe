//! E4's USRT runs with DOPRI5 against RODAS4 (`quadtail::stiff`), at the
//! tolerances where both end within 1e-6 of a tight-tolerance run, and what
//! one closed-loop Jacobian costs next to one right-hand side.

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::{DMatrix, DVector};
use quadtail::control::tail_law;
use quadtail::generated::EngineKind;
use quadtail::ode::{Integrator, OdeOptions};
use quadtail::statics::{passive_equilibrium, static_inputs};
use quadtail::Engine;
use quadtail_benches::engine;
use quadtail_model::derivatives::{ForwardDerivatives, Jacobian};
use quadtail_model::{BaseMode, TailKind};
use quadtail_model::{Model, ModelError};
use quadtail_study::experiments::{run_with, Experiment, Plan, RunSpec, Variant};
use std::cell::Cell;
use std::hint::black_box;
use std::time::Duration;
use std::time::Instant;

fn spec(fixed_torso: bool) -> RunSpec {
    RunSpec {
        experiment: Experiment::E4,
        variant: Variant::Usrt,
        mode: BaseMode::Exact,
        angle_deg: 20.0,
        duration: if fixed_torso { 1.2 } else { 0.3 },
        fixed_torso,
        integrator: Integrator::Dopri5,
        cable: quadtail::control::CableLaw::Loose,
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
    // one step's linear algebra: I/(hγ) − J formed, LU, six solves (2n = 36)
    let j = DMatrix::from_fn(2 * n, 2 * n, |a, b| ((a * 7 + b * 3) % 11) as f64 - 5.0);
    let rhs = nalgebra::DVector::from_element(2 * n, 1.0);
    grp.bench_function("lu_and_six_solves", |b| {
        b.iter(|| {
            let mut g = -&j;
            for i in 0..2 * n {
                g[(i, i)] += 4000.0;
            }
            let lu = g.lu();
            let mut x = rhs.clone();
            for _ in 0..6 {
                lu.solve_mut(&mut x);
            }
            black_box(x)
        })
    });
    grp.finish();
}

/// The integration alone (`sim::simulate`, no post-processing of the run's
/// samples), free torso.
fn sim_only(c: &mut Criterion) {
    let e = engine(EngineKind::Generated, TailKind::Usrt, BaseMode::Exact);
    let model = e.model();
    let s = spec(false);
    let plan = Plan::new(&s, model).unwrap();
    let q0 = passive_equilibrium(e.as_ref(), &model.initial_q(&vec![0.0; model.n() - 6])).unwrap();
    let qd0 = vec![0.0; q0.len()];
    let u0: Vec<f64> = static_inputs(e.as_ref(), &q0)
        .unwrap()
        .iter()
        .copied()
        .collect();
    let times = quadtail::sim::sample_times(s.duration, 0.002);
    let mut grp = c.benchmark_group("stiff/e4_usrt_sim_only");
    grp.sample_size(10)
        .measurement_time(Duration::from_secs(8))
        .warm_up_time(Duration::from_secs(1));
    for (name, o) in [
        ("dopri5", OdeOptions::default()),
        ("rodas4", opts(Integrator::Rodas4, 1e-6, 1e-8)),
        ("rodas4_rtol1e-5", opts(Integrator::Rodas4, 1e-5, 1e-7)),
    ] {
        grp.bench_function(name, |b| {
            b.iter(|| {
                let mut law = tail_law(e.as_ref(), u0.clone(), &plan).unwrap();
                quadtail::sim::simulate(e.as_ref(), &q0, &qd0, law.as_mut(), &times, &o).unwrap()
            })
        });
    }
    grp.finish();
}

/// Forwards to an engine and clocks its forward dynamics and derivatives,
/// so that a run's time splits into right-hand sides, Jacobians and the rest.
struct Clocked<'a> {
    inner: &'a dyn Engine,
    rhs: Cell<Duration>,
    derivatives: Cell<Duration>,
}

impl Engine for Clocked<'_> {
    fn model(&self) -> &Model {
        self.inner.model()
    }
    fn mode(&self) -> BaseMode {
        self.inner.mode()
    }
    fn name(&self) -> &'static str {
        self.inner.name()
    }
    fn inverse_dynamics(&self, q: &[f64], qd: &[f64], qdd: &[f64]) -> DVector<f64> {
        self.inner.inverse_dynamics(q, qd, qdd)
    }
    fn mass_matrix(&self, q: &[f64]) -> DMatrix<f64> {
        self.inner.mass_matrix(q)
    }
    fn bias(&self, q: &[f64], qd: &[f64]) -> DVector<f64> {
        self.inner.bias(q, qd)
    }
    fn actuation(&self, q: &[f64]) -> DMatrix<f64> {
        self.inner.actuation(q)
    }
    fn leg_angles(&self, q: &[f64]) -> Vec<f64> {
        self.inner.leg_angles(q)
    }
    fn check_state(&self, q: &[f64], qd: &[f64]) -> Result<(), ModelError> {
        self.inner.check_state(q, qd)
    }
    fn forward_dynamics(
        &self,
        q: &[f64],
        qd: &[f64],
        u: &[f64],
        qdd: &mut [f64],
    ) -> Result<(), ModelError> {
        let t = Instant::now();
        let r = self.inner.forward_dynamics(q, qd, u, qdd);
        self.rhs.set(self.rhs.get() + t.elapsed());
        r
    }
    fn tail_dynamics(
        &self,
        q: &[f64],
        qd: &[f64],
        u: &[f64],
        qdd: &mut [f64],
    ) -> Result<(), ModelError> {
        self.inner.tail_dynamics(q, qd, u, qdd)
    }
    fn inverse_dynamics_derivatives(
        &self,
        q: &[f64],
        qd: &[f64],
        qdd: &[f64],
    ) -> Result<(Jacobian, Jacobian), ModelError> {
        self.inner.inverse_dynamics_derivatives(q, qd, qdd)
    }
    fn forward_dynamics_derivatives(
        &self,
        q: &[f64],
        qd: &[f64],
        u: &[f64],
    ) -> Result<ForwardDerivatives, ModelError> {
        let t = Instant::now();
        let r = self.inner.forward_dynamics_derivatives(q, qd, u);
        self.derivatives.set(self.derivatives.get() + t.elapsed());
        r
    }
    fn forward_dynamics_parameter_derivatives(
        &self,
        q: &[f64],
        qd: &[f64],
        u: &[f64],
    ) -> Result<Jacobian, ModelError> {
        self.inner.forward_dynamics_parameter_derivatives(q, qd, u)
    }
}

/// Where a free-torso run's time goes, and what it would be with a
/// Jacobian (∂q̈/∂(q, q̇, u)) costing 3 forward dynamics (printed, not timed
/// by criterion; best of 5).
fn attribution(_c: &mut Criterion) {
    let g = engine(EngineKind::Generated, TailKind::Usrt, BaseMode::Exact);
    let s = spec(false);
    for (name, o) in [
        ("dopri5", OdeOptions::default()),
        ("rodas4", opts(Integrator::Rodas4, 1e-6, 1e-8)),
        ("rodas4 rtol 1e-5", opts(Integrator::Rodas4, 1e-5, 1e-7)),
    ] {
        let mut best: Option<(f64, f64, f64, quadtail::ode::Stats)> = None;
        for _ in 0..5 {
            let e = Clocked {
                inner: g.as_ref(),
                rhs: Cell::new(Duration::ZERO),
                derivatives: Cell::new(Duration::ZERO),
            };
            let t = Instant::now();
            let r = run_with(&s, &e, &o).unwrap();
            let total = t.elapsed().as_secs_f64();
            let (fd, d) = (e.rhs.get().as_secs_f64(), e.derivatives.get().as_secs_f64());
            if best.as_ref().is_none_or(|b| total < b.0) {
                best = Some((total, fd, d, r.stats));
            }
        }
        let (total, fd, d, st) = best.unwrap();
        // the forward dynamics' cost per right-hand side of this run (the
        // statics before the run add a few calls: an upper bound)
        let per_fd = fd / st.rhs_evals.max(1) as f64;
        let projected = total - d + 3.0 * per_fd * st.jacobian_evals as f64;
        eprintln!(
            "attribution {name}: {:.1} ms total, forward dynamics {:.1} ms ({:.2} µs per call), \
             derivatives {:.1} ms ({} calls, {:.0} µs each = {:.0} forward dynamics); \
             with derivatives at 3 forward dynamics: {:.1} ms",
            total * 1e3,
            fd * 1e3,
            per_fd * 1e6,
            d * 1e3,
            st.jacobian_evals,
            d / st.jacobian_evals.max(1) as f64 * 1e6,
            d / st.jacobian_evals.max(1) as f64 / per_fd,
            projected * 1e3
        );
    }
}

criterion_group!(benches, attribution, integrators, jacobian_cost, sim_only);
criterion_main!(benches);
