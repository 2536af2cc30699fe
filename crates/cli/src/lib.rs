//! `quadtail`: statics, dynamics and simulation of a quadruped with a tail.
//!
//! The command line as a library, so that it runs in-process in tests:
//! [`main_with`] takes the arguments and the two output streams and returns
//! the exit code. Exit codes: 0 done (also when stdout is a closed pipe),
//! 1 an error (one line on stderr naming the file or flag, the field and
//! the value), 2 a usage error (clap's message).

use clap::{Args, Parser, Subcommand, ValueEnum};
use quadtail::control::CableLaw;
use quadtail::engine::Engine;
use quadtail::generated::EngineKind;
use quadtail::ode::Integrator;
use quadtail::scenario::{write_trajectory_csv, Scenario};
use quadtail::statics::static_inputs;
use quadtail_model::file::{same_file, write_atomic_with};
use quadtail_model::{BaseMode, Model, ModelFile, TailKind};
use quadtail_study::experiments::{all_runs, Experiment, RunSpec};
use quadtail_study::report;
use quadtail_study::sweep::{self, Shard, Space};
use serde_json::json;
use std::ffi::OsString;
use std::io::Write;
use std::path::{Path, PathBuf};

#[derive(Parser)]
#[command(
    name = "quadtail",
    version,
    about = "Whole-body dynamics of a quadruped with a robotic tail"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Minimum-norm static actuator inputs at the initial pose, legs first.
    Statics {
        #[command(flatten)]
        model: ModelArgs,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Inverse dynamics, mass matrix and actuation at a given state.
    Dynamics {
        #[command(flatten)]
        model: ModelArgs,
        #[command(flatten)]
        state: StateArgs,
        /// Accelerations q̈, comma-separated; default 0.
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        qdd: Option<Vec<f64>>,
        #[arg(long)]
        json: bool,
    },
    /// Exact derivatives of the inverse and forward dynamics at a state (the reference model on dual numbers): ∂τ/∂q, ∂τ/∂q̇, ∂q̈/∂q, ∂q̈/∂q̇, ∂q̈/∂u.
    Derivatives {
        #[command(flatten)]
        model: ModelArgs,
        #[command(flatten)]
        state: StateArgs,
        /// Accelerations q̈ of the inverse dynamics, comma-separated; default 0.
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        qdd: Option<Vec<f64>>,
        /// Inputs u of the forward dynamics (12 leg torques, then the tail's), comma-separated; default 0.
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        u: Option<Vec<f64>>,
        #[arg(long)]
        json: bool,
    },
    /// The continuous-time linearization δẋ = A δx + B δu of the dynamics, x = [q; q̇], about a state and input (default: the initial pose at rest under its minimum-norm static inputs; an equilibrium where those hold the tail, which the printed q̈ shows).
    Linearize {
        #[command(flatten)]
        model: ModelArgs,
        #[command(flatten)]
        state: StateArgs,
        /// Inputs u, comma-separated; default: the minimum-norm static inputs at q.
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        u: Option<Vec<f64>>,
        #[arg(long)]
        json: bool,
    },
    /// One open-loop run from rest, written to DIR/trajectory.csv.
    Simulate {
        /// The scenario file (TOML).
        scenario: PathBuf,
        /// Output folder (created if missing).
        #[arg(long)]
        out: PathBuf,
        #[command(flatten)]
        engine: EngineArg,
    },
    /// Writes the generated dynamics of a model file as a standalone no_std crate.
    Codegen {
        /// The model file (TOML).
        #[arg(long)]
        model: PathBuf,
        /// Output folder of the crate: missing, empty, or written by codegen before.
        #[arg(long)]
        out: PathBuf,
        /// Write into a folder that has other files (never over the model file).
        #[arg(long)]
        force: bool,
        /// Also the C interface: `src/ffi.rs`, the header `include/<name>.h`
        /// (cbindgen) and a static library.
        #[arg(long)]
        c: bool,
    },
    /// Runs E1–E4 of Sect. 5 in both base modes: CSVs, figures and summary.md in DIR.
    Reproduce {
        /// Output folder (created if missing).
        #[arg(long)]
        out: PathBuf,
        /// Base modes to run, comma-separated.
        #[arg(long, value_delimiter = ',', default_value = "exact,paper")]
        modes: Vec<BaseMode>,
        #[command(flatten)]
        engine: EngineArg,
        #[command(flatten)]
        integrator: IntegratorArg,
    },
    /// One experiment alone (e1, e2, e3, e4): its runs, CSVs and summary in DIR.
    Experiment {
        /// e1, e2, e3 or e4
        name: Experiment,
        /// Only this angle (θ_b in E1, θ_com in E2; degrees).
        #[arg(long)]
        angle: Option<f64>,
        /// Only runs with this tail.
        #[arg(long)]
        tail: Option<TailKind>,
        /// Only E4's USRT runs under this cable law, and the other tails'
        /// runs (loose: the study's; tracking; bang-bang, torso held only).
        #[arg(long, value_enum)]
        cable: Option<CableArg>,
        #[arg(long, value_delimiter = ',', default_value = "exact")]
        modes: Vec<BaseMode>,
        #[arg(long)]
        out: PathBuf,
        #[command(flatten)]
        engine: EngineArg,
        #[command(flatten)]
        integrator: IntegratorArg,
    },
    /// Runs one experiment on every design of a space file: DIR/rows/*.csv and DIR/results.csv.
    Sweep {
        /// The design-space file (TOML): model, [[parameter]], [experiment].
        space: PathBuf,
        /// Output folder: new, empty, or this sweep's (then finished points are skipped).
        #[arg(long)]
        out: PathBuf,
        /// Only this share K of N (1 ≤ K ≤ N): the points whose index ≡ K−1 mod N.
        #[arg(long, default_value = "1/1")]
        shard: Shard,
        /// Points run in parallel (default: all cores).
        #[arg(long, value_parser = clap::value_parser!(u16).range(1..=4096))]
        jobs: Option<u16>,
    },
    /// Maximises a space's stabilisation metric over its continuous parameters (L-BFGS, gradients by forward sensitivities); prints each iteration and the optimum.
    Optimize {
        /// The design-space file (TOML) of `sweep`: its [[parameter]] ranges are the box.
        space: PathBuf,
        /// Output folder for result.toml and optimum.toml (the best design's model file): new, empty, or written by optimize before.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Starting values of the varied parameters, in the space's order, comma-separated (default: the middle of each range; a value on a bound starts 0.1 % of the range inside it).
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        start: Option<Vec<f64>>,
        /// The most L-BFGS iterations.
        #[arg(long, default_value_t = 50, value_parser = clap::value_parser!(u64).range(1..=10_000))]
        max_iters: u64,
        /// The experiment (its name, e.g. e2_40) of a space that runs several.
        #[arg(long)]
        experiment: Option<String>,
        /// What is maximised: net_rotation_deg (|(Δφx, Δφy, Δφz)|) or net_rotation_per_kg_deg (over the tail mass).
        #[arg(long, default_value = "net_rotation_deg")]
        objective: quadtail_study::optimize::Objective,
    },
    /// Merges the folders of a sweep's shards into one, with its results.csv.
    SweepMerge {
        /// The shard folders (`sweep --out` of each).
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Output folder: new, empty, or of the same sweep.
        #[arg(long)]
        out: PathBuf,
    },
    /// Pareto fronts of sweep results (net rotation vs tail mass and peak tail input, per tail): summary.md, pareto.svg, pareto.png.
    Pareto {
        /// Sweep folders (`sweep --out` or `sweep-merge --out`) of one experiment, with their results.csv.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Output folder: new, empty, or written by pareto before (default: the first DIR's `pareto`).
        #[arg(long)]
        out: Option<PathBuf>,
        /// The experiment (its name, e.g. e2_40) of sweeps that ran several per design.
        #[arg(long)]
        experiment: Option<String>,
    },
}

