//! The generated engine's own forward dynamics (one generated call for M and
//! `A u − bias`, the base map applied in place, an in-place Cholesky) equals
//! the engine-independent default path (q-space M, A and bias, nalgebra's
//! Cholesky) to 1e-12 relative at random states, for every tail and both
//! base modes, and fails exactly where and how the default path fails.

use quadtail::engine::{default_forward_dynamics, default_tail_dynamics};
use quadtail::generated::Generated;
use quadtail::sim::{forward_dynamics, tail_dynamics};
use quadtail::Engine;
use quadtail_model::{BaseMode, Model, ModelError, TailKind};
use quadtail_tests::{random_state, rng, TAILS};
use rand::RngExt;

const STATES: usize = 300;
const TOL: f64 = 1e-12;
const MODES: [BaseMode; 2] = [BaseMode::Exact, BaseMode::Paper];

/// Largest `|a − b|` over the entries, relative to the largest `|b|`.
fn err(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    let scale = b.iter().fold(0.0f64, |s, x| s.max(x.abs()));
    assert!(scale > 0.0 && scale.is_finite(), "reference {b:?}");
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs() / scale)
        .fold(0.0, f64::max)
}

fn generated(kind: TailKind, mode: BaseMode) -> Generated {
    Generated::new(Model::builtin(kind), mode).unwrap()
}

/// `(engine's own, default)` forward dynamics at one state.
fn both(g: &Generated, q: &[f64], qd: &[f64], u: &[f64]) -> [Result<Vec<f64>, ModelError>; 2] {
    let n = q.len();
    let (mut a, mut b) = (vec![f64::NAN; n], vec![f64::NAN; n]);
    let ra = g.forward_dynamics(q, qd, u, &mut a).map(|()| a);
    let rb = default_forward_dynamics(g, q, qd, u, &mut b).map(|()| b);
    [ra, rb]
}

fn both_tail(g: &Generated, q: &[f64], qd: &[f64], u: &[f64]) -> [Result<Vec<f64>, ModelError>; 2] {
    let m = q.len() - 6;
    let (mut a, mut b) = (vec![f64::NAN; m], vec![f64::NAN; m]);
    let ra = g.tail_dynamics(q, qd, u, &mut a).map(|()| a);
    let rb = default_tail_dynamics(g, q, qd, u, &mut b).map(|()| b);
    [ra, rb]
}

fn agree(kind: TailKind, mode: BaseMode, seed: u64) {
    let g = generated(kind, mode);
    let model = Model::builtin(kind);
    let mut r = rng(seed);
    let (mut worst, mut worst_tail) = (0.0f64, 0.0f64);
    for i in 0..STATES {
        let (q, mut qd, _) = random_state(&model, &mut r);
        let u: Vec<f64> = (0..model.n_inputs())
            .map(|_| r.random_range(-5.0..5.0))
            .collect();
        let [a, b] = both(&g, &q, &qd, &u);
        let e = err(&a.unwrap(), &b.unwrap());
        assert!(
            e <= TOL,
            "{kind} {mode} state {i}: error {e:.2e}\nq = {q:?}"
        );
        worst = worst.max(e);
        // through sim's entry point too
        let s = forward_dynamics(&g, &q, &qd, &u).unwrap();
        let [a, _] = both(&g, &q, &qd, &u);
        assert_eq!(s.as_slice(), a.unwrap().as_slice());

        // the torso held: its rates 0 (as the simulator has them), and not
        if i % 2 == 0 {
            qd[..6].fill(0.0);
        }
        let [a, b] = both_tail(&g, &q, &qd, &u);
        let e = err(&a.unwrap(), &b.unwrap());
        assert!(
            e <= TOL,
            "{kind} {mode} state {i}, torso held: error {e:.2e}"
        );
        worst_tail = worst_tail.max(e);
        let s = tail_dynamics(&g, &q, &qd, &u).unwrap();
        let [a, _] = both_tail(&g, &q, &qd, &u);
        assert_eq!(s.as_slice(), a.unwrap().as_slice());
    }
    println!("{kind} {mode}: worst {worst:.2e}, torso held {worst_tail:.2e}");
}

#[test]
fn generated_forward_dynamics_equals_the_default_path_pendulum() {
    for (s, mode) in MODES.into_iter().enumerate() {
        agree(TailKind::Pendulum, mode, 600 + s as u64);
    }
}

