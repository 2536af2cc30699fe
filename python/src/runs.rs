//! Runs from Python: a scenario's simulation, the study's experiments, and
//! the sweeps, with a distributed engine's unit of work (`designs`,
//! `evaluate`). Each runs as the CLI's command of the same name, with the
//! interpreter released; `python/quadtail/__init__.py` wraps them.

use std::path::PathBuf;

use numpy::ndarray::{Array1, Array2};
use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use quadtail::control::CableLaw;
use quadtail::engine::Engine;
use quadtail::generated::EngineKind;
use quadtail::ode::Integrator;
use quadtail::scenario::Scenario;
use quadtail_model::file::folder_problem;
use quadtail_model::{BaseMode, TailKind};
use quadtail_study::experiments::{all_runs, model_for, select, Experiment, RunSpec, Variant};
use quadtail_study::report::{self, Outcome};
use quadtail_study::sweep::{self as sw, Design, Field, Shard, Space};

use crate::{parse, py_err, value_err};

/// Rows of numbers as a `(rows, width)` array (`(0, width)` when empty).
fn matrix<'py>(
    py: Python<'py>,
    rows: &[Vec<f64>],
    width: usize,
) -> Bound<'py, numpy::PyArray2<f64>> {
    let flat: Vec<f64> = rows.iter().flatten().copied().collect();
    Array2::from_shape_vec((rows.len(), width), flat)
        .expect("rows of one width")
        .into_pyarray(py)
}

fn vector<'py>(py: Python<'py>, x: &[f64]) -> Bound<'py, numpy::PyArray1<f64>> {
    Array1::from_vec(x.to_vec()).into_pyarray(py)
}

/// A scenario from its file, or from the JSON of a Python dict with the
/// file's keys (converted to TOML, so checked exactly as a file is; a
/// relative `model = "…"` is then from the working directory).
fn scenario(path: Option<PathBuf>, json: Option<&str>) -> PyResult<(Scenario, PathBuf)> {
    match (path, json) {
        (Some(p), None) => Ok((Scenario::read(&p).map_err(py_err)?, p)),
        (None, Some(j)) => {
            let label = PathBuf::from("scenario (dict)");
            let table: toml::Table = serde_json::from_str(j)
                .map_err(|e| value_err(format!("{}: {e}", label.display())))?;
            let text = toml::to_string(&table)
                .map_err(|e| value_err(format!("{}: {e}", label.display())))?;
            Ok((Scenario::parse(&text, &label).map_err(py_err)?, label))
        }
        _ => Err(value_err("give a scenario file's path or a dict")),
    }
}

/// `quadtail simulate`: the run of a scenario from rest, as numpy arrays.
#[pyfunction]
#[pyo3(signature = (path = None, json = None, engine = "generated"))]
fn simulate<'py>(
    py: Python<'py>,
    path: Option<PathBuf>,
    json: Option<&str>,
    engine: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let (sc, label) = scenario(path, json)?;
    let kind: EngineKind = parse("engine", engine)?;
    let e = kind
        .build(sc.model.clone(), sc.mode)
        .map_err(|e| value_err(e.to_string()))?;
    let e: &(dyn Engine + Send + Sync) = e.as_ref();
    let run = py
        .detach(|| sc.start(e).map(|s| s.run()))
        .map_err(|why| value_err(format!("{}: {why}", label.display())))?;
    if let Some(f) = &run.failure {
        return Err(value_err(format!(
            "{}: the run stopped {f}",
            label.display()
        )));
    }
    let (tr, n, c) = (&run.trajectory, sc.model.n(), sc.model.n_inputs());
    let d = PyDict::new(py);
    d.set_item("t", vector(py, &tr.t))?;
    d.set_item("q", matrix(py, &tr.q, n))?;
    d.set_item("qd", matrix(py, &tr.qd, n))?;
    d.set_item("u", matrix(py, &run.inputs, c))?;
    d.set_item("coordinates", sc.model.coordinate_names())?;
    d.set_item("inputs", sc.model.input_names())?;
    d.set_item("model", sc.model.name())?;
    d.set_item("base", sc.mode.to_string())?;
    d.set_item("engine", e.name())?;
    d.set_item("steps", tr.stats.accepted_steps)?;
    d.set_item("rejected_steps", tr.stats.rejected_steps)?;
    d.set_item("evaluations", tr.stats.rhs_evals)?;
    Ok(d)
}

