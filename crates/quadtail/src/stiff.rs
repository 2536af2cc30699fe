//! RODAS4: an adaptive Rosenbrock (linearly implicit) 4(3) method for stiff
//! systems, using the system's Jacobian.
//!
//! Each step solves six linear systems with one LU of `I/(hγ) − J` (J and
//! ∂f/∂t at the step's start) instead of iterating like an implicit
//! Runge–Kutta method. The method is L-stable and stiffly accurate, so a
//! damped mode much faster than the step (the USRT's tail) costs nothing in
//! step size; DOPRI5 has to resolve it. Coefficients: Hairer and Wanner's
//! RODAS (`rodas.f`, METH = 1), E. Hairer, G. Wanner, *Solving Ordinary
//! Differential Equations II*, 2nd ed., Springer 1996, Sect. IV.7 (the
//! coefficients as printed in `rodas.f`), here in the transformed form
//! `(I/(hγ) − J) K_i = f(t + α_i h, y + Σ a_ij K_j) + Σ (c_ij/h) K_j + h γ_i f_t`,
//! `y₁ = y + Σ m_j K_j`, error estimate `K_6`, as in A. Sandu et al.,
//! "Benchmarking stiff ODE solvers for atmospheric chemistry problems II:
//! Rosenbrock solvers", *Atmos. Environ.* 31 (1997) 3459 (KPP's `Rodas4`).
//!
//! The error norm, the tolerances and the options are DOPRI5's
//! ([`crate::ode::OdeOptions`]). Step control is `rodas.f`'s: `h_new/h` in
//! `[1/5, 6]` from `err^(1/4)`, with Gustafsson's predictive correction.
//! Output between step ends is the cubic Hermite interpolant of the two end
//! states and their derivatives; the end derivative is the next step's first
//! stage, so it costs nothing except after the last step.
//!
//! Work per solve ([`Stats`]): `f(t0)`, one more for the automatic first
//! step, five right-hand sides per step attempt and one at each accepted
//! step's end (not after the last, unless a sample lies inside it); one
//! Jacobian per accepted step (a rejected step keeps it) and one LU per
//! attempt.

use crate::ode::{self, OdeError, OdeOptions, OdeSystem, Solution, Stats};
use nalgebra::{DMatrix, DVector};
use std::marker::PhantomData;

/// An [`OdeSystem`] that also gives its Jacobian.
pub trait JacobianSystem: OdeSystem {
    /// `∂f/∂y` into `dfdy` (dim × dim, row i is output i) and `∂f/∂t` into
    /// `dfdt` (dim) at `(t, y)`, where `f = f(t, y)` has been evaluated
    /// already. Every entry must be written.
    fn jacobian(
        &mut self,
        t: f64,
        y: &[f64],
        f: &[f64],
        dfdy: &mut DMatrix<f64>,
        dfdt: &mut [f64],
    ) -> Result<(), Self::Error>;
}

/// Adapter turning a right-hand side and a Jacobian closure into a
/// [`JacobianSystem`]; build it with [`from_fns`].
pub struct FnJacSystem<F, J, E> {
    dim: usize,
    f: F,
    jac: J,
    _error: PhantomData<fn() -> E>,
}

/// Wrap `f(t, y, dy)` and `jac(t, y, dfdy, dfdt)` of a `dim`-dimensional system.
pub fn from_fns<F, J, E>(dim: usize, f: F, jac: J) -> FnJacSystem<F, J, E>
where
    F: FnMut(f64, &[f64], &mut [f64]) -> Result<(), E>,
    J: FnMut(f64, &[f64], &mut DMatrix<f64>, &mut [f64]) -> Result<(), E>,
{
    FnJacSystem {
        dim,
        f,
        jac,
        _error: PhantomData,
    }
}

impl<F, J, E> OdeSystem for FnJacSystem<F, J, E>
where
    F: FnMut(f64, &[f64], &mut [f64]) -> Result<(), E>,
    J: FnMut(f64, &[f64], &mut DMatrix<f64>, &mut [f64]) -> Result<(), E>,
{
    type Error = E;
    fn dim(&self) -> usize {
        self.dim
    }
    fn rhs(&mut self, t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), E> {
        (self.f)(t, y, dy)
    }
}

