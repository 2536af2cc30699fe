//! LQR about the static pose (docs/controllers.md): the continuous-time
//! linearization `δẋ = A δx + B δu` of Eq. 79 from
//! [`Engine::forward_dynamics_derivatives`], a solver for the continuous
//! algebraic Riccati equation (CARE), and the state-feedback law
//! `u = u₀ − K (x − x₀)` as an [`InputLaw`] for the nonlinear simulation.
//!
//! The Rust crates found with a CARE solver are not light ones on nalgebra
//! (scirs2-linalg is on ndarray within a scientific stack, deimos_numerics a
//! whole numerics library, oxictl has its own matrices and marches the
//! Riccati ODE by explicit steps), so it is here: the matrix sign function of the Hamiltonian
//! (Byers, with determinant scaling) for a first P, then Newton–Kleinman
//! steps, each a Lyapunov solve by the same sign iteration (Roberts), which
//! bring the residual to round-off. Every result is checked: a residual that
//! is not small, or a closed loop that is not stable, is an error.

use crate::engine::Engine;
use crate::ode::OdeOptions;
use crate::sim::{simulate, InputLaw};
use crate::statics::{min_norm, static_inputs};
use nalgebra::{DMatrix, DVector, Schur};
use quadtail_model::{Model, ModelError, TailKind};

/// Why a design failed.
#[derive(Debug, thiserror::Error)]
pub enum LqrError {
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error("bad LQR problem: {0}")]
    Shape(String),
    #[error("no stabilizing solution of the Riccati equation found: {0}")]
    NoSolution(String),
    #[error("not a static pose: {0}")]
    NotStatic(String),
}

/// Largest sign-function and Newton iterations; quadratic convergence makes
/// 60 far more than any well-posed problem takes (typically 10–20).
const MAX_SIGN_ITER: usize = 60;
const MAX_NEWTON: usize = 8;

/// `sign(Z)` for `Z` with no eigenvalue on the imaginary axis, by
/// `Z ← (Z/c + c Z⁻¹)/2` with `c = |det Z|^(1/N)` (determinant scaling, which
/// keeps the early steps from crawling when eigenvalues are far from ±1).
/// When given, `w` is carried along as Roberts' Lyapunov iteration does:
/// `W ← (W/c + c Z⁻ᵀ W Z⁻¹)/2`.
fn sign_iteration(
    mut z: DMatrix<f64>,
    mut w: Option<&mut DMatrix<f64>>,
) -> Result<DMatrix<f64>, String> {
    let n = z.nrows() as f64;
    let mut last = f64::INFINITY;
    for _ in 0..MAX_SIGN_ITER {
        let lu = z.clone().lu();
        let log_det: f64 = lu.u().diagonal().iter().map(|d| d.abs().ln()).sum();
        let zi = lu
            .try_inverse()
            .filter(|m| m.iter().all(|v| v.is_finite()))
            .ok_or("an eigenvalue on the imaginary axis (a singular iterate)")?;
        let c = (log_det / n).exp();
        let c = if c.is_finite() && c > 0.0 { c } else { 1.0 };
        if let Some(w) = w.as_deref_mut() {
            *w = (&*w / c + zi.transpose() * &*w * &zi * c) * 0.5;
        }
        let next = (&z / c + &zi * c) * 0.5;
        let change = (&next - &z).norm() / next.norm();
        z = next;
        if !change.is_finite() {
            return Err("the sign iteration diverged".into());
        }
        // converged, or stalled at round-off once close
        if change < 1e-13 || (change < 1e-9 && change >= last) {
            return Ok(z);
        }
        last = change;
    }
    Err(format!(
        "the sign iteration did not converge in {MAX_SIGN_ITER} steps (eigenvalues near the imaginary axis)"
    ))
}