fn modes_of(modes: &[String]) -> PyResult<Vec<BaseMode>> {
    let modes: Vec<BaseMode> = (modes.iter())
        .map(|m| parse("modes", m))
        .collect::<PyResult<_>>()?;
    for (i, m) in modes.iter().enumerate() {
        if modes[..i].contains(m) {
            return Err(value_err(format!("modes: `{m}` is given twice")));
        }
    }
    if modes.is_empty() {
        return Err(value_err("modes: give at least one of exact, paper"));
    }
    Ok(modes)
}

/// One run of the study as a dict: its arrays (as its CSV's columns) and
/// what it was.
fn run_dict<'py>(py: Python<'py>, o: &Outcome) -> PyResult<(String, Bound<'py, PyDict>)> {
    let d = PyDict::new(py);
    let spec = match o {
        Ok(r) => &r.spec,
        Err((s, _)) => s,
    };
    d.set_item("experiment", spec.experiment.name())?;
    d.set_item("tail", spec.variant.name())?;
    d.set_item("base", spec.mode.to_string())?;
    d.set_item("angle_deg", spec.angle_deg)?;
    d.set_item("duration", spec.duration)?;
    d.set_item("torso_held", spec.fixed_torso)?;
    d.set_item("cable", spec.cable.name())?;
    match o {
        Err((_, why)) => {
            d.set_item("completed", false)?;
            d.set_item("failure", format!("cannot start: {why}"))?;
        }
        Ok(r) => {
            let (n, c) = (r.coordinates.len(), r.inputs.first().map_or(0, Vec::len));
            d.set_item("completed", r.completed())?;
            d.set_item("failure", r.failure.clone())?;
            d.set_item("flags", r.flags.clone())?;
            d.set_item("coordinates", r.coordinates.clone())?;
            d.set_item("t", vector(py, &r.t))?;
            d.set_item("q", matrix(py, &r.q, n))?;
            d.set_item("qd", matrix(py, &r.qd, n))?;
            d.set_item("target", matrix(py, &r.target, n - 6))?;
            let com: Vec<Vec<f64>> = r.tail_com.iter().map(|p| p.to_vec()).collect();
            d.set_item("tail_com", matrix(py, &com, 3))?;
            d.set_item("u", matrix(py, &r.inputs, c))?;
            d.set_item("steps", r.stats.accepted_steps)?;
        }
    }
    Ok((spec.id(), d))
}

/// Runs `specs` as `quadtail experiment` and `reproduce` do (the folder
/// `out` written the same way, when given): `{"runs": {id: run}, "summary":
/// markdown}`.
fn study<'py>(
    py: Python<'py>,
    specs: Vec<RunSpec>,
    modes: &[BaseMode],
    engine: &str,
    integrator: &str,
    out: Option<PathBuf>,
) -> PyResult<Bound<'py, PyDict>> {
    let kind: EngineKind = parse("engine", engine)?;
    let integrator: Integrator = parse("integrator", integrator)?;
    let specs: Vec<RunSpec> = (specs.into_iter())
        .map(|s| RunSpec { integrator, ..s })
        .collect();
    if let Some(dir) = &out {
        if let Some(e) = folder_problem(dir, "out") {
            return Err(value_err(e));
        }
        std::fs::create_dir_all(dir)
            .map_err(|e| value_err(format!("{}: cannot create the folder: {e}", dir.display())))?;
    }
    let factory = move |v: Variant, m: BaseMode| -> Result<Box<dyn Engine>, String> {
        let e = kind.build(model_for(v), m).map_err(|e| e.to_string())?;
        Ok(e as Box<dyn Engine>)
    };
    let (outcomes, summary) = py.detach(|| {
        let outcomes = report::run_all(&specs, &factory, &|_| {});
        let summary = match &out {
            Some(dir) => report::write_study(&outcomes, modes, dir),
            None => Ok(report::summary(&outcomes, modes)),
        };
        (outcomes, summary)
    });
    let summary = summary.map_err(value_err)?;
    let runs = PyDict::new(py);
    for o in &outcomes {
        let (id, d) = run_dict(py, o)?;
        runs.set_item(id, d)?;
    }
    let d = PyDict::new(py);
    d.set_item("runs", runs)?;
    d.set_item("summary", summary)?;
    Ok(d)
}

