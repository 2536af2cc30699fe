//! Inverse dynamics, mass matrix and forward dynamics: generated against the
//! generic recursive reference, per tail, side by side in one group so that
//! the ratio is read from one run.

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::{DVector, SMatrix, SVector};
use quadtail::engine::default_forward_dynamics;
use quadtail::generated::EngineKind;
use quadtail::sim::forward_dynamics;
use quadtail_benches::{engine, states};
use quadtail_generated as g;
use quadtail_model::{BaseMode, Model, TailKind};
use std::hint::black_box;

type IdFn<const N: usize> = fn(&[f64; N], &[f64; N], &[f64; N]) -> [f64; N];
/// A parametric flavour's ID: the parameters first.
type ParamIdFn<const N: usize, const P: usize> =
    fn(&[f64; P], &[f64; N], &[f64; N], &[f64; N]) -> [f64; N];

/// The raw generated functions of one topology (fixed-size, twist coordinates).
struct Raw<const N: usize> {
    id: IdFn<N>,
    m: fn(&[f64; N]) -> [[f64; N]; N],
    bias: fn(&[f64; N], &[f64; N]) -> [f64; N],
}

fn arr<const N: usize>(x: &[f64]) -> [f64; N] {
    x.try_into().unwrap()
}

/// `q̈` (twist) from the generated M and bias: fixed-size Cholesky, no heap.
fn fd_fixed<const N: usize>(
    raw: &Raw<N>,
    q: &[f64; N],
    nu: &[f64; N],
    tau: &SVector<f64, N>,
) -> SVector<f64, N> {
    let rows = (raw.m)(q);
    let m = SMatrix::<f64, N, N>::from_fn(|r, c| rows[r][c]);
    let h = SVector::<f64, N>::from((raw.bias)(q, nu));
    m.cholesky().unwrap().solve(&(tau - h))
}

fn bench_tail<const N: usize>(c: &mut Criterion, tail: TailKind, raw: Raw<N>) {
    let name = tail.name();
    let xs = states(tail, 64, 7);
    let model = Model::builtin(tail);
    let (gen, reference) = (
        engine(EngineKind::Generated, tail, BaseMode::Exact),
        engine(EngineKind::Reference, tail, BaseMode::Exact),
    );
    let fixed: Vec<([f64; N], [f64; N], [f64; N])> = xs
        .iter()
        .map(|(q, qd, qdd)| (arr(q), arr(qd), arr(qdd)))
        .collect();
    let mut i = 0;
    let mut next = move || {
        i = (i + 1) % 64;
        i
    };

    let mut grp = c.benchmark_group(format!("inverse_dynamics/{name}"));
    grp.bench_function("generated", |b| {
        b.iter(|| {
            let (q, v, a) = &fixed[next()];
            (raw.id)(black_box(q), black_box(v), black_box(a))
        })
    });
    grp.bench_function("generated_exact", |b| {
        b.iter(|| {
            let (q, qd, qdd) = &xs[next()];
            gen.inverse_dynamics(black_box(q), black_box(qd), black_box(qdd))
        })
    });
    grp.bench_function("reference_exact", |b| {
        b.iter(|| {
            let (q, qd, qdd) = &xs[next()];
            reference.inverse_dynamics(black_box(q), black_box(qd), black_box(qdd))
        })
    });
    if tail == TailKind::Usrt {
        let (gp, rp) = (
            engine(EngineKind::Generated, tail, BaseMode::Paper),
            engine(EngineKind::Reference, tail, BaseMode::Paper),
        );
        grp.bench_function("generated_paper", |b| {
            b.iter(|| {
                let (q, qd, qdd) = &xs[next()];
                gp.inverse_dynamics(black_box(q), black_box(qd), black_box(qdd))
            })
        });
        grp.bench_function("reference_paper", |b| {
            b.iter(|| {
                let (q, qd, qdd) = &xs[next()];
                rp.inverse_dynamics(black_box(q), black_box(qd), black_box(qdd))
            })
        });
    }
    grp.finish();

    let mut grp = c.benchmark_group(format!("mass_matrix/{name}"));
    grp.bench_function("generated", |b| {
        b.iter(|| (raw.m)(black_box(&fixed[next()].0)))
    });
    grp.bench_function("reference_eq80", |b| {
        b.iter(|| model.mass_matrix(BaseMode::Exact, black_box(&xs[next()].0)))
    });
    grp.bench_function("reference_eq84", |b| {
        b.iter(|| {
            let (q, qd, _) = &xs[next()];
            model.mass_matrix_eq84(BaseMode::Exact, black_box(q), black_box(qd))
        })
    });
    grp.finish();

    let u = vec![0.5; model.n_inputs()];
    let tau = SVector::<f64, N>::from_element(0.5);
    let mut grp = c.benchmark_group(format!("forward_dynamics/{name}"));
    grp.bench_function("generated_fixed", |b| {
        b.iter(|| {
            let (q, v, _) = &fixed[next()];
            fd_fixed(&raw, black_box(q), black_box(v), &tau)
        })
    });
    grp.bench_function("generated_exact", |b| {
        b.iter(|| {
            let (q, qd, _) = &xs[next()];
            forward_dynamics(gen.as_ref(), black_box(q), black_box(qd), &u).unwrap()
        })
    });
    grp.bench_function("generated_default", |b| {
        b.iter(|| {
            let (q, qd, _) = &xs[next()];
            let mut qdd = DVector::zeros(q.len());
            default_forward_dynamics(
                gen.as_ref(),
                black_box(q),
                black_box(qd),
                &u,
                qdd.as_mut_slice(),
            )
            .unwrap();
            qdd
        })
    });
    grp.bench_function("reference_exact", |b| {
        b.iter(|| {
            let (q, qd, _) = &xs[next()];
            forward_dynamics(reference.as_ref(), black_box(q), black_box(qd), &u).unwrap()
        })
    });
    grp.finish();
}