#[derive(Args)]
struct ModelArgs {
    /// Tail: pendulum, r3 or usrt (all three when neither --tail nor --model is given).
    #[arg(long)]
    tail: Option<TailKind>,
    /// A model file (TOML) instead of a built-in tail.
    #[arg(long, conflicts_with = "tail")]
    model: Option<PathBuf>,
    /// Base kinematics: exact (default) or paper (Eq. 5–6 as printed).
    #[arg(long, default_value = "exact")]
    base: BaseMode,
    #[command(flatten)]
    engine: EngineArg,
}

/// `--q` and `--qd` of the commands that evaluate at a state.
#[derive(Args)]
struct StateArgs {
    /// Generalized coordinates q (m, rad), comma-separated; default: the initial pose.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    q: Option<Vec<f64>>,
    /// Velocities q̇, comma-separated; default 0.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    qd: Option<Vec<f64>>,
}

impl StateArgs {
    /// `(q, q̇)` for `model`, defaults filled in, lengths checked.
    fn get(self, model: &Model) -> Result<(Vec<f64>, Vec<f64>), String> {
        let n = model.n();
        let q = vector_arg("q", self.q, model.initial_q(&vec![0.0; n - 6]))?;
        let qd = vector_arg("qd", self.qd, vec![0.0; n])?;
        Ok((q, qd))
    }
}

#[derive(Args, Clone, Copy)]
struct EngineArg {
    /// Who evaluates the dynamics: generated (flat traced code) or reference (the generic model code on f64).
    #[arg(long = "engine", default_value = "generated")]
    kind: EngineKind,
    /// Say on stderr which engine runs: for the generated one, folded or parametric code, and whose.
    #[arg(long)]
    verbose: bool,
}