/// `X` of the Lyapunov equation `Fᵀ X + X F + C = 0` for a Hurwitz `F`
/// (every eigenvalue in the open left half plane), `C` symmetric.
pub fn lyapunov(f: &DMatrix<f64>, c: &DMatrix<f64>) -> Result<DMatrix<f64>, LqrError> {
    let n = f.nrows();
    if f.ncols() != n || c.shape() != (n, n) {
        return Err(LqrError::Shape(format!(
            "F is {:?} and C {:?}; both must be n × n",
            f.shape(),
            c.shape()
        )));
    }
    // sign(F) = −I; C_k → 2X (Roberts 1980)
    let mut w = c.clone();
    let s = sign_iteration(f.clone(), Some(&mut w)).map_err(LqrError::NoSolution)?;
    if (s + DMatrix::identity(n, n)).norm() > 1e-6 * (n as f64).sqrt() {
        return Err(LqrError::NoSolution(
            "F is not Hurwitz (the closed loop is not stable)".into(),
        ));
    }
    let x = w * 0.5;
    Ok((&x + x.transpose()) * 0.5)
}

/// `‖AᵀP + PA − PBR⁻¹BᵀP + Q‖_F / ‖Q‖_F`, the CARE's relative residual.
pub fn care_residual(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    p: &DMatrix<f64>,
) -> f64 {
    let (n, m) = b.shape();
    if a.shape() != (n, n) || q.shape() != (n, n) || r.shape() != (m, m) || p.shape() != (n, n) {
        return f64::INFINITY;
    }
    let Some(r_inv) = r.clone().try_inverse() else {
        return f64::INFINITY;
    };
    let res = a.transpose() * p + p * a - p * b * r_inv * b.transpose() * p + q;
    res.norm() / q.norm()
}

