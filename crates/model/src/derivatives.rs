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

type Cholesky = nalgebra::linalg::Cholesky<f64, nalgebra::Dyn>;

/// `M⁻¹ B` as rows, `B` given by its rows.
fn solve_rows(chol: &Cholesky, rows: &[Vec<f64>]) -> Jacobian {
    let cols = rows.first().map_or(0, Vec::len);
    let x = chol.solve(&DMatrix::from_fn(rows.len(), cols, |i, j| rows[i][j]));
    (0..rows.len())
        .map(|i| x.row(i).iter().copied().collect())
        .collect()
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

    /// `∂τ/∂p` of the inverse dynamics w.r.t. the model file's parameters
    /// ([`crate::ModelFile::parameters_mut`], in its order): n × P.
    pub fn inverse_dynamics_parameter_derivatives(
        &self,
        mode: BaseMode,
        q: &[f64],
        qd: &[f64],
        qdd: &[f64],
    ) -> Jacobian {
        let (q, qd, qdd) = (constants(q), constants(qd), constants(qdd));
        self.parameter_jacobian(|m| m.inverse_dynamics(mode, &q, &qd, &qdd))
    }

    /// `∂q̈/∂p` of Eq. 79's forward dynamics w.r.t. the model file's
    /// parameters: `M⁻¹ ∂(A u − ID(q, q̇, q̈))/∂p` with q̈ held, n × P.
    pub fn forward_dynamics_parameter_derivatives(
        &self,
        mode: BaseMode,
        q: &[f64],
        qd: &[f64],
        u: &[f64],
    ) -> Result<Jacobian, ModelError> {
        let (chol, _, qdd) = self.solve_forward(mode, q, qd, u)?;
        let (q, qd, qdd) = (constants(q), constants(qd), constants(&qdd));
        let dr = self.parameter_jacobian(|m| m.residual(mode, &q, &qd, &qdd, u));
        Ok(solve_rows(&chol, &dr))
    }

    /// `A u − ID(q, q̇, q̈)`, zero along Eq. 79's dynamics.
    fn residual(
        &self,
        mode: BaseMode,
        q: &[Dual<D>],
        qd: &[Dual<D>],
        qdd: &[Dual<D>],
        u: &[f64],
    ) -> Vec<Dual<D>> {
        let c = self.n_inputs();
        let a = self.actuation(mode, q);
        let id = self.inverse_dynamics(mode, q, qd, qdd);
        (id.iter().enumerate())
            .map(|(i, id)| {
                let au = (0..c).fold(Dual::constant(0.0), |s, j| {
                    s + a[i * c + j] * Dual::constant(u[j])
                });
                au - *id
            })
            .collect()
    }

    /// `∂f/∂p` of `f` run on a copy of this model whose parameters are
    /// seeded `D` at a time ([`crate::dual::with_parameters`]).
    fn parameter_jacobian(&self, f: impl Fn(&Model) -> Vec<Dual<D>>) -> Jacobian {
        // a copy whose fields stay put while seeded
        let mut copy = self.clone();
        let fields: Vec<*const f64> = (copy.file.parameters_mut().into_iter())
            .map(|p| core::ptr::from_ref(&*p.value))
            .collect();
        let mut jac: Jacobian = Vec::new();
        for start in (0..fields.len()).step_by(D) {
            let chunk = &fields[start..fields.len().min(start + D)];
            let out = crate::dual::with_parameters(chunk, || f(&copy));
            if jac.is_empty() {
                jac = vec![vec![0.0; fields.len()]; out.len()];
            }
            for (row, y) in jac.iter_mut().zip(&out) {
                row[start..start + chunk.len()].copy_from_slice(&y.d[..chunk.len()]);
            }
        }
        jac
    }

    /// M's Cholesky factor, A by rows and `q̈ = M⁻¹(A u − ID(q, q̇, 0))`.
    fn solve_forward(
        &self,
        mode: BaseMode,
        q: &[f64],
        qd: &[f64],
        u: &[f64],
    ) -> Result<(Cholesky, Jacobian, Vec<f64>), ModelError> {
        let (n, c) = (self.n(), self.n_inputs());
        let m = DMatrix::from_row_slice(n, n, &self.mass_matrix(mode, q));
        let a = self.actuation(mode, q);
        let bias = self.inverse_dynamics(mode, q, qd, &vec![0.0; n]);
        let chol = m.cholesky().ok_or_else(|| {
            ModelError::Singular("the mass matrix is not positive definite".into())
        })?;
        let rhs = DVector::from_fn(n, |i, _| {
            (0..c).map(|j| a[i * c + j] * u[j]).sum::<f64>() - bias[i]
        });
        let qdd = chol.solve(&rhs).as_slice().to_vec();
        let rows = a.chunks(c).map(<[f64]>::to_vec).collect();
        Ok((chol, rows, qdd))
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
        let (chol, a, qdd) = self.solve_forward(mode, q, qd, u)?;
        let qdd_held = constants(&qdd);
        let (_, drq) = jacobian::<D>(q, |q| self.residual(mode, q, &constants(qd), &qdd_held, u));
        let (_, drqd) = jacobian::<D>(qd, |qd| {
            self.residual(mode, &constants(q), qd, &qdd_held, u)
        });
        Ok(ForwardDerivatives {
            dqdd_dq: solve_rows(&chol, &drq),
            dqdd_dqd: solve_rows(&chol, &drqd),
            dqdd_du: solve_rows(&chol, &a),
            qdd,
        })
    }
}

