//! Bodies and their loadings: a rigid body (Eq. 51, 60, 62) or an ideal bar
//! whose inertia is lumped on its two end points (Eq. 53–59), and their
//! contributions to the mass matrix (Eq. 81–83).

use crate::kin::{add_jt_a_j, add_jt_f, add_jt_j, mc, v3, FrameKin, PointKin};
use crate::Real;
use nalgebra::{Matrix3, Vector3};

#[derive(Clone, Debug)]
pub struct RigidBody<S: Real> {
    pub mass: f64,
    /// Inertia about the COM in the body frame.
    pub inertia: Matrix3<f64>,
    pub frame: FrameKin<S>,
    pub com: PointKin<S>,
}

/// An ideal bar (uniform line mass, no inertia about its own axis).
#[derive(Clone, Debug)]
pub struct Bar<S: Real> {
    pub mass: f64,
    pub ends: [PointKin<S>; 2],
}

#[derive(Clone, Debug)]
pub enum Body<S: Real> {
    Rigid(RigidBody<S>),
    Bar(Bar<S>),
}

impl<S: Real> RigidBody<S> {
    /// World-frame inertia `S_R_i · iI · i_R_S`.
    pub fn world_inertia(&self) -> Matrix3<S> {
        self.frame.r * mc::<S>(&self.inertia) * self.frame.r.transpose()
    }
}

impl<S: Real> Body<S> {
    /// Adds the body's inertia and gravity loading (Eq. 51, 59, 60, 62; 58 for
    /// the leg bars) to the generalized force `out`.
    pub fn add_load(&self, g: f64, out: &mut [S]) {
        let gz: Vector3<S> = v3(0.0, 0.0, g);
        match self {
            Body::Rigid(b) => {
                let m = S::c(b.mass);
                add_jt_f(out, &b.com.j, &((b.com.a + gz) * m));
                let i = b.world_inertia();
                let w = &b.frame.w;
                add_jt_f(out, &b.frame.jw, &(i * b.frame.dw + w.cross(&(i * w))));
            }
            Body::Bar(b) => {
                let m6 = S::c(b.mass / 6.0);
                let [e1, e2] = &b.ends;
                let g3 = gz * S::c(3.0);
                add_jt_f(out, &e1.j, &((e1.a * S::c(2.0) + e2.a + g3) * m6));
                add_jt_f(out, &e2.j, &((e2.a * S::c(2.0) + e1.a + g3) * m6));
            }
        }
    }

    /// Adds the body's share of the mass matrix (Eq. 81–83) to `m` (n×n, row-major).
    pub fn add_mass(&self, m: &mut [S], n: usize) {
        match self {
            Body::Rigid(b) => {
                add_jt_j(m, n, S::c(b.mass), &b.com.j, &b.com.j);
                add_jt_a_j(m, n, &b.frame.jw, &b.world_inertia(), &b.frame.jw);
            }
            Body::Bar(b) => {
                let [e1, e2] = &b.ends;
                let (m3, m6) = (S::c(b.mass / 3.0), S::c(b.mass / 6.0));
                add_jt_j(m, n, m3, &e1.j, &e1.j);
                add_jt_j(m, n, m3, &e2.j, &e2.j);
                add_jt_j(m, n, m6, &e1.j, &e2.j);
                add_jt_j(m, n, m6, &e2.j, &e1.j);
            }
        }
    }

    /// Kinetic energy `½ νᵀ M_body ν` evaluated from the body's velocities.
    pub fn kinetic_energy(&self) -> S {
        let half = S::c(0.5);
        match self {
            Body::Rigid(b) => {
                let i = b.world_inertia();
                (b.com.v.dot(&b.com.v) * S::c(b.mass) + b.frame.w.dot(&(i * b.frame.w))) * half
            }
            Body::Bar(b) => {
                let [e1, e2] = &b.ends;
                (e1.v.dot(&e1.v) + e1.v.dot(&e2.v) + e2.v.dot(&e2.v)) * S::c(b.mass / 6.0)
            }
        }
    }
}
