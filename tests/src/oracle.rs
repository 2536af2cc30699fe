//! An independent Lagrangian oracle, written without the model's Jacobians:
//! the kinetic energy `T(q, q̇)` and potential `V(q)` of every body from its
//! positions and orientations only (velocities by finite differences of
//! positions), and the Euler–Lagrange residual `d/dt ∂L/∂q̇ − ∂L/∂q` by
//! finite differences.

use nalgebra::{DMatrix, DVector, Matrix3, Vector3};
use quadtail_model::body::Body;
use quadtail_model::tail::usrt::Usrt;
use quadtail_model::{Model, TailParams};

/// Positions of one body: a rigid body's COM and rotation, or a bar's ends.
enum Pose {
    Rigid {
        mass: f64,
        inertia: Matrix3<f64>,
        com: Vector3<f64>,
        r: Matrix3<f64>,
    },
    Bar {
        mass: f64,
        a: Vector3<f64>,
        b: Vector3<f64>,
    },
}

fn poses(model: &Model, q: &[f64]) -> Vec<Pose> {
    let z = vec![0.0; q.len()];
    let k = model.kinematics(q, &z, &z);
    model
        .bodies(&k)
        .into_iter()
        .map(|b| match b {
            Body::Rigid(b) => Pose::Rigid {
                mass: b.mass,
                inertia: b.inertia,
                com: b.com.p,
                r: b.frame.r,
            },
            Body::Bar(b) => Pose::Bar {
                mass: b.mass,
                a: b.ends[0].p,
                b: b.ends[1].p,
            },
        })
        .collect()
}

/// Potential energy: gravity, and the USRT's springs (compression ½kσ² with
/// `cos σ = cos θ cos φ`, extension ½k(‖AB‖ − L)² from the anchor positions).
pub fn potential(model: &Model, q: &[f64]) -> f64 {
    let g = model.file.gravity;
    let mut v: f64 = poses(model, q)
        .iter()
        .map(|p| match p {
            Pose::Rigid { mass, com, .. } => mass * g * com.z,
            Pose::Bar { mass, a, b } => mass * g * 0.5 * (a.z + b.z),
        })
        .sum();
    if let TailParams::Usrt(u) = &model.file.tail {
        v += usrt_springs(model, u, q);
    }
    v
}

fn usrt_springs(model: &Model, u: &Usrt, q: &[f64]) -> f64 {
    let mut v = 0.0;
    for i in 0..u.joints {
        let (th, ph) = (q[6 + 2 * i], q[7 + 2 * i]);
        let sigma = (th.cos() * ph.cos()).clamp(-1.0, 1.0).acos();
        v += 0.5 * u.compression_stiffness * sigma * sigma;
    }
    let z = vec![0.0; q.len()];
    let k = model.kinematics(q, &z, &z);
    for (i, (a, b)) in u.spring_anchors(&k.tail).iter().enumerate() {
        let ext = (b.p - a.p).norm() - u.extension_springs.rest_length[i];
        v += 0.5 * u.extension_springs.stiffness[i] * ext * ext;
    }
    v
}

/// 4th-order central difference of `f` along `dir` at `x`.
fn diff<F: Fn(&[f64]) -> DVector<f64>>(f: &F, x: &[f64], dir: &[f64], h: f64) -> DVector<f64> {
    let at = |s: f64| {
        let y: Vec<f64> = x.iter().zip(dir).map(|(a, d)| a + s * h * d).collect();
        f(&y)
    };
    (at(-2.0) - at(2.0) + (at(1.0) - at(-1.0)) * 8.0) / (12.0 * h)
}

fn unit(n: usize, k: usize) -> Vec<f64> {
    let mut e = vec![0.0; n];
    e[k] = 1.0;
    e
}

