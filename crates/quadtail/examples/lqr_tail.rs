//! LQR about the static pose (docs/controllers.md): linearizes the robot
//! about its initial pose at rest with the static inputs, designs LQR gains
//! on three sets of inputs (the tail's alone, the legs' alone, legs and
//! tail), and simulates the nonlinear closed loop from a perturbed pose
//! against the open loop (the static inputs held).
//!
//! `cargo run --release --example lqr_tail [pendulum|r3|usrt …]` (default:
//! pendulum and usrt).

use std::process::ExitCode;

use quadtail::generated::EngineKind;
use quadtail::lqr::{
    care_residual, max_real_eigenvalue, response, stabilizability_margin, Channels, Equilibrium,
    StaticLqr, Weights,
};
use quadtail::sim::{sample_times, Constant};
use quadtail::Engine;
use quadtail_model::{BaseMode, Model, TailKind};

/// Each USRT cable's tension at the static pose (N).
const USRT_PRETENSION: f64 = 30.0;

/// The perturbation: the torso pitched 2° and rolled 3°, the tail's first
/// two coordinates 10° and −10° off (PT θ_ta, θ_tb; R3 α, β1; USRT θ1, φ1).
fn perturbed(q0: &[f64]) -> Vec<f64> {
    let mut q = q0.to_vec();
    q[3] += 2f64.to_radians();
    q[4] += 3f64.to_radians();
    q[6] += 10f64.to_radians();
    q[7] -= 10f64.to_radians();
    q
}

