//! Times one generated function in a loop over the 64 bench states, for
//! `benches/ab.sh` (two builds side by side, one per core), or the
//! reference's inverse dynamics for `benches/ratio.sh`: `ref_id` through the
//! reference engine (exact base mode, as criterion's `reference_exact`),
//! `ref_twist` the model's twist-space function on `f64`, the same function
//! as the generated one. Prints the mean ns per call. `fs` is the generated
//! `forward_system` (`[M | A u − bias]`, fixed inputs). `fd` is the forward
//! dynamics on the fixed-size path, as criterion's
//! `forward_dynamics/<tail>/generated_fixed`: the generated `mass_matrix` and
//! `bias` over fixed-size arrays, nalgebra's fixed-size Cholesky, and
//! `M ν̇ = τ − bias` with τ = 0.5 (`benches/peers/pinocchio.sh` runs it against
//! Pinocchio's ABA). `param_id` is the parametric flavour's ID at the
//! shipped parameter values (`benches/ratio.sh` sets it against `id`).
//! `id_derivatives` is the generated `[∂τ/∂q | ∂τ/∂ν]` (fixed-size, twist
//! coordinates) and `fd_derivatives` `q̈` with `∂q̈/∂(q, q̇, u)` in q on the
//! generated engine (exact base mode), as [`id_derivatives`] and
//! [`fd_derivatives`] call them
//! (`benches/peers/pinocchio.sh` runs them against Pinocchio's
//! computeRNEADerivatives and computeABADerivatives).
//! `qfd` is the generated q-space `forward_dynamics` (solved, checked) and
//! `hybrid` `hybrid_dynamics` (the balance controller's step), fixed-size.
//! `engine_id` is the generated engine's `Engine::inverse_dynamics` (exact
//! base, a `DVector` per call), the Rust call set against the Python
//! package's `Model.inverse_dynamics` (`benches/python.sh`); `id_q` the
//! traced q-space `inverse_dynamics_q` and `check_state` the engine's state
//! check, the two parts of that Python call's work.
//! `loop_calls TAIL id|m|bias|fs|fd|qfd|hybrid|ref_id|engine_id|id_q|check_state|ref_twist|param_id|id_derivatives|fd_derivatives [CALLS]`.

use std::hint::black_box;
use std::process::ExitCode;
use std::time::Duration;

use nalgebra::{SMatrix, SVector};

use quadtail::generated::{EngineKind, Generated};
use quadtail::Engine;
use quadtail_generated as g;
use quadtail_model::{BaseMode, Model, TailKind};

type Id = fn(&[f64], &[f64], &[f64], &mut [f64]);
type M = fn(&[f64], &mut [f64]);
type Bias = fn(&[f64], &[f64], &mut [f64]);
type Fs = fn(&[f64], &[f64], &[f64], &mut [f64]);
type MFixed<const N: usize> = fn(&[f64; N]) -> [[f64; N]; N];
type BiasFixed<const N: usize> = fn(&[f64; N], &[f64; N]) -> [f64; N];

/// `fd` over CALLS calls: the states as fixed-size arrays (converted before
/// the clock starts), then `benches/dynamics.rs`'s `fd_fixed` per call.
fn time_fd<const N: usize>(
    m: MFixed<N>,
    bias: BiasFixed<N>,
    xs: &[(Vec<f64>, Vec<f64>, Vec<f64>)],
    calls: usize,
) -> Duration {
    let fixed: Vec<([f64; N], [f64; N])> = xs
        .iter()
        .map(|(q, v, _)| (q[..].try_into().unwrap(), v[..].try_into().unwrap()))
        .collect();
    let tau = SVector::<f64, N>::from_element(0.5);
    let start = std::time::Instant::now();
    for i in 0..calls {
        let (q, v) = &fixed[i % fixed.len()];
        let (q, v) = (black_box(q), black_box(v));
        let rows = m(q);
        let mm = SMatrix::<f64, N, N>::from_fn(|r, c| rows[r][c]);
        let h = SVector::<f64, N>::from(bias(q, v));
        black_box(mm.cholesky().unwrap().solve(&(tau - h)));
    }
    start.elapsed()
}

type FdFixed<const N: usize, const C: usize> =
    fn(&[f64; N], &[f64; N], &[f64; C]) -> Result<[f64; N], g::SolveError>;
type HybridFixed<const N: usize, const T: usize, const L: usize> =
    fn(&[f64; N], &[f64; N], &[f64; 6], &[f64; T]) -> Result<[f64; L], g::SolveError>;

