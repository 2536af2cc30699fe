//! Gradient-based tail design (issue 20): the continuous parameters of a
//! sweep's space, within their ranges, chosen to maximise a stabilisation
//! metric of the space's experiment by L-BFGS (argmin), with the gradient
//! from forward sensitivities integrated alongside the simulation.
//!
//! The metric `J(p)` is the one the sweep reports for the design `p`:
//! the net torso rotation `|(Δφx, Δφy, Δφz)|` in degrees (the objective of
//! `pareto`), or that over the tail mass (`net_rotation_per_kg_deg`).
//! Larger is better.
//!
//! The sensitivities `S_j = ∂x/∂p̂_j` of the state `x = [q; q̇]` with respect
//! to each parameter on the unit scale of its range (`p = lo + (hi − lo)·p̂`)
//! obey, with the tail law `u(t, x, p)`,
//!
//! ```text
//! Ṡ_j = [S_q̇; (∂q̈/∂x + ∂q̈/∂u·∂u/∂x)·S_j + ∂q̈/∂u·∂u/∂p̂_j + ∂q̈/∂P·∂P/∂p̂_j],
//! S_j(0) = ∂x0/∂p̂_j
//! ```
//!
//! `∂q̈/∂x`, `∂q̈/∂u` and `∂q̈/∂P` (over every model-file parameter P) come
//! from the engine ([`Engine::forward_dynamics_derivatives`],
//! [`Engine::forward_dynamics_parameter_derivatives`]). The cheap parts are
//! central differences: `∂u/∂x` of the law (affine in x for PT and R3, so
//! exact to round-off), `∂u/∂p̂` (the static inputs and gains of the designs
//! `p ± h`, run through their own laws at the same `(t, x)`), `∂x0/∂p̂`, `∂P/∂p̂`
//! (the model file with the field moved) and the tail mass's derivative.
//!
//! The sensitivities ride along in the solver's state scaled by 2⁻¹⁰⁰ and
//! padded to a power-of-4 number of blocks, with the tolerances scaled by
//! the matching power of 2: the error norm (Hairer's RMS over all
//! components) then sees the state alone, bit for bit, so the steps — and
//! with them `J` — are exactly those of the sweep's run of the design, and
//! `S` is the derivative of that discrete map with its steps held.

use crate::experiments::{start, RunSpec, Start};
use crate::sweep::{design_engine, tail_mass, Exp, Space};
use argmin::core::{
    observers::{Observe, ObserverMode},
    CostFunction, Executor, Gradient, IterState, State, KV,
};
use argmin::solver::linesearch::MoreThuenteLineSearch;
use argmin::solver::quasinewton::LBFGS;
use quadtail::control::tail_law;
use quadtail::engine::Engine;
use quadtail::ode::{self, OdeOptions, OdeSystem};
use quadtail::sim::{InputLaw, SimFailure, Trajectory};
use quadtail_model::file::num;
use quadtail_model::{Model, ModelError, ModelFile};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

/// What is maximised.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Objective {
    /// `|(Δφx, Δφy, Δφz)|` (deg), the length of the sweep's three
    /// `net_phi_*_deg` columns
    NetRotation,
    /// the sweep's `net_rotation_per_kg_deg`: the above over the tail mass
    NetRotationPerKg,
}

impl Objective {
    pub fn name(self) -> &'static str {
        match self {
            Objective::NetRotation => "net_rotation_deg",
            Objective::NetRotationPerKg => "net_rotation_per_kg_deg",
        }
    }
    pub fn unit(self) -> &'static str {
        match self {
            Objective::NetRotation => "°",
            Objective::NetRotationPerKg => "°/kg",
        }
    }
}

impl std::str::FromStr for Objective {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "net_rotation_deg" | "net_rotation" => Ok(Objective::NetRotation),
            "net_rotation_per_kg_deg" | "net_rotation_per_kg" => Ok(Objective::NetRotationPerKg),
            _ => Err(format!(
                "unknown objective `{s}` (expected net_rotation_deg or net_rotation_per_kg_deg)"
            )),
        }
    }
}

/// One varied parameter: its index among the space's parameters and its box.
#[derive(Clone, Debug, PartialEq)]
pub struct Free {
    pub index: usize,
    pub path: String,
    pub lo: f64,
    pub hi: f64,
}

impl Free {
    fn range(&self) -> f64 {
        self.hi - self.lo
    }
}