impl ForwardDerivatives {
    /// The continuous-time linearization `δẋ = A δx + B δu` of
    /// `ẋ = [q̇; q̈(q, q̇, u)]`, `x = [q; q̇]`, about the state and input these
    /// derivatives were taken at: `A = [0 I; ∂q̈/∂q ∂q̈/∂q̇]`, `B = [0; ∂q̈/∂u]`.
    pub fn state_space(&self) -> (Jacobian, Jacobian) {
        let n = self.qdd.len();
        let c = self.dqdd_du.first().map_or(0, Vec::len);
        let a = (0..2 * n)
            .map(|i| match i.checked_sub(n) {
                None => (0..2 * n)
                    .map(|j| f64::from(u8::from(j == n + i)))
                    .collect(),
                Some(r) => self.dqdd_dq[r]
                    .iter()
                    .chain(&self.dqdd_dqd[r])
                    .copied()
                    .collect(),
            })
            .collect();
        let b = (0..2 * n)
            .map(|i| match i.checked_sub(n) {
                None => vec![0.0; c],
                Some(r) => self.dqdd_du[r].clone(),
            })
            .collect();
        (a, b)
    }
}

#[cfg(test)]
mod tests {
    use crate::{BaseMode, Model, TailKind};

    #[test]
    fn the_state_space_form_stacks_the_derivatives() {
        let model = Model::builtin(TailKind::Pendulum);
        let q = model.initial_q(&[0.1, -0.2]);
        let qd: Vec<f64> = (0..8).map(|k| 0.1 * k as f64).collect();
        let u = vec![0.5; 14];
        let d = model
            .forward_dynamics_derivatives(BaseMode::Exact, &q, &qd, &u)
            .unwrap();
        let (a, b) = d.state_space();
        assert_eq!((a.len(), a[0].len(), b.len(), b[0].len()), (16, 16, 16, 14));
        for i in 0..8 {
            for j in 0..8 {
                assert_eq!(a[i][j], 0.0);
                assert_eq!(a[i][8 + j], f64::from(u8::from(i == j)));
                assert_eq!(a[8 + i][j], d.dqdd_dq[i][j]);
                assert_eq!(a[8 + i][8 + j], d.dqdd_dqd[i][j]);
            }
            assert!(b[i].iter().all(|x| *x == 0.0) && b[8 + i] == d.dqdd_du[i]);
        }
    }
}
