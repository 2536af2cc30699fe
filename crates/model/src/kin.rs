//! Kinematic building blocks shared by the quadruped and every tail: frames
//! and points with their velocity, acceleration and Jacobian w.r.t. the twist
//! `ν = [v; ω; q̇_t]` (MODEL.md: Jacobians are taken w.r.t. ν and mapped to q̇
//! by the base mode afterwards).

use crate::local::{LocalJoint, Rot};
use crate::Real;
use nalgebra::{Dyn, Matrix3, OMatrix, Vector3, U3};

/// A 3×n Jacobian w.r.t. the twist ν.
pub type Jac<S> = OMatrix<S, U3, Dyn>;

pub fn v3<S: Real>(x: f64, y: f64, z: f64) -> Vector3<S> {
    Vector3::new(S::c(x), S::c(y), S::c(z))
}

pub fn vc<S: Real>(v: &Vector3<f64>) -> Vector3<S> {
    v3(v.x, v.y, v.z)
}

pub fn mc<S: Real>(m: &Matrix3<f64>) -> Matrix3<S> {
    m.map(S::c)
}

/// A vector of three model parameters ([`Real::param`]).
pub fn pv<S: Real>(v: &[f64; 3]) -> Vector3<S> {
    Vector3::new(S::param(&v[0]), S::param(&v[1]), S::param(&v[2]))
}

pub fn rot_x<S: Real>(a: S) -> Matrix3<S> {
    Axis::X.rot(a)
}

pub fn rot_y<S: Real>(a: S) -> Matrix3<S> {
    Axis::Y.rot(a)
}

pub fn rot_z<S: Real>(a: S) -> Matrix3<S> {
    Axis::Z.rot(a)
}

/// Columns of a Jacobian crossed with a fixed vector: `col_k × r`.
fn cols_cross<S: Real>(j: &Jac<S>, r: &Vector3<S>) -> Jac<S> {
    let mut out = Jac::zeros(j.ncols());
    for k in 0..j.ncols() {
        let c = j.column(k).into_owned().cross(r);
        out.set_column(k, &c);
    }
    out
}

/// Orientation of a body with its angular velocity, acceleration and Jacobian.
#[derive(Clone, Debug)]
pub struct FrameKin<S: Real> {
    /// `S_R_body`
    pub r: Matrix3<S>,
    pub w: Vector3<S>,
    pub dw: Vector3<S>,
    /// `J_ω` (3×n)
    pub jw: Jac<S>,
}

impl<S: Real> FrameKin<S> {
    /// The frame turned by the joint rotation `j` (about its principal axis,
    /// components in this frame, by `coef·q_col`; its sine and cosine are
    /// `j.rot`'s). The axis is fixed in this (parent) frame, so it turns with
    /// `self.w` (Eq. 33, 36, 40; Eq. 45–47 for the USRT's two axes in turn).
    /// Also returns the joint's axis in the world frame with its column and
    /// coefficient (for [`crate::chain`]).
    pub fn joint(&self, j: &LocalJoint<S>) -> (Self, JointAxis<S>) {
        let (col, coef) = (j.col, j.coef);
        let u = self.r * j.rot.axis.unit::<S>();
        let k = S::c(coef);
        let mut jw = self.jw.clone();
        let cur = jw.column(col).into_owned();
        jw.set_column(col, &(cur + u * k));
        let f = FrameKin {
            r: self.r * j.rot.matrix(),
            w: self.w + u * (j.rate * k),
            dw: self.dw + u * (j.acc * k) + self.w.cross(&u) * (j.rate * k),
            jw,
        };
        (f, JointAxis { u, col, coef })
    }
}

/// One axis of a joint: its direction `u` in the world frame and the column
/// `col` of ν whose rate turns it by `coef·q̇_col` (the R3's gear coupling
/// gives several joints the same column). Column `col` of `J_ω` of every
/// body outboard of the joint holds `coef·u` (Eq. 33, 36, 40, 45–47).
#[derive(Clone, Debug)]
pub struct JointAxis<S: Real> {
    pub u: Vector3<S>,
    pub col: usize,
    pub coef: f64,
}