/// `--integrator` of `experiment` and `reproduce`.
#[derive(Args, Clone, Copy)]
struct IntegratorArg {
    /// The integrator of every run, at the paper's tolerances (rtol 1e-6, atol 1e-8) for either: there RODAS4's final states are as close to a tight run as DOPRI5's on every run of E1–E4. RODAS4 is about 2× faster on E4's stiff USRT runs and 3–6× slower on the PT's (docs/integrators.md).
    #[arg(long = "integrator", value_enum, default_value_t = Method::Dopri5)]
    method: Method,
}

/// The values of `--integrator`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum Method {
    /// Dormand–Prince 4(5), explicit: the paper's (MATLAB's ode45)
    Dopri5,
    /// RODAS4, a linearly implicit Rosenbrock 4(3) method, for stiff runs (E4's USRT)
    Rodas4,
}

/// The values of `--cable`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum CableArg {
    /// the study's PD moment law, which lags its plan
    Loose,
    /// computed torque on each segment's bending
    Tracking,
    /// full tension or none
    BangBang,
}

impl CableArg {
    fn law(self) -> CableLaw {
        match self {
            CableArg::Loose => CableLaw::Loose,
            CableArg::Tracking => CableLaw::Tracking,
            CableArg::BangBang => CableLaw::BangBang,
        }
    }
}

impl IntegratorArg {
    fn integrator(self) -> Integrator {
        match self.method {
            Method::Dopri5 => Integrator::Dopri5,
            Method::Rodas4 => Integrator::Rodas4,
        }
    }
}

impl EngineArg {
    fn build(&self, model: Model, mode: BaseMode) -> Result<Box<dyn Engine + Send + Sync>, String> {
        let what = match self.kind {
            _ if !self.verbose => None,
            EngineKind::Generated => Some(quadtail::generated::explain(&model)),
            EngineKind::Reference => Some("reference: the generic model code on f64".to_owned()),
        };
        let e = self.kind.build(model, mode).map_err(|e| e.to_string())?;
        if let Some(w) = what {
            eprintln!("engine: {w}");
        }
        Ok(e)
    }
}

impl ModelArgs {
    fn models(&self) -> Result<Vec<Model>, String> {
        match (&self.model, self.tail) {
            (Some(p), _) => Ok(vec![Model::new(
                ModelFile::read(p).map_err(|e| e.to_string())?,
            )]),
            (None, Some(t)) => Ok(vec![Model::builtin(t)]),
            (None, None) => Ok([TailKind::Pendulum, TailKind::R3, TailKind::Usrt]
                .into_iter()
                .map(Model::builtin)
                .collect()),
        }
    }
    fn one(&self) -> Result<Model, String> {
        match (&self.model, self.tail) {
            (None, None) => Err("give --tail pendulum|r3|usrt or --model FILE".into()),
            _ => Ok(self.models()?.remove(0)),
        }
    }
}

/// Why a command did not finish.
#[derive(Debug)]
pub enum CliError {
    /// A one-line message for stderr (exit 1).
    Failed(String),
    /// Writing to stdout failed: a closed pipe (exit 0, quietly) or a full disk.
    Stdout(std::io::Error),
}

impl From<String> for CliError {
    fn from(s: String) -> Self {
        CliError::Failed(s)
    }
}

impl From<&str> for CliError {
    fn from(s: &str) -> Self {
        CliError::Failed(s.to_owned())
    }
}

impl From<std::io::Error> for CliError {
    fn from(e: std::io::Error) -> Self {
        CliError::Stdout(e)
    }
}

type Res = Result<(), CliError>;

/// Runs the command line `args` (the program name first), printing to
/// `out` and `err`; returns the exit code.
pub fn main_with<I, T>(args: I, out: &mut dyn Write, err: &mut dyn Write) -> i32
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    use clap::error::ErrorKind;
    let cli = match Cli::try_parse_from(args) {
        Ok(cli) => cli,
        Err(e) => {
            let text = e.render().to_string();
            return match e.kind() {
                ErrorKind::DisplayHelp | ErrorKind::DisplayVersion => {
                    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
                        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => {
                            let _ = writeln!(err, "error: cannot write to stdout: {e}");
                            1
                        }
                        _ => 0,
                    }
                }
                _ => {
                    let _ = err.write_all(text.as_bytes());
                    2
                }
            };
        }
    };
    let result = run(cli.command, out).and_then(|()| Ok(out.flush()?));
    match result {
        Ok(()) => 0,
        Err(CliError::Stdout(e)) if e.kind() == std::io::ErrorKind::BrokenPipe => 0,
        Err(CliError::Stdout(e)) => {
            let _ = writeln!(err, "error: cannot write to stdout: {e}");
            1
        }
        Err(CliError::Failed(msg)) => {
            let _ = writeln!(err, "error: {}", msg.lines().collect::<Vec<_>>().join(" "));
            1
        }
    }
}

