//! A small generic function to trace: a 2-link planar arm (links along x,
//! joints about z), written with nalgebra as the model code is.

#![allow(dead_code)] // each test file uses a part

use nalgebra::{Matrix3, Vector3};
use quadtail_model::Real;

pub const L1: f64 = 0.3;
pub const L2: f64 = 0.25;

pub fn rot_z<T: Real>(s: T, c: T) -> Matrix3<T> {
    let (o, z) = (T::one(), T::zero());
    Matrix3::new(c, -s, z, s, c, z, z, z, o)
}

/// Positions of the elbow and of the tip.
pub fn arm<T: Real>(q: &[T]) -> (Vector3<T>, Vector3<T>) {
    let q1 = q[0];
    let q12 = (q[0] + q[1]).named("q12");
    let r1 = rot_z(q1.sin(), q1.cos());
    let r12 = rot_z(q12.sin(), q12.cos());
    let link = |l: f64| Vector3::new(T::c(l), T::zero(), T::zero());
    let elbow = r1 * link(L1);
    let tip = elbow + r12 * link(L2);
    (elbow, tip)
}

/// The tip position.
pub fn end_position<T: Real>(q: &[T]) -> Vector3<T> {
    arm(q).1
}

/// The 3x2 positional Jacobian of the tip, row-major: column i is
/// `z × (p_tip − p_i)` for joint i at `p_i`.
pub fn jacobian<T: Real>(q: &[T]) -> Vec<T> {
    let (elbow, tip) = arm(q);
    let z = Vector3::new(T::zero(), T::zero(), T::one());
    let c1 = z.cross(&tip);
    let c2 = z.cross(&(tip - elbow));
    (0..3).flat_map(|r| [c1[r], c2[r]]).collect()
}

pub fn close(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(x, y)| (x - y).abs() <= 1e-14 * (1.0 + y.abs()))
}
