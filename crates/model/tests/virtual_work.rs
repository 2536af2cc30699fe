//! The cheap projections (the backward pass of `chain`, the central pairs of
//! the USRT's springs and cables, the legs' factored `j_θᵀ`) equal the plain
//! virtual-work sums `Σ Jᵀ f` over full 3×n Jacobians, which are kept here
//! (and only here) as the definition.

use quadtail_model::kin::{add_jt_f, norm};
use quadtail_model::tail::usrt::{DampingLaw, Usrt};
use quadtail_model::tail::TailParams;
use quadtail_model::{Model, Real, TailKind};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// `Σ Jᵀ·loads` of every body plus the USRT's passive loads, all through the
/// points' Jacobians (the formula before the backward pass).
fn id_full_jacobians(model: &Model, q: &[f64], nu: &[f64], nud: &[f64]) -> Vec<f64> {
    let k = model.kinematics(q, nu, nud);
    let mut out = vec![0.0; model.n()];
    for b in model.bodies(&k) {
        b.add_load(model.file.gravity, &mut out);
    }
    if let TailParams::Usrt(u) = &model.file.tail {
        usrt_passive_full(u, &k.tail, &q[6..], &nu[6..], &mut out);
    }
    out
}

fn usrt_passive_full(
    u: &Usrt,
    kin: &quadtail_model::tail::TailKin<f64>,
    q: &[f64],
    qd: &[f64],
    out: &mut [f64],
) {
    let (k, c) = (u.compression_stiffness, u.damping);
    for i in 0..u.joints {
        let (ct, cp) = (2 * i, 2 * i + 1);
        let (th, ph) = (q[ct], q[cp]);
        let (sigma, _, sin2) = Usrt::bending(th, ph);
        let g = [th.sin() * ph.cos(), th.cos() * ph.sin()];
        let ks = k * sigma.x_over_sin(sigma.sin());
        out[6 + ct] += ks * g[0];
        out[6 + cp] += ks * g[1];
        match u.damping_law {
            DampingLaw::Smooth => {
                out[6 + ct] += c * qd[ct];
                out[6 + cp] += c * qd[cp];
            }
            DampingLaw::Paper => {
                let f = (c * (g[0] * qd[ct] + g[1] * qd[cp])).div_or_zero(sin2);
                out[6 + ct] += f * g[0];
                out[6 + cp] += f * g[1];
            }
        }
    }
    let es = &u.extension_springs;
    for (i, (a, b)) in u.spring_anchors(kin).iter().enumerate() {
        let d = b.p - a.p;
        let len = norm(&d);
        let f = d * (es.stiffness[i] * (len - es.rest_length[i]) / len);
        add_jt_f(out, &b.j, &f);
        add_jt_f(out, &a.j, &(-f));
    }
}

/// The cable columns as `−∂(length)/∂ν` through the holes' Jacobians.
fn cables_full(u: &Usrt, kin: &quadtail_model::tail::TailKin<f64>, n: usize) -> Vec<Vec<f64>> {
    (0..u.cables.angles_deg.len())
        .map(|j| {
            let mut col = vec![0.0; n];
            for w in u.cable_holes(kin, j).windows(2) {
                let d = w[1].p - w[0].p;
                let e = d / d.norm();
                add_jt_f(&mut col, &w[0].j, &e);
                add_jt_f(&mut col, &w[1].j, &(-e));
            }
            col
        })
        .collect()
}

fn random_state(model: &Model, rng: &mut ChaCha8Rng) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let n = model.n();
    let mut q = model.initial_q(&vec![0.0; n - 6]);
    for (i, x) in q.iter_mut().enumerate() {
        *x += match i {
            0..=2 => rng.random_range(-0.02..0.02),
            3..=5 => rng.random_range(-0.15..0.15),
            _ => rng.random_range(-0.6..0.6),
        };
    }
    let mut r = || {
        (0..n)
            .map(|_| rng.random_range(-2.0..2.0))
            .collect::<Vec<f64>>()
    };
    let (nu, nud) = (r(), r());
    (q, nu, nud)
}

fn assert_close(what: &str, a: &[f64], b: &[f64], tol: f64) {
    let scale = b.iter().fold(1.0f64, |m, x| m.max(x.abs()));
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            (x - y).abs() <= tol * scale,
            "{what}[{i}]: {x} vs {y} (scale {scale})"
        );
    }
}

#[test]
fn inverse_dynamics_equals_full_jacobian_virtual_work() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for kind in [TailKind::Pendulum, TailKind::R3, TailKind::Usrt] {
        let mut model = Model::builtin(kind);
        for law in [DampingLaw::Smooth, DampingLaw::Paper] {
            if let TailParams::Usrt(u) = &mut model.file.tail {
                u.damping_law = law;
            }
            for _ in 0..50 {
                let (q, nu, nud) = random_state(&model, &mut rng);
                let new = model.inverse_dynamics_twist(&q, &nu, &nud);
                let old = id_full_jacobians(&model, &q, &nu, &nud);
                assert_close(&format!("{kind} ID"), &new, &old, 1e-12);
            }
        }
    }
}

#[test]
fn cable_actuation_equals_full_jacobian_virtual_work() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let model = Model::builtin(TailKind::Usrt);
    let TailParams::Usrt(u) = &model.file.tail else {
        unreachable!()
    };
    let (n, c) = (model.n(), model.n_inputs());
    for _ in 0..50 {
        let (q, _, _) = random_state(&model, &mut rng);
        let z = vec![0.0; n];
        let k = model.kinematics(&q, &z, &z);
        let a = model.actuation_twist(&q);
        for (j, col) in cables_full(u, &k.tail, n).iter().enumerate() {
            let new: Vec<f64> = (0..n).map(|r| a[r * c + 12 + j]).collect();
            assert_close(&format!("cable {j}"), &new, col, 1e-12);
        }
    }
}

#[test]
fn mass_matrix_equals_full_jacobian_sum() {
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    for kind in [TailKind::Pendulum, TailKind::R3, TailKind::Usrt] {
        let model = Model::builtin(kind);
        let n = model.n();
        for _ in 0..30 {
            let (q, _, _) = random_state(&model, &mut rng);
            let z = vec![0.0; n];
            let k = model.kinematics(&q, &z, &z);
            let mut old = vec![0.0; n * n];
            for b in model.bodies(&k) {
                b.add_mass(&mut old, n);
            }
            assert_close(
                &format!("{kind} M"),
                &model.mass_matrix_twist(&q),
                &old,
                1e-12,
            );
        }
    }
}
