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
        let seg = &self.segments;
        let m = |s: usize, j: usize| cable_moment(seg, a, s, j);
        for s in (0..seg.len()).rev() {
            let e = bending(seg, s, qt) - bending(seg, s, &q[6..]);
            let ed = bending(seg, s, rt) - bending(seg, s, &qd[6..]);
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

/// Which cable law a USRT run uses.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum CableLaw {
    /// The study's ([`UsrtCableLaw`]): a PD moment per segment, cables
    /// chosen by its sign. It lags the plan.
    #[default]
    Loose,
    /// Computed torque on the segments' bending ([`UsrtTrackingLaw`]).
    Tracking,
    /// Full tension or none on the cables that pull the way the PD moment
    /// wants ([`UsrtBangBangLaw`]), the switching law the paper's
    /// oscillations come from.
    BangBang,
}

impl CableLaw {
    /// The law's name in run ids and summaries.
    pub fn name(self) -> &'static str {
        ["loose", "tracking", "bangbang"][self as usize]
    }
}

/// As `quadtail experiment --cable`: `loose`, `tracking` or `bang-bang`.
impl std::str::FromStr for CableLaw {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "loose" => Ok(CableLaw::Loose),
            "tracking" => Ok(CableLaw::Tracking),
            "bang-bang" | "bangbang" => Ok(CableLaw::BangBang),
            _ => Err(format!("`{s}`: expected loose, tracking or bang-bang")),
        }
    }
}

/// The segments of a USRT law and, for each, the cables that end on it.
fn usrt_segments(u: &quadtail_model::tail::usrt::Usrt) -> (Vec<Range<usize>>, Vec<Vec<usize>>) {
    let segments = u.segments();
    let cables = segments
        .iter()
        .map(|s| {
            (0..u.cables.end_link.len())
                .filter(|&j| u.cables.end_link[j] == s.end)
                .collect()
        })
        .collect();
    (segments, cables)
}

/// Segment bending `b_s = Σ_{i∈s} φ_i` of tail coordinates `x`.
fn bending(segments: &[Range<usize>], s: usize, x: &[f64]) -> f64 {
    segments[s].clone().map(|i| x[2 * i + 1]).sum()
}

/// The moment per newton of cable j on segment s's bending (its rows of
/// the actuation `a`).
fn cable_moment(segments: &[Range<usize>], a: &DMatrix<f64>, s: usize, j: usize) -> f64 {
    segments[s].clone().map(|i| a[(7 + 2 * i, 12 + j)]).sum()
}

/// A USRT cable law that tracks: computed torque on each segment's pitch
/// bending. It asks for `b̈_s = b̈_d + ω² (b_d − b) + 2ω (ḃ_d − ḃ)`, reads
/// from the dynamics how the bendings accelerate per newton on each
/// segment's lower cable and on its upper pair (the forward dynamics, the
/// torso free or held as the run's), and solves for tensions ≥ 0 (one
/// signed pull per segment, its sign choosing the cables; the least-squares
/// choice where no pull meets both exactly). The yaw bending is left to
/// the springs, as in the study's law.
pub struct UsrtTrackingLaw<'a> {
    pub engine: &'a dyn Engine,
    pub legs: Vec<f64>,
    /// the bending error's natural frequency (rad/s), critically damped
    pub omega: f64,
    pub segments: Vec<Range<usize>>,
    pub cables: Vec<Vec<usize>>,
    pub target: &'a dyn Target,
    /// predict with the torso held (the run's own setting)
    pub torso_held: bool,
}

impl UsrtTrackingLaw<'_> {
    /// The bendings' accelerations under inputs `u`, or None if the
    /// dynamics refuse the state.
    fn bending_acc(&self, q: &[f64], qd: &[f64], u: &[f64]) -> Option<Vec<f64>> {
        let n = q.len();
        let mut qdd = vec![0.0; n];
        if self.torso_held {
            self.engine.tail_dynamics(q, qd, u, &mut qdd[6..]).ok()?;
        } else {
            self.engine.forward_dynamics(q, qd, u, &mut qdd).ok()?;
        }
        let tail = &qdd[6..];
        Some(
            (0..self.segments.len())
                .map(|s| bending(&self.segments, s, tail))
                .collect(),
        )
    }
}