/// The stabilizing solution `P = Pᵀ ⪰ 0` of the continuous algebraic Riccati
/// equation `AᵀP + PA − PBR⁻¹BᵀP + Q = 0`: `A − BR⁻¹BᵀP` is Hurwitz. Needs
/// `R ≻ 0`, `Q = Qᵀ ⪰ 0`, (A, B) stabilizable and (Q, A) detectable; when a
/// solution does not exist (an uncontrollable mode on or right of the
/// imaginary axis), or the result's relative residual is above 1e-8, the
/// error says so.
pub fn care(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<DMatrix<f64>, LqrError> {
    let (n, m) = b.shape();
    if a.shape() != (n, n) || q.shape() != (n, n) || r.shape() != (m, m) || n == 0 || m == 0 {
        return Err(LqrError::Shape(format!(
            "A {:?}, B {:?}, Q {:?}, R {:?}: A and Q must be n × n, B n × m, R m × m",
            a.shape(),
            b.shape(),
            q.shape(),
            r.shape()
        )));
    }
    for (what, x) in [("A", a), ("B", b), ("Q", q), ("R", r)] {
        if let Some(i) = x.iter().position(|v| !v.is_finite()) {
            return Err(LqrError::Shape(format!(
                "{what} has a non-finite entry ({i})"
            )));
        }
    }
    if (q - q.transpose()).amax() > 1e-12 * q.amax() || q.norm() == 0.0 {
        return Err(LqrError::Shape("Q must be symmetric and not zero".into()));
    }
    let r_chol = r
        .clone()
        .cholesky()
        .ok_or_else(|| LqrError::Shape("R must be symmetric positive definite".into()))?;
    // G = B R⁻¹ Bᵀ; the Hamiltonian [A −G; −Q −Aᵀ], whose stable invariant
    // subspace is span [I; P]
    let g = b * r_chol.solve(&b.transpose());
    let mut h = DMatrix::zeros(2 * n, 2 * n);
    h.view_mut((0, 0), (n, n)).copy_from(a);
    h.view_mut((0, n), (n, n)).copy_from(&(-&g));
    h.view_mut((n, 0), (n, n)).copy_from(&(-q));
    h.view_mut((n, n), (n, n)).copy_from(&(-a.transpose()));
    let s = sign_iteration(h, None).map_err(LqrError::NoSolution)?;
    // (S + I)[I; P] = 0: [S12; S22 + I] P = −[S11 + I; S21], least squares
    let mut lhs = s.columns(n, n).into_owned();
    let mut rhs = -s.columns(0, n).into_owned();
    for i in 0..n {
        lhs[(n + i, i)] += 1.0;
        rhs[(i, i)] -= 1.0;
    }
    let p = lhs
        .svd(true, true)
        .solve(&rhs, 1e-14)
        .map_err(|e| LqrError::NoSolution(e.to_string()))?;
    let mut p = (&p + p.transpose()) * 0.5;
    // Newton–Kleinman: P ← X of (A − GP)ᵀX + X(A − GP) + Q + PGP = 0,
    // while it lowers the residual (quadratic from a stabilizing P)
    let mut res = care_residual(a, b, q, r, &p);
    for _ in 0..MAX_NEWTON {
        if res < 1e-14 {
            break;
        }
        let f = a - &g * &p;
        let Ok(x) = lyapunov(&f, &(q + &p * &g * &p)) else {
            break;
        };
        let r_x = care_residual(a, b, q, r, &x);
        if r_x.is_nan() || r_x >= res {
            break;
        }
        (p, res) = (x, r_x);
    }
    if res.is_nan() || res > 1e-8 {
        return Err(LqrError::NoSolution(format!(
            "the relative residual is {res:.1e}"
        )));
    }
    let closed = a - &g * &p;
    let worst = max_real_eigenvalue(&closed).ok_or_else(|| {
        LqrError::NoSolution("the closed loop's eigenvalues did not converge".into())
    })?;
    if worst.is_nan() || worst >= 0.0 {
        return Err(LqrError::NoSolution(format!(
            "the closed loop has an eigenvalue with real part {worst:.3e} ≥ 0"
        )));
    }
    Ok(p)
}

/// The eigenvalues of a square matrix (real Schur form), `None` if the QR
/// iteration does not converge (a NaN, say) rather than looping.
pub fn eigenvalues(m: &DMatrix<f64>) -> Option<Vec<nalgebra::Complex<f64>>> {
    if m.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let schur = Schur::try_new(m.clone(), f64::EPSILON, 10_000)?;
    Some(schur.complex_eigenvalues().iter().copied().collect())
}

/// The largest real part of `m`'s eigenvalues.
pub fn max_real_eigenvalue(m: &DMatrix<f64>) -> Option<f64> {
    eigenvalues(m).map(|e| e.iter().map(|z| z.re).fold(f64::NEG_INFINITY, f64::max))
}

/// A static pose and the inputs that hold it: `q̈ = 0` at `(q, 0, u)`.
#[derive(Clone, Debug)]
pub struct Equilibrium {
    pub q: Vec<f64>,
    pub u: DVector<f64>,
}

impl Equilibrium {
    /// `q` held by [`static_inputs`]: the minimum-norm inputs of Eq. 3,
    /// which balance every row for the PT and the R3. (For the USRT they
    /// leave the tail to sag: use [`Equilibrium::tail_at_rest`].)
    pub fn held(engine: &dyn Engine, q: &[f64]) -> Result<Self, LqrError> {
        Ok(Equilibrium {
            q: q.to_vec(),
            u: static_inputs(engine, q)?,
        })
    }

    /// The torso at `q[..6]` with the tail's inputs fixed at `u_tail`
    /// (cables pretensioned, say): the tail coordinates where the tail rests
    /// under them (Newton on the tail rows of `A u = ID(q, 0, 0)` from
    /// `q[6..]`, central differences), then the leg torques that balance the
    /// torso rows, minimum-norm.
    pub fn tail_at_rest(engine: &dyn Engine, q: &[f64], u_tail: &[f64]) -> Result<Self, LqrError> {
        let model = engine.model();
        let (n, c) = (model.n(), model.n_inputs());
        if q.len() != n || u_tail.len() != c - 12 {
            return Err(LqrError::Shape(format!(
                "q has {} entries and u_tail {}; n = {n} and {} needed",
                q.len(),
                u_tail.len(),
                c - 12
            )));
        }
        let mut u = DVector::zeros(c);
        u.rows_mut(12, c - 12).copy_from_slice(u_tail);
        let z = vec![0.0; n];
        // the unbalanced generalized force A u − ID(q, 0, 0)
        let unbalanced = |x: &[f64]| -> Result<DVector<f64>, ModelError> {
            engine.check_state(x, &z)?;
            Ok(engine.actuation(x) * &u - engine.inverse_dynamics(x, &z, &z))
        };
        let m = n - 6;
        let mut x = q.to_vec();
        let mut converged = false;
        for _ in 0..50 {
            let r = unbalanced(&x)?.rows(6, m).into_owned();
            if r.amax() < 1e-11 {
                converged = true;
                break;
            }
            let h = 1e-6;
            let mut k = DMatrix::zeros(m, m);
            for j in 0..m {
                let (mut xp, mut xm) = (x.clone(), x.clone());
                xp[6 + j] += h;
                xm[6 + j] -= h;
                let d = (unbalanced(&xp)? - unbalanced(&xm)?) / (2.0 * h);
                k.set_column(j, &d.rows(6, m));
            }
            let dx = k
                .lu()
                .solve(&r)
                .ok_or_else(|| LqrError::NotStatic("the tail's stiffness is singular".into()))?;
            for j in 0..m {
                x[6 + j] -= dx[j];
            }
        }
        if !converged {
            return Err(LqrError::NotStatic(
                "the tail found no rest under these inputs in 50 Newton steps".into(),
            ));
        }
        // legs: A_legs u_legs = ID − A_tail u_tail on the torso rows
        let a = engine.actuation(&x);
        let load = engine.inverse_dynamics(&x, &z, &z) - a.columns(12, c - 12) * u.rows(12, c - 12);
        let legs = min_norm(
            &a.view((0, 0), (6, 12)).into_owned(),
            &load.rows(0, 6).into_owned(),
        )?;
        u.rows_mut(0, 12).copy_from(&legs);
        Ok(Equilibrium { q: x, u })
    }
}

/// How far (A, B) is from losing stabilizability: the least, over A's
/// eigenvalues λ with `Re λ ≥ 0`, of `σ_min([A − λI, B]) / σ_max([A, B])`
/// (the PBH test; 0 when a mode that must be moved cannot be, 1 at most).
/// `None` if A has no such eigenvalue, or its eigenvalues do not converge.
pub fn stabilizability_margin(a: &DMatrix<f64>, b: &DMatrix<f64>) -> Option<f64> {
    use nalgebra::Complex;
    let (n, m) = b.shape();
    // (nalgebra's SVD would not return on a NaN)
    if a.shape() != (n, n) || b.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let mut ab = DMatrix::zeros(n, n + m);
    ab.view_mut((0, 0), (n, n)).copy_from(a);
    ab.view_mut((0, n), (n, m)).copy_from(b);
    let scale = ab.clone().svd(false, false).singular_values.max();
    eigenvalues(a)?
        .into_iter()
        .filter(|z| z.re >= -1e-9)
        .map(|z| {
            let pbh = ab.map(|x| Complex::new(x, 0.0))
                - DMatrix::from_fn(
                    n,
                    n + m,
                    |i, j| if i == j { z } else { Complex::new(0.0, 0.0) },
                );
            pbh.svd(false, false).singular_values.min() / scale
        })
        .reduce(f64::min)
}

/// Which inputs the gain acts on; the others stay at their static values.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Channels {
    /// The tail's inputs only (the legs hold their static torques).
    Tail,
    /// The 12 leg torques only (the tail's inputs stay static).
    Legs,
    /// Every input, legs and tail.
    All,
}

