//! USRT (Sect. 3.2.3): a chain of universal joints `i−1_R_i = Rx(φ_i)·Rz(θ_i)`,
//! `q_t = [θ_1, φ_1, …]`, with a compression spring and an extension spring at
//! every joint, joint damping, and tension-only cables (Eq. 44–50, 61–67, 74–78).
//! Spring and cable forces are exact (MODEL.md): forces at their attachment
//! points mapped by virtual work; each is a central pair between consecutive
//! links, so it acts on one joint's rows only (`ChainLink::add_central_pair`).

use super::{local_joint, LinkInertia, TailKin, TailState, TailTopology};
use crate::file::{limits, Check};
use crate::kin::{norm, pv, Axis, PointKin};
use crate::local::LocalLink;
use crate::params::Parameters;
use crate::{ModelError, Real};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Usrt {
    /// Number of universal joints (= links), 6 in the paper.
    pub joints: usize,
    /// `L_J2J` (m)
    pub joint_spacing: f64,
    /// `L_J2C` (m)
    pub com_offset: f64,
    /// Every link.
    pub link: LinkInertia,
    /// `k_cmp` (N·m/rad), backbone spring of every joint (Eq. 63)
    pub compression_stiffness: f64,
    /// `c_dmp` (N·m·s/rad)
    pub damping: f64,
    /// `smooth` (default): `c·[θ̇_i, φ̇_i]`; `paper`: Eq. 64, `c·σ̇·∂σ/∂q`.
    #[serde(default)]
    pub damping_law: DampingLaw,
    pub extension_springs: ExtensionSprings,
    pub cables: Cables,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DampingLaw {
    #[default]
    Smooth,
    Paper,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExtensionSprings {
    /// `p_JA`: anchor A_i on link i−1, from J_i, in frame i−1 (m)
    #[serde(deserialize_with = "crate::file::vec3")]
    pub anchor_a: [f64; 3],
    /// `p_JB`: anchor B_i on link i, from J_{i+1}, in frame i (m)
    #[serde(deserialize_with = "crate::file::vec3")]
    pub anchor_b: [f64; 3],
    /// `k_ext,i` (N/m), one per joint
    pub stiffness: Vec<f64>,
    /// `L_ext,i` (m), one per joint
    pub rest_length: Vec<f64>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cables {
    /// `R_hl` (m), radius of the hole ring
    pub hole_radius: f64,
    /// y offset of every hole from the joint point J_{i+1} (m; not scaled by R_hl)
    pub hole_offset: f64,
    /// `γ_j` (degrees), one per cable
    pub angles_deg: Vec<f64>,
    /// The link each cable ends on (1-based): it runs through joints 1..=end.
    pub end_link: Vec<usize>,
}

impl Cables {
    /// `p_JD,j = [R_hl cos γ_j, offset, R_hl sin γ_j]`
    pub fn hole<S: Real>(&self, j: usize) -> Vector3<S> {
        // f64::to_radians's constant
        let (s, c) = (S::param(&self.angles_deg[j]) * S::c(std::f64::consts::PI / 180.0)).sin_cos();
        let r = S::param(&self.hole_radius);
        Vector3::new(r * c, S::param(&self.hole_offset), r * s)
    }
}

impl Usrt {
    /// `(A_i, B_i)` of every extension spring (Eq. 49).
    pub fn spring_anchors<S: Real>(&self, kin: &TailKin<S>) -> Vec<(PointKin<S>, PointKin<S>)> {
        let (pa, pb) = (
            pv(&self.extension_springs.anchor_a),
            pv(&self.extension_springs.anchor_b),
        );
        (1..=self.joints)
            .map(|i| (kin.point(i - 1, &pa), kin.point(i, &pb)))
            .collect()
    }

    /// The holes of cable j: on the torso, then on links 1..=end (Eq. 50).
    pub fn cable_holes<S: Real>(&self, kin: &TailKin<S>, j: usize) -> Vec<PointKin<S>> {
        let d = self.cables.hole(j);
        (0..=self.cables.end_link[j])
            .map(|i| kin.point(i, &d))
            .collect()
    }

    /// Length of every cable between its first and last hole.
    pub fn cable_lengths<S: Real>(&self, kin: &TailKin<S>) -> Vec<S> {
        (0..self.cables.angles_deg.len())
            .map(|j| {
                let h = self.cable_holes(kin, j);
                h.windows(2)
                    .fold(S::zero(), |acc, w| acc + norm(&(w[1].p - w[0].p)))
            })
            .collect()
    }

    /// Segments as joint ranges, ended by the links the cables end on
    /// (`[1..=3, 4..=6]` for the paper's USRT), 0-based joint indices.
    pub fn segments(&self) -> Vec<std::ops::Range<usize>> {
        let mut ends: Vec<usize> = self.cables.end_link.clone();
        ends.sort_unstable();
        ends.dedup();
        let mut start = 0;
        ends.into_iter()
            .map(|e| {
                let r = start..e;
                start = e;
                r
            })
            .collect()
    }

    /// `σ_i` with `sin σ_i` and `sin²σ_i` from `cos σ = cos θ cos φ` (Eq. 48),
    /// in the form that keeps its digits near σ = 0.
    pub fn bending<S: Real>(theta: S, phi: S) -> (S, S, S) {
        let (cos, sin2) = Self::bend(theta.sin_cos(), phi.sin_cos());
        let sin = sin2.sqrt();
        (sin.atan2(cos), sin, sin2)
    }

    /// Eq. 48 from the joint's `(sin, cos)` of θ and φ: `cos σ = cθ cφ` and
    /// `sin²σ = sθ² + (cθ sφ)²`, the form that keeps its digits near σ = 0
    /// (`cθ sφ` is also a factor of ∂σ/∂q, `add_passive_loads`).
    fn bend<S: Real>((s_th, c_th): (S, S), (s_ph, c_ph): (S, S)) -> (S, S) {
        let ct_sp = c_th * s_ph;
        (c_th * c_ph, s_th * s_th + ct_sp * ct_sp)
    }

    /// `σ/sin σ` from `cos σ` alone (the factor of Eq. 63's torque), without
    /// `atan2` or a division by `sin σ`: three half angles
    /// `cos(x/2) = √((1 + cos x)/2)` give `c_k = cos(σ/2^k)`, and with
    /// `sin σ = 16 sin(σ/16) cos(σ/16) c₃ c₂ c₁` and `t = tan(σ/16)`,
    /// `σ/sin σ = 2 A(t²)/((1 + c₃) c₃ c₂ c₁)`, `A(y) = atan(√y)/√y`, a
    /// polynomial on `t² = (1 − c₃)/(1 + c₃) ≤ tan²(π/16)` for σ ∈ [0, π).
    /// Its error: a few units in the last place for cos σ ≥ 0 (σ ≤ 90°, so
    /// wherever both of the joint's angles are within ±90°), 1 at σ = 0;
    /// beyond, cos σ's own rounding weighs 1/(2(1 + cos σ)) times more.
    pub fn sigma_over_sin<S: Real>(cos_sigma: S) -> S {
        // A's Chebyshev fit on [0, tan²(π/16)], highest degree first;
        // |error| < 1e-17 (mpmath `chebyfit`, 8 terms)
        const A: [f64; 8] = [
            -0.0580909140881854,
            0.07638668630871698,
            -0.09089137172696543,
            0.11111078496327897,
            -0.14285713958739707,
            0.19999999998387274,
            -0.333333333333303,
            1.0,
        ];
        let half = |c: S| (S::c(0.5) + S::c(0.5) * c).sqrt();
        let c1 = half(cos_sigma);
        let c2 = half(c1);
        let c3 = half(c2);
        let p = c3 * c2 * c1;
        let inv = S::one() / ((S::one() + c3) * p);
        let y = (S::one() - c3) * p * inv;
        let a = A[1..].iter().fold(S::c(A[0]), |a, &k| a * y + S::c(k));
        S::c(2.0) * a * inv
    }
}

impl TailTopology for Usrt {
    fn parameters<'a>(&'a mut self, p: &mut Parameters<'a>) {
        p.scalar("tail.joint_spacing", "m", &mut self.joint_spacing);
        p.scalar("tail.com_offset", "m", &mut self.com_offset);
        p.link("tail.link", &mut self.link);
        p.scalar(
            "tail.compression_stiffness",
            "N·m/rad",
            &mut self.compression_stiffness,
        );
        p.scalar("tail.damping", "N·m·s/rad", &mut self.damping);
        let (s, c) = (&mut self.extension_springs, &mut self.cables);
        p.array("tail.extension_springs.anchor_a", "m", &mut s.anchor_a);
        p.array("tail.extension_springs.anchor_b", "m", &mut s.anchor_b);
        p.array("tail.extension_springs.stiffness", "N/m", &mut s.stiffness);
        p.array(
            "tail.extension_springs.rest_length",
            "m",
            &mut s.rest_length,
        );
        p.scalar("tail.cables.hole_radius", "m", &mut c.hole_radius);
        p.scalar("tail.cables.hole_offset", "m", &mut c.hole_offset);
        p.array("tail.cables.angles_deg", "°", &mut c.angles_deg);
    }

    fn dof(&self) -> usize {
        2 * self.joints
    }
    fn coordinate_names(&self) -> Vec<String> {
        (1..=self.joints)
            .flat_map(|i| [format!("theta{i}"), format!("phi{i}")])
            .collect()
    }
    fn input_names(&self) -> Vec<String> {
        (1..=self.cables.angles_deg.len())
            .map(|j| format!("T{j} [N]"))
            .collect()
    }

    fn chain<S: Real>(&self, x: TailState<S>) -> Vec<LocalLink<S>> {
        // joint i at J_i: φ_i about x_{i−1}, then θ_i about z_i (Eq. 44–47)
        (0..self.joints)
            .map(|i| {
                let joint = vec![
                    local_joint(Axis::X, &x, 2 * i + 1),
                    local_joint(Axis::Z, &x, 2 * i),
                ];
                self.link.link(joint, &self.com_offset, &self.joint_spacing)
            })
            .collect()
    }

    fn add_passive_loads<S: Real>(&self, links: &[LocalLink<S>], x: TailState<S>, out: &mut [S]) {
        let (k, c) = (
            S::param(&self.compression_stiffness),
            S::param(&self.damping),
        );
        // Eq. 65: extension springs, exact: the force along AB at both anchors,
        // a central pair between links i−1 and i, so only joint i's θ_i, φ_i
        // rows get it (LocalLink::add_central_pair). In frame i−1 from J_i:
        // A_i = p_JA, B_i = i−1_R_i·(p_JB + end) (B_i is given from J_{i+1},
        // link i's end). The pair's moment is the same about any point of the
        // line AB: taken at A, whose coordinates are constants.
        let es = &self.extension_springs;
        let pa = pv::<S>(&es.anchor_a);
        let pb: Vec<Vector3<S>> = links.iter().map(|l| pv(&es.anchor_b) + l.end).collect();
        // every joint's springs by the same law: side by side as lanes
        S::lanes_for(self.joints, |i| {
            let (ct, cp) = (2 * i, 2 * i + 1);
            let (th, ph) = (x.q[ct], x.q[cp]);
            let ((s_th, c_th), (s_ph, c_ph)) = (th.sin_cos(), ph.sin_cos());
            let (cos_sigma, sin2) = Self::bend((s_th, c_th), (s_ph, c_ph));
            // ∂σ/∂q·sin σ = [sθ cφ, cθ sφ]
            let g = [s_th * c_ph, c_th * s_ph];
            // the extension spring's length, whose inverse shares σ/sin σ's
            // division
            let link = &links[i];
            let d = link.to_parent(&pb[i]) - pa;
            let len = norm(&d);
            let f = d * (S::param(&es.stiffness[i]) * (len - S::param(&es.rest_length[i])) / len);
            link.add_central_pair(&pa, &f, out);
            // Eq. 63: k σ ∂σ/∂q = k (σ/sin σ)·g
            let ks = k * Self::sigma_over_sin(cos_sigma);
            out[6 + ct] += ks * g[0];
            out[6 + cp] += ks * g[1];
            match self.damping_law {
                DampingLaw::Smooth => {
                    out[6 + ct] += c * x.qd[ct];
                    out[6 + cp] += c * x.qd[cp];
                }
                DampingLaw::Paper => {
                    // Eq. 64: c σ̇ ∂σ/∂q = c (g·q̇) g / sin²σ, 0 at σ = 0
                    let f = (c * (g[0] * x.qd[ct] + g[1] * x.qd[cp])).div_or_zero(sin2);
                    out[6 + ct] += f * g[0];
                    out[6 + cp] += f * g[1];
                }
            }
        });
    }

    /// Eq. 74–78, exact: column j is `−∂(cable length)/∂ν` (a cable only pulls):
    /// the unit pull `−e` at the hole on link i+1 and `+e` on link i of every
    /// straight segment, a central pair, so it acts on joint i+1's rows only
    /// (chain::ChainLink::add_central_pair).
    fn add_actuation<S: Real>(&self, kin: &TailKin<S>, a: &mut [S], ncols: usize, col0: usize) {
        let n = kin.joints[0].j.ncols();
        for j in 0..self.cables.angles_deg.len() {
            let mut col = vec![S::zero(); n];
            for (i, w) in self.cable_holes(kin, j).windows(2).enumerate() {
                let d = w[1].p - w[0].p;
                let e = d * (S::one() / norm(&d));
                kin.links[i].add_central_pair(&w[1].p, &(-e), &mut col);
            }
            for (r, v) in col.into_iter().enumerate() {
                a[r * ncols + col0 + j] = v;
            }
        }
    }

    fn validate(&self, c: &Check) -> Result<(), ModelError> {
        c.count("tail.joints", self.joints, limits::USRT_JOINTS)?;
        c.within("tail.joint_spacing", self.joint_spacing, limits::LENGTH)?;
        c.within("tail.com_offset", self.com_offset, limits::OFFSET)?;
        self.link.validate(c, "tail.link")?;
        c.within(
            "tail.compression_stiffness",
            self.compression_stiffness,
            limits::STIFFNESS,
        )?;
        c.within("tail.damping", self.damping, limits::DAMPING)?;
        let es = &self.extension_springs;
        c.within_vec(
            "tail.extension_springs.anchor_a",
            &es.anchor_a,
            limits::POSITION,
        )?;
        c.within_vec(
            "tail.extension_springs.anchor_b",
            &es.anchor_b,
            limits::POSITION,
        )?;
        c.length(
            "tail.extension_springs.stiffness",
            es.stiffness.len(),
            self.joints,
        )?;
        c.length(
            "tail.extension_springs.rest_length",
            es.rest_length.len(),
            self.joints,
        )?;
        for (i, &k) in es.stiffness.iter().enumerate() {
            c.within(
                &format!("tail.extension_springs.stiffness[{i}]"),
                k,
                limits::STIFFNESS,
            )?;
        }
        for (i, &l) in es.rest_length.iter().enumerate() {
            c.within(
                &format!("tail.extension_springs.rest_length[{i}]"),
                l,
                limits::LENGTH,
            )?;
        }
        let cb = &self.cables;
        c.within("tail.cables.hole_radius", cb.hole_radius, limits::LENGTH)?;
        c.within("tail.cables.hole_offset", cb.hole_offset, limits::POSITION)?;
        let n = cb.angles_deg.len();
        c.count(
            "tail.cables.angles_deg (the number of cables)",
            n,
            limits::USRT_CABLES,
        )?;
        if cb.end_link.len() != n {
            return Err(c.invalid(
                "tail.cables.angles_deg and tail.cables.end_link",
                format!("lists of {n} and {}", cb.end_link.len()),
                "give one angle and one end link per cable",
            ));
        }
        for (j, &g) in cb.angles_deg.iter().enumerate() {
            c.within(
                &format!("tail.cables.angles_deg[{j}]"),
                g,
                limits::ANGLE_DEG,
            )?;
        }
        for (j, &e) in cb.end_link.iter().enumerate() {
            if e == 0 || e > self.joints {
                return Err(c.invalid(
                    &format!("tail.cables.end_link[{j}]"),
                    e,
                    &format!("must be a link number in 1..={}", self.joints),
                ));
            }
        }
        Ok(())
    }

    /// σ/sin σ of the springs (Eq. 63, 65) has no value at σ = 180°.
    fn check_state(&self, q_t: &[f64]) -> Result<(), ModelError> {
        for (i, j) in q_t.chunks(2).enumerate() {
            // cos σ = cos θ cos φ reaches −1 only with θ or φ near ±180°:
            // the usual states skip the trigonometry (this runs every step)
            if j[0].abs() < 3.0 && j[1].abs() < 3.0 {
                continue;
            }
            let (sigma, _, _) = Usrt::bending(j[0], j[1]);
            if std::f64::consts::PI - sigma < 1e-6 {
                return Err(ModelError::Singular(format!(
                    "USRT joint {} is bent by σ = {:.4}° (θ = {}, φ = {}): its springs' law σ/sin σ has no value at 180°",
                    i + 1,
                    sigma.to_degrees(),
                    crate::file::num(j[0]),
                    crate::file::num(j[1]),
                )));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::Usrt;

    /// `σ/sin σ` by half angles against `atan2` and the quotient, from σ = 0
    /// through tiny bends to nearly folded: to a few units in the last place
    /// up to σ = 90° (cos σ ≥ 0, every universal joint within ±90°); beyond,
    /// the rounding of cos σ itself is amplified by 1/(2(1 + cos σ)).
    #[test]
    fn sigma_over_sin_matches_the_angle_over_its_sine() {
        assert_eq!(Usrt::sigma_over_sin(1.0_f64), 1.0);
        let (mut worst, mut worst_beyond) = (0.0_f64, 0.0_f64);
        for k in 0..=4000 {
            // tiny angles on a log scale, then uniform up to 3.1 rad
            let sigma = if k < 1000 {
                10f64.powf(-12.0 + 12.0 * f64::from(k) / 1000.0)
            } else {
                3.1 * f64::from(k - 1000) / 3000.0
            };
            let (s, c) = sigma.sin_cos();
            let exact = crate::scalar::x_over_sin(s.atan2(c), s);
            let err = ((Usrt::sigma_over_sin(c) - exact) / exact).abs() / f64::EPSILON;
            if c >= 0.0 {
                worst = worst.max(err);
            } else {
                worst_beyond = worst_beyond.max(err * 2.0 * (1.0 + c));
            }
        }
        assert!(worst < 4.0, "{worst} ulps up to 90°");
        assert!(
            worst_beyond < 4.0,
            "{worst_beyond} ulps × 2(1 + cos σ) beyond 90°"
        );
    }
}