fn run(cmd: Command, out: &mut dyn Write) -> Res {
    match cmd {
        Command::Statics { model, json } => statics(&model, json, out),
        Command::Dynamics {
            model,
            state,
            qdd,
            json,
        } => dynamics(&model, state, qdd, json, out),
        Command::Derivatives {
            model,
            state,
            qdd,
            u,
            json,
        } => derivatives(&model, state, [qdd, u], json, out),
        Command::Linearize {
            model,
            state,
            u,
            json,
        } => linearize(&model, state, u, json, out),
        Command::Simulate {
            scenario,
            out: dir,
            engine,
        } => simulate_cmd(&scenario, &dir, engine, out),
        Command::Codegen {
            model,
            out: dir,
            force,
            c,
        } => {
            let package = quadtail_codegen::write_standalone_crate(&model, &dir, force, c)
                .map_err(|e| e.to_string())?;
            writeln!(
                out,
                "wrote crate `{package}` for {} → {} (build it with `cargo build --release` there)",
                model.display(),
                dir.display()
            )?;
            if c {
                writeln!(
                    out,
                    "C: include {}/include/*.h, link {}/target/release/lib{}.a -lm",
                    dir.display(),
                    dir.display(),
                    package.replace('-', "_")
                )?;
            }
            Ok(())
        }
        Command::Reproduce {
            out: dir,
            modes,
            engine,
            integrator,
        } => {
            unique_modes(&modes)?;
            let specs: Vec<RunSpec> = modes.iter().flat_map(|&m| all_runs(m)).collect();
            experiments_cmd(&specs, &modes, &dir, engine, integrator.integrator(), out)
        }
        Command::Experiment {
            name,
            angle,
            tail,
            cable,
            modes,
            out: dir,
            engine,
            integrator,
        } => {
            unique_modes(&modes)?;
            let cable = cable.map(CableArg::law);
            let specs = quadtail_study::experiments::select(name, angle, tail, cable, &modes)?;
            experiments_cmd(&specs, &modes, &dir, engine, integrator.integrator(), out)
        }
        Command::Sweep {
            space,
            out: dir,
            shard,
            jobs,
        } => sweep_cmd(&space, &dir, shard, jobs.map(usize::from), out),
        Command::Pareto {
            dirs,
            out: dir,
            experiment,
        } => {
            let dir = dir.unwrap_or_else(|| dirs[0].join("pareto"));
            let r = quadtail_study::pareto::write(&dirs, experiment.as_deref(), &dir)?;
            for g in &r.groups {
                let fronts: Vec<String> = quadtail_study::pareto::Cost::ALL
                    .iter()
                    .map(|&c| {
                        quadtail_study::pareto::front(&g.points(c))
                            .len()
                            .to_string()
                    })
                    .collect();
                writeln!(
                    out,
                    "{}: {} ok designs ({} skipped), {} on the fronts (vs tail mass, vs peak input)",
                    g.label(),
                    g.designs.len(),
                    g.infeasible + g.failed,
                    fronts.join(", ")
                )?;
            }
            writeln!(out, "summary: {}", dir.join("summary.md").display())?;
            Ok(())
        }
        Command::Optimize {
            space,
            out: dir,
            start,
            max_iters,
            experiment,
            objective,
        } => optimize_cmd(
            &space,
            dir.as_deref(),
            quadtail_study::optimize::Settings { start, max_iters },
            experiment.as_deref(),
            objective,
            out,
        ),
        Command::SweepMerge { dirs, out: dir } => {
            let s = sweep::merge(&dirs, &dir)?;
            writeln!(
                out,
                "{} points: {} → {}",
                s.points,
                s.tally(),
                dir.join("results.csv").display()
            )?;
            Ok(())
        }
    }
}

fn sweep_cmd(
    path: &Path,
    dir: &Path,
    shard: Shard,
    jobs: Option<usize>,
    out: &mut dyn Write,
) -> Res {
    let space = Space::read(path)?;
    let start = std::time::Instant::now();
    let bar = indicatif::ProgressBar::new(0);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{elapsed_precise} [{bar:40}] {pos}/{len} designs")
            .map_err(|e| e.to_string())?
            .progress_chars("=> "),
    );
    let in_shard = (0..space.len()).filter(|&i| shard.contains(i)).count();
    bar.set_length(in_shard as u64);
    let s = sweep::sweep(&space, dir, shard, jobs, &|_| bar.inc(1));
    bar.finish_and_clear();
    let s = s?;
    writeln!(
        out,
        "{} of {} points (shard {shard}): {} computed, {} already done, in {:.1} s; {} → {}",
        s.in_shard,
        s.points,
        s.computed,
        s.skipped,
        start.elapsed().as_secs_f64(),
        s.tally(),
        dir.join("results.csv").display()
    )?;
    Ok(())
}

