//! A whole-body balance controller (docs/controllers.md): the legs keep the
//! torso at its start pose while the tail moves under its own law, by
//! computed torque on the torso's six coordinates through the generated
//! hybrid dynamics (`hybrid_dynamics`: the torso's q̈ and the tail's inputs
//! given, the minimum-norm leg torques and the tail's q̈).

use quadtail_generated as g;
use quadtail_generated::SolveError;
use quadtail_model::{Model, TailKind};

use quadtail::Engine;

use crate::experiments::{run_controlled, start, LegController, RunResult, RunSpec};

/// `(q, q̇, q̈_torso, u_tail) → the 12 leg torques`, one model's generated
/// `hybrid_dynamics` on slices.
type Hybrid = fn(&[f64], &[f64], &[f64; 6], &[f64]) -> Result<[f64; 12], SolveError>;

macro_rules! hybrid {
    ($m:ident) => {
        |q: &[f64], qd: &[f64], torso: &[f64; 6], ut: &[f64]| {
            let x = g::$m::hybrid_dynamics(g::array(q), g::array(qd), torso, g::array(ut))?;
            Ok(*g::array(&x[..12]))
        }
    };
}

/// Computed torque on the torso: `q̈_b = Kp (q_ref − q_b) − Kd q̇_b` (each
/// of the six torso coordinates a critically damped second-order system),
/// then the leg torques that give it with the tail's inputs as its law set
/// them.
pub struct Balance {
    /// The torso pose to hold, `[p; φ]`.
    pub reference: [f64; 6],
    pub kp: f64,
    pub kd: f64,
    hybrid: Hybrid,
    /// Calls whose solve was refused (the static leg torques kept then).
    pub refused: usize,
}

impl Balance {
    /// For the shipped model `model` (exact base mode: the generated
    /// controller functions' own), natural frequency `omega` (rad/s),
    /// critically damped.
    pub fn new(model: &Model, reference: [f64; 6], omega: f64) -> Result<Balance, String> {
        let kind = model.tail().kind();
        let shipped = Model::builtin(kind);
        if model.file.parameter_values() != shipped.file.parameter_values() {
            return Err(format!(
                "the balance controller runs the generated code of the shipped `{}`; model `{}` has other parameters",
                shipped.name(),
                model.name()
            ));
        }
        let hybrid: Hybrid = match kind {
            TailKind::Pendulum => hybrid!(pendulum),
            TailKind::R3 => hybrid!(r3),
            TailKind::Usrt => hybrid!(usrt),
        };
        Ok(Balance {
            reference,
            kp: omega * omega,
            kd: 2.0 * omega,
            hybrid,
            refused: 0,
        })
    }

    /// The leg torques at `(q, q̇)` with the tail's inputs `u_tail`.
    pub fn leg_torques(
        &self,
        q: &[f64],
        qd: &[f64],
        u_tail: &[f64],
    ) -> Result<[f64; 12], SolveError> {
        let torso: [f64; 6] =
            core::array::from_fn(|k| self.kp * (self.reference[k] - q[k]) - self.kd * qd[k]);
        (self.hybrid)(q, qd, &torso, u_tail)
    }
}

impl LegController for Balance {
    fn legs(&mut self, _t: f64, q: &[f64], qd: &[f64], u: &mut [f64]) {
        match self.leg_torques(q, qd, &u[12..]) {
            Ok(legs) => u[..12].copy_from_slice(&legs),
            Err(_) => self.refused += 1,
        }
    }
}

/// The torso's tilt from level at `q` (degrees): the angle between its
/// z axis and the world's, `acos(cos φx cos φy)` for the ZYX angles.
pub fn tilt_deg(q: &[f64]) -> f64 {
    (q[3].cos() * q[4].cos())
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees()
}

/// Run `spec` twice on `engine`, the study's way (the legs' static torques
/// held) and balanced (natural frequency `omega`, the torso held at its
/// start pose): `(open loop, balanced, refused solves)`.
pub fn open_and_balanced(
    spec: &RunSpec,
    engine: &dyn Engine,
    omega: f64,
) -> Result<(RunResult, RunResult, usize), String> {
    let q0 = start(spec, engine)?.q0;
    let mut balance = Balance::new(engine.model(), core::array::from_fn(|k| q0[k]), omega)?;
    let opts = spec.ode_options();
    let open = run_controlled(spec, engine, &opts, None)?;
    let closed = run_controlled(spec, engine, &opts, Some(&mut balance))?;
    Ok((open, closed, balance.refused))
}
