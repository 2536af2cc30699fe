//! The inverse dynamics against the independent Lagrangian oracle, and the
//! mass matrix both ways (Eq. 80–83, Eq. 84).

use nalgebra::{DMatrix, DVector};
use quadtail_model::{BaseMode, Model};
use quadtail_tests::{oracle, random_state, rng, undamped, TAILS};

fn id(model: &Model, mode: BaseMode, q: &[f64], qd: &[f64], qdd: &[f64]) -> DVector<f64> {
    DVector::from_vec(model.inverse_dynamics(mode, q, qd, qdd))
}

#[test]
fn exact_inverse_dynamics_equals_euler_lagrange_oracle() {
    for (t, kind) in TAILS.into_iter().enumerate() {
        let model = undamped(kind);
        let mut r = rng(10 + t as u64);
        for _ in 0..2 {
            let (q, qd, qdd) = random_state(&model, &mut r);
            let ours = id(&model, BaseMode::Exact, &q, &qd, &qdd);
            let el = oracle::euler_lagrange(&model, &q, &qd, &qdd);
            let rel = (&ours - &el).amax() / ours.amax();
            println!("{kind}: max |ID − EL| / max |ID| = {rel:.2e}");
            assert!(rel < 1e-7, "{kind}: ID {ours} vs EL {el}");
        }
    }
}

fn matrix(model: &Model, flat: Vec<f64>) -> DMatrix<f64> {
    DMatrix::from_row_slice(model.n(), model.n(), &flat)
}

#[test]
fn mass_matrix_is_symmetric_positive_definite_in_both_modes() {
    for (t, kind) in TAILS.into_iter().enumerate() {
        let model = Model::builtin(kind);
        let mut r = rng(20 + t as u64);
        for mode in [BaseMode::Exact, BaseMode::Paper] {
            for _ in 0..20 {
                let (q, _, _) = random_state(&model, &mut r);
                let m = matrix(&model, model.mass_matrix(mode, &q));
                let asym = (&m - m.transpose()).amax() / m.amax();
                assert!(asym < 1e-14, "{kind} {mode}: asymmetry {asym:e}");
                let min_eig = m.clone().symmetric_eigenvalues().min();
                assert!(
                    min_eig > 0.0,
                    "{kind} {mode}: smallest eigenvalue {min_eig:e}"
                );
            }
        }
    }
}

#[test]
fn composite_mass_matrix_equals_eq84_from_inverse_dynamics() {
    for (t, kind) in TAILS.into_iter().enumerate() {
        let model = Model::builtin(kind);
        let mut r = rng(30 + t as u64);
        for mode in [BaseMode::Exact, BaseMode::Paper] {
            let mut worst: f64 = 0.0;
            for _ in 0..20 {
                let (q, qd, _) = random_state(&model, &mut r);
                let m80 = matrix(&model, model.mass_matrix(mode, &q));
                let m84 = matrix(&model, model.mass_matrix_eq84(mode, &q, &qd));
                worst = worst.max((&m80 - &m84).amax() / m80.amax());
            }
            println!("{kind} {mode}: max |M80 − M84| / max |M| = {worst:.2e}");
            assert!(worst < 1e-13, "{kind} {mode}: {worst:e}");
        }
    }
}

#[test]
fn inverse_dynamics_is_affine_in_acceleration_with_slope_m() {
    for (t, kind) in TAILS.into_iter().enumerate() {
        let model = Model::builtin(kind);
        let mut r = rng(40 + t as u64);
        for mode in [BaseMode::Exact, BaseMode::Paper] {
            for _ in 0..20 {
                let (q, qd, qdd) = random_state(&model, &mut r);
                let z = vec![0.0; q.len()];
                let lhs = id(&model, mode, &q, &qd, &qdd) - id(&model, mode, &q, &qd, &z);
                let rhs =
                    matrix(&model, model.mass_matrix(mode, &q)) * DVector::from_column_slice(&qdd);
                let err = (&lhs - &rhs).amax() / rhs.amax();
                assert!(err < 1e-10, "{kind} {mode}: {err:e}");
            }
        }
    }
}

#[test]
fn usrt_damping_is_the_smooth_joint_law_by_default() {
    let damped = Model::builtin(quadtail_model::TailKind::Usrt);
    let undamped = undamped(quadtail_model::TailKind::Usrt);
    let (q, qd, qdd) = random_state(&damped, &mut rng(50));
    let d =
        id(&damped, BaseMode::Exact, &q, &qd, &qdd) - id(&undamped, BaseMode::Exact, &q, &qd, &qdd);
    for k in 0..q.len() {
        let expected = if k < 6 { 0.0 } else { qd[k] };
        assert!(
            (d[k] - expected).abs() < 1e-12,
            "row {k}: {} vs {expected}",
            d[k]
        );
    }
}
