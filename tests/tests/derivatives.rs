//! Exact derivatives of the reference model by forward-mode duals
//! (`quadtail_model::Dual`): ∂τ/∂q and ∂τ/∂q̇ of the inverse dynamics, and
//! ∂q̈/∂q, ∂q̈/∂q̇, ∂q̈/∂u of the forward dynamics, equal central finite
//! differences of the `f64` reference to 1e-6 (relative per entry for the
//! inverse dynamics, per row for the forward dynamics, absolute near zero)
//! at 1 000 random states per tail and base mode; M·∂q̈/∂u = A to 1e-12;
//! ∂τ/∂p (per entry) and ∂q̈/∂p (per row) w.r.t. every model-file parameter
//! at 200 states per tail.

use quadtail::{Engine, Reference};
use quadtail_model::{BaseMode, Model};
use quadtail_tests::{random_state, rng, TAILS};

const STATES: usize = 1_000;
const TOL: f64 = 1e-6;

/// Fourth-order central differences of `f` at `x`, column j along `x_j`
/// (`(−f₊₂ + 8f₊₁ − 8f₋₁ + f₋₂) / 12h`: the USRT's stiff tail has q̈ of 10⁴,
/// whose rounding a second-order step cannot resolve to 1e-6).
fn central(x: &[f64], f: impl Fn(&[f64]) -> Vec<f64>) -> Vec<Vec<f64>> {
    central_steps(x, |x| 1e-4 * x.abs().max(1.0), f)
}

/// [`central`] with the step `h(x_j)` along `x_j`.
fn central_steps(
    x: &[f64],
    step: impl Fn(f64) -> f64,
    f: impl Fn(&[f64]) -> Vec<f64>,
) -> Vec<Vec<f64>> {
    let cols: Vec<Vec<f64>> = (0..x.len())
        .map(|j| {
            let h = step(x[j]);
            let at = |k: f64| {
                let mut y = x.to_vec();
                y[j] += k * h;
                f(&y)
            };
            let (p2, p1, m1, m2) = (at(2.0), at(1.0), at(-1.0), at(-2.0));
            (0..p1.len())
                .map(|i| (-p2[i] + 8.0 * p1[i] - 8.0 * m1[i] + m2[i]) / (12.0 * h))
                .collect()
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

/// Largest `|a_ij − b_ij| / max(1, max_k |b_ik|)`: relative to the row's
/// scale. The USRT's q̈ reaches 5·10⁴ with rows of ∂q̈/∂q up to 10⁵, and a
/// difference quotient of such an output resolves a small entry of its row
/// only to a fraction of the row's scale (5e-6 absolute on an entry of 2.5
/// in a row of 10⁵, 4th-order steps), while the duals have no step.
fn row_err(a: &[Vec<f64>], b: &[Vec<f64>]) -> f64 {
    (a.iter().zip(b))
        .map(|(ra, rb)| {
            let scale = rb.iter().fold(1.0f64, |m, y| m.max(y.abs()));
            ra.iter()
                .zip(rb)
                .map(|(x, y)| (x - y).abs() / scale)
                .fold(0.0, f64::max)
        })
        .fold(0.0, f64::max)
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
                let (dq, dqd) = model.inverse_dynamics_derivatives(mode, &q, &qd, &qdd);
                let fq = central(&q, |q| model.inverse_dynamics(mode, q, &qd, &qdd));
                let fqd = central(&qd, |qd| model.inverse_dynamics(mode, &q, qd, &qdd));
                let e = err(&dq, &fq).max(err(&dqd, &fqd));
                assert!(
                    e <= TOL,
                    "{kind} {mode} state {i}: error {e:.2e}\nq = {q:?}"
                );
                worst = worst.max(e);
            }
            println!("{kind} {mode}: worst error {worst:.2e} over {STATES} states");
        }
    }
}