fn optimize_cmd(
    path: &Path,
    dir: Option<&Path>,
    settings: quadtail_study::optimize::Settings,
    experiment: Option<&str>,
    objective: quadtail_study::optimize::Objective,
    out: &mut dyn Write,
) -> Res {
    use quadtail_study::optimize::{optimize, write, Design};
    let space = Space::read(path)?;
    let design = Design::new(&space, experiment, objective)?;
    if let Some(d) = dir {
        // a folder that cannot take the result is refused before the work
        quadtail_study::optimize::claim(d)?;
    }
    let paths: Vec<&str> = design.free.iter().map(|f| f.path.as_str()).collect();
    writeln!(
        out,
        "maximising {} of {} ({}) over {}",
        objective.name(),
        design.experiment,
        path.display(),
        paths.join(", ")
    )?;
    if let Some(given) = &settings.start {
        let p0 = design.start_point(Some(given))?;
        for ((n, g), s) in paths.iter().zip(given).zip(&p0) {
            if g != s {
                writeln!(
                    out,
                    "note: --start {n} = {} is within 0.1 % of its range from a bound, where the transformed gradient vanishes; starting at {}",
                    quadtail_model::file::num(*g),
                    quadtail_model::file::num(*s)
                )?;
            }
        }
    }
    let unit = objective.unit();
    // the first write error (a closed pipe) is kept and returned after the run
    let mut failed: Option<std::io::Error> = None;
    let outcome = optimize(&design, &settings, &mut |it| {
        if failed.is_some() {
            return;
        }
        let p: Vec<String> = (paths.iter().zip(&it.eval.p))
            .map(|(n, v)| format!("{n} = {v:.6}"))
            .collect();
        if let Err(e) = writeln!(
            out,
            "iter {:>3}  J = {:.6}{unit}  |∇J| = {:.3e}  |∇J| in the box = {:.3e}  {}",
            it.iter,
            it.eval.j,
            it.grad_norm,
            it.projected_norm,
            p.join(", ")
        ) {
            failed = Some(e);
        }
    })?;
    // the files first: a closed stdout must not lose the result
    let written = match dir {
        Some(d) => write(&design, &outcome, d)?,
        None => vec![],
    };
    if let Some(e) = failed {
        return Err(e.into());
    }
    let best: Vec<String> = (paths.iter().zip(&outcome.best.p))
        .map(|(n, v)| format!("{n} = {v:.6}"))
        .collect();
    writeln!(
        out,
        "optimum: {}; J = {:.6}{unit} (start {:.6}{unit}); {} iterations, {} designs simulated, {:.1} s; {}",
        best.join(", "),
        outcome.best.j,
        outcome.start.j,
        outcome.iterations.len().saturating_sub(1),
        outcome.evaluations,
        outcome.seconds,
        outcome.termination
    )?;
    if !written.is_empty() {
        let names: Vec<String> = written.iter().map(|p| p.display().to_string()).collect();
        writeln!(out, "wrote {}", names.join(", "))?;
    }
    Ok(())
}

/// `--modes exact,exact` would run twice and write once.
fn unique_modes(modes: &[BaseMode]) -> Result<(), String> {
    for (i, m) in modes.iter().enumerate() {
        if modes[..i].contains(m) {
            return Err(format!("--modes lists `{m}` twice"));
        }
    }
    Ok(())
}

/// Creates the output folder `dir`, or says why it cannot be one.
fn out_dir(dir: &Path) -> Result<(), String> {
    if let Some(e) = quadtail_model::file::folder_problem(dir, "--out") {
        return Err(e);
    }
    std::fs::create_dir_all(dir)
        .map_err(|e| format!("{}: cannot create the folder: {e}", dir.display()))
}

/// Stops a result with NaN or an infinity before it is printed.
fn checked(what: &str, x: &[f64], q: &[f64], qd: &[f64]) -> Result<(), String> {
    quadtail::engine::check_result(what, x, q, qd).map_err(|e| e.to_string())
}

