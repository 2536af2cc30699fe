//! The quadruped (Sect. 3.1, 4.1): four SRRR legs on pinned feet. Inverse
//! kinematics (Eq. 8–10), joint Jacobians (Eq. 11–16), hip and knee points
//! (Eq. 17–23), leg loadings (Eq. 53–58) and leg actuation (Eq. 68–69).

use crate::body::{Bar, Body, RigidBody};
use crate::chain::Wrench;
use crate::error::ModelError;
use crate::file::fixed;
use crate::kin::{v3, FrameKin, PointKin};
use crate::Real;
use nalgebra::{Matrix3, Matrix3x6, Matrix6, RowVector3, Vector3};
use serde::{Deserialize, Serialize};

/// Quadruped geometry and inertia (Table 1), as read from a model file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QuadrupedParams {
    /// `D_w`, along the torso's x axis (m)
    pub torso_width: f64,
    /// `D_l`, along the torso's y axis (m)
    pub torso_length: f64,
    /// `m_b` (kg)
    pub torso_mass: f64,
    /// `L_th` (m)
    pub thigh_length: f64,
    /// `L_sh` (m)
    pub shank_length: f64,
    /// `m_th` (kg)
    pub thigh_mass: f64,
    /// `m_sh` (kg)
    pub shank_mass: f64,
    /// Tail base T in the torso frame, `r` (m)
    #[serde(deserialize_with = "crate::file::vec3")]
    pub tail_base: [f64; 3],
    /// Initial torso position p (m); the initial angles are zero.
    #[serde(deserialize_with = "crate::file::vec3")]
    pub initial_position: [f64; 3],
}

impl QuadrupedParams {
    /// `ε_i = 90°·i − 45°`, i = 1..4.
    fn corner<S: Real>(&self, i: usize) -> Vector3<S> {
        let e = (90.0 * (i as f64 + 1.0) - 45.0).to_radians();
        let h = S::c(std::f64::consts::FRAC_1_SQRT_2);
        Vector3::new(
            h * S::param(&self.torso_width) * S::c(e.cos()),
            h * S::param(&self.torso_length) * S::c(e.sin()),
            S::zero(),
        )
    }
    /// Hip point `a_i` in P (the torso corners).
    pub fn hip<S: Real>(&self, i: usize) -> Vector3<S> {
        self.corner(i)
    }
    /// Foot point `d_i` in S (Table 1).
    pub fn foot<S: Real>(&self, i: usize) -> Vector3<S> {
        self.corner(i)
    }
    /// `P_I_b = diag(D_l², D_w², D_l²+D_w²)·m_b/12` (Table 1).
    pub fn torso_inertia<S: Real>(&self) -> Matrix3<S> {
        let (w, l) = (S::param(&self.torso_width), S::param(&self.torso_length));
        let (w2, l2) = (w * w, l * l);
        Matrix3::from_diagonal(&Vector3::new(l2, w2, l2 + w2))
            * (S::param(&self.torso_mass) / S::c(12.0))
    }
}

/// The generator's names for the leg angles (static: the `f64` reference
/// calls `named` too and must not format strings).
const LEG_ANGLE_NAMES: [[&str; 3]; 4] = [
    ["theta_ha_1", "theta_hb_1", "theta_k_1"],
    ["theta_ha_2", "theta_hb_2", "theta_k_2"],
    ["theta_ha_3", "theta_hb_3", "theta_k_3"],
    ["theta_ha_4", "theta_hb_4", "theta_k_4"],
];

