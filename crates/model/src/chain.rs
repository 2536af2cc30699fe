//! Generalized forces of loads on a serial chain of links (a tail) without
//! forming any 3×n Jacobian: the virtual-work sum `Σ Jᵀ f` (Eq. 51–67)
//! reordered as in the recursive Newton–Euler algorithm (the inverse
//! dynamics does it in link coordinates, [`crate::local`]), central force
//! pairs (springs, cables) and the composite mass matrix.
//!
//! Why it equals `Σ Jᵀ f`. Link ℓ hangs on link ℓ−1 (link −1 is the torso) by
//! a joint with pivot `o_ℓ` and axes `u` ([`JointAxis`]). By construction of
//! the Jacobians ([`FrameKin::joint`](crate::kin::FrameKin::joint), [`PointKin::offset`](crate::kin::PointKin::offset):
//! `J_X = J_P − r̃ J_ω`) a point X fixed to link ℓ has, in the column c of a
//! tail coordinate, `Σ coef·u × (X − o)` over the joint axes at or inboard of
//! ℓ that c drives, and in the torso columns `[I, −(X − P)~]`; a body's `J_ω`
//! has `Σ coef·u` in column c and `[0, I]` in the torso columns. So for forces
//! `f_k` at points `X_k` and moments `τ_k` on the links,
//!
//! ```text
//! (Σ Jᵀf)_c = Σ_axes of c  coef·u · N_ℓ,   N_ℓ = Σ_{k outboard of o_ℓ} τ_k + (X_k − o_ℓ) × f_k,
//! (Σ Jᵀf)_v = Σ_k f_k,                     (Σ Jᵀf)_ω = Σ_k τ_k + (X_k − P) × f_k,
//! ```
//!
//! and `N_ℓ` is accumulated from the tip: the wrench of links ℓ+1… about
//! `o_{ℓ+1}`, moved to `o_ℓ` (`N += (o_{ℓ+1} − o_ℓ) × F`), plus link ℓ's own.
//! Equal to round-off. The mass matrix of the chain is done the same way, by
//! composite inertias ([`composite_mass`]); the 3×n Jacobians remain the
//! definition (and serve the torso's and legs' share of Eq. 80–83).

use crate::kin::JointAxis;
use crate::Real;
use nalgebra::Vector3;

/// A force `f` and a moment `n` about the point `about` (world frame).
#[derive(Clone, Debug)]
pub struct Wrench<S: Real> {
    pub f: Vector3<S>,
    pub n: Vector3<S>,
    pub about: Vector3<S>,
}

impl<S: Real> Wrench<S> {
    pub fn zero(about: Vector3<S>) -> Self {
        Wrench {
            f: Vector3::zeros(),
            n: Vector3::zeros(),
            about,
        }
    }
    /// Adds the force `f` acting at the point `at`.
    pub fn add_force(&mut self, at: &Vector3<S>, f: &Vector3<S>) {
        self.f += f;
        self.n += (at - self.about).cross(f);
    }
    /// Adds the torso rows `[F; N about P]` of `Σ Jᵀ f` (twist ν = [v; ω; …])
    /// to `out`; the wrench must be about P.
    pub fn add_to_torso_rows(&self, out: &mut [S]) {
        for k in 0..3 {
            out[k] += self.f[k];
            out[3 + k] += self.n[k];
        }
    }
}

/// A link of a chain: the joint that connects it to the previous link (or the
/// torso, for the first), its pivot and its axes.
#[derive(Clone, Debug)]
pub struct ChainLink<S: Real> {
    pub pivot: Vector3<S>,
    pub axes: Vec<JointAxis<S>>,
}

impl<S: Real> ChainLink<S> {
    /// Adds `Σ coef·u·n` of the link's axes to `out`, `w` about the pivot.
    fn add_axis_forces(&self, w: &Wrench<S>, out: &mut [S]) {
        for ax in &self.axes {
            out[ax.col] += ax.u.dot(&w.n) * S::c(ax.coef);
        }
    }

    /// A central force pair between this link and the previous one (or the
    /// torso): `f` at the point `b` on this link, `−f` at a point A on the
    /// previous link, `f ∥ b − A` (a spring or a straight cable segment).
    /// In every column of the torso and of the joints inboard of this link
    /// both points have the same entries (see the module note), so the pair
    /// gives `f − f = 0` and `u·((b − A) × f) = 0` there; A does not move
    /// with this link's joint, so only its axes get `coef·u·((b − o) × f)`;
    /// outboard joints move neither point. Adds that to `out`.
    pub fn add_central_pair(&self, b: &Vector3<S>, f: &Vector3<S>, out: &mut [S]) {
        let mut w = Wrench::zero(self.pivot);
        w.add_force(b, f);
        self.add_axis_forces(&w, out);
    }
}

/// The inertia of bodies for motions `(ω; v_O)` about a point O (world axes):
/// `T = ½(m|v_O|² + 2 v_O·(ω × h) + ωᵀ I ω)`, `h = Σ m (X − O)` the first
/// moment and `I` the rotational inertia about O.
#[derive(Clone, Debug)]
pub struct SpatialInertia<S: Real> {
    pub m: S,
    pub h: Vector3<S>,
    pub i: nalgebra::Matrix3<S>,
}

