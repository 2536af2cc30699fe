//! The generated derivatives (`inverse_dynamics_derivatives`,
//! `actuation_derivatives`, mapped to q by the base mode) equal the dual
//! reference (`quadtail_model::Dual` through the model's own code): ∂τ/∂q,
//! ∂τ/∂q̇ to 1e-12 per entry (relative, absolute below 1), ∂q̈/∂q, ∂q̈/∂q̇,
//! ∂q̈/∂u to 1e-12 of their row's scale, at 1 000 random states per tail
//! and base mode, and at the USRT's joints at and near σ = 0 (the series
//! branch of x / sin x), and on 200 designs per tail within ±50 % of the
//! shipped parameters (the parametric flavour); ∂q̈/∂p at 100 states per
//! tail and mode and on those designs, to 1e-13 as the residual M makes of
//! the difference; M·∂q̈/∂u = A to 1e-12.

use quadtail::generated::Generated;
use quadtail::{Engine, Reference};
use quadtail_model::derivatives::Jacobian;
use quadtail_model::{BaseMode, Model, TailKind};
use quadtail_tests::{random_state, rng, TAILS};

const STATES: usize = 1_000;
const TOL: f64 = 1e-12;

/// Largest `|a − b| / max(1, |b|)`.
fn err(a: &Jacobian, b: &Jacobian) -> f64 {
    (a.iter().flatten().zip(b.iter().flatten()))
        .map(|(x, y)| (x - y).abs() / y.abs().max(1.0))
        .fold(0.0, f64::max)
}

/// Largest `|a_ij − b_ij| / max(1, max_k |b_ik|)`: q̈'s rows reach 10⁵ on
/// the USRT, and a solve with M rounds each entry to its row's scale.
fn row_err(a: &Jacobian, b: &Jacobian) -> f64 {
    (a.iter().zip(b))
        .map(|(ra, rb)| {
            let scale = rb.iter().fold(1.0f64, |m, y| m.max(y.abs()));
            (ra.iter().zip(rb))
                .map(|(x, y)| (x - y).abs() / scale)
                .fold(0.0, f64::max)
        })
        .fold(0.0, f64::max)
}

fn engines(kind: TailKind, mode: BaseMode) -> (Generated, Reference) {
    let model = Model::builtin(kind);
    let g = Generated::new(model.clone(), mode).unwrap();
    (g, Reference::new(model, mode))
}

/// The worst ID and FD errors of the generated engine at one state.
fn compare(g: &Generated, r: &Reference, q: &[f64], qd: &[f64], qdd: &[f64]) -> (f64, f64) {
    let (gq, gqd) = g.inverse_dynamics_derivatives(q, qd, qdd).unwrap();
    let (rq, rqd) = r.inverse_dynamics_derivatives(q, qd, qdd).unwrap();
    let id = err(&gq, &rq).max(err(&gqd, &rqd));
    // inputs that hold about the static pose, varied per state
    let u: Vec<f64> = (0..g.model().n_inputs())
        .map(|j| qdd[j % qdd.len()] * 0.1)
        .collect();
    let gf = g.forward_dynamics_derivatives(q, qd, &u).unwrap();
    let rf = r.forward_dynamics_derivatives(q, qd, &u).unwrap();
    let fd = row_err(&gf.dqdd_dq, &rf.dqdd_dq)
        .max(row_err(&gf.dqdd_dqd, &rf.dqdd_dqd))
        .max(row_err(&gf.dqdd_du, &rf.dqdd_du))
        .max(row_err(
            &[gf.qdd.clone()].to_vec(),
            &[rf.qdd.clone()].to_vec(),
        ));
    (id, fd)
}

fn random_states_agree(kind: TailKind, seed: u64) {
    for mode in [BaseMode::Exact, BaseMode::Paper] {
        let (g, r) = engines(kind, mode);
        let mut rand = rng(seed);
        let (mut worst_id, mut worst_fd) = (0.0f64, 0.0f64);
        for _ in 0..STATES {
            let (q, qd, qdd) = random_state(&r.model, &mut rand);
            let (id, fd) = compare(&g, &r, &q, &qd, &qdd);
            assert!(
                id <= TOL,
                "{kind} {mode}: ∂τ error {id:.2e} at q = {q:?}, q̇ = {qd:?}"
            );
            assert!(
                fd <= TOL,
                "{kind} {mode}: ∂q̈ error {fd:.2e} at q = {q:?}, q̇ = {qd:?}"
            );
            worst_id = worst_id.max(id);
            worst_fd = worst_fd.max(fd);
        }
        println!("{kind} {mode}: worst ∂τ {worst_id:.2e}, ∂q̈ {worst_fd:.2e} ({STATES} states)");
    }
}