/// Everything about one leg at one state.
#[derive(Clone, Debug)]
pub struct LegKin<S: Real> {
    /// `[θ_ha, θ_hb, θ_k]`
    pub theta: Vector3<S>,
    pub theta_d: Vector3<S>,
    pub theta_dd: Vector3<S>,
    /// `j_θ = G·j_s` (3×6 over `[v; ω]`, Eq. 11, 12, 14, 16), rows ha, hb, k
    pub j_theta: nalgebra::Matrix3x6<S>,
    /// Its factor `G = ∂θ/∂s` (rows of Eq. 11, 12, 14; `j_s` is Eq. 16, see
    /// [`js_transpose`]).
    pub g: Matrix3<S>,
    /// In the torso's axes, for the loads and the mass matrix: `∂b/∂θ_ha`,
    /// `∂b/∂θ_hb` (how the knee moves with the hip angles, Eq. 22); hip H,
    /// knee K and foot F from P; the accelerations of H and K (Eq. 19, 23),
    /// all world vectors resolved in P's axes (`Rᵀ·`).
    pub db_p: [Vector3<S>; 2],
    pub at_p: [Vector3<S>; 3],
    pub acc_p: [Vector3<S>; 2],
    pub hip: PointKin<S>,
    pub knee: PointKin<S>,
    pub foot: PointKin<S>,
}

impl QuadrupedParams {
    /// The torso (Eq. 51–52) as a rigid body.
    pub fn torso<S: Real>(&self, frame: &FrameKin<S>, p: &PointKin<S>) -> Body<S> {
        Body::Rigid(RigidBody {
            mass: S::param(&self.torso_mass),
            inertia: self.torso_inertia(),
            frame: frame.clone(),
            com: p.clone(),
        })
    }

