//! The reference's exact derivatives of the dynamics, by forward-mode duals
//! ([`crate::dual`]) through the model's own generic code.

use nalgebra::{DMatrix, DVector};

use crate::dual::{jacobian, Dual};
use crate::{BaseMode, Model, ModelError};

/// Directions per dual pass: 8 keeps a pass near nine `f64` evaluations.
const D: usize = 8;

/// Jacobians as rows: `m[i][j] = ∂out_i/∂in_j`.
pub type Jacobian = Vec<Vec<f64>>;

/// The derivatives of Eq. 79's forward dynamics at one state.
#[derive(Clone, Debug, PartialEq)]
pub struct ForwardDerivatives {
    /// `q̈` itself.
    pub qdd: Vec<f64>,
    pub dqdd_dq: Jacobian,
    pub dqdd_dqd: Jacobian,
    /// `M⁻¹ A`
    pub dqdd_du: Jacobian,
}

fn constants(x: &[f64]) -> Vec<Dual<D>> {
    x.iter().map(|&v| Dual::constant(v)).collect()
}

impl Model {
    /// `(∂τ/∂q, ∂τ/∂q̇)` of the inverse dynamics `τ = ID(q, q̇, q̈)` (Eq. 3).
    pub fn inverse_dynamics_derivatives(
        &self,
        mode: BaseMode,
        q: &[f64],
        qd: &[f64],
        qdd: &[f64],
    ) -> (Jacobian, Jacobian) {
        let (_, dq) = jacobian::<D>(q, |q| {
            self.inverse_dynamics(mode, q, &constants(qd), &constants(qdd))
        });
        let (_, dqd) = jacobian::<D>(qd, |qd| {
            self.inverse_dynamics(mode, &constants(q), qd, &constants(qdd))
        });
        (dq, dqd)
    }

    /// `q̈` of Eq. 79, `M q̈ = A u − ID(q, q̇, 0)`, and its derivatives. With
    /// `q̈` held, `r(q, q̇) = A(q) u − ID(q, q̇, q̈)` is 0 along the dynamics,
    /// so `∂q̈/∂x = M⁻¹ ∂r/∂x` and `∂q̈/∂u = M⁻¹ A`. An M that is not
    /// positive definite is an error, never a NaN.
    pub fn forward_dynamics_derivatives(
        &self,
        mode: BaseMode,
        q: &[f64],
        qd: &[f64],
        u: &[f64],
    ) -> Result<ForwardDerivatives, ModelError> {
        let (n, c) = (self.n(), self.n_inputs());
        let m = DMatrix::from_row_slice(n, n, &self.mass_matrix(mode, q));
        let a = DMatrix::from_row_slice(n, c, &self.actuation(mode, q));
        let bias = DVector::from_vec(self.inverse_dynamics(mode, q, qd, &vec![0.0; n]));
        let chol = m.cholesky().ok_or_else(|| {
            ModelError::Singular("the mass matrix is not positive definite".into())
        })?;
        let qdd = chol.solve(&(&a * DVector::from_column_slice(u) - bias));
        let r = |q: &[Dual<D>], qd: &[Dual<D>]| -> Vec<Dual<D>> {
            let a = self.actuation(mode, q);
            let id = self.inverse_dynamics(mode, q, qd, &constants(qdd.as_slice()));
            (0..n)
                .map(|i| {
                    let au = (0..c).fold(Dual::constant(0.0), |s, j| {
                        s + a[i * c + j] * Dual::constant(u[j])
                    });
                    au - id[i]
                })
                .collect()
        };
        let (_, drq) = jacobian::<D>(q, |q| r(q, &constants(qd)));
        let (_, drqd) = jacobian::<D>(qd, |qd| r(&constants(q), qd));
        let solve = |rows: &[Vec<f64>], cols: usize| -> Jacobian {
            let b = DMatrix::from_fn(n, cols, |i, j| rows[i][j]);
            let x = chol.solve(&b);
            (0..n).map(|i| x.row(i).iter().copied().collect()).collect()
        };
        let a_rows: Vec<Vec<f64>> = (0..n).map(|i| a.row(i).iter().copied().collect()).collect();
        Ok(ForwardDerivatives {
            qdd: qdd.as_slice().to_vec(),
            dqdd_dq: solve(&drq, n),
            dqdd_dqd: solve(&drqd, n),
            dqdd_du: solve(&a_rows, c),
        })
    }
}
