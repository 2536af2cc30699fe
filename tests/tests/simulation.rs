//! Forward simulation: energy conservation of passive runs, rest under static
//! inputs, and the errors of a run that leaves the legs' workspace.

use nalgebra::DMatrix;
use quadtail::ode::OdeOptions;
use quadtail::sim::{sample_times, simulate, Constant, Trajectory};
use quadtail::statics::static_inputs;
use quadtail::{Engine, Reference};
use quadtail_model::{BaseMode, Model, TailKind, TailParams};
use quadtail_tests::{oracle, undamped, TAILS};

/// The generalized coordinate each constant input does work on: leg angles,
/// then PT θ_t; R3 α and links·R_cbl·β; USRT −(cable length).
fn input_coordinates(model: &Model, q: &[f64]) -> Vec<f64> {
    let mut c = model.leg_angles(q);
    let qt = &q[6..];
    match &model.file.tail {
        TailParams::Pendulum(_) => c.extend_from_slice(qt),
        TailParams::R3(r) => {
            c.push(qt[0]);
            c.extend(
                qt[1..]
                    .iter()
                    .map(|b| b * r.links_per_segment as f64 * r.cable_radius),
            );
        }
        TailParams::Usrt(u) => {
            let z = vec![0.0; q.len()];
            let k = model.kinematics(q, &z, &z);
            c.extend(u.cable_lengths(&k.tail).iter().map(|l| -l));
        }
    }
    c
}

/// `T + V − W`, W the work of the constant inputs since t = 0.
fn total_energy(e: &Reference, u: &[f64], q0: &[f64], q: &[f64], qd: &[f64]) -> f64 {
    let n = q.len();
    let m = DMatrix::from_row_slice(n, n, &e.model.mass_matrix(e.mode, q));
    let v = nalgebra::DVector::from_column_slice(qd);
    let kinetic = 0.5 * v.dot(&(m * &v));
    let (c, c0) = (
        input_coordinates(&e.model, q),
        input_coordinates(&e.model, q0),
    );
    let work: f64 = u
        .iter()
        .zip(c.iter().zip(&c0))
        .map(|(u, (c, c0))| u * (c - c0))
        .sum();
    kinetic + oracle::potential(&e.model, q) - work
}

fn passive_run(kind: TailKind, mode: BaseMode) -> (Reference, Vec<f64>, Trajectory) {
    let e = Reference::new(undamped(kind), mode);
    let tail0: Vec<f64> = (0..e.model.n() - 6)
        .map(|k| 0.15 * (1.0 + k as f64).sin())
        .collect();
    let q0 = e.model.initial_q(&tail0);
    let mut u: Vec<f64> = static_inputs(&e, &q0).unwrap().iter().copied().collect();
    if kind == TailKind::Usrt {
        u[12..].copy_from_slice(&[2.0, 1.0, 0.5, 1.5, 0.0, 1.0]); // taut cables, constant
    }
    // perturb the tail inputs so that the run is not an equilibrium
    for x in u[12..].iter_mut() {
        *x *= 1.1;
    }
    let opts = OdeOptions {
        rtol: 1e-11,
        atol: 1e-13,
        ..Default::default()
    };
    let qd0 = vec![0.0; q0.len()];
    let tr = simulate(
        &e,
        &q0,
        &qd0,
        &mut Constant(u.clone()),
        &sample_times(0.3, 0.01),
        &opts,
    )
    .unwrap();
    (e, u, tr)
}

/// The largest |H(t) − H(0)| of a passive run, with H(0) and the run.
fn energy_drift(kind: TailKind, mode: BaseMode) -> (f64, f64, Trajectory) {
    let (e, u, tr) = passive_run(kind, mode);
    let q0 = &tr.q[0];
    let h0 = total_energy(&e, &u, q0, q0, &tr.qd[0]);
    let drift =
        tr.q.iter()
            .zip(&tr.qd)
            .map(|(q, qd)| (total_energy(&e, &u, q0, q, qd) - h0).abs())
            .fold(0.0, f64::max);
    (drift, h0, tr)
}

