//! Forward dynamics (Eq. 79) and open-loop or closed-loop simulation with the
//! Dormand–Prince integrator.

use crate::engine::Engine;
use crate::ode::{self, OdeError, OdeOptions, OdeSystem, Solution, Stats};
use nalgebra::DVector;
use quadtail_model::ModelError;

pub use crate::engine::solve_spd;

/// Actuator inputs as a function of time and state (legs first, then tail).
pub trait InputLaw {
    fn inputs(&mut self, t: f64, q: &[f64], qd: &[f64], u: &mut [f64]);
}

/// Inputs held constant for the whole run.
#[derive(Clone, Debug)]
pub struct Constant(pub Vec<f64>);

impl InputLaw for Constant {
    fn inputs(&mut self, _t: f64, _q: &[f64], _qd: &[f64], u: &mut [f64]) {
        u.copy_from_slice(&self.0);
    }
}

/// `q̈` from Eq. 79, `M q̈ = A u − ID(q, q̇, 0)`, with M by Cholesky. A state
/// out of the legs' workspace or a singular M is an error, never a NaN.
/// Through [`Engine::forward_dynamics`].
pub fn forward_dynamics(
    engine: &dyn Engine,
    q: &[f64],
    qd: &[f64],
    u: &[f64],
) -> Result<DVector<f64>, ModelError> {
    let mut qdd = DVector::zeros(engine.model().n());
    engine.forward_dynamics(q, qd, u, qdd.as_mut_slice())?;
    Ok(qdd)
}

/// `q̈_t` with the torso held: the tail block of Eq. 79 (q̇ of the torso is 0).
/// Through [`Engine::tail_dynamics`].
pub fn tail_dynamics(
    engine: &dyn Engine,
    q: &[f64],
    qd: &[f64],
    u: &[f64],
) -> Result<DVector<f64>, ModelError> {
    let mut qdd = DVector::zeros(engine.model().n() - 6);
    engine.tail_dynamics(q, qd, u, qdd.as_mut_slice())?;
    Ok(qdd)
}

/// The closed system `y = [q; q̇]`, `ẏ = [q̇; q̈]`.
struct Dynamics<'a> {
    engine: &'a dyn Engine,
    law: &'a mut dyn InputLaw,
    u: Vec<f64>,
    /// Hold the torso (q[..6]) where it is: only the tail moves.
    fixed_torso: bool,
}

impl OdeSystem for Dynamics<'_> {
    type Error = ModelError;
    fn dim(&self) -> usize {
        2 * self.engine.model().n()
    }
    fn rhs(&mut self, t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), ModelError> {
        let n = self.engine.model().n();
        let (q, qd) = y.split_at(n);
        self.law.inputs(t, q, qd, &mut self.u);
        dy[..n].copy_from_slice(qd);
        if self.fixed_torso {
            dy[n..n + 6].fill(0.0);
            self.engine
                .tail_dynamics(q, qd, &self.u, &mut dy[n + 6..])?;
        } else {
            self.engine.forward_dynamics(q, qd, &self.u, &mut dy[n..])?;
        }
        Ok(())
    }
}

/// A simulated run: the states at the sample times.
#[derive(Clone, Debug)]
pub struct Trajectory {
    pub t: Vec<f64>,
    pub q: Vec<Vec<f64>>,
    pub qd: Vec<Vec<f64>>,
    pub stats: Stats,
}

impl Trajectory {
    fn from_solution(sol: &Solution, n: usize) -> Self {
        let (q, qd) = sol
            .states()
            .map(|y| (y[..n].to_vec(), y[n..].to_vec()))
            .unzip();
        Trajectory {
            t: sol.t.clone(),
            q,
            qd,
            stats: sol.stats,
        }
    }
}

/// A run that stopped early: why, and the trajectory up to there.
#[derive(Debug)]
pub struct SimFailure {
    pub error: OdeError<ModelError>,
    pub partial: Trajectory,
}

impl std::fmt::Display for SimFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.error {
            OdeError::Rhs { t, source } => write!(f, "at t = {t:.6} s: {source}"),
            OdeError::StepSizeUnderflow { t, h } => write!(
                f,
                "at t = {t:.6} s: the step size fell to h = {h:e} s, too short to go on (the motion is singular or too fast to follow there)"
            ),
            OdeError::TooManySteps { t, max_steps } => write!(
                f,
                "at t = {t:.6} s: {max_steps} steps taken, the most a run may take (the motion is too fast for the tolerances)"
            ),
            OdeError::NonFiniteDerivative { t, index, value } => write!(
                f,
                "at t = {t:.6} s: the acceleration of coordinate {index} is {value}"
            ),
            e => write!(f, "before it started: {e}"),
        }
    }
}

impl std::error::Error for SimFailure {}

/// Sample times `0, dt, 2dt, …, duration` (the last one exactly `duration`).
pub fn sample_times(duration: f64, dt: f64) -> Vec<f64> {
    let k = (duration / dt - 1e-9).ceil().max(0.0) as usize;
    let mut t: Vec<f64> = (0..k).map(|i| i as f64 * dt).collect();
    t.push(duration);
    t
}

/// Integrates from `(q0, q̇0)` at t = 0 with the inputs of `law`, output at `times`.
pub fn simulate(
    engine: &dyn Engine,
    q0: &[f64],
    qd0: &[f64],
    law: &mut dyn InputLaw,
    times: &[f64],
    opts: &OdeOptions,
) -> Result<Trajectory, Box<SimFailure>> {
    run(engine, q0, qd0, law, times, opts, false)
}

/// As [`simulate`] with the torso held at `q0[..6]` (`q̇0[..6]` must be 0).
pub fn simulate_fixed_torso(
    engine: &dyn Engine,
    q0: &[f64],
    qd0: &[f64],
    law: &mut dyn InputLaw,
    times: &[f64],
    opts: &OdeOptions,
) -> Result<Trajectory, Box<SimFailure>> {
    run(engine, q0, qd0, law, times, opts, true)
}

fn run(
    engine: &dyn Engine,
    q0: &[f64],
    qd0: &[f64],
    law: &mut dyn InputLaw,
    times: &[f64],
    opts: &OdeOptions,
    fixed_torso: bool,
) -> Result<Trajectory, Box<SimFailure>> {
    let n = engine.model().n();
    let mut sys = Dynamics {
        engine,
        law,
        u: vec![0.0; engine.model().n_inputs()],
        fixed_torso,
    };
    let y0: Vec<f64> = q0.iter().chain(qd0).copied().collect();
    let mut sol = Solution {
        t: vec![],
        y: vec![],
        dim: 2 * n,
        stats: Stats::default(),
    };
    match ode::solve_into(&mut sys, 0.0, &y0, times, opts, &mut sol) {
        Ok(()) => Ok(Trajectory::from_solution(&sol, n)),
        Err(error) => Err(Box::new(SimFailure {
            error,
            partial: Trajectory::from_solution(&sol, n),
        })),
    }
}
