//! The generated controller functions (q-space, exact base, the shipped
//! models): the q-space ID, M, bias and actuation equal the model's to
//! 1e-12; `forward_dynamics` solves Eq. 79 to round-off; the minimum-norm
//! inputs equal the statics' SVD solution; the task-space points equal the
//! model's, whose Jacobians and `J̇ q̇` match central differences; and the
//! checked forms refuse what they cannot solve.

use nalgebra::DVector;
use quadtail::statics::{min_norm, static_inputs};
use quadtail::{Engine, Reference};
use quadtail_generated as g;
use quadtail_model::controller::TASK_POINTS;
use quadtail_model::{BaseMode, Model, TailKind};
use quadtail_tests::{random_state, rel_err, rng, TAILS};

const MODE: BaseMode = BaseMode::Exact;
const STATES: usize = 1000;

/// The slice forms of one model's controller functions.
struct Fns {
    id: fn(&[f64], &[f64], &[f64], &mut [f64]),
    m: fn(&[f64], &mut [f64]),
    bias: fn(&[f64], &[f64], &mut [f64]),
    act: fn(&[f64], &mut [f64]),
    fd: fn(&[f64], &[f64], &[f64], &mut [f64]),
    min_norm: fn(&[f64], &[f64], &[f64], &mut [f64]),
    legs: fn(&[f64], &[f64], &[f64], &[f64], &mut [f64]),
    hybrid: fn(&[f64], &[f64], &[f64], &[f64], &mut [f64]),
    task: fn(&[f64], &[f64], &mut [f64]),
}

macro_rules! fns {
    ($m:ident) => {
        Fns {
            id: g::$m::inverse_dynamics_q_slice,
            m: g::$m::mass_matrix_q_slice,
            bias: g::$m::bias_q_slice,
            act: g::$m::actuation_q_slice,
            fd: g::$m::forward_dynamics_unchecked_slice,
            min_norm: g::$m::min_norm_actuation_unchecked_slice,
            legs: g::$m::min_norm_leg_torques_unchecked_slice,
            hybrid: g::$m::hybrid_dynamics_unchecked_slice,
            task: g::$m::task_space_slice,
        }
    };
}

fn fns(kind: TailKind) -> Fns {
    match kind {
        TailKind::Pendulum => fns!(pendulum),
        TailKind::R3 => fns!(r3),
        TailKind::Usrt => fns!(usrt),
    }
}

fn inputs(model: &Model, qd: &[f64]) -> Vec<f64> {
    let (n, c) = (model.n(), model.n_inputs());
    (0..c).map(|j| 3.0 * qd[j % n] - 0.1 * j as f64).collect()
}

#[test]
fn the_q_space_functions_equal_the_models() {
    for kind in TAILS {
        let model = Model::builtin(kind);
        let (n, c) = (model.n(), model.n_inputs());
        let f = fns(kind);
        let mut rand = rng(700 + kind as u64);
        let mut worst = 0.0f64;
        for _ in 0..STATES {
            let (q, qd, qdd) = random_state(&model, &mut rand);
            let (mut id, mut m, mut b, mut a) = (
                vec![0.0; n],
                vec![0.0; n * n],
                vec![0.0; n],
                vec![0.0; n * c],
            );
            (f.id)(&q, &qd, &qdd, &mut id);
            (f.m)(&q, &mut m);
            (f.bias)(&q, &qd, &mut b);
            (f.act)(&q, &mut a);
            let e = [
                rel_err(&id, &model.inverse_dynamics(MODE, &q, &qd, &qdd)),
                rel_err(&m, &model.mass_matrix(MODE, &q)),
                rel_err(&b, &model.inverse_dynamics(MODE, &q, &qd, &vec![0.0; n])),
                rel_err(&a, &model.actuation(MODE, &q)),
            ]
            .into_iter()
            .fold(0.0, f64::max);
            assert!(e <= 1e-12, "{kind}: error {e:.2e} at q = {q:?}");
            worst = worst.max(e);
        }
        println!("{kind}: q-space ID, M, bias, A worst {worst:.2e}");
    }
}

