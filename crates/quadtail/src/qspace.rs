//! Derivatives in twist coordinates mapped to q by the base mode: the
//! generated code differentiates `f(q, ν, ν̇)` once for both modes, and the
//! chain rule through `ν = B q̇`, `ν̇ = B q̈ + Ḃ q̇` and `Bᵀ` runs here. B
//! differs from I only in its 3×3 block `E(φ)` (φ = q[3..6]), so only the
//! columns and rows of φ change, by 3×3 partials of the model's own base
//! map taken with duals.

use nalgebra::Vector3;
use quadtail_model::derivatives::Jacobian;
use quadtail_model::{BaseMode, Dual, Model};

/// A function of the twist, `f(q, ν, ν̇)`, at one point: its value and
/// partials, row-major n × n each (`ja`, `∂f/∂ν̇`, is read in its columns
/// 3..6 only).
pub(crate) struct TwistPartials<'a> {
    pub f: &'a [f64],
    pub jq: &'a [f64],
    pub jnu: &'a [f64],
    pub ja: &'a [f64],
}

/// `(∂g/∂q, ∂g/∂q̇)` of `g(q, q̇, q̈) = Bᵀ f(q, B q̇, B q̈ + Ḃ q̇)`, by rows.
pub(crate) fn q_derivatives(
    mode: BaseMode,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    t: &TwistPartials,
) -> (Jacobian, Jacobian) {
    let n = q.len();
    let mut out = vec![0.0; 2 * n * n];
    q_derivatives_into(mode, q, qd, qdd, t, &mut out, 2 * n);
    (columns(&out, 2 * n, 0, n), columns(&out, 2 * n, n, n))
}

/// Columns `lo..lo + w` of the row-major matrix `x` (rows of `stride`), by rows.
pub(crate) fn columns(x: &[f64], stride: usize, lo: usize, w: usize) -> Jacobian {
    (x.chunks_exact(stride))
        .map(|row| row[lo..lo + w].to_vec())
        .collect()
}

/// [`q_derivatives`] into the rows of `out` (row i at `i·stride`): columns
/// `0..n` are `∂g/∂q`, `n..2n` are `∂g/∂q̇`; nothing is allocated.
pub(crate) fn q_derivatives_into(
    mode: BaseMode,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    t: &TwistPartials,
    out: &mut [f64],
    stride: usize,
) {
    let n = q.len();
    for (i, row) in out.chunks_mut(stride).take(n).enumerate() {
        row[..n].copy_from_slice(&t.jq[i * n..(i + 1) * n]);
        row[n..2 * n].copy_from_slice(&t.jnu[i * n..(i + 1) * n]);
    }
    if mode == BaseMode::Paper {
        return; // B = I
    }
    // φ (directions 0..3) and φ̇ (3..6) seeded; ω = E φ̇, ω̇ = E φ̈ + Ė φ̇, Eᵀ f_ω
    let seed = |x: &[f64], off: usize| -> [Dual<6>; 6] {
        std::array::from_fn(|i| match i {
            3..=5 => Dual::var(x[i], off + i - 3),
            _ => Dual::constant(x[i]),
        })
    };
    let (e, edot) = Model::base_map(mode, &seed(q, 0), &seed(qd, 3));
    let c = |v: f64| Dual::<6>::constant(v);
    let w = e * Vector3::new(c(qd[3]), c(qd[4]), c(qd[5]));
    // ∂ω/∂φ from e's duals (φ̇ held in ω), ∂ω/∂φ̇ = E
    let wd = |k: usize, j: usize| -> f64 {
        if j < 3 {
            w[k].d[j]
        } else {
            e[(k, j - 3)].v
        }
    };
    let a = e * Vector3::new(c(qdd[3]), c(qdd[4]), c(qdd[5])) + edot;
    let fw = Vector3::new(c(t.f[3]), c(t.f[4]), c(t.f[5]));
    let h = e.transpose() * fw;
    // twist totals: columns of φ and φ̇ through ω and ω̇
    for i in 0..n {
        let (jnu, ja) = (&t.jnu[i * n..(i + 1) * n], &t.ja[i * n..(i + 1) * n]);
        let row = &mut out[i * stride..];
        for j in 0..3 {
            let through = |j: usize| -> f64 {
                (0..3)
                    .map(|k| jnu[3 + k] * wd(k, j) + ja[3 + k] * a[k].d[j])
                    .sum()
            };
            row[3 + j] += through(j);
            row[n + 3 + j] = through(3 + j);
        }
    }
    // rows of ω: Bᵀ, and ∂(Eᵀ)/∂φ · f_ω
    let ev = e.map(|x| x.v);
    for j in 0..2 * n {
        let old = [3, 4, 5].map(|r| out[r * stride + j]);
        for k in 0..3 {
            out[(3 + k) * stride + j] = (0..3).map(|l| ev[(l, k)] * old[l]).sum();
        }
    }
    for k in 0..3 {
        for j in 0..3 {
            out[(3 + k) * stride + 3 + j] += h[k].d[j];
        }
    }
}