/// Mass matrix from finite-difference Jacobians of positions: `T = ½ q̇ᵀ M q̇`.
pub fn mass_matrix(model: &Model, q: &[f64]) -> DMatrix<f64> {
    let n = q.len();
    let flat = |x: &[f64]| {
        let mut v = Vec::new();
        for p in poses(model, x) {
            match p {
                Pose::Rigid { com, r, .. } => {
                    v.extend(com.iter());
                    v.extend(r.iter());
                }
                Pose::Bar { a, b, .. } => {
                    v.extend(a.iter());
                    v.extend(b.iter());
                }
            }
        }
        DVector::from_vec(v)
    };
    let h: f64 = std::env::var("ORACLE_H1")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1e-4);
    let cols: Vec<DVector<f64>> = (0..n).map(|k| diff(&flat, q, &unit(n, k), h)).collect();
    let here = poses(model, q);
    let mut m = DMatrix::zeros(n, n);
    let mut off = 0;
    for p in &here {
        match p {
            Pose::Rigid {
                mass, inertia, r, ..
            } => {
                let jc: Vec<Vector3<f64>> = cols
                    .iter()
                    .map(|c| c.fixed_rows::<3>(off).into_owned())
                    .collect();
                // ω̃ = Ṙ Rᵀ
                let jw: Vec<Vector3<f64>> = cols
                    .iter()
                    .map(|c| {
                        let dr = Matrix3::from_column_slice(c.rows(off + 3, 9).as_slice());
                        let w = dr * r.transpose();
                        Vector3::new(
                            w[(2, 1)] - w[(1, 2)],
                            w[(0, 2)] - w[(2, 0)],
                            w[(1, 0)] - w[(0, 1)],
                        ) * 0.5
                    })
                    .collect();
                let iw = r * inertia * r.transpose();
                for a in 0..n {
                    for b in 0..n {
                        m[(a, b)] += mass * jc[a].dot(&jc[b]) + jw[a].dot(&(iw * jw[b]));
                    }
                }
                off += 12;
            }
            Pose::Bar { mass, .. } => {
                let ja: Vec<Vector3<f64>> = cols
                    .iter()
                    .map(|c| c.fixed_rows::<3>(off).into_owned())
                    .collect();
                let jb: Vec<Vector3<f64>> = cols
                    .iter()
                    .map(|c| c.fixed_rows::<3>(off + 3).into_owned())
                    .collect();
                // T = m/6 (v_a² + v_a·v_b + v_b²)
                for a in 0..n {
                    for b in 0..n {
                        m[(a, b)] += mass / 6.0
                            * (2.0 * ja[a].dot(&ja[b])
                                + 2.0 * jb[a].dot(&jb[b])
                                + ja[a].dot(&jb[b])
                                + jb[a].dot(&ja[b]));
                    }
                }
                off += 6;
            }
        }
    }
    m
}

/// `d/dt ∂L/∂q̇ − ∂L/∂q` at (q, q̇, q̈) with `L = ½ q̇ᵀ M(q) q̇ − V(q)`.
pub fn euler_lagrange(model: &Model, q: &[f64], qd: &[f64], qdd: &[f64]) -> DVector<f64> {
    let n = q.len();
    let qdv = DVector::from_column_slice(qd);
    let m = mass_matrix(model, q);
    let h: f64 = std::env::var("ORACLE_H")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(2e-4);
    let mflat = |x: &[f64]| {
        let m = mass_matrix(model, x);
        DVector::from_column_slice(m.as_slice())
    };
    // d/dt (M q̇) = M q̈ + Ṁ q̇, Ṁ along q̇
    let mdot = DMatrix::from_column_slice(n, n, diff(&mflat, q, qd, h).as_slice());
    let mut r = &m * DVector::from_column_slice(qdd) + mdot * &qdv;
    let lag = |x: &[f64]| {
        let m = mass_matrix(model, x);
        DVector::from_element(1, 0.5 * qdv.dot(&(m * &qdv)) - potential(model, x))
    };
    for k in 0..n {
        r[k] -= diff(&lag, q, &unit(n, k), h)[0];
    }
    r
}