/// The design problem of one space and one of its experiments.
pub struct Design<'a> {
    pub space: &'a Space,
    pub spec: RunSpec,
    /// the experiment's name in the space (its column prefix)
    pub experiment: String,
    pub objective: Objective,
    /// the parameters varied, in the space's order
    pub free: Vec<Free>,
    /// every space parameter's value; the free ones are overwritten per design
    base: Vec<f64>,
    /// the integrator's tolerances (default: the sweep's)
    pub opts: OdeOptions,
}

/// `J` and its gradient at one design.
#[derive(Clone, Debug, PartialEq)]
pub struct Evaluation {
    /// the free parameters' values
    pub p: Vec<f64>,
    pub j: f64,
    /// `∂J/∂p`, per unit of each parameter
    pub grad: Vec<f64>,
    /// `∂J/∂p̂`, per range of each parameter
    pub grad_unit: Vec<f64>,
    pub engine: &'static str,
    pub rhs_evals: usize,
}

/// Central-difference step of the cheap parts, on the unit scale of a
/// range: truncation (h²) and round-off (ε/h) both near 1e-11 relative.
const H_UNIT: f64 = 1e-5;

/// The sensitivities' scale in the solver's state (exact: a power of 2).
const EPS: f64 = 1.0 / (1u128 << 100) as f64;