/// The residual `M q̈ + bias − A u` of the reference engine's q-space terms
/// at the generated `q̈`, relative to the terms' sizes: the solve's
/// round-off whatever M's condition.
#[test]
fn forward_dynamics_solves_eq_79() {
    for kind in TAILS {
        let model = Model::builtin(kind);
        let r = Reference::new(model.clone(), MODE);
        let n = model.n();
        let f = fns(kind);
        let mut rand = rng(710 + kind as u64);
        let mut worst = 0.0f64;
        for _ in 0..STATES {
            let (q, qd, _) = random_state(&model, &mut rand);
            let u = inputs(&model, &qd);
            let mut out = vec![0.0; 2 * n];
            (f.fd)(&q, &qd, &u, &mut out);
            let (qdd, pivots) = out.split_at(n);
            assert!(pivots.iter().all(|d| *d > 0.0), "{kind}: pivots {pivots:?}");
            let (m, b) = (r.mass_matrix(&q), r.bias(&q, &qd));
            let au = r.actuation(&q) * DVector::from_column_slice(&u);
            let x = DVector::from_column_slice(qdd);
            let res = &m * &x + &b - &au;
            let scale = m.amax() * x.amax() + b.amax() + au.amax();
            let e = res.amax() / scale;
            assert!(e <= 1e-14, "{kind}: residual {e:.2e} at q = {q:?}");
            worst = worst.max(e);
            // and the same q̈ as the reference engine's, to its conditioning
            let mut want = vec![0.0; n];
            r.forward_dynamics(&q, &qd, &u, &mut want).unwrap();
            let diff = &m * (x - DVector::from_vec(want));
            assert!(
                diff.amax() / scale <= 1e-13,
                "{kind}: against the reference"
            );
        }
        println!("{kind}: forward dynamics relative residual worst {worst:.2e}");
    }
}

/// Where A has full row rank (the PT, the R3) the inputs are the statics'
/// SVD minimum-norm solution for the same ID; the USRT's six cables cannot
/// give its twelve tail accelerations, so it is refused, and its legs'
/// torques at rest are its static inputs.
#[test]
fn min_norm_inputs_are_the_pseudo_inverses() {
    for kind in TAILS {
        let model = Model::builtin(kind);
        let r = Reference::new(model.clone(), MODE);
        let (n, c) = (model.n(), model.n_inputs());
        let f = fns(kind);
        let mut rand = rng(720 + kind as u64);
        let mut worst = 0.0f64;
        for _ in 0..200 {
            let (q, qd, qdd) = random_state(&model, &mut rand);
            let mut out = vec![0.0; c + n];
            (f.min_norm)(&q, &qd, &qdd, &mut out);
            let (u, diag) = out.split_at(c);
            let full = quadtail_generated::check_rank(diag);
            if kind == TailKind::Usrt {
                assert!(
                    matches!(
                        full,
                        Err(quadtail_generated::SolveError::RankDeficient { .. })
                    ),
                    "{full:?}"
                );
            } else {
                full.unwrap();
                let want = min_norm(&r.actuation(&q), &r.inverse_dynamics(&q, &qd, &qdd)).unwrap();
                let e = rel_err(u, want.as_slice());
                assert!(e <= 1e-12, "{kind}: {e:.2e} against the SVD's");
                worst = worst.max(e);
            }
            // the legs for the torso rows, the tail's inputs given
            let ut: Vec<f64> = (12..c).map(|j| 0.3 * j as f64 - 2.0).collect();
            let mut legs = vec![0.0; 18];
            (f.legs)(&q, &qd, &qdd, &ut, &mut legs);
            quadtail_generated::check_rank(&legs[12..]).unwrap();
            let mut all = legs[..12].to_vec();
            all.extend(&ut);
            let a = r.actuation(&q);
            let tau = r.inverse_dynamics(&q, &qd, &qdd);
            let res = (&a * DVector::from_vec(all)).rows(0, 6) - tau.rows(0, 6);
            assert!(
                res.amax() <= 1e-12 * tau.amax().max(1.0),
                "{kind}: torso rows {res}"
            );
        }
        if kind != TailKind::Usrt {
            println!("{kind}: min-norm inputs against the SVD worst {worst:.2e}");
        }
        let q = model.initial_q(&vec![0.0; n - 6]);
        let z = vec![0.0; n];
        let mut legs = vec![0.0; 18];
        (f.legs)(&q, &z, &z, &vec![0.0; c - 12], &mut legs);
        let st = static_inputs(&r, &q).unwrap();
        if kind == TailKind::Usrt {
            let e = rel_err(&legs[..12], &st.as_slice()[..12]);
            assert!(e <= 1e-12, "USRT legs at rest {e:.2e} from the statics'");
        }
    }
}