    /// Leg `i` (0-based) at the torso state `frame`, `p`.
    pub fn leg<S: Real>(&self, i: usize, frame: &FrameKin<S>, p: &PointKin<S>) -> LegKin<S> {
        let (lth, lsh) = (S::param(&self.thigh_length), S::param(&self.shank_length));
        let n = p.j.ncols();
        let rt = frame.r.transpose();
        let d: Vector3<S> = self.foot(i);
        let a: Vector3<S> = self.hip(i);
        let (w, dw, v, dv) = (frame.w, frame.dw, p.v, p.a);
        // s_i in P (Eq. 7) and its rates (Eq. 15)
        // in P's axes: ω_P = Rᵀω, ω̇_P = Rᵀω̇ (d/dt Rᵀω = Rᵀω̇), v_P = Rᵀṗ,
        // a_P = Rᵀp̈, r = Rᵀ(d − p); ṡ = r × ω_P − v_P and
        // s̈ = ṡ × ω_P + r × ω̇_P + ω_P × v_P − a_P (Ṙᵀ = −ω̃_P Rᵀ)
        let (wp, dwp, vp, ap) = (rt * w, rt * dw, rt * v, rt * dv);
        let dp = d - p.p;
        let r = rt * dp;
        let s = r - a;
        let sd = r.cross(&wp) - vp;
        let sdd = sd.cross(&wp) + r.cross(&dwp) + wp.cross(&vp) - ap;
        let (sx, sy, sz) = (s.x, s.y, s.z);
        let s2 = s.dot(&s);
        let sn = s2.sqrt();
        let lthlsh = lth * lsh;
        // Eq. 8–10, the branch θ_ha, θ_hb ∈ (−π/2, π/2), θ_k ∈ (−π, 0)
        let th_ha = (-sx).atan2(-sz).named(LEG_ANGLE_NAMES[i][0]);
        let ck = (lth * lth + lsh * lsh - s2) / (lthlsh * S::c(2.0));
        let th_k = (ck.acos() - S::c(std::f64::consts::PI)).named(LEG_ANGLE_NAMES[i][2]);
        // ρ = √(s_x² + s_z²), the foot's distance from the hip's y axis;
        // reachable poses (check_reach) keep ‖s‖, ρ and sin θ_k nonzero
        let rho2 = sx * sx + sz * sz;
        let k2 = S::one() - ck * ck;
        let inv_sn = S::one() / sn;
        let rho = rho2.sqrt();
        let (inv_rho, inv_rho2) = (S::one() / rho, S::one() / rho2);
        let chb = (lth * lth - lsh * lsh + s2) * inv_sn * (S::one() / (S::c(2.0) * lth));
        let sb = sy * inv_sn;
        let th_hb = (chb.acos() + sb.asin()).named(LEG_ANGLE_NAMES[i][1]);
        // Their sines and cosines algebraically (no trig in the generated code):
        // cos θ_k = −ck, sin θ_k = −√(1 − ck²); θ_hb = a + b with cos a = chb,
        // sin b = s_y/‖s‖. The law of sines in the hip–knee–foot triangle
        // gives sin a = L_sh |sin θ_k|/‖s‖ without a square root of its own.
        let (s_k, c_k) = (-k2.sqrt(), -ck);
        let (ca, sa) = (chb, -(lsh * s_k) * inv_sn);
        let cb = rho * inv_sn; // √(1 − sb²) = ρ/‖s‖, ρ = √(s_x² + s_z²)
        let (s_hb, c_hb) = (sa * cb + ca * sb, ca * cb - sa * sb);
        let (s_khb, c_khb) = (s_k * c_hb + c_k * s_hb, c_k * c_hb - s_k * s_hb);
        // G = ∂θ/∂s: rows of Eq. 11, 12 and 14 before the factor j_s
        let inv_k = S::one() / (lthlsh * s_k); // 1/(L_th L_sh sin θ_k)
        let g_ha = RowVector3::new(sz, S::zero(), -sx) * inv_rho2;
        let g_k = s.transpose() * -inv_k;
        // θ_hb's denominator L_th cos θ_hb + L_sh cos(θ_hb + θ_k) is the foot's
        // distance from the hip's y axis in the leg's plane, ρ (Eq. 8–10
        // solve s = b + shank)
        let g_hb =
            (RowVector3::new(S::zero(), S::one(), S::zero()) - g_k * (lsh * c_khb)) * inv_rho;
        let th_d = Vector3::new(
            g_ha.dot(&sd.transpose()),
            g_hb.dot(&sd.transpose()),
            g_k.dot(&sd.transpose()),
        );
        // Second derivatives of Eq. 8, 10 and 13
        let dd_ha =
            (sz * sdd.x - sx * sdd.z - S::c(2.0) * th_d.x * (sx * sd.x + sz * sd.z)) * inv_rho2;
        let dd_k = -(sd.dot(&sd) + s.dot(&sdd) + lthlsh * c_k * th_d.z * th_d.z) * inv_k;
        let dd_hb = (sdd.y
            + lth * s_hb * th_d.y * th_d.y
            + lsh * s_khb * (th_d.y + th_d.z) * (th_d.y + th_d.z)
            - lsh * c_khb * dd_k)
            * inv_rho;
        let th_dd = Vector3::new(dd_ha, dd_hb, dd_k);
        // j_θ = G j_s (Eq. 16), row by row: (j_sᵀ g_rowᵀ)ᵀ
        let mut gm = Matrix3::<S>::zeros();
        gm.set_row(0, &g_ha);
        gm.set_row(1, &g_hb);
        gm.set_row(2, &g_k);
        let mut j_theta = nalgebra::Matrix3x6::<S>::zeros();
        for k in 0..3 {
            j_theta.set_row(
                k,
                &js_transpose(&frame.r, &dp, &gm.row(k).transpose()).transpose(),
            );
        }
        // Hip H = p + R a (Eq. 17–19)
        let hip = p.offset_local(frame, &a);
        // Knee K = H + R b (Eq. 20–23); b, ḃ, b̈ in P from the thigh's rates
        let ey: Vector3<S> = v3(0.0, 1.0, 0.0);
        let (s_ha, c_ha) = (-sx * inv_rho, -sz * inv_rho);
        let xp = Vector3::new(c_ha, S::zero(), -s_ha); // Ry(θ_ha)·e_x, the hb and knee axis
        let b = Vector3::new(-s_ha * c_hb, s_hb, -c_ha * c_hb) * lth;
        let w1 = ey * th_d.x + xp * th_d.y;
        let dw1 = ey * th_dd.x + xp * th_dd.y + ey.cross(&xp) * (th_d.x * th_d.y);
        let bd = w1.cross(&b);
        let bdd = dw1.cross(&b) + w1.cross(&bd);
        // position and Jacobian as a point offset by R b; its rates (Eq. 21, 23)
        // with the torso's rates in P (one rotation):
        // v_K = v_H + R(ω_P × b + ḃ), a_K = a_H + R(ω̇_P × b + ω_P × (ω_P × b + 2ḃ) + b̈)
        // (ω̇_P × b + ω_P × (ω_P × b) = K b, K of the torso in P's axes)
        let mut knee = hip.offset_local(frame, &b);
        let k_p = crate::local::accel_field(&wp, &dwp);
        let ak_rel = k_p * b + wp.cross(&bd) * S::c(2.0) + bdd;
        knee.v = hip.v + frame.r * (wp.cross(&b) + bd);
        knee.a = hip.a + frame.r * ak_rel;
        // the hip's acceleration in P's axes: a_P + ω̇_P × a + ω_P × (ω_P × a)
        let ah_p = ap + k_p * a;
        // ∂b/∂θ_ha = e_y × b, ∂b/∂θ_hb = x' × b, mapped by j_θ (Eq. 22)
        let db_p = [ey.cross(&b), xp.cross(&b)];
        let (db_ha, db_hb) = (frame.r * db_p[0], frame.r * db_p[1]);
        for k in 0..6 {
            let add = db_ha * j_theta[(0, k)] + db_hb * j_theta[(1, k)];
            let cur = knee.j.column(k).into_owned();
            knee.j.set_column(k, &(cur + add));
        }
        LegKin {
            theta: Vector3::new(th_ha, th_hb, th_k),
            theta_d: th_d,
            theta_dd: th_dd,
            j_theta,
            g: gm,
            db_p,
            at_p: [a, a + b, r],
            acc_p: [ah_p, ah_p + ak_rel],
            hip,
            knee,
            foot: PointKin::fixed(d, n),
        }
    }