#[test]
fn generated_derivatives_equal_the_duals_pendulum() {
    random_states_agree(TailKind::Pendulum, 900);
}

#[test]
fn generated_derivatives_equal_the_duals_r3() {
    random_states_agree(TailKind::R3, 901);
}

#[test]
fn generated_derivatives_equal_the_duals_usrt() {
    random_states_agree(TailKind::Usrt, 902);
}

#[test]
fn generated_derivatives_equal_the_duals_near_usrt_sigma_zero() {
    for mode in [BaseMode::Exact, BaseMode::Paper] {
        let (g, r) = engines(TailKind::Usrt, mode);
        let mut rand = rng(903);
        for i in 0..200 {
            let (mut q, qd, qdd) = random_state(&r.model, &mut rand);
            // joints at 0, ±1e-9, 1e-3 (inside the series), or left random
            for (k, x) in q[6..].iter_mut().enumerate() {
                *x = match (k + i) % 5 {
                    0 => 0.0,
                    1 => 1e-9,
                    2 => -1e-9,
                    3 => 3e-3,
                    _ => *x,
                };
            }
            let (id, fd) = compare(&g, &r, &q, &qd, &qdd);
            assert!(
                id <= TOL && fd <= TOL,
                "{mode}: errors {id:.2e}, {fd:.2e} at q = {q:?}"
            );
        }
    }
}

/// The difference of the generated and dual `∂q̈/∂p` as the residual it
/// makes, `max |M (∂q̈/∂p_gen − ∂q̈/∂p_dual)| / max (|M| |∂q̈/∂p_dual|)`: the
/// columns (kg, m, N·m/rad, …) differ by orders of magnitude and the USRT's
/// M has a condition number near 3.5·10⁵, so two solves equal to round-off
/// differ by up to 4·10⁻¹² of a row's largest entry; mapped back by M
/// they agree to a few ε.
fn parameter_err(g: &Generated, r: &Reference, q: &[f64], qd: &[f64]) -> f64 {
    let u: Vec<f64> = (0..g.model().n_inputs())
        .map(|j| 0.05 * (j as f64 - 3.0))
        .collect();
    let gp = g.forward_dynamics_parameter_derivatives(q, qd, &u).unwrap();
    let rp = r.forward_dynamics_parameter_derivatives(q, qd, &u).unwrap();
    let (n, np) = (gp.len(), gp[0].len());
    let gm = nalgebra::DMatrix::from_fn(n, np, |i, j| gp[i][j]);
    let rm = nalgebra::DMatrix::from_fn(n, np, |i, j| rp[i][j]);
    let m = r.mass_matrix(q);
    (&m * (gm - &rm)).amax() / (m.abs() * rm.abs()).amax()
}

/// [`parameter_err`]'s bound: 20 times the worst seen (4.9·10⁻¹⁵, a PT
/// design; the USRT's 2.9·10⁻¹⁶).
const PARAMETER_TOL: f64 = 1e-13;

/// The folded flavour's `∂q̈/∂p` (the parametric code at the folded values)
/// equals the duals at 100 random states per tail and mode.
#[test]
fn parameter_derivatives_equal_the_duals() {
    for kind in TAILS {
        for mode in [BaseMode::Exact, BaseMode::Paper] {
            let (g, r) = engines(kind, mode);
            let mut rand = rng(920);
            let mut worst = 0.0f64;
            for _ in 0..100 {
                let (q, qd, _) = random_state(&r.model, &mut rand);
                let e = parameter_err(&g, &r, &q, &qd);
                assert!(
                    e <= PARAMETER_TOL,
                    "{kind} {mode}: ∂q̈/∂p error {e:.2e} at q = {q:?}"
                );
                worst = worst.max(e);
            }
            println!("{kind} {mode}: worst ∂q̈/∂p {worst:.2e} (100 states)");
        }
    }
}

