//! The numerical experiments of Sect. 5 (EXPERIMENTS.md): E1 yaw bending,
//! E2 pure rolling, E3 coupled rolling (PT vs R3), E4 rigid R3 vs flexible USRT.

use quadtail::control::{tail_law_for, CableLaw, Target};
use quadtail::engine::Engine;
use quadtail::ode::{Integrator, OdeOptions, Stats};
use quadtail::sim::{
    sample_times, sampled_inputs, samples_and_failure, simulate, simulate_fixed_torso, InputLaw,
    Trajectory,
};
use quadtail::statics::{passive_equilibrium, static_inputs};
use quadtail::trajectory::{
    arc_angle, cubic, pendulum_direction, pendulum_for_roll, r3_for_direction, sine,
};
use quadtail_model::file::Control;
use quadtail_model::model::TailPoints;
use quadtail_model::{BaseMode, Model, TailKind, TailParams};
use std::f64::consts::FRAC_PI_2;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Experiment {
    E1,
    E2,
    E3,
    E4,
}

impl Experiment {
    pub fn name(self) -> &'static str {
        ["e1", "e2", "e3", "e4"][self as usize]
    }
    pub fn title(self) -> &'static str {
        [
            "E1 yaw bending",
            "E2 pure rolling",
            "E3 coupled rolling",
            "E4 pitch bending, R3 vs USRT",
        ][self as usize]
    }
}

impl std::str::FromStr for Experiment {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "e1" => Ok(Experiment::E1),
            "e2" => Ok(Experiment::E2),
            "e3" => Ok(Experiment::E3),
            "e4" => Ok(Experiment::E4),
            _ => Err(format!(
                "unknown experiment `{s}` (expected e1, e2, e3 or e4)"
            )),
        }
    }
}

/// Which tail, and for the R3 how its bending is matched to a COM angle.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Variant {
    /// the pendulum tail
    Pt,
    /// R3 with `β = α_c/12` from Eq. 86, as the paper
    R3,
    /// R3 with β matching the chain's actual COM angle exactly
    R3d,
    Usrt,
}

impl Variant {
    pub fn name(self) -> &'static str {
        ["pt", "r3", "r3d", "usrt"][self as usize]
    }
    pub fn label(self) -> &'static str {
        ["PT", "R3", "R3d", "USR"][self as usize]
    }
    pub fn tail(self) -> TailKind {
        match self {
            Variant::Pt => TailKind::Pendulum,
            Variant::R3 | Variant::R3d => TailKind::R3,
            Variant::Usrt => TailKind::Usrt,
        }
    }
}

/// One run of one experiment.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunSpec {
    pub experiment: Experiment,
    pub variant: Variant,
    pub mode: BaseMode,
    /// θ_b (E1), θ_com (E2), amplitude (E4); unused in E3 (degrees)
    pub angle_deg: f64,
    pub duration: f64,
    /// Torso held (E4's full-period variant).
    pub fixed_torso: bool,
    /// The integration method [`run`] uses, at the paper's tolerances
    /// ([`RunSpec::ode_options`]); DOPRI5 in the paper's study.
    pub integrator: Integrator,
    /// The USRT's cable law ([`CableLaw::Loose`], the study's, for the
    /// other tails).
    pub cable: CableLaw,
}

impl RunSpec {
    /// The integrator options of [`run`]: `integrator` at rtol 1e-6, atol
    /// 1e-8 (the paper's ode45 tolerances) for either method. At these
    /// RODAS4's final state is as close to a tight run (DOPRI5 at rtol
    /// 1e-10) as DOPRI5's is, on every run of E1–E4 (docs/integrators.md);
    /// at rtol 1e-5 it is only on E4's free-torso USRT run.
    pub fn ode_options(&self) -> OdeOptions {
        OdeOptions {
            integrator: self.integrator,
            ..OdeOptions::default()
        }
    }

    /// The run's name (file names, progress): the same for either integrator.
    pub fn id(&self) -> String {
        let mut s = format!("{}_{}", self.experiment.name(), self.variant.name());
        if self.experiment != Experiment::E3 {
            s += &format!("_{}", self.angle_deg);
        }
        s += &format!("_{}", self.mode);
        if self.fixed_torso {
            s += "_fixed";
        }
        if self.cable != CableLaw::Loose {
            s += &format!("_{}", self.cable.name());
        }
        s
    }
}