fn statics(args: &ModelArgs, as_json: bool, out: &mut dyn Write) -> Res {
    let mut all = Vec::new();
    for model in args.models()? {
        let e = args.engine.build(model, args.base)?;
        let q = e.model().initial_q(&vec![0.0; e.model().n() - 6]);
        let u = static_inputs(e.as_ref(), &q).map_err(|e| e.to_string())?;
        checked("the static inputs", u.as_slice(), &q, &vec![0.0; q.len()])?;
        if as_json {
            all.push(json!({
                "model": e.model().name(), "base": args.base.to_string(),
                "q": q, "inputs": e.model().input_names(), "values": u.as_slice(),
            }));
        } else {
            writeln!(
                out,
                "{} — base {}, torso at p = {:?}, φ = 0, tail straight",
                e.model().name(),
                args.base,
                &q[..3]
            )?;
            for (leg, t) in u.as_slice()[..12].chunks(3).enumerate() {
                writeln!(
                    out,
                    "  leg {}   τ_ha {:>9.4}   τ_hb {:>9.4}   τ_k {:>9.4}   N·m",
                    leg + 1,
                    clean(t[0]),
                    clean(t[1]),
                    clean(t[2])
                )?;
            }
            let names = e.model().input_names();
            let tail: Vec<String> = names[12..]
                .iter()
                .zip(&u.as_slice()[12..])
                .map(|(n, v)| format!("{n} = {:.4}", clean(*v)))
                .collect();
            writeln!(out, "  tail    {}", tail.join("   "))?;
            if e.model().tail().kind() == TailKind::Usrt {
                writeln!(out, "  (USRT: leg torques balance the robot with every tail coordinate held; cables slack)")?;
            }
        }
    }
    if as_json {
        writeln!(
            out,
            "{}",
            serde_json::to_string_pretty(&all).map_err(|e| e.to_string())?
        )?;
    }
    Ok(())
}

/// Round-off below 1e-12 printed as 0 (not `-0.0000`).
fn clean(x: f64) -> f64 {
    if x.abs() < 1e-12 {
        0.0
    } else {
        x
    }
}

fn vector_arg(name: &str, v: Option<Vec<f64>>, default: Vec<f64>) -> Result<Vec<f64>, String> {
    sized_arg(name, "coordinates", v, default)
}

/// `--{name}` (else `default`), as long as `default` (`what` names its
/// entries in the error) and finite.
fn sized_arg(
    name: &str,
    what: &str,
    v: Option<Vec<f64>>,
    default: Vec<f64>,
) -> Result<Vec<f64>, String> {
    let v = v.unwrap_or(default.clone());
    if v.len() != default.len() {
        return Err(format!(
            "--{name} has {} numbers, the model has {} {what}",
            v.len(),
            default.len()
        ));
    }
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(format!("--{name}: entry {i} is not a finite number"));
    }
    Ok(v)
}

fn dynamics(
    args: &ModelArgs,
    state: StateArgs,
    qdd: Option<Vec<f64>>,
    as_json: bool,
    out: &mut dyn Write,
) -> Res {
    let model = args.one()?;
    let n = model.n();
    let (q, qd) = state.get(&model)?;
    let qdd = vector_arg("qdd", qdd, vec![0.0; n])?;
    let e = args.engine.build(model, args.base)?;
    e.check_state(&q, &qd).map_err(|e| e.to_string())?;
    let id = e.inverse_dynamics(&q, &qd, &qdd);
    let m = e.mass_matrix(&q);
    let a = e.actuation(&q);
    let legs = e.leg_angles(&q);
    checked("the inverse dynamics", id.as_slice(), &q, &qd)?;
    checked("the mass matrix", m.as_slice(), &q, &qd)?;
    checked("the actuation matrix", a.as_slice(), &q, &qd)?;
    checked("the leg angles", &legs, &q, &qd)?;
    let names = e.model().coordinate_names();
    if as_json {
        let rows = |x: &nalgebra::DMatrix<f64>| {
            (0..x.nrows())
                .map(|r| x.row(r).iter().copied().collect::<Vec<_>>())
                .collect::<Vec<_>>()
        };
        let doc = json!({
            "model": e.model().name(), "base": args.base.to_string(), "coordinates": names,
            "q": q, "qd": qd, "qdd": qdd,
            "inverse_dynamics": id.as_slice(), "mass_matrix": rows(&m),
            "inputs": e.model().input_names(), "actuation": rows(&a), "leg_angles": legs,
        });
        writeln!(
            out,
            "{}",
            serde_json::to_string_pretty(&doc).map_err(|e| e.to_string())?
        )?;
        return Ok(());
    }
    writeln!(out, "{} — base {}", e.model().name(), args.base)?;
    writeln!(
        out,
        "{:>10} {:>14} {:>14} {:>14} {:>16}",
        "coord", "q", "q̇", "q̈", "ID (Eq. 3 rhs)"
    )?;
    for k in 0..n {
        writeln!(
            out,
            "{:>10} {:>14.6} {:>14.6} {:>14.6} {:>16.6}",
            names[k], q[k], qd[k], qdd[k], id[k]
        )?;
    }
    writeln!(out, "\nmass matrix M (Eq. 80–83):\n{m:.6}")?;
    writeln!(
        out,
        "actuation [J_qaᵀ J_taᵀ], columns: {}\n{a:.6}",
        e.model().input_names().join(", ")
    )?;
    writeln!(
        out,
        "leg joint angles (deg): {:?}",
        legs.iter()
            .map(|x| (x.to_degrees() * 1e4).round() / 1e4)
            .collect::<Vec<_>>()
    )?;
    Ok(())
}