    /// Thigh H–K and shank K–F as ideal bars (Eq. 56–58).
    pub fn leg_bodies<S: Real>(&self, leg: &LegKin<S>) -> [Body<S>; 2] {
        [
            Body::Bar(Bar {
                mass: S::param(&self.thigh_mass),
                ends: [leg.hip.clone(), leg.knee.clone()],
            }),
            Body::Bar(Bar {
                mass: S::param(&self.shank_mass),
                ends: [leg.knee.clone(), leg.foot.clone()],
            }),
        ]
    }

    /// The thigh's and shank's loadings (Eq. 53–58) in the twist rows, without
    /// the knee's 3×n Jacobian: `J_H = [I, −(Ra)~]` (Eq. 19) and
    /// `J_K = [I, −(R(a+b))~] + R·∂b/∂θ·j_θ` (Eq. 22), so `Σ Jᵀf` is the
    /// wrench of `f_H` at H and `f_K` at K plus `j_θᵀ h = j_sᵀ(Gᵀ h)`,
    /// `h = [∂b/∂θ_ha·f_K, ∂b/∂θ_hb·f_K, 0]`, and `j_sᵀ x` is the force `−x`
    /// at the foot (Eq. 16, [`js_transpose`]). All of it is added to `w` in
    /// P's axes, about P (`g_p` is the gravity vector there), so one rotation
    /// serves all four legs. The foot is fixed: its load does no work.
    pub fn add_leg_loads<S: Real>(&self, leg: &LegKin<S>, g_p: &Vector3<S>, w: &mut Wrench<S>) {
        let [a_h, a_k] = &leg.acc_p;
        let zero = Vector3::zeros();
        let ft = Bar::end_forces(S::param(&self.thigh_mass), a_h, a_k, g_p);
        let fs = Bar::end_forces(S::param(&self.shank_mass), a_k, &zero, g_p);
        let f_k = ft[1] + fs[0];
        let [hip, knee, foot] = &leg.at_p;
        w.add_force(hip, &ft[0]);
        w.add_force(knee, &f_k);
        let h = Vector3::new(leg.db_p[0].dot(&f_k), leg.db_p[1].dot(&f_k), S::zero());
        w.add_force(foot, &-(leg.g.transpose() * h));
    }

