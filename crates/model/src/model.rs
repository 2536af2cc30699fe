//! The assembled model: Eq. 3 (inverse dynamics and generalized actuation),
//! the mass matrix both ways (Eq. 80–83 and Eq. 84), and the two base modes.

use crate::body::Body;
use crate::chain::Wrench;
use crate::file::ModelFile;
use crate::kin::{add_sym, pv, rot_x, rot_y, rot_z, FrameKin, Jac, PointKin};
use crate::local::LocalBody;
use crate::quadruped::LegKin;
use crate::tail::{TailKin, TailParams, TailState, TailTopology};
use crate::{with_tail, ModelError, Real};
use nalgebra::{Matrix3, Matrix6, Vector3};
use serde::{Deserialize, Serialize};

/// How the torso's angular velocity follows from φ̇ (MODEL.md).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BaseMode {
    /// `ω = E(φ)·φ̇`, `ω̇ = E·φ̈ + Ė·φ̇`: conservative, the default.
    #[default]
    Exact,
    /// Eq. 5–6 as printed, `ω = φ̇`, `ω̇ = φ̈` (small-angle).
    Paper,
}

impl std::str::FromStr for BaseMode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "exact" => Ok(BaseMode::Exact),
            "paper" => Ok(BaseMode::Paper),
            _ => Err(format!("unknown base mode `{s}` (expected exact or paper)")),
        }
    }
}

impl std::fmt::Display for BaseMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            BaseMode::Exact => "exact",
            BaseMode::Paper => "paper",
        })
    }
}

/// Positions, rates, accelerations and Jacobians of every body at one state.
#[derive(Clone, Debug)]
pub struct Kinematics<S: Real> {
    pub torso: FrameKin<S>,
    pub p: PointKin<S>,
    pub legs: Vec<LegKin<S>>,
    /// The tail base point T.
    pub tail_base: PointKin<S>,
    pub tail: TailKin<S>,
}

/// A quadruped with one tail.
#[derive(Clone, Debug, PartialEq)]
pub struct Model {
    pub file: ModelFile,
}

