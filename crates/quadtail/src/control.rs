//! Tail controllers (Sect. 5, EXPERIMENTS.md): a PD law on the tail's own
//! coordinates on top of the static inputs (PT, R3), and the USRT's
//! tension-only cable law with the switching μ_j (Eq. 74).

use crate::engine::Engine;
use crate::sim::{difference_step, InputLaw};
use nalgebra::DMatrix;
use quadtail_model::TailParams;
use std::ops::Range;

/// A planned motion of the tail coordinates.
pub trait Target: Send + Sync {
    /// `q_t,d(t)` (rad)
    fn at(&self, t: f64) -> Vec<f64>;
    /// `q̇_t,d(t)`, by a 5-point central difference unless given in closed form.
    fn rate(&self, t: f64) -> Vec<f64> {
        let h = 1e-5;
        let (a, b, c, d) = (
            self.at(t - 2.0 * h),
            self.at(t - h),
            self.at(t + h),
            self.at(t + 2.0 * h),
        );
        (0..a.len())
            .map(|k| (a[k] - d[k] + 8.0 * (c[k] - b[k])) / (12.0 * h))
            .collect()
    }
}

/// `u = u_static + Kp·(q_d − q) + Kd·(q̇_d − q̇)` on the tail inputs, one input
/// per tail coordinate (PT: τ_ta, τ_tb; R3: τ_α, T_β1, T_β2).
pub struct TailPd<'a> {
    pub u_static: Vec<f64>,
    pub kp: Vec<f64>,
    pub kd: Vec<f64>,
    pub target: &'a dyn Target,
}

impl InputLaw for TailPd<'_> {
    fn inputs(&mut self, t: f64, q: &[f64], qd: &[f64], u: &mut [f64]) {
        u.copy_from_slice(&self.u_static);
        let (qt, rt) = (self.target.at(t), self.target.rate(t));
        for k in 0..qt.len() {
            u[12 + k] += self.kp[k] * (qt[k] - q[6 + k]) + self.kd[k] * (rt[k] - qd[6 + k]);
        }
    }
    /// Exact in q and q̇ (−Kp, −Kd on the diagonal of the tail block); in t,
    /// `Kp·q̇_d + Kd·q̈_d` with q̈_d by a central difference of the rate.
    fn input_jacobian(
        &mut self,
        t: f64,
        _q: &[f64],
        _qd: &[f64],
        du_dq: &mut DMatrix<f64>,
        du_dqd: &mut DMatrix<f64>,
        du_dt: &mut [f64],
    ) {
        du_dq.fill(0.0);
        du_dqd.fill(0.0);
        du_dt.fill(0.0);
        let h = difference_step(t);
        let (rt, rp, rm) = (
            self.target.rate(t),
            self.target.rate(t + h),
            self.target.rate(t - h),
        );
        for k in 0..rt.len() {
            du_dq[(12 + k, 6 + k)] = -self.kp[k];
            du_dqd[(12 + k, 6 + k)] = -self.kd[k];
            du_dt[12 + k] = self.kp[k] * rt[k] + self.kd[k] * (rp[k] - rm[k]) / (2.0 * h);
        }
    }
}

/// The USRT's cable law. Each segment's pitch bending `b_s = Σ_{i∈s} φ_i` is
/// driven by a PD law to a moment `M_s = Kp_s·(b_d − b) + Kd_s·(ḃ_d − ḃ)`.
/// Segments are served from the tip inwards: the cables of the outer segment
/// also load the inner ones, so their moment there is subtracted first. A
/// positive moment (bend down) pulls the segment's bottom cable, a negative
/// one its upper cables with equal tension (μ_j = 1 for those, 0 for the
/// rest); tensions are never negative.
pub struct UsrtCableLaw<'a> {
    pub engine: &'a dyn Engine,
    pub legs: Vec<f64>,
    pub kp: Vec<f64>,
    pub kd: Vec<f64>,
    /// joint ranges of the segments (0-based)
    pub segments: Vec<Range<usize>>,
    /// for each segment, the cables that end on it
    pub cables: Vec<Vec<usize>>,
    pub target: &'a dyn Target,
}

impl UsrtCableLaw<'_> {
    fn bending(&self, s: usize, x: &[f64]) -> f64 {
        self.segments[s].clone().map(|i| x[2 * i + 1]).sum()
    }
}

