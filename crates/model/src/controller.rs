//! What a controller calls, in q and generic like the rest (so the
//! generator traces it): the solved forward dynamics (Eq. 79), the
//! minimum-norm inputs for a desired acceleration (Eq. 3 read backwards,
//! Sect. 2's Moore–Penrose inverse) and the task-space points with their
//! Jacobians and velocity-product terms `J̇ q̇`.

use nalgebra::{Matrix3, Vector3};

use crate::body::Body;
use crate::kin::{FrameKin, PointKin};
use crate::solve::{ldlt_solve, min_norm_solve};
use crate::{BaseMode, Model, Real};

/// The leg torques, the first inputs: three per leg.
pub const LEG_INPUTS: usize = 12;

/// The task-space points of [`Model::task_space`], in its order.
pub const TASK_POINTS: [&str; 9] = [
    "torso",
    "torso_rotation",
    "foot_1",
    "foot_2",
    "foot_3",
    "foot_4",
    "tail_tip",
    "tail_com",
    "com",
];

/// One task-space quantity at `(q, q̇)`: its value `x`, its Jacobian in q
/// (`ẋ = J q̇`, 3 × n row-major) and `J̇ q̇` (so `ẍ = J q̈ + J̇ q̇`).
#[derive(Clone, Debug)]
pub struct TaskPoint<S> {
    pub x: Vector3<S>,
    pub j: Vec<S>,
    pub jdqd: Vector3<S>,
}

impl Model {
    /// `E(φ)⁻¹` of [`Model::base_map`]: `φ̇ = E⁻¹ ω`. In `Exact` mode it
    /// divides by cos φ_y (the ZYX angles' singularity at φ_y = ±90°).
    pub fn base_map_inverse<S: Real>(mode: BaseMode, q: &[S]) -> Matrix3<S> {
        match mode {
            BaseMode::Paper => Matrix3::identity(),
            BaseMode::Exact => {
                let (sy, cy) = q[4].sin_cos();
                let (sz, cz) = q[5].sin_cos();
                // φ̇x = (cz ωx + sz ωy)/cy, φ̇y = −sz ωx + cz ωy, φ̇z = ωz + sy φ̇x
                let k = S::one() / cy;
                let (ax, ay) = (cz * k, sz * k);
                Matrix3::new(
                    ax,
                    ay,
                    S::zero(),
                    -sz,
                    cz,
                    S::zero(),
                    sy * ax,
                    sy * ay,
                    S::one(),
                )
            }
        }
    }

    /// Eq. 79 solved: `q̈` from `M ν̇ = A u − ID(q, ν, 0)` with `ν = B q̇`,
    /// then `q̈ = B⁻¹ (ν̇ − Ḃ q̇)`. Also returns the LDLᵀ pivots of M (all
    /// positive iff M is positive definite).
    pub fn forward_dynamics_solved<S: Real>(
        &self,
        mode: BaseMode,
        q: &[S],
        qd: &[S],
        u: &[S],
    ) -> (Vec<S>, Vec<S>) {
        let (n, c) = (self.n(), self.n_inputs());
        let zero = vec![S::zero(); n];
        let (nu, bdot_qd, _) = Self::to_twist(mode, q, qd, &zero);
        let m = self.mass_matrix_twist(q);
        let a = self.actuation_twist(q);
        let bias = self.inverse_dynamics_twist(q, &nu, &zero);
        let rhs: Vec<S> = (0..n)
            .map(|r| (0..c).fold(S::zero(), |s, j| s + a[r * c + j] * u[j]) - bias[r])
            .collect();
        let (nud, pivots) = ldlt_solve(&m, n, &rhs);
        let mut qdd: Vec<S> = (0..n).map(|i| nud[i] - bdot_qd[i]).collect();
        let einv = Self::base_map_inverse(mode, q);
        let w = einv * Vector3::new(qdd[3], qdd[4], qdd[5]);
        qdd[3..6].copy_from_slice(w.as_slice());
        (qdd, pivots)
    }

    /// The minimum-norm inputs that give `q̈`: `u = A⁺ ID(q, q̇, q̈)` (in
    /// twist coordinates, the same u), and the diagonal of R in `Aᵀ = Q R`,
    /// which vanishes where A loses row rank (the inputs cannot give every
    /// q̈: then no u does).
    pub fn min_norm_actuation<S: Real>(
        &self,
        mode: BaseMode,
        q: &[S],
        qd: &[S],
        qdd: &[S],
    ) -> (Vec<S>, Vec<S>) {
        let (nu, nud, _) = Self::to_twist(mode, q, qd, qdd);
        let tau = self.inverse_dynamics_twist(q, &nu, &nud);
        let a = self.actuation_twist(q);
        min_norm_solve(&a, self.n(), self.n_inputs(), &tau)
    }

