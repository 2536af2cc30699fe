//! Shared helpers of the whole-system tests: random valid states and an
//! independent Lagrangian oracle.

pub mod oracle;

use quadtail_model::{Model, TailKind, TailParams};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub const TAILS: [TailKind; 3] = [TailKind::Pendulum, TailKind::R3, TailKind::Usrt];

pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// A random state near the initial pose, (q, q̇, q̈), with every leg in reach
/// and its knee bent by at least 30° (away from the straight-leg singularity).
pub fn random_state(model: &Model, rng: &mut ChaCha8Rng) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    loop {
        let s = random_state_unchecked(model, rng);
        let ok = model
            .check_state(quadtail_model::BaseMode::Exact, &s.0, &s.1)
            .is_ok()
            && model
                .leg_angles(&s.0)
                .chunks(3)
                .all(|l| l[2] < -30f64.to_radians());
        if ok {
            return s;
        }
    }
}

fn random_state_unchecked(model: &Model, rng: &mut ChaCha8Rng) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let n = model.n();
    let mut q = model.initial_q(&vec![0.0; n - 6]);
    for (k, x) in q.iter_mut().enumerate() {
        *x += match k {
            0..=2 => rng.random_range(-0.02..0.02),
            3..=5 => rng.random_range(-0.15..0.15),
            _ => rng.random_range(-0.6..0.6),
        };
    }
    let qd = (0..n).map(|_| rng.random_range(-2.0..2.0)).collect();
    let qdd = (0..n).map(|_| rng.random_range(-6.0..6.0)).collect();
    (q, qd, qdd)
}

/// The model with the USRT's damping switched off (a conservative system).
pub fn undamped(kind: TailKind) -> Model {
    let mut m = Model::builtin(kind);
    if let TailParams::Usrt(u) = &mut m.file.tail {
        u.damping = 0.0;
    }
    m
}
