//! Exact derivatives of the reference model by forward-mode duals
//! (`quadtail_model::Dual`): ∂τ/∂q and ∂τ/∂q̇ of the inverse dynamics equal
//! central finite differences of the `f64` reference to 1e-6 (relative,
//! absolute near zero) at 1 000 random states per tail and base mode.

use quadtail_model::dual::{jacobian, Dual};
use quadtail_model::{BaseMode, Model};
use quadtail_tests::{random_state, rng, TAILS};

const STATES: usize = 1_000;
const TOL: f64 = 1e-6;
/// Directions per dual pass.
const D: usize = 8;

/// Central differences of `f` at `x`, column j along `x_j`.
fn central(x: &[f64], f: impl Fn(&[f64]) -> Vec<f64>) -> Vec<Vec<f64>> {
    let cols: Vec<Vec<f64>> = (0..x.len())
        .map(|j| {
            let h = 1e-6 * x[j].abs().max(1.0);
            let (mut a, mut b) = (x.to_vec(), x.to_vec());
            a[j] += h;
            b[j] -= h;
            let (fa, fb) = (f(&a), f(&b));
            fa.iter().zip(&fb).map(|(p, m)| (p - m) / (2.0 * h)).collect()
        })
        .collect();
    (0..cols[0].len())
        .map(|i| cols.iter().map(|c| c[i]).collect())
        .collect()
}

/// Largest `|a − b| / max(1, |b|)`.
fn err(a: &[Vec<f64>], b: &[Vec<f64>]) -> f64 {
    (a.iter().flatten().zip(b.iter().flatten()))
        .map(|(x, y)| (x - y).abs() / y.abs().max(1.0))
        .fold(0.0, f64::max)
}

fn lift(x: &[f64]) -> Vec<Dual<D>> {
    x.iter().map(|&v| Dual::constant(v)).collect()
}

#[test]
fn inverse_dynamics_derivatives_equal_central_differences() {
    for (t, kind) in TAILS.into_iter().enumerate() {
        let model = Model::builtin(kind);
        for mode in [BaseMode::Exact, BaseMode::Paper] {
            let mut rand = rng(700 + t as u64);
            let mut worst = 0.0f64;
            for i in 0..STATES {
                let (q, qd, qdd) = random_state(&model, &mut rand);
                let (tau, dq) = jacobian::<D>(&q, |q| {
                    model.inverse_dynamics(mode, q, &lift(&qd), &lift(&qdd))
                });
                let (_, dqd) = jacobian::<D>(&qd, |qd| {
                    model.inverse_dynamics(mode, &lift(&q), qd, &lift(&qdd))
                });
                assert_eq!(tau, model.inverse_dynamics(mode, &q, &qd, &qdd), "values");
                let fq = central(&q, |q| model.inverse_dynamics(mode, q, &qd, &qdd));
                let fqd = central(&qd, |qd| model.inverse_dynamics(mode, &q, qd, &qdd));
                let e = err(&dq, &fq).max(err(&dqd, &fqd));
                assert!(e <= TOL, "{kind} {mode} state {i}: error {e:.2e}\nq = {q:?}");
                worst = worst.max(e);
            }
            println!("{kind} {mode}: worst error {worst:.2e} over {STATES} states");
        }
    }
}
