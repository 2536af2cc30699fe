//! The tail's inverse dynamics in link coordinates: the recursive
//! Newton–Euler algorithm with every vector resolved in the axes of its own
//! link (Featherstone, *Rigid Body Dynamics Algorithms*, §5.3). A joint about
//! a principal axis then costs a few elementary rotations (4 products each)
//! instead of 3×3 rotation products and world-frame offsets.
//!
//! It computes the virtual-work sums `Σ Jᵀ f` of the tail's bodies (Eq. 59–62;
//! [`crate::chain`] shows why a backward pass over the links gives them): the
//! outward pass gives each link's
//! `ω`, `ω̇` and the acceleration of its pivot (plus `g e_z`, so that gravity
//! needs no term of its own) in the link's axes, the inward pass the wrench
//! each link's subtree needs about its pivot, whose component along a joint's
//! axis is that joint's row.

use crate::body::Bar;
use crate::kin::{vc, Axis};
use crate::Real;
use nalgebra::Vector3;

/// A rotation about a principal axis by the angle whose sine and cosine
/// are `s` and `c`: `Rx`, `Ry` or `Rz` of [`crate::kin`].
#[derive(Clone, Copy, Debug)]
pub struct Rot<S> {
    pub axis: Axis,
    pub s: S,
    pub c: S,
}

impl<S: Real> Rot<S> {
    pub fn new(axis: Axis, angle: S) -> Self {
        Rot {
            axis,
            s: angle.sin(),
            c: angle.cos(),
        }
    }

    /// `R v`
    pub fn apply(&self, v: &Vector3<S>) -> Vector3<S> {
        let (s, c) = (self.s, self.c);
        match self.axis {
            Axis::X => Vector3::new(v.x, c * v.y - s * v.z, s * v.y + c * v.z),
            Axis::Y => Vector3::new(c * v.x + s * v.z, v.y, c * v.z - s * v.x),
            Axis::Z => Vector3::new(c * v.x - s * v.y, s * v.x + c * v.y, v.z),
        }
    }

    /// `Rᵀ v`
    pub fn apply_t(&self, v: &Vector3<S>) -> Vector3<S> {
        let (s, c) = (self.s, self.c);
        match self.axis {
            Axis::X => Vector3::new(v.x, c * v.y + s * v.z, c * v.z - s * v.y),
            Axis::Y => Vector3::new(c * v.x - s * v.z, v.y, s * v.x + c * v.z),
            Axis::Z => Vector3::new(c * v.x + s * v.y, c * v.y - s * v.x, v.z),
        }
    }
}

/// The component of `v` along a principal axis.
fn component<S: Real>(v: &Vector3<S>, axis: Axis) -> S {
    match axis {
        Axis::X => v.x,
        Axis::Y => v.y,
        Axis::Z => v.z,
    }
}

/// One rotation of a joint: about `rot.axis` by `coef·q_col`, `col` the
/// column of ν whose rate and acceleration are `rate`, `acc` (of `q_col`).
#[derive(Clone, Copy, Debug)]
pub struct LocalJoint<S> {
    pub rot: Rot<S>,
    pub col: usize,
    pub coef: f64,
    pub rate: S,
    pub acc: S,
}

/// A body fixed to a link, in the link's axes from its pivot.
#[derive(Clone, Debug)]
pub enum LocalBody {
    /// Mass, COM and principal inertia about the COM (link axes).
    Rigid {
        mass: f64,
        com: Vector3<f64>,
        inertia: Vector3<f64>,
    },
    /// An ideal bar between two points (Eq. 56–58).
    Bar { mass: f64, ends: [Vector3<f64>; 2] },
}

/// A link of a chain in link coordinates: its pivot from the parent's pivot
/// in the parent's axes (from P for the first link, whose parent is the
/// torso), the rotations of its joint applied in turn, its bodies.
#[derive(Clone, Debug)]
pub struct LocalLink<S> {
    pub offset: Vector3<f64>,
    pub joints: Vec<LocalJoint<S>>,
    pub bodies: Vec<LocalBody>,
}

impl<S: Real> LocalLink<S> {
    /// A point given in this link's axes from its pivot, in the parent's axes.
    pub fn to_parent(&self, x: &Vector3<S>) -> Vector3<S> {
        self.joints.iter().rev().fold(*x, |v, j| j.rot.apply(&v))
    }

    /// Adds this joint's rows of a central force pair between this link and
    /// the parent ([`crate::chain::ChainLink::add_central_pair`]): `f` at the
    /// point `at` of this link, both in the parent's axes from the pivot.
    /// Joint axis k in the parent's axes is `R₁…R_{k−1} e_k`, so the moment
    /// is resolved one rotation further for each axis.
    pub fn add_central_pair(&self, at: &Vector3<S>, f: &Vector3<S>, out: &mut [S]) {
        let mut m = at.cross(f);
        for j in &self.joints {
            out[j.col] += component(&m, j.rot.axis) * S::c(j.coef);
            m = j.rot.apply_t(&m);
        }
    }
}