impl std::fmt::Display for Channels {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Channels::Tail => "the tail's inputs",
            Channels::Legs => "the leg torques",
            Channels::All => "legs and tail",
        })
    }
}

impl Channels {
    /// Input indices (columns of B), legs first as [`Engine::actuation`].
    pub fn indices(self, n_inputs: usize) -> Vec<usize> {
        match self {
            Channels::Tail => (12..n_inputs).collect(),
            Channels::Legs => (0..12.min(n_inputs)).collect(),
            Channels::All => (0..n_inputs).collect(),
        }
    }
}

/// Diagonal weights by Bryson's rule: `Q = diag(1/x_max²)`,
/// `R = diag(1/u_max²)` for the acceptable excursions of each state and
/// each driven input.
#[derive(Clone, Debug)]
pub struct Weights {
    /// `x_max` per state `[q; q̇]` (2n)
    pub state: Vec<f64>,
    /// `u_max` per driven input (as [`Channels::indices`])
    pub input: Vec<f64>,
}

impl Weights {
    /// The excursions the example and the tests use: the torso 1 cm and 2°,
    /// the tail coordinates 10°; rates 0.1 m/s, 0.5 rad/s and 2 rad/s; the
    /// leg torques 5 N·m (the static ones are 1.6–7.7 N·m), the tail's
    /// torques 5 N·m, the R3's cable forces T_β 50 N (59 and 10 N static)
    /// and the USRT's cables 10 N (well inside a pretension of tens of N,
    /// so that the tension-only clip rarely acts).
    pub fn standard(model: &Model, channels: Channels) -> Weights {
        let m = model.n() - 6;
        let mut state = vec![0.01; 3];
        state.extend([2f64.to_radians(); 3]);
        state.extend(vec![10f64.to_radians(); m]);
        state.extend([0.1; 3]);
        state.extend([0.5; 3]);
        state.extend(vec![2.0; m]);
        let force = if model.tail().kind() == TailKind::Usrt {
            10.0
        } else {
            50.0
        };
        let names = model.input_names();
        let input = channels
            .indices(model.n_inputs())
            .into_iter()
            .map(|k| if names[k].contains("[N]") { force } else { 5.0 })
            .collect();
        Weights { state, input }
    }
}

