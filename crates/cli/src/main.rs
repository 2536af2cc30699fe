//! `quadtail`: statics, dynamics and simulation of a quadruped with a tail.

use clap::{Args, Parser, Subcommand};
use quadtail::engine::{Engine, Reference};
use quadtail::scenario::{write_trajectory_csv, Scenario};
use quadtail::sim::{sample_times, simulate, Constant};
use quadtail::statics::static_inputs;
use quadtail_model::{BaseMode, Model, ModelFile, TailKind};
use serde_json::json;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "quadtail", version, about = "Whole-body dynamics of a quadruped with a robotic tail")]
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
        /// Generalized coordinates q (m, rad), comma-separated; default: the initial pose.
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        q: Option<Vec<f64>>,
        /// Velocities q̇, comma-separated; default 0.
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        qd: Option<Vec<f64>>,
        /// Accelerations q̈, comma-separated; default 0.
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        qdd: Option<Vec<f64>>,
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
}

impl ModelArgs {
    fn models(&self) -> Result<Vec<Model>, String> {
        match (&self.model, self.tail) {
            (Some(p), _) => Ok(vec![Model::new(ModelFile::read(p).map_err(|e| e.to_string())?)]),
            (None, Some(t)) => Ok(vec![Model::builtin(t)]),
            (None, None) => Ok([TailKind::Pendulum, TailKind::R3, TailKind::Usrt].into_iter().map(Model::builtin).collect()),
        }
    }
    fn one(&self) -> Result<Model, String> {
        match (&self.model, self.tail) {
            (None, None) => Err("give --tail pendulum|r3|usrt or --model FILE".into()),
            _ => Ok(self.models()?.remove(0)),
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run(cmd: Command) -> Result<(), String> {
    match cmd {
        Command::Statics { model, json } => statics(&model, json),
        Command::Dynamics { model, q, qd, qdd, json } => dynamics(&model, q, qd, qdd, json),
        Command::Simulate { scenario, out } => simulate_cmd(&scenario, &out),
    }
}

fn statics(args: &ModelArgs, as_json: bool) -> Result<(), String> {
    let mut all = Vec::new();
    for model in args.models()? {
        let e = Reference::new(model, args.base);
        let q = e.model.initial_q(&vec![0.0; e.model.n() - 6]);
        let u = static_inputs(&e, &q).map_err(|e| e.to_string())?;
        if as_json {
            all.push(json!({
                "model": e.model.name(), "base": args.base.to_string(),
                "q": q, "inputs": e.model.input_names(), "values": u.as_slice(),
            }));
        } else {
            println!("{} — base {}, torso at p = {:?}, φ = 0, tail straight", e.model.name(), args.base, &q[..3]);
            for (leg, t) in u.as_slice()[..12].chunks(3).enumerate() {
                println!("  leg {}   τ_ha {:>9.4}   τ_hb {:>9.4}   τ_k {:>9.4}   N·m", leg + 1, clean(t[0]), clean(t[1]), clean(t[2]));
            }
            let names = e.model.input_names();
            let tail: Vec<String> = names[12..].iter().zip(&u.as_slice()[12..]).map(|(n, v)| format!("{n} = {:.4}", clean(*v))).collect();
            println!("  tail    {}", tail.join("   "));
            if e.model.tail().kind() == TailKind::Usrt {
                println!("  (USRT: leg torques balance the robot with every tail coordinate held; cables slack)");
            }
        }
    }
    if as_json {
        println!("{}", serde_json::to_string_pretty(&all).map_err(|e| e.to_string())?);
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
    let v = v.unwrap_or(default.clone());
    if v.len() != default.len() {
        return Err(format!("--{name} has {} numbers, the model has {} coordinates", v.len(), default.len()));
    }
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(format!("--{name}: entry {i} is not a finite number"));
    }
    Ok(v)
}

fn dynamics(args: &ModelArgs, q: Option<Vec<f64>>, qd: Option<Vec<f64>>, qdd: Option<Vec<f64>>, as_json: bool) -> Result<(), String> {
    let model = args.one()?;
    let n = model.n();
    let q = vector_arg("q", q, model.initial_q(&vec![0.0; n - 6]))?;
    let qd = vector_arg("qd", qd, vec![0.0; n])?;
    let qdd = vector_arg("qdd", qdd, vec![0.0; n])?;
    let e = Reference::new(model, args.base);
    e.check_state(&q, &qd).map_err(|e| e.to_string())?;
    let id = e.inverse_dynamics(&q, &qd, &qdd);
    let m = e.mass_matrix(&q);
    let a = e.actuation(&q);
    let legs = e.leg_angles(&q);
    let names = e.model.coordinate_names();
    if as_json {
        let rows = |x: &nalgebra::DMatrix<f64>| (0..x.nrows()).map(|r| x.row(r).iter().copied().collect::<Vec<_>>()).collect::<Vec<_>>();
        let out = json!({
            "model": e.model.name(), "base": args.base.to_string(), "coordinates": names,
            "q": q, "qd": qd, "qdd": qdd,
            "inverse_dynamics": id.as_slice(), "mass_matrix": rows(&m),
            "inputs": e.model.input_names(), "actuation": rows(&a), "leg_angles": legs,
        });
        println!("{}", serde_json::to_string_pretty(&out).map_err(|e| e.to_string())?);
        return Ok(());
    }
    println!("{} — base {}", e.model.name(), args.base);
    println!("{:>10} {:>14} {:>14} {:>14} {:>16}", "coord", "q", "q̇", "q̈", "ID (Eq. 3 rhs)");
    for k in 0..n {
        println!("{:>10} {:>14.6} {:>14.6} {:>14.6} {:>16.6}", names[k], q[k], qd[k], qdd[k], id[k]);
    }
    println!("\nmass matrix M (Eq. 80–83):\n{m:.6}");
    println!("actuation [J_qaᵀ J_taᵀ], columns: {}\n{a:.6}", e.model.input_names().join(", "));
    println!("leg joint angles (deg): {:?}", legs.iter().map(|x| (x.to_degrees() * 1e4).round() / 1e4).collect::<Vec<_>>());
    Ok(())
}

fn simulate_cmd(path: &Path, out: &Path) -> Result<(), String> {
    let sc = Scenario::read(path).map_err(|e| e.to_string())?;
    let e = Reference::new(sc.model.clone(), sc.mode);
    let u = sc.constant_inputs(&e).map_err(|e| e.to_string())?;
    std::fs::create_dir_all(out).map_err(|e| format!("{}: cannot create: {e}", out.display()))?;
    let csv = out.join("trajectory.csv");
    let q0 = sc.q0();
    let qd0 = vec![0.0; q0.len()];
    let times = sample_times(sc.duration, sc.sample);
    let names = sc.model.coordinate_names();
    let write = |tr| write_trajectory_csv(&csv, &names, tr).map_err(|e| format!("{}: {e}", csv.display()));
    match simulate(&e, &q0, &qd0, &mut Constant(u), &times, &sc.opts) {
        Ok(tr) => {
            write(&tr)?;
            let last = tr.q.last().unwrap();
            println!(
                "{} ({}): {} samples to t = {} s in {} steps ({} rejected, {} evaluations) → {}",
                sc.model.name(), sc.mode, tr.t.len(), sc.duration, tr.stats.accepted_steps, tr.stats.rejected_steps, tr.stats.rhs_evals, csv.display()
            );
            println!(
                "torso at t = {} s: pitch φx = {:.4}°, roll φy = {:.4}°, yaw φz = {:.4}°",
                sc.duration, last[3].to_degrees(), last[4].to_degrees(), last[5].to_degrees()
            );
            Ok(())
        }
        Err(f) => {
            write(&f.partial)?;
            Err(format!("{}: the run stopped {f}; the {} samples before it are in {}", path.display(), f.partial.t.len(), csv.display()))
        }
    }
}