/// Hybrid dynamics: the leg torques it gives, with the tail's inputs, make
/// Eq. 79's accelerations the torso's given ones and the tail's it returns
/// (the reference engine's residual at them, relative to the terms' sizes).
#[test]
fn hybrid_dynamics_gives_the_torsos_accelerations() {
    for kind in TAILS {
        let model = Model::builtin(kind);
        let r = Reference::new(model.clone(), MODE);
        let (n, c) = (model.n(), model.n_inputs());
        let f = fns(kind);
        let mut rand = rng(770 + kind as u64);
        let mut worst = 0.0f64;
        for _ in 0..200 {
            let (q, qd, qdd) = random_state(&model, &mut rand);
            let ut: Vec<f64> = (12..c).map(|j| 0.3 * j as f64 - 2.0).collect();
            let mut out = vec![0.0; 12 + 2 * (n - 6) + 6];
            (f.hybrid)(&q, &qd, &qdd[..6], &ut, &mut out);
            quadtail_generated::check_pivots(&out[n + 6..2 * n]).unwrap();
            quadtail_generated::check_rank(&out[2 * n..]).unwrap();
            let mut u = out[..12].to_vec();
            u.extend(&ut);
            let mut x = qdd[..6].to_vec();
            x.extend(&out[12..n + 6]);
            let (m, b) = (r.mass_matrix(&q), r.bias(&q, &qd));
            let au = r.actuation(&q) * DVector::from_vec(u);
            let x = DVector::from_vec(x);
            let res = &m * &x + &b - &au;
            let e = res.amax() / (m.amax() * x.amax() + b.amax() + au.amax());
            assert!(e <= 1e-14, "{kind}: residual {e:.2e} at q = {q:?}");
            worst = worst.max(e);
        }
        println!("{kind}: hybrid dynamics relative residual worst {worst:.2e}");
    }
}

/// The model's task-space points at `(q, q̇)`.
fn points(model: &Model, q: &[f64], qd: &[f64]) -> Vec<quadtail_model::controller::TaskPoint<f64>> {
    model.task_space(MODE, q, qd)
}

#[test]
fn task_space_points_equal_the_models_and_their_derivatives() {
    for kind in TAILS {
        let model = Model::builtin(kind);
        let n = model.n();
        let f = fns(kind);
        let mut rand = rng(730 + kind as u64);
        let (mut worst_j, mut worst_jd) = (0.0f64, 0.0f64);
        for _ in 0..100 {
            let (q, qd, _) = random_state(&model, &mut rand);
            let p = points(&model, &q, &qd);
            assert_eq!(p.len(), TASK_POINTS.len());
            let mut rows = vec![0.0; 3 * p.len() * (n + 2)];
            (f.task)(&q, &qd, &mut rows);
            let want: Vec<f64> = (p.iter())
                .flat_map(|t| {
                    (0..3).flat_map(move |r| {
                        std::iter::once(t.x[r])
                            .chain(t.j[r * n..(r + 1) * n].iter().copied())
                            .chain([t.jdqd[r]])
                    })
                })
                .collect();
            let e = rel_err(&rows, &want);
            assert!(e <= 1e-12, "{kind}: generated against the model {e:.2e}");
            // the model's points: ẋ = J q̇ and d/dt (J q̇) at q̈ = 0, by central
            // differences along q(t) = q + t q̇
            let h = 1e-6;
            let along =
                |s: f64| -> Vec<f64> { q.iter().zip(&qd).map(|(a, b)| a + s * b).collect() };
            let (pp, pm) = (
                points(&model, &along(h), &qd),
                points(&model, &along(-h), &qd),
            );
            for (k, name) in TASK_POINTS.iter().enumerate() {
                let jqd = |t: &quadtail_model::controller::TaskPoint<f64>| -> Vec<f64> {
                    (0..3)
                        .map(|r| (0..n).map(|c| t.j[r * n + c] * qd[c]).sum())
                        .collect()
                };
                let v = jqd(&p[k]);
                let scale = 1.0 + v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
                if *name != "torso_rotation" {
                    let fd: Vec<f64> = (0..3)
                        .map(|r| (pp[k].x[r] - pm[k].x[r]) / (2.0 * h))
                        .collect();
                    let e = rel_err(&v, &fd) / scale;
                    assert!(e <= 1e-9, "{kind} {name}: J q̇ against differences {e:.2e}");
                    worst_j = worst_j.max(e);
                }
                let (vp, vm) = (jqd(&pp[k]), jqd(&pm[k]));
                let fd: Vec<f64> = (0..3).map(|r| (vp[r] - vm[r]) / (2.0 * h)).collect();
                let jd: Vec<f64> = p[k].jdqd.iter().copied().collect();
                let e = rel_err(&jd, &fd) / (1.0 + scale * scale);
                assert!(e <= 1e-8, "{kind} {name}: J̇ q̇ against differences {e:.2e}");
                worst_jd = worst_jd.max(e);
            }
            // the tail's COM and tip are the model's own
            let tp = model.tail_points(&q);
            let com = p[TASK_POINTS.iter().position(|s| *s == "tail_com").unwrap()].x;
            assert!((com - tp.com).amax() <= 1e-13, "{kind}: tail COM");
            let tip = p[TASK_POINTS.iter().position(|s| *s == "tail_tip").unwrap()].x;
            assert!(
                (tip - tp.points.last().unwrap()).amax() <= 1e-13,
                "{kind}: tail tip"
            );
        }
        println!("{kind}: task space, J q̇ worst {worst_j:.2e}, J̇ q̇ worst {worst_jd:.2e}");
    }
}

