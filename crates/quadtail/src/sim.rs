//! Forward dynamics (Eq. 79) and open-loop or closed-loop simulation with the
//! Dormand–Prince integrator or, for stiff runs, RODAS4 (`opts.integrator`).

use crate::engine::Engine;
use crate::ode::{OdeError, OdeOptions, OdeSystem, Solution, Stats};
use crate::stiff::{self, JacobianSystem};
use nalgebra::{DMatrix, DVector};
use quadtail_model::ModelError;

pub use crate::engine::solve_spd;

/// Actuator inputs as a function of time and state (legs first, then tail).
pub trait InputLaw {
    fn inputs(&mut self, t: f64, q: &[f64], qd: &[f64], u: &mut [f64]);
    /// `∂u/∂q`, `∂u/∂q̇` (inputs × n) and `∂u/∂t` at `(t, q, q̇)`, for the
    /// stiff integrator's closed-loop Jacobian. Default: central
    /// differences of [`InputLaw::inputs`] ([`input_differences`]); a law
    /// costs little next to the dynamics' derivatives, and one that
    /// switches (the USRT's cables) has no derivative at a switch anyway.
    fn input_jacobian(
        &mut self,
        t: f64,
        q: &[f64],
        qd: &[f64],
        du_dq: &mut DMatrix<f64>,
        du_dqd: &mut DMatrix<f64>,
        du_dt: &mut [f64],
    ) {
        input_differences(self, t, q, qd, du_dq, du_dqd, du_dt)
    }
}

/// The central-difference step for `x`: `ε^(1/3)·max(1, |x|)` balances
/// truncation (∝ h²) against round-off (∝ ε/h).
pub(crate) fn difference_step(x: f64) -> f64 {
    f64::EPSILON.cbrt() * x.abs().max(1.0)
}

/// [`InputLaw::input_jacobian`] by central differences of `law.inputs`:
/// `2·(2n + 1)` evaluations of the law.
pub fn input_differences<L: InputLaw + ?Sized>(
    law: &mut L,
    t: f64,
    q: &[f64],
    qd: &[f64],
    du_dq: &mut DMatrix<f64>,
    du_dqd: &mut DMatrix<f64>,
    du_dt: &mut [f64],
) {
    let p = du_dt.len();
    let (mut up, mut um) = (vec![0.0; p], vec![0.0; p]);
    let mut x = q.to_vec();
    for j in 0..q.len() {
        let h = difference_step(q[j]);
        x[j] = q[j] + h;
        law.inputs(t, &x, qd, &mut up);
        x[j] = q[j] - h;
        law.inputs(t, &x, qd, &mut um);
        x[j] = q[j];
        for i in 0..p {
            du_dq[(i, j)] = (up[i] - um[i]) / (2.0 * h);
        }
    }
    let mut v = qd.to_vec();
    for j in 0..qd.len() {
        let h = difference_step(qd[j]);
        v[j] = qd[j] + h;
        law.inputs(t, q, &v, &mut up);
        v[j] = qd[j] - h;
        law.inputs(t, q, &v, &mut um);
        v[j] = qd[j];
        for i in 0..p {
            du_dqd[(i, j)] = (up[i] - um[i]) / (2.0 * h);
        }
    }
    let h = difference_step(t);
    law.inputs(t + h, q, qd, &mut up);
    law.inputs(t - h, q, qd, &mut um);
    for i in 0..p {
        du_dt[i] = (up[i] - um[i]) / (2.0 * h);
    }
}

/// Inputs held constant for the whole run.
#[derive(Clone, Debug)]
pub struct Constant(pub Vec<f64>);

