//! Engines: who evaluates the model's dynamics. The reference runs the generic
//! model code on `f64`; the generated engine (next to come) runs the traced,
//! flat code. Everything above (statics, simulation) sees only this trait.

use nalgebra::{DMatrix, DVector};
use quadtail_model::{BaseMode, Model, ModelError};

/// The dynamics in q-coordinates for one model and base mode.
pub trait Engine {
    fn model(&self) -> &Model;
    fn mode(&self) -> BaseMode;
    /// Right-hand side of Eq. 3, `ID(q, q̇, q̈)`.
    fn inverse_dynamics(&self, q: &[f64], qd: &[f64], qdd: &[f64]) -> DVector<f64>;
    /// `M(q)` (Eq. 80–83).
    fn mass_matrix(&self, q: &[f64]) -> DMatrix<f64>;
    /// `ID(q, q̇, 0)`
    fn bias(&self, q: &[f64], qd: &[f64]) -> DVector<f64> {
        let z = vec![0.0; q.len()];
        self.inverse_dynamics(q, qd, &z)
    }
    /// `[J_qaᵀ J_taᵀ]`, n × n_inputs.
    fn actuation(&self, q: &[f64]) -> DMatrix<f64>;
    /// The 12 leg joint angles.
    fn leg_angles(&self, q: &[f64]) -> Vec<f64>;
    /// Validates a state before evaluation (reach, finiteness, sizes).
    fn check_state(&self, q: &[f64], qd: &[f64]) -> Result<(), ModelError> {
        self.model().check_state(self.mode(), q, qd)
    }
    /// `q̈` from Eq. 79, `M q̈ = A u − ID(q, q̇, 0)`, into `qdd` (n). The state
    /// is checked first; a singular M is an error (the leg that makes it so
    /// named when there is one), never a NaN. Default:
    /// [`default_forward_dynamics`].
    fn forward_dynamics(
        &self,
        q: &[f64],
        qd: &[f64],
        u: &[f64],
        qdd: &mut [f64],
    ) -> Result<(), ModelError> {
        default_forward_dynamics(self, q, qd, u, qdd)
    }
    /// `q̈_t` with the torso held, into `qdd_tail` (n − 6): the tail block of
    /// Eq. 79. Default: [`default_tail_dynamics`].
    fn tail_dynamics(
        &self,
        q: &[f64],
        qd: &[f64],
        u: &[f64],
        qdd_tail: &mut [f64],
    ) -> Result<(), ModelError> {
        default_tail_dynamics(self, q, qd, u, qdd_tail)
    }
}

/// [`Engine::forward_dynamics`] from the engine's q-space parts: M, A and the
/// bias as matrices, Cholesky by [`solve_spd`].
pub fn default_forward_dynamics<E: Engine + ?Sized>(
    engine: &E,
    q: &[f64],
    qd: &[f64],
    u: &[f64],
    qdd: &mut [f64],
) -> Result<(), ModelError> {
    engine.check_state(q, qd)?;
    let m = engine.mass_matrix(q);
    let tau = engine.actuation(q) * DVector::from_column_slice(u) - engine.bias(q, qd);
    let x = solve_spd(m, &tau).map_err(|e| diagnose_legs(&engine.leg_angles(q)).unwrap_or(e))?;
    qdd.copy_from_slice(x.as_slice());
    Ok(())
}

/// [`Engine::tail_dynamics`] from the engine's q-space parts, as
/// [`default_forward_dynamics`] (q̇ of the torso is 0).
pub fn default_tail_dynamics<E: Engine + ?Sized>(
    engine: &E,
    q: &[f64],
    qd: &[f64],
    u: &[f64],
    qdd_tail: &mut [f64],
) -> Result<(), ModelError> {
    engine.check_state(q, qd)?;
    let n = q.len();
    let m = engine
        .mass_matrix(q)
        .view((6, 6), (n - 6, n - 6))
        .into_owned();
    let tau = engine.actuation(q) * DVector::from_column_slice(u) - engine.bias(q, qd);
    let x = solve_spd(m, &tau.rows(6, n - 6).into_owned())?;
    qdd_tail.copy_from_slice(x.as_slice());
    Ok(())
}

/// Names the leg whose knee is (nearly) straight or folded, from the 12 leg
/// angles: there the joint rates of Eq. 11–14 blow up and M with them.
pub(crate) fn diagnose_legs(th: &[f64]) -> Option<ModelError> {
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

fn singular() -> ModelError {
    ModelError::Singular(
        "the mass matrix is singular to round-off (e.g. the pendulum's universal joint at θ_tb = ±90°)".into(),
    )
}

/// A pivot this small means M is singular to round-off: q̈ would be noise.
fn tiny_pivot(d: f64, scale: f64) -> bool {
    d * d < 1e-12 * scale
}

fn check_finite(x: &[f64]) -> Result<(), ModelError> {
    match x.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(index) => Err(ModelError::NotFinite {
            what: "acceleration q̈",
            index,
        }),
    }
}

/// `M x = b` for a symmetric positive definite M.
pub fn solve_spd(m: DMatrix<f64>, b: &DVector<f64>) -> Result<DVector<f64>, ModelError> {
    let scale = m.diagonal().amax();
    let chol = m.cholesky().ok_or_else(singular)?;
    if chol
        .l_dirty()
        .diagonal()
        .iter()
        .any(|&d| tiny_pivot(d, scale))
    {
        return Err(singular());
    }
    let x = chol.solve(b);
    check_finite(x.as_slice())?;
    Ok(x)
}

/// The generic recursive reference: the model code on `f64`.
#[derive(Clone, Debug)]
pub struct Reference {
    pub model: Model,
    pub mode: BaseMode,
}

impl Reference {
    pub fn new(model: Model, mode: BaseMode) -> Self {
        Reference { model, mode }
    }
}

impl Engine for Reference {
    fn model(&self) -> &Model {
        &self.model
    }
    fn mode(&self) -> BaseMode {
        self.mode
    }
    fn inverse_dynamics(&self, q: &[f64], qd: &[f64], qdd: &[f64]) -> DVector<f64> {
        DVector::from_vec(self.model.inverse_dynamics(self.mode, q, qd, qdd))
    }
    fn mass_matrix(&self, q: &[f64]) -> DMatrix<f64> {
        let n = self.model.n();
        DMatrix::from_row_slice(n, n, &self.model.mass_matrix(self.mode, q))
    }
    fn actuation(&self, q: &[f64]) -> DMatrix<f64> {
        DMatrix::from_row_slice(
            self.model.n(),
            self.model.n_inputs(),
            &self.model.actuation(self.mode, q),
        )
    }
    fn leg_angles(&self, q: &[f64]) -> Vec<f64> {
        self.model.leg_angles(q)
    }
}