impl<'a> Design<'a> {
    /// The design problem of `space`: its experiment `experiment` (by name;
    /// may be left out when the space has one), its continuous parameters
    /// with more than one value, each within `[min, max]` of its values or
    /// its sampled range.
    pub fn new(
        space: &'a Space,
        experiment: Option<&str>,
        objective: Objective,
    ) -> Result<Design<'a>, String> {
        let file = space.path.display();
        let names: Vec<&str> = space.experiments.iter().map(|(n, _)| n.as_str()).collect();
        let (name, exp) = match experiment {
            None if space.experiments.len() > 1 => {
                return Err(format!(
                    "{file}: runs {} experiments ({}); pick one with --experiment NAME",
                    names.len(),
                    names.join(", ")
                ))
            }
            None => &space.experiments[0],
            Some(want) => space
                .experiments
                .iter()
                .find(|(n, _)| n == want)
                .ok_or_else(|| {
                    format!(
                        "--experiment {want}: no such experiment in {file} (it has {})",
                        names.join(", ")
                    )
                })?,
        };
        let spec = match exp {
            Exp::Run(s) => *s,
            Exp::Scenario { path, .. } => {
                return Err(format!(
                    "{file}: experiment `{name}` runs the scenario file {}; optimize runs E1–E4 (kind = \"e1\" … \"e4\")",
                    path.display()
                ))
            }
        };
        if spec.integrator != ode::Integrator::Dopri5 {
            return Err(format!(
                "{file}: experiment `{name}` runs on {} (integrator = \"{}\"); optimize integrates its sensitivities with DOPRI5, on the steps of a DOPRI5 sweep: leave integrator out or give \"dopri5\"",
                spec.integrator.name().to_uppercase(),
                spec.integrator
            ));
        }
        if spec.fixed_torso {
            return Err(format!(
                "{file}: experiment `{name}` holds the torso, which has no net rotation to maximise"
            ));
        }
        let mut free = Vec::new();
        let mut base = Vec::new();
        for (i, p) in space.parameters.iter().enumerate() {
            let (lo, hi) = match p.sampled {
                Some([lo, hi]) => (lo, hi),
                None => p
                    .values
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                        (a.min(v), b.max(v))
                    }),
            };
            base.push(lo);
            if lo == hi {
                continue; // one value: held
            }
            if p.is_integer() {
                return Err(format!(
                    "{file}: parameter[{i}] {} is an integer (a count) with several values; optimize varies continuous parameters only: give it one value (values = [{}])",
                    p.path,
                    num(lo)
                ));
            }
            free.push(Free {
                index: i,
                path: p.path.clone(),
                lo,
                hi,
            });
        }
        if free.is_empty() {
            return Err(format!(
                "{file}: no continuous parameter to vary (every [[parameter]] has one value); give one a range = [lo, hi] with count = n, or several values"
            ));
        }
        Ok(Design {
            space,
            spec,
            experiment: name.clone(),
            objective,
            free,
            base,
            opts: OdeOptions::default(),
        })
    }

    /// Every space parameter's value at the free values `p`.
    pub fn values(&self, p: &[f64]) -> Vec<f64> {
        let mut v = self.base.clone();
        for (f, &x) in self.free.iter().zip(p) {
            v[f.index] = x;
        }
        v
    }

    fn label(&self, p: &[f64]) -> String {
        let parts: Vec<String> = (self.free.iter().zip(p))
            .map(|(f, &x)| format!("{} = {}", f.path, num(x)))
            .collect();
        format!("design {}", parts.join(", "))
    }

    /// The model file of the design `p`, checked like any model file.
    pub fn model(&self, p: &[f64]) -> Result<Model, String> {
        let text = self.space.design_text(&self.values(p));
        let file =
            ModelFile::parse(&text, &PathBuf::from(self.label(p))).map_err(|e| e.to_string())?;
        Ok(Model::new(file))
    }

    /// Where the optimiser starts: `start` (checked against the box) or the
    /// middle of the box, each value at least [`START_INSET`] of its range
    /// inside.
    pub fn start_point(&self, start: Option<&[f64]>) -> Result<Vec<f64>, String> {
        let mut p0 = match start {
            Some(p) => {
                self.check(p, "--start")?;
                p.to_vec()
            }
            None => self.free.iter().map(|f| 0.5 * (f.lo + f.hi)).collect(),
        };
        for (x, f) in p0.iter_mut().zip(&self.free) {
            *x = x.clamp(
                f.lo + START_INSET * f.range(),
                f.hi - START_INSET * f.range(),
            );
        }
        Ok(p0)
    }

    /// Checks `p` against the box: as many values as free parameters, each finite and within its range.
    pub fn check(&self, p: &[f64], what: &str) -> Result<(), String> {
        if p.len() != self.free.len() {
            let paths: Vec<&str> = self.free.iter().map(|f| f.path.as_str()).collect();
            return Err(format!(
                "{what}: {} values for {} parameters ({})",
                p.len(),
                paths.len(),
                paths.join(", ")
            ));
        }
        for (f, &x) in self.free.iter().zip(p) {
            if !(x.is_finite() && f.lo <= x && x <= f.hi) {
                return Err(format!(
                    "{what}: {} = {} is outside its range [{}, {}]",
                    f.path,
                    num(x),
                    num(f.lo),
                    num(f.hi)
                ));
            }
        }
        Ok(())
    }

    /// `J(p)` and `∂J/∂p` by forward sensitivities (see the module's notes).
    pub fn evaluate(&self, p: &[f64]) -> Result<Evaluation, String> {
        self.run(p, true)
    }

    /// `J(p)` alone: the same integration without the sensitivities (the
    /// same steps, so the same J); its `grad` is empty.
    pub fn value(&self, p: &[f64]) -> Result<Evaluation, String> {
        self.run(p, false)
    }

    fn run(&self, p: &[f64], gradient: bool) -> Result<Evaluation, String> {
        self.check(p, "design")?;
        let at = |e: String| format!("{}: {e}", self.label(p));
        let model = self.model(p).map_err(at)?;
        let engine = design_engine(model, self.spec.mode).map_err(at)?;
        let nominal = start(&self.spec, engine.as_ref()).map_err(at)?;
        // the designs p ± h·range of each free parameter
        let mut sides = Vec::new();
        for (k, f) in self.free.iter().enumerate().filter(|_| gradient) {
            let side = |sign: f64| -> Result<Side, String> {
                let mut ps = p.to_vec();
                ps[k] = p[k] + sign * H_UNIT * f.range();
                let model = self.model(&ps).map_err(|e| {
                    format!("{e} (a central difference of {} at {})", f.path, num(p[k]))
                })?;
                let mass = tail_mass(&model);
                let params = model.file.parameter_values();
                let engine = design_engine(model, self.spec.mode)?;
                let begin = start(&self.spec, engine.as_ref())?;
                Ok(Side {
                    value: ps[k],
                    engine,
                    start: begin,
                    params,
                    mass,
                })
            };
            let (minus, plus) = (side(-1.0).map_err(at)?, side(1.0).map_err(at)?);
            sides.push([minus, plus]);
        }
        let n = engine.model().n();
        let mut forcing = Vec::new();
        let mut s0 = Vec::new();
        let mut dmass = Vec::new();
        for ([minus, plus], f) in sides.iter().zip(&self.free) {
            // the unit-scale step actually taken (p ± h rounds)
            let dh = (plus.value - minus.value) / f.range();
            let dpar: Vec<f64> = (plus.params.iter().zip(&minus.params))
                .map(|(a, b)| (a - b) / dh)
                .collect();
            forcing.push(dpar.iter().any(|&d| d != 0.0).then_some(dpar));
            let (xp, xm) = (plus.start.start_state(), minus.start.start_state());
            s0.push(
                (xp.iter().zip(&xm))
                    .map(|(a, b)| (a - b) / dh)
                    .collect::<Vec<f64>>(),
            );
            dmass.push((plus.mass - minus.mass) / dh);
        }
        let law = tail_law(engine.as_ref(), nominal.u0.clone(), &nominal.plan).map_err(at)?;
        let mut perturbed = Vec::new();
        for ([minus, plus], f) in sides.iter().zip(&self.free) {
            let dh = (plus.value - minus.value) / f.range();
            perturbed.push((minus.law().map_err(at)?, plus.law().map_err(at)?, dh));
        }
        let np = perturbed.len();
        // blocks of 2n: the state and the sensitivities, padded to a power of 4
        let blocks = (1 + np).next_power_of_two();
        let blocks = if blocks.trailing_zeros() % 2 == 1 {
            blocks * 2
        } else {
            blocks
        };
        // k = sqrt(2n / dim) = 2^-(log4 blocks), exact
        let k = 1.0 / f64::from(1u32 << (blocks.trailing_zeros() / 2));
        let opts = OdeOptions {
            rtol: self.opts.rtol * k,
            atol: self.opts.atol * k,
            ..self.opts
        };
        let mut y0 = nominal.start_state();
        y0.resize(2 * n * blocks, 0.0);
        for (j, s) in s0.iter().enumerate() {
            for (i, v) in s.iter().enumerate() {
                y0[2 * n * (1 + j) + i] = EPS * v;
            }
        }
        let mut sys = Augmented {
            engine: engine.as_ref(),
            law,
            perturbed,
            forcing,
            n,
            np,
            blocks,
            u: vec![0.0; engine.model().n_inputs()],
            up: vec![0.0; engine.model().n_inputs()],
            um: vec![0.0; engine.model().n_inputs()],
            x: vec![0.0; 2 * n],
        };
        let times = [0.0, self.spec.duration];
        let sol = ode::solve(&mut sys, 0.0, &y0, &times, &opts).map_err(|error| {
            let f = SimFailure {
                error,
                partial: Trajectory {
                    t: vec![],
                    q: vec![],
                    qd: vec![],
                    stats: Default::default(),
                },
            };
            at(format!("the run stopped {f}"))
        })?;
        let y = sol
            .state(1)
            .ok_or_else(|| at("the run has no final state".into()))?;
        // the sweep's metric: end minus start of the torso angles
        let net: Vec<f64> = (3..6).map(|i| (y[i] - y0[i]).to_degrees()).collect();
        let mag = net.iter().map(|v| v * v).sum::<f64>().sqrt();
        if !(mag.is_finite() && mag > 0.0) {
            return Err(at(format!(
                "the net torso rotation is {}°, which has no gradient",
                num(mag)
            )));
        }
        let mass = tail_mass(engine.model());
        let mut grad_unit = Vec::with_capacity(np);
        for j in 0..np {
            let s = &y[2 * n * (1 + j)..2 * n * (2 + j)];
            let dnet: Vec<f64> = (3..6)
                .map(|i| ((s[i] - y0[2 * n * (1 + j) + i]) / EPS).to_degrees())
                .collect();
            let dmag = net.iter().zip(&dnet).map(|(a, b)| a * b).sum::<f64>() / mag;
            grad_unit.push(match self.objective {
                Objective::NetRotation => dmag,
                Objective::NetRotationPerKg => dmag / mass - mag * dmass[j] / (mass * mass),
            });
        }
        let j = match self.objective {
            Objective::NetRotation => mag,
            Objective::NetRotationPerKg => mag / mass,
        };
        let grad: Vec<f64> = (grad_unit.iter().zip(&self.free))
            .map(|(g, f)| g / f.range())
            .collect();
        if let Some(i) = grad.iter().position(|g| !g.is_finite()) {
            return Err(at(format!(
                "∂J/∂{} is not finite ({})",
                self.free[i].path, grad[i]
            )));
        }
        Ok(Evaluation {
            p: p.to_vec(),
            j,
            grad,
            grad_unit,
            engine: engine.name(),
            rhs_evals: sol.stats.rhs_evals,
        })
    }
}