/// `a + ω̇ × r + ω × (ω × r)`: the acceleration of the point `r` from a point
/// accelerating by `a` on a body turning with `ω`, `ω̇` (all in one frame).
fn moved<S: Real>(a: &Vector3<S>, w: &Vector3<S>, dw: &Vector3<S>, r: &Vector3<S>) -> Vector3<S> {
    a + dw.cross(r) + w.cross(&w.cross(r))
}

/// The inverse dynamics of the chain `links` on the torso, whose `ω`, `ω̇`
/// and `p̈ + g e_z` (at P) are given in P's axes. Adds each joint's row
/// (`Σ coef·u·N` of [`crate::chain`]) to `out` and returns the force and
/// moment about P, in P's axes, that the chain's loads need from the torso.
pub fn rnea<S: Real>(
    links: &[LocalLink<S>],
    w0: &Vector3<S>,
    dw0: &Vector3<S>,
    a0: &Vector3<S>,
    out: &mut [S],
) -> (Vector3<S>, Vector3<S>) {
    // outward: ω, ω̇ and the pivot's acceleration, in each link's axes
    let (mut w, mut dw, mut a) = (*w0, *dw0, *a0);
    let mut state = Vec::with_capacity(links.len());
    for link in links {
        a = moved(&a, &w, &dw, &vc(&link.offset));
        for j in &link.joints {
            // ω_c = Rᵀω + e q̇, ω̇_c = Rᵀω̇ + e q̈ + (Rᵀω) × e q̇ (Eq. 33, 36, 40, 45–47)
            let e: Vector3<S> = j.rot.axis.unit::<S>() * S::c(j.coef);
            let (wr, dwr) = (j.rot.apply_t(&w), j.rot.apply_t(&dw));
            let wq = e * j.rate;
            dw = dwr + e * j.acc + wr.cross(&wq);
            w = wr + wq;
            a = j.rot.apply_t(&a);
        }
        state.push((w, dw, a));
    }
    // inward: each subtree's wrench about its pivot, in its link's axes
    let (mut f, mut n) = (Vector3::zeros(), Vector3::zeros());
    for (link, (w, dw, a)) in links.iter().zip(&state).rev() {
        for body in &link.bodies {
            let (fb, nb) = body_load(body, w, dw, a);
            f += fb;
            n += nb;
        }
        for j in link.joints.iter().rev() {
            out[j.col] += component(&n, j.rot.axis) * S::c(j.coef);
            f = j.rot.apply(&f);
            n = j.rot.apply(&n);
        }
        // about the parent's pivot
        n += vc::<S>(&link.offset).cross(&f);
    }
    (f, n)
}

/// A body's inertia and gravity load (Eq. 51, 58, 60, 62) about its link's
/// pivot, in the link's axes (`a` already holds `+g e_z`).
pub fn body_load<S: Real>(
    body: &LocalBody,
    w: &Vector3<S>,
    dw: &Vector3<S>,
    a: &Vector3<S>,
) -> (Vector3<S>, Vector3<S>) {
    match body {
        LocalBody::Rigid { mass, com, inertia } => {
            let c = vc::<S>(com);
            let f = moved(a, w, dw, &c) * S::c(*mass);
            let i = vc::<S>(inertia);
            let iw = w.component_mul(&i);
            (f, dw.component_mul(&i) + w.cross(&iw) + c.cross(&f))
        }
        LocalBody::Bar { mass, ends } => {
            let x = ends.map(|e| vc::<S>(&e));
            let acc = x.map(|xi| moved(a, w, dw, &xi));
            let fe = Bar::end_forces(*mass, &acc[0], &acc[1], &Vector3::zeros());
            (fe[0] + fe[1], x[0].cross(&fe[0]) + x[1].cross(&fe[1]))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn elementary_rotations_match_the_rotation_matrices() {
        let v = Vector3::new(0.3, -1.2, 0.7);
        for axis in [Axis::X, Axis::Y, Axis::Z] {
            for angle in [0.0, 0.4, -2.1, 3.0] {
                let r = Rot::new(axis, angle);
                let m = axis.rot::<f64>(angle);
                assert!((r.apply(&v) - m * v).amax() < 1e-15, "{axis:?} {angle}");
                assert!((r.apply_t(&v) - m.transpose() * v).amax() < 1e-15);
            }
        }
    }

    #[test]
    fn to_parent_applies_the_joint_rotations_in_turn() {
        let joint = |axis, angle| LocalJoint {
            rot: Rot::new(axis, angle),
            col: 0,
            coef: 1.0,
            rate: 0.0,
            acc: 0.0,
        };
        let link = LocalLink {
            offset: Vector3::zeros(),
            joints: vec![joint(Axis::X, 0.5), joint(Axis::Z, -0.3)],
            bodies: vec![],
        };
        let x = Vector3::new(0.1, -0.2, 0.05);
        let want = Axis::X.rot::<f64>(0.5) * Axis::Z.rot::<f64>(-0.3) * x;
        assert!((link.to_parent(&x) - want).amax() < 1e-15);
    }
}