impl Model {
    pub fn new(file: ModelFile) -> Self {
        Model { file }
    }
    pub fn name(&self) -> &str {
        &self.file.name
    }
    pub fn tail(&self) -> &TailParams {
        &self.file.tail
    }
    /// `n = 6 + m`
    pub fn n(&self) -> usize {
        6 + self.file.tail.dof()
    }
    /// 12 leg torques, then the tail's inputs.
    pub fn n_inputs(&self) -> usize {
        12 + self.file.tail.n_inputs()
    }
    /// Names of q: `px, py, pz, phi_x, phi_y, phi_z`, then the tail's.
    pub fn coordinate_names(&self) -> Vec<String> {
        let mut v: Vec<String> = ["px", "py", "pz", "phi_x", "phi_y", "phi_z"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        v.extend(self.file.tail.coordinate_names());
        v
    }
    pub fn input_names(&self) -> Vec<String> {
        let mut v = Vec::new();
        for i in 1..=4 {
            for j in ["ha", "hb", "k"] {
                v.push(format!("tau_{j}_{i} [N·m]"));
            }
        }
        v.extend(self.file.tail.input_names());
        v
    }
    /// The initial state of MODEL.md: `p` from the model file, φ = 0, the
    /// given tail coordinates.
    pub fn initial_q(&self, tail: &[f64]) -> Vec<f64> {
        let mut q = self.file.quadruped.initial_position.to_vec();
        q.extend([0.0; 3]);
        q.extend_from_slice(tail);
        q
    }

    /// Kinematics at `(q, ν, ν̇)`, ν the twist `[v; ω; q̇_t]`.
    pub fn kinematics<S: Real>(&self, q: &[S], nu: &[S], nud: &[S]) -> Kinematics<S> {
        let quad = &self.file.quadruped;
        let (torso, p) = self.torso_kinematics(q, nu, nud);
        let legs = Vec::from(S::lanes::<_, 4>(|i| quad.leg(i, &torso, &p)));
        let tail_base = p.offset_local(&torso, &pv(&quad.tail_base));
        let x = TailState {
            q: &q[6..],
            qd: &nu[6..],
            qdd: &nud[6..],
        };
        let links = with_tail!(&self.file.tail, t => t.chain(x));
        let tail = TailKin::new(&torso, &tail_base, &links);
        Kinematics {
            torso,
            p,
            legs,
            tail_base,
            tail,
        }
    }

    /// The torso's frame and its point P at `(q, ν, ν̇)`.
    fn torso_kinematics<S: Real>(
        &self,
        q: &[S],
        nu: &[S],
        nud: &[S],
    ) -> (FrameKin<S>, PointKin<S>) {
        let n = self.n();
        // Eq. 4: S_R_P = Rz(φz)·Ry(φy)·Rx(φx)
        let r = rot_z(q[5]) * rot_y(q[4]) * rot_x(q[3]);
        let mut jw = Jac::zeros(n);
        let mut jp = Jac::zeros(n);
        for k in 0..3 {
            jp[(k, k)] = S::one();
            jw[(k, 3 + k)] = S::one();
        }
        let v3s = |x: &[S]| Vector3::new(x[0], x[1], x[2]);
        let torso = FrameKin {
            r,
            w: v3s(&nu[3..6]),
            dw: v3s(&nud[3..6]),
            jw,
        };
        let p = PointKin {
            p: v3s(&q[0..3]),
            v: v3s(&nu[0..3]),
            a: v3s(&nud[0..3]),
            j: jp,
        };
        (torso, p)
    }

    /// Every body: the torso, thigh and shank of each leg, the tail's links.
    pub fn bodies<S: Real>(&self, k: &Kinematics<S>) -> Vec<Body<S>> {
        let quad = &self.file.quadruped;
        let mut b = vec![quad.torso(&k.torso, &k.p)];
        for leg in &k.legs {
            b.extend(quad.leg_bodies(leg));
        }
        b.extend(k.tail.bodies.iter().cloned());
        b
    }

    /// Right-hand side of Eq. 3 w.r.t. the twist: `Σ Jᵀ·loads` of every body
    /// (Eq. 51, 58, 59–62) plus the tail's springs and damping (Eq. 63–65).
    /// The tail's share is summed by the recursive Newton–Euler passes of
    /// [`crate::local`], the legs' by
    /// [`crate::quadruped::QuadrupedParams::add_leg_loads`], all in P's axes.
    pub fn inverse_dynamics_twist<S: Real>(&self, q: &[S], nu: &[S], nud: &[S]) -> Vec<S> {
        let quad = &self.file.quadruped;
        let (torso, p) = self.torso_kinematics(q, nu, nud);
        let r = &torso.r;
        let rt = r.transpose();
        // P's rates in its own axes; gravity joins p̈ (loads are m(a + g e_z))
        let (wp, dwp) = (rt * torso.w, rt * torso.dw);
        let g_p = rt * Vector3::new(S::zero(), S::zero(), S::param(&self.file.gravity));
        let a0 = rt * p.a + g_p;
        let mut out = vec![S::zero(); self.n()];
        // the wrench on the torso about P in P's axes, rotated once at the end:
        // the torso's own (COM at P, Eq. 51–52), the legs', the tail's
        let torso_body = LocalBody::Rigid {
            mass: S::param(&quad.torso_mass),
            com: Vector3::zeros(),
            inertia: quad.torso_inertia::<S>().diagonal(),
        };
        let k = crate::local::accel_field(&wp, &dwp);
        let (f, n) = crate::local::body_load(&torso_body, &wp, &dwp, &a0, &k);
        let mut w = Wrench {
            f,
            n,
            about: Vector3::zeros(),
        };
        // each leg's wrench on its own (the generator runs them as lanes)
        let legs: [Wrench<S>; 4] = S::lanes(|i| {
            let mut wl = Wrench::zero(Vector3::zeros());
            quad.add_leg_loads(&quad.leg(i, &torso, &p), &g_p, &mut wl);
            wl
        });
        for l in &legs {
            w.f += l.f;
            w.n += l.n;
        }
        let x = TailState {
            q: &q[6..],
            qd: &nu[6..],
            qdd: &nud[6..],
        };
        let links = with_tail!(&self.file.tail, t => t.chain(x));
        let (ft, nt) = crate::local::rnea(&links, &pv(&quad.tail_base), &wp, &dwp, &a0, &mut out);
        w.f += ft;
        w.n += nt;
        Wrench {
            f: r * w.f,
            n: r * w.n,
            about: p.p,
        }
        .add_to_torso_rows(&mut out);
        with_tail!(&self.file.tail, t => t.add_passive_loads(&links, x, &mut out));
        out
    }

    /// Mass matrix w.r.t. the twist, composite form (Eq. 80–83), row-major:
    /// `Σ JᵀAJ` for the torso and the legs' bars, composite inertias in link
    /// coordinates for the tail chain ([`crate::local::crba`]).
    pub fn mass_matrix_twist<S: Real>(&self, q: &[S]) -> Vec<S> {
        let n = self.n();
        let z = vec![S::zero(); n];
        let quad = &self.file.quadruped;
        let (torso, p) = self.torso_kinematics(q, &z, &z);
        let mut m = vec![S::zero(); n * n];
        // the tail's rows and columns, its share of the torso block in P's axes
        let x = TailState {
            q: &q[6..],
            qd: &z[6..],
            qdd: &z[6..],
        };
        let links = with_tail!(&self.file.tail, t => t.chain(x));
        let (tail, mut cols) = crate::local::crba(&links, &pv(&quad.tail_base), &mut m, n);
        // the tail columns' torso rows in world axes, B·(f; n), while the
        // forces are at hand
        let r = &torso.r;
        S::lanes_for(cols.len(), |i| {
            let c = &mut cols[i];
            (c.f, c.n) = (r * c.f, r * c.n);
        });
        // torso (COM at P, Eq. 81–82), legs and tail in P's axes
        let mut mp = Matrix6::<S>::zeros();
        for k in 0..3 {
            mp[(k, k)] = S::param(&quad.torso_mass);
        }
        mp.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&quad.torso_inertia::<S>());
        let legs: [Matrix6<S>; 4] = S::lanes(|i| {
            let mut ml = Matrix6::zeros();
            quad.add_leg_mass(&quad.leg(i, &torso, &p), &mut ml);
            ml
        });
        for ml in &legs {
            mp += ml;
        }
        tail.add_to_twist_block(&mut mp);
        // to world axes: B mp Bᵀ, B = blkdiag(R, R), by 3×3 blocks R X Rᵀ of
        // the (v, v), (v, ω) and (ω, ω) blocks side by side; the (ω, v) block
        // is the transpose of (v, ω)
        let at = [(0, 0), (0, 3), (3, 3)];
        let blocks: [Matrix3<S>; 3] = S::lanes(|k| {
            let (i, c) = at[k];
            r * mp.fixed_view::<3, 3>(i, c) * r.transpose()
        });
        for ((i0, c0), x) in at.iter().zip(&blocks) {
            for i in 0..3 {
                for c in 0..3 {
                    if i0 + i <= c0 + c {
                        add_sym(&mut m, n, i0 + i, c0 + c, x[(i, c)]);
                    }
                }
            }
        }
        for c in &cols {
            for k in 0..3 {
                add_sym(&mut m, n, k, c.col, c.f[k]);
                add_sym(&mut m, n, 3 + k, c.col, c.n[k]);
            }
        }
        m
    }