impl InputLaw for UsrtTrackingLaw<'_> {
    fn inputs(&mut self, t: f64, q: &[f64], qd: &[f64], u: &mut [f64]) {
        u.fill(0.0);
        u[..12].copy_from_slice(&self.legs);
        let k = self.segments.len();
        let h = difference_step(t);
        let (qt, rt) = (self.target.at(t), self.target.rate(t));
        let (rp, rm) = (self.target.rate(t + h), self.target.rate(t - h));
        let (w, seg) = (self.omega, &self.segments);
        let want: Vec<f64> = (0..k)
            .map(|s| {
                let acc = (bending(seg, s, &rp) - bending(seg, s, &rm)) / (2.0 * h);
                acc + w * w * (bending(seg, s, &qt) - bending(seg, s, &q[6..]))
                    + 2.0 * w * (bending(seg, s, &rt) - bending(seg, s, &qd[6..]))
            })
            .collect();
        let Some(base) = self.bending_acc(q, qd, u) else {
            return; // a state the dynamics refuse: cables slack
        };
        let a = self.engine.actuation(q);
        // per segment and direction (+: bends it down), its cables and the
        // bendings' response to a newton on each of them
        let mut pulls: Vec<[(Vec<usize>, Vec<f64>); 2]> = Vec::with_capacity(k);
        for s in 0..k {
            let side = |sign: f64| -> (Vec<usize>, Vec<f64>) {
                let js: Vec<usize> = (self.cables[s].iter().copied())
                    .filter(|&j| cable_moment(seg, &a, s, j) * sign > 0.0)
                    .collect();
                let mut v = u.to_vec();
                for &j in &js {
                    v[12 + j] = 1.0;
                }
                let r = match (js.is_empty(), self.bending_acc(q, qd, &v)) {
                    (false, Some(acc)) => acc.iter().zip(&base).map(|(x, b)| x - b).collect(),
                    _ => vec![0.0; k],
                };
                (js, r)
            };
            pulls.push([side(1.0), side(-1.0)]);
        }
        let d: Vec<f64> = want.iter().zip(&base).map(|(w, b)| w - b).collect();
        let tension = nonnegative_pulls(&pulls, &d);
        for (s, (dir, x)) in tension.into_iter().enumerate() {
            for &j in &pulls[s][dir].0 {
                u[12 + j] = x;
            }
        }
    }
}

/// For each segment the direction and the pull `x ≥ 0` that bring
/// `Σ_s x_s r_s(dir_s)` nearest `d` (`pulls[s][dir] = (cables, response)`):
/// every direction choice, each solved in full and with pulls dropped
/// (least squares clipped at 0); the nearest wins, the smaller total pull
/// between equals.
fn nonnegative_pulls(pulls: &[[(Vec<usize>, Vec<f64>); 2]], d: &[f64]) -> Vec<(usize, f64)> {
    let k = pulls.len();
    let mut best: Option<(f64, f64, Vec<(usize, f64)>)> = None;
    for dirs in 0..(1usize << k) {
        for keep in 0..(1usize << k) {
            let on: Vec<usize> = (0..k).filter(|s| keep >> s & 1 == 1).collect();
            let col = |s: usize| &pulls[s][dirs >> s & 1].1;
            // normal equations of the kept pulls (k ≤ 2 here; any small k)
            let m = on.len();
            let mut g = DMatrix::<f64>::zeros(m, m);
            let mut b = nalgebra::DVector::<f64>::zeros(m);
            for (a, &sa) in on.iter().enumerate() {
                b[a] = col(sa).iter().zip(d).map(|(x, y)| x * y).sum();
                for (c, &sc) in on.iter().enumerate() {
                    g[(a, c)] = col(sa).iter().zip(col(sc)).map(|(x, y)| x * y).sum();
                }
            }
            let x = if m == 0 {
                b
            } else {
                match g.lu().solve(&b) {
                    Some(x) if x.iter().all(|v| v.is_finite() && *v >= 0.0) => x,
                    _ => continue,
                }
            };
            let mut r = d.to_vec();
            for (a, &s) in on.iter().enumerate() {
                for (ri, ci) in r.iter_mut().zip(col(s)) {
                    *ri -= x[a] * ci;
                }
            }
            let res: f64 = r.iter().map(|v| v * v).sum();
            let total: f64 = x.iter().sum();
            let pick: Vec<(usize, f64)> = (0..k)
                .map(|s| {
                    let x = on.iter().position(|&o| o == s).map_or(0.0, |a| x[a]);
                    (dirs >> s & 1, x)
                })
                .collect();
            let better = match &best {
                None => true,
                Some((br, bt, _)) => {
                    res < br * (1.0 - 1e-12) || (res <= br * (1.0 + 1e-12) && total < *bt)
                }
            };
            if better {
                best = Some((res, total, pick));
            }
        }
    }
    best.map_or_else(|| vec![(0, 0.0); k], |b| b.2)
}