/// The parametric flavour's derivatives on designs within ±50 % of the
/// shipped parameters equal the duals of the same design.
#[test]
fn parametric_derivatives_equal_the_duals_of_the_design() {
    use quadtail::generated::Flavour;
    const DESIGNS: usize = 200;
    for (t, kind) in TAILS.into_iter().enumerate() {
        let base = Model::builtin(kind);
        let mut rand = rng(910 + t as u64);
        let (mut worst, mut worst_p) = (0.0f64, 0.0f64);
        for done in 0..DESIGNS {
            let (model, (q, qd, qdd), _) = quadtail_tests::random_design(&base, &mut rand);
            let p = model.file.parameter_values();
            let mode = [BaseMode::Exact, BaseMode::Paper][done % 2];
            let g = Generated::new(model.clone(), mode).unwrap();
            assert_eq!(g.flavour(), Flavour::Parametric);
            let r = Reference::new(model, mode);
            let (id, fd) = compare(&g, &r, &q, &qd, &qdd);
            let dp = parameter_err(&g, &r, &q, &qd);
            assert!(
                id <= TOL && fd <= TOL && dp <= PARAMETER_TOL,
                "{kind} {mode}: errors ∂τ {id:.2e}, ∂q̈ {fd:.2e}, ∂q̈/∂p {dp:.2e} at p = {p:?}, q = {q:?}"
            );
            worst = worst.max(id).max(fd);
            worst_p = worst_p.max(dp);
        }
        println!("{kind} parametric: worst {worst:.2e}, ∂q̈/∂p {worst_p:.2e} ({DESIGNS} designs)");
    }
}

#[test]
fn the_input_jacobian_times_m_is_the_actuation() {
    for kind in TAILS {
        for mode in [BaseMode::Exact, BaseMode::Paper] {
            let (g, r) = engines(kind, mode);
            let mut rand = rng(904);
            for _ in 0..50 {
                let (q, qd, _) = random_state(&r.model, &mut rand);
                let u = vec![0.3; g.model().n_inputs()];
                let d = g.forward_dynamics_derivatives(&q, &qd, &u).unwrap();
                let m = g.mass_matrix(&q);
                let a = g.actuation(&q);
                let n = q.len();
                let du = nalgebra::DMatrix::from_fn(n, u.len(), |i, j| d.dqdd_du[i][j]);
                let e = (&m * du - &a).amax() / a.amax().max(1.0);
                assert!(e <= TOL, "{kind} {mode}: |M ∂q̈/∂u − A| = {e:.2e}");
            }
        }
    }
}

#[test]
fn the_generated_engine_refuses_a_bad_state_for_derivatives() {
    let (g, _) = engines(TailKind::Pendulum, BaseMode::Exact);
    let n = g.model().n();
    let mut q = g.model().initial_q(&[0.0, 0.0]);
    q[0] = f64::NAN;
    let e = g.inverse_dynamics_derivatives(&q, &vec![0.0; n], &vec![0.0; n]);
    assert!(e.is_err(), "NaN in q must be an error");
    let short = g.forward_dynamics_derivatives(&q[..3], &vec![0.0; n], &[0.0]);
    assert!(short.is_err(), "a short q must be an error");
}

#[test]
fn the_buffer_form_lays_out_the_same_derivatives_and_checks_its_buffers() {
    for kind in TAILS {
        let (g, r) = engines(kind, BaseMode::Exact);
        let (n, c) = (g.model().n(), g.model().n_inputs());
        let mut rand = rng(77);
        let (q, qd, _) = random_state(&r.model, &mut rand);
        let u = vec![0.2; c];
        let want = r.forward_dynamics_derivatives(&q, &qd, &u).unwrap();
        for e in [&g as &dyn Engine, &r] {
            let (mut qdd, mut jac) = (vec![0.0; n], vec![f64::NAN; n * (2 * n + c)]);
            e.forward_dynamics_derivatives_into(&q, &qd, &u, &mut qdd, &mut jac)
                .unwrap();
            let rows = |lo: usize, w: usize| -> Jacobian {
                (jac.chunks_exact(2 * n + c))
                    .map(|row| row[lo..lo + w].to_vec())
                    .collect()
            };
            let worst = row_err(&rows(0, n), &want.dqdd_dq)
                .max(row_err(&rows(n, n), &want.dqdd_dqd))
                .max(row_err(&rows(2 * n, c), &want.dqdd_du))
                .max(row_err(
                    &[qdd.clone()].to_vec(),
                    &[want.qdd.clone()].to_vec(),
                ));
            assert!(worst <= TOL, "{kind} {}: {worst:.2e}", e.name());
            let mut short = vec![0.0; n * (2 * n + c) - 1];
            let msg = e
                .forward_dynamics_derivatives_into(&q, &qd, &u, &mut qdd, &mut short)
                .unwrap_err()
                .to_string();
            assert!(msg.contains("Jacobian buffer"), "{kind}: {msg}");
            let msg = e
                .forward_dynamics_derivatives_into(&q, &qd, &u, &mut qdd[..n - 1], &mut jac)
                .unwrap_err()
                .to_string();
            assert!(msg.contains("q̈ buffer"), "{kind}: {msg}");
        }
    }
}