/// The runs of [`all_runs`] in `modes` of experiment `e`, filtered as
/// `quadtail experiment` filters them: only at `angle` (θ_b in E1, θ_com in
/// E2; degrees), only with `tail`, only E4's USRT runs under `cable` (and
/// the other tails' runs). Err when a filter cannot apply or nothing is left.
pub fn select(
    e: Experiment,
    angle: Option<f64>,
    tail: Option<TailKind>,
    cable: Option<CableLaw>,
    modes: &[BaseMode],
) -> Result<Vec<RunSpec>, String> {
    if let (Some(a), Experiment::E3 | Experiment::E4) = (angle, e) {
        return Err(format!(
            "--angle {}: {} has no angles to choose from (only e1, θ_b, and e2, θ_com: 10, 20, …, 80°)",
            quadtail_model::file::num(a),
            e.name()
        ));
    }
    let specs: Vec<RunSpec> = (modes.iter().flat_map(|&m| all_runs(m)))
        .filter(|s| s.experiment == e)
        .filter(|s| angle.is_none_or(|a| (s.angle_deg - a).abs() < 1e-9))
        .filter(|s| tail.is_none_or(|t| s.variant.tail() == t))
        .filter(|s| cable.is_none_or(|c| s.variant != Variant::Usrt || s.cable == c))
        .collect();
    if specs.is_empty() {
        return Err(format!(
            "no run of {} matches the filters (E1/E2 angles are 10, 20, …, 80°)",
            e.name()
        ));
    }
    Ok(specs)
}

/// The runs of `reproduce` for one base mode (DOPRI5, as the paper): the
/// paper's, and E4's USRT again under the tracking cable law (torso free
/// and held) and the bang-bang one (held).
pub fn all_runs(mode: BaseMode) -> Vec<RunSpec> {
    let run = |experiment, variant, angle_deg, duration, fixed_torso| RunSpec {
        experiment,
        variant,
        mode,
        angle_deg,
        duration,
        fixed_torso,
        integrator: Integrator::Dopri5,
        cable: CableLaw::Loose,
    };
    let mut v = Vec::new();
    for k in 1..=8 {
        let a = 10.0 * k as f64;
        for var in [Variant::Pt, Variant::R3, Variant::R3d] {
            v.push(run(Experiment::E1, var, a, 0.3, false));
            v.push(run(Experiment::E2, var, a, 0.3, false));
        }
    }
    for var in [Variant::Pt, Variant::R3, Variant::R3d] {
        v.push(run(Experiment::E3, var, 0.0, 0.3, false));
    }
    for var in [Variant::R3, Variant::Usrt] {
        v.push(run(Experiment::E4, var, 20.0, 0.3, false));
        v.push(run(Experiment::E4, var, 20.0, 1.2, true));
    }
    let usrt = |duration, fixed_torso, cable| RunSpec {
        cable,
        ..run(Experiment::E4, Variant::Usrt, 20.0, duration, fixed_torso)
    };
    v.push(usrt(0.3, false, CableLaw::Tracking));
    v.push(usrt(1.2, true, CableLaw::Tracking));
    v.push(usrt(1.2, true, CableLaw::BangBang));
    v
}

/// The COM angle of the R3 chain with both segments at β (α = 0): the angle
/// of T→COM from the straight direction −y.
pub fn r3_chain_com_angle(model: &Model, beta: f64) -> f64 {
    let q = model.initial_q(&[0.0, beta, beta]);
    let tp = model.tail_points(&q);
    let d = tp.com - tp.points[0];
    (-d.z).atan2(-d.y)
}

