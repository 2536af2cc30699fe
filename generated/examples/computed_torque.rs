//! Computed torque on the generated code alone (docs/controllers.md): the
//! legs hold the PT's torso level while the tail swings, the plant stepped
//! by semi-implicit Euler on the generated forward dynamics.
use quadtail_generated::{pendulum as pt, SolveError};

/// Runs 1 s; returns the largest torso tilt (degrees).
pub fn run() -> Result<f64, SolveError> {
    let (kp, kd, dt) = (900.0, 60.0, 1e-4); // torso ω = 30 rad/s, critically damped
    let mut q = [0.0; pt::N];
    q[2] = 0.4; // torso at its rest height, tail straight back
    let reference: [f64; 6] = core::array::from_fn(|k| q[k]);
    let mut qd = [0.0; pt::N];
    let mut tilt = 0.0_f64;
    for step in 0..10_000 {
        let t = step as f64 * dt;
        // the tail's own law: a PD swing of θ_tb (yaw) by ±40° at 1 Hz
        let want = 0.7 * (2.0 * core::f64::consts::PI * t).sin();
        let u_tail = [0.0, 30.0 * (want - q[7]) - 3.0 * qd[7]];
        // the torso: PD to the reference pose, as accelerations
        let qdd_torso: [f64; 6] = core::array::from_fn(|k| kp * (reference[k] - q[k]) - kd * qd[k]);
        // the leg torques that give them with the tail's inputs (Eq. 3)
        let x = pt::hybrid_dynamics(&q, &qd, &qdd_torso, &u_tail)?;
        let mut u = [0.0; pt::N_INPUTS];
        u[..12].copy_from_slice(&x[..12]);
        u[12..].copy_from_slice(&u_tail);
        // the plant: Eq. 79 solved for q̈, one step
        let qdd = pt::forward_dynamics(&q, &qd, &u)?;
        for k in 0..pt::N {
            qd[k] += dt * qdd[k];
            q[k] += dt * qd[k];
        }
        let (sx, cx, sy, cy) = (q[3].sin(), q[3].cos(), q[4].sin(), q[4].cos());
        tilt = tilt.max((sy * cx).hypot(sx).atan2(cx * cy).to_degrees()); // z axis from vertical
    }
    Ok(tilt)
}

fn main() -> Result<(), SolveError> {
    println!("max torso tilt: {:.2e} deg", run()?);
    Ok(())
}