/// A design `p ± h` of one free parameter, for the central differences.
struct Side {
    value: f64,
    engine: Box<dyn Engine + Send + Sync>,
    start: Start,
    params: Vec<f64>,
    mass: f64,
}

impl Side {
    fn law(&self) -> Result<Box<dyn InputLaw + '_>, String> {
        tail_law(
            self.engine.as_ref(),
            self.start.u0.clone(),
            &self.start.plan,
        )
    }
}

impl Start {
    /// `[q0; q̇0]`
    fn start_state(&self) -> Vec<f64> {
        self.q0.iter().chain(&self.qd0).copied().collect()
    }
}

/// The laws of the designs `p − h` and `p + h` of one parameter, and the
/// unit-scale step between them.
type Perturbed<'a> = (Box<dyn InputLaw + 'a>, Box<dyn InputLaw + 'a>, f64);

/// `[x; 2⁻¹⁰⁰·S_1; …; 2⁻¹⁰⁰·S_np; 0…]`, each block 2n long.
struct Augmented<'a> {
    engine: &'a dyn Engine,
    law: Box<dyn InputLaw + 'a>,
    /// per free parameter
    perturbed: Vec<Perturbed<'a>>,
    /// per free parameter: `∂P/∂p̂` over the model-file parameters (None: it is none of them)
    forcing: Vec<Option<Vec<f64>>>,
    n: usize,
    np: usize,
    blocks: usize,
    u: Vec<f64>,
    up: Vec<f64>,
    um: Vec<f64>,
    x: Vec<f64>,
}

