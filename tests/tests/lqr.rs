//! LQR about the static pose (`quadtail::lqr`, docs/controllers.md): the
//! CARE's residual, the linearized closed loop's eigenvalues, and the
//! nonlinear closed loop from a perturbed pose against the open loop (the
//! static inputs held), for the PT and the USRT; and why the gain acts on
//! every input.

use nalgebra::DMatrix;
use quadtail::generated::EngineKind;
use quadtail::lqr::{
    care_residual, max_real_eigenvalue, response, stabilizability_margin, Channels, Equilibrium,
    LqrError, StaticLqr, Weights,
};
use quadtail::sim::{sample_times, Constant};
use quadtail::Engine;
use quadtail_model::{BaseMode, Model, TailKind};

/// The example's USRT cable pretension (N).
const PRETENSION: f64 = 30.0;

fn engine(tail: TailKind) -> Box<dyn Engine + Send + Sync> {
    EngineKind::Generated
        .build(Model::builtin(tail), BaseMode::Exact)
        .unwrap()
}

/// The static pose of `examples/lqr_tail.rs`: PT held at its initial pose,
/// the USRT's tail at rest under pretensioned cables.
fn pose(e: &dyn Engine) -> Equilibrium {
    let model = e.model();
    let q = model.initial_q(&vec![0.0; model.n() - 6]);
    if model.tail().kind() == TailKind::Usrt {
        Equilibrium::tail_at_rest(e, &q, &vec![PRETENSION; model.n_inputs() - 12]).unwrap()
    } else {
        Equilibrium::held(e, &q).unwrap()
    }
}

fn design(e: &dyn Engine, channels: Channels) -> Result<(StaticLqr, Weights), LqrError> {
    let w = Weights::standard(e.model(), channels);
    StaticLqr::design(e, &pose(e), channels, &w).map(|l| (l, w))
}

/// Torso pitched 2° and rolled 3°, the tail's first two coordinates ±10°.
fn perturbed(q0: &[f64]) -> Vec<f64> {
    let mut q = q0.to_vec();
    q[3] += 2f64.to_radians();
    q[4] += 3f64.to_radians();
    q[6] += 10f64.to_radians();
    q[7] -= 10f64.to_radians();
    q
}

#[test]
fn the_care_residual_is_round_off_about_the_static_pose() {
    for tail in [TailKind::Pendulum, TailKind::Usrt] {
        let e = engine(tail);
        let (l, _) = design(e.as_ref(), Channels::All).unwrap();
        let res = care_residual(&l.a, &l.b_driven(), &l.q, &l.r, &l.p);
        assert!(res < 1e-10, "{tail}: relative residual {res:e}");
        // P is the stabilizing solution: symmetric, positive definite (Q ≻ 0)
        assert!(
            (&l.p - l.p.transpose()).amax() <= 1e-9 * l.p.amax(),
            "{tail}"
        );
        assert!(
            l.p.clone().cholesky().is_some(),
            "{tail}: P is not positive definite"
        );
    }
}

#[test]
fn the_linearized_closed_loop_is_stable_where_the_open_loop_is_not() {
    for tail in [TailKind::Pendulum, TailKind::Usrt] {
        let e = engine(tail);
        let (l, _) = design(e.as_ref(), Channels::All).unwrap();
        let open = max_real_eigenvalue(&l.a).unwrap();
        let closed = max_real_eigenvalue(&l.closed_loop()).unwrap();
        // the stance under constant leg torques: +9.7 to +10.2 1/s
        assert!(open > 5.0, "{tail}: open loop's largest real part {open}");
        // measured −9.7 (PT), −4.0 (USRT)
        assert!(
            closed < -1.0,
            "{tail}: closed loop's largest real part {closed}"
        );
    }
}