    /// Generalized actuation `[J_qaᵀ J_taᵀ]` w.r.t. the twist (Eq. 68–78),
    /// n × n_inputs, row-major.
    pub fn actuation_twist<S: Real>(&self, q: &[S]) -> Vec<S> {
        let (n, c) = (self.n(), self.n_inputs());
        let z = vec![S::zero(); n];
        let k = self.kinematics(q, &z, &z);
        let mut a = vec![S::zero(); n * c];
        for (i, leg) in k.legs.iter().enumerate() {
            self.file.quadruped.add_leg_actuation(i, leg, &mut a, c);
        }
        with_tail!(&self.file.tail, t => t.add_actuation(&k.tail, &mut a, c, 12));
        a
    }

    /// The 12 leg joint angles `[θ_ha,1, θ_hb,1, θ_k,1, …]` (Eq. 8–10).
    pub fn leg_angles<S: Real>(&self, q: &[S]) -> Vec<S> {
        let quad = &self.file.quadruped;
        let n = self.n();
        let r = rot_z(q[5]) * rot_y(q[4]) * rot_x(q[3]);
        let torso = FrameKin {
            r,
            w: Vector3::zeros(),
            dw: Vector3::zeros(),
            jw: Jac::zeros(n),
        };
        let p = PointKin {
            p: Vector3::new(q[0], q[1], q[2]),
            v: Vector3::zeros(),
            a: Vector3::zeros(),
            j: Jac::zeros(n),
        };
        (0..4)
            .flat_map(|i| {
                quad.leg(i, &torso, &p)
                    .theta
                    .iter()
                    .copied()
                    .collect::<Vec<_>>()
            })
            .collect()
    }