impl<F, J, E> JacobianSystem for FnJacSystem<F, J, E>
where
    F: FnMut(f64, &[f64], &mut [f64]) -> Result<(), E>,
    J: FnMut(f64, &[f64], &mut DMatrix<f64>, &mut [f64]) -> Result<(), E>,
{
    fn jacobian(
        &mut self,
        t: f64,
        y: &[f64],
        _f: &[f64],
        dfdy: &mut DMatrix<f64>,
        dfdt: &mut [f64],
    ) -> Result<(), E> {
        (self.jac)(t, y, dfdy, dfdt)
    }
}

// RODAS4 (HNW II Sect. IV.7; `rodas.f` METH = 1), transformed form.
const STAGES: usize = 6;
/// The diagonal γ of the method.
const GAMMA: f64 = 0.25;
/// Stage times `t + α_i h`.
const ALPHA: [f64; STAGES] = [0.0, 0.386, 0.21, 0.63, 1.0, 1.0];
/// `γ_i = Σ_j γ_ij`, the weights of `h f_t`.
const GAMMA_SUM: [f64; STAGES] = [0.25, -0.1043, 0.1035, -0.362_000_000_000_002_3e-1, 0.0, 0.0];
/// Stage arguments `y + Σ_{j<i} a_ij K_j` (row 6 = row 5 + K_5: stiffly accurate).
const A: [[f64; STAGES - 1]; STAGES] = [
    [0.0; 5],
    [1.544, 0.0, 0.0, 0.0, 0.0],
    [
        0.946_678_528_081_582_6,
        0.255_701_169_898_328_4,
        0.0,
        0.0,
        0.0,
    ],
    [
        3.314_825_187_068_521,
        2.896_124_015_972_201,
        0.998_641_913_997_781_7,
        0.0,
        0.0,
    ],
    [
        1.221_224_509_226_641,
        6.019_134_481_288_629,
        12.537_083_329_320_87,
        -0.687_886_036_105_895,
        0.0,
    ],
    [
        1.221_224_509_226_641,
        6.019_134_481_288_629,
        12.537_083_329_320_87,
        -0.687_886_036_105_895,
        1.0,
    ],
];
/// `c_ij`, the coupling of earlier stages into stage i's right-hand side.
const C: [[f64; STAGES - 1]; STAGES] = [
    [0.0; 5],
    [-5.6688, 0.0, 0.0, 0.0, 0.0],
    [
        -2.430_093_356_833_875,
        -0.206_359_915_709_191_5,
        0.0,
        0.0,
        0.0,
    ],
    [
        -0.107_352_905_815_137_5,
        -9.594_562_251_023_355,
        -20.470_286_148_096_16,
        0.0,
        0.0,
    ],
    [
        7.496_443_313_967_647,
        -10.246_804_314_643_52,
        -33.999_903_528_199_05,
        11.708_908_932_061_6,
        0.0,
    ],
    [
        8.083_246_795_921_522,
        -7.981_132_988_064_893,
        -31.521_594_328_743_71,
        16.319_305_431_231_36,
        -6.058_818_238_834_054,
    ],
];
// The solution is y + Σ m_j K_j with m = (row 6 of A, 1): the last stage's
// argument plus K_6, and the embedded 3rd-order solution is that argument,
// so the error estimate is K_6 alone.

// Step control, `rodas.f` defaults: h_new/h in [1/FAC1, 1/FAC2].
const SAFETY: f64 = 0.9;
const FAC1: f64 = 5.0;
const FAC2: f64 = 1.0 / 6.0;
/// Consecutive halvings of a step whose iteration matrix is singular.
const MAX_SINGULAR: usize = 5;
/// Step cuts after a stage state where the RHS fails (the stages of a long
/// step stray further from the solution than DOPRI5's) before that failure
/// is the solve's error.
const MAX_STAGE_FAILURES: usize = 8;

/// Integrate `y' = f(t, y)` with RODAS4 and return the states at `t_out`, as
/// [`crate::ode::solve`] does with DOPRI5 (same contract: non-decreasing
/// `t_out`, all `>= t0`, errors instead of panics).
pub fn solve<S: JacobianSystem + ?Sized>(
    sys: &mut S,
    t0: f64,
    y0: &[f64],
    t_out: &[f64],
    opts: &OdeOptions,
) -> Result<Solution, OdeError<S::Error>> {
    let mut sol = Solution {
        t: Vec::new(),
        y: Vec::new(),
        dim: 0,
        stats: Stats::default(),
    };
    solve_into(sys, t0, y0, t_out, opts, &mut sol)?;
    Ok(sol)
}