/// `quadtail derivatives`: the state, then `[q̈, u]` as given.
fn derivatives(
    args: &ModelArgs,
    state: StateArgs,
    [qdd, u]: [Option<Vec<f64>>; 2],
    as_json: bool,
    out: &mut dyn Write,
) -> Res {
    let model = args.one()?;
    let (n, c) = (model.n(), model.n_inputs());
    let (q, qd) = state.get(&model)?;
    let qdd = vector_arg("qdd", qdd, vec![0.0; n])?;
    let u = sized_arg("u", "inputs", u, vec![0.0; c])?;
    let e = args.engine.build(model.clone(), args.base)?;
    let (dtau_dq, dtau_dqd) = e
        .inverse_dynamics_derivatives(&q, &qd, &qdd)
        .map_err(|e| e.to_string())?;
    let fd = e
        .forward_dynamics_derivatives(&q, &qd, &u)
        .map_err(|e| e.to_string())?;
    let mats = [
        ("dtau_dq", "∂τ/∂q", &dtau_dq),
        ("dtau_dqd", "∂τ/∂q̇", &dtau_dqd),
        ("dqdd_dq", "∂q̈/∂q", &fd.dqdd_dq),
        ("dqdd_dqd", "∂q̈/∂q̇", &fd.dqdd_dqd),
        ("dqdd_du", "∂q̈/∂u", &fd.dqdd_du),
    ];
    for (key, _, m) in &mats {
        checked(key, &m.concat(), &q, &qd)?;
    }
    if as_json {
        let mut doc = json!({
            "model": model.name(), "base": args.base.to_string(),
            "coordinates": model.coordinate_names(), "inputs": model.input_names(),
            "q": q, "qd": qd, "qdd": qdd, "u": u, "qdd_forward": fd.qdd,
            "engine": e.name(), "derivatives": derivatives_by(e.as_ref()),
        });
        for (key, _, m) in &mats {
            doc[*key] = json!(m);
        }
        let text = serde_json::to_string_pretty(&doc).map_err(|e| e.to_string())?;
        writeln!(out, "{text}")?;
        return Ok(());
    }
    writeln!(
        out,
        "{} — base {} (derivatives by {})",
        model.name(),
        args.base,
        derivatives_by(e.as_ref())
    )?;
    writeln!(
        out,
        "row i: output i (τ_i or q̈_i, in the order of q: {}); column j: q_j, q̇_j or u_j (inputs: {})",
        model.coordinate_names().join(", "),
        model.input_names().join(", ")
    )?;
    for (_, name, m) in &mats {
        let rows = m.len();
        let cols = m.first().map_or(0, Vec::len);
        let x = nalgebra::DMatrix::from_fn(rows, cols, |r, k| m[r][k]);
        writeln!(out, "\n{name}:\n{x:.6}")?;
    }
    Ok(())
}

/// Who computes an engine's derivatives: its generated derivative code (the
/// folded flavour) or dual numbers through the model's code.
fn derivatives_by(e: &dyn Engine) -> &'static str {
    match e.name() {
        "generated" => "generated code",
        _ => "dual numbers",
    }
}

/// `quadtail linearize`: the state and `u` as given.
fn linearize(
    args: &ModelArgs,
    state: StateArgs,
    u: Option<Vec<f64>>,
    as_json: bool,
    out: &mut dyn Write,
) -> Res {
    let model = args.one()?;
    let c = model.n_inputs();
    let (q, qd) = state.get(&model)?;
    model
        .check_state(args.base, &q, &qd)
        .map_err(|e| e.to_string())?;
    let u = match u {
        Some(_) => sized_arg("u", "inputs", u, vec![0.0; c])?,
        None => {
            let e = EngineKind::Reference
                .build(model.clone(), args.base)
                .map_err(|e| e.to_string())?;
            static_inputs(e.as_ref(), &q)
                .map_err(|e| e.to_string())?
                .as_slice()
                .to_vec()
        }
    };
    let e = args.engine.build(model.clone(), args.base)?;
    let d = e
        .forward_dynamics_derivatives(&q, &qd, &u)
        .map_err(|e| e.to_string())?;
    let (a, b) = d.state_space();
    checked("A", &a.concat(), &q, &qd)?;
    checked("B", &b.concat(), &q, &qd)?;
    let names = model.coordinate_names();
    let state: Vec<String> = (names.iter().cloned())
        .chain(names.iter().map(|s| format!("d_{s}")))
        .collect();
    if as_json {
        let doc = json!({
            "model": model.name(), "base": args.base.to_string(),
            "state": state, "inputs": model.input_names(),
            "q": q, "qd": qd, "u": u, "qdd": d.qdd, "A": a, "B": b,
            "engine": e.name(), "derivatives": derivatives_by(e.as_ref()),
        });
        let text = serde_json::to_string_pretty(&doc).map_err(|e| e.to_string())?;
        writeln!(out, "{text}")?;
        return Ok(());
    }
    let mat = |m: &[Vec<f64>]| nalgebra::DMatrix::from_fn(m.len(), m[0].len(), |r, k| m[r][k]);
    writeln!(
        out,
        "{} — base {}: δẋ = A δx + B δu, x = [{}] (derivatives by {})",
        model.name(),
        args.base,
        state.join(", "),
        derivatives_by(e.as_ref())
    )?;
    writeln!(out, "q̈ at the point: {:?}", d.qdd)?;
    writeln!(
        out,
        "\nA:\n{:.6}\nB (columns: {}):\n{:.6}",
        mat(&a),
        model.input_names().join(", "),
        mat(&b)
    )?;
    Ok(())
}

