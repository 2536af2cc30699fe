//! The stiff integrator (RODAS4, `quadtail::stiff`): accuracy against exact
//! solutions and tight DOPRI5 references on stiff test problems, and on E4's
//! USRT runs against a tight-tolerance run, with the work it saves.

use nalgebra::DMatrix;
use quadtail::generated::EngineKind;
use quadtail::ode::{self, from_fn, Integrator, OdeOptions, Stats};
use quadtail::stiff::{self, from_fns};
use quadtail_model::{BaseMode, Model};
use quadtail_study::experiments::{run_with, Experiment, RunResult, RunSpec, Variant};
use std::convert::Infallible;
use std::path::Path;

fn opts(integrator: Integrator, rtol: f64, atol: f64) -> OdeOptions {
    OdeOptions {
        rtol,
        atol,
        integrator,
        ..OdeOptions::default()
    }
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn stiff_linear_system_matches_its_exact_solution() {
    // y' = A y, A = V diag(-1, -10, -1e4, -1e5) V⁻¹ with V = I + an upper
    // triangle, so the fast modes couple into every component
    let lam = [-1.0, -10.0, -1e4, -1e5];
    let v = DMatrix::from_fn(4, 4, |i, j| {
        if i == j {
            1.0
        } else if j > i {
            0.5
        } else {
            0.0
        }
    });
    let vi = v.clone().try_inverse().unwrap();
    let a = &v * DMatrix::from_diagonal(&nalgebra::DVector::from_row_slice(&lam)) * &vi;
    let exact = |t: f64| {
        let e = DMatrix::from_diagonal(&nalgebra::DVector::from_iterator(
            4,
            lam.iter().map(|l| (l * t).exp()),
        ));
        &v * e * &vi * nalgebra::DVector::from_element(4, 1.0)
    };
    let (a1, a2) = (a.clone(), a.clone());
    let mut sys = from_fns(
        4,
        move |_t, y: &[f64], dy: &mut [f64]| {
            let r = &a1 * nalgebra::DVector::from_column_slice(y);
            dy.copy_from_slice(r.as_slice());
            Ok::<(), Infallible>(())
        },
        move |_t, _y: &[f64], j: &mut DMatrix<f64>, dt: &mut [f64]| {
            j.copy_from(&a2);
            dt.fill(0.0);
            Ok(())
        },
    );
    let t_out = [0.001, 0.1, 1.0, 3.0];
    for rtol in [1e-6, 1e-9] {
        let sol = stiff::solve(
            &mut sys,
            0.0,
            &[1.0; 4],
            &t_out,
            &opts(Integrator::Rodas4, rtol, rtol * 1e-2),
        )
        .unwrap();
        let mut worst: f64 = 0.0;
        for (k, &t) in t_out.iter().enumerate() {
            let x = exact(t);
            worst = worst.max(max_abs_diff(sol.state(k).unwrap(), x.as_slice()));
        }
        eprintln!("linear, rtol {rtol:e}: max err {worst:e}, {:?}", sol.stats);
        assert!(worst < 20.0 * rtol, "rtol {rtol:e}: err {worst:e}");
        // DOPRI5 is held at h < 3.3e-5 by the -1e5 mode: over 3 s that is
        // ≥ 90 000 steps whatever the tolerance
        assert!(sol.stats.accepted_steps < 2_000, "{:?}", sol.stats);
    }
}

/// Van der Pol in HNW II's scaling, `y1' = y2`, `y2' = ((1 − y1²) y2 − y1)/ε`.
const EPS: f64 = 1e-5;
fn van_der_pol_rhs(y: &[f64], dy: &mut [f64]) {
    dy[0] = y[1];
    dy[1] = ((1.0 - y[0] * y[0]) * y[1] - y[0]) / EPS;
}

#[test]
fn van_der_pol_matches_a_tight_dopri5_reference() {
    // two relaxation jumps in [0, 2]; between them DOPRI5 is held at
    // h ≈ 3.3 ε/|1 − y1²| by the slow manifold's fast attraction
    let t_out: Vec<f64> = (1..=20).map(|k| 0.1 * k as f64).collect();
    let y0 = [2.0, -0.66];
    let dopri = |rtol: f64| {
        ode::solve(
            &mut from_fn(2, |_t, y: &[f64], dy: &mut [f64]| {
                van_der_pol_rhs(y, dy);
                Ok::<(), Infallible>(())
            }),
            0.0,
            &y0,
            &t_out,
            &opts(Integrator::Dopri5, rtol, rtol),
        )
        .unwrap()
    };
    let reference = dopri(1e-12);
    let same_tol = dopri(1e-7);
    let mut sys = from_fns(
        2,
        |_t, y: &[f64], dy: &mut [f64]| {
            van_der_pol_rhs(y, dy);
            Ok::<(), Infallible>(())
        },
        |_t, y: &[f64], j: &mut DMatrix<f64>, dt: &mut [f64]| {
            j[(0, 0)] = 0.0;
            j[(0, 1)] = 1.0;
            j[(1, 0)] = (-2.0 * y[0] * y[1] - 1.0) / EPS;
            j[(1, 1)] = (1.0 - y[0] * y[0]) / EPS;
            dt.fill(0.0);
            Ok(())
        },
    );
    let sol = stiff::solve(
        &mut sys,
        0.0,
        &y0,
        &t_out,
        &opts(Integrator::Rodas4, 1e-7, 1e-7),
    )
    .unwrap();
    // relative to the size of the state (y2 reaches ~1/ε in a jump)
    let worst = (0..t_out.len())
        .flat_map(|k| {
            let (a, b) = (sol.state(k).unwrap(), reference.state(k).unwrap());
            (0..2).map(move |i| (a[i] - b[i]).abs() / (1.0 + b[i].abs()))
        })
        .fold(0.0, f64::max);
    eprintln!(
        "van der pol: max rel err {worst:e}; rodas4 {:?}; dopri5 same tol {:?}; reference {:?}",
        sol.stats, same_tol.stats, reference.stats
    );
    assert!(worst < 1e-5, "max rel err {worst:e}");
    assert!(sol.stats.rhs_evals * 3 < same_tol.stats.rhs_evals);
}

fn robertson_rhs(y: &[f64], dy: &mut [f64]) {
    dy[0] = -0.04 * y[0] + 1e4 * y[1] * y[2];
    dy[2] = 3e7 * y[1] * y[1];
    dy[1] = -dy[0] - dy[2];
}

#[test]
fn robertson_matches_a_tight_dopri5_reference_with_far_less_work() {
    let t_out = [0.4, 4.0, 40.0];
    let y0 = [1.0, 0.0, 0.0];
    let reference = ode::solve(
        &mut from_fn(3, |_t, y: &[f64], dy: &mut [f64]| {
            robertson_rhs(y, dy);
            Ok::<(), Infallible>(())
        }),
        0.0,
        &y0,
        &t_out,
        &opts(Integrator::Dopri5, 1e-10, 1e-14),
    )
    .unwrap();
    let mut sys = from_fns(
        3,
        |_t, y: &[f64], dy: &mut [f64]| {
            robertson_rhs(y, dy);
            Ok::<(), Infallible>(())
        },
        |_t, y: &[f64], j: &mut DMatrix<f64>, dt: &mut [f64]| {
            let r = [[-0.04, 1e4 * y[2], 1e4 * y[1]], [0.0, 6e7 * y[1], 0.0]];
            for c in 0..3 {
                j[(0, c)] = r[0][c];
                j[(2, c)] = r[1][c];
                j[(1, c)] = -r[0][c] - r[1][c];
            }
            dt.fill(0.0);
            Ok(())
        },
    );
    let sol = stiff::solve(
        &mut sys,
        0.0,
        &y0,
        &t_out,
        &opts(Integrator::Rodas4, 1e-8, 1e-14),
    )
    .unwrap();
    for (k, t) in t_out.iter().enumerate() {
        let (a, b) = (sol.state(k).unwrap(), reference.state(k).unwrap());
        for i in 0..3 {
            let rel = (a[i] - b[i]).abs() / b[i].abs();
            assert!(
                rel < 1e-5,
                "t = {t}, y{}: {} vs {} (rel {rel:e})",
                i + 1,
                a[i],
                b[i]
            );
        }
    }
    eprintln!(
        "robertson: rodas4 {:?}; dopri5 reference {:?}",
        sol.stats, reference.stats
    );
    // DOPRI5 is held at h ≈ 1e-3 by the fast reaction whatever its tolerance
    assert!(sol.stats.rhs_evals * 30 < reference.stats.rhs_evals);
}

fn e4(fixed_torso: bool) -> RunSpec {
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

fn e4_run(spec: &RunSpec, o: &OdeOptions) -> RunResult {
    let e = EngineKind::Generated
        .build(Model::builtin(spec.variant.tail()), spec.mode)
        .unwrap();
    let r = run_with(spec, e.as_ref(), o).unwrap();
    assert!(r.completed(), "{}: {:?}", spec.id(), r.failure);
    r
}

fn final_state(r: &RunResult) -> Vec<f64> {
    let (q, qd) = (r.q.last().unwrap(), r.qd.last().unwrap());
    q.iter().chain(qd).copied().collect()
}

/// RHS evaluations plus each Jacobian at `jac_cost` evaluations.
fn work(s: &Stats, jac_cost: usize) -> usize {
    s.rhs_evals + jac_cost * s.jacobian_evals
}

#[test]
fn e4_usrt_rodas4_matches_a_tight_run_with_a_fifth_of_the_work() {
    let spec = e4(false);
    let tight = e4_run(&spec, &opts(Integrator::Dopri5, 1e-10, 1e-12));
    let dopri = e4_run(&spec, &OdeOptions::default());
    let rodas = e4_run(&spec, &opts(Integrator::Rodas4, 1e-6, 1e-8));
    let (x, d, r) = (
        final_state(&tight),
        final_state(&dopri),
        final_state(&rodas),
    );
    eprintln!(
        "e4 usrt 0.3 s: |dopri5 − tight| = {:e}, |rodas4 − tight| = {:e}\n  tight {:?}\n  dopri5 {:?}\n  rodas4 {:?}",
        max_abs_diff(&d, &x),
        max_abs_diff(&r, &x),
        tight.stats,
        dopri.stats,
        rodas.stats
    );
    assert!(max_abs_diff(&r, &x) < 1e-6);
    // every sample, not only the end (the Hermite output between steps)
    let worst = (0..tight.t.len())
        .map(|k| max_abs_diff(&rodas.q[k], &tight.q[k]))
        .fold(0.0, f64::max);
    eprintln!("  samples: max |q_rodas4 − q_tight| = {worst:e}");
    assert!(worst < 1e-5);
    assert!(5 * work(&rodas.stats, 3) < dopri.stats.rhs_evals);
}

#[test]
fn e4_usrt_held_torso_rodas4_matches_a_tight_run() {
    let spec = e4(true);
    let tight = e4_run(&spec, &opts(Integrator::Dopri5, 1e-10, 1e-12));
    let dopri = e4_run(&spec, &OdeOptions::default());
    let rodas = e4_run(&spec, &opts(Integrator::Rodas4, 1e-6, 1e-8));
    let (x, d, r) = (
        final_state(&tight),
        final_state(&dopri),
        final_state(&rodas),
    );
    eprintln!(
        "e4 usrt 1.2 s held: |dopri5 − tight| = {:e}, |rodas4 − tight| = {:e}\n  tight {:?}\n  dopri5 {:?}\n  rodas4 {:?}",
        max_abs_diff(&d, &x),
        max_abs_diff(&r, &x),
        tight.stats,
        dopri.stats,
        rodas.stats
    );
    assert!(max_abs_diff(&r, &x) < 1e-6);
    assert!(5 * work(&rodas.stats, 3) < dopri.stats.rhs_evals);
}

#[test]
fn scenario_integrator_key_is_parsed_and_checked() {
    use quadtail::scenario::Scenario;
    let base = "tail = \"pendulum\"\nduration = 0.3\nsample = 0.01\n";
    let p = Path::new("runs/s.toml");
    let default = Scenario::parse(base, p).unwrap();
    assert_eq!(default.opts.integrator, Integrator::Dopri5);
    for (word, want) in [
        ("dopri5", Integrator::Dopri5),
        ("rodas4", Integrator::Rodas4),
    ] {
        let sc = Scenario::parse(&format!("{base}integrator = \"{word}\"\n"), p).unwrap();
        assert_eq!(sc.opts.integrator, want);
    }
    let err = |text: String| Scenario::parse(&text, p).unwrap_err().to_string();
    let e = err(format!("{base}integrator = \"rk4\"\n"));
    assert_eq!(
        e,
        "runs/s.toml: integrator = \"rk4\": must be one of \"dopri5\", \"rodas4\""
    );
    // names are exact: no case folding, no padding
    assert!(err(format!("{base}integrator = \"RODAS4\"\n")).contains("integrator = \"RODAS4\""));
    assert!(err(format!("{base}integrator = \"\"\n")).contains("must be one of"));
    let e = err(format!("{base}integrator = 4\n"));
    assert!(
        e.starts_with("runs/s.toml: ") && e.contains("integrator"),
        "{e}"
    );
    assert_eq!(e.lines().count(), 1, "{e}");
}

#[test]
fn usrt_track_scenario_runs_on_rodas4_and_matches_a_tight_dopri5_run() {
    use quadtail::control::tail_law;
    use quadtail::scenario::Scenario;
    use quadtail::sim::{sample_times, simulate};
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/usrt-track.toml");
    let sc = Scenario::read(&path).unwrap();
    assert_eq!(sc.opts.integrator, Integrator::Rodas4);
    let e = EngineKind::Generated
        .build(sc.model.clone(), sc.mode)
        .unwrap();
    let u = sc.constant_inputs(e.as_ref()).unwrap();
    let q0 = sc.q0();
    let qd0 = vec![0.0; q0.len()];
    let times = sample_times(sc.duration, sc.sample);
    let go = |o: &OdeOptions| {
        let track = sc.track.as_ref().unwrap();
        let mut law = tail_law(e.as_ref(), u.clone(), track).unwrap();
        simulate(e.as_ref(), &q0, &qd0, law.as_mut(), &times, o).unwrap()
    };
    let rodas = go(&sc.opts);
    let tight = go(&OdeOptions {
        rtol: 1e-10,
        atol: 1e-12,
        ..OdeOptions::default()
    });
    let dopri = go(&OdeOptions::default());
    let end = |tr: &quadtail::sim::Trajectory| -> Vec<f64> {
        tr.q.last()
            .unwrap()
            .iter()
            .chain(tr.qd.last().unwrap())
            .copied()
            .collect()
    };
    let dev = max_abs_diff(&end(&rodas), &end(&tight));
    eprintln!(
        "usrt-track.toml: |rodas4 − tight| = {dev:e}; rodas4 {:?}; dopri5 {:?}",
        rodas.stats, dopri.stats
    );
    assert!(rodas.stats.jacobian_evals > 0, "the key reached the solver");
    assert!(dev < 1e-6, "{dev:e}");
    assert!(5 * work(&rodas.stats, 3) < dopri.stats.rhs_evals);
}

#[test]
fn usrt_cable_law_jacobian_equals_central_differences_over_every_coordinate() {
    // the law's own Jacobian skips the torso columns and is one-sided in q
    // (see UsrtCableLaw::input_jacobian); here against central differences
    // of `inputs` over all of (q, q̇, t), at states along E4's run, both modes
    use quadtail::control::tail_law;
    use quadtail::sim::input_differences;
    use quadtail::statics::{passive_equilibrium, static_inputs};
    use quadtail_study::experiments::Plan;
    for mode in [BaseMode::Exact, BaseMode::Paper] {
        let spec = RunSpec { mode, ..e4(false) };
        let e = EngineKind::Generated
            .build(Model::builtin(spec.variant.tail()), mode)
            .unwrap();
        let model = e.model();
        let plan = Plan::new(&spec, model).unwrap();
        let q0 =
            passive_equilibrium(e.as_ref(), &model.initial_q(&vec![0.0; model.n() - 6])).unwrap();
        let u0: Vec<f64> = static_inputs(e.as_ref(), &q0)
            .unwrap()
            .iter()
            .copied()
            .collect();
        let mut law = tail_law(e.as_ref(), u0, &plan).unwrap();
        let r = run_with(&spec, e.as_ref(), &OdeOptions::default()).unwrap();
        let (n, p) = (model.n(), model.n_inputs());
        let mut worst: f64 = 0.0;
        for k in (5..r.t.len()).step_by(10) {
            let (t, q, qd) = (r.t[k], &r.q[k], &r.qd[k]);
            let mut a = (DMatrix::zeros(p, n), DMatrix::zeros(p, n), vec![0.0; p]);
            let mut b = a.clone();
            law.input_jacobian(t, q, qd, &mut a.0, &mut a.1, &mut a.2);
            input_differences(law.as_mut(), t, q, qd, &mut b.0, &mut b.1, &mut b.2);
            for (x, y) in [(&a.0, &b.0), (&a.1, &b.1)] {
                let scale = y.amax().max(1.0);
                worst = worst.max((x - y).amax() / scale);
            }
            let scale = b.2.iter().fold(1.0f64, |m, v| m.max(v.abs()));
            worst = worst.max(max_abs_diff(&a.2, &b.2) / scale);
        }
        eprintln!("{mode}: cable law Jacobian vs central differences: {worst:e}");
        assert!(worst < 1e-6, "{mode}: {worst:e}");
    }
}