    /// The leg's share of the mass matrix (Eq. 81–83 for the thigh and shank
    /// bars) added to `m`, the torso block over `[v; ω]` in P's axes. Only H
    /// and K move (the foot is pinned): `T = ½(m_th/3 |v_H|² + m_th/3 |v_K|²
    /// + m_th/3 v_H·v_K + m_sh/3 |v_K|²)` (Eq. 56–57). In P's axes
    /// `v_H = v_P + ω_P × a`, and `v_K = v_H + ω_P × b + C ṡ` with
    /// `C = (∂b/∂θ)·G` and `ṡ = [−I, r̃](v_P; ω_P)` (Eq. 15, 22), so
    /// `Ĵ_H = [I, −ã]`, `Ĵ_K = [I − C, −(a + b)~ + C r̃]` and the block is
    /// `Σ m_ij Ĵ_iᵀ Ĵ_j`; the caller rotates it to world axes once.
    ///
    /// With `α = m_th/3`, `β = (m_th + m_sh)/3`, `δ = m_th/6` the square is
    /// completed in `v_K`: `α|v_H|² + β|v_K|² + 2δ v_H·v_K =
    /// |W ν|² + (α − δ²/β)|v_H|²`, `W = √β Ĵ_K + (δ/√β) Ĵ_H`, so the block is
    /// one product `WᵀW` plus a constant (`Ĵ_H` is: the hip sits on the torso).
    pub fn add_leg_mass<S: Real>(&self, leg: &LegKin<S>, m: &mut Matrix6<S>) {
        use crate::kin::skew;
        let [a, ab, r] = &leg.at_p;
        let (mt, ms) = (S::param(&self.thigh_mass), S::param(&self.shank_mass));
        let (alpha, beta, delta) = (mt / S::c(3.0), (mt + ms) / S::c(3.0), mt / S::c(6.0));
        let sb = beta.sqrt();
        let db = delta / sb;
        // √β C, the factor on the ∂b/∂θ side
        let c = leg.db_p[0] * sb * leg.g.row(0) + leg.db_p[1] * sb * leg.g.row(1);
        let hcat = |left: Matrix3<S>, right: Matrix3<S>| {
            let mut j = Matrix3x6::zeros();
            j.fixed_view_mut::<3, 3>(0, 0).copy_from(&left);
            j.fixed_view_mut::<3, 3>(0, 3).copy_from(&right);
            j
        };
        let id = Matrix3::<S>::identity();
        let jh = hcat(id, -skew(a));
        // √β [I − C, C r̃ − (a + b)~] + (δ/√β) [I, −ã]
        let w = hcat(id * (sb + db) - c, c * skew(r) - skew(&(ab * sb + a * db)));
        *m += w.transpose() * w + jh.transpose() * jh * (alpha - delta * delta / beta);
    }

    /// Leg actuation columns `j_{·,i,aug}ᵀ` (Eq. 68–69) into the n×12 matrix `a`
    /// (row-major, 12 columns), columns `3i..3i+3`.
    pub fn add_leg_actuation<S: Real>(&self, i: usize, leg: &LegKin<S>, a: &mut [S], ncols: usize) {
        for j in 0..3 {
            for k in 0..6 {
                a[k * ncols + 3 * i + j] = leg.j_theta[(j, k)];
            }
        }
    }