fn dynamics(c: &mut Criterion) {
    bench_tail(
        c,
        TailKind::Pendulum,
        Raw {
            id: g::pendulum::inverse_dynamics,
            m: g::pendulum::mass_matrix,
            bias: g::pendulum::bias,
        },
    );
    bench_tail(
        c,
        TailKind::R3,
        Raw {
            id: g::r3::inverse_dynamics,
            m: g::r3::mass_matrix,
            bias: g::r3::bias,
        },
    );
    bench_tail(
        c,
        TailKind::Usrt,
        Raw {
            id: g::usrt::inverse_dynamics,
            m: g::usrt::mass_matrix,
            bias: g::usrt::bias,
        },
    );
}

/// The USRT's inverse dynamics, parametric (its parameters a runtime input,
/// at the shipped values) against folded, in one group.
fn parametric(c: &mut Criterion) {
    const N: usize = g::usrt::N;
    const P: usize = g::usrt::parametric::P;
    let (folded, param): (IdFn<N>, ParamIdFn<N, P>) = (
        g::usrt::inverse_dynamics,
        g::usrt::parametric::inverse_dynamics,
    );
    let fixed: Vec<([f64; N], [f64; N], [f64; N])> = states(TailKind::Usrt, 64, 7)
        .iter()
        .map(|(q, qd, qdd)| (arr(q), arr(qd), arr(qdd)))
        .collect();
    let p = g::usrt::parametric::VALUES;
    let mut grp = c.benchmark_group("parametric/usrt_inverse_dynamics");
    for (name, flavour) in [("folded", None), ("parametric", Some(param))] {
        let mut i = 0;
        grp.bench_function(name, |b| {
            b.iter(|| {
                i = (i + 1) % 64;
                let (q, v, a) = &fixed[i];
                match flavour {
                    None => folded(black_box(q), black_box(v), black_box(a)),
                    Some(f) => f(black_box(&p), black_box(q), black_box(v), black_box(a)),
                }
            })
        });
    }
    grp.finish();
}

criterion_group!(benches, dynamics, parametric);
criterion_main!(benches);