/// `qfd` (the generated `forward_dynamics`: q-space, solved and checked)
/// or `hybrid` (`hybrid_dynamics`, the balance controller's step: the leg
/// torques and the tail's q̈ for a torso q̈) over CALLS calls, on
/// fixed-size arrays.
fn time_controller<const N: usize, const C: usize, const T: usize, const L: usize>(
    fd: FdFixed<N, C>,
    hybrid: HybridFixed<N, T, L>,
    which: &str,
    xs: &[(Vec<f64>, Vec<f64>, Vec<f64>)],
    calls: usize,
) -> Duration {
    let fixed: Vec<([f64; N], [f64; N], [f64; N])> = (xs.iter())
        .map(|(q, v, a)| {
            (
                q[..].try_into().unwrap(),
                v[..].try_into().unwrap(),
                a[..].try_into().unwrap(),
            )
        })
        .collect();
    let u: [f64; C] = core::array::from_fn(|k| 0.1 * (k + 1) as f64);
    let ut = [0.5; T];
    let start = std::time::Instant::now();
    for i in 0..calls {
        let (q, v, a) = &fixed[i % fixed.len()];
        if which == "qfd" {
            let _ = black_box(fd(black_box(q), black_box(v), black_box(&u)));
        } else {
            let torso: &[f64; 6] = a[..6].try_into().unwrap();
            let _ = black_box(hybrid(
                black_box(q),
                black_box(v),
                black_box(torso),
                black_box(&ut),
            ));
        }
    }
    start.elapsed()
}

/// One `id_derivatives` call: the generated `inverse_dynamics_derivatives`
/// (`[∂τ/∂q | ∂τ/∂ν]` in twist coordinates, as Pinocchio's are in its
/// tangent space; `q̈`'s twist rate taken as given), into `out` (n × 2n).
#[inline(never)]
fn id_derivatives(e: &Generated, q: &[f64], qd: &[f64], qdd: &[f64], out: &mut [f64]) {
    (e.module().inverse_dynamics_derivatives)(q, qd, qdd, out);
    black_box(out);
}