impl OdeSystem for Augmented<'_> {
    type Error = ModelError;
    fn dim(&self) -> usize {
        2 * self.n * self.blocks
    }
    fn rhs(&mut self, t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), ModelError> {
        let n = self.n;
        let m = self.u.len();
        let (q, qd) = y[..2 * n].split_at(n);
        // the state exactly as the simulation computes it
        self.law.inputs(t, q, qd, &mut self.u);
        dy[..n].copy_from_slice(qd);
        self.engine
            .forward_dynamics(q, qd, &self.u, &mut dy[n..2 * n])?;
        if self.np == 0 {
            return Ok(());
        }
        dy[2 * n * (1 + self.np)..].fill(0.0);
        let d = self.engine.forward_dynamics_derivatives(q, qd, &self.u)?;
        let dp = if self.forcing.iter().any(Option::is_some) {
            Some(
                self.engine
                    .forward_dynamics_parameter_derivatives(q, qd, &self.u)?,
            )
        } else {
            None
        };
        // ∂u/∂x by central differences of the law, by columns
        let mut du_dx = vec![vec![0.0; m]; 2 * n];
        self.x.copy_from_slice(&y[..2 * n]);
        for (c, col) in du_dx.iter_mut().enumerate() {
            let x0 = self.x[c];
            let h = 1e-6 * x0.abs().max(1.0);
            self.x[c] = x0 + h;
            let (xq, xqd) = self.x.split_at(n);
            self.law.inputs(t, xq, xqd, &mut self.up);
            let hp = self.x[c];
            self.x[c] = x0 - h;
            let (xq, xqd) = self.x.split_at(n);
            self.law.inputs(t, xq, xqd, &mut self.um);
            let step = hp - self.x[c];
            self.x[c] = x0;
            for (v, (a, b)) in col.iter_mut().zip(self.up.iter().zip(&self.um)) {
                *v = (a - b) / step;
            }
        }
        // C = [∂q̈/∂q ∂q̈/∂q̇] + ∂q̈/∂u·∂u/∂x, n × 2n
        let mut cm = vec![vec![0.0; 2 * n]; n];
        for (i, row) in cm.iter_mut().enumerate() {
            row[..n].copy_from_slice(&d.dqdd_dq[i]);
            row[n..].copy_from_slice(&d.dqdd_dqd[i]);
            for (v, col) in row.iter_mut().zip(&du_dx) {
                *v += d.dqdd_du[i]
                    .iter()
                    .zip(col)
                    .map(|(b, k)| b * k)
                    .sum::<f64>();
            }
        }
        for j in 0..self.np {
            let (lm, lp, dh) = &mut self.perturbed[j];
            lm.inputs(t, q, qd, &mut self.um);
            lp.inputs(t, q, qd, &mut self.up);
            let du_dp: Vec<f64> = (self.up.iter().zip(&self.um))
                .map(|(a, b)| (a - b) / *dh)
                .collect();
            let s = &y[2 * n * (1 + j)..2 * n * (2 + j)];
            let ds = &mut dy[2 * n * (1 + j)..2 * n * (2 + j)];
            ds[..n].copy_from_slice(&s[n..]);
            for i in 0..n {
                let mut f: f64 = (d.dqdd_du[i].iter().zip(&du_dp)).map(|(b, u)| b * u).sum();
                if let (Some(dp), Some(dpar)) = (&dp, &self.forcing[j]) {
                    f += dp[i].iter().zip(dpar).map(|(a, b)| a * b).sum::<f64>();
                }
                let cs: f64 = cm[i].iter().zip(s).map(|(a, b)| a * b).sum();
                ds[n + i] = cs + EPS * f;
            }
        }
        Ok(())
    }
}

