//! The generated engine equals the reference to 1e-12 (relative, absolute
//! near zero) for ID, M, bias, actuation and the leg angles, and the
//! generated `forward_system` (twist coordinates) equals `[M | A u − bias]`
//! of the reference, at 10 000 random states per tail and mode and at the
//! singular-looking states: the USRT's straight joints (σ = 0) and the R3's
//! straight tail.

use quadtail::generated::{Generated, GeneratedError};
use quadtail::{Engine, Reference};
use quadtail_model::{BaseMode, Model, TailKind};
use quadtail_tests::{random_state, rng, TAILS};

const STATES: usize = 10_000;
const TOL: f64 = 1e-12;

/// Largest `|g − r| / max(1, |r|)` over the entries.
fn err(g: &[f64], r: &[f64]) -> f64 {
    assert_eq!(g.len(), r.len());
    g.iter()
        .zip(r)
        .map(|(a, b)| (a - b).abs() / b.abs().max(1.0))
        .fold(0.0, f64::max)
}

/// Every quantity of both engines at one state; the worst error.
fn compare(g: &Generated, r: &Reference, q: &[f64], qd: &[f64], qdd: &[f64]) -> f64 {
    let e = [
        err(
            g.inverse_dynamics(q, qd, qdd).as_slice(),
            r.inverse_dynamics(q, qd, qdd).as_slice(),
        ),
        err(g.bias(q, qd).as_slice(), r.bias(q, qd).as_slice()),
        err(g.mass_matrix(q).as_slice(), r.mass_matrix(q).as_slice()),
        err(g.actuation(q).as_slice(), r.actuation(q).as_slice()),
        err(&g.leg_angles(q), &r.leg_angles(q)),
        system_err(g, &r.model, q, qd),
    ];
    e.into_iter().fold(0.0, f64::max)
}

/// The generated `forward_system(q, ν, u)` against the reference's twist-space
/// `[M | A u − ID(q, ν, 0)]`, ν = `qd` and inputs made from it.
fn system_err(g: &Generated, model: &Model, q: &[f64], nu: &[f64]) -> f64 {
    let (n, c) = (model.n(), model.n_inputs());
    let u: Vec<f64> = (0..c).map(|j| 3.0 * nu[j % n] - 0.1 * j as f64).collect();
    let mut got = vec![0.0; n * (n + 1)];
    (g.module().forward_system)(q, nu, &u, &mut got);
    let m = model.mass_matrix_twist(q);
    let a = model.actuation_twist(q);
    let b = model.inverse_dynamics_twist(q, nu, &vec![0.0; n]);
    let want: Vec<f64> = (0..n)
        .flat_map(|r| {
            let f = (0..c).map(|j| a[r * c + j] * u[j]).sum::<f64>() - b[r];
            m[r * n..(r + 1) * n].iter().copied().chain([f])
        })
        .collect();
    err(&got, &want)
}

fn engines(kind: TailKind, mode: BaseMode) -> (Generated, Reference) {
    let model = Model::builtin(kind);
    (
        Generated::new(model.clone(), mode).unwrap(),
        Reference::new(model, mode),
    )
}

fn random_states_agree(kind: TailKind, mode: BaseMode, seed: u64) {
    let (g, r) = engines(kind, mode);
    let mut rand = rng(seed);
    let mut worst = 0.0f64;
    for i in 0..STATES {
        let (q, qd, qdd) = random_state(&r.model, &mut rand);
        let e = compare(&g, &r, &q, &qd, &qdd);
        assert!(
            e <= TOL,
            "{kind} {mode} state {i}: error {e:.2e}\nq = {q:?}\nqd = {qd:?}"
        );
        worst = worst.max(e);
    }
    println!("{kind} {mode}: worst error over {STATES} states {worst:.2e}");
}

#[test]
fn generated_equals_reference_at_random_states_pendulum() {
    for (s, mode) in [BaseMode::Exact, BaseMode::Paper].into_iter().enumerate() {
        random_states_agree(TailKind::Pendulum, mode, 300 + s as u64);
    }
}

#[test]
fn generated_equals_reference_at_random_states_r3() {
    for (s, mode) in [BaseMode::Exact, BaseMode::Paper].into_iter().enumerate() {
        random_states_agree(TailKind::R3, mode, 310 + s as u64);
    }
}

#[test]
fn generated_equals_reference_at_random_states_usrt_exact() {
    random_states_agree(TailKind::Usrt, BaseMode::Exact, 320);
}

#[test]
fn generated_equals_reference_at_random_states_usrt_paper() {
    random_states_agree(TailKind::Usrt, BaseMode::Paper, 321);
}

/// Random states with the tail joints replaced by `joint(k, q)`.
fn special_states_agree(kind: TailKind, seed: u64, joint: impl Fn(usize, f64) -> f64) {
    for mode in [BaseMode::Exact, BaseMode::Paper] {
        let (g, r) = engines(kind, mode);
        let mut rand = rng(seed);
        for i in 0..200 {
            let (mut q, qd, qdd) = random_state(&r.model, &mut rand);
            for (k, x) in q[6..].iter_mut().enumerate() {
                *x = joint(k + i, *x);
            }
            let e = compare(&g, &r, &q, &qd, &qdd);
            assert!(e <= TOL, "{kind} {mode}: error {e:.2e} at q = {q:?}");
        }
    }
}

#[test]
fn generated_equals_reference_near_usrt_sigma_zero() {
    // every joint 0, ±1e-9, or left random, in a pattern that varies per state
    special_states_agree(TailKind::Usrt, 330, |k, x| match k % 5 {
        0 | 1 => 0.0,
        2 => 1e-9,
        3 => -1e-9,
        _ => x,
    });
    special_states_agree(TailKind::Usrt, 331, |_, _| 0.0);
}

#[test]
fn generated_equals_reference_for_the_straight_r3_tail() {
    special_states_agree(TailKind::R3, 340, |_, _| 0.0);
    special_states_agree(TailKind::R3, 341, |k, x| if k % 3 == 0 { x } else { 0.0 });
}

#[test]
fn a_model_without_generated_code_is_a_clear_error() {
    let mut model = Model::builtin(TailKind::Usrt);
    model.file.name = "my_tail".into();
    let e = Generated::new(model.clone(), BaseMode::Exact).unwrap_err();
    assert_eq!(
        e,
        GeneratedError::NoCode {
            name: "my_tail".into()
        }
    );
    assert!(e
        .to_string()
        .contains("add it to generated/models.toml or use --engine reference"));
    model.file.name = "usrt".into();
    model.file.gravity = 9.81;
    let e = Generated::new(model, BaseMode::Exact).unwrap_err();
    assert_eq!(
        e,
        GeneratedError::Stale {
            name: "usrt".into()
        }
    );
}

#[test]
fn every_builtin_model_has_generated_code() {
    for kind in TAILS {
        let model = Model::builtin(kind);
        let g = Generated::new(model.clone(), BaseMode::Exact).unwrap();
        assert_eq!(g.module().n, model.n());
        assert_eq!(g.module().n_inputs, model.n_inputs());
        assert_eq!(g.module().coordinates, model.coordinate_names());
    }
}