    /// Checks that every foot is reachable at the torso pose (p, φ) with the
    /// knee bent (`‖s‖ < L_th + L_sh`, `‖s‖ > |L_th − L_sh|`, `s_z < 0`);
    /// the branch-free model code would return NaN otherwise.
    pub fn check_reach(&self, p: &Vector3<f64>, r: &Matrix3<f64>) -> Result<(), ModelError> {
        let (lth, lsh) = (self.thigh_length, self.shank_length);
        for i in 0..4 {
            let s = r.transpose() * (self.foot::<f64>(i) - p) - self.hip::<f64>(i);
            let sn = s.norm();
            let reason = if !sn.is_finite() {
                Some("the pose is not finite".to_string())
            } else if sn >= lth + lsh {
                Some(format!(
                    "hip–foot distance {} m ≥ L_th + L_sh = {} m (leg straight)",
                    fixed(sn, 4),
                    fixed(lth + lsh, 4)
                ))
            } else if sn <= (lth - lsh).abs() + 1e-9 * (lth + lsh) {
                // folded to round-off: the leg's plane has no direction (NaN)
                Some(format!(
                    "hip–foot distance {} m ≤ |L_th − L_sh| = {} m",
                    fixed(sn, 4),
                    fixed((lth - lsh).abs(), 4)
                ))
            } else if s.z >= 0.0 {
                Some(format!(
                    "foot not below the hip in the torso frame (s_z = {} m ≥ 0)",
                    fixed(s.z, 4)
                ))
            } else if s.y.abs() / sn >= 1.0 {
                Some("foot straight ahead of the hip".to_string())
            } else {
                None
            };
            if let Some(reason) = reason {
                return Err(ModelError::Unreachable { leg: i + 1, reason });
            }
        }
        Ok(())
    }
}

/// `j_sᵀ x` for x in P, `j_s = ∂s/∂ν = [−Rᵀ, Rᵀ(d − p)~]` (Eq. 16; `R = S_R_P`,
/// `d − p` from P to the foot): `[f; (d − p) × f]` with `f = −R x`, the force
/// `f` at the foot as a wrench about P.
pub fn js_transpose<S: Real>(
    r: &Matrix3<S>,
    dp: &Vector3<S>,
    x: &Vector3<S>,
) -> nalgebra::Vector6<S> {
    let f = -(r * x);
    let n = dp.cross(&f);
    nalgebra::Vector6::new(f.x, f.y, f.z, n.x, n.y, n.z)
}

#[cfg(test)]
mod tests {
    use crate::{Model, TailKind};

    /// The leg angles put the foot back where it is (Eq. 8–10 solve
    /// `s = b + shank`): `L_th cos θ_hb + L_sh cos(θ_hb + θ_k) = ρ`, which
    /// [`super::QuadrupedParams::leg`] uses for the denominator of θ̇_hb.
    #[test]
    fn leg_angles_rebuild_the_hip_to_foot_vector() {
        let model = Model::builtin(TailKind::Pendulum);
        let quad = &model.file.quadruped;
        let (lth, lsh) = (quad.thigh_length, quad.shank_length);
        let mut q = model.initial_q(&[0.0, 0.0]);
        let z = vec![0.0; q.len()];
        let mut checked = 0;
        for k in 0..27 {
            // torso poses around the initial one: shifted, rolled, pitched, yawed
            let t = f64::from(k) - 13.0;
            q[0] = 0.01 * t;
            q[2] = quad.initial_position[2] + 0.002 * t;
            (q[3], q[4], q[5]) = (0.015 * t, -0.01 * t, 0.02 * t);
            let kin = model.kinematics(&q, &z, &z);
            for leg in &kin.legs {
                let s = leg.at_p[2] - leg.at_p[0];
                let (ha, hb, kn) = (leg.theta.x, leg.theta.y, leg.theta.z);
                let x = lth * hb.cos() + lsh * (hb + kn).cos();
                let y = lth * hb.sin() + lsh * (hb + kn).sin();
                let rho = s.x.hypot(s.z);
                assert!((x - rho).abs() < 1e-14, "ρ {rho} against {x} at k = {k}");
                assert!((y - s.y).abs() < 1e-14, "s_y {} against {y}", s.y);
                assert!((-ha.sin() * x - s.x).abs() < 1e-14);
                assert!((-ha.cos() * x - s.z).abs() < 1e-14);
                assert!(x > 0.0 && kn < 0.0);
                checked += 1;
            }
        }
        assert_eq!(checked, 27 * 4);
    }
}