/// `p` of the transformed variable `z` of a box: `p = lo + (hi − lo)·(1 + sin z)/2`.
fn from_z(free: &[Free], z: &[f64]) -> Vec<f64> {
    (free.iter().zip(z))
        .map(|(f, &z)| (f.lo + f.range() * 0.5 * (1.0 + z.sin())).clamp(f.lo, f.hi))
        .collect()
}

fn to_z(free: &[Free], p: &[f64]) -> Vec<f64> {
    (free.iter().zip(p))
        .map(|(f, &x)| (2.0 * (x - f.lo) / f.range() - 1.0).clamp(-1.0, 1.0).asin())
        .collect()
}

/// How far inside its range (on the unit scale) a start on a bound is moved:
/// on a bound the transformed gradient vanishes and L-BFGS would not move.
pub const START_INSET: f64 = 1e-3;

/// Settings of a run of the optimiser.
#[derive(Clone, Debug)]
pub struct Settings {
    /// the free parameters' starting values (default: the middle of the box)
    pub start: Option<Vec<f64>>,
    pub max_iters: u64,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            start: None,
            max_iters: 50,
        }
    }
}

/// One iteration of the optimiser, as it is reported.
#[derive(Clone, Debug, PartialEq)]
pub struct Iteration {
    pub iter: u64,
    pub eval: Evaluation,
    /// `|∂J/∂p̂|`: the gradient on the unit scale of the ranges
    pub grad_norm: f64,
    /// the same with the components that push out of the box at a bound
    /// dropped (0 at a maximum on the box)
    pub projected_norm: f64,
}

/// What a run of the optimiser did.
#[derive(Clone, Debug)]
pub struct Outcome {
    pub start: Evaluation,
    pub best: Evaluation,
    pub iterations: Vec<Iteration>,
    /// designs simulated (with their sensitivities)
    pub evaluations: usize,
    pub termination: String,
    pub seconds: f64,
}

/// Unit-scale distance from the bounds under which a component counts as on one.
const ON_BOUND: f64 = 1e-6;

fn iteration(design: &Design, iter: u64, eval: Evaluation) -> Iteration {
    let g = &eval.grad_unit;
    let grad_norm = g.iter().map(|v| v * v).sum::<f64>().sqrt();
    let projected_norm = (design.free.iter().zip(&eval.p).zip(g))
        .filter(|((f, &x), &g)| {
            let u = (x - f.lo) / f.range();
            !((u >= 1.0 - ON_BOUND && g > 0.0) || (u <= ON_BOUND && g < 0.0))
        })
        // fold from +0: an empty f64 sum is −0, printed "-0.000e0"
        .fold(0.0, |a, (_, g)| a + g * g)
        .sqrt();
    Iteration {
        iter,
        eval,
        grad_norm,
        projected_norm,
    }
}

type Cache = Arc<Mutex<Vec<(Vec<u64>, Result<Evaluation, String>)>>>;

/// The problem argmin minimises: `−J(p(z))/|J(p0)|` over unbounded z.
struct Transformed<'a> {
    design: &'a Design<'a>,
    scale: f64,
    cache: Cache,
}

fn bits(z: &[f64]) -> Vec<u64> {
    z.iter().map(|v| v.to_bits()).collect()
}

impl Transformed<'_> {
    fn eval(&self, z: &[f64]) -> Result<Evaluation, argmin::core::Error> {
        let key = bits(z);
        let found = self
            .cache
            .lock()
            .ok()
            .and_then(|c| c.iter().find(|(k, _)| *k == key).map(|(_, e)| e.clone()));
        let e = match found {
            Some(e) => e,
            None => {
                let e = self.design.evaluate(&from_z(&self.design.free, z));
                if let Ok(mut c) = self.cache.lock() {
                    c.push((key, e.clone()));
                }
                e
            }
        };
        e.map_err(argmin::core::Error::msg)
    }
}