/// An LQR design about a static pose.
#[derive(Clone, Debug)]
pub struct StaticLqr {
    /// The pose `x₀ = [q₀; 0]`
    pub x0: DVector<f64>,
    /// The static inputs there (all of them, legs first)
    pub u0: DVector<f64>,
    /// The linearization about `(x₀, u₀)`: A (2n × 2n), B (2n × inputs)
    pub a: DMatrix<f64>,
    pub b: DMatrix<f64>,
    /// The inputs the gain drives and the weights
    pub inputs: Vec<usize>,
    pub q: DMatrix<f64>,
    pub r: DMatrix<f64>,
    /// The CARE's solution and the gain `K = R⁻¹ B_cᵀ P`
    pub p: DMatrix<f64>,
    pub k: DMatrix<f64>,
    /// The least each input may be: 0 for the USRT's tension-only cables
    /// (the law clips there), −∞ otherwise
    pub lower: Vec<f64>,
}

impl StaticLqr {
    /// `(A, B)` of `δẋ = A δx + B δu` about the static pose `eq`, B for
    /// every input, from [`Engine::forward_dynamics_derivatives`]. The pose
    /// must be static to round-off (`‖q̈‖∞ ≤ 1e-8`): about any other point
    /// the linearization's origin is not a rest, and a gain would regulate
    /// toward a state the robot cannot stay in.
    pub fn linearize(
        engine: &dyn Engine,
        eq: &Equilibrium,
    ) -> Result<(DMatrix<f64>, DMatrix<f64>), LqrError> {
        let model = engine.model();
        let (n, c) = (model.n(), model.n_inputs());
        if eq.q.len() != n || eq.u.len() != c {
            return Err(LqrError::Shape(format!(
                "the pose has {} coordinates and {} inputs, not n = {n} and {c}",
                eq.q.len(),
                eq.u.len()
            )));
        }
        let d = engine.forward_dynamics_derivatives(&eq.q, &vec![0.0; n], eq.u.as_slice())?;
        // (f64::max would drop a NaN: a non-finite q̈ counts as infinite)
        let rest = d.qdd.iter().fold(0.0f64, |m, x| {
            if x.is_finite() {
                m.max(x.abs())
            } else {
                f64::INFINITY
            }
        });
        if rest > 1e-8 {
            return Err(LqrError::NotStatic(format!(
                "‖q̈‖∞ = {rest:.3e} at the pose under its inputs"
            )));
        }
        let (a, b) = d.state_space();
        let a = DMatrix::from_fn(2 * n, 2 * n, |i, j| a[i][j]);
        let b = DMatrix::from_fn(2 * n, c, |i, j| b[i][j]);
        if let Some(i) = a.iter().chain(b.iter()).position(|v| !v.is_finite()) {
            return Err(LqrError::Shape(format!(
                "the linearization has a non-finite entry ({i})"
            )));
        }
        Ok((a, b))
    }

