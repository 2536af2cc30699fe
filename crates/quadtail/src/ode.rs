//! Adaptive explicit Runge–Kutta 4(5) integrator of Dormand and Prince (DOPRI5).
//!
//! This is the method behind Hairer's `DOPRI5` code and MATLAB's `ode45`: a
//! 7-stage, 5th-order formula with an embedded 4th-order error estimate,
//! "first same as last" (FSAL, so an accepted step costs 6 right-hand-side
//! evaluations) and a 4th-order continuous extension used for output at
//! requested times without shortening steps. Tableau, error norm, step-size
//! controller, starting step and dense output follow
//! E. Hairer, S. P. Nørsett, G. Wanner, *Solving Ordinary Differential
//! Equations I*, 2nd ed., Springer 1993: Sect. II.4 (error norm, step-size
//! control, starting step), II.5 (the Dormand–Prince 5(4) tableau) and II.6
//! (its dense output), as implemented in Hairer's `dopri5.f` / `contd5`.
//!
//! It is meant for non-stiff problems (our mechanical models, 16..36 states).
//! On genuinely stiff problems it still works but takes many small steps.

use std::marker::PhantomData;

/// A first-order system `y' = f(t, y)` whose right-hand side may fail.
///
/// The RHS is fallible because evaluating a multibody model can fail (e.g. a
/// singular mass matrix); such an error stops the solve and is returned as
/// [`OdeError::Rhs`] together with the time at which it occurred.
pub trait OdeSystem {
    /// Error produced by [`OdeSystem::rhs`].
    type Error;
    /// Number of states; `y` and `dy` passed to [`OdeSystem::rhs`] have this length.
    fn dim(&self) -> usize;
    /// Write `f(t, y)` into `dy` (every entry must be written).
    fn rhs(&mut self, t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), Self::Error>;
}

/// Adapter turning a closure into an [`OdeSystem`]; build it with [`from_fn`].
pub struct FnSystem<F, E> {
    dim: usize,
    f: F,
    _error: PhantomData<fn() -> E>,
}

/// Wrap a closure `f(t, y, dy) -> Result<(), E>` of a `dim`-dimensional system.
pub fn from_fn<F, E>(dim: usize, f: F) -> FnSystem<F, E>
where
    F: FnMut(f64, &[f64], &mut [f64]) -> Result<(), E>,
{
    FnSystem {
        dim,
        f,
        _error: PhantomData,
    }
}

impl<F, E> OdeSystem for FnSystem<F, E>
where
    F: FnMut(f64, &[f64], &mut [f64]) -> Result<(), E>,
{
    type Error = E;
    fn dim(&self) -> usize {
        self.dim
    }
    fn rhs(&mut self, t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), E> {
        (self.f)(t, y, dy)
    }
}

/// Solver options. Tolerances are scalar and enter Hairer's error norm
/// `sqrt(mean_i (err_i / (atol + rtol * max(|y_i|, |y_new_i|)))^2) <= 1`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdeOptions {
    /// Relative tolerance (> 0, finite). Default `1e-6`.
    pub rtol: f64,
    /// Absolute tolerance (> 0, finite). Default `1e-8`.
    pub atol: f64,
    /// First step size; `None` selects it automatically (Hairer's `hinit`,
    /// costs one extra RHS evaluation). Default `None`.
    pub h_init: Option<f64>,
    /// Largest step size (> 0, may be infinite). Default `f64::INFINITY`.
    pub h_max: f64,
    /// Smallest step size the controller may propose (>= 0, finite); below it
    /// the solve fails with [`OdeError::StepSizeUnderflow`]. Independently, a
    /// step smaller than 16 ulp of `t` always fails that way. The final step,
    /// shortened to hit the end time, is exempt. Default `0`.
    pub h_min: f64,
    /// Maximum number of step attempts (accepted + rejected). Default `1_000_000`.
    pub max_steps: usize,
    /// The method [`crate::sim`] and [`crate::stiff::solve_with`] use.
    /// [`solve`] itself is always DOPRI5 (a Rosenbrock method needs the
    /// Jacobian, which a plain [`OdeSystem`] does not give). Default DOPRI5.
    pub integrator: Integrator,
}

/// Which integration method to use (scenario key `integrator`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Integrator {
    /// Dormand–Prince 4(5), explicit (this module).
    #[default]
    Dopri5,
    /// RODAS4, a linearly implicit Rosenbrock 4(3) method for stiff systems
    /// ([`crate::stiff`]).
    Rodas4,
}

impl Integrator {
    /// Every method, in the order error messages list them.
    pub const ALL: [Integrator; 2] = [Integrator::Dopri5, Integrator::Rodas4];
    /// The name scenario files use.
    pub fn name(self) -> &'static str {
        match self {
            Integrator::Dopri5 => "dopri5",
            Integrator::Rodas4 => "rodas4",
        }
    }
}

impl std::fmt::Display for Integrator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Integrator {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Integrator::ALL
            .into_iter()
            .find(|i| i.name() == s)
            .ok_or_else(|| {
                let names: Vec<String> = Integrator::ALL
                    .iter()
                    .map(|i| format!("\"{}\"", i.name()))
                    .collect();
                format!("must be one of {}", names.join(", "))
            })
    }
}

impl Default for OdeOptions {
    fn default() -> Self {
        Self {
            rtol: 1e-6,
            atol: 1e-8,
            h_init: None,
            h_max: f64::INFINITY,
            h_min: 0.0,
            max_steps: 1_000_000,
            integrator: Integrator::Dopri5,
        }
    }
}