#[test]
fn forward_dynamics_derivatives_equal_central_differences() {
    for (t, kind) in TAILS.into_iter().enumerate() {
        let model = Model::builtin(kind);
        let (n, c) = (model.n(), model.n_inputs());
        for mode in [BaseMode::Exact, BaseMode::Paper] {
            let reference = Reference::new(model.clone(), mode);
            let mut rand = rng(710 + t as u64);
            let mut worst = 0.0f64;
            for i in 0..STATES {
                let (q, qd, _) = random_state(&model, &mut rand);
                let u: Vec<f64> = (0..c).map(|j| ((i + 3 * j) % 7) as f64 - 3.0).collect();
                let fd = |q: &[f64], qd: &[f64], u: &[f64]| {
                    let mut qdd = vec![0.0; n];
                    reference.forward_dynamics(q, qd, u, &mut qdd).unwrap();
                    qdd
                };
                let d = model
                    .forward_dynamics_derivatives(mode, &q, &qd, &u)
                    .unwrap();
                let e = [
                    row_err(&d.dqdd_dq, &central(&q, |q| fd(q, &qd, &u))),
                    row_err(&d.dqdd_dqd, &central(&qd, |qd| fd(&q, qd, &u))),
                    row_err(&d.dqdd_du, &central(&u, |u| fd(&q, &qd, u))),
                ]
                .into_iter()
                .fold(0.0, f64::max);
                assert!(
                    e <= TOL,
                    "{kind} {mode} state {i}: error {e:.2e}\nq = {q:?}"
                );
                worst = worst.max(e);
                // ∂q̈/∂u = M⁻¹A: M times it is A
                let m = model.mass_matrix(mode, &q);
                let a = model.actuation(mode, &q);
                for r in 0..n {
                    for j in 0..c {
                        let ma: f64 = (0..n).map(|k| m[r * n + k] * d.dqdd_du[k][j]).sum();
                        let want = a[r * c + j];
                        assert!(
                            (ma - want).abs() <= 1e-12 * want.abs().max(1.0),
                            "{ma} vs {want}"
                        );
                    }
                }
            }
            println!("{kind} {mode}: worst ∂q̈ error {worst:.2e} over {STATES} states");
        }
    }
}

/// ∂τ/∂p and ∂q̈/∂p w.r.t. every model-file parameter (the parametric
/// code's `p`).
#[test]
fn parameter_derivatives_equal_central_differences() {
    for (t, kind) in TAILS.into_iter().enumerate() {
        let model = Model::builtin(kind);
        let p0 = model.file.parameter_values();
        let mut rand = rng(720 + t as u64);
        let mut worst = 0.0f64;
        for i in 0..200 {
            let mode = [BaseMode::Exact, BaseMode::Paper][i % 2];
            let (q, qd, qdd) = random_state(&model, &mut rand);
            let dp = model.inverse_dynamics_parameter_derivatives(mode, &q, &qd, &qdd);
            let tau = |p: &[f64]| {
                let mut file = model.file.clone();
                assert!(file.set_parameters(p));
                Model::new(file).inverse_dynamics(mode, &q, &qd, &qdd)
            };
            let u: Vec<f64> = (0..model.n_inputs())
                .map(|j| ((i + j) % 5) as f64 - 2.0)
                .collect();
            let fp = model
                .forward_dynamics_parameter_derivatives(mode, &q, &qd, &u)
                .unwrap();
            let qdd_of = |p: &[f64]| {
                let mut file = model.file.clone();
                assert!(file.set_parameters(p));
                let mut qdd = vec![0.0; q.len()];
                let r = Reference::new(Model::new(file), mode);
                r.forward_dynamics(&q, &qd, &u, &mut qdd).unwrap();
                qdd
            };
            // steps of 1e-4 of a parameter, 1e-6 at least: a link's inertia
            // is 1e-4 kg·m², and q̈ is far from linear in it
            let h = |p: f64| 1e-4 * p.abs().max(1e-2);
            let e = err(&dp, &central_steps(&p0, h, tau))
                .max(row_err(&fp, &central_steps(&p0, h, qdd_of)));
            assert!(e <= TOL, "{kind} {mode} state {i}: error {e:.2e}");
            worst = worst.max(e);
        }
        println!(
            "{kind}: worst ∂τ/∂p, ∂q̈/∂p error {worst:.2e} over 200 states, {} parameters",
            p0.len()
        );
    }
}