    // ---- the base modes: maps between q̇ and the twist ν = B q̇ ----

    /// `B = blkdiag(I₃, E, I_m)` and `Ḃ q̇` for the mode.
    pub fn base_map<S: Real>(mode: BaseMode, q: &[S], qd: &[S]) -> (Matrix3<S>, Vector3<S>) {
        match mode {
            BaseMode::Paper => (Matrix3::identity(), Vector3::zeros()),
            BaseMode::Exact => {
                let (sy, cy) = q[4].sin_cos();
                let (sz, cz) = q[5].sin_cos();
                let e1 = Vector3::new(cz * cy, sz * cy, -sy); // Rz Ry e_x
                let e2 = Vector3::new(-sz, cz, S::zero()); // Rz e_y
                let e3 = Vector3::new(S::zero(), S::zero(), S::one());
                let (dx, dy, dz) = (qd[3], qd[4], qd[5]);
                // d/dt of the columns: e1 turns with φ̇z e_z + φ̇y e2, e2 with φ̇z e_z
                let wzy = e3 * dz + e2 * dy;
                let edot = wzy.cross(&e1) * dx + e3.cross(&e2) * (dz * dy);
                (Matrix3::from_columns(&[e1, e2, e3]), edot)
            }
        }
    }

    /// `ν = B q̇`, `ν̇ = B q̈ + Ḃ q̇` and E (for [`force_to_q`](Self::force_to_q)).
    pub fn to_twist<S: Real>(
        mode: BaseMode,
        q: &[S],
        qd: &[S],
        qdd: &[S],
    ) -> (Vec<S>, Vec<S>, Matrix3<S>) {
        let (mut nu, mut nud) = (qd.to_vec(), qdd.to_vec());
        let e = Self::to_twist_into(mode, q, qd, qdd, &mut nu, &mut nud);
        (nu, nud, e)
    }

    /// [`to_twist`](Self::to_twist) into `nu` and `nud` (length n), no heap.
    pub fn to_twist_into<S: Real>(
        mode: BaseMode,
        q: &[S],
        qd: &[S],
        qdd: &[S],
        nu: &mut [S],
        nud: &mut [S],
    ) -> Matrix3<S> {
        let (e, edot) = Self::base_map(mode, q, qd);
        nu.copy_from_slice(qd);
        nud.copy_from_slice(qdd);
        let w = e * Vector3::new(qd[3], qd[4], qd[5]);
        let dw = e * Vector3::new(qdd[3], qdd[4], qdd[5]) + edot;
        for k in 0..3 {
            nu[3 + k] = w[k];
            nud[3 + k] = dw[k];
        }
        e
    }

    /// `Bᵀ x` for a generalized force x (rows 3..6 mapped by Eᵀ).
    pub fn force_to_q<S: Real>(e: &Matrix3<S>, x: &mut [S], ncols: usize) {
        for c in 0..ncols {
            let f = Vector3::new(x[3 * ncols + c], x[4 * ncols + c], x[5 * ncols + c]);
            let g = e.transpose() * f;
            for k in 0..3 {
                x[(3 + k) * ncols + c] = g[k];
            }
        }
    }

