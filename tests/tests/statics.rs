//! Statics at the initial pose (MODEL.md's check of the geometry, Eq. 85).

use quadtail::{statics::static_inputs, Reference};
use quadtail_model::{BaseMode, Model, TailKind};

#[test]
fn pendulum_static_leg_torques_match_model_md() {
    let e = Reference::new(Model::builtin(TailKind::Pendulum), BaseMode::Exact);
    let q = e.model.initial_q(&[0.0, 0.0]);
    let u = static_inputs(&e, &q).unwrap();
    let expected = [
        0.0, 1.629, 7.694, 0.0, 1.629, 7.694, 0.0, 1.899, 7.153, 0.0, 1.899, 7.153,
    ];
    println!("{u}");
    for (i, x) in expected.iter().enumerate() {
        assert!((u[i] - x).abs() < 1e-3, "leg torque {i}: {} vs {x}", u[i]);
    }
}

#[test]
fn r3_straight_tail_needs_the_tensions_of_model_md() {
    let e = Reference::new(Model::builtin(TailKind::R3), BaseMode::Exact);
    let q = e.model.initial_q(&[0.0, 0.0, 0.0]);
    let u = static_inputs(&e, &q).unwrap();
    println!("{u}");
    assert!((u[13] + 59.03).abs() < 0.01, "T_beta1 = {}", u[13]);
    assert!((u[14] + 10.35).abs() < 0.01, "T_beta2 = {}", u[14]);
}

#[test]
fn usrt_passive_equilibrium_is_within_two_degrees_of_straight() {
    let e = Reference::new(Model::builtin(TailKind::Usrt), BaseMode::Exact);
    let q0 = e.model.initial_q(&[0.0; 12]);
    let q = quadtail::statics::passive_equilibrium(&e, &q0).unwrap();
    let deg: Vec<f64> = q[6..].iter().map(|x| x.to_degrees()).collect();
    println!("USRT passive equilibrium (deg): {deg:.3?}");
    // MODEL.md: φ_1 ≈ 1.8°, every other joint under 0.7°
    assert!((deg[1] - 1.8).abs() < 0.2, "phi_1 = {}", deg[1]);
    for (k, d) in deg.iter().enumerate().filter(|(k, _)| *k != 1) {
        assert!(d.abs() < 0.7, "coordinate {k}: {d}°");
    }
}

#[test]
fn usrt_static_leg_torques_balance_the_torso_rows() {
    let e = Reference::new(Model::builtin(TailKind::Usrt), BaseMode::Exact);
    let q = e.model.initial_q(&[0.0; 12]);
    let u = static_inputs(&e, &q).unwrap();
    use quadtail::Engine;
    let z = vec![0.0; q.len()];
    let resid = e.actuation(&q) * &u - e.inverse_dynamics(&q, &z, &z);
    assert!(
        resid.rows(0, 6).amax() < 1e-9,
        "torso rows: {}",
        resid.rows(0, 6)
    );
    assert!(u.rows(12, 6).amax() == 0.0, "cables stay slack");
}