#[test]
fn generated_forward_dynamics_equals_the_default_path_r3() {
    for (s, mode) in MODES.into_iter().enumerate() {
        agree(TailKind::R3, mode, 610 + s as u64);
    }
}

#[test]
fn generated_forward_dynamics_equals_the_default_path_usrt() {
    for (s, mode) in MODES.into_iter().enumerate() {
        agree(TailKind::Usrt, mode, 620 + s as u64);
    }
}

/// Both paths fail, with the same error.
fn same_error(what: &str, [a, b]: [Result<Vec<f64>, ModelError>; 2]) -> String {
    let (a, b) = (a.unwrap_err(), b.unwrap_err());
    assert_eq!(format!("{a:?}"), format!("{b:?}"), "{what}");
    a.to_string()
}

/// A state the model rejects: both paths give the state check's error, for
/// the whole system and the torso held.
#[test]
fn bad_states_fail_first_and_alike() {
    for kind in TAILS {
        for mode in MODES {
            let g = generated(kind, mode);
            let model = Model::builtin(kind);
            let (q, qd, _) = random_state(&model, &mut rng(630));
            let u = vec![0.0; model.n_inputs()];
            let mut nan = qd.clone();
            nan[7] = f64::NAN;
            let mut far = q.clone();
            far[2] += 1.0;
            let mut lock = q.clone();
            lock[4] = std::f64::consts::FRAC_PI_2;
            let cases = [
                (q.clone(), nan, "velocities q̇ is not finite"),
                (q[1..].to_vec(), qd.clone(), "the model needs"),
                (far, qd.clone(), "cannot reach its foot"),
                (lock, qd.clone(), "cannot reach its foot"),
            ];
            for (x, xd, want) in cases {
                let what = format!("{kind} {mode}: {want}");
                let check = model.check_state(mode, &x, &xd).unwrap_err().to_string();
                assert!(check.contains(want), "{what}: {check}");
                assert_eq!(same_error(&what, both(&g, &x, &xd, &u)), check);
                assert_eq!(same_error(&what, both_tail(&g, &x, &xd, &u)), check);
            }
        }
    }
}

#[test]
fn the_singular_pendulum_joint_fails_alike() {
    for mode in MODES {
        let g = generated(TailKind::Pendulum, mode);
        let q = g.model().initial_q(&[0.3, std::f64::consts::FRAC_PI_2]);
        let z = vec![0.0; q.len()];
        let u = vec![0.0; g.model().n_inputs()];
        let msg = same_error("pendulum", both(&g, &q, &z, &u));
        assert!(
            msg.contains("mass matrix is singular to round-off"),
            "{msg}"
        );
        let msg = same_error("pendulum, torso held", both_tail(&g, &q, &z, &u));
        assert!(
            msg.contains("mass matrix is singular to round-off"),
            "{msg}"
        );
    }
}

/// The torso raised until a knee is straight to `1e-7` rad but the feet are
/// still in reach: M is singular to round-off and the leg is named.
#[test]
fn a_straight_leg_is_named_alike() {
    for kind in TAILS {
        for mode in MODES {
            let g = generated(kind, mode);
            let model = Model::builtin(kind);
            let q0 = model.initial_q(&vec![0.1; model.n() - 6]);
            let z = vec![0.0; q0.len()];
            let at = |dz: f64| {
                let mut q = q0.clone();
                q[2] += dz;
                q
            };
            let reach = |dz: f64| model.check_state(mode, &at(dz), &z).is_ok();
            let (mut lo, mut hi) = (0.0, 1.0);
            assert!(reach(lo) && !reach(hi));
            for _ in 0..200 {
                let mid = 0.5 * (lo + hi);
                if reach(mid) {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            let q = at(lo);
            let knees: Vec<f64> = g.leg_angles(&q).chunks(3).map(|l| l[2].sin()).collect();
            assert!(knees.iter().any(|s| s.abs() < 1e-6), "{knees:?}");
            let u = vec![0.0; model.n_inputs()];
            let msg = same_error(&format!("{kind} {mode}"), both(&g, &q, &z, &u));
            assert!(msg.starts_with("leg ") && msg.contains("straight"), "{msg}");
        }
    }
}
