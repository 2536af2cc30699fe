//! Shared set-up of the benchmarks: models, engines and random valid states
//! fixed by a seed.

use quadtail::generated::EngineKind;
use quadtail::Engine;
use quadtail_model::{BaseMode, Model, TailKind};

pub const TAILS: [TailKind; 3] = [TailKind::Pendulum, TailKind::R3, TailKind::Usrt];

/// `k` random valid states `(q, q̇, q̈)` of the built-in model, seeded.
pub fn states(kind: TailKind, k: usize, seed: u64) -> Vec<(Vec<f64>, Vec<f64>, Vec<f64>)> {
    let m = Model::builtin(kind);
    let mut r = quadtail_tests::rng(seed);
    (0..k)
        .map(|_| quadtail_tests::random_state(&m, &mut r))
        .collect()
}

pub fn engine(kind: EngineKind, tail: TailKind, mode: BaseMode) -> Box<dyn Engine + Send + Sync> {
    kind.build(Model::builtin(tail), mode)
        .expect("built-in models have generated code")
}