/// Work counters of one solve.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Stats {
    /// RHS evaluations. DOPRI5: exactly `6 * (accepted_steps +
    /// rejected_steps) + 1`, plus 1 if the initial step was selected
    /// automatically (0 if no integration was needed because every output
    /// time equals `t0`); RODAS4: see [`crate::stiff`].
    pub rhs_evals: usize,
    /// Accepted steps.
    pub accepted_steps: usize,
    /// Rejected step attempts (error too large or non-finite trial state).
    pub rejected_steps: usize,
    /// Jacobian evaluations `∂f/∂y`, `∂f/∂t` (0 for DOPRI5; the stiff
    /// integrator takes one per accepted step, see [`crate::stiff`]).
    pub jacobian_evals: usize,
    /// LU factorizations of the iteration matrix (0 for DOPRI5).
    pub lu_decompositions: usize,
}

/// States at the requested output times.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    /// The requested output times (a copy of `t_out`).
    pub t: Vec<f64>,
    /// States, flat and row-major: state `k` is `y[k * dim..(k + 1) * dim]`.
    /// One allocation for the whole solution instead of one per output.
    pub y: Vec<f64>,
    /// State dimension.
    pub dim: usize,
    /// Work counters.
    pub stats: Stats,
}

impl Solution {
    /// Number of output times.
    pub fn len(&self) -> usize {
        self.t.len()
    }
    /// `true` if there are no outputs (never the case for a successful solve).
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }
    /// State at output `k`; `None` if `k >= len()`.
    pub fn state(&self, k: usize) -> Option<&[f64]> {
        self.y.get(k * self.dim..(k + 1) * self.dim)
    }
    /// Iterator over the output states in order.
    pub fn states(&self) -> std::slice::ChunksExact<'_, f64> {
        self.y.chunks_exact(self.dim.max(1))
    }
}

/// Why a solve failed. `E` is the RHS error type.
#[derive(Debug, thiserror::Error)]
pub enum OdeError<E> {
    /// The system reports zero states.
    #[error("system dimension is zero")]
    ZeroDimension,
    /// `y0.len()` differs from `sys.dim()`.
    #[error("initial state has length {got}, but the system dimension is {expected}")]
    DimensionMismatch {
        /// `sys.dim()`.
        expected: usize,
        /// `y0.len()`.
        got: usize,
    },
    /// `t0` is NaN or infinite.
    #[error("initial time t0 = {t0} is not finite")]
    NonFiniteStartTime {
        /// The offending `t0`.
        t0: f64,
    },
    /// A component of `y0` is NaN or infinite.
    #[error("initial state y0[{index}] = {value} is not finite")]
    NonFiniteInitialState {
        /// Component index.
        index: usize,
        /// Its value.
        value: f64,
    },
    /// `t_out` is empty.
    #[error("no output times requested")]
    NoOutputTimes,
    /// An output time is NaN or infinite.
    #[error("output time t_out[{index}] = {t} is not finite")]
    NonFiniteOutputTime {
        /// Index into `t_out`.
        index: usize,
        /// Its value.
        t: f64,
    },
    /// `t_out` is not non-decreasing.
    #[error("output times not sorted: t_out[{index}] = {t} < t_out[{}] = {prev}", index - 1)]
    UnsortedOutputTimes {
        /// Index of the first out-of-order entry.
        index: usize,
        /// Its value.
        t: f64,
        /// The preceding value.
        prev: f64,
    },
    /// An output time lies before `t0` (only forward integration is supported).
    #[error("output time t_out[{index}] = {t} lies before t0 = {t0}")]
    OutputTimeBeforeStart {
        /// Index into `t_out`.
        index: usize,
        /// Its value.
        t: f64,
        /// The start time.
        t0: f64,
    },
    /// An option is out of range.
    #[error("invalid option {name} = {value}: {reason}")]
    InvalidOption {
        /// Field name in [`OdeOptions`].
        name: &'static str,
        /// Its value.
        value: f64,
        /// What is required.
        reason: &'static str,
    },
    /// The RHS returned an error when evaluated at time `t` (a stage time,
    /// so possibly slightly beyond the last accepted step).
    #[error("right-hand side failed at t = {t}")]
    Rhs {
        /// Time of the failing evaluation.
        t: f64,
        /// The RHS error.
        source: E,
    },
    /// The RHS wrote a NaN or infinity into `dy`.
    #[error("right-hand side returned non-finite dy[{index}] = {value} at t = {t}")]
    NonFiniteDerivative {
        /// Time of the evaluation.
        t: f64,
        /// Component index.
        index: usize,
        /// Its value.
        value: f64,
    },
    /// The controller asked for a step below `h_min` or below 16 ulp of `t`
    /// (typically a singularity, e.g. finite-time blow-up, near `t`).
    #[error("step size underflow at t = {t}: h = {h}")]
    StepSizeUnderflow {
        /// Last accepted time.
        t: f64,
        /// The rejected step size.
        h: f64,
    },
    /// The stiff integrator's iteration matrix `I/(hγ) − J` stayed singular
    /// after halving the step five times.
    #[error("singular iteration matrix at t = {t}: h = {h}")]
    SingularMatrix {
        /// Last accepted time.
        t: f64,
        /// The last step size tried.
        h: f64,
    },
    /// The Jacobian had a NaN or infinity (stiff integrator).
    #[error("Jacobian entry ({row}, {col}) = {value} is not finite at t = {t}")]
    NonFiniteJacobian {
        /// Time of the evaluation.
        t: f64,
        /// Output (row) index.
        row: usize,
        /// State (column) index.
        col: usize,
        /// Its value.
        value: f64,
    },
    /// `max_steps` step attempts were made before reaching the end time.
    #[error("maximum number of steps ({max_steps}) reached at t = {t}")]
    TooManySteps {
        /// Last accepted time.
        t: f64,
        /// The limit.
        max_steps: usize,
    },
}