impl UsrtCableLaw<'_> {
    /// The law at a state with its plan values `(qt, rt)` and actuation
    /// matrix `a` (of `q`) given, so that differences can reuse them.
    fn tensions(
        &self,
        q: &[f64],
        qd: &[f64],
        qt: &[f64],
        rt: &[f64],
        a: &DMatrix<f64>,
        u: &mut [f64],
    ) {
        u.fill(0.0);
        u[..12].copy_from_slice(&self.legs);
        // m(s, j): the moment of cable j per newton on segment s's bending
        let m = |s: usize, j: usize| -> f64 {
            self.segments[s]
                .clone()
                .map(|i| a[(7 + 2 * i, 12 + j)])
                .sum()
        };
        for s in (0..self.segments.len()).rev() {
            let e = self.bending(s, qt) - self.bending(s, &q[6..]);
            let ed = self.bending(s, rt) - self.bending(s, &qd[6..]);
            let mut want = self.kp[s] * e + self.kd[s] * ed;
            for (j, &tj) in u[12..].iter().enumerate() {
                if tj > 0.0 {
                    want -= m(s, j) * tj;
                }
            }
            // μ_j: the cables of this segment that pull the way we need
            let active: Vec<usize> = self.cables[s]
                .iter()
                .copied()
                .filter(|&j| m(s, j) * want > 0.0)
                .collect();
            let arm: f64 = active.iter().map(|&j| m(s, j)).sum();
            if arm != 0.0 {
                let tension = (want / arm).max(0.0);
                for j in active {
                    u[12 + j] = tension;
                }
            }
        }
    }
}

impl InputLaw for UsrtCableLaw<'_> {
    fn inputs(&mut self, t: f64, q: &[f64], qd: &[f64], u: &mut [f64]) {
        let (qt, rt) = (self.target.at(t), self.target.rate(t));
        let a = self.engine.actuation(q);
        self.tensions(q, qd, &qt, &rt, &a, u);
    }
    /// Differences of the law (it switches cables on and off, so it has no
    /// derivative in closed form), with the plan evaluated once per time
    /// and the actuation matrix once per q. A perturbed q costs an
    /// actuation matrix, the bulk of this Jacobian, so q gets one-sided
    /// differences (error ~ √ε, harmless in the integrator's Jacobian) and
    /// only over the tail coordinates: the law reads the torso pose nowhere
    /// (the bending is of tail joints, the moment arms are tail rows of the
    /// cable columns), which `tests/tests/stiff.rs` checks against central
    /// differences over every coordinate. q̇ and t are central (cheap).
    fn input_jacobian(
        &mut self,
        t: f64,
        q: &[f64],
        qd: &[f64],
        du_dq: &mut DMatrix<f64>,
        du_dqd: &mut DMatrix<f64>,
        du_dt: &mut [f64],
    ) {
        let p = du_dt.len();
        let (mut up, mut um, mut u0) = (vec![0.0; p], vec![0.0; p], vec![0.0; p]);
        let (qt, rt) = (self.target.at(t), self.target.rate(t));
        let a = self.engine.actuation(q);
        self.tensions(q, qd, &qt, &rt, &a, &mut u0);
        du_dq.fill(0.0);
        let mut x = q.to_vec();
        for j in 6..q.len() {
            let h = f64::EPSILON.sqrt() * q[j].abs().max(1.0);
            x[j] = q[j] + h;
            self.tensions(&x, qd, &qt, &rt, &self.engine.actuation(&x), &mut up);
            x[j] = q[j];
            for i in 0..p {
                du_dq[(i, j)] = (up[i] - u0[i]) / h;
            }
        }
        let mut v = qd.to_vec();
        for j in 0..qd.len() {
            let h = difference_step(qd[j]);
            v[j] = qd[j] + h;
            self.tensions(q, &v, &qt, &rt, &a, &mut up);
            v[j] = qd[j] - h;
            self.tensions(q, &v, &qt, &rt, &a, &mut um);
            v[j] = qd[j];
            for i in 0..p {
                du_dqd[(i, j)] = (up[i] - um[i]) / (2.0 * h);
            }
        }
        let h = difference_step(t);
        let (qp, rp) = (self.target.at(t + h), self.target.rate(t + h));
        let (qm, rm) = (self.target.at(t - h), self.target.rate(t - h));
        self.tensions(q, qd, &qp, &rp, &a, &mut up);
        self.tensions(q, qd, &qm, &rm, &a, &mut um);
        for i in 0..p {
            du_dt[i] = (up[i] - um[i]) / (2.0 * h);
        }
    }
}

/// The model file's tail controller tracking `target` on top of the static
/// inputs `u0` (legs and tail): the PD law for PT and R3, the cable law for
/// the USRT (whose tail part of `u0` is unused: cables start slack).
pub fn tail_law<'a>(
    engine: &'a dyn Engine,
    u0: Vec<f64>,
    target: &'a dyn Target,
) -> Result<Box<dyn InputLaw + 'a>, String> {
    let model = engine.model();
    let ctl = model.file.control.clone().ok_or_else(|| {
        format!(
            "model `{}` has no [control] gains (see models/*.toml)",
            model.name()
        )
    })?;
    Ok(match &model.file.tail {
        TailParams::Usrt(u) => {
            let segments = u.segments();
            let cables = segments
                .iter()
                .map(|s| {
                    (0..u.cables.end_link.len())
                        .filter(|&j| u.cables.end_link[j] == s.end)
                        .collect()
                })
                .collect();
            Box::new(UsrtCableLaw {
                engine,
                legs: u0[..12].to_vec(),
                kp: ctl.kp,
                kd: ctl.kd,
                segments,
                cables,
                target,
            })
        }
        _ => Box::new(TailPd {
            u_static: u0,
            kp: ctl.kp,
            kd: ctl.kd,
            target,
        }),
    })
}