/// A principal axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Axis {
    X,
    Y,
    Z,
}

impl Axis {
    pub fn unit<S: Real>(self) -> Vector3<S> {
        match self {
            Axis::X => v3(1.0, 0.0, 0.0),
            Axis::Y => v3(0.0, 1.0, 0.0),
            Axis::Z => v3(0.0, 0.0, 1.0),
        }
    }
    pub fn rot<S: Real>(self, a: S) -> Matrix3<S> {
        Rot::new(self, a).matrix()
    }
}

/// A point with its velocity, acceleration and Jacobian.
#[derive(Clone, Debug)]
pub struct PointKin<S: Real> {
    pub p: Vector3<S>,
    pub v: Vector3<S>,
    pub a: Vector3<S>,
    /// `J` (3×n)
    pub j: Jac<S>,
}

impl<S: Real> PointKin<S> {
    /// A fixed point of the ground (a foot): no motion, zero Jacobian.
    pub fn fixed(p: Vector3<S>, n: usize) -> Self {
        let z = Vector3::zeros();
        PointKin {
            p,
            v: z,
            a: z,
            j: Jac::zeros(n),
        }
    }

    /// The point `self + r`, with `r` fixed in the body of `frame`
    /// (Eq. 34–35, 37–38, 41–42: `J_X = J_P − r̃ J_ω`).
    pub fn offset(&self, frame: &FrameKin<S>, r: &Vector3<S>) -> Self {
        let wr = frame.w.cross(r);
        PointKin {
            p: self.p + r,
            v: self.v + wr,
            a: self.a + frame.dw.cross(r) + frame.w.cross(&wr),
            j: &self.j + cols_cross(&frame.jw, r),
        }
    }

    /// Same as [`offset`](Self::offset) with `r` given in the body frame.
    pub fn offset_local(&self, frame: &FrameKin<S>, r_local: &Vector3<S>) -> Self {
        self.offset(frame, &(frame.r * r_local))
    }
}

/// `m[r][c] += x` and, off the diagonal, `m[c][r] += x` (n×n, row-major).
pub fn add_sym<S: Real>(m: &mut [S], n: usize, r: usize, c: usize, x: S) {
    m[r * n + c] += x;
    if r != c {
        m[c * n + r] += x;
    }
}

/// `Jᵀ f` added into the generalized force vector `out` (virtual work).
pub fn add_jt_f<S: Real>(out: &mut [S], j: &Jac<S>, f: &Vector3<S>) {
    for (k, o) in out.iter_mut().enumerate() {
        *o += j.column(k).dot(f);
    }
}

/// `s·JᵀJ₂` added into the mass matrix `m` (n×n, row-major).
pub fn add_jt_j<S: Real>(m: &mut [S], n: usize, s: S, j1: &Jac<S>, j2: &Jac<S>) {
    for r in 0..n {
        for c in 0..n {
            m[r * n + c] += j1.column(r).dot(&j2.column(c)) * s;
        }
    }
}

/// `J₁ᵀ A J₂` added into the mass matrix `m` (n×n, row-major).
pub fn add_jt_a_j<S: Real>(m: &mut [S], n: usize, j1: &Jac<S>, a: &Matrix3<S>, j2: &Jac<S>) {
    let aj2 = a * j2;
    for r in 0..n {
        for c in 0..n {
            m[r * n + c] += j1.column(r).dot(&aj2.column(c));
        }
    }
}

/// `‖v‖` (nalgebra's `norm` needs a complex field).
pub fn norm<S: Real>(v: &Vector3<S>) -> S {
    v.dot(v).sqrt()
}

/// `ṽ`, the skew matrix with `ṽ x = v × x`.
pub fn skew<S: Real>(v: &Vector3<S>) -> Matrix3<S> {
    let o = S::zero();
    Matrix3::new(o, -v.z, v.y, v.z, o, -v.x, -v.y, v.x, o)
}