/// The nonlinear closed loop from the perturbation returns to the pose: its
/// error `‖(x − x₀)/x_max‖` shrinks `factor`-fold within 2 s (measured
/// ÷3·10⁸ for the PT, ÷1.3·10⁴ for the USRT); the open loop from the same
/// state does not: it leaves the legs' workspace (a knee straight, at
/// 0.28–0.29 s) or ends farther than it started.
fn closed_loop_converges_and_open_loop_does_not(tail: TailKind, factor: f64) {
    let e = engine(tail);
    let (l, w) = design(e.as_ref(), Channels::All).unwrap();
    let q0: Vec<f64> = l.x0.as_slice()[..e.model().n()].to_vec();
    let qs = perturbed(&q0);
    let times = sample_times(2.0, 0.25);
    let mut law = l.law();
    let closed = response(e.as_ref(), &l.x0, &w.state, &qs, &mut law, &times);
    assert!(closed.failure.is_none(), "{tail}: {:?}", closed.failure);
    let (t, last) = closed.last();
    assert_eq!(t, 2.0);
    assert!(
        last * factor <= closed.error[0],
        "{tail}: error {} → {last} in 2 s",
        closed.error[0]
    );
    // it decays: every sample from 0.5 s on is below the start
    assert!(closed.error[2..].iter().all(|x| *x < 0.5 * closed.error[0]));
    let mut hold = Constant(l.u0.as_slice().to_vec());
    let open = response(e.as_ref(), &l.x0, &w.state, &qs, &mut hold, &times);
    let (_, open_last) = open.last();
    assert!(
        open.failure.is_some() || open_last > closed.error[0],
        "{tail}: the open loop ended at {open_last}"
    );
    assert!(
        open_last > 1e3 * last,
        "{tail}: open {open_last}, closed {last}"
    );
}

#[test]
fn the_pt_closed_loop_converges_and_its_open_loop_does_not() {
    closed_loop_converges_and_open_loop_does_not(TailKind::Pendulum, 1e6);
}

#[test]
fn the_usrt_closed_loop_converges_and_its_open_loop_does_not() {
    closed_loop_converges_and_open_loop_does_not(TailKind::Usrt, 1e3);
}

/// Why the gain acts on legs and tail: the tail alone can barely move the
/// stance's unstable modes, and the legs cannot move the PT's own tail
/// modes at all (nothing but the tail joint's torque enters its row).
#[test]
fn neither_the_tail_nor_the_pt_legs_alone_can_stabilize() {
    let margin = |tail: TailKind, channels: Channels| {
        let e = engine(tail);
        let (a, b) = StaticLqr::linearize(e.as_ref(), &pose(e.as_ref())).unwrap();
        let idx = channels.indices(e.model().n_inputs());
        let b_c = DMatrix::from_fn(b.nrows(), idx.len(), |i, j| b[(i, idx[j])]);
        stabilizability_margin(&a, &b_c).unwrap()
    };
    // measured 2.7e-6 (PT) and 2.1e-12 (USRT), against 1 for a perfectly
    // actuated mode
    let (pt_tail, usrt_tail) = (
        margin(TailKind::Pendulum, Channels::Tail),
        margin(TailKind::Usrt, Channels::Tail),
    );
    let (pt_legs, pt_all) = (
        margin(TailKind::Pendulum, Channels::Legs),
        margin(TailKind::Pendulum, Channels::All),
    );
    assert!(
        pt_tail < 1e-4 && usrt_tail < 1e-4,
        "{pt_tail:e} {usrt_tail:e}"
    );
    assert!(pt_legs < 1e-12, "{pt_legs:e}");
    // with both, every mode that must move can
    assert!(pt_all > 1e-4, "{pt_all:e}");
    let e = engine(TailKind::Pendulum);
    assert!(matches!(
        design(e.as_ref(), Channels::Legs),
        Err(LqrError::NoSolution(_))
    ));
}

/// The USRT's initial pose with slack cables is no rest (the tail sags):
/// the design refuses it rather than regulate toward it.
#[test]
fn a_pose_that_is_not_static_is_refused() {
    let e = engine(TailKind::Usrt);
    let model = e.model();
    let q = model.initial_q(&vec![0.0; model.n() - 6]);
    let eq = Equilibrium::held(e.as_ref(), &q).unwrap();
    let w = Weights::standard(model, Channels::All);
    let r = StaticLqr::design(e.as_ref(), &eq, Channels::All, &w);
    assert!(matches!(r, Err(LqrError::NotStatic(_))), "{r:?}");
    // and bad weights are an error, not a panic
    let mut bad = w.clone();
    bad.state[0] = f64::NAN;
    let eq = pose(e.as_ref());
    assert!(matches!(
        StaticLqr::design(e.as_ref(), &eq, Channels::All, &bad),
        Err(LqrError::Shape(_))
    ));
    bad.state.pop();
    assert!(StaticLqr::design(e.as_ref(), &eq, Channels::All, &bad).is_err());
}
