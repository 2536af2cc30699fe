//! Engines: who evaluates the model's dynamics. The reference runs the generic
//! model code on `f64`; the generated engine runs the traced, flat code. Everything above (statics, simulation) sees only this trait.

use nalgebra::{DMatrix, DVector};
use quadtail_model::derivatives::{ForwardDerivatives, Jacobian};
use quadtail_model::{BaseMode, Model, ModelError};

/// The dynamics in q-coordinates for one model and base mode.
pub trait Engine {
    fn model(&self) -> &Model;
    fn mode(&self) -> BaseMode;
    /// Which engine this is, as runs report it: `reference`, `generated`
    /// (folded code) or `generated-parametric`.
    fn name(&self) -> &'static str {
        "reference"
    }
    /// Right-hand side of Eq. 3, `ID(q, q̇, q̈)`.
    fn inverse_dynamics(&self, q: &[f64], qd: &[f64], qdd: &[f64]) -> DVector<f64>;
    /// [`Engine::inverse_dynamics`] into `out` (n), for a caller that owns
    /// the buffer (a batch); the generated engine allocates nothing.
    fn inverse_dynamics_into(&self, q: &[f64], qd: &[f64], qdd: &[f64], out: &mut [f64]) {
        out.copy_from_slice(self.inverse_dynamics(q, qd, qdd).as_slice());
    }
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
    /// `(∂τ/∂q, ∂τ/∂q̇)` of [`Engine::inverse_dynamics`], rows by output.
    /// Default: the model's duals (exact to round-off).
    fn inverse_dynamics_derivatives(
        &self,
        q: &[f64],
        qd: &[f64],
        qdd: &[f64],
    ) -> Result<(Jacobian, Jacobian), ModelError> {
        self.check_state(q, qd)?;
        Ok(self
            .model()
            .inverse_dynamics_derivatives(self.mode(), q, qd, qdd))
    }
    /// `q̈` of Eq. 79 and `∂q̈/∂q`, `∂q̈/∂q̇`, `∂q̈/∂u`. Default: the model's
    /// duals.
    fn forward_dynamics_derivatives(
        &self,
        q: &[f64],
        qd: &[f64],
        u: &[f64],
    ) -> Result<ForwardDerivatives, ModelError> {
        self.check_state(q, qd)?;
        check_inputs(self.model(), u)?;
        self.model()
            .forward_dynamics_derivatives(self.mode(), q, qd, u)
    }
    /// [`Engine::forward_dynamics_derivatives`] into caller's buffers: `q̈`
    /// into `qdd` (n) and `jac`, row-major n × (2n + c), row i being
    /// `[∂q̈_i/∂q | ∂q̈_i/∂q̇ | ∂q̈_i/∂u]`. Buffers of another length are an
    /// error. Default: from [`Engine::forward_dynamics_derivatives`]; the
    /// generated engine allocates nothing.
    fn forward_dynamics_derivatives_into(
        &self,
        q: &[f64],
        qd: &[f64],
        u: &[f64],
        qdd: &mut [f64],
        jac: &mut [f64],
    ) -> Result<(), ModelError> {
        check_derivative_buffers(self.model(), qdd, jac)?;
        let d = self.forward_dynamics_derivatives(q, qd, u)?;
        copy_forward_derivatives(&d, qdd, jac);
        Ok(())
    }
    /// `∂q̈/∂p` w.r.t. the model file's parameters
    /// ([`quadtail_model::ModelFile::parameters_mut`] order), n × P.
    /// Default: the model's duals.
    fn forward_dynamics_parameter_derivatives(
        &self,
        q: &[f64],
        qd: &[f64],
        u: &[f64],
    ) -> Result<Jacobian, ModelError> {
        self.check_state(q, qd)?;
        check_inputs(self.model(), u)?;
        self.model()
            .forward_dynamics_parameter_derivatives(self.mode(), q, qd, u)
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

/// `d` into the buffers of [`Engine::forward_dynamics_derivatives_into`],
/// of checked lengths.
pub(crate) fn copy_forward_derivatives(d: &ForwardDerivatives, qdd: &mut [f64], jac: &mut [f64]) {
    qdd.copy_from_slice(&d.qdd);
    let k = jac.len() / qdd.len().max(1);
    for (i, row) in jac.chunks_exact_mut(k).enumerate() {
        let mut at = 0;
        for b in [&d.dqdd_dq[i], &d.dqdd_dqd[i], &d.dqdd_du[i]] {
            row[at..at + b.len()].copy_from_slice(b);
            at += b.len();
        }
    }
}

/// Output buffers of [`Engine::forward_dynamics_derivatives_into`]'s
/// lengths, or the error that names the wrong one.
pub(crate) fn check_derivative_buffers(
    model: &Model,
    qdd: &[f64],
    jac: &[f64],
) -> Result<(), ModelError> {
    let (n, c) = (model.n(), model.n_inputs());
    for (what, got, expected) in [
        ("entries in the q̈ buffer", qdd.len(), n),
        (
            "entries in the Jacobian buffer (n × (2n + inputs))",
            jac.len(),
            n * (2 * n + c),
        ),
    ] {
        if got != expected {
            return Err(ModelError::Dimension {
                what,
                got,
                expected,
            });
        }
    }
    Ok(())
}

/// An input vector of the model's length, or the error that says so.
pub(crate) fn check_inputs(model: &Model, u: &[f64]) -> Result<(), ModelError> {
    if u.len() != model.n_inputs() {
        return Err(ModelError::Dimension {
            what: "inputs u",
            got: u.len(),
            expected: model.n_inputs(),
        });
    }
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
        "the mass matrix is singular to round-off at this state (a leg or a tail joint at a singular pose)".into(),
    )
}

