//! Statics at the initial pose (MODEL.md's check of the geometry, Eq. 85).

use quadtail::{statics::static_inputs, Reference};
use quadtail_model::{BaseMode, Model, TailKind};

#[test]
fn pendulum_static_leg_torques_match_model_md() {
    let e = Reference::new(Model::builtin(TailKind::Pendulum), BaseMode::Exact);
    let q = e.model.initial_q(&[0.0, 0.0]);
    let u = static_inputs(&e, &q).unwrap();
    let expected = [0.0, 1.629, 7.694, 0.0, 1.629, 7.694, 0.0, 1.899, 7.153, 0.0, 1.899, 7.153];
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
    assert!((u[13] + 59.0).abs() < 0.5, "T_beta1 = {}", u[13]);
    assert!((u[14] + 10.3).abs() < 0.1, "T_beta2 = {}", u[14]);
}