/// One `fd_derivatives` call: `q̈` and `∂q̈/∂q`, `∂q̈/∂q̇`, `∂q̈/∂u` at
/// `(q, q̇, u)` through the generated engine (its derivative code, the
/// chain rule to q and one Cholesky solve for every column), into
/// preallocated buffers as Pinocchio's are.
#[inline(never)]
fn fd_derivatives(
    e: &Generated,
    q: &[f64],
    qd: &[f64],
    u: &[f64],
    qdd: &mut [f64],
    jac: &mut [f64],
) {
    e.forward_dynamics_derivatives_into(q, qd, u, qdd, jac)
        .expect("the bench states are valid");
    black_box((qdd, jac));
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().collect();
    let usage =
        "usage: loop_calls pendulum|r3|usrt id|m|bias|fs|fd|qfd|hybrid|ref_id|engine_id|id_q|check_state|ref_twist|param_id|id_derivatives|fd_derivatives [CALLS]";
    let (Some(tail), Some(which)) = (args.get(1), args.get(2)) else {
        eprintln!("{usage}");
        return ExitCode::from(2);
    };
    let tail: TailKind = match tail.parse() {
        Ok(t) => t,
        Err(e) => {
            eprintln!("{e}\n{usage}");
            return ExitCode::from(2);
        }
    };
    let calls: usize = match args.get(3).map(|c| c.parse()) {
        None => 200_000,
        Some(Ok(c)) if c > 0 => c,
        Some(_) => {
            eprintln!("CALLS must be a positive count\n{usage}");
            return ExitCode::from(2);
        }
    };
    let known = [
        "id",
        "m",
        "bias",
        "fs",
        "fd",
        "qfd",
        "hybrid",
        "ref_id",
        "engine_id",
        "check_state",
        "id_q",
        "ref_twist",
        "param_id",
        "id_derivatives",
        "fd_derivatives",
    ];
    if !known.contains(&which.as_str()) {
        eprintln!("unknown function `{which}`\n{usage}");
        return ExitCode::from(2);
    }
    let (id, m, bias, fs): (Id, M, Bias, Fs) = match tail {
        TailKind::Pendulum => (
            g::pendulum::inverse_dynamics_slice,
            g::pendulum::mass_matrix_slice,
            g::pendulum::bias_slice,
            g::pendulum::forward_system_slice,
        ),
        TailKind::R3 => (
            g::r3::inverse_dynamics_slice,
            g::r3::mass_matrix_slice,
            g::r3::bias_slice,
            g::r3::forward_system_slice,
        ),
        TailKind::Usrt => (
            g::usrt::inverse_dynamics_slice,
            g::usrt::mass_matrix_slice,
            g::usrt::bias_slice,
            g::usrt::forward_system_slice,
        ),
    };
    let xs = quadtail_benches::states(tail, 64, 7);
    if which == "fd" {
        let t = match tail {
            TailKind::Pendulum => time_fd(g::pendulum::mass_matrix, g::pendulum::bias, &xs, calls),
            TailKind::R3 => time_fd(g::r3::mass_matrix, g::r3::bias, &xs, calls),
            TailKind::Usrt => time_fd(g::usrt::mass_matrix, g::usrt::bias, &xs, calls),
        };
        let ns = t.as_nanos() as f64 / calls as f64;
        println!("{tail} {which}: {ns:.1} ns/call");
        return ExitCode::SUCCESS;
    }
    if which == "qfd" || which == "hybrid" {
        let t = match tail {
            TailKind::Pendulum => time_controller(
                g::pendulum::forward_dynamics,
                g::pendulum::hybrid_dynamics,
                which,
                &xs,
                calls,
            ),
            TailKind::R3 => time_controller(
                g::r3::forward_dynamics,
                g::r3::hybrid_dynamics,
                which,
                &xs,
                calls,
            ),
            TailKind::Usrt => time_controller(
                g::usrt::forward_dynamics,
                g::usrt::hybrid_dynamics,
                which,
                &xs,
                calls,
            ),
        };
        let ns = t.as_nanos() as f64 / calls as f64;
        println!("{tail} {which}: {ns:.1} ns/call");
        return ExitCode::SUCCESS;
    }
    let n = xs[0].0.len();
    let model = Model::builtin(tail);
    let u: Vec<f64> = (0..model.n_inputs())
        .map(|k| 0.1 * (k + 1) as f64)
        .collect();
    if which.ends_with("_derivatives") {
        let e =
            Generated::new(model, BaseMode::Exact).expect("built-in models have generated code");
        let mut out = vec![0.0; 2 * n * n];
        let (mut qdd, mut jac) = (vec![0.0; n], vec![0.0; n * (2 * n + u.len())]);
        let start = std::time::Instant::now();
        for i in 0..calls {
            let (q, v, a) = &xs[i % 64];
            let (q, v) = (black_box(&q[..]), black_box(&v[..]));
            if which == "id_derivatives" {
                id_derivatives(&e, q, v, black_box(a), &mut out);
            } else {
                fd_derivatives(&e, q, v, black_box(&u), &mut qdd, &mut jac);
            }
        }
        let ns = start.elapsed().as_nanos() as f64 / calls as f64;
        println!("{tail} {which}: {ns:.1} ns/call");
        return ExitCode::SUCCESS;
    }
    let engine = match which.as_str() {
        "ref_id" => Some(quadtail_benches::engine(
            EngineKind::Reference,
            tail,
            BaseMode::Exact,
        )),
        "engine_id" | "check_state" => Some(quadtail_benches::engine(
            EngineKind::Generated,
            tail,
            BaseMode::Exact,
        )),
        _ => None,
    };
    let mut out = vec![0.0; n * (n + 1)];
    let module = (g::MODULES.iter())
        .find(|m| m.name == tail.name())
        .expect("every shipped model is generated");
    let param = module
        .parametric
        .expect("every shipped model has its parametric flavour");
    let id_q = module
        .inverse_dynamics_q
        .expect("every shipped model has its q-space ID");
    let start = std::time::Instant::now();
    for i in 0..calls {
        let (q, v, a) = &xs[i % 64];
        match which.as_str() {
            "id" => id(black_box(q), black_box(v), black_box(a), &mut out[..n]),
            "m" => m(black_box(q), &mut out[..n * n]),
            "fs" => fs(black_box(q), black_box(v), black_box(&u), &mut out),
            "id_q" => id_q(black_box(q), black_box(v), black_box(a), &mut out[..n]),
            "param_id" => (param.inverse_dynamics)(
                black_box(param.values),
                black_box(q),
                black_box(v),
                black_box(a),
                &mut out[..n],
            ),
            "ref_twist" => {
                black_box(model.inverse_dynamics_twist(black_box(q), black_box(v), black_box(a)));
            }
            "check_state" => {
                let r = engine.as_ref().expect("built for check_state");
                black_box(r.check_state(black_box(q), black_box(v)).is_ok());
            }
            "ref_id" | "engine_id" => {
                let r = engine.as_ref().expect("built for ref_id and engine_id");
                black_box(r.inverse_dynamics(black_box(q), black_box(v), black_box(a)));
            }
            _ => bias(black_box(q), black_box(v), &mut out[..n]),
        }
        black_box(&out);
    }
    let ns = start.elapsed().as_nanos() as f64 / calls as f64;
    println!("{tail} {which}: {ns:.1} ns/call");
    ExitCode::SUCCESS
}