impl CostFunction for Transformed<'_> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, z: &Vec<f64>) -> Result<f64, argmin::core::Error> {
        Ok(-self.eval(z)?.j / self.scale)
    }
}

impl Gradient for Transformed<'_> {
    type Param = Vec<f64>;
    type Gradient = Vec<f64>;
    fn gradient(&self, z: &Vec<f64>) -> Result<Vec<f64>, argmin::core::Error> {
        let e = self.eval(z)?;
        // dp̂/dz = cos z / 2
        Ok((e.grad_unit.iter().zip(z))
            .map(|(g, z)| -g * 0.5 * z.cos() / self.scale)
            .collect())
    }
}

type St = IterState<Vec<f64>, Vec<f64>, (), (), (), f64>;

/// Sends each iterate's z to the reporting thread.
struct Report(std::sync::mpsc::Sender<(u64, Vec<f64>)>);

impl Report {
    fn send(&self, state: &St) {
        if let Some(z) = state.get_param() {
            let _ = self.0.send((state.get_iter(), z.clone()));
        }
    }
}

impl Observe<St> for Report {
    fn observe_init(&mut self, _: &str, state: &St, _: &KV) -> Result<(), argmin::core::Error> {
        self.send(state);
        Ok(())
    }
    fn observe_iter(&mut self, state: &St, _: &KV) -> Result<(), argmin::core::Error> {
        // after iteration k the state holds iterate k + 1 (none when the
        // line search failed: the best so far stays argmin's result)
        if let Some(z) = state.get_param() {
            let _ = self.0.send((state.get_iter() + 1, z.clone()));
        }
        Ok(())
    }
}

/// Maximises `J` over the box by L-BFGS (More–Thuente line search, the
/// last 7 pairs) on `z`, `p = lo + (hi − lo)·(1 + sin z)/2`: the box is
/// kept without projections, a maximum on a bound is a stationary point
/// at a finite z (`cos z = 0`), and the transform is smooth. `progress`
/// sees each iterate as it comes.
pub fn optimize(
    design: &Design,
    settings: &Settings,
    progress: &mut dyn FnMut(&Iteration),
) -> Result<Outcome, String> {
    let clock = std::time::Instant::now();
    let p0 = design.start_point(settings.start.as_deref())?;
    let first = design.evaluate(&p0)?;
    let z0 = to_z(&design.free, &p0);
    let cache: Cache = Arc::new(Mutex::new(vec![(bits(&z0), Ok(first.clone()))]));
    let problem = Transformed {
        design,
        scale: first.j.abs(),
        cache: cache.clone(),
    };
    let solver = LBFGS::new(MoreThuenteLineSearch::new(), 7)
        .with_tolerance_grad(1e-7)
        .and_then(|s| s.with_tolerance_cost(1e-12))
        .map_err(|e| e.to_string())?;
    let (tx, rx) = std::sync::mpsc::channel();
    let max_iters = settings.max_iters;
    let mut iterations = Vec::new();
    // argmin's observers must be 'static: the solver runs on a thread of its
    // own and the iterates are reported here as they come
    let result = std::thread::scope(|scope| {
        let worker = scope.spawn(move || {
            Executor::new(problem, solver)
                .configure(|s| s.param(z0).max_iters(max_iters))
                .add_observer(Report(tx), ObserverMode::Always)
                .run()
                .map(|r| {
                    let s = r.state();
                    (
                        s.get_best_param().cloned(),
                        s.get_termination_reason()
                            .map_or("stopped".to_string(), |t| t.text().to_string()),
                    )
                })
                .map_err(|e| e.to_string())
        });
        for (iter, z) in rx {
            let found = cache.lock().ok().and_then(|c| {
                c.iter()
                    .find(|(k, _)| *k == bits(&z))
                    .and_then(|(_, e)| e.clone().ok())
            });
            if let Some(e) = found {
                let it = iteration(design, iter, e);
                progress(&it);
                iterations.push(it);
            }
        }
        worker
            .join()
            .unwrap_or_else(|_| Err("internal error: the optimiser panicked".into()))
    });
    let (best_z, termination) = result?;
    let evaluations = cache.lock().map(|c| c.len()).unwrap_or(0);
    // the best design argmin saw, else the best iterate
    let best = best_z
        .and_then(|z| {
            cache.lock().ok().and_then(|c| {
                c.iter()
                    .find(|(k, _)| *k == bits(&z))
                    .and_then(|(_, e)| e.clone().ok())
            })
        })
        .or_else(|| {
            iterations
                .iter()
                .map(|i| i.eval.clone())
                .max_by(|a, b| a.j.total_cmp(&b.j))
        })
        .unwrap_or_else(|| first.clone());
    Ok(Outcome {
        start: first,
        best,
        iterations,
        evaluations,
        termination,
        seconds: clock.elapsed().as_secs_f64(),
    })
}