/// The switching law: on each segment the full `tension` on the cables
/// that pull the way `M = Kp (b_d − b) + Kd (ḃ_d − ḃ)` wants, none on the
/// others. It switches across a band of `|M| < Kp·BANG_BANG_BAND` (the
/// tension ramps there), so that the right-hand side stays continuous for
/// the integrator; outside the band it is all or nothing.
pub struct UsrtBangBangLaw<'a> {
    pub engine: &'a dyn Engine,
    pub legs: Vec<f64>,
    pub kp: Vec<f64>,
    pub kd: Vec<f64>,
    pub tension: f64,
    pub segments: Vec<Range<usize>>,
    pub cables: Vec<Vec<usize>>,
    pub target: &'a dyn Target,
}

impl InputLaw for UsrtBangBangLaw<'_> {
    fn inputs(&mut self, t: f64, q: &[f64], qd: &[f64], u: &mut [f64]) {
        u.fill(0.0);
        u[..12].copy_from_slice(&self.legs);
        let (qt, rt) = (self.target.at(t), self.target.rate(t));
        let a = self.engine.actuation(q);
        let seg = &self.segments;
        for s in 0..seg.len() {
            let e = bending(seg, s, &qt) - bending(seg, s, &q[6..]);
            let ed = bending(seg, s, &rt) - bending(seg, s, &qd[6..]);
            let want = self.kp[s] * e + self.kd[s] * ed;
            let on = (want.abs() / (self.kp[s] * BANG_BANG_BAND)).min(1.0);
            for &j in &self.cables[s] {
                if cable_moment(seg, &a, s, j) * want > 0.0 {
                    u[12 + j] = self.tension * on;
                }
            }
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
    tail_law_for(engine, u0, target, CableLaw::Loose, false)
}

/// [`tail_law`] with the USRT's cable law `cable` (its tracking law
/// predicts with the torso held where `torso_held`; the PT's and the R3's
/// law is the PD one whatever `cable` is). The bang-bang law pulls with
/// [`BANG_BANG_TENSION`].
pub fn tail_law_for<'a>(
    engine: &'a dyn Engine,
    u0: Vec<f64>,
    target: &'a dyn Target,
    cable: CableLaw,
    torso_held: bool,
) -> Result<Box<dyn InputLaw + 'a>, String> {
    let model = engine.model();
    let ctl = model.file.control.clone().ok_or_else(|| {
        format!(
            "model `{}` has no [control] gains (see models/*.toml)",
            model.name()
        )
    })?;
    let legs = u0[..12].to_vec();
    Ok(match &model.file.tail {
        TailParams::Usrt(u) => {
            let (segments, cables) = usrt_segments(u);
            match cable {
                CableLaw::Loose => Box::new(UsrtCableLaw {
                    engine,
                    legs,
                    kp: ctl.kp,
                    kd: ctl.kd,
                    segments,
                    cables,
                    target,
                }),
                CableLaw::Tracking => Box::new(UsrtTrackingLaw {
                    engine,
                    legs,
                    omega: TRACKING_OMEGA,
                    segments,
                    cables,
                    target,
                    torso_held,
                }),
                CableLaw::BangBang => Box::new(UsrtBangBangLaw {
                    engine,
                    legs,
                    kp: ctl.kp,
                    kd: ctl.kd,
                    tension: BANG_BANG_TENSION,
                    segments,
                    cables,
                    target,
                }),
            }
        }
        _ => Box::new(TailPd {
            u_static: u0,
            kp: ctl.kp,
            kd: ctl.kd,
            target,
        }),
    })
}

/// The tracking cable law's bending error frequency (rad/s).
pub const TRACKING_OMEGA: f64 = 40.0;

/// The bang-bang law's tension (N).
pub const BANG_BANG_TENSION: f64 = 40.0;

/// The bang-bang law's switching band, as a bending error (rad): 0.1°.
pub const BANG_BANG_BAND: f64 = 0.1 * std::f64::consts::PI / 180.0;