    /// The minimum-norm leg torques that give the torso rows of Eq. 3 at
    /// `q̈`, the tail's inputs `u_tail` given (the legs act on the torso
    /// rows only): `u_legs = A_bl⁺ (ID_b − (A_t u_tail)_b)`, as the statics
    /// do for the USRT. With R's diagonal as [`Model::min_norm_actuation`].
    pub fn min_norm_leg_torques<S: Real>(
        &self,
        mode: BaseMode,
        q: &[S],
        qd: &[S],
        qdd: &[S],
        u_tail: &[S],
    ) -> (Vec<S>, Vec<S>) {
        let c = self.n_inputs();
        let (nu, nud, _) = Self::to_twist(mode, q, qd, qdd);
        let tau = self.inverse_dynamics_twist(q, &nu, &nud);
        let a = self.actuation_twist(q);
        let legs: Vec<S> = (0..6)
            .flat_map(|r| a[r * c..r * c + LEG_INPUTS].iter().copied())
            .collect();
        let rhs: Vec<S> = (0..6)
            .map(|r| {
                let tail = a[r * c + LEG_INPUTS..(r + 1) * c].iter().zip(u_tail);
                tail.fold(tau[r], |s, (x, t)| s - *x * *t)
            })
            .collect();
        min_norm_solve(&legs, 6, LEG_INPUTS, &rhs)
    }

    /// Hybrid dynamics of the stance: the torso's accelerations `q̈_b`
    /// (6) and the tail's inputs `u_tail` given, the tail's accelerations
    /// and the minimum-norm leg torques (the legs act on the torso rows
    /// only). In the twist, with `h = A_t u_tail − ID(q, ν, 0)`:
    /// `M_tt ν̇_t = h_t − M_tb ν̇_b` (LDLᵀ), then
    /// `A_bl u_legs = M_bb ν̇_b + M_bt ν̇_t − h_b` (minimum norm); the tail's
    /// ν̇ is its q̈. Returns `(u_legs, q̈_t, the pivots of M_tt, R's diagonal
    /// of the legs' block)`: a balance controller's computed torque.
    pub fn hybrid_dynamics<S: Real>(
        &self,
        mode: BaseMode,
        q: &[S],
        qd: &[S],
        qdd_torso: &[S],
        u_tail: &[S],
    ) -> [Vec<S>; 4] {
        let (n, c) = (self.n(), self.n_inputs());
        let m_t = n - 6;
        let zero = vec![S::zero(); n];
        let mut qdd = zero.clone();
        qdd[..6].copy_from_slice(qdd_torso);
        // the torso's twist rates (the tail's q̈ enters ν̇ as itself)
        let (nu, nud, _) = Self::to_twist(mode, q, qd, &qdd);
        let mass = self.mass_matrix_twist(q);
        let m = |r: usize, k: usize| mass[r.min(k) * n + r.max(k)];
        let a = self.actuation_twist(q);
        let bias = self.inverse_dynamics_twist(q, &nu, &zero);
        let h: Vec<S> = (0..n)
            .map(|r| {
                let tail = a[r * c + LEG_INPUTS..(r + 1) * c].iter().zip(u_tail);
                tail.fold(-bias[r], |s, (x, t)| s + *x * *t)
            })
            .collect();
        let mtt: Vec<S> = (0..m_t * m_t)
            .map(|i| m(6 + i / m_t, 6 + i % m_t))
            .collect();
        let rhs: Vec<S> = (0..m_t)
            .map(|i| (0..6).fold(h[6 + i], |s, k| s - m(6 + i, k) * nud[k]))
            .collect();
        let (qdd_tail, pivots) = ldlt_solve(&mtt, m_t, &rhs);
        let legs: Vec<S> = (0..6)
            .flat_map(|r| a[r * c..r * c + LEG_INPUTS].iter().copied())
            .collect();
        let torso: Vec<S> = (0..6)
            .map(|r| {
                let b = (0..6).fold(-h[r], |s, k| s + m(r, k) * nud[k]);
                (0..m_t).fold(b, |s, k| s + m(r, 6 + k) * qdd_tail[k])
            })
            .collect();
        let (u_legs, diag) = min_norm_solve(&legs, 6, LEG_INPUTS, &torso);
        [u_legs, qdd_tail, pivots, diag]
    }