    /// Right-hand side of Eq. 3 in q: `ID(q, q̇, q̈) = Bᵀ·ID_ν(q, Bq̇, Bq̈ + Ḃq̇)`.
    pub fn inverse_dynamics<S: Real>(
        &self,
        mode: BaseMode,
        q: &[S],
        qd: &[S],
        qdd: &[S],
    ) -> Vec<S> {
        let (nu, nud, e) = Self::to_twist(mode, q, qd, qdd);
        let mut f = self.inverse_dynamics_twist(q, &nu, &nud);
        Self::force_to_q(&e, &mut f, 1);
        f
    }

    /// Mass matrix in q, composite form (Eq. 80–83): `Bᵀ M_ν B`, row-major.
    pub fn mass_matrix<S: Real>(&self, mode: BaseMode, q: &[S]) -> Vec<S> {
        let n = self.n();
        let mut m = self.mass_matrix_twist(q);
        let (e, _) = Self::base_map(mode, q, &vec![S::zero(); n]);
        Self::force_to_q(&e, &mut m, n); // Bᵀ M
                                         // (Bᵀ M) B: columns 3..6 mapped by E
        for r in 0..n {
            let row = Vector3::new(m[r * n + 3], m[r * n + 4], m[r * n + 5]);
            let g = e.transpose() * row;
            for k in 0..3 {
                m[r * n + 3 + k] = g[k];
            }
        }
        m
    }

    /// Mass matrix in q by Eq. 84: n+1 calls of the inverse dynamics.
    pub fn mass_matrix_eq84(&self, mode: BaseMode, q: &[f64], qd: &[f64]) -> Vec<f64> {
        let n = self.n();
        let zero = vec![0.0; n];
        let bias = self.inverse_dynamics(mode, q, qd, &zero);
        let mut m = vec![0.0; n * n];
        for c in 0..n {
            let mut e = zero.clone();
            e[c] = 1.0;
            let col = self.inverse_dynamics(mode, q, qd, &e);
            for r in 0..n {
                m[r * n + c] = col[r] - bias[r];
            }
        }
        m
    }

    /// Generalized actuation in q: `Bᵀ [J_qaᵀ J_taᵀ]`, n × n_inputs, row-major.
    pub fn actuation<S: Real>(&self, mode: BaseMode, q: &[S]) -> Vec<S> {
        let mut a = self.actuation_twist(q);
        let (e, _) = Self::base_map(mode, q, &vec![S::zero(); self.n()]);
        Self::force_to_q(&e, &mut a, self.n_inputs());
        a
    }

    /// Checks a state before the branch-free model code sees it: sizes,
    /// finiteness, the feet within reach, and the base map invertible.
    pub fn check_state(&self, mode: BaseMode, q: &[f64], qd: &[f64]) -> Result<(), ModelError> {
        let n = self.n();
        for (what, x) in [("coordinates q", q), ("velocities q̇", qd)] {
            if x.len() != n {
                return Err(ModelError::Dimension {
                    what,
                    got: x.len(),
                    expected: n,
                });
            }
            if let Some(index) = x.iter().position(|v| !v.is_finite()) {
                return Err(ModelError::NotFinite { what, index });
            }
        }
        let r = rot_z(q[5]) * rot_y(q[4]) * rot_x(q[3]);
        self.file
            .quadruped
            .check_reach(&Vector3::new(q[0], q[1], q[2]), &r)?;
        crate::with_tail!(&self.file.tail, t => crate::tail::TailTopology::check_state(t, &q[6..]))?;
        if mode == BaseMode::Exact && q[4].cos().abs() < 1e-9 {
            return Err(ModelError::Singular(format!(
                "torso roll φy = {}° makes E(φ) singular (gimbal lock at ±90°)",
                crate::file::fixed(q[4].to_degrees(), 3)
            )));
        }
        Ok(())
    }
}

