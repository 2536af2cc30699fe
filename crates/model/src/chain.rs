//! Generalized forces of loads on a serial chain of links (a tail) without
//! forming any 3×n Jacobian: the virtual-work sum `Σ Jᵀ f` (Eq. 51–67)
//! reordered as in the recursive Newton–Euler algorithm (the inverse
//! dynamics does it in link coordinates, [`crate::local`]) and central force
//! pairs (springs, cables).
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
//! composite inertias in link coordinates ([`crate::local::crba`]); the 3×n
//! Jacobians remain the definition (and serve the legs' share of Eq. 80–83).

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