impl<S: Real> SpatialInertia<S> {
    pub fn zero() -> Self {
        SpatialInertia {
            m: S::zero(),
            h: Vector3::zeros(),
            i: nalgebra::Matrix3::zeros(),
        }
    }
    pub fn add(&mut self, o: &SpatialInertia<S>) {
        self.m += o.m;
        self.h += o.h;
        self.i += o.i;
    }
    /// Two points `x₁, x₂` (from O) with the mass tensor `m₁₁, m₂₂, m₁₂`
    /// (`T = ½ Σ_ij m_ij v_i·v_j`): `m = Σ m_ij`, `h = Σ m_ij x_j`,
    /// `I = Σ_ij m_ij (x_i·x_j 1 − x_i x_jᵀ)`.
    pub fn of_pair(x1: &Vector3<S>, x2: &Vector3<S>, m11: f64, m22: f64, m12: f64) -> Self {
        let pair = |a: &Vector3<S>, b: &Vector3<S>| {
            nalgebra::Matrix3::from_diagonal_element(a.dot(b)) - a * b.transpose()
        };
        let cross = pair(x1, x2);
        SpatialInertia {
            m: S::c(m11 + m22 + 2.0 * m12),
            h: x1 * S::c(m11 + m12) + x2 * S::c(m22 + m12),
            i: pair(x1, x1) * S::c(m11)
                + pair(x2, x2) * S::c(m22)
                + (cross + cross.transpose()) * S::c(m12),
        }
    }

    /// Adds the 6×6 block of the twist's `[v; ω]` (O = P) to `m` (n×n, row-major).
    pub fn add_to_torso_block(&self, m: &mut [S], n: usize) {
        for k in 0..6 {
            let mut e = [Vector3::zeros(), Vector3::zeros()]; // (ω; v)
            e[usize::from(k < 3)][k % 3] = S::one();
            let (fw, fv) = self.momentum(&e[0], &e[1]);
            for r in 0..3 {
                m[r * n + k] += fv[r];
                m[(3 + r) * n + k] += fw[r];
            }
        }
    }

    /// The momentum `(I ω + h × v; m v + ω × h)` of the motion `(ω; v)`, i.e.
    /// `∂T/∂(ω; v)`.
    pub fn momentum(&self, w: &Vector3<S>, v: &Vector3<S>) -> (Vector3<S>, Vector3<S>) {
        (self.i * w + self.h.cross(v), v * self.m + w.cross(&self.h))
    }
}

/// One joint axis as a motion about the reference point: `coef·(u; (o − O) × u)`.
struct Motion<S: Real> {
    link: usize,
    col: usize,
    w: Vector3<S>,
    v: Vector3<S>,
}

/// `m[r][c] += x` and, off the diagonal, `m[c][r] += x`.
fn add_sym<S: Real>(m: &mut [S], n: usize, r: usize, c: usize, x: S) {
    m[r * n + c] += x;
    if r != c {
        m[c * n + r] += x;
    }
}

/// The chain's share of the mass matrix w.r.t. the twist (Eq. 80–83, composite
/// rigid-body form), added to `m` (n×n, row-major). `inertia(ℓ, I)` adds the
/// inertia of link ℓ's bodies about `about` (the torso point P) to `I`.
///
/// Why it equals `Σ Jᵀ A J`: with the Jacobian columns of the module note,
/// column c moves a body on link ℓ by the motion `Σ S_a` about P over the axes
/// a of c at or inboard of ℓ, `S_a = coef·(u; (o − P) × u)`; a torso column by
/// the unit motion `(0; e_k)` (v) or `(e_k; 0)` (ω). The body's share of
/// `M[c, d]` is `Σ_{a, b} S_aᵀ I_body S_b` (its kinetic energy is `½ SᵀI S`), so
/// summing over the bodies moved by both a and b — those outboard of the
/// outer of the two, link ℓ_b — gives `S_aᵀ I^c_{ℓ_b} S_b` with the composite
/// inertia `I^c_ℓ` of links ℓ, ℓ+1, … (accumulated from the tip).
pub fn composite_mass<S: Real>(
    links: &[ChainLink<S>],
    about: Vector3<S>,
    mut inertia: impl FnMut(usize, &mut SpatialInertia<S>),
    m: &mut [S],
    n: usize,
) {
    let mut ic = vec![SpatialInertia::zero(); links.len()];
    let mut acc = SpatialInertia::zero();
    for l in (0..links.len()).rev() {
        let mut own = SpatialInertia::zero();
        inertia(l, &mut own);
        acc.add(&own);
        ic[l] = acc.clone();
    }
    let motions: Vec<Motion<S>> = links
        .iter()
        .enumerate()
        .flat_map(|(l, link)| {
            let d = link.pivot - about;
            link.axes.iter().map(move |ax| {
                let k = S::c(ax.coef);
                Motion {
                    link: l,
                    col: ax.col,
                    w: ax.u * k,
                    v: d.cross(&ax.u) * k,
                }
            })
        })
        .collect();
    for (ib, b) in motions.iter().enumerate() {
        let (fw, fv) = ic[b.link].momentum(&b.w, &b.v);
        for k in 0..3 {
            add_sym(m, n, k, b.col, fv[k]);
            add_sym(m, n, 3 + k, b.col, fw[k]);
        }
        for (ia, a) in motions[..=ib].iter().enumerate() {
            let x = a.w.dot(&fw) + a.v.dot(&fv);
            if ia == ib {
                m[b.col * n + b.col] += x;
            } else {
                add_sym(m, n, a.col, b.col, x);
                if a.col == b.col {
                    // two axes of one coordinate (the R3's gears): both orders
                    m[b.col * n + b.col] += x;
                }
            }
        }
    }
    // torso × torso: the whole chain moved by the unit motions of ν's first six
    if let Some(ic0) = ic.first() {
        ic0.add_to_torso_block(m, n);
    }
}