    /// [`StaticLqr::linearize`] about `eq`, then the LQR gain on `channels`
    /// with Bryson's weights `weights`.
    pub fn design(
        engine: &dyn Engine,
        eq: &Equilibrium,
        channels: Channels,
        weights: &Weights,
    ) -> Result<Self, LqrError> {
        let model = engine.model();
        let (n, c) = (model.n(), model.n_inputs());
        let inputs = channels.indices(c);
        if weights.state.len() != 2 * n || weights.input.len() != inputs.len() {
            return Err(LqrError::Shape(format!(
                "{} state and {} input weights given, {} and {} needed",
                weights.state.len(),
                weights.input.len(),
                2 * n,
                inputs.len()
            )));
        }
        if let Some(w) = weights
            .state
            .iter()
            .chain(&weights.input)
            .find(|w| !(w.is_finite() && **w > 0.0))
        {
            return Err(LqrError::Shape(format!(
                "every excursion must be positive and finite, not {w}"
            )));
        }
        let (a, b) = Self::linearize(engine, eq)?;
        let (q0, u0, qd0) = (&eq.q[..], eq.u.clone(), vec![0.0; n]);
        let b_c = DMatrix::from_fn(2 * n, inputs.len(), |i, j| b[(i, inputs[j])]);
        let q = DMatrix::from_diagonal(&DVector::from_iterator(
            2 * n,
            weights.state.iter().map(|x| x.powi(-2)),
        ));
        let r = DMatrix::from_diagonal(&DVector::from_iterator(
            inputs.len(),
            weights.input.iter().map(|x| x.powi(-2)),
        ));
        let lower: Vec<f64> = (0..c)
            .map(|k| {
                if k >= 12 && model.tail().kind() == TailKind::Usrt {
                    0.0
                } else {
                    f64::NEG_INFINITY
                }
            })
            .collect();
        if let Some(k) = (0..c).find(|&k| u0[k].is_nan() || u0[k] < lower[k]) {
            return Err(LqrError::NotStatic(format!(
                "input {k} ({}) is {} at the pose, below its least {}",
                model.input_names()[k],
                u0[k],
                lower[k]
            )));
        }
        let p = care(&a, &b_c, &q, &r)?;
        let k = DMatrix::from_diagonal(&r.diagonal().map(|x| 1.0 / x)) * b_c.transpose() * &p;
        let x0 = DVector::from_iterator(2 * n, q0.iter().copied().chain(qd0));
        Ok(StaticLqr {
            x0,
            u0,
            a,
            b,
            inputs,
            q,
            r,
            p,
            k,
            lower,
        })
    }

