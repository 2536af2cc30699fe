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