// Dormand–Prince 5(4) tableau, HNW I Sect. II.5 (as in `dopri5.f`).
const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
// 5th-order weights (= row 7 of A, hence FSAL).
const A71: f64 = 35.0 / 384.0;
const A73: f64 = 500.0 / 1113.0;
const A74: f64 = 125.0 / 192.0;
const A75: f64 = -2187.0 / 6784.0;
const A76: f64 = 11.0 / 84.0;
// Difference of 5th- and embedded 4th-order weights.
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;
// Dense output: Hairer's `contd5` coefficients (HNW I Sect. II.6).
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

// Step-size controller: Hairer's `dopri5.f` defaults. New step
// h_new = h / clamp(err^EXPO1 / err_old^BETA / SAFETY, 1/FAC_MAX, 1/FAC_MIN),
// i.e. h_new/h in [0.2, 10]; BETA = 0.04 is the Lund (PI) stabilisation.
const SAFETY: f64 = 0.9;
const FAC_MIN: f64 = 0.2;
const FAC_MAX: f64 = 10.0;
const BETA: f64 = 0.04;
const EXPO1: f64 = 0.2 - 0.75 * BETA;
/// A step shorter than this many ulp of `t` counts as underflow.
pub(crate) const UNDERFLOW_ULPS: f64 = 16.0;

/// Integrate `y' = f(t, y)`, `y(t0) = y0`, from `t0` to the last of `t_out`
/// and return the states at the times `t_out` (non-decreasing, all `>= t0`;
/// entries equal to `t0` get `y0` exactly, entries at a step end get that
/// step's result, others the 4th-order dense output of the enclosing step).
///
/// All buffers are allocated once up front; steps do not allocate. Invalid
/// input is reported as an error, never a panic.
pub fn solve<S: OdeSystem + ?Sized>(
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
/// holds the outputs reached before it (`sol.t` is cut to match), so a failed
/// run keeps its trajectory up to the failure.
pub fn solve_into<S: OdeSystem + ?Sized>(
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

fn solve_inner<S: OdeSystem + ?Sized>(
    sys: &mut S,
    t0: f64,
    y0: &[f64],
    t_out: &[f64],
    opts: &OdeOptions,
    sol: &mut Solution,
) -> Result<(), OdeError<S::Error>> {
    let Some((n, m, t_end, mut next)) = begin(sys.dim(), t0, y0, t_out, opts, sol)? else {
        return Ok(());
    };

    let stats = &mut sol.stats;
    let mut y = y0.to_vec();
    let mut y_new = vec![0.0; n];
    let mut y_stage = vec![0.0; n];
    let mut k1 = vec![0.0; n];
    let mut k2 = vec![0.0; n];
    let mut k3 = vec![0.0; n];
    let mut k4 = vec![0.0; n];
    let mut k5 = vec![0.0; n];
    let mut k6 = vec![0.0; n];
    let mut k7 = vec![0.0; n];
    // Dense-output coefficients of the current step (`rcont2..5` in contd5).
    let mut r2 = vec![0.0; n];
    let mut r3 = vec![0.0; n];
    let mut r4 = vec![0.0; n];
    let mut r5 = vec![0.0; n];

    let mut t = t0;
    eval(sys, stats, t, &y, &mut k1)?;
    let mut h = match opts.h_init {
        Some(h) => h.min(opts.h_max),
        None => initial_step(
            sys,
            stats,
            t,
            &y,
            &k1,
            (t_end - t).min(opts.h_max),
            opts,
            &mut y_stage,
            &mut k2,
        )?
        .max(opts.h_min),
    };
    let mut err_old: f64 = 1e-4;
    let mut last_rejected = false;

    loop {
        if stats.accepted_steps + stats.rejected_steps >= opts.max_steps {
            return Err(OdeError::TooManySteps {
                t,
                max_steps: opts.max_steps,
            });
        }
        if h.is_nan() || h < opts.h_min || h <= UNDERFLOW_ULPS * f64::EPSILON * t.abs() {
            return Err(OdeError::StepSizeUnderflow { t, h });
        }
        let last = t + 1.01 * h >= t_end;
        let t_new = if last { t_end } else { t + h };
        let h_step = t_new - t;
        let hs = h_step;

        for (i, v) in y_stage.iter_mut().enumerate() {
            *v = y[i] + hs * (A21 * k1[i]);
        }
        eval(sys, stats, t + C2 * hs, &y_stage, &mut k2)?;
        for (i, v) in y_stage.iter_mut().enumerate() {
            *v = y[i] + hs * (A31 * k1[i] + A32 * k2[i]);
        }
        eval(sys, stats, t + C3 * hs, &y_stage, &mut k3)?;
        for (i, v) in y_stage.iter_mut().enumerate() {
            *v = y[i] + hs * (A41 * k1[i] + A42 * k2[i] + A43 * k3[i]);
        }
        eval(sys, stats, t + C4 * hs, &y_stage, &mut k4)?;
        for (i, v) in y_stage.iter_mut().enumerate() {
            *v = y[i] + hs * (A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i]);
        }
        eval(sys, stats, t + C5 * hs, &y_stage, &mut k5)?;
        for (i, v) in y_stage.iter_mut().enumerate() {
            *v = y[i] + hs * (A61 * k1[i] + A62 * k2[i] + A63 * k3[i] + A64 * k4[i] + A65 * k5[i]);
        }
        eval(sys, stats, t_new, &y_stage, &mut k6)?;
        for (i, v) in y_new.iter_mut().enumerate() {
            *v = y[i] + hs * (A71 * k1[i] + A73 * k3[i] + A74 * k4[i] + A75 * k5[i] + A76 * k6[i]);
        }
        eval(sys, stats, t_new, &y_new, &mut k7)?;

        let mut sum = 0.0;
        let mut finite = true;
        for i in 0..n {
            let e =
                hs * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] + E7 * k7[i]);
            let sk = opts.atol + opts.rtol * y[i].abs().max(y_new[i].abs());
            sum += (e / sk) * (e / sk);
            finite &= y_new[i].is_finite();
        }
        let err = (sum / n as f64).sqrt();

        if !(finite && err.is_finite()) {
            // Overflowing trial state: retry with the largest allowed cut.
            stats.rejected_steps += 1;
            last_rejected = true;
            h = FAC_MIN * h_step;
            continue;
        }

        let fac11 = err.powf(EXPO1);
        if err <= 1.0 {
            stats.accepted_steps += 1;
            let fac = (fac11 / err_old.powf(BETA) / SAFETY).clamp(1.0 / FAC_MAX, 1.0 / FAC_MIN);
            let mut h_new = (h_step / fac).min(opts.h_max);
            if last_rejected {
                h_new = h_new.min(h_step);
            }
            err_old = err.max(1e-4);
            last_rejected = false;

            // Outputs inside (t, t_new].
            let mut dense_ready = false;
            while next < m && t_out[next] <= t_new {
                let to = t_out[next];
                if to == t_new {
                    sol.y.extend_from_slice(&y_new);
                } else {
                    if !dense_ready {
                        for i in 0..n {
                            let ydiff = y_new[i] - y[i];
                            let bspl = hs * k1[i] - ydiff;
                            r2[i] = ydiff;
                            r3[i] = bspl;
                            r4[i] = ydiff - hs * k7[i] - bspl;
                            r5[i] = hs
                                * (D1 * k1[i]
                                    + D3 * k3[i]
                                    + D4 * k4[i]
                                    + D5 * k5[i]
                                    + D6 * k6[i]
                                    + D7 * k7[i]);
                        }
                        dense_ready = true;
                    }
                    let th = (to - t) / hs;
                    let th1 = 1.0 - th;
                    sol.y.extend(
                        (0..n).map(|i| {
                            y[i] + th * (r2[i] + th1 * (r3[i] + th * (r4[i] + th1 * r5[i])))
                        }),
                    );
                }
                next += 1;
            }

            t = t_new;
            std::mem::swap(&mut y, &mut y_new);
            std::mem::swap(&mut k1, &mut k7); // FSAL
            if last {
                debug_assert_eq!(next, m);
                return Ok(());
            }
            h = h_new;
        } else {
            stats.rejected_steps += 1;
            last_rejected = true;
            h = h_step / (fac11 / SAFETY).min(1.0 / FAC_MIN);
        }
    }
}