    /// B's columns of the driven inputs.
    pub fn b_driven(&self) -> DMatrix<f64> {
        DMatrix::from_fn(self.b.nrows(), self.inputs.len(), |i, j| {
            self.b[(i, self.inputs[j])]
        })
    }

    /// `A − B_c K`, the linearized closed loop.
    pub fn closed_loop(&self) -> DMatrix<f64> {
        &self.a - self.b_driven() * &self.k
    }

    /// The feedback law for [`crate::sim::simulate`].
    pub fn law(&self) -> LqrLaw {
        LqrLaw {
            x0: self.x0.clone(),
            u0: self.u0.as_slice().to_vec(),
            inputs: self.inputs.clone(),
            k: self.k.clone(),
            lower: self.lower.clone(),
            clipped: 0,
            dx: DVector::zeros(self.x0.len()),
            kdx: DVector::zeros(self.inputs.len()),
        }
    }
}

/// `u = u₀ − K (x − x₀)` on the driven inputs, `u₀` on the rest; clipped
/// at each input's least value (a USRT cable's tension at 0: it cannot
/// push).
#[derive(Clone, Debug)]
pub struct LqrLaw {
    x0: DVector<f64>,
    u0: Vec<f64>,
    inputs: Vec<usize>,
    k: DMatrix<f64>,
    lower: Vec<f64>,
    /// how many input values were clipped so far
    pub clipped: usize,
    /// scratch for `x − x₀` and `K (x − x₀)`
    dx: DVector<f64>,
    kdx: DVector<f64>,
}

impl InputLaw for LqrLaw {
    fn inputs(&mut self, _t: f64, q: &[f64], qd: &[f64], u: &mut [f64]) {
        let n = q.len();
        for i in 0..n {
            self.dx[i] = q[i] - self.x0[i];
            self.dx[n + i] = qd[i] - self.x0[n + i];
        }
        // K δx into scratch, no allocation per right-hand side
        self.kdx.gemv(1.0, &self.k, &self.dx, 0.0);
        u.copy_from_slice(&self.u0);
        for (j, &c) in self.inputs.iter().enumerate() {
            let v = u[c] - self.kdx[j];
            // a NaN stays NaN (the integrator reports it), never clipped away
            u[c] = if v < self.lower[c] {
                self.clipped += 1;
                self.lower[c]
            } else {
                v
            };
        }
    }
}

