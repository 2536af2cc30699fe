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
use crate::kin::{add_sym, Axis};
use crate::Real;
use nalgebra::{Matrix3, Matrix6, Vector3};

/// A rotation about a principal axis by the angle whose sine and cosine
/// are `s` and `c`: `Rx`, `Ry` or `Rz`.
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

    /// `R` (`Rx`, `Ry` or `Rz`)
    pub fn matrix(&self) -> Matrix3<S> {
        let (s, c, o, l) = (self.s, self.c, S::zero(), S::one());
        match self.axis {
            Axis::X => Matrix3::new(l, o, o, o, c, -s, o, s, c),
            Axis::Y => Matrix3::new(c, o, s, o, l, o, -s, o, c),
            Axis::Z => Matrix3::new(c, -s, o, s, c, o, o, o, l),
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
pub enum LocalBody<S> {
    /// Mass, COM and principal inertia about the COM (link axes).
    Rigid {
        mass: S,
        com: Vector3<S>,
        inertia: Vector3<S>,
    },
    /// An ideal bar between two points (Eq. 56–58).
    Bar { mass: S, ends: [Vector3<S>; 2] },
}

/// A link of a chain in link coordinates: the rotations of the joint it
/// hangs on (at its pivot), applied in turn, its bodies (in its axes from its
/// pivot) and `end`, its distal joint point in the same coordinates: where
/// the next link's pivot sits, or the tail's tip. The first link's pivot is
/// the chain's base (the tail base T).
#[derive(Clone, Debug)]
pub struct LocalLink<S> {
    pub joints: Vec<LocalJoint<S>>,
    pub bodies: Vec<LocalBody<S>>,
    pub end: Vector3<S>,
}

/// Link `l`'s pivot from its parent's pivot in the parent's axes: `base`
/// (the chain's base from P, in P's axes) for the first link, the parent's
/// `end` for the others.
fn offset<'a, S>(links: &'a [LocalLink<S>], base: &'a Vector3<S>, l: usize) -> &'a Vector3<S> {
    l.checked_sub(1).map_or(base, |p| &links[p].end)
}

impl<S: Real> LocalLink<S> {
    /// A point given in this link's axes from its pivot, in the parent's axes.
    pub fn to_parent(&self, x: &Vector3<S>) -> Vector3<S> {
        self.joints.iter().rev().fold(*x, |v, j| j.rot.apply(&v))
    }

    /// Adds this joint's rows of a central force pair between this link and
    /// the parent ([`crate::chain::ChainLink::add_central_pair`]): `f` on this
    /// link along a line through `at` (any point of the line gives the same
    /// moment), both in the parent's axes from the pivot.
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

/// `K = ω̃̇ + ω̃ω̃` of a body turning with `ω`, `ω̇`: the point `r` from a
/// point accelerating by `a` accelerates by `a + ω̇ × r + ω × (ω × r) = a + K r`.
/// One `K` serves every point of the body (`ω̃ω̃ = ω ωᵀ − |ω|² 1`, its
/// diagonal summed without the term that cancels).
#[rustfmt::skip]
pub fn accel_field<S: Real>(w: &Vector3<S>, dw: &Vector3<S>) -> Matrix3<S> {
    let (xx, yy, zz) = (w.x * w.x, w.y * w.y, w.z * w.z);
    let (xy, xz, yz) = (w.x * w.y, w.x * w.z, w.y * w.z);
    Matrix3::new(
        -(yy + zz), xy - dw.z, xz + dw.y,
        xy + dw.z, -(xx + zz), yz - dw.x,
        xz - dw.y, yz + dw.x, -(xx + yy),
    )
}

/// The inverse dynamics of the chain `links` on the torso, its base at
/// `base` from P, the torso's `ω`, `ω̇` and `p̈ + g e_z` (at P) given in P's axes. Adds each joint's row
/// (`Σ coef·u·N` of [`crate::chain`]) to `out` and returns the force and
/// moment about P, in P's axes, that the chain's loads need from the torso.
pub fn rnea<S: Real>(
    links: &[LocalLink<S>],
    base: &Vector3<S>,
    w0: &Vector3<S>,
    dw0: &Vector3<S>,
    a0: &Vector3<S>,
    out: &mut [S],
) -> (Vector3<S>, Vector3<S>) {
    // outward: ω, ω̇ and the pivot's acceleration, in each link's axes, and
    // each link's own loads once its motion is known (a sequential chain:
    // no lanes over the links)
    let (mut w, mut dw, mut a) = (*w0, *dw0, *a0);
    let mut k = accel_field(&w, &dw);
    let mut loads = Vec::with_capacity(links.len());
    for (l, link) in links.iter().enumerate() {
        a += k * offset(links, base, l);
        for j in &link.joints {
            // ω_c = Rᵀω + e q̇, ω̇_c = Rᵀω̇ + e q̈ + (Rᵀω) × e q̇ (Eq. 33, 36, 40, 45–47)
            let e: Vector3<S> = j.rot.axis.unit::<S>() * S::c(j.coef);
            // not as lanes: this chain runs through every joint, and moving
            // its values between lanes and scalars at each joint costs more
            // than the lanes save (USRT ID ~7 % slower as lanes)
            let (wr, dwr, ar) = (j.rot.apply_t(&w), j.rot.apply_t(&dw), j.rot.apply_t(&a));
            let wq = e * j.rate;
            dw = dwr + e * j.acc + wr.cross(&wq);
            w = wr + wq;
            a = ar;
        }
        k = accel_field(&w, &dw);
        let (mut fl, mut nl) = (Vector3::zeros(), Vector3::zeros());
        for body in &link.bodies {
            let (fb, nb) = body_load(body, &w, &dw, &a, &k);
            fl += fb;
            nl += nb;
        }
        loads.push((fl, nl));
    }
    // inward: each subtree's wrench about its pivot, in its link's axes
    let (mut f, mut n) = (Vector3::zeros(), Vector3::zeros());
    for (l, (link, (fl, nl))) in links.iter().zip(&loads).enumerate().rev() {
        f += fl;
        n += nl;
        for j in link.joints.iter().rev() {
            out[j.col] += component(&n, j.rot.axis) * S::c(j.coef);
            (f, n) = (j.rot.apply(&f), j.rot.apply(&n)); // not as lanes, as outward
        }
        // about the parent's pivot
        n += offset(links, base, l).cross(&f);
    }
    (f, n)
}

/// A body's inertia and gravity load (Eq. 51, 58, 60, 62) about its link's
/// pivot, in the link's axes (`a` already holds `+g e_z`; `k` is
/// [`accel_field`] of `w`, `dw`).
pub fn body_load<S: Real>(
    body: &LocalBody<S>,
    w: &Vector3<S>,
    dw: &Vector3<S>,
    a: &Vector3<S>,
    k: &Matrix3<S>,
) -> (Vector3<S>, Vector3<S>) {
    match body {
        LocalBody::Rigid { mass, com, inertia } => {
            let c = *com;
            let f = (a + k * c) * *mass;
            let i = *inertia;
            let iw = w.component_mul(&i);
            (f, dw.component_mul(&i) + w.cross(&iw) + c.cross(&f))
        }
        LocalBody::Bar { mass, ends } => {
            let x = *ends;
            let acc = x.map(|xi| a + k * xi);
            let fe = Bar::end_forces(*mass, &acc[0], &acc[1], &Vector3::zeros());
            (fe[0] + fe[1], x[0].cross(&fe[0]) + x[1].cross(&fe[1]))
        }
    }
}

/// The inertia of bodies for motions `(ω; v_O)` about a point O, in some
/// axes: `T = ½(m|v_O|² + 2 v_O·(ω × h) + ωᵀ I ω)`, `h = Σ m (X − O)` the
/// first moment and `I` the rotational inertia about O.
#[derive(Clone, Debug)]
pub struct SpatialInertia<S: Real> {
    pub m: S,
    pub h: Vector3<S>,
    pub i: Matrix3<S>,
}

/// `(a·b) 1 − a bᵀ`: `Σ m pair(x, x)` is the inertia of point masses.
fn pair<S: Real>(a: &Vector3<S>, b: &Vector3<S>) -> Matrix3<S> {
    Matrix3::from_diagonal_element(a.dot(b)) - a * b.transpose()
}

/// The upper triangle of `a`, mirrored (the lower one is never computed).
fn symmetric<S: Real>(a: &Matrix3<S>) -> Matrix3<S> {
    Matrix3::from_fn(|r, c| if r <= c { a[(r, c)] } else { a[(c, r)] })
}

impl<S: Real> SpatialInertia<S> {
    pub fn zero() -> Self {
        SpatialInertia {
            m: S::zero(),
            h: Vector3::zeros(),
            i: Matrix3::zeros(),
        }
    }

    pub fn add(&mut self, o: &SpatialInertia<S>) {
        self.m += o.m;
        self.h += o.h;
        self.i += o.i;
    }

    /// Two points `x₁, x₂` (from O) with the mass tensor `m₁₁, m₂₂, m₁₂`
    /// (`T = ½ Σ_ij m_ij v_i·v_j`): `m = Σ m_ij`, `h = Σ m_ij x_j`,
    /// `I = Σ_ij m_ij pair(x_i, x_j)`.
    pub fn of_pair(x1: &Vector3<S>, x2: &Vector3<S>, m11: S, m22: S, m12: S) -> Self {
        let cross = pair(x1, x2);
        SpatialInertia {
            m: m11 + m22 + S::c(2.0) * m12,
            h: x1 * (m11 + m12) + x2 * (m22 + m12),
            i: pair(x1, x1) * m11 + pair(x2, x2) * m22 + (cross + cross.transpose()) * m12,
        }
    }

    /// A body of a link about the link's pivot, in its axes (parameters
    /// only): rigid `m`, `m c`, `I_c + m pair(c, c)`; a bar's ends with the
    /// mass tensor `m/3, m/6` (Eq. 56–57).
    pub fn of_body(body: &LocalBody<S>) -> Self {
        match body {
            LocalBody::Rigid { mass, com, inertia } => SpatialInertia {
                m: *mass,
                h: com * *mass,
                i: Matrix3::from_diagonal(inertia) + pair(com, com) * *mass,
            },
            LocalBody::Bar { mass, ends } => {
                let (m3, m6) = (*mass / S::c(3.0), *mass / S::c(6.0));
                SpatialInertia::of_pair(&ends[0], &ends[1], m3, m3, m6)
            }
        }
    }

    /// The same bodies in the axes before the rotation `rot` (x ↦ R x):
    /// `h ↦ R h`, `I ↦ R I Rᵀ = R (R I)ᵀ` (I symmetric).
    pub fn rotated(&self, rot: &Rot<S>) -> Self {
        let ri = Matrix3::from_columns(&[0, 1, 2].map(|c| rot.apply(&self.i.column(c).into())));
        let i = Matrix3::from_columns(&[0, 1, 2].map(|c| rot.apply(&ri.row(c).transpose())));
        SpatialInertia {
            m: self.m,
            h: rot.apply(&self.h),
            i: symmetric(&i),
        }
    }

    /// The same bodies about O' = O − d (d from O' to O, constant):
    /// `h + m d`, `I + pair(h, d) + pair(d, h) + m pair(d, d)`.
    pub fn shifted(&self, d: &Vector3<S>) -> Self {
        let ds = *d;
        let hd = pair(&self.h, &ds);
        SpatialInertia {
            m: self.m,
            h: self.h + ds * self.m,
            i: symmetric(&(self.i + hd + hd.transpose() + pair(&ds, &ds) * self.m)),
        }
    }

    /// The momentum `(I ω + h × v; m v + ω × h)` of the motion `(ω; v)`,
    /// i.e. `∂T/∂(ω; v)`.
    pub fn momentum(&self, w: &Vector3<S>, v: &Vector3<S>) -> (Vector3<S>, Vector3<S>) {
        (self.i * w + self.h.cross(v), v * self.m + w.cross(&self.h))
    }

    /// Adds the inertia as the 6×6 block of motions `[v; ω]` to `m`.
    pub fn add_to_twist_block(&self, m: &mut Matrix6<S>) {
        for k in 0..6 {
            let mut e = [Vector3::zeros(), Vector3::zeros()]; // (ω; v)
            e[usize::from(k < 3)][k % 3] = S::one();
            let (fw, fv) = self.momentum(&e[0], &e[1]);
            for r in 0..3 {
                m[(r, k)] += fv[r];
                m[(3 + r, k)] += fw[r];
            }
        }
    }
}

/// A column of the mass matrix as a force on the torso: the momentum `n`
/// (about the current pivot) and `f` that a unit rate of coordinate `col`
/// gives the bodies it moves, in the current link's axes.
#[derive(Clone, Copy, Debug)]
pub struct ColumnForce<S> {
    pub col: usize,
    pub n: Vector3<S>,
    pub f: Vector3<S>,
}

/// The share of the chain `links` (its base at `base` from P, in P's axes)
/// of the mass matrix w.r.t. the twist (Eq. 80–83) by composite rigid bodies in link coordinates (Featherstone, §6.2): adds
/// the rows and columns of the tail coordinates to `m` (n×n, row-major) and
/// returns the chain's composite inertia about P in P's axes and each tail
/// column's force at P in P's axes (the torso rows of that column, before
/// they are turned to world axes).
///
/// From the tip inward the composite inertia `I^c` of the links outboard of
/// a joint is in that joint's axes; the joint's motion is its unit axis at
/// the pivot, so its column force is `(I^c e; e × h)` and `M_jj = e·I^c e`.
/// Every force is carried inward (rotated, moved to the parent's pivot),
/// and each joint it passes reads its row `M_aj = e_a·n`. A coordinate that
/// drives several joints (the R3's gears) keeps one summed force; the pairs
/// of its own joints count in both orders.
pub fn crba<S: Real>(
    links: &[LocalLink<S>],
    base: &Vector3<S>,
    m: &mut [S],
    n: usize,
) -> (SpatialInertia<S>, Vec<ColumnForce<S>>) {
    let mut ic = SpatialInertia::zero();
    let mut cols: Vec<ColumnForce<S>> = Vec::with_capacity(n);
    for (l, link) in links.iter().enumerate().rev() {
        for body in &link.bodies {
            ic.add(&SpatialInertia::of_body(body));
        }
        for j in link.joints.iter().rev() {
            let k = S::c(j.coef);
            for c in &cols {
                let x = component(&c.n, j.rot.axis) * k;
                add_sym(m, n, j.col, c.col, x);
                if c.col == j.col {
                    m[j.col * n + j.col] += x; // two joints of one coordinate
                }
            }
            let e = j.rot.axis.unit::<S>() * k;
            let (fw, fv) = ic.momentum(&e, &Vector3::zeros());
            m[j.col * n + j.col] += component(&fw, j.rot.axis) * k;
            match cols.iter_mut().find(|c| c.col == j.col) {
                Some(c) => {
                    c.n += fw;
                    c.f += fv;
                }
                None => cols.push(ColumnForce {
                    col: j.col,
                    n: fw,
                    f: fv,
                }),
            }
            // into the axes before the joint: every force the same rotation
            ic = ic.rotated(&j.rot);
            S::lanes_for(cols.len(), |i| {
                let c = &mut cols[i];
                c.n = j.rot.apply(&c.n);
                c.f = j.rot.apply(&c.f);
            });
        }
        // about the parent's pivot
        let d = offset(links, base, l);
        ic = ic.shifted(d);
        let d = *d;
        S::lanes_for(cols.len(), |i| {
            let c = &mut cols[i];
            c.n += d.cross(&c.f);
        });
    }
    (ic, cols)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn accel_field_gives_the_acceleration_of_a_point() {
        let (w, dw) = (Vector3::new(0.7, -1.3, 2.1), Vector3::new(-4.0, 0.5, 3.2));
        let k = accel_field(&w, &dw);
        for r in [
            Vector3::x(),
            Vector3::new(0.0, -0.08, 0.0),
            Vector3::new(0.3, -0.2, 0.45),
        ] {
            let want = dw.cross(&r) + w.cross(&w.cross(&r));
            assert!((k * r - want).amax() < 1e-14, "{r:?}");
        }
    }

    #[test]
    fn rotated_inertia_is_r_i_rt() {
        let i = Matrix3::new(2.0, 0.3, -0.4, 0.3, 1.5, 0.25, -0.4, 0.25, 0.9);
        let body = SpatialInertia {
            m: 1.7,
            h: Vector3::new(0.1, -0.2, 0.3),
            i,
        };
        for axis in [Axis::X, Axis::Y, Axis::Z] {
            for angle in [0.0, 0.4, -2.1, 3.0] {
                let (r, m) = (Rot::new(axis, angle), axis.rot::<f64>(angle));
                let got = body.rotated(&r);
                assert!(
                    (got.i - m * i * m.transpose()).amax() < 1e-15,
                    "{axis:?} {angle}"
                );
                assert!((got.h - m * body.h).amax() < 1e-15);
                assert_eq!(got.m, body.m);
            }
        }
    }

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
            joints: vec![joint(Axis::X, 0.5), joint(Axis::Z, -0.3)],
            bodies: vec![],
            end: Vector3::zeros(),
        };
        let x = Vector3::new(0.1, -0.2, 0.05);
        let want = Axis::X.rot::<f64>(0.5) * Axis::Z.rot::<f64>(-0.3) * x;
        assert!((link.to_parent(&x) - want).amax() < 1e-15);
    }
}
