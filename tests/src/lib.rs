//! Shared helpers of the whole-system tests: random valid states and an
//! independent Lagrangian oracle.

pub mod oracle;

use quadtail::Engine;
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
        if let Some(s) = try_random_state(model, rng, 1) {
            return s;
        }
    }
}

/// [`random_state`] in at most `tries` draws (a model whose initial pose
/// is out of reach has none).
pub fn try_random_state(
    model: &Model,
    rng: &mut ChaCha8Rng,
    tries: usize,
) -> Option<(Vec<f64>, Vec<f64>, Vec<f64>)> {
    (0..tries).find_map(|_| {
        let s = random_state_unchecked(model, rng);
        let ok = model
            .check_state(quadtail_model::BaseMode::Exact, &s.0, &s.1)
            .is_ok()
            && model
                .leg_angles(&s.0)
                .chunks(3)
                .all(|l| l[2] < -30f64.to_radians());
        ok.then_some(s)
    })
}

/// A random design of `base`'s topology, every parameter within ±50 % of
/// `base`'s, with a random state of it: `(model, state, redraws)`, a design
/// whose initial pose is out of reach (no state in 20 draws) drawn again.
pub fn random_design(
    base: &Model,
    rng: &mut ChaCha8Rng,
) -> (Model, (Vec<f64>, Vec<f64>, Vec<f64>), usize) {
    let shipped = base.file.parameter_values();
    let mut redraws = 0;
    loop {
        let mut file = base.file.clone();
        let p: Vec<f64> = (shipped.iter())
            .map(|v| v * rng.random_range(0.5..1.5))
            .collect();
        assert!(file.set_parameters(&p));
        let model = Model::new(file);
        if let Some(s) = try_random_state(&model, rng, 20) {
            return (model, s, redraws);
        }
        redraws += 1;
    }
}

/// Largest `|g − r| / max(1, |r|)` over the entries; infinite where either
/// is NaN (`f64::max` alone would drop it).
pub fn rel_err(g: &[f64], r: &[f64]) -> f64 {
    assert_eq!(g.len(), r.len());
    g.iter()
        .zip(r)
        .map(|(a, b)| (a - b).abs() / b.abs().max(1.0))
        .map(|e| if e.is_nan() { f64::INFINITY } else { e })
        .fold(0.0, f64::max)
}

/// The worst [`rel_err`] of two engines' ID (returned and into a buffer),
/// bias, M, actuation and leg angles at one state.
pub fn engines_err(g: &dyn Engine, r: &dyn Engine, q: &[f64], qd: &[f64], qdd: &[f64]) -> f64 {
    let want = r.inverse_dynamics(q, qd, qdd);
    // the buffer form (the traced q-space ID where there is one)
    let mut into = vec![f64::NAN; q.len()];
    g.inverse_dynamics_into(q, qd, qdd, &mut into);
    [
        rel_err(g.inverse_dynamics(q, qd, qdd).as_slice(), want.as_slice()),
        rel_err(&into, want.as_slice()),
        rel_err(g.bias(q, qd).as_slice(), r.bias(q, qd).as_slice()),
        rel_err(g.mass_matrix(q).as_slice(), r.mass_matrix(q).as_slice()),
        rel_err(g.actuation(q).as_slice(), r.actuation(q).as_slice()),
        rel_err(&g.leg_angles(q), &r.leg_angles(q)),
    ]
    .into_iter()
    .fold(0.0, f64::max)
}

/// A generated `forward_system(q, ν, u, out)` against the reference's
/// twist-space `[M | A u − ID(q, ν, 0)]`, ν = `nu` and inputs made from it.
pub fn system_err(
    system: impl Fn(&[f64], &[f64], &[f64], &mut [f64]),
    model: &Model,
    q: &[f64],
    nu: &[f64],
) -> f64 {
    let (n, c) = (model.n(), model.n_inputs());
    let u: Vec<f64> = (0..c).map(|j| 3.0 * nu[j % n] - 0.1 * j as f64).collect();
    let mut got = vec![0.0; n * (n + 1)];
    system(q, nu, &u, &mut got);
    let m = model.mass_matrix_twist(q);
    let a = model.actuation_twist(q);
    let b = model.inverse_dynamics_twist(q, nu, &vec![0.0; n]);
    let want: Vec<f64> = (0..n)
        .flat_map(|r| {
            let f = (0..c).map(|j| a[r * c + j] * u[j]).sum::<f64>() - b[r];
            m[r * n..(r + 1) * n].iter().copied().chain([f])
        })
        .collect();
    rel_err(&got, &want)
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