fn simulate_cmd(path: &Path, dir: &Path, engine: EngineArg, out: &mut dyn Write) -> Res {
    let sc = Scenario::read(path).map_err(|e| e.to_string())?;
    let e = engine.build(sc.model.clone(), sc.mode)?;
    let e = e.as_ref();
    let start = sc.start(e)?;
    out_dir(dir)?;
    let csv = dir.join("trajectory.csv");
    if same_file(&csv, path) {
        return Err(format!(
            "{}: the scenario file is the output `trajectory.csv` of --out {}; give another --out",
            path.display(),
            dir.display()
        )
        .into());
    }
    let run = start.run();
    let tr = &run.trajectory;
    let names = sc.model.coordinate_names();
    write_atomic_with(&csv, |w| write_trajectory_csv(w, &names, tr))
        .map_err(|e| format!("{}: cannot write: {e}", csv.display()))?;
    if let Some(f) = run.failure {
        return Err(format!(
            "{}: the run stopped {f}; the {} samples before it are in {}",
            path.display(),
            tr.t.len(),
            csv.display()
        )
        .into());
    }
    let last = tr.q.last().expect("a run has its first sample");
    writeln!(
        out,
        "{} ({}, {} engine): {} samples to t = {} s in {} steps ({} rejected, {} evaluations) → {}",
        sc.model.name(),
        sc.mode,
        e.name(),
        tr.t.len(),
        sc.duration,
        tr.stats.accepted_steps,
        tr.stats.rejected_steps,
        tr.stats.rhs_evals,
        csv.display()
    )?;
    writeln!(
        out,
        "torso at t = {} s: pitch φx = {:.4}°, roll φy = {:.4}°, yaw φz = {:.4}°",
        sc.duration,
        last[3].to_degrees(),
        last[4].to_degrees(),
        last[5].to_degrees()
    )?;
    Ok(())
}

fn experiments_cmd(
    specs: &[RunSpec],
    modes: &[BaseMode],
    dir: &Path,
    engine: EngineArg,
    integrator: Integrator,
    out: &mut dyn Write,
) -> Res {
    out_dir(dir)?;
    let specs: Vec<RunSpec> = (specs.iter())
        .map(|s| RunSpec { integrator, ..*s })
        .collect();
    let specs = specs.as_slice();
    let start = std::time::Instant::now();
    let bar = indicatif::ProgressBar::new(specs.len() as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} runs {msg}",
        )
        .map_err(|e| e.to_string())?
        .progress_chars("=> "),
    );
    let factory = move |v: quadtail_study::experiments::Variant,
                        m: BaseMode|
          -> Result<Box<dyn Engine>, String> {
        Ok(engine.build(quadtail_study::experiments::model_for(v), m)? as Box<dyn Engine>)
    };
    let outcomes = report::run_all(specs, &factory, &|s| {
        bar.set_message(s.id());
        bar.inc(1);
    });
    bar.finish_and_clear();
    report::write_study(&outcomes, modes, dir)?;
    let path = dir.join("summary.md");
    let failed = (outcomes.iter())
        .filter(|o| o.as_ref().map_or(true, |r| !r.completed()))
        .count();
    // DOPRI5 (the paper's) as before; another integrator is named
    let method = match specs.first().map(RunSpec::ode_options) {
        Some(o) if o.integrator != Integrator::Dopri5 => format!(
            " and {} (rtol {:e}, atol {:e})",
            o.integrator.name().to_uppercase(),
            o.rtol,
            o.atol
        ),
        _ => String::new(),
    };
    writeln!(
        out,
        "{} runs ({} stopped early) in {:.1} s with the {} engine{method} → {}",
        outcomes.len(),
        failed,
        start.elapsed().as_secs_f64(),
        engine.kind,
        dir.display()
    )?;
    writeln!(out, "summary: {}", path.display())?;
    Ok(())
}