#[test]
fn exact_mode_conserves_energy_of_passive_runs() {
    for kind in TAILS {
        let (drift, h0, tr) = energy_drift(kind, BaseMode::Exact);
        let last = tr.q.last().unwrap();
        let moved = last[3..6]
            .iter()
            .map(|x| x * x)
            .sum::<f64>()
            .sqrt()
            .to_degrees();
        println!(
            "{kind} exact: energy drift {:.2e} relative ({drift:.2e} J of {h0:.3} J), torso turned {moved:.2}°",
            drift / h0.abs()
        );
        assert!(
            drift / h0.abs() < 1e-11,
            "{kind}: drift {drift:e} J of {h0} J"
        );
        assert!(
            moved > 0.01,
            "{kind}: the run must move the torso to mean something"
        );
    }
}

#[test]
fn paper_mode_energy_drift_is_reported_and_exceeds_exact_mode() {
    // ω = φ̇ (Eq. 5–6) is not the torso's angular velocity away from φ = 0,
    // so the Paper mode is not conservative: it drifts, Exact does not.
    for kind in TAILS {
        let (drift, h0, _) = energy_drift(kind, BaseMode::Paper);
        let (exact, _, _) = energy_drift(kind, BaseMode::Exact);
        println!(
            "{kind} paper: energy drift {:.2e} relative ({drift:.2e} J)",
            drift / h0.abs()
        );
        assert!(
            drift > 1e3 * exact.max(1e-16 * h0.abs()),
            "{kind}: paper {drift:e} vs exact {exact:e}"
        );
    }
}

#[test]
fn static_inputs_keep_pendulum_and_r3_at_rest() {
    for kind in [TailKind::Pendulum, TailKind::R3] {
        for mode in [BaseMode::Exact, BaseMode::Paper] {
            let e = Reference::new(Model::builtin(kind), mode);
            let q0 = e.model.initial_q(&vec![0.0; e.model.n() - 6]);
            let u: Vec<f64> = static_inputs(&e, &q0).unwrap().iter().copied().collect();
            let qd0 = vec![0.0; q0.len()];
            let tr = simulate(
                &e,
                &q0,
                &qd0,
                &mut Constant(u),
                &sample_times(0.3, 0.01),
                &OdeOptions::default(),
            )
            .unwrap();
            let moved =
                tr.q.iter()
                    .map(|q| (0..3).map(|k| (q[k] - q0[k]).powi(2)).sum::<f64>().sqrt())
                    .fold(0.0, f64::max);
            println!("{kind} {mode}: torso moved {moved:.2e} m");
            assert!(moved < 1e-14, "{kind} {mode}: torso moved {moved:e} m");
        }
    }
}

#[test]
fn leaving_the_workspace_is_an_error_with_the_time_and_the_partial_run() {
    let e = Reference::new(Model::builtin(TailKind::Pendulum), BaseMode::Exact);
    let q0 = e.model.initial_q(&[0.0, 0.0]);
    // no leg torques: the robot falls until a leg straightens or folds
    let u = vec![0.0; e.model.n_inputs()];
    let qd0 = vec![0.0; q0.len()];
    let err = simulate(
        &e,
        &q0,
        &qd0,
        &mut Constant(u),
        &sample_times(2.0, 0.01),
        &OdeOptions::default(),
    )
    .unwrap_err();
    let msg = err.to_string();
    println!("{msg}");
    let last = err.partial.q.last().unwrap();
    println!(
        "last q {last:?} legs {:?}",
        e.leg_angles(last)
            .iter()
            .map(|x| x.to_degrees())
            .collect::<Vec<_>>()
    );
    assert!(msg.contains("leg") && msg.contains("t = "), "{msg}");
    assert!(!err.partial.t.is_empty() && *err.partial.t.last().unwrap() < 2.0);
    assert!(err.partial.q.iter().flatten().all(|x| x.is_finite()));
}

#[test]
fn pendulum_gimbal_singularity_is_an_error_not_nan() {
    let e = Reference::new(Model::builtin(TailKind::Pendulum), BaseMode::Exact);
    let q = e.model.initial_q(&[0.0, std::f64::consts::FRAC_PI_2]);
    let z = vec![0.0; q.len()];
    let u = vec![0.0; e.model.n_inputs()];
    let r = quadtail::sim::forward_dynamics(&e, &q, &z, &u);
    assert!(r.is_err(), "got {r:?}");
    let _ = e.mass_matrix(&q);
}
