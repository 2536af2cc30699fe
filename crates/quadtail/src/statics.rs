//! Static actuator inputs: the minimum-norm solution of Eq. 3 at rest
//! (Moore–Penrose, Sect. 2), legs first.

use crate::engine::Engine;
use nalgebra::{DMatrix, DVector};
use quadtail_model::{ModelError, TailKind};

/// Minimum-norm inputs `u = pinv(A)·ID` of `A u = ID` (A = `[J_qaᵀ J_taᵀ]`).
/// Errors if A does not have full row rank (the inputs cannot balance ID),
/// if A or ID is not finite, or if the SVD does not converge (nalgebra's
/// `svd` would loop forever on a NaN).
pub fn min_norm(a: &DMatrix<f64>, id: &DVector<f64>) -> Result<DVector<f64>, ModelError> {
    for (what, x) in [
        ("the actuation matrix", a.as_slice()),
        ("the static load", id.as_slice()),
    ] {
        if let Some(index) = x.iter().position(|v| !v.is_finite()) {
            return Err(ModelError::Singular(format!(
                "{what} is not finite (entry {index}): the state is beyond what the model can evaluate"
            )));
        }
    }
    let svd = a
        .clone()
        .try_svd(true, true, f64::EPSILON, 10_000)
        .ok_or_else(|| {
            ModelError::Singular("the actuation matrix's SVD did not converge".into())
        })?;
    let smax = svd.singular_values.max();
    let rank = svd
        .singular_values
        .iter()
        .filter(|&&s| s > 1e-12 * smax)
        .count();
    if rank < a.nrows() {
        return Err(ModelError::Singular(format!(
            "the actuation matrix has rank {rank} < {} rows: the inputs cannot hold this state",
            a.nrows()
        )));
    }
    svd.solve(id, 1e-12 * smax)
        .map_err(|e| ModelError::Singular(e.to_string()))
}

/// Static inputs at `q` (at rest): legs first, then the tail's inputs.
///
/// For the USRT, whose cables cannot hold an arbitrary pose, the leg torques
/// balance the robot with every tail coordinate held (the torso rows of
/// Eq. 3 only), and the tail inputs are zero.
pub fn static_inputs(engine: &dyn Engine, q: &[f64]) -> Result<DVector<f64>, ModelError> {
    let model = engine.model();
    let z = vec![0.0; q.len()];
    engine.check_state(q, &z)?;
    let id = engine.inverse_dynamics(q, &z, &z);
    let a = engine.actuation(q);
    if model.tail().kind() == TailKind::Usrt {
        let legs = min_norm(
            &a.view((0, 0), (6, 12)).into_owned(),
            &id.rows(0, 6).into_owned(),
        )?;
        let mut u = DVector::zeros(model.n_inputs());
        u.rows_mut(0, 12).copy_from(&legs);
        Ok(u)
    } else {
        min_norm(&a, &id)
    }
}

/// The passive equilibrium of the tail with the torso held at `q[..6]`, no
/// tail input (cables slack): Newton on the tail rows of `ID(q, 0, 0) = 0`,
/// from the tail coordinates in `q`. Returns the full q.
pub fn passive_equilibrium(engine: &dyn Engine, q: &[f64]) -> Result<Vec<f64>, ModelError> {
    let n = q.len();
    let m = n - 6;
    let z = vec![0.0; n];
    let tail_force = |x: &[f64]| -> Result<DVector<f64>, ModelError> {
        engine.check_state(x, &z)?;
        Ok(engine.inverse_dynamics(x, &z, &z).rows(6, m).into_owned())
    };
    let mut x = q.to_vec();
    for _ in 0..50 {
        let r = tail_force(&x)?;
        if r.amax() < 1e-11 {
            return Ok(x);
        }
        // stiffness ∂ID_t/∂q_t by central differences
        let h = 1e-6;
        let mut k = DMatrix::zeros(m, m);
        for c in 0..m {
            let (mut xp, mut xm) = (x.clone(), x.clone());
            xp[6 + c] += h;
            xm[6 + c] -= h;
            k.set_column(c, &((tail_force(&xp)? - tail_force(&xm)?) / (2.0 * h)));
        }
        let dx = k
            .lu()
            .solve(&r)
            .ok_or_else(|| ModelError::Singular("the tail's stiffness is singular".into()))?;
        for c in 0..m {
            x[6 + c] -= dx[c];
        }
    }
    Err(ModelError::Singular(
        "the passive equilibrium did not converge in 50 Newton steps".into(),
    ))
}