/// What both integrators do first: the problem checked, the output
/// reserved, the samples at `t ≤ t0` written. `None`: nothing is left to
/// integrate; else `(dim, samples, t_end, next sample)`.
pub(crate) fn begin<E>(
    n: usize,
    t0: f64,
    y0: &[f64],
    t_out: &[f64],
    opts: &OdeOptions,
    sol: &mut Solution,
) -> Result<Option<(usize, usize, f64, usize)>, OdeError<E>> {
    check_problem(n, t0, y0, t_out, opts)?;
    let m = t_out.len();
    sol.y.reserve(n * m);
    sol.stats = Stats::default();
    let mut next = 0;
    while next < m && t_out[next] <= t0 {
        sol.y.extend_from_slice(y0);
        next += 1;
    }
    Ok((next < m).then(|| (n, m, t_out[m - 1], next)))
}

/// The checks every solver makes before its first evaluation: options,
/// dimensions, finite start, sorted output times not before `t0`.
pub(crate) fn check_problem<E>(
    n: usize,
    t0: f64,
    y0: &[f64],
    t_out: &[f64],
    opts: &OdeOptions,
) -> Result<(), OdeError<E>> {
    validate_options(opts)?;
    if n == 0 {
        return Err(OdeError::ZeroDimension);
    }
    if y0.len() != n {
        return Err(OdeError::DimensionMismatch {
            expected: n,
            got: y0.len(),
        });
    }
    if !t0.is_finite() {
        return Err(OdeError::NonFiniteStartTime { t0 });
    }
    if let Some((index, &value)) = y0.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(OdeError::NonFiniteInitialState { index, value });
    }
    validate_output_times(t0, t_out)
}

/// Evaluate the RHS, count it, and turn failures and non-finite output into errors.
pub(crate) fn eval<S: OdeSystem + ?Sized>(
    sys: &mut S,
    stats: &mut Stats,
    t: f64,
    y: &[f64],
    dy: &mut [f64],
) -> Result<(), OdeError<S::Error>> {
    stats.rhs_evals += 1;
    sys.rhs(t, y, dy)
        .map_err(|source| OdeError::Rhs { t, source })?;
    if let Some((index, &value)) = dy.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(OdeError::NonFiniteDerivative { t, index, value });
    }
    Ok(())
}

