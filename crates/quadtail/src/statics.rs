//! Static actuator inputs: the minimum-norm solution of Eq. 3 at rest
//! (Moore–Penrose, Sect. 2), legs first.

use crate::engine::Engine;
use nalgebra::{DMatrix, DVector};
use quadtail_model::{ModelError, TailKind};

/// Minimum-norm inputs `u = pinv(A)·ID` of `A u = ID` (A = `[J_qaᵀ J_taᵀ]`).
/// Errors if A does not have full row rank (the inputs cannot balance ID).
pub fn min_norm(a: &DMatrix<f64>, id: &DVector<f64>) -> Result<DVector<f64>, ModelError> {
    let svd = a.clone().svd(true, true);
    let smax = svd.singular_values.max();
    let rank = svd.singular_values.iter().filter(|&&s| s > 1e-12 * smax).count();
    if rank < a.nrows() {
        return Err(ModelError::Singular(format!(
            "the actuation matrix has rank {rank} < {} rows: the inputs cannot hold this state",
            a.nrows()
        )));
    }
    svd.solve(id, 1e-12 * smax).map_err(|e| ModelError::Singular(e.to_string()))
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
        let legs = min_norm(&a.view((0, 0), (6, 12)).into_owned(), &id.rows(0, 6).into_owned())?;
        let mut u = DVector::zeros(model.n_inputs());
        u.rows_mut(0, 12).copy_from(&legs);
        Ok(u)
    } else {
        min_norm(&a, &id)
    }
}
