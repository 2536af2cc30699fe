//! Derivatives of the dynamics, per tail, in one group each so the ratios
//! are read from one run: the generated `inverse_dynamics_derivatives`
//! (∂τ/∂(q, q̇), fixed-size, Paper mode where q-space is the twist) against
//! the dual reference and against central differences of the generated ID
//! (4n calls); and ∂q̈/∂(q, q̇, u) through the generated engine against the
//! dual reference's.

use criterion::{criterion_group, criterion_main, Criterion};
use quadtail::generated::EngineKind;
use quadtail_benches::{engine, states};
use quadtail_generated as g;
use quadtail_model::{BaseMode, Model, TailKind};
use std::hint::black_box;

type IdFn<const N: usize> = fn(&[f64; N], &[f64; N], &[f64; N]) -> [f64; N];
type IdDerivativesFn<const N: usize, const N2: usize> =
    fn(&[f64; N], &[f64; N], &[f64; N]) -> [[f64; N2]; N];

fn arr<const N: usize>(x: &[f64]) -> [f64; N] {
    x.try_into().unwrap()
}

/// `[∂τ/∂q | ∂τ/∂q̇]` by second-order central differences of `id`.
fn central<const N: usize, const N2: usize>(
    id: IdFn<N>,
    q: &[f64; N],
    qd: &[f64; N],
    qdd: &[f64; N],
) -> [[f64; N2]; N] {
    let mut out = [[0.0; N2]; N];
    for j in 0..N2 {
        let (mut qp, mut qm, mut vp, mut vm) = (*q, *q, *qd, *qd);
        let h = 1e-6;
        if j < N {
            qp[j] += h;
            qm[j] -= h;
        } else {
            vp[j - N] += h;
            vm[j - N] -= h;
        }
        let (p, m) = (id(&qp, &vp, qdd), id(&qm, &vm, qdd));
        for i in 0..N {
            out[i][j] = (p[i] - m[i]) / (2.0 * h);
        }
    }
    out
}

fn bench_tail<const N: usize, const N2: usize>(
    c: &mut Criterion,
    tail: TailKind,
    id: IdFn<N>,
    did: IdDerivativesFn<N, N2>,
) {
    let xs = states(tail, 64, 7);
    let model = Model::builtin(tail);
    let fixed: Vec<([f64; N], [f64; N], [f64; N])> = (xs.iter())
        .map(|(q, qd, qdd)| (arr(q), arr(qd), arr(qdd)))
        .collect();
    let u = vec![0.1; model.n_inputs()];
    let (gen, reference) = (
        engine(EngineKind::Generated, tail, BaseMode::Paper),
        engine(EngineKind::Reference, tail, BaseMode::Paper),
    );
    let mut i = 0;
    let mut next = move || {
        i = (i + 1) % 64;
        i
    };
    let mut grp = c.benchmark_group(format!("derivatives/{}", tail.name()));
    grp.bench_function("id_generated", |b| {
        b.iter(|| {
            let (q, v, a) = &fixed[next()];
            did(black_box(q), black_box(v), black_box(a))
        })
    });
    grp.bench_function("id_dual_reference", |b| {
        b.iter(|| {
            let (q, v, a) = &xs[next()];
            model.inverse_dynamics_derivatives(
                BaseMode::Paper,
                black_box(q),
                black_box(v),
                black_box(a),
            )
        })
    });
    grp.bench_function("id_central_differences", |b| {
        b.iter(|| {
            let (q, v, a) = &fixed[next()];
            central::<N, N2>(id, black_box(q), black_box(v), black_box(a))
        })
    });
    grp.bench_function("fd_generated_engine", |b| {
        b.iter(|| {
            let (q, v, _) = &xs[next()];
            gen.forward_dynamics_derivatives(black_box(q), black_box(v), &u)
        })
    });
    grp.bench_function("fd_dual_reference", |b| {
        b.iter(|| {
            let (q, v, _) = &xs[next()];
            reference.forward_dynamics_derivatives(black_box(q), black_box(v), &u)
        })
    });
    grp.finish();
}

fn derivatives(c: &mut Criterion) {
    bench_tail::<8, 16>(
        c,
        TailKind::Pendulum,
        g::pendulum::inverse_dynamics,
        g::pendulum::inverse_dynamics_derivatives,
    );
    bench_tail::<18, 36>(
        c,
        TailKind::Usrt,
        g::usrt::inverse_dynamics,
        g::usrt::inverse_dynamics_derivatives,
    );
}

criterion_group!(benches, derivatives);
criterion_main!(benches);