fn run(tail: TailKind) -> Result<(), String> {
    let model = Model::builtin(tail);
    let engine = EngineKind::Generated
        .build(model.clone(), BaseMode::Exact)
        .map_err(|e| e.to_string())?;
    let e: &dyn Engine = engine.as_ref();
    let n = model.n();
    let start = model.initial_q(&vec![0.0; n - 6]);
    // the USRT's cables can only pull: pretension them so that the gain can
    // both add and take tension; the tail rests where the springs, gravity
    // and the cables balance. The PT and R3 are held at the initial pose.
    let eq = if tail == TailKind::Usrt {
        let pre = vec![USRT_PRETENSION; model.n_inputs() - 12];
        Equilibrium::tail_at_rest(e, &start, &pre).map_err(|e| e.to_string())?
    } else {
        Equilibrium::held(e, &start).map_err(|e| e.to_string())?
    };
    let q0 = eq.q.clone();
    println!(
        "== {tail}: n = {n} ({} states), {} inputs; {} engine, exact base",
        2 * n,
        model.n_inputs(),
        e.name()
    );
    if tail == TailKind::Usrt {
        println!(
            "static pose: cables at {USRT_PRETENSION} N each, the tail at rest there: q_t = {:.4?} rad",
            &q0[6..]
        );
    }
    let (a, b) = StaticLqr::linearize(e, &eq).map_err(|e| e.to_string())?;
    println!("open loop: {}", lqr_eigs(&a));
    let mut designs = Vec::new();
    for channels in [Channels::Tail, Channels::Legs, Channels::All] {
        let w = Weights::standard(&model, channels);
        match StaticLqr::design(e, &eq, channels, &w) {
            Ok(l) => {
                let closed = max_real_eigenvalue(&l.closed_loop()).unwrap_or(f64::NAN);
                let res = care_residual(&l.a, &l.b_driven(), &l.q, &l.r, &l.p);
                println!(
                    "LQR on {channels}: CARE residual {res:.1e} (relative), slowest closed-loop eigenvalue {closed:+.3} 1/s"
                );
                designs.push((channels, w, l));
            }
            Err(err) => {
                // why: how nearly uncontrollable the modes that must move are
                let idx = channels.indices(model.n_inputs());
                let b_c = nalgebra::DMatrix::from_fn(b.nrows(), idx.len(), |i, j| b[(i, idx[j])]);
                let margin = stabilizability_margin(&a, &b_c);
                println!(
                    "LQR on {channels}: {err} (stabilizability margin {})",
                    margin.map_or("—".into(), |m| format!("{m:.1e}"))
                );
            }
        }
    }
    let Some((_, w, best)) = designs.iter().find(|(c, ..)| *c == Channels::All) else {
        return Err("no design on legs and tail".into());
    };
    // the tail's share: its inputs' feedback on the torso's tilt
    let names = model.input_names();
    let tilt: Vec<String> = (best.inputs.iter().enumerate())
        .filter(|(_, &c)| c >= 12)
        .map(|(j, &c)| {
            let (name, unit) = names[c].split_once(' ').unwrap_or((&names[c], ""));
            format!(
                "{name} {:+.1}, {:+.1} {}/rad",
                -best.k[(j, 3)],
                -best.k[(j, 4)],
                unit.trim_matches(|c| c == '[' || c == ']')
            )
        })
        .collect();
    println!(
        "tail feedback on the torso's pitch and roll (∂u/∂φx, ∂u/∂φy): {}",
        tilt.join("; ")
    );
    let qs = perturbed(&q0);
    let dx = nalgebra::DVector::from_iterator(
        2 * n,
        (0..2 * n).map(|i| if i < n { qs[i] - q0[i] } else { 0.0 }),
    );
    // the optimal cost x₀ᵀPx₀ of each design from the perturbation: how much
    // the tail lowers what the legs alone would pay
    for (c, _, l) in &designs {
        println!(
            "optimal cost from the perturbation, {c}: {:.3}",
            (dx.transpose() * &l.p * &dx)[(0, 0)]
        );
    }
    let times = sample_times(2.0, 0.25);
    let mut law = best.law();
    let closed = response(e, &best.x0, &w.state, &qs, &mut law, &times);
    let open = response(
        e,
        &best.x0,
        &w.state,
        &qs,
        &mut Constant(best.u0.as_slice().to_vec()),
        &times,
    );
    println!("perturbed by 2° pitch, 3° roll, 10° and −10° on the tail; error ‖(x − x₀)/x_max‖:");
    println!("  t (s)   LQR (legs and tail)   open loop (static inputs)");
    for (k, t) in times.iter().enumerate() {
        let cell = |r: &quadtail::lqr::Response| {
            r.error
                .get(k)
                .map_or("—".to_string(), |x| format!("{x:.3e}"))
        };
        println!("  {t:5.2}   {:>19}   {:>25}", cell(&closed), cell(&open));
    }
    if let Some(f) = &open.failure {
        println!("  open loop stopped {f}");
    }
    if law.clipped > 0 {
        println!(
            "  the law clipped {} input values at their least (a cable at 0 N)",
            law.clipped
        );
    }
    if let Some(f) = &closed.failure {
        return Err(format!("the closed loop stopped {f}"));
    }
    let (t, last) = closed.last();
    let (t_open, last_open) = open.last();
    let shrink = closed.error[0] / last;
    let open_end = match &open.failure {
        Some(_) => {
            format!("failed (above), its error {last_open:.3e} at its last sample, t = {t_open} s")
        }
        None => format!("{last_open:.3e} at {t_open} s"),
    };
    println!(
        "{tail}: LQR error {:.3e} → {last:.3e} in {t} s (÷{shrink:.1e}); open loop {open_end}",
        closed.error[0]
    );
    // the claim the example makes: the closed loop returns to the pose
    if shrink.is_nan() || shrink < 100.0 {
        return Err(format!(
            "the closed loop did not converge (error ÷{shrink:.2} in {t} s)"
        ));
    }
    Ok(())
}

/// The open loop's unstable eigenvalues, briefly.
fn lqr_eigs(a: &nalgebra::DMatrix<f64>) -> String {
    let Some(ev) = quadtail::lqr::eigenvalues(a) else {
        return "eigenvalues did not converge".into();
    };
    let unstable: Vec<f64> = ev.iter().filter(|z| z.re > 1e-6).map(|z| z.re).collect();
    format!(
        "{} of {} eigenvalues unstable, the largest {:+.3} 1/s (the stance under constant leg torques)",
        unstable.len(),
        ev.len(),
        unstable.iter().copied().fold(f64::NAN, f64::max)
    )
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let tails: Result<Vec<TailKind>, String> = if args.is_empty() {
        Ok(vec![TailKind::Pendulum, TailKind::Usrt])
    } else {
        args.iter().map(|a| a.parse()).collect()
    };
    let tails = match tails {
        Ok(t) => t,
        Err(e) => {
            eprintln!("{e}\nusage: lqr_tail [pendulum|r3|usrt …]");
            return ExitCode::from(2);
        }
    };
    for tail in tails {
        if let Err(e) = run(tail) {
            eprintln!("lqr_tail: {tail}: {e}");
            return ExitCode::FAILURE;
        }
    }
    ExitCode::SUCCESS
}
