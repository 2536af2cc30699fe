//! `quadtail._quadtail`: the Rust side of the Python package. A `Model` holds
//! one engine (generated or reference) for one model and base mode; its
//! dynamics take numpy arrays of one state, `(n,)`, or of a batch, `(B, n)`,
//! which runs on all cores with the interpreter released.

use std::path::PathBuf;

use numpy::ndarray::{Array, ArrayViewD, Axis, IxDyn};
use numpy::{AllowTypeChange, IntoPyArray, PyArrayDyn, PyArrayLikeDyn};
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use quadtail::engine::{check_result, Engine};
use quadtail::generated::EngineKind;
use quadtail::statics::static_inputs;
use quadtail_model::{BaseMode, Model as ModelData, ModelError, ModelFile, TailKind};
use rayon::prelude::*;

/// A model error as Python sees it: a file that cannot be read is an
/// `OSError`, anything else about the input a `ValueError`; the message is
/// the CLI's.
fn py_err(e: ModelError) -> PyErr {
    match e {
        ModelError::Io { .. } => PyOSError::new_err(e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

fn value_err(s: impl Into<String>) -> PyErr {
    PyValueError::new_err(s.into())
}

fn parse<T: std::str::FromStr>(what: &str, s: &str) -> PyResult<T>
where
    T::Err: std::fmt::Display,
{
    s.parse().map_err(|e| value_err(format!("{what}: {e}")))
}

type Arg<'py> = PyArrayLikeDyn<'py, f64, AllowTypeChange>;

/// The arguments of one call, each as a batch of rows: `(rows, batched)`.
/// Every argument is `(len,)` or `(B, len)` with the same B; `names` name
/// them in errors.
fn rows_of(args: &[(&str, ArrayViewD<'_, f64>, usize)]) -> PyResult<(Vec<Vec<f64>>, bool)> {
    let mut batch = None;
    for (name, a, len) in args {
        let (b, width) = match a.shape() {
            [w] => (None, *w),
            [b, w] => (Some(*b), *w),
            s => {
                return Err(value_err(format!(
                    "{name} has shape {s:?}: give one state, ({len},), or a batch, (B, {len})"
                )))
            }
        };
        if width != *len {
            return Err(value_err(format!(
                "{name} has {width} numbers per state, the model has {len}"
            )));
        }
        match (batch, b) {
            (None, b) => batch = Some(b),
            (Some(x), y) if x != y => {
                return Err(value_err(format!(
                    "{name} is {}, the arguments before it {}",
                    b.map_or("one state".into(), |b| format!("a batch of {b}")),
                    x.map_or("one state".into(), |b| format!("a batch of {b}"))
                )))
            }
            _ => {}
        }
    }
    let batched = batch.flatten().is_some();
    let count = batch.flatten().unwrap_or(1);
    // row r of the call: every argument's row r, concatenated
    let rows = (0..count)
        .map(|r| {
            args.iter()
                .flat_map(|(_, a, _)| {
                    if a.ndim() == 2 {
                        a.index_axis(Axis(0), r).iter().copied().collect::<Vec<_>>()
                    } else {
                        a.iter().copied().collect()
                    }
                })
                .collect()
        })
        .collect();
    Ok((rows, batched))
}

/// One model's dynamics (q-space, either base mode).
#[pyclass(module = "quadtail", frozen)]
struct Model {
    engine: Box<dyn Engine + Send + Sync>,
}

impl Model {
    fn build(model: ModelData, base: &str, engine: &str) -> PyResult<Self> {
        let mode: BaseMode = parse("base", base)?;
        let kind: EngineKind = parse("engine", engine)?;
        let engine = kind
            .build(model, mode)
            .map_err(|e| value_err(e.to_string()))?;
        Ok(Model { engine })
    }

    fn n(&self) -> usize {
        self.engine.model().n()
    }

    /// Evaluates `f` on every row (in parallel, the interpreter released,
    /// when there are several), each row checked as the CLI checks a state:
    /// `(q, q̇)` first, then the result's finiteness. `shape` is one
    /// result's; a batch's is `(B, shape…)`.
    fn map_rows<'py>(
        &self,
        py: Python<'py>,
        what: &str,
        args: &[(&str, ArrayViewD<'_, f64>, usize)],
        shape: &[usize],
        f: impl Fn(&dyn Engine, &[f64]) -> Result<Vec<f64>, ModelError> + Sync,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let (rows, batched) = rows_of(args)?;
        let n = self.n();
        let engine: &(dyn Engine + Send + Sync) = self.engine.as_ref();
        let one = |row: &Vec<f64>| -> Result<Vec<f64>, ModelError> {
            let q = &row[..n];
            let zeros = vec![0.0; n];
            let qd = if args.get(1).is_some_and(|a| a.0 == "qd") {
                &row[n..2 * n]
            } else {
                &zeros[..]
            };
            engine.check_state(q, qd)?;
            let out = f(engine, row)?;
            check_result(what, &out, q, qd)?;
            Ok(out)
        };
        let results: Vec<Result<Vec<f64>, ModelError>> = if rows.len() > 1 {
            py.detach(|| rows.par_iter().map(one).collect())
        } else {
            rows.iter().map(one).collect()
        };
        let mut flat = Vec::with_capacity(rows.len() * shape.iter().product::<usize>());
        for (r, x) in results.into_iter().enumerate() {
            match x {
                Ok(v) => flat.extend(v),
                Err(e) if batched => {
                    return Err(match py_err(e) {
                        err if err.is_instance_of::<PyValueError>(py) => {
                            value_err(format!("state {r} of the batch: {}", err.value(py)))
                        }
                        err => err,
                    })
                }
                Err(e) => return Err(py_err(e)),
            }
        }
        let mut full = Vec::with_capacity(shape.len() + 1);
        if batched {
            full.push(rows.len());
        }
        full.extend_from_slice(shape);
        let a = Array::from_shape_vec(IxDyn(&full), flat)
            .map_err(|e| value_err(format!("internal shape error: {e}")))?;
        Ok(a.into_pyarray(py))
    }
}

/// Row-major entries of a matrix.
fn row_major(m: &nalgebra::DMatrix<f64>) -> Vec<f64> {
    m.transpose().as_slice().to_vec()
}

#[pymethods]
impl Model {
    /// A built-in model: `Model("pendulum" | "r3" | "usrt", base="exact",
    /// engine="generated")`.
    #[new]
    #[pyo3(signature = (tail, base = "exact", engine = "generated"))]
    fn new(tail: &str, base: &str, engine: &str) -> PyResult<Self> {
        let kind: TailKind = parse("tail", tail)?;
        Model::build(ModelData::builtin(kind), base, engine)
    }

    /// A model file (TOML), as `quadtail --model FILE`.
    #[staticmethod]
    #[pyo3(signature = (path, base = "exact", engine = "generated"))]
    fn from_file(path: PathBuf, base: &str, engine: &str) -> PyResult<Self> {
        let file = ModelFile::read(&path).map_err(py_err)?;
        Model::build(ModelData::new(file), base, engine)
    }

    /// The model's name.
    #[getter]
    fn name(&self) -> String {
        self.engine.model().name().to_string()
    }

    /// `exact` or `paper`.
    #[getter]
    fn base(&self) -> String {
        self.engine.mode().to_string()
    }

    /// Which code evaluates the dynamics (`generated`, `generated-parametric`
    /// or `reference`).
    #[getter]
    fn engine(&self) -> &'static str {
        self.engine.name()
    }

    /// The names of q, in order: the torso's six, then the tail's.
    #[getter]
    fn coordinates(&self) -> Vec<String> {
        self.engine.model().coordinate_names()
    }

    /// The names of the inputs u, legs first.
    #[getter]
    fn inputs(&self) -> Vec<String> {
        self.engine.model().input_names()
    }

    /// The model file's continuous parameters: `{path: value}`, in order.
    #[getter]
    fn parameters(&self) -> Vec<(String, f64)> {
        let f = &self.engine.model().file;
        let names = f.parameter_names().into_iter().map(|(p, _)| p);
        names.zip(f.parameter_values()).collect()
    }

    /// The initial pose: torso at rest height, tail coordinates 0.
    fn initial_q<'py>(&self, py: Python<'py>) -> Bound<'py, PyArrayDyn<f64>> {
        let m = self.engine.model();
        let q = m.initial_q(&vec![0.0; m.n() - 6]);
        Array::from_shape_vec(IxDyn(&[q.len()]), q)
            .expect("a vector")
            .into_pyarray(py)
    }

    /// `ID(q, q̇, q̈)`, the right-hand side of Eq. 3: `(n,)`, or `(B, n)`.
    fn inverse_dynamics<'py>(
        &self,
        py: Python<'py>,
        q: Arg<'py>,
        qd: Arg<'py>,
        qdd: Arg<'py>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let n = self.n();
        let args = [
            ("q", q.as_array(), n),
            ("qd", qd.as_array(), n),
            ("qdd", qdd.as_array(), n),
        ];
        self.map_rows(py, "the inverse dynamics", &args, &[n], |e, r| {
            Ok(e.inverse_dynamics(&r[..n], &r[n..2 * n], &r[2 * n..])
                .as_slice()
                .to_vec())
        })
    }

    /// `M(q)` (Eq. 80–83): `(n, n)`, or `(B, n, n)`.
    fn mass_matrix<'py>(
        &self,
        py: Python<'py>,
        q: Arg<'py>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let n = self.n();
        let args = [("q", q.as_array(), n)];
        self.map_rows(py, "the mass matrix", &args, &[n, n], |e, r| {
            Ok(row_major(&e.mass_matrix(r)))
        })
    }

    /// `ID(q, q̇, 0)`: `(n,)`, or `(B, n)`.
    fn bias<'py>(
        &self,
        py: Python<'py>,
        q: Arg<'py>,
        qd: Arg<'py>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let n = self.n();
        let args = [("q", q.as_array(), n), ("qd", qd.as_array(), n)];
        self.map_rows(py, "the bias", &args, &[n], |e, r| {
            Ok(e.bias(&r[..n], &r[n..]).as_slice().to_vec())
        })
    }

    /// The actuation matrix `[J_qaᵀ J_taᵀ]`: `(n, inputs)`, or `(B, n, inputs)`.
    fn actuation<'py>(
        &self,
        py: Python<'py>,
        q: Arg<'py>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let (n, c) = (self.n(), self.engine.model().n_inputs());
        let args = [("q", q.as_array(), n)];
        self.map_rows(py, "the actuation matrix", &args, &[n, c], |e, r| {
            Ok(row_major(&e.actuation(r)))
        })
    }

    /// `q̈` of Eq. 79, `M q̈ = A u − ID(q, q̇, 0)`: `(n,)`, or `(B, n)`. A
    /// singular M is a `ValueError` naming the leg, never a NaN.
    fn forward_dynamics<'py>(
        &self,
        py: Python<'py>,
        q: Arg<'py>,
        qd: Arg<'py>,
        u: Arg<'py>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let (n, c) = (self.n(), self.engine.model().n_inputs());
        let args = [
            ("q", q.as_array(), n),
            ("qd", qd.as_array(), n),
            ("u", u.as_array(), c),
        ];
        self.map_rows(py, "the forward dynamics", &args, &[n], |e, r| {
            let mut qdd = vec![0.0; n];
            e.forward_dynamics(&r[..n], &r[n..2 * n], &r[2 * n..], &mut qdd)?;
            Ok(qdd)
        })
    }

    /// The minimum-norm static inputs at `q` (default: the initial pose),
    /// legs first, as `quadtail statics`.
    #[pyo3(signature = (q = None))]
    fn statics<'py>(
        &self,
        py: Python<'py>,
        q: Option<Arg<'py>>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let (n, c) = (self.n(), self.engine.model().n_inputs());
        let q = match q {
            Some(q) => q.as_array().to_owned(),
            None => {
                let m = self.engine.model();
                let q0 = m.initial_q(&vec![0.0; n - 6]);
                Array::from_shape_vec(IxDyn(&[n]), q0).expect("a vector")
            }
        };
        let args = [("q", q.view(), n)];
        self.map_rows(py, "the static inputs", &args, &[c], |e, r| {
            Ok(static_inputs(e, r)?.as_slice().to_vec())
        })
    }

    fn __repr__(&self) -> String {
        format!(
            "quadtail.Model({:?}, base={:?}, engine={:?})",
            self.name(),
            self.base(),
            self.engine()
        )
    }
}

#[pymodule]
fn _quadtail(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Model>()?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