/// `‖x − x₀‖` with each state divided by its excursion (the weights'
/// `x_max`): 1 is "one acceptable excursion" away, whatever the units.
/// NaN if the lengths of `x0`, `scale` and `[q; q̇]` disagree.
pub fn scaled_error(x0: &DVector<f64>, scale: &[f64], q: &[f64], qd: &[f64]) -> f64 {
    if x0.len() != q.len() + qd.len() || scale.len() != x0.len() {
        return f64::NAN;
    }
    q.iter()
        .chain(qd)
        .zip(x0.iter().zip(scale))
        .map(|(x, (x0, s))| ((x - x0) / s).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// A run from a perturbed pose at rest: [`scaled_error`] at each sample
/// time, as far as the run got, and why it stopped early if it did (the
/// open loop leaves the legs' workspace, say).
#[derive(Clone, Debug)]
pub struct Response {
    pub t: Vec<f64>,
    pub error: Vec<f64>,
    pub failure: Option<String>,
}

impl Response {
    /// The last error reached and its time.
    pub fn last(&self) -> (f64, f64) {
        match (self.t.last(), self.error.last()) {
            (Some(&t), Some(&e)) => (t, e),
            _ => (0.0, f64::NAN),
        }
    }
}

/// Simulates the nonlinear dynamics (Eq. 79, DOPRI5 at the default
/// tolerances) from `q_start` at rest under `law`.
pub fn response(
    engine: &dyn Engine,
    x0: &DVector<f64>,
    scale: &[f64],
    q_start: &[f64],
    law: &mut dyn InputLaw,
    times: &[f64],
) -> Response {
    let qd = vec![0.0; q_start.len()];
    let (traj, failure) = match simulate(engine, q_start, &qd, law, times, &OdeOptions::default()) {
        Ok(t) => (t, None),
        Err(f) => (f.partial.clone(), Some(f.to_string())),
    };
    let error = traj
        .q
        .iter()
        .zip(&traj.qd)
        .map(|(q, qd)| scaled_error(x0, scale, q, qd))
        .collect();
    Response {
        t: traj.t[..traj.q.len()].to_vec(),
        error,
        failure,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The double integrator ẍ = u, Q = I, R = 1: P = [√3 1; 1 √3].
    #[test]
    fn care_solves_the_double_integrator() {
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let q = DMatrix::identity(2, 2);
        let r = DMatrix::identity(1, 1);
        let p = care(&a, &b, &q, &r).unwrap();
        let s3 = 3f64.sqrt();
        let want = DMatrix::from_row_slice(2, 2, &[s3, 1.0, 1.0, s3]);
        assert!((&p - want).amax() < 1e-12, "{p}");
    }

    /// Unstable and coupled: checked by its residual and closed loop.
    #[test]
    fn care_stabilizes_an_unstable_system() {
        let a = DMatrix::from_row_slice(3, 3, &[1.0, 2.0, 0.0, -0.5, 0.3, 1.0, 0.0, 0.0, 2.0]);
        let b = DMatrix::from_row_slice(3, 1, &[0.0, 0.0, 1.0]);
        let (q, r) = (DMatrix::identity(3, 3), DMatrix::identity(1, 1) * 0.1);
        let p = care(&a, &b, &q, &r).unwrap();
        assert!(care_residual(&a, &b, &q, &r, &p) < 1e-12);
        let k = &b.transpose() * &p / 0.1;
        assert!(max_real_eigenvalue(&(&a - &b * k)).unwrap() < 0.0);
    }

    /// An uncontrollable unstable mode has no stabilizing solution.
    #[test]
    fn care_refuses_an_unstabilizable_pair() {
        let a = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, -1.0]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let (q, r) = (DMatrix::identity(2, 2), DMatrix::identity(1, 1));
        assert!(matches!(care(&a, &b, &q, &r), Err(LqrError::NoSolution(_))));
    }

    /// u = u₀ − K δx, clipped at the least value and counted; a NaN state
    /// gives a NaN input, not the bound.
    #[test]
    fn the_law_feeds_back_clips_and_keeps_nans() {
        let mut law = LqrLaw {
            x0: DVector::from_vec(vec![1.0, 0.0]),
            u0: vec![5.0, 2.0],
            inputs: vec![1],
            k: DMatrix::from_row_slice(1, 2, &[3.0, 1.0]),
            lower: vec![f64::NEG_INFINITY, 0.0],
            clipped: 0,
            dx: DVector::zeros(2),
            kdx: DVector::zeros(1),
        };
        let mut u = [0.0; 2];
        law.inputs(0.0, &[1.5], &[-1.0], &mut u);
        assert_eq!(u, [5.0, 2.0 - (3.0 * 0.5 - 1.0)]);
        law.inputs(0.0, &[3.0], &[0.0], &mut u);
        assert_eq!((u, law.clipped), ([5.0, 0.0], 1));
        law.inputs(0.0, &[f64::NAN], &[0.0], &mut u);
        assert!(u[1].is_nan());
    }

    #[test]
    fn lyapunov_solves_a_stable_system() {
        let f = DMatrix::from_row_slice(2, 2, &[-1.0, 3.0, 0.0, -2.0]);
        let c = DMatrix::identity(2, 2);
        let x = lyapunov(&f, &c).unwrap();
        assert!((f.transpose() * &x + &x * &f + c).amax() < 1e-12);
    }
}