    /// The points of [`TASK_POINTS`] at `(q, q̇)`, world frame:
    /// - `torso`: the point P (`q[0..3]`);
    /// - `torso_rotation`: `x` the angles φ, `J q̇` the angular velocity ω;
    /// - `foot_i`: foot i from P in the torso's axes, `Rᵀ (F_i − P)` (the
    ///   feet are pinned, so in the world they do not move);
    /// - `tail_tip`, `tail_com`: the tail's last joint point and its centre
    ///   of mass; `com`: the whole robot's centre of mass.
    ///
    /// From the kinematics at `ν = B q̇` and `ν̇ = Ḃ q̇` (q̈ = 0), where each
    /// point's acceleration is `J̇ q̇` and `J = J_ν B`.
    pub fn task_space<S: Real>(&self, mode: BaseMode, q: &[S], qd: &[S]) -> Vec<TaskPoint<S>> {
        let n = self.n();
        let zero = vec![S::zero(); n];
        let (nu, nud, e) = Self::to_twist(mode, q, qd, &zero);
        let k = self.kinematics(q, &nu, &nud);
        // J_ν B: the columns of ω through E
        let in_q = |j: &crate::kin::Jac<S>| -> Vec<S> {
            let mut out = vec![S::zero(); 3 * n];
            for r in 0..3 {
                for col in 0..n {
                    out[r * n + col] = j[(r, col)];
                }
                for col in 0..3 {
                    out[r * n + 3 + col] =
                        (0..3).fold(S::zero(), |s, l| s + j[(r, 3 + l)] * e[(l, col)]);
                }
            }
            out
        };
        let point = |p: &PointKin<S>| TaskPoint {
            x: p.p,
            j: in_q(&p.j),
            jdqd: p.a,
        };
        let mut out = vec![
            point(&k.p),
            TaskPoint {
                x: Vector3::new(q[3], q[4], q[5]),
                j: in_q(&k.torso.jw),
                jdqd: k.torso.dw,
            },
        ];
        out.extend(
            k.legs
                .iter()
                .map(|leg| relative(&k.torso, &k.p, &leg.foot, &in_q)),
        );
        out.push(point(k.tail.joints.last().expect("a tail has a tip")));
        out.push(com(&k.tail.bodies, &point));
        out.push(com(&self.bodies(&k), &point));
        out
    }
}

/// `Rᵀ (F − P)` with its Jacobian and `J̇ q̇`: with `d = F − P`,
/// `ṙ = Rᵀ (ḋ − ω × d)` and `r̈ = Rᵀ (d̈ − ω̇ × d − 2 ω × ḋ + ω × (ω × d))`.
fn relative<S: Real>(
    torso: &FrameKin<S>,
    p: &PointKin<S>,
    f: &PointKin<S>,
    in_q: &impl Fn(&crate::kin::Jac<S>) -> Vec<S>,
) -> TaskPoint<S> {
    let rt = torso.r.transpose();
    let (d, dd, ddd) = (f.p - p.p, f.v - p.v, f.a - p.a);
    let (w, dw) = (torso.w, torso.dw);
    // J_d + [d]× J_ω: −ω × d = d × ω
    let mut jd = &f.j - &p.j;
    for col in 0..jd.ncols() {
        let c = jd.column(col) + d.cross(&torso.jw.column(col).into_owned());
        jd.set_column(col, &(rt * c));
    }
    let acc = ddd - dw.cross(&d) - w.cross(&dd) * S::c(2.0) + w.cross(&w.cross(&d));
    TaskPoint {
        x: rt * d,
        j: in_q(&jd),
        jdqd: rt * acc,
    }
}

/// The bodies' centre of mass: their COMs (a bar's is its middle) weighted
/// by mass.
fn com<S: Real>(bodies: &[Body<S>], point: &impl Fn(&PointKin<S>) -> TaskPoint<S>) -> TaskPoint<S> {
    let mut total = S::zero();
    let mut sum: Option<TaskPoint<S>> = None;
    for b in bodies {
        let (m, c) = match b {
            Body::Rigid(r) => (r.mass, point(&r.com)),
            Body::Bar(bar) => {
                let (a, b) = (point(&bar.ends[0]), point(&bar.ends[1]));
                let half = S::c(0.5);
                let mid = TaskPoint {
                    x: (a.x + b.x) * half,
                    j: a.j
                        .iter()
                        .zip(&b.j)
                        .map(|(x, y)| (*x + *y) * half)
                        .collect(),
                    jdqd: (a.jdqd + b.jdqd) * half,
                };
                (bar.mass, mid)
            }
        };
        total += m;
        sum = Some(match sum {
            None => TaskPoint {
                x: c.x * m,
                j: c.j.iter().map(|x| *x * m).collect(),
                jdqd: c.jdqd * m,
            },
            Some(s) => TaskPoint {
                x: s.x + c.x * m,
                j: s.j.iter().zip(&c.j).map(|(x, y)| *x + *y * m).collect(),
                jdqd: s.jdqd + c.jdqd * m,
            },
        });
    }
    let s = sum.expect("a robot has bodies");
    let inv = S::one() / total;
    TaskPoint {
        x: s.x * inv,
        j: s.j.iter().map(|x| *x * inv).collect(),
        jdqd: s.jdqd * inv,
    }
}