/// A pivot this small means M is singular to round-off: q̈ would be noise.
fn tiny_pivot(d: f64, scale: f64) -> bool {
    d * d < 1e-12 * scale
}

/// A result checked before it leaves the program: NaN or an infinity in
/// `x` is an error that names the state `(q, q̇)` it came from.
pub fn check_result(what: &str, x: &[f64], q: &[f64], qd: &[f64]) -> Result<(), ModelError> {
    use quadtail_model::file::num_list;
    match x.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(index) => Err(ModelError::NonFiniteResult {
            what: what.to_owned(),
            index,
            q: num_list(q),
            qd: num_list(qd),
        }),
    }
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

/// [`solve_spd`] in place on an augmented system `[M | b]`: the k × k block
/// of `a` from row and column `lo` (`a[(lo + i)·stride + lo + j]`), its
/// right-hand side in column `rhs`; M's lower triangle is read, as nalgebra
/// does. The same singularity tests and errors as [`solve_spd`], the same
/// result to round-off (Cholesky by rows, dot products, pivots inverted
/// once); the solution goes to `x` (k), `a` is overwritten and `inv` (k)
/// is scratch.
pub(crate) fn solve_spd_augmented(
    a: &mut [f64],
    stride: usize,
    lo: usize,
    k: usize,
    rhs: usize,
    x: &mut [f64],
    inv: &mut [f64],
) -> Result<(), ModelError> {
    // the block's rows; row i's columns lo.. at i·stride + lo
    let a = &mut a[lo * stride..(lo + k) * stride];
    let (x, inv) = (&mut x[..k], &mut inv[..k]);
    let diag = |a: &[f64], i: usize| a[i * stride + lo + i];
    let scale = (1..k).fold(diag(a, 0).abs(), |s, i| {
        let d = diag(a, i).abs();
        if d > s {
            d
        } else {
            s
        }
    });
    // L row by row over M's lower triangle: L_ij = (M_ij − L_i,<j · L_j,<j) / L_jj
    for i in 0..k {
        let (done, rest) = a.split_at_mut(i * stride);
        let row_i = &mut rest[lo..lo + i + 1];
        for j in 0..i {
            let row_j = &done[j * stride + lo..j * stride + lo + j];
            let mut acc = row_i[j];
            for (l, m) in row_i[..j].iter().zip(row_j) {
                acc -= l * m;
            }
            row_i[j] = acc * inv[j];
        }
        let mut acc = row_i[i];
        for l in &row_i[..i] {
            acc -= l * l;
        }
        // nalgebra's test: zero, negative or NaN has no square root
        if acc.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            return Err(singular());
        }
        let d = acc.sqrt();
        row_i[i] = d;
        inv[i] = 1.0 / d;
    }
    if (0..k).any(|j| tiny_pivot(diag(a, j), scale)) {
        return Err(singular());
    }
    // L y = b by rows, then Lᵀ x = y by L's rows (columns of Lᵀ)
    for i in 0..k {
        let row = &a[i * stride + lo..i * stride + lo + i];
        let mut acc = a[i * stride + rhs];
        for (l, y) in row.iter().zip(&x[..i]) {
            acc -= l * y;
        }
        x[i] = acc * inv[i];
    }
    for i in (0..k).rev() {
        let row = &a[i * stride + lo..i * stride + lo + i];
        let xi = x[i] * inv[i];
        x[i] = xi;
        for (y, l) in x[..i].iter_mut().zip(row) {
            *y -= xi * l;
        }
    }
    check_finite(x)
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
