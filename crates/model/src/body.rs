//! Bodies and their loadings: a rigid body (Eq. 51, 60, 62) or an ideal bar
//! whose inertia is lumped on its two end points (Eq. 53–59), and their
//! contributions to the mass matrix (Eq. 81–83).

use crate::kin::{add_jt_a_j, add_jt_f, add_jt_j, FrameKin, PointKin};
use crate::Real;
use nalgebra::{Matrix3, Vector3};

#[derive(Clone, Debug)]
pub struct RigidBody<S: Real> {
    pub mass: S,
    /// Inertia about the COM in the body frame.
    pub inertia: Matrix3<S>,
    pub frame: FrameKin<S>,
    pub com: PointKin<S>,
}

/// An ideal bar (uniform line mass, no inertia about its own axis).
#[derive(Clone, Debug)]
pub struct Bar<S: Real> {
    pub mass: S,
    pub ends: [PointKin<S>; 2],
}

#[derive(Clone, Debug)]
pub enum Body<S: Real> {
    Rigid(RigidBody<S>),
    Bar(Bar<S>),
}

impl<S: Real> Bar<S> {
    /// Eq. 58: the loads at the ends of a bar of mass `m` whose ends
    /// accelerate by `a1`, `a2` under gravity `g` (`g e_z` in the frame the
    /// vectors are resolved in): `m/6·(2a₁ + a₂ + 3g)`, `m/6·(2a₂ + a₁ + 3g)`.
    pub fn end_forces(m: S, a1: &Vector3<S>, a2: &Vector3<S>, g: &Vector3<S>) -> [Vector3<S>; 2] {
        let (m6, g3) = (m / S::c(6.0), g * S::c(3.0));
        [
            (a1 * S::c(2.0) + a2 + g3) * m6,
            (a2 * S::c(2.0) + a1 + g3) * m6,
        ]
    }
}

impl<S: Real> RigidBody<S> {
    /// World-frame inertia `S_R_i · iI · i_R_S`.
    /// `R I Rᵀ` is symmetric: each entry computed once.
    pub fn world_inertia(&self) -> Matrix3<S> {
        let r = &self.frame.r;
        let ri = r * self.inertia;
        let mut w = Matrix3::zeros();
        for i in 0..3 {
            for j in i..3 {
                let x = ri.row(i).dot(&r.row(j));
                w[(i, j)] = x;
                w[(j, i)] = x;
            }
        }
        w
    }
}

/// The inertia and gravity loading of a body: what its points must be pushed
/// with to move as they do (d'Alembert), Eq. 51, 59, 60, 62 (58 for the leg bars).
#[derive(Clone, Debug)]
pub enum Load<S: Real> {
    /// `m(a_C + g e_z)` at the COM and the moment `I ω̇ + ω × I ω`.
    Rigid {
        force: Vector3<S>,
        moment: Vector3<S>,
    },
    /// `m/6·(2a₁ + a₂ + 3g e_z)` at end 1 and `m/6·(2a₂ + a₁ + 3g e_z)` at end 2.
    Bar { forces: [Vector3<S>; 2] },
}

impl<S: Real> Body<S> {
    /// The body's inertia and gravity loading (Eq. 51, 59, 60, 62; 58).
    pub fn load(&self, g: S) -> Load<S> {
        let gz = Vector3::new(S::zero(), S::zero(), g);
        match self {
            Body::Rigid(b) => {
                // I_S ω̇ + ω × I_S ω with I_S = R I Rᵀ, evaluated in the body
                // frame (I diagonal there): R (I ω̇_b + ω_b × I ω_b)
                let (i, rt) = (b.inertia, b.frame.r.transpose());
                let (w, dw) = (rt * b.frame.w, rt * b.frame.dw);
                Load::Rigid {
                    force: (b.com.a + gz) * b.mass,
                    moment: b.frame.r * (i * dw + w.cross(&(i * w))),
                }
            }
            Body::Bar(b) => Load::Bar {
                forces: Bar::end_forces(b.mass, &b.ends[0].a, &b.ends[1].a, &gz),
            },
        }
    }

    /// Adds the body's loading mapped by its Jacobians, `Jᵀ f + J_ωᵀ τ`, to the
    /// generalized force `out` (virtual work). The inverse dynamics uses the
    /// equal but cheaper [`crate::chain`] pass; this is its definition.
    pub fn add_load(&self, g: S, out: &mut [S]) {
        match (self, self.load(g)) {
            (Body::Rigid(b), Load::Rigid { force, moment }) => {
                add_jt_f(out, &b.com.j, &force);
                add_jt_f(out, &b.frame.jw, &moment);
            }
            (Body::Bar(b), Load::Bar { forces }) => {
                add_jt_f(out, &b.ends[0].j, &forces[0]);
                add_jt_f(out, &b.ends[1].j, &forces[1]);
            }
            _ => unreachable!("Body::load keeps the body's kind"),
        }
    }

    /// Adds the body's share of the mass matrix (Eq. 81–83) to `m` (n×n, row-major).
    pub fn add_mass(&self, m: &mut [S], n: usize) {
        match self {
            Body::Rigid(b) => {
                add_jt_j(m, n, b.mass, &b.com.j, &b.com.j);
                add_jt_a_j(m, n, &b.frame.jw, &b.world_inertia(), &b.frame.jw);
            }
            Body::Bar(b) => {
                let [e1, e2] = &b.ends;
                let (m3, m6) = (b.mass / S::c(3.0), b.mass / S::c(6.0));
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
                (b.com.v.dot(&b.com.v) * b.mass + b.frame.w.dot(&(i * b.frame.w))) * half
            }
            Body::Bar(b) => {
                let [e1, e2] = &b.ends;
                (e1.v.dot(&e1.v) + e1.v.dot(&e2.v) + e2.v.dot(&e2.v)) * (b.mass / S::c(6.0))
            }
        }
    }
}