/// The marker of an optimize output folder.
pub const MARKER: &str = ".quadtail-optimize";

/// Makes `dir` an optimize folder: a new or empty folder, or one written
/// by optimize before; anything else is refused.
pub fn claim(dir: &Path) -> Result<(), String> {
    crate::pareto::claim_folder(dir, MARKER, "optimize")
}

/// Writes `dir/result.toml` (the run) and `dir/optimum.toml` (the best
/// design's model file) into a folder [`claim`]ed first; returns the paths
/// written.
pub fn write(design: &Design, outcome: &Outcome, dir: &Path) -> Result<Vec<PathBuf>, String> {
    use std::fmt::Write as _;
    if !dir.join(MARKER).is_file() {
        return Err(format!(
            "{}: not claimed for optimize (no {MARKER})",
            dir.display()
        ));
    }
    let mut t = String::new();
    let q = |s: &str| toml::Value::String(s.to_string()).to_string();
    let list = |v: &[f64]| {
        let v: Vec<String> = v.iter().map(|x| format!("{x:?}")).collect();
        format!("[{}]", v.join(", "))
    };
    let _ = writeln!(t, "# written by `quadtail optimize`");
    let _ = writeln!(t, "space = {}", q(&design.space.path.display().to_string()));
    let _ = writeln!(t, "experiment = {}", q(&design.experiment));
    let _ = writeln!(t, "objective = {}", q(design.objective.name()));
    let _ = writeln!(t, "parameters = [{}]", {
        let v: Vec<String> = design.free.iter().map(|f| q(&f.path)).collect();
        v.join(", ")
    });
    let _ = writeln!(
        t,
        "lower = {}",
        list(&design.free.iter().map(|f| f.lo).collect::<Vec<_>>())
    );
    let _ = writeln!(
        t,
        "upper = {}",
        list(&design.free.iter().map(|f| f.hi).collect::<Vec<_>>())
    );
    let _ = writeln!(t, "start = {}", list(&outcome.start.p));
    let _ = writeln!(t, "j_start = {:?}", outcome.start.j);
    let _ = writeln!(t, "optimum = {}", list(&outcome.best.p));
    let _ = writeln!(t, "j = {:?}", outcome.best.j);
    let _ = writeln!(t, "gradient = {}", list(&outcome.best.grad));
    let _ = writeln!(
        t,
        "iterations = {}",
        outcome.iterations.len().saturating_sub(1)
    );
    let _ = writeln!(t, "evaluations = {}", outcome.evaluations);
    let _ = writeln!(t, "termination = {}", q(&outcome.termination));
    let _ = writeln!(t, "seconds = {:.3}", outcome.seconds);
    let _ = writeln!(t, "engine = {}", q(outcome.best.engine));
    for it in &outcome.iterations {
        let _ = writeln!(t, "\n[[iteration]]");
        let _ = writeln!(t, "iter = {}", it.iter);
        let _ = writeln!(t, "p = {}", list(&it.eval.p));
        let _ = writeln!(t, "j = {:?}", it.eval.j);
        let _ = writeln!(t, "grad_norm = {:?}", it.grad_norm);
        let _ = writeln!(t, "projected_grad_norm = {:?}", it.projected_norm);
    }
    let result = dir.join("result.toml");
    let optimum = dir.join("optimum.toml");
    quadtail_model::file::write_atomic(&result, t.as_bytes())
        .map_err(|e| format!("{}: cannot write: {e}", result.display()))?;
    let model = design.space.design_text(&design.values(&outcome.best.p));
    quadtail_model::file::write_atomic(&optimum, model.as_bytes())
        .map_err(|e| format!("{}: cannot write: {e}", optimum.display()))?;
    Ok(vec![result, optimum])
}