/// `quadtail experiment NAME`: one experiment's runs (filtered as there).
#[pyfunction]
#[pyo3(signature = (name, angle = None, tail = None, cable = None, modes = vec!["exact".to_string()],
    engine = "generated", integrator = "dopri5", out = None))]
#[allow(clippy::too_many_arguments)]
fn experiment<'py>(
    py: Python<'py>,
    name: &str,
    angle: Option<f64>,
    tail: Option<&str>,
    cable: Option<&str>,
    modes: Vec<String>,
    engine: &str,
    integrator: &str,
    out: Option<PathBuf>,
) -> PyResult<Bound<'py, PyDict>> {
    let e: Experiment = parse("experiment", name)?;
    let tail: Option<TailKind> = tail.map(|t| parse("tail", t)).transpose()?;
    let cable: Option<CableLaw> = cable.map(|c| parse("cable", c)).transpose()?;
    let modes = modes_of(&modes)?;
    let specs = select(e, angle, tail, cable, &modes).map_err(value_err)?;
    study(py, specs, &modes, engine, integrator, out)
}

/// `quadtail reproduce`: E1–E4 in each base mode, written to `out`.
#[pyfunction]
#[pyo3(signature = (out, modes = vec!["exact".to_string(), "paper".to_string()],
    engine = "generated", integrator = "dopri5"))]
fn reproduce<'py>(
    py: Python<'py>,
    out: PathBuf,
    modes: Vec<String>,
    engine: &str,
    integrator: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let modes = modes_of(&modes)?;
    let specs = modes.iter().flat_map(|&m| all_runs(m)).collect();
    study(py, specs, &modes, engine, integrator, Some(out))
}

/// `quadtail sweep SPACE --out OUT --shard K/N [--jobs J]`: what it did.
#[pyfunction]
#[pyo3(signature = (space, out, shard = (1, 1), jobs = None))]
fn sweep<'py>(
    py: Python<'py>,
    space: PathBuf,
    out: PathBuf,
    shard: (usize, usize),
    jobs: Option<usize>,
) -> PyResult<Bound<'py, PyDict>> {
    let shard: Shard = parse("shard", &format!("{}/{}", shard.0, shard.1))?;
    if jobs.is_some_and(|j| !(1..=4096).contains(&j)) {
        return Err(value_err("jobs: give 1 to 4096 (default: all cores)"));
    }
    let space = Space::read(&space).map_err(value_err)?;
    let s = py
        .detach(|| sw::sweep(&space, &out, shard, jobs, &|_| {}))
        .map_err(value_err)?;
    let d = PyDict::new(py);
    for (k, v) in [
        ("points", s.points),
        ("in_shard", s.in_shard),
        ("computed", s.computed),
        ("skipped", s.skipped),
        ("rows", s.rows),
        ("ok", s.ok),
        ("infeasible", s.infeasible),
        ("failed", s.failed),
    ] {
        d.set_item(k, v)?;
    }
    d.set_item("results", out.join("results.csv"))?;
    Ok(d)
}

/// Every design of a space, each as the JSON of a [`Design`].
#[pyfunction]
fn designs(space: PathBuf) -> PyResult<Vec<String>> {
    let space = Space::read(&space).map_err(value_err)?;
    (space.points().iter())
        .map(|p| serde_json::to_string(&space.design(p)).map_err(|e| value_err(e.to_string())))
        .collect()
}

/// A design's row (its JSON from [`designs`]): `{column: value}` as in
/// `results.csv`, numbers as floats (`None` where the CSV is empty).
#[pyfunction]
fn evaluate<'py>(py: Python<'py>, design: &str) -> PyResult<Bound<'py, PyDict>> {
    let d: Design = serde_json::from_str(design)
        .map_err(|e| value_err(format!("not a design of quadtail.designs: {e}")))?;
    let fields = py.detach(|| d.evaluate());
    let row = PyDict::new(py);
    for (name, f) in d.columns().into_iter().zip(fields) {
        match f {
            Field::Text(s) => row.set_item(name, s)?,
            Field::Number(v) => row.set_item(name, v)?,
        }
    }
    Ok(row)
}

/// Adds the functions to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(experiment, m)?)?;
    m.add_function(wrap_pyfunction!(reproduce, m)?)?;
    m.add_function(wrap_pyfunction!(sweep, m)?)?;
    m.add_function(wrap_pyfunction!(designs, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate, m)?)?;
    Ok(())
}