/// As [`solve`], writing into `sol` as the solve goes: after an error, `sol`
/// holds the outputs reached before it.
pub fn solve_into<S: JacobianSystem + ?Sized>(
    sys: &mut S,
    t0: f64,
    y0: &[f64],
    t_out: &[f64],
    opts: &OdeOptions,
    sol: &mut Solution,
) -> Result<(), OdeError<S::Error>> {
    sol.t.clear();
    sol.y.clear();
    sol.dim = sys.dim();
    let r = solve_inner(sys, t0, y0, t_out, opts, sol);
    sol.t = t_out[..sol.y.len() / sol.dim.max(1)].to_vec();
    r
}

/// [`crate::ode::solve_into`] or [`solve_into`], as `opts.integrator` says.
pub fn solve_with<S: JacobianSystem + ?Sized>(
    sys: &mut S,
    t0: f64,
    y0: &[f64],
    t_out: &[f64],
    opts: &OdeOptions,
    sol: &mut Solution,
) -> Result<(), OdeError<S::Error>> {
    match opts.integrator {
        ode::Integrator::Dopri5 => ode::solve_into(sys, t0, y0, t_out, opts, sol),
        ode::Integrator::Rodas4 => solve_into(sys, t0, y0, t_out, opts, sol),
    }
}

/// RMS of `e_i / (atol + rtol·max(|y_i|, |y_new_i|))`, DOPRI5's norm.
fn error_norm(e: &[f64], y: &[f64], y_new: &[f64], opts: &OdeOptions) -> f64 {
    let sum: f64 = (0..e.len())
        .map(|i| {
            let sk = opts.atol + opts.rtol * y[i].abs().max(y_new[i].abs());
            (e[i] / sk) * (e[i] / sk)
        })
        .sum();
    (sum / e.len() as f64).sqrt()
}