/// Hairer's `hinit` (HNW I Sect. II.4, "Starting step size"), with RMS norms:
/// make the explicit Euler step's local error ~0.01 in the tolerance norm,
/// then refine with a finite-difference estimate of the second derivative.
#[allow(clippy::too_many_arguments)]
pub(crate) fn initial_step<S: OdeSystem + ?Sized>(
    sys: &mut S,
    stats: &mut Stats,
    t0: f64,
    y0: &[f64],
    f0: &[f64],
    h_cap: f64,
    opts: &OdeOptions,
    y1: &mut [f64],
    f1: &mut [f64],
) -> Result<f64, OdeError<S::Error>> {
    let n = y0.len() as f64;
    let sk = |i: usize| opts.atol + opts.rtol * y0[i].abs();
    let mut dnf = 0.0;
    let mut dny = 0.0;
    for i in 0..y0.len() {
        dnf += (f0[i] / sk(i)).powi(2);
        dny += (y0[i] / sk(i)).powi(2);
    }
    dnf /= n;
    dny /= n;
    let mut h = if dnf <= 1e-10 || dny <= 1e-10 {
        1e-6
    } else {
        0.01 * (dny / dnf).sqrt()
    };
    h = h.min(h_cap);
    for (i, v) in y1.iter_mut().enumerate() {
        *v = y0[i] + h * f0[i];
    }
    eval(sys, stats, t0 + h, y1, f1)?;
    let mut der2 = 0.0;
    for i in 0..y0.len() {
        der2 += ((f1[i] - f0[i]) / sk(i)).powi(2);
    }
    let der2 = (der2 / n).sqrt() / h;
    let der12 = der2.max(dnf.sqrt());
    let h1 = if der12 <= 1e-15 {
        (h * 1e-3).max(1e-6)
    } else {
        (0.01 / der12).powf(0.2)
    };
    Ok((100.0 * h).min(h1).min(h_cap))
}

fn validate_options<E>(o: &OdeOptions) -> Result<(), OdeError<E>> {
    let bad = |name, value, reason| {
        Err(OdeError::InvalidOption {
            name,
            value,
            reason,
        })
    };
    if !(o.rtol.is_finite() && o.rtol > 0.0) {
        return bad("rtol", o.rtol, "must be positive and finite");
    }
    if !(o.atol.is_finite() && o.atol > 0.0) {
        return bad("atol", o.atol, "must be positive and finite");
    }
    if o.h_max.is_nan() || o.h_max <= 0.0 {
        return bad("h_max", o.h_max, "must be positive");
    }
    if !(o.h_min.is_finite() && o.h_min >= 0.0) {
        return bad("h_min", o.h_min, "must be non-negative and finite");
    }
    if o.h_min > o.h_max {
        return bad("h_min", o.h_min, "must not exceed h_max");
    }
    if let Some(h) = o.h_init {
        if !(h.is_finite() && h > 0.0) {
            return bad("h_init", h, "must be positive and finite");
        }
        if h < o.h_min {
            return bad("h_init", h, "must not be below h_min");
        }
    }
    Ok(())
}

