//! Forward dynamics (Eq. 79) and open-loop or closed-loop simulation with the
//! Dormand–Prince integrator.

use crate::engine::Engine;
use crate::ode::{self, OdeError, OdeOptions, OdeSystem, Solution, Stats};
use nalgebra::{DMatrix, DVector};
use quadtail_model::ModelError;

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
pub fn forward_dynamics(
    engine: &dyn Engine,
    q: &[f64],
    qd: &[f64],
    u: &[f64],
) -> Result<DVector<f64>, ModelError> {
    engine.check_state(q, qd)?;
    let m = engine.mass_matrix(q);
    let tau = engine.actuation(q) * DVector::from_column_slice(u) - engine.bias(q, qd);
    solve_spd(m, &tau).map_err(|e| diagnose_legs(engine, q).unwrap_or(e))
}

/// `q̈_t` with the torso held: the tail block of Eq. 79 (q̇ of the torso is 0).
pub fn tail_dynamics(
    engine: &dyn Engine,
    q: &[f64],
    qd: &[f64],
    u: &[f64],
) -> Result<DVector<f64>, ModelError> {
    engine.check_state(q, qd)?;
    let n = q.len();
    let m = engine
        .mass_matrix(q)
        .view((6, 6), (n - 6, n - 6))
        .into_owned();
    let tau = engine.actuation(q) * DVector::from_column_slice(u) - engine.bias(q, qd);
    solve_spd(m, &tau.rows(6, n - 6).into_owned())
}

/// Names the leg whose knee is (nearly) straight or folded: there the joint
/// rates of Eq. 11–14 blow up and M with them.
fn diagnose_legs(engine: &dyn Engine, q: &[f64]) -> Option<ModelError> {
    let th = engine.leg_angles(q);
    (0..4)
        .find(|&i| th[3 * i + 2].sin().abs() < 0.1)
        .map(|i| ModelError::Unreachable {
            leg: i + 1,
            reason: format!(
                "knee at θ_k = {:.1}°, the leg is {} and the mechanism singular there",
                th[3 * i + 2].to_degrees(),
                if th[3 * i + 2] < -std::f64::consts::FRAC_PI_2 {
                    "folded"
                } else {
                    "straight"
                }
            ),
        })
}

/// `M x = b` for a symmetric positive definite M.
pub fn solve_spd(m: DMatrix<f64>, b: &DVector<f64>) -> Result<DVector<f64>, ModelError> {
    let singular = || {
        ModelError::Singular(
            "the mass matrix is singular to round-off (e.g. the pendulum's universal joint at θ_tb = ±90°)".into(),
        )
    };
    let scale = m.diagonal().amax();
    let chol = m.cholesky().ok_or_else(singular)?;
    // a pivot this small means M is singular to round-off: q̈ would be noise
    if chol
        .l_dirty()
        .diagonal()
        .iter()
        .any(|d| d * d < 1e-12 * scale)
    {
        return Err(singular());
    }
    let x = chol.solve(b);
    match x.iter().position(|v| !v.is_finite()) {
        None => Ok(x),
        Some(i) => Err(ModelError::NotFinite {
            what: "acceleration q̈",
            index: i,
        }),
    }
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
            let qdd = tail_dynamics(self.engine, q, qd, &self.u)?;
            dy[n + 6..].copy_from_slice(qdd.as_slice());
        } else {
            let qdd = forward_dynamics(self.engine, q, qd, &self.u)?;
            dy[n..].copy_from_slice(qdd.as_slice());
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
            e => write!(f, "{e}"),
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
