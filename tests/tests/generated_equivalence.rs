//! The generated engine equals the reference to 1e-12 (relative, absolute
//! near zero) for ID, M, bias, actuation and the leg angles, and the
//! generated `forward_system` (twist coordinates) equals `[M | A u − bias]`
//! of the reference, at 10 000 random states per tail and mode and at the
//! singular-looking states: the USRT's straight joints (σ = 0) and the R3's
//! straight tail.

use quadtail::generated::{Flavour, Generated, GeneratedError};
use quadtail::{Engine, Reference};
use quadtail_model::{BaseMode, Model, TailKind, TailParams};
use quadtail_tests::{engines_err, random_state, rng, system_err, TAILS};

const STATES: usize = 10_000;
const TOL: f64 = 1e-12;

/// Every quantity of both engines at one state; the worst error.
fn compare(g: &Generated, r: &Reference, q: &[f64], qd: &[f64], qdd: &[f64]) -> f64 {
    let sys = system_err(g.module().forward_system, &r.model, q, qd);
    engines_err(g, r, q, qd, qdd).max(sys)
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

/// The USRT with four joints: a topology no shipped module has.
fn usrt4(name: &str) -> Model {
    let mut model = Model::builtin(TailKind::Usrt);
    model.file.name = name.into();
    let TailParams::Usrt(t) = &mut model.file.tail else {
        unreachable!()
    };
    t.joints = 4;
    t.extension_springs.stiffness.truncate(4);
    t.extension_springs.rest_length.truncate(4);
    t.cables.end_link = vec![2, 2, 2, 4, 4, 4];
    model
}

#[test]
fn a_topology_without_generated_code_is_a_clear_error() {
    let e = Generated::new(usrt4("my_tail"), BaseMode::Exact).unwrap_err();
    assert_eq!(
        e,
        GeneratedError::NoCode {
            name: "my_tail".into()
        }
    );
    assert!(e
        .to_string()
        .contains("add it to generated/models.toml or use --engine reference"));
    let e = Generated::new(usrt4("usrt"), BaseMode::Exact).unwrap_err();
    assert_eq!(
        e,
        GeneratedError::Stale {
            name: "usrt".into()
        }
    );
    assert!(e.to_string().contains("another topology"), "{e}");
}

#[test]
fn the_runtime_picks_folded_code_for_its_file_and_parametric_code_for_new_parameters() {
    for kind in TAILS {
        let model = Model::builtin(kind);
        let g = Generated::new(model.clone(), BaseMode::Exact).unwrap();
        assert_eq!((g.flavour(), g.name()), (Flavour::Folded, "generated"));
        // the initial pose and the controller are not traced
        let mut moved = model.clone();
        moved.file.quadruped.initial_position[0] += 0.01;
        moved.file.control = None;
        assert_eq!(
            Generated::new(moved, BaseMode::Exact).unwrap().flavour(),
            Flavour::Folded
        );
        let mut heavier = model.clone();
        heavier.file.gravity = 9.0;
        let mut renamed = model.clone();
        renamed.file.name = "mine".into();
        for m in [heavier, renamed] {
            let g = Generated::new(m, BaseMode::Paper).unwrap();
            assert_eq!(
                (g.flavour(), g.name()),
                (Flavour::Parametric, "generated-parametric")
            );
            assert_eq!(g.module().name, model.name());
        }
    }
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