fn validate_output_times<E>(t0: f64, t_out: &[f64]) -> Result<(), OdeError<E>> {
    if t_out.is_empty() {
        return Err(OdeError::NoOutputTimes);
    }
    for (index, &t) in t_out.iter().enumerate() {
        if !t.is_finite() {
            return Err(OdeError::NonFiniteOutputTime { index, t });
        }
        if t < t0 {
            return Err(OdeError::OutputTimeBeforeStart { index, t, t0 });
        }
        if index > 0 && t < t_out[index - 1] {
            return Err(OdeError::UnsortedOutputTimes {
                index,
                t,
                prev: t_out[index - 1],
            });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::convert::Infallible;
    use std::f64::consts::PI;

    type RhsFn = fn(f64, &[f64], &mut [f64]) -> Result<(), Infallible>;
    type Sys = FnSystem<RhsFn, Infallible>;
    type Tweak = fn(&mut OdeOptions);

    fn decay() -> Sys {
        from_fn(1, |_t, y, dy| {
            dy[0] = -y[0];
            Ok(())
        })
    }

    fn oscillator() -> Sys {
        from_fn(2, |_t, y, dy| {
            dy[0] = y[1];
            dy[1] = -y[0];
            Ok(())
        })
    }

    fn riccati() -> Sys {
        from_fn(1, |_t, y, dy| {
            dy[0] = y[0] * y[0];
            Ok(())
        })
    }

    fn tol(rtol: f64, atol: f64) -> OdeOptions {
        OdeOptions {
            rtol,
            atol,
            ..OdeOptions::default()
        }
    }

    fn decay_error_at_1(rtol: f64) -> f64 {
        let sol = solve(&mut decay(), 0.0, &[1.0], &[1.0], &tol(rtol, rtol * 1e-2)).unwrap();
        (sol.y[0] - (-1.0f64).exp()).abs()
    }

    #[test]
    fn exponential_decay_error_within_small_multiple_of_tolerance() {
        let opts = OdeOptions::default();
        let sol = solve(&mut decay(), 0.0, &[1.0], &[1.0], &opts).unwrap();
        let exact = (-1.0f64).exp();
        let err = (sol.y[0] - exact).abs();
        let scale = opts.atol + opts.rtol * exact;
        eprintln!("decay: err = {err:e}, err/scale = {}", err / scale);
        assert!(err < 5.0 * scale, "err = {err:e}, scale = {scale:e}");
    }

    #[test]
    fn exponential_decay_global_error_shrinks_with_rtol() {
        let coarse = decay_error_at_1(1e-4);
        let fine = decay_error_at_1(1e-8);
        eprintln!("decay: err(1e-4) = {coarse:e}, err(1e-8) = {fine:e}");
        assert!(coarse < 1e-3);
        assert!(fine < 1e-7);
        // Four decades of tolerance must buy at least two and a half decades.
        assert!(fine * 300.0 < coarse, "coarse {coarse:e}, fine {fine:e}");
    }

    #[test]
    fn harmonic_oscillator_ten_periods_energy_and_phase() {
        let t_end = 20.0 * PI;
        let sol = solve(
            &mut oscillator(),
            0.0,
            &[1.0, 0.0],
            &[t_end],
            &tol(1e-10, 1e-12),
        )
        .unwrap();
        let (x, v) = (sol.y[0], sol.y[1]);
        let energy_err = (0.5 * (x * x + v * v) - 0.5).abs();
        // Exact solution (cos t, -sin t): phase is atan2(-v, x) = t mod 2π = 0.
        let phase_err = (-v).atan2(x).abs();
        eprintln!(
            "oscillator: energy err {energy_err:e}, phase err {phase_err:e}, {:?}",
            sol.stats
        );
        assert!(energy_err < 1e-8, "energy err {energy_err:e}");
        assert!(phase_err < 1e-8, "phase err {phase_err:e}");
    }

    #[test]
    fn dense_output_matches_exact_solution_between_steps() {
        let t_end = 20.0 * PI;
        let m = 1000;
        // Irrational-ish offsets, so no output coincides with a step end.
        let t_out: Vec<f64> = (1..m)
            .map(|k| t_end * (k as f64 - 0.37) / m as f64)
            .chain([t_end])
            .collect();
        let opts = tol(1e-10, 1e-12);
        let y0 = [1.0, 0.0];
        let sol = solve(&mut oscillator(), 0.0, &y0, &t_out, &opts).unwrap();
        let end_only = solve(&mut oscillator(), 0.0, &y0, &[t_end], &opts).unwrap();
        assert_eq!(sol.len(), m);
        // Same steps as without intermediate outputs: outputs are interpolated,
        // not obtained by shortening steps.
        assert_eq!(sol.stats, end_only.stats);
        assert_eq!(sol.state(m - 1), Some(&end_only.y[..]));
        let max_err = sol
            .t
            .iter()
            .zip(sol.states())
            .map(|(&t, y)| (y[0] - t.cos()).abs().max((y[1] + t.sin()).abs()))
            .fold(0.0, f64::max);
        eprintln!("dense: max err {max_err:e}, {:?}", sol.stats);
        assert!(max_err < 1e-8, "max err {max_err:e}");
    }

    #[test]
    fn dense_output_interior_error_is_fifth_power_of_step() {
        // One forced step of size h; interpolate at h/2. The continuous
        // extension is 4th order, so its local error scales like h^5.
        let interior_err = |h: f64| {
            let opts = OdeOptions {
                rtol: 1.0,
                atol: 1.0,
                h_init: Some(h),
                h_max: h,
                ..OdeOptions::default()
            };
            let sol = solve(&mut decay(), 0.0, &[1.0], &[0.5 * h, h], &opts).unwrap();
            assert_eq!(sol.stats.accepted_steps, 1);
            assert_eq!(sol.stats.rejected_steps, 0);
            (sol.y[0] - (-0.5 * h).exp()).abs()
        };
        let e1 = interior_err(0.4);
        let e2 = interior_err(0.2);
        let e3 = interior_err(0.1);
        eprintln!(
            "dense order: {e1:e} {e2:e} {e3:e}, ratios {} {}",
            e1 / e2,
            e2 / e3
        );
        for ratio in [e1 / e2, e2 / e3] {
            assert!((20.0..45.0).contains(&ratio), "ratio {ratio}");
        }
    }

    #[test]
    fn riccati_matches_closed_form_before_blowup() {
        // y' = y², y(0) = 1 has y = 1/(1 - t); y(0.9) = 10.
        let t_out = [0.5, 0.8, 0.9];
        let sol = solve(&mut riccati(), 0.0, &[1.0], &t_out, &tol(1e-10, 1e-12)).unwrap();
        let max_rel = t_out
            .iter()
            .zip(&sol.y)
            .map(|(&t, &y)| (y * (1.0 - t) - 1.0).abs())
            .fold(0.0, f64::max);
        eprintln!("riccati: max rel err {max_rel:e}, {:?}", sol.stats);
        assert!(max_rel < 1e-8, "max rel err {max_rel:e}");
    }

    #[test]
    fn arenstorf_orbit_closes_after_one_period() {
        // Restricted three-body problem (Arenstorf orbit), HNW I Sect. II.0.
        const MU: f64 = 0.012277471;
        const PERIOD: f64 = 17.065_216_560_157_96;
        let mut sys = from_fn(4, |_t, y: &[f64], dy: &mut [f64]| {
            let mu1 = 1.0 - MU;
            let d1 = ((y[0] + MU).powi(2) + y[1].powi(2)).powf(1.5);
            let d2 = ((y[0] - mu1).powi(2) + y[1].powi(2)).powf(1.5);
            dy[0] = y[2];
            dy[1] = y[3];
            dy[2] = y[0] + 2.0 * y[3] - mu1 * (y[0] + MU) / d1 - MU * (y[0] - mu1) / d2;
            dy[3] = y[1] - 2.0 * y[2] - mu1 * y[1] / d1 - MU * y[1] / d2;
            Ok::<(), Infallible>(())
        });
        let y0 = [0.994, 0.0, 0.0, -2.001_585_106_379_082_5];
        let sol = solve(&mut sys, 0.0, &y0, &[PERIOD], &tol(1e-10, 1e-10)).unwrap();
        let dist = ((sol.y[0] - y0[0]).powi(2) + (sol.y[1] - y0[1]).powi(2)).sqrt();
        eprintln!("arenstorf: closure distance {dist:e}, {:?}", sol.stats);
        assert!(dist < 1e-5, "closure distance {dist:e}");
        assert!(sol.stats.rejected_steps > 0, "controller never rejected");
    }

    #[test]
    fn many_decoupled_damped_oscillators_36_states() {
        // 18 damped oscillators x'' + 2ζω x' + ω² x = 0, underdamped.
        let n_osc = 18;
        let params: Vec<(f64, f64)> = (0..n_osc)
            .map(|k| (0.5 + 0.25 * k as f64, 0.02 * k as f64))
            .collect();
        let p = params.clone();
        let mut sys = from_fn(2 * n_osc, move |_t, y: &[f64], dy: &mut [f64]| {
            for (k, &(w, z)) in p.iter().enumerate() {
                dy[2 * k] = y[2 * k + 1];
                dy[2 * k + 1] = -w * w * y[2 * k] - 2.0 * z * w * y[2 * k + 1];
            }
            Ok::<(), Infallible>(())
        });
        let y0: Vec<f64> = (0..n_osc).flat_map(|_| [1.0, 0.0]).collect();
        let t_out: Vec<f64> = (1..=50).map(|k| 0.2 * k as f64).collect();
        let sol = solve(&mut sys, 0.0, &y0, &t_out, &tol(1e-9, 1e-11)).unwrap();
        let mut max_err: f64 = 0.0;
        for (&t, y) in sol.t.iter().zip(sol.states()) {
            for (k, &(w, z)) in params.iter().enumerate() {
                let wd = w * (1.0 - z * z).sqrt();
                let x = (-z * w * t).exp() * ((wd * t).cos() + z * w / wd * (wd * t).sin());
                max_err = max_err.max((y[2 * k] - x).abs());
            }
        }
        eprintln!("36 states: max err {max_err:e}, {:?}", sol.stats);
        assert!(max_err < 1e-7, "max err {max_err:e}");
    }

    #[test]
    fn step_count_plausible_and_rhs_evals_follow_fsal_formula() {
        let sol = solve(&mut decay(), 0.0, &[1.0], &[1.0], &OdeOptions::default()).unwrap();
        let s = sol.stats;
        eprintln!("auto h_init: {s:?}");
        assert!((5..=60).contains(&s.accepted_steps), "{s:?}");
        // Initial f(t0, y0), one extra for the automatic initial step, then 6 per attempt.
        assert_eq!(s.rhs_evals, 6 * (s.accepted_steps + s.rejected_steps) + 2);

        let opts = OdeOptions {
            h_init: Some(0.5),
            ..OdeOptions::default()
        };
        let sol = solve(&mut decay(), 0.0, &[1.0], &[1.0], &opts).unwrap();
        let s = sol.stats;
        eprintln!("h_init 0.5: {s:?}");
        assert!(
            s.rejected_steps >= 1,
            "a 0.5 first step must be rejected: {s:?}"
        );
        assert_eq!(s.rhs_evals, 6 * (s.accepted_steps + s.rejected_steps) + 1);
    }

    #[test]
    fn output_times_equal_to_t0_need_no_integration() {
        let sol = solve(
            &mut decay(),
            2.0,
            &[3.0],
            &[2.0, 2.0],
            &OdeOptions::default(),
        )
        .unwrap();
        assert_eq!(sol.y, vec![3.0, 3.0]);
        assert_eq!(sol.stats, Stats::default());
        // Repeated output times in the interior give identical states.
        let sol = solve(
            &mut decay(),
            0.0,
            &[1.0],
            &[0.3, 0.3, 1.0],
            &OdeOptions::default(),
        )
        .unwrap();
        assert_eq!(sol.y[0], sol.y[1]);
        assert_eq!(sol.state(2), Some(&sol.y[2..3]));
        assert_eq!(sol.state(3), None);
    }

    #[test]
    fn rhs_error_stops_solve_with_time_and_source() {
        let mut sys = from_fn(1, |t, y: &[f64], dy: &mut [f64]| {
            if t > 0.5 {
                return Err(format!("model broke at {t}"));
            }
            dy[0] = -y[0];
            Ok(())
        });
        let res = solve(&mut sys, 0.0, &[1.0], &[1.0], &OdeOptions::default());
        match res {
            Err(OdeError::Rhs { t, source }) => {
                eprintln!("rhs error at t = {t}");
                assert!(t > 0.5 && t <= 0.6, "t = {t}");
                assert!(source.starts_with("model broke at"));
            }
            other => panic!("expected Rhs error, got {other:?}"),
        }
    }

    #[test]
    fn non_finite_derivative_is_an_error_with_time() {
        let mut sys = from_fn(1, |t, _y: &[f64], dy: &mut [f64]| {
            dy[0] = if t > 0.25 { f64::NAN } else { 1.0 };
            Ok::<(), Infallible>(())
        });
        match solve(&mut sys, 0.0, &[0.0], &[1.0], &OdeOptions::default()) {
            Err(OdeError::NonFiniteDerivative { t, index, value }) => {
                assert!(t > 0.25 && t < 1.0, "t = {t}");
                assert_eq!(index, 0);
                assert!(value.is_nan());
            }
            other => panic!("expected NonFiniteDerivative, got {other:?}"),
        }
    }

    #[test]
    fn blowup_reports_step_size_underflow_near_singularity() {
        let res = solve(&mut riccati(), 0.0, &[1.0], &[2.0], &OdeOptions::default());
        match res {
            Err(OdeError::StepSizeUnderflow { t, h }) => {
                eprintln!("underflow at t = {t}, h = {h:e}, t - 1 = {:e}", t - 1.0);
                // The numerical blow-up time differs from 1 by the accumulated
                // relative error (~ rtol), not by the step size.
                assert!((t - 1.0).abs() < 1e-5, "t = {t}");
                assert!(h > 0.0 && h <= 16.0 * f64::EPSILON);
            }
            other => panic!("expected StepSizeUnderflow, got {other:?}"),
        }
    }

    #[test]
    fn h_min_triggers_step_size_underflow() {
        let opts = OdeOptions {
            h_min: 1e-3,
            ..OdeOptions::default()
        };
        match solve(&mut riccati(), 0.0, &[1.0], &[2.0], &opts) {
            Err(OdeError::StepSizeUnderflow { t, h }) => {
                assert!(h < 1e-3);
                assert!(t > 0.9 && t < 1.0, "t = {t}");
            }
            other => panic!("expected StepSizeUnderflow, got {other:?}"),
        }
    }

    #[test]
    fn max_steps_limit_is_enforced() {
        let opts = OdeOptions {
            max_steps: 10,
            ..OdeOptions::default()
        };
        match solve(&mut oscillator(), 0.0, &[1.0, 0.0], &[100.0], &opts) {
            Err(OdeError::TooManySteps { t, max_steps }) => {
                assert_eq!(max_steps, 10);
                assert!(t > 0.0 && t < 100.0);
            }
            other => panic!("expected TooManySteps, got {other:?}"),
        }
    }

    #[test]
    fn bad_inputs_give_specific_errors() {
        let ok = OdeOptions::default();
        let run = |t0: f64, y0: &[f64], t_out: &[f64], opts: &OdeOptions| {
            solve(&mut decay(), t0, y0, t_out, opts).unwrap_err()
        };
        assert!(matches!(
            run(0.0, &[1.0, 2.0], &[1.0], &ok),
            OdeError::DimensionMismatch {
                expected: 1,
                got: 2
            }
        ));
        assert!(matches!(
            run(0.0, &[], &[1.0], &ok),
            OdeError::DimensionMismatch {
                expected: 1,
                got: 0
            }
        ));
        assert!(matches!(
            run(0.0, &[f64::NAN], &[1.0], &ok),
            OdeError::NonFiniteInitialState { index: 0, .. }
        ));
        assert!(matches!(
            run(0.0, &[f64::INFINITY], &[1.0], &ok),
            OdeError::NonFiniteInitialState { index: 0, .. }
        ));
        assert!(matches!(
            run(f64::NAN, &[1.0], &[1.0], &ok),
            OdeError::NonFiniteStartTime { .. }
        ));
        assert!(matches!(
            run(0.0, &[1.0], &[], &ok),
            OdeError::NoOutputTimes
        ));
        assert!(matches!(
            run(0.0, &[1.0], &[0.5, 0.2, 1.0], &ok),
            OdeError::UnsortedOutputTimes { index: 1, .. }
        ));
        assert!(matches!(
            run(0.0, &[1.0], &[0.5, f64::NAN], &ok),
            OdeError::NonFiniteOutputTime { index: 1, .. }
        ));
        assert!(matches!(
            run(0.0, &[1.0], &[0.5, f64::INFINITY], &ok),
            OdeError::NonFiniteOutputTime { index: 1, .. }
        ));
        assert!(matches!(
            run(1.0, &[1.0], &[0.5, 2.0], &ok),
            OdeError::OutputTimeBeforeStart { index: 0, .. }
        ));
        let with = |f: Tweak| {
            let mut o = OdeOptions::default();
            f(&mut o);
            o
        };
        let cases: [(Tweak, &str); 11] = [
            (|o| o.rtol = 0.0, "rtol"),
            (|o| o.rtol = -1e-6, "rtol"),
            (|o| o.rtol = f64::NAN, "rtol"),
            (|o| o.atol = 0.0, "atol"),
            (|o| o.atol = f64::INFINITY, "atol"),
            (|o| o.h_init = Some(0.0), "h_init"),
            (|o| o.h_init = Some(f64::NAN), "h_init"),
            (|o| o.h_max = 0.0, "h_max"),
            (|o| o.h_min = -1.0, "h_min"),
            (
                |o| {
                    o.h_max = 1.0;
                    o.h_min = 2.0;
                },
                "h_min",
            ),
            (
                |o| {
                    o.h_min = 0.1;
                    o.h_init = Some(0.01);
                },
                "h_init",
            ),
        ];
        for (f, expected) in cases {
            match run(0.0, &[1.0], &[1.0], &with(f)) {
                OdeError::InvalidOption { name, .. } => assert_eq!(name, expected),
                other => panic!("expected InvalidOption({expected}), got {other:?}"),
            }
        }
        let mut zero = from_fn(
            0,
            |_t, _y: &[f64], _dy: &mut [f64]| Ok::<(), Infallible>(()),
        );
        assert!(matches!(
            solve(&mut zero, 0.0, &[], &[1.0], &ok),
            Err(OdeError::ZeroDimension)
        ));
    }

    #[test]
    fn error_type_implements_std_error_with_source() {
        #[derive(Debug, thiserror::Error)]
        #[error("boom")]
        struct Boom;
        let mut sys = from_fn(1, |_t, _y: &[f64], _dy: &mut [f64]| Err(Boom));
        let err = solve(&mut sys, 0.0, &[1.0], &[1.0], &OdeOptions::default()).unwrap_err();
        let dyn_err: &dyn std::error::Error = &err;
        assert_eq!(dyn_err.to_string(), "right-hand side failed at t = 0");
        assert_eq!(
            dyn_err.source().map(|s| s.to_string()).as_deref(),
            Some("boom")
        );
    }
}