/// Points to draw the robot: torso corners, each leg's hip, knee and foot,
/// and the tail's joint points from T to the tip.
#[derive(Clone, Debug)]
pub struct Skeleton {
    pub torso: [Vector3<f64>; 4],
    pub legs: [[Vector3<f64>; 3]; 4],
    pub tail: Vec<Vector3<f64>>,
    /// The tail's centre of mass.
    pub tail_com: Vector3<f64>,
}

impl Model {
    /// The robot's drawing points and the tail's COM at q (one kinematics pass).
    pub fn skeleton(&self, q: &[f64]) -> Skeleton {
        let z = vec![0.0; q.len()];
        let k = self.kinematics(q, &z, &z);
        let quad = &self.file.quadruped;
        let corner = |i: usize| k.p.p + k.torso.r * quad.hip::<f64>(i);
        let (mut m, mut c) = (0.0, Vector3::zeros());
        for b in &k.tail.bodies {
            let (mb, p) = match b {
                Body::Rigid(r) => (r.mass, r.com.p),
                Body::Bar(b) => (b.mass, (b.ends[0].p + b.ends[1].p) * 0.5),
            };
            m += mb;
            c += p * mb;
        }
        let mut tail: Vec<_> = k.tail.joints.iter().map(|j| j.p).collect();
        // the R3's roll link ends where it starts: T once, so that `tail[1..]`
        // is the points beyond T
        tail.dedup();
        Skeleton {
            torso: [corner(0), corner(1), corner(2), corner(3)],
            legs: std::array::from_fn(|i| [k.legs[i].hip.p, k.legs[i].knee.p, k.legs[i].foot.p]),
            tail,
            tail_com: c / m,
        }
    }

    /// The tail's centre of mass (world frame).
    pub fn tail_com(&self, q: &[f64]) -> Vector3<f64> {
        self.tail_points(q).com
    }

    /// [`Skeleton::tail`] and [`Skeleton::tail_com`] at q, the same numbers
    /// to the bit, from positions alone: each link's frame is its parent's
    /// turned by its joint's rotations and each point is its pivot plus the
    /// frame times its offset, as in [`TailKin::new`], without the
    /// velocities, accelerations and n-column Jacobians of the full
    /// kinematics, nor the legs (a run's per-sample tail COM and contact
    /// checks; a twelfth of [`Model::skeleton`]'s cost for the USRT).
    pub fn tail_points(&self, q: &[f64]) -> TailPoints {
        let quad = &self.file.quadruped;
        let z = vec![0.0; q.len() - 6];
        let x = TailState {
            q: &q[6..],
            qd: &z,
            qdd: &z,
        };
        let links = with_tail!(&self.file.tail, t => t.chain(x));
        let r0 = rot_z(q[5]) * rot_y(q[4]) * rot_x(q[3]);
        let p = Vector3::new(q[0], q[1], q[2]);
        let mut r = r0;
        let mut pivot = p + r0 * pv::<f64>(&quad.tail_base);
        let mut points = Vec::with_capacity(links.len() + 1);
        points.push(pivot);
        let (mut m, mut c) = (0.0, Vector3::zeros());
        for link in &links {
            for j in &link.joints {
                r *= j.rot.matrix();
            }
            // the pivot itself for a zero offset, as TailKin::new
            let at = |x: &Vector3<f64>| {
                if *x == Vector3::zeros() {
                    pivot
                } else {
                    pivot + r * x
                }
            };
            for b in &link.bodies {
                let (mb, pb) = match b {
                    LocalBody::Rigid { mass, com, .. } => (*mass, at(com)),
                    LocalBody::Bar { mass, ends } => (*mass, (at(&ends[0]) + at(&ends[1])) * 0.5),
                };
                m += mb;
                c += pb * mb;
            }
            pivot = at(&link.end);
            points.push(pivot);
        }
        points.dedup();
        TailPoints { points, com: c / m }
    }
}

/// The tail's joint points from T to the tip (T once) and its centre of
/// mass, world frame ([`Model::tail_points`]).
#[derive(Clone, Debug, PartialEq)]
pub struct TailPoints {
    pub points: Vec<Vector3<f64>>,
    pub com: Vector3<f64>,
}