/// The checked forms: a result for a valid state, an error value (no
/// panic, no NaN) for a NaN state, and the pivot and rank checks' verdicts.
#[test]
fn the_checked_forms_refuse_what_they_cannot_solve() {
    use quadtail_generated::{check_pivots, check_rank, SolveError};
    let model = Model::builtin(TailKind::Pendulum);
    let (q, qd, qdd) = random_state(&model, &mut rng(740));
    let q: [f64; 8] = q.try_into().unwrap();
    let qd: [f64; 8] = qd.try_into().unwrap();
    let qdd: [f64; 8] = qdd.try_into().unwrap();
    let u = [0.5; 14];
    let a = g::pendulum::forward_dynamics(&q, &qd, &u).unwrap();
    assert!(a.iter().all(|x| x.is_finite()));
    let u_min = g::pendulum::min_norm_actuation(&q, &qd, &qdd).unwrap();
    let back = g::pendulum::forward_dynamics(&q, &qd, &u_min).unwrap();
    assert!(
        rel_err(&back, &qdd) <= 1e-9,
        "the inputs give back q̈: {back:?}"
    );
    g::pendulum::min_norm_leg_torques(&q, &qd, &qdd, &[0.0, 0.0]).unwrap();
    let mut bad = q;
    bad[4] = f64::NAN;
    assert!(matches!(
        g::pendulum::forward_dynamics(&bad, &qd, &u),
        Err(SolveError::NotFinite { .. })
    ));
    assert!(g::pendulum::min_norm_actuation(&bad, &qd, &qdd).is_err());
    assert!(g::pendulum::min_norm_leg_torques(&bad, &qd, &qdd, &[0.0, 0.0]).is_err());
    assert_eq!(
        check_pivots(&[2.0, -1e-3, 1.0]),
        Err(SolveError::NotPositiveDefinite {
            pivot: 1,
            value: -1e-3
        })
    );
    assert!(matches!(
        check_rank(&[1.0, 1e-13]),
        Err(SolveError::RankDeficient { row: 1, .. })
    ));
    assert_eq!(check_rank(&[1.0, 1e-11]), Ok(()));
    assert!(matches!(
        check_rank(&[0.0, 0.0]),
        Err(SolveError::RankDeficient { row: 0, .. })
    ));
    let usrt = Model::builtin(TailKind::Usrt);
    let (q, qd, qdd) = random_state(&usrt, &mut rng(741));
    let e = g::usrt::min_norm_actuation(
        &q.try_into().unwrap(),
        &qd.try_into().unwrap(),
        &qdd.try_into().unwrap(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("loses rank"), "{e}");
}

/// The `nalgebra` feature's forms give the array forms' numbers, in
/// nalgebra's (row, column) order.
#[test]
fn the_nalgebra_forms_are_the_array_forms() {
    use nalgebra::SVector;
    let model = Model::builtin(TailKind::Usrt);
    let (q, qd, qdd) = random_state(&model, &mut rng(760));
    let (qa, qda, qdda): ([f64; 18], [f64; 18], [f64; 18]) = (
        q.try_into().unwrap(),
        qd.try_into().unwrap(),
        qdd.try_into().unwrap(),
    );
    let (qv, qdv, qddv) = (SVector::from(qa), SVector::from(qda), SVector::from(qdda));
    let m = g::usrt::na::mass_matrix_q(&qv);
    let rows = g::usrt::mass_matrix_q(&qa);
    for r in 0..18 {
        for c in 0..18 {
            assert_eq!(m[(r, c)].to_bits(), rows[r][c].to_bits());
        }
    }
    let tau = g::usrt::na::inverse_dynamics_q(&qv, &qdv, &qddv);
    assert_eq!(
        tau.as_slice(),
        &g::usrt::inverse_dynamics_q(&qa, &qda, &qdda)
    );
    let u = SVector::<f64, 18>::from_element(0.5);
    let a = g::usrt::na::forward_dynamics(&qv, &qdv, &u).unwrap();
    let b = g::usrt::forward_dynamics(&qa, &qda, &[0.5; 18]).unwrap();
    assert_eq!(a.as_slice(), &b);
}