fn solve_inner<S: JacobianSystem + ?Sized>(
    sys: &mut S,
    t0: f64,
    y0: &[f64],
    t_out: &[f64],
    opts: &OdeOptions,
    sol: &mut Solution,
) -> Result<(), OdeError<S::Error>> {
    let Some((n, m, t_end, mut next)) = ode::begin(sys.dim(), t0, y0, t_out, opts, sol)? else {
        return Ok(());
    };

    let stats = &mut sol.stats;
    let mut y = y0.to_vec();
    let mut y_new = vec![0.0; n];
    let mut y_stage = vec![0.0; n];
    let mut f0 = vec![0.0; n];
    let mut f_new = vec![0.0; n];
    let mut f_stage = vec![0.0; n];
    let mut k = vec![vec![0.0; n]; STAGES];
    let mut rhs = DVector::<f64>::zeros(n);
    let mut jac = DMatrix::<f64>::zeros(n, n);
    let mut dfdt = vec![0.0; n];
    let mut jac_current = false;

    let mut t = t0;
    ode::eval(sys, stats, t, &y, &mut f0)?;
    let mut h = match opts.h_init {
        Some(h) => h.min(opts.h_max),
        None => ode::initial_step(
            sys,
            stats,
            t,
            &y,
            &f0,
            (t_end - t).min(opts.h_max),
            opts,
            &mut y_stage,
            &mut f_stage,
        )?
        .max(opts.h_min),
    };
    let mut last_rejected = false;
    let mut first = true;
    // Gustafsson's predictive controller: the previous accepted step and error
    let mut h_acc = 0.0;
    let mut err_acc: f64 = 1e-2;
    let mut singular = 0;
    // stage failures since the solution last got past the latest failing
    // stage time (a real singularity ahead is not crept up on forever)
    let mut stage_failures = 0;
    let mut fail_t = f64::NEG_INFINITY;

    loop {
        if stats.accepted_steps + stats.rejected_steps >= opts.max_steps {
            return Err(OdeError::TooManySteps {
                t,
                max_steps: opts.max_steps,
            });
        }
        if h.is_nan() || h < opts.h_min || h <= ode::UNDERFLOW_ULPS * f64::EPSILON * t.abs() {
            return Err(OdeError::StepSizeUnderflow { t, h });
        }
        let last = t + 1.01 * h >= t_end;
        let t_new = if last { t_end } else { t + h };
        let hs = t_new - t;

        // J at (t, y), kept through rejections (y is the same)
        if !jac_current {
            sys.jacobian(t, &y, &f0, &mut jac, &mut dfdt)
                .map_err(|source| OdeError::Rhs { t, source })?;
            stats.jacobian_evals += 1;
            if let Some((idx, &value)) = jac.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                // column-major storage
                return Err(OdeError::NonFiniteJacobian {
                    t,
                    row: idx % n,
                    col: idx / n,
                    value,
                });
            }
            if let Some((col, &value)) = dfdt.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return Err(OdeError::NonFiniteJacobian {
                    t,
                    row: col,
                    col: n,
                    value,
                });
            }
            jac_current = true;
        }

        let mut g = -&jac;
        let d = 1.0 / (hs * GAMMA);
        for i in 0..n {
            g[(i, i)] += d;
        }
        stats.lu_decompositions += 1;
        let lu = g.lu();
        if !lu.is_invertible() {
            singular += 1;
            if singular > MAX_SINGULAR {
                return Err(OdeError::SingularMatrix { t, h: hs });
            }
            stats.rejected_steps += 1;
            last_rejected = true;
            h = 0.5 * hs;
            continue;
        }
        singular = 0;

        // the stages; a stage state where the RHS fails cuts the step
        let mut stage_error = None;
        for i in 0..STAGES {
            if i > 0 {
                for (r, v) in y_stage.iter_mut().enumerate() {
                    *v = y[r] + (0..i).map(|j| A[i][j] * k[j][r]).sum::<f64>();
                }
                if let Err(e) = ode::eval(sys, stats, t + ALPHA[i] * hs, &y_stage, &mut f_stage) {
                    stage_error = Some(e);
                    break;
                }
            }
            let fi = if i == 0 { &f0 } else { &f_stage };
            for r in 0..n {
                rhs[r] = fi[r]
                    + (0..i).map(|j| C[i][j] / hs * k[j][r]).sum::<f64>()
                    + hs * GAMMA_SUM[i] * dfdt[r];
            }
            lu.solve_mut(&mut rhs);
            k[i].copy_from_slice(rhs.as_slice());
        }
        if let Some(e) = stage_error {
            if let OdeError::Rhs { t: tf, .. } | OdeError::NonFiniteDerivative { t: tf, .. } = &e {
                fail_t = *tf;
            }
            stage_failures += 1;
            if stage_failures > MAX_STAGE_FAILURES {
                return Err(e);
            }
            stats.rejected_steps += 1;
            last_rejected = true;
            h = 0.25 * hs;
            continue;
        }
        for (r, v) in y_new.iter_mut().enumerate() {
            *v = y[r] + (0..STAGES - 1).map(|j| A[5][j] * k[j][r]).sum::<f64>() + k[5][r];
        }
        let err = error_norm(&k[STAGES - 1], &y, &y_new, opts);
        if !(err.is_finite() && y_new.iter().all(|v| v.is_finite())) {
            stats.rejected_steps += 1;
            last_rejected = true;
            h = hs / FAC1;
            continue;
        }

        let mut fac = (err.powf(0.25) / SAFETY).clamp(FAC2, FAC1);
        if err <= 1.0 {
            // the end derivative: the next step's first stage, and the
            // Hermite interpolant's right end
            let need_f_new = !last || (next < m && t_out[next] < t_new);
            if need_f_new {
                ode::eval(sys, stats, t_new, &y_new, &mut f_new)?;
            }
            stats.accepted_steps += 1;
            if t_new > fail_t {
                stage_failures = 0;
            }
            if stats.accepted_steps > 1 {
                let gus =
                    (h_acc / hs * (err * err / err_acc).powf(0.25) / SAFETY).clamp(FAC2, FAC1);
                fac = fac.max(gus);
            }
            h_acc = hs;
            err_acc = err.max(1e-2);
            let mut h_next = (hs / fac).min(opts.h_max);
            if last_rejected {
                h_next = h_next.min(hs);
            }
            last_rejected = false;
            first = false;

            while next < m && t_out[next] <= t_new {
                let to = t_out[next];
                if to == t_new {
                    sol.y.extend_from_slice(&y_new);
                } else {
                    let th = (to - t) / hs;
                    let (th2, th3) = (th * th, th * th * th);
                    let (h00, h10, h01, h11) = (
                        2.0 * th3 - 3.0 * th2 + 1.0,
                        th3 - 2.0 * th2 + th,
                        -2.0 * th3 + 3.0 * th2,
                        th3 - th2,
                    );
                    sol.y.extend((0..n).map(|r| {
                        h00 * y[r] + h10 * hs * f0[r] + h01 * y_new[r] + h11 * hs * f_new[r]
                    }));
                }
                next += 1;
            }

            t = t_new;
            std::mem::swap(&mut y, &mut y_new);
            std::mem::swap(&mut f0, &mut f_new);
            jac_current = false;
            if last {
                debug_assert_eq!(next, m);
                return Ok(());
            }
            h = h_next;
        } else {
            stats.rejected_steps += 1;
            last_rejected = true;
            h = if first { 0.1 * hs } else { hs / fac };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ode::{from_fn, solve as dopri5};
    use std::convert::Infallible;

    fn tol(rtol: f64, atol: f64) -> OdeOptions {
        OdeOptions {
            rtol,
            atol,
            ..OdeOptions::default()
        }
    }

    /// `y' = λ (y − cos t) − sin t`, solution `cos t` from `y(0) = 1`; stiff for λ ≪ 0.
    fn prothero_robinson(lambda: f64) -> impl JacobianSystem<Error = Infallible> {
        from_fns(
            1,
            move |t, y: &[f64], dy: &mut [f64]| {
                dy[0] = lambda * (y[0] - t.cos()) - t.sin();
                Ok(())
            },
            move |t, _y: &[f64], j: &mut DMatrix<f64>, dt: &mut [f64]| {
                j[(0, 0)] = lambda;
                dt[0] = lambda * t.sin() - t.cos();
                Ok(())
            },
        )
    }

    #[test]
    fn fourth_order_on_a_nonstiff_linear_problem() {
        // fixed steps (tolerance 1: never rejected) on y' = -y; the global
        // error of a 4th-order method falls 16× per halving of h
        let err = |h: f64| {
            let mut sys = from_fns(
                1,
                |_t, y: &[f64], dy: &mut [f64]| {
                    dy[0] = -y[0];
                    Ok::<(), Infallible>(())
                },
                |_t, _y: &[f64], j: &mut DMatrix<f64>, dt: &mut [f64]| {
                    j[(0, 0)] = -1.0;
                    dt[0] = 0.0;
                    Ok(())
                },
            );
            let opts = OdeOptions {
                rtol: 1.0,
                atol: 1.0,
                h_init: Some(h),
                h_max: h,
                ..OdeOptions::default()
            };
            let sol = solve(&mut sys, 0.0, &[1.0], &[1.0], &opts).unwrap();
            assert_eq!(sol.stats.rejected_steps, 0);
            (sol.y[0] - (-1.0f64).exp()).abs()
        };
        let (e1, e2, e3) = (err(0.1), err(0.05), err(0.025));
        eprintln!(
            "order: {e1:e} {e2:e} {e3:e}, ratios {} {}",
            e1 / e2,
            e2 / e3
        );
        for r in [e1 / e2, e2 / e3] {
            assert!((12.0..22.0).contains(&r), "ratio {r}");
        }
    }

    #[test]
    fn fourth_order_on_a_nonlinear_nonautonomous_problem() {
        // y1' = -y1² + cos t·y2, y2' = -y2 + sin(t)·y1 from (1, 1) to t = 1,
        // fixed steps; the reference is DOPRI5 at rtol 1e-13. The nonlinear
        // and the h·f_t terms test order conditions the linear problem does not.
        let f = |t: f64, y: &[f64], dy: &mut [f64]| {
            dy[0] = -y[0] * y[0] + t.cos() * y[1];
            dy[1] = -y[1] + t.sin() * y[0];
        };
        let reference = dopri5(
            &mut from_fn(2, move |t, y: &[f64], dy: &mut [f64]| {
                f(t, y, dy);
                Ok::<(), Infallible>(())
            }),
            0.0,
            &[1.0, 1.0],
            &[1.0],
            &tol(1e-13, 1e-15),
        )
        .unwrap();
        let err = |h: f64| {
            let mut sys = from_fns(
                2,
                move |t, y: &[f64], dy: &mut [f64]| {
                    f(t, y, dy);
                    Ok::<(), Infallible>(())
                },
                |t, y: &[f64], j: &mut DMatrix<f64>, dt: &mut [f64]| {
                    j[(0, 0)] = -2.0 * y[0];
                    j[(0, 1)] = t.cos();
                    j[(1, 0)] = t.sin();
                    j[(1, 1)] = -1.0;
                    dt[0] = -t.sin() * y[1];
                    dt[1] = t.cos() * y[0];
                    Ok(())
                },
            );
            let opts = OdeOptions {
                rtol: 1.0,
                atol: 1.0,
                h_init: Some(h),
                h_max: h,
                ..OdeOptions::default()
            };
            let sol = solve(&mut sys, 0.0, &[1.0, 1.0], &[1.0], &opts).unwrap();
            (sol.y[0] - reference.y[0])
                .abs()
                .max((sol.y[1] - reference.y[1]).abs())
        };
        let (e1, e2, e3) = (err(0.1), err(0.05), err(0.025));
        eprintln!(
            "nonlinear order: {e1:e} {e2:e} {e3:e}, ratios {} {}",
            e1 / e2,
            e2 / e3
        );
        for r in [e1 / e2, e2 / e3] {
            assert!((12.0..22.0).contains(&r), "ratio {r}");
        }
    }

    #[test]
    fn stiff_prothero_robinson_is_cheap_and_accurate() {
        // λ = -1e6: DOPRI5 is held at h ≈ 3.3/|λ|; RODAS4 is not
        let lambda = -1e6;
        let opts = tol(1e-6, 1e-8);
        let sol = solve(&mut prothero_robinson(lambda), 0.0, &[1.0], &[2.0], &opts).unwrap();
        let err = (sol.y[0] - 2f64.cos()).abs();
        eprintln!("prothero-robinson: err {err:e}, {:?}", sol.stats);
        assert!(err < 1e-6, "err {err:e}");
        assert!(sol.stats.accepted_steps < 100, "{:?}", sol.stats);
        let explicit = dopri5(
            &mut from_fn(1, move |t, y: &[f64], dy: &mut [f64]| {
                dy[0] = lambda * (y[0] - t.cos()) - t.sin();
                Ok::<(), Infallible>(())
            }),
            0.0,
            &[1.0],
            &[2.0],
            &opts,
        )
        .unwrap();
        eprintln!("dopri5: {:?}", explicit.stats);
        assert!(explicit.stats.rhs_evals > 100 * sol.stats.rhs_evals);
    }

    #[test]
    fn stats_count_one_jacobian_and_lu_per_attempt() {
        let sol = solve(
            &mut prothero_robinson(-50.0),
            0.0,
            &[1.0],
            &[3.0],
            &tol(1e-8, 1e-10),
        )
        .unwrap();
        let s = sol.stats;
        eprintln!("{s:?}");
        // one J per accepted step (a rejected step reuses it), one LU per attempt
        assert_eq!(s.jacobian_evals, s.accepted_steps);
        assert_eq!(s.lu_decompositions, s.accepted_steps + s.rejected_steps);
        // f(t0), hinit's one, 5 new stages per attempt, f at each step's end
        // but the last (no output inside it)
        assert_eq!(
            s.rhs_evals,
            2 + 5 * (s.accepted_steps + s.rejected_steps) + s.accepted_steps - 1
        );
    }

    #[test]
    fn dense_output_is_third_order_accurate_between_steps() {
        let t_out: Vec<f64> = (1..=400).map(|i| i as f64 * 0.01 - 0.0037).collect();
        let sol = solve(
            &mut prothero_robinson(-1e3),
            0.0,
            &[1.0],
            &t_out,
            &tol(1e-9, 1e-11),
        )
        .unwrap();
        let max = t_out
            .iter()
            .zip(&sol.y)
            .map(|(t, y)| (y - t.cos()).abs())
            .fold(0.0, f64::max);
        eprintln!("dense max err {max:e}, {:?}", sol.stats);
        assert!(max < 1e-8, "{max:e}");
    }

    #[test]
    fn singular_iteration_matrix_is_an_error_after_five_halvings() {
        // J = diag(1/(h_k γ)) for h_k = 0.1·2⁻ᵏ, k = 0..5: I/(h_k γ) − J is
        // exactly singular for the first step and each of its five halvings
        let mut sys = from_fns(
            6,
            |_t, y: &[f64], dy: &mut [f64]| {
                dy.copy_from_slice(y);
                Ok::<(), Infallible>(())
            },
            |_t, _y: &[f64], j: &mut DMatrix<f64>, dt: &mut [f64]| {
                j.fill(0.0);
                for k in 0..6 {
                    j[(k, k)] = 1.0 / (0.1 * 0.5f64.powi(k as i32) * GAMMA);
                }
                dt.fill(0.0);
                Ok(())
            },
        );
        let opts = OdeOptions {
            h_init: Some(0.1),
            ..OdeOptions::default()
        };
        match solve(&mut sys, 0.0, &[1.0; 6], &[0.1], &opts) {
            Err(OdeError::SingularMatrix { t, h }) => {
                assert_eq!(t, 0.0);
                assert_eq!(h, 0.1 / 32.0);
            }
            other => panic!("expected SingularMatrix, got {other:?}"),
        }
    }

    #[test]
    fn non_finite_jacobian_is_an_error() {
        let mut sys = from_fns(
            2,
            |_t, y: &[f64], dy: &mut [f64]| {
                dy.copy_from_slice(y);
                Ok::<(), Infallible>(())
            },
            |_t, _y: &[f64], j: &mut DMatrix<f64>, dt: &mut [f64]| {
                j.fill(0.0);
                j[(1, 0)] = f64::INFINITY;
                dt.fill(0.0);
                Ok(())
            },
        );
        match solve(&mut sys, 0.0, &[1.0, 1.0], &[1.0], &OdeOptions::default()) {
            Err(OdeError::NonFiniteJacobian {
                row, col, value, ..
            }) => {
                assert_eq!((row, col), (1, 0));
                assert!(value.is_infinite());
            }
            other => panic!("expected NonFiniteJacobian, got {other:?}"),
        }
    }

    #[test]
    fn rhs_failure_at_stages_cuts_the_step_then_reports_the_error() {
        // f fails beyond t = 0.5: stages there cut the step until the
        // failure is reached at an accepted state's neighbourhood
        let mut sys = from_fns(
            1,
            |t, y: &[f64], dy: &mut [f64]| {
                if t > 0.5 {
                    return Err(format!("broke at {t}"));
                }
                dy[0] = -y[0];
                Ok(())
            },
            |_t, _y: &[f64], j: &mut DMatrix<f64>, dt: &mut [f64]| {
                j[(0, 0)] = -1.0;
                dt[0] = 0.0;
                Ok(())
            },
        );
        match solve(&mut sys, 0.0, &[1.0], &[1.0], &OdeOptions::default()) {
            Err(OdeError::Rhs { t, source }) => {
                assert!(t > 0.5 && t < 0.51, "t = {t}");
                assert!(source.starts_with("broke at"));
            }
            other => panic!("expected Rhs, got {other:?}"),
        }
    }

    #[test]
    fn bad_inputs_give_the_same_errors_as_dopri5() {
        let run = |y0: &[f64], t_out: &[f64], opts: &OdeOptions| {
            solve(&mut prothero_robinson(-1.0), 0.0, y0, t_out, opts).unwrap_err()
        };
        let ok = OdeOptions::default();
        assert!(matches!(
            run(&[1.0, 2.0], &[1.0], &ok),
            OdeError::DimensionMismatch {
                expected: 1,
                got: 2
            }
        ));
        assert!(matches!(
            run(&[f64::NAN], &[1.0], &ok),
            OdeError::NonFiniteInitialState { index: 0, .. }
        ));
        assert!(matches!(
            run(&[1.0], &[0.5, 0.2], &ok),
            OdeError::UnsortedOutputTimes { index: 1, .. }
        ));
        let bad = OdeOptions { rtol: 0.0, ..ok };
        assert!(matches!(
            run(&[1.0], &[1.0], &bad),
            OdeError::InvalidOption { name: "rtol", .. }
        ));
        let few = OdeOptions { max_steps: 3, ..ok };
        assert!(matches!(
            run(&[1.0], &[100.0], &few),
            OdeError::TooManySteps { max_steps: 3, .. }
        ));
    }
}