/// β whose chain has COM angle θ exactly (bisection; the chain's angle grows
/// with β on the range used here).
pub fn r3_exact_beta(model: &Model, theta: f64) -> Result<f64, String> {
    let sign = theta.signum();
    let t = theta.abs();
    if t == 0.0 {
        return Ok(0.0);
    }
    let (mut lo, mut hi) = (0.0, arc_angle(t)? / 12.0 * 1.05);
    if r3_chain_com_angle(model, hi) < t {
        return Err(format!(
            "no R3 bending reaches a COM angle of {:.2}°",
            t.to_degrees()
        ));
    }
    for _ in 0..80 {
        let mid = 0.5 * (lo + hi);
        if r3_chain_com_angle(model, mid) < t {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok(sign * 0.5 * (lo + hi))
}

/// The tail-coordinate targets of a run.
pub struct Plan {
    variant: Variant,
    experiment: Experiment,
    angle: f64,
    duration: f64,
    /// R3d: β as a function of θ_com, tabulated (bisection is too slow per call)
    beta_table: Option<BetaTable>,
    usrt_joints: usize,
}

struct BetaTable {
    step: f64,
    beta: Vec<f64>,
}

impl BetaTable {
    fn new(model: &Model, max: f64) -> Result<Self, String> {
        let k = 400;
        let step = max / k as f64;
        let beta = (0..=k)
            .map(|i| r3_exact_beta(model, i as f64 * step))
            .collect::<Result<_, _>>()?;
        Ok(BetaTable { step, beta })
    }
    /// β at θ by Catmull–Rom interpolation of the table (smooth enough for the D term).
    fn at(&self, theta: f64) -> f64 {
        let s = theta.signum();
        let x = (theta.abs() / self.step).min((self.beta.len() - 1) as f64);
        let i = (x.floor() as usize).min(self.beta.len() - 2);
        let f = x - i as f64;
        let b = |j: isize| self.beta[(j.max(0) as usize).min(self.beta.len() - 1)];
        let (p0, p1, p2, p3) = (
            b(i as isize - 1),
            b(i as isize),
            b(i as isize + 1),
            b(i as isize + 2),
        );
        let v = p1
            + 0.5
                * f
                * (p2 - p0
                    + f * (2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3 + f * (3.0 * (p1 - p2) + p3 - p0)));
        s * v
    }
}

impl Plan {
    pub fn new(spec: &RunSpec, model: &Model) -> Result<Plan, String> {
        let angle = spec.angle_deg.to_radians();
        let beta_table = if spec.variant == Variant::R3d {
            let max = match spec.experiment {
                Experiment::E3 => 50f64.to_radians(), // θ_com goes from 20° to 50°
                _ => angle.abs(),
            };
            Some(BetaTable::new(model, max.max(1e-3))?)
        } else {
            None
        };
        let usrt_joints = match &model.file.tail {
            TailParams::Usrt(u) => u.joints,
            _ => 0,
        };
        Ok(Plan {
            variant: spec.variant,
            experiment: spec.experiment,
            angle,
            duration: 0.3,
            beta_table,
            usrt_joints,
        })
    }

    /// R3 joint bending for a COM angle (Eq. 86, or exact for R3d).
    fn r3_beta(&self, theta: f64) -> f64 {
        match &self.beta_table {
            Some(t) => t.at(theta),
            None => arc_angle(theta).unwrap_or(f64::NAN) / 12.0,
        }
    }

    /// `θ_com(t)` of the pendulum's motion in E1 and of the sine in E4.
    fn theta_com(&self, t: f64) -> f64 {
        match self.experiment {
            Experiment::E4 => sine(self.angle, 1.2, t),
            _ => cubic(0.0, self.angle, t, self.duration),
        }
    }
}

impl Target for Plan {
    fn at(&self, t: f64) -> Vec<f64> {
        let dur = self.duration;
        match (self.experiment, self.variant) {
            (Experiment::E1, Variant::Pt) => vec![0.0, self.theta_com(t)],
            (Experiment::E1, _) => {
                let b = self.r3_beta(self.theta_com(t));
                vec![-FRAC_PI_2, b, b]
            }
            (Experiment::E2, Variant::Pt) => {
                let (ta, tb) =
                    pendulum_for_roll(self.angle, cubic(0.0, 45f64.to_radians(), t, dur));
                vec![ta, tb]
            }
            (Experiment::E2, _) => {
                let b = self.r3_beta(self.angle);
                vec![cubic(0.0, 45f64.to_radians(), t, dur), b, b]
            }
            (Experiment::E3, v) => {
                let (ta, tb) = (
                    cubic(20f64.to_radians(), 0.0, t, dur),
                    cubic(0.0, -50f64.to_radians(), t, dur),
                );
                if v == Variant::Pt {
                    vec![ta, tb]
                } else {
                    let (th, al) = r3_for_direction(pendulum_direction(ta, tb));
                    let b = self.r3_beta(th);
                    vec![al, b, b]
                }
            }
            (Experiment::E4, Variant::Usrt) => {
                let phi =
                    arc_angle(self.theta_com(t)).unwrap_or(f64::NAN) / self.usrt_joints as f64;
                (0..self.usrt_joints).flat_map(|_| [0.0, phi]).collect()
            }
            (Experiment::E4, _) => {
                let b = self.r3_beta(self.theta_com(t));
                vec![0.0, b, b]
            }
        }
    }
}

/// A run's outcome: the sampled trajectory with its targets, or how far it got.
#[derive(Clone, Debug)]
pub struct RunResult {
    pub spec: RunSpec,
    pub coordinates: Vec<String>,
    pub t: Vec<f64>,
    pub q: Vec<Vec<f64>>,
    pub qd: Vec<Vec<f64>>,
    /// tail-coordinate targets at each sample
    pub target: Vec<Vec<f64>>,
    pub tail_com: Vec<[f64; 3]>,
    /// the actuator inputs at each sample, legs first (the run's input law
    /// evaluated again at the sampled state: the laws hold no state)
    pub inputs: Vec<Vec<f64>>,
    pub stats: Stats,
    /// why the run stopped early, if it did
    pub failure: Option<String>,
    /// contacts the model does not have (reported, not prevented)
    pub flags: Vec<String>,
    pub gains: (Vec<f64>, Vec<f64>),
}

impl RunResult {
    /// Net change of coordinate k (end minus start).
    pub fn net(&self, k: usize) -> f64 {
        self.q.last().map_or(f64::NAN, |q| q[k] - self.q[0][k])
    }
    pub fn net_deg(&self, k: usize) -> f64 {
        self.net(k).to_degrees()
    }
    /// The largest |target − actual| of each tail coordinate (degrees).
    pub fn max_tracking_error_deg(&self) -> Vec<f64> {
        let m = self.coordinates.len() - 6;
        (0..m)
            .map(|k| {
                self.q
                    .iter()
                    .zip(&self.target)
                    .map(|(q, d)| (d[k] - q[6 + k]).abs())
                    .fold(0.0, f64::max)
                    .to_degrees()
            })
            .collect()
    }
    pub fn completed(&self) -> bool {
        self.failure.is_none()
    }
}

/// Segment curvature (m⁻¹): total bending over the segment's length.
pub fn curvatures(model: &Model, qt: &[f64]) -> Vec<f64> {
    match &model.file.tail {
        TailParams::R3(r) => {
            let len = r.links_per_segment as f64 * r.joint_spacing;
            (0..r.segments)
                .map(|s| r.links_per_segment as f64 * qt[1 + s] / len)
                .collect()
        }
        TailParams::Usrt(u) => u
            .segments()
            .iter()
            .map(|s| {
                s.clone().map(|i| qt[2 * i + 1]).sum::<f64>() / (s.len() as f64 * u.joint_spacing)
            })
            .collect(),
        TailParams::Pendulum(_) => vec![],
    }
}

/// How a run starts: its plan, initial state and static inputs, and the
/// controller's gains.
pub struct Start {
    pub plan: Plan,
    pub q0: Vec<f64>,
    pub qd0: Vec<f64>,
    /// the static inputs at `q0`, legs first, which the tail law adds to
    pub u0: Vec<f64>,
    pub gains: Control,
}

/// The start of run `spec` on `engine` (whose model must be the variant's
/// tail), as [`run`] sets it up: the tail law is then
/// `tail_law(engine, u0, &plan)`, integrated with `spec.ode_options()`.
pub fn start(spec: &RunSpec, engine: &dyn Engine) -> Result<Start, String> {
    let model = engine.model();
    if model.tail().kind() != spec.variant.tail() {
        return Err(format!(
            "run {} needs the {} tail, the engine has {}",
            spec.id(),
            spec.variant.tail(),
            model.name()
        ));
    }
    let gains = model.file.control.clone().ok_or_else(|| {
        format!(
            "model `{}` has no [control] gains (see models/*.toml)",
            model.name()
        )
    })?;
    let plan = Plan::new(spec, model)?;
    let mut q0 = model.initial_q(&plan.at(0.0));
    if spec.variant == Variant::Usrt {
        // E4: the USRT starts at its passive equilibrium, cables slack
        q0 = passive_equilibrium(engine, &model.initial_q(&vec![0.0; model.n() - 6]))
            .map_err(|e| e.to_string())?;
    }
    let qd0 = vec![0.0; q0.len()];
    let u0: Vec<f64> = static_inputs(engine, &q0)
        .map_err(|e| e.to_string())?
        .iter()
        .copied()
        .collect();
    Ok(Start {
        plan,
        q0,
        qd0,
        u0,
        gains,
    })
}

/// Runs one experiment on `engine` (whose model must be the variant's tail),
/// with the spec's integrator at the paper's tolerances, rtol 1e-6, atol
/// 1e-8 ([`RunSpec::ode_options`]).
pub fn run(spec: &RunSpec, engine: &dyn Engine) -> Result<RunResult, String> {
    run_with(spec, engine, &spec.ode_options())
}

/// As [`run`] with other integrator options (`opts.integrator` in place
/// of the spec's): tolerances, or `integrator = Rodas4` for the stiff USRT
/// runs of E4.
pub fn run_with(
    spec: &RunSpec,
    engine: &dyn Engine,
    opts: &OdeOptions,
) -> Result<RunResult, String> {
    run_controlled(spec, engine, opts, None)
}

/// A controller of the legs on top of a run's tail law: it overwrites the
/// 12 leg torques `u[..12]` the tail law set (the static ones), the tail's
/// inputs `u[12..]` given (`crate::balance::Balance`).
pub trait LegController {
    fn legs(&mut self, t: f64, q: &[f64], qd: &[f64], u: &mut [f64]);
}

/// The tail law, then the leg controller.
struct WithLegs<'a, 'b> {
    tail: Box<dyn InputLaw + 'a>,
    legs: &'b mut dyn LegController,
}

impl InputLaw for WithLegs<'_, '_> {
    fn inputs(&mut self, t: f64, q: &[f64], qd: &[f64], u: &mut [f64]) {
        self.tail.inputs(t, q, qd, u);
        self.legs.legs(t, q, qd, u);
    }
}

/// As [`run_with`], the legs by `legs` where given (else the static
/// torques held).
pub fn run_controlled(
    spec: &RunSpec,
    engine: &dyn Engine,
    opts: &OdeOptions,
    legs: Option<&mut dyn LegController>,
) -> Result<RunResult, String> {
    let model = engine.model();
    let Start {
        plan,
        q0,
        qd0,
        u0,
        gains: ctl,
    } = start(spec, engine)?;
    let times = sample_times(spec.duration, 0.002);
    let tail = tail_law_for(engine, u0, &plan, spec.cable, spec.fixed_torso)?;
    let mut law: Box<dyn InputLaw + '_> = match legs {
        Some(legs) => Box::new(WithLegs { tail, legs }),
        None => tail,
    };
    let out = if spec.fixed_torso {
        simulate_fixed_torso(engine, &q0, &qd0, law.as_mut(), &times, opts)
    } else {
        simulate(engine, &q0, &qd0, law.as_mut(), &times, opts)
    };
    let (tr, failure) = samples_and_failure(out);
    let target = tr.t.iter().map(|&t| plan.at(t)).collect();
    let inputs = sampled_inputs(law.as_mut(), &tr, model.n_inputs());
    // the tail's points alone (not the whole skeleton's kinematics)
    let tails: Vec<TailPoints> = tr.q.iter().map(|q| model.tail_points(q)).collect();
    let tail_com = tails.iter().map(|s| s.com.into()).collect();
    let flags = contact_flags(model, &tr, &tails);
    Ok(RunResult {
        spec: *spec,
        coordinates: model.coordinate_names(),
        t: tr.t,
        q: tr.q,
        qd: tr.qd,
        target,
        tail_com,
        inputs,
        stats: tr.stats,
        failure,
        flags,
        gains: (ctl.kp, ctl.kd),
    })
}

/// Contacts the model ignores: the tail below the ground, or a tail point
/// inside the torso's outline.
pub(crate) fn contact_flags(model: &Model, tr: &Trajectory, tails: &[TailPoints]) -> Vec<String> {
    let quad = &model.file.quadruped;
    let (mut ground, mut torso) = (None, None);
    for ((t, q), tp) in tr.t.iter().zip(&tr.q).zip(tails) {
        let r = quadtail_model::kin::rot_z(q[5])
            * quadtail_model::kin::rot_y(q[4])
            * quadtail_model::kin::rot_x(q[3]);
        let p = nalgebra::Vector3::new(q[0], q[1], q[2]);
        for x in &tp.points[1..] {
            if ground.is_none() && x.z < 0.0 {
                ground = Some(*t);
            }
            let l = r.transpose() * (x - p);
            let inside = l.x.abs() < quad.torso_width / 2.0
                && l.y.abs() < quad.torso_length / 2.0 - 1e-6
                && l.z.abs() < 0.05;
            if torso.is_none() && inside {
                torso = Some(*t);
            }
        }
    }
    let mut flags = vec![];
    if let Some(t) = ground {
        flags.push(format!(
            "the tail passes below the ground from t = {t:.3} s (no ground contact in the model)"
        ));
    }
    if let Some(t) = torso {
        flags.push(format!(
            "the tail passes through the torso from t = {t:.3} s (no collisions in the model)"
        ));
    }
    flags
}

/// The model of a variant and base mode, for a caller that builds its engines.
pub fn model_for(variant: Variant) -> Model {
    Model::builtin(variant.tail())
}