impl InputLaw for Constant {
    fn inputs(&mut self, _t: f64, _q: &[f64], _qd: &[f64], u: &mut [f64]) {
        u.copy_from_slice(&self.0);
    }
    fn input_jacobian(
        &mut self,
        _t: f64,
        _q: &[f64],
        _qd: &[f64],
        du_dq: &mut DMatrix<f64>,
        du_dqd: &mut DMatrix<f64>,
        du_dt: &mut [f64],
    ) {
        du_dq.fill(0.0);
        du_dqd.fill(0.0);
        du_dt.fill(0.0);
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

/// The closed-loop Jacobian of `ẏ = [q̇; q̈(q, q̇, u(t, q, q̇))]`: the
/// engine's `∂q̈/∂(q, q̇, u)` ([`Engine::forward_dynamics_derivatives`])
/// and the law's `∂u/∂(q, q̇, t)` ([`InputLaw::input_jacobian`]) by the
/// chain rule. With the torso held, the tail block follows from the same
/// derivatives (see [`held_torso_derivatives`]).
impl JacobianSystem for Dynamics<'_> {
    fn jacobian(
        &mut self,
        t: f64,
        y: &[f64],
        _f: &[f64],
        dfdy: &mut DMatrix<f64>,
        dfdt: &mut [f64],
    ) -> Result<(), ModelError> {
        let n = self.engine.model().n();
        let p = self.u.len();
        let (q, qd) = y.split_at(n);
        self.law.inputs(t, q, qd, &mut self.u);
        let (mut du_dq, mut du_dqd, mut du_dt) =
            (DMatrix::zeros(p, n), DMatrix::zeros(p, n), vec![0.0; p]);
        self.law
            .input_jacobian(t, q, qd, &mut du_dq, &mut du_dqd, &mut du_dt);
        let d = self.engine.forward_dynamics_derivatives(q, qd, &self.u)?;
        let rows = |m: &[Vec<f64>], cols: usize| DMatrix::from_fn(m.len(), cols, |i, j| m[i][j]);
        let (mut aq, mut aqd, mut au) = (
            rows(&d.dqdd_dq, n),
            rows(&d.dqdd_dqd, n),
            rows(&d.dqdd_du, p),
        );
        let lo = if self.fixed_torso {
            (aq, aqd, au) =
                held_torso_derivatives(self.engine, q, qd, &self.u, &d.qdd, &aq, &aqd, &au)?;
            6
        } else {
            0
        };
        // rows of q̈ (or q̈_t): ∂q̈/∂x + ∂q̈/∂u · ∂u/∂x, and ∂q̈/∂u · ∂u/∂t
        aq += &au * &du_dq;
        aqd += &au * &du_dqd;
        let at = &au * DVector::from_vec(du_dt);
        dfdy.fill(0.0);
        dfdt.fill(0.0);
        for i in 0..n {
            dfdy[(i, n + i)] = 1.0;
        }
        for i in 0..n - lo {
            for j in 0..n {
                dfdy[(n + lo + i, j)] = aq[(i, j)];
                dfdy[(n + lo + i, n + j)] = aqd[(i, j)];
            }
            dfdt[n + lo + i] = at[i];
        }
        Ok(())
    }
}

/// `(∂q̈/∂q, ∂q̈/∂q̇, ∂q̈/∂u)` as matrices.
type Blocks = (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>);

/// `∂q̈_t/∂(q, q̇, u)` with the torso held (q̇ of the torso 0), from the full
/// derivatives `D_x = ∂q̈/∂x` at the same state. The held tail solves
/// `ID(q, q̇, [0; q̈_t])_t = (A u)_t`; the full q̈* solves `ID(q, q̇, q̈*) = A u`,
/// so `(A u)_x = M D_x + ID_x(q̈*)` and, ID being `M q̈ + b`,
/// `M_tt ∂q̈_t/∂x = (M D_x)_t + (∂(M(q) w)/∂x)_t` with `w = q̈* − [0; q̈_t]`.
/// The last term is `ID_q(q, 0, w) − ID_q(q, 0, 0)` for x = q and 0 for
/// x = q̇, u. Rows: the n − 6 tail coordinates.
#[allow(clippy::too_many_arguments)]
fn held_torso_derivatives(
    engine: &dyn Engine,
    q: &[f64],
    qd: &[f64],
    u: &[f64],
    qdd_full: &[f64],
    dq: &DMatrix<f64>,
    dqd: &DMatrix<f64>,
    du: &DMatrix<f64>,
) -> Result<Blocks, ModelError> {
    let n = q.len();
    let k = n - 6;
    let mut g = vec![0.0; k];
    engine.tail_dynamics(q, qd, u, &mut g)?;
    let w: Vec<f64> = (0..n)
        .map(|i| qdd_full[i] - if i < 6 { 0.0 } else { g[i - 6] })
        .collect();
    let z = vec![0.0; n];
    let (id_w, _) = engine.inverse_dynamics_derivatives(q, &z, &w)?;
    let (id_0, _) = engine.inverse_dynamics_derivatives(q, &z, &z)?;
    let m = engine.mass_matrix(q);
    let chol = m
        .view((6, 6), (k, k))
        .into_owned()
        .cholesky()
        .ok_or_else(|| {
            ModelError::Singular(
                "the tail block of the mass matrix is not positive definite".into(),
            )
        })?;
    let m_t = m.rows(6, k);
    let rq = m_t * dq + DMatrix::from_fn(k, n, |i, j| id_w[6 + i][j] - id_0[6 + i][j]);
    Ok((
        chol.solve(&rq),
        chol.solve(&(m_t * dqd)),
        chol.solve(&(m_t * du)),
    ))
}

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
            OdeError::SingularMatrix { t, h } => write!(
                f,
                "at t = {t:.6} s: the stiff integrator's matrix I/(hγ) − J is singular (h = {h:e} s)"
            ),
            OdeError::NonFiniteJacobian { t, row, col, value } => write!(
                f,
                "at t = {t:.6} s: the Jacobian entry ({row}, {col}) is {value}"
            ),
            e => write!(f, "before it started: {e}"),
        }
    }
}

impl std::error::Error for SimFailure {}

/// A run's samples and, if it stopped early, why (the samples then being
/// those before).
pub fn samples_and_failure(
    run: Result<Trajectory, Box<SimFailure>>,
) -> (Trajectory, Option<String>) {
    match run {
        Ok(tr) => (tr, None),
        Err(f) => {
            let why = f.to_string();
            (f.partial, Some(why))
        }
    }
}

/// The inputs `law` gives at each sample of `tr` (evaluated again at the
/// sampled state: the laws hold no state), `n_inputs` each.
pub fn sampled_inputs(law: &mut dyn InputLaw, tr: &Trajectory, n_inputs: usize) -> Vec<Vec<f64>> {
    (tr.t.iter().zip(&tr.q).zip(&tr.qd))
        .map(|((&t, q), qd)| {
            let mut u = vec![0.0; n_inputs];
            law.inputs(t, q, qd, &mut u);
            u
        })
        .collect()
}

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
    match stiff::solve_with(&mut sys, 0.0, &y0, times, opts, &mut sol) {
        Ok(()) => Ok(Trajectory::from_solution(&sol, n)),
        Err(error) => Err(Box::new(SimFailure {
            error,
            partial: Trajectory::from_solution(&sol, n),
        })),
    }
}
