//! Dense solves on any [`Real`], branch-free (no pivoting, no tests on
//! values) so that the generator traces them into straight-line code. Each
//! returns its pivots: the caller decides whether the matrix was fit to
//! solve (positive definite, of full rank).

use crate::Real;

/// Solves `a x = b` for the symmetric `a` (n × n, row-major, the lower
/// triangle read) by `a = L D Lᵀ`, L unit lower triangular. Returns `x` and
/// the pivots D: all positive iff `a` is positive definite.
pub fn ldlt_solve<S: Real>(a: &[S], n: usize, b: &[S]) -> (Vec<S>, Vec<S>) {
    let mut l = vec![S::zero(); n * n];
    let mut d = vec![S::zero(); n];
    let mut inv = vec![S::zero(); n];
    for j in 0..n {
        // w_k = L_jk D_k, shared by row j's pivot and column j below it
        let w: Vec<S> = (0..j).map(|k| l[j * n + k] * d[k]).collect();
        d[j] = (0..j).fold(a[j * n + j], |s, k| s - w[k] * l[j * n + k]);
        inv[j] = S::one() / d[j];
        for i in j + 1..n {
            let s = (0..j).fold(a[i * n + j], |s, k| s - l[i * n + k] * w[k]);
            l[i * n + j] = s * inv[j];
        }
    }
    // L y = b, then Lᵀ x = D⁻¹ y
    let mut x = b.to_vec();
    for i in 0..n {
        x[i] = (0..i).fold(x[i], |s, k| s - l[i * n + k] * x[k]);
    }
    for i in (0..n).rev() {
        x[i] = (i + 1..n).fold(x[i] * inv[i], |s, k| s - l[k * n + i] * x[k]);
    }
    (x, d)
}

/// The minimum-norm solution of `a x = b` for `a` of r rows and c ≥ r
/// columns (row-major) of full row rank: `x = a⁺ b = Q R⁻ᵀ b` from `aᵀ = Q R`
/// by modified Gram–Schmidt on the rows of `a`. Returns `x` and the
/// diagonal of R: the rows' lengths orthogonal to the rows before them,
/// which vanish (relative to the largest) where `a` loses rank.
pub fn min_norm_solve<S: Real>(a: &[S], rows: usize, cols: usize, b: &[S]) -> (Vec<S>, Vec<S>) {
    // the rows of Q (orthonormal), and R's upper triangle
    let mut q: Vec<Vec<S>> = Vec::with_capacity(rows);
    let mut r = vec![S::zero(); rows * rows];
    for i in 0..rows {
        let mut v = a[i * cols..(i + 1) * cols].to_vec();
        for (k, qk) in q.iter().enumerate() {
            let dot = dot(qk, &v);
            r[k * rows + i] = dot;
            for (vj, qj) in v.iter_mut().zip(qk) {
                *vj -= dot * *qj;
            }
        }
        let len = dot(&v, &v).sqrt();
        r[i * rows + i] = len;
        let inv = S::one() / len;
        q.push(v.into_iter().map(|x| x * inv).collect());
    }
    // Rᵀ z = b (forward), x = Qᵀ z (the rows of Q combined)
    let mut z = b.to_vec();
    for i in 0..rows {
        z[i] = (0..i).fold(z[i], |s, k| s - r[k * rows + i] * z[k]) / r[i * rows + i];
    }
    let x = (0..cols)
        .map(|j| (0..rows).fold(S::zero(), |s, k| s + q[k][j] * z[k]))
        .collect();
    let diag = (0..rows).map(|i| r[i * rows + i]).collect();
    (x, diag)
}

fn dot<S: Real>(a: &[S], b: &[S]) -> S {
    a.iter().zip(b).fold(S::zero(), |s, (x, y)| s + *x * *y)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ldlt_solves_and_its_pivots_tell_definiteness() {
        let a = [4.0, 2.0, 0.4, 2.0, 5.0, 1.0, 0.4, 1.0, 3.0];
        let b = [1.0, -2.0, 0.5];
        let (x, d) = ldlt_solve(&a, 3, &b);
        for i in 0..3 {
            let ax: f64 = (0..3).map(|k| a[i * 3 + k] * x[k]).sum();
            assert!((ax - b[i]).abs() < 1e-14, "row {i}: {ax} against {}", b[i]);
        }
        assert!(d.iter().all(|&p| p > 0.0), "{d:?}");
        let indefinite = [1.0, 2.0, 2.0, 1.0];
        let (_, d) = ldlt_solve(&indefinite, 2, &[1.0, 1.0]);
        assert!(d[1] < 0.0, "{d:?}");
    }

    #[test]
    fn min_norm_solves_with_the_least_norm_and_sees_a_lost_rank() {
        // two rows, three columns: x = aᵀ (a aᵀ)⁻¹ b
        let a = [1.0, 2.0, 0.0, 0.0, 1.0, 1.0];
        let b = [3.0, -1.0];
        let (x, r) = min_norm_solve(&a, 2, 3, &b);
        let g = [5.0, 2.0, 2.0, 2.0]; // a aᵀ
        let det = g[0] * g[3] - g[1] * g[2];
        let y = [
            (g[3] * b[0] - g[1] * b[1]) / det,
            (g[0] * b[1] - g[2] * b[0]) / det,
        ];
        let want = [y[0], 2.0 * y[0] + y[1], y[1]];
        for j in 0..3 {
            assert!((x[j] - want[j]).abs() < 1e-14, "{x:?} against {want:?}");
        }
        assert!(r.iter().all(|v| *v > 0.5), "{r:?}");
        let dependent = [1.0, 2.0, 0.0, 2.0, 4.0, 0.0];
        let (_, r) = min_norm_solve(&dependent, 2, 3, &b);
        assert!(r[1].abs() < 1e-15 * r[0], "{r:?}");
    }
}
