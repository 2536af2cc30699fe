//! `quadtail.Model`: one engine (generated or reference) for one model and
//! base mode. Its dynamics take numpy arrays of one state, `(n,)`, or of a
//! batch, `(B, n)`, which runs on all cores with the interpreter released,
//! each state's result written straight into the output array.

use std::path::PathBuf;

use numpy::ndarray::{ArrayD, ArrayViewD, Axis, CowArray, IxDyn, Slice};
use numpy::{
    AllowTypeChange, IntoPyArray, PyArray1, PyArrayDyn, PyArrayLikeDyn, PyArrayMethods,
    PyUntypedArrayMethods,
};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use quadtail::engine::{check_result, Engine};
use quadtail::generated::EngineKind;
use quadtail::statics::static_inputs;
use quadtail_model::controller::TASK_POINTS;
use quadtail_model::{BaseMode, Model as ModelData, ModelError, ModelFile, TailKind};
use rayon::prelude::*;

use crate::{parse, py_err, value_err};

type Arg<'py> = PyArrayLikeDyn<'py, f64, AllowTypeChange>;
type Array<'py> = Bound<'py, PyArrayDyn<f64>>;

/// One argument of a call, C-contiguous (copied only if it was not), with
/// its length per state.
struct Rows<'a> {
    data: CowArray<'a, f64, IxDyn>,
    len: usize,
}

impl Rows<'_> {
    /// State `r`'s numbers (the one state of an unbatched argument).
    fn row(&self, r: usize) -> &[f64] {
        let all = self.data.as_slice().expect("standard layout");
        if self.data.ndim() == 1 {
            all
        } else {
            &all[r * self.len..(r + 1) * self.len]
        }
    }
}

fn check_width(name: &str, width: usize, len: usize) -> PyResult<()> {
    if width != len {
        return Err(value_err(format!(
            "{name} has {width} numbers per state, the model has {len}"
        )));
    }
    Ok(())
}

/// The body of every call on one state: `(q, q̇)` checked as the CLI checks
/// a state, `f` into `o`, then `o`'s finiteness.
fn checked_call(
    engine: &dyn Engine,
    what: &str,
    x: &[&[f64]],
    qd: &[f64],
    o: &mut [f64],
    f: &(impl Fn(&dyn Engine, &[&[f64]], &mut [f64]) -> Result<(), ModelError> + ?Sized),
) -> Result<(), ModelError> {
    engine.check_state(x[0], qd)?;
    f(engine, x, o)?;
    check_result(what, o, x[0], qd)
}

/// Whether a call's second argument is q̇ (else q̇ is 0): `(q, qd, …)`.
fn has_qd<T>(args: &[(&str, T, usize)]) -> bool {
    args.get(1).is_some_and(|a| a.0 == "qd")
}

fn batch_name(b: Option<usize>) -> String {
    b.map_or("one state".into(), |b| format!("a batch of {b}"))
}

/// The arguments of one call and its batch size (`None`: one state). Every
/// argument is `(len,)` or `(B, len)` with the same B; `names` name them in
/// errors.
fn rows_of<'a>(
    args: Vec<(&str, ArrayViewD<'a, f64>, usize)>,
) -> PyResult<(Vec<Rows<'a>>, Option<usize>)> {
    let mut batch = None;
    let mut rows = Vec::with_capacity(args.len());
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
        check_width(name, width, len)?;
        match batch {
            None => batch = Some(b),
            Some(x) if x != b => {
                return Err(value_err(format!(
                    "{name} is {}, the arguments before it {}",
                    batch_name(b),
                    batch_name(x)
                )))
            }
            _ => {}
        }
        let data = if a.is_standard_layout() {
            CowArray::from(a)
        } else {
            CowArray::from(a.as_standard_layout().into_owned())
        };
        rows.push(Rows { data, len });
    }
    Ok((rows, batch.flatten()))
}

/// Splits the last axis of `a` at `cuts` (`(from, to)`; `to = None`: the one
/// column `from`, the axis dropped).
fn split_last(a: &ArrayD<f64>, cuts: &[(usize, Option<usize>)]) -> Vec<ArrayD<f64>> {
    let last = Axis(a.ndim() - 1);
    cuts.iter()
        .map(|&(from, to)| match to {
            Some(to) => a.slice_axis(last, Slice::from(from..to)).to_owned(),
            None => a.index_axis(last, from).to_owned(),
        })
        .collect()
}

/// [`split_last`] as numpy arrays.
fn split_py<'py, const K: usize>(
    py: Python<'py>,
    a: &ArrayD<f64>,
    cuts: &[(usize, Option<usize>); K],
) -> [Array<'py>; K] {
    let parts: Vec<Array<'py>> = (split_last(a, cuts).into_iter())
        .map(|x| x.into_pyarray(py))
        .collect();
    parts.try_into().expect("one part per cut")
}

/// Row-major entries of a matrix into `out`.
fn row_major(m: &nalgebra::DMatrix<f64>, out: &mut [f64]) {
    for (r, row) in out.chunks_exact_mut(m.ncols()).enumerate() {
        for (c, x) in row.iter_mut().enumerate() {
            *x = m[(r, c)];
        }
    }
}

/// One model's dynamics (q-space, either base mode).
#[pyclass(module = "quadtail", frozen)]
pub struct Model {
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

    fn c(&self) -> usize {
        self.engine.model().n_inputs()
    }

    /// Evaluates `f` on every state (in parallel, the interpreter released,
    /// for a batch), each state checked as the CLI checks one: `(q, q̇)`
    /// first (`q̇` is the argument named `qd`, else 0), then the result's
    /// finiteness. `f` writes one result, of `shape`, into its slice of
    /// the output; a batch's output is `(B, shape…)`.
    fn map_rows(
        &self,
        py: Python<'_>,
        what: &str,
        args: Vec<(&str, ArrayViewD<'_, f64>, usize)>,
        shape: &[usize],
        f: impl Fn(&dyn Engine, &[&[f64]], &mut [f64]) -> Result<(), ModelError> + Sync,
    ) -> PyResult<ArrayD<f64>> {
        let has_qd = has_qd(&args);
        let (rows, batch) = rows_of(args)?;
        let width: usize = shape.iter().product();
        let count = batch.unwrap_or(1);
        let mut out = vec![0.0; count * width];
        let zeros = vec![0.0; if has_qd { 0 } else { self.n() }];
        let engine: &(dyn Engine + Send + Sync) = self.engine.as_ref();
        let one = |r: usize, o: &mut [f64]| -> Result<(), ModelError> {
            let x: [&[f64]; 3] = std::array::from_fn(|k| rows.get(k).map_or(&[][..], |a| a.row(r)));
            let qd = if has_qd { x[1] } else { &zeros[..] };
            checked_call(engine, what, &x[..rows.len()], qd, o, &f)
        };
        // the first failing state, by index (the same whichever thread finds it)
        let failed = if count > 1 {
            py.detach(|| {
                (out.par_chunks_mut(width).enumerate().with_min_len(8))
                    .filter_map(|(r, o)| one(r, o).err().map(|e| (r, e)))
                    .min_by_key(|(r, _)| *r)
            })
        } else {
            (out.chunks_mut(width).enumerate()).find_map(|(r, o)| one(r, o).err().map(|e| (r, e)))
        };
        match failed {
            None => {}
            Some((r, e)) if batch.is_some() => {
                return Err(match py_err(e) {
                    err if err.is_instance_of::<PyValueError>(py) => {
                        value_err(format!("state {r} of the batch: {}", err.value(py)))
                    }
                    err => err,
                })
            }
            Some((_, e)) => return Err(py_err(e)),
        }
        let full: Vec<usize> = batch.into_iter().chain(shape.iter().copied()).collect();
        ArrayD::from_shape_vec(IxDyn(&full), out)
            .map_err(|e| value_err(format!("internal shape error: {e}")))
    }

    /// [`Model::map_rows`] on any arguments numpy turns into float64 arrays,
    /// the result as a numpy array. One state of float64 vectors (the
    /// controller's call) is read in place and written straight into the
    /// result: no conversion, no borrow bookkeeping, nothing copied.
    fn map<'py>(
        &self,
        py: Python<'py>,
        what: &str,
        args: &[(&str, &Bound<'py, PyAny>, usize)],
        shape: &[usize],
        f: impl Fn(&dyn Engine, &[&[f64]], &mut [f64]) -> Result<(), ModelError> + Sync,
    ) -> PyResult<Array<'py>> {
        let vectors: Option<Vec<&Bound<'py, PyArray1<f64>>>> = (args.iter())
            .map(|(_, a, _)| {
                a.cast::<PyArray1<f64>>()
                    .ok()
                    .filter(|a| a.is_c_contiguous())
            })
            .collect();
        if let Some(vectors) = vectors {
            // SAFETY: C-contiguous f64 arrays, read while the GIL is held (no
            // Python code runs until this returns) and never written. As
            // numpy's own C API, this trusts other native code not to write
            // them without the GIL.
            let x: Vec<&[f64]> = (vectors.iter())
                .map(|a| unsafe { a.as_slice() }.expect("C-contiguous"))
                .collect();
            for ((name, _, len), x) in args.iter().zip(&x) {
                check_width(name, x.len(), *len)?;
            }
            let out = PyArrayDyn::<f64>::zeros(py, IxDyn(shape), false);
            // SAFETY: made here, so this is the one reference to its data
            let o = unsafe { out.as_slice_mut() }.expect("a new array is contiguous");
            let zeros = vec![0.0; if has_qd(args) { 0 } else { self.n() }];
            let qd = if has_qd(args) { x[1] } else { &zeros[..] };
            checked_call(self.engine.as_ref(), what, &x, qd, o, &f).map_err(py_err)?;
            return Ok(out);
        }
        let likes: Vec<Arg<'py>> = (args.iter())
            .map(|(_, a, _)| a.extract::<Arg<'py>>().map_err(PyErr::from))
            .collect::<PyResult<_>>()?;
        let views = (args.iter().zip(&likes))
            .map(|((name, _, len), a)| (*name, a.as_array(), *len))
            .collect();
        Ok(self.map_rows(py, what, views, shape, f)?.into_pyarray(py))
    }

    /// The arguments `(q, q̇, x)` of a call, `x` of `len` numbers per state.
    fn state_and<'a>(
        &self,
        q: &'a Arg<'_>,
        qd: &'a Arg<'_>,
        (name, x, len): (&'a str, &'a Arg<'_>, usize),
    ) -> Vec<(&'a str, ArrayViewD<'a, f64>, usize)> {
        let n = self.n();
        vec![
            ("q", q.as_array(), n),
            ("qd", qd.as_array(), n),
            (name, x.as_array(), len),
        ]
    }

    /// The initial pose's q: torso at rest height, tail coordinates 0.
    fn q0(&self) -> ArrayD<f64> {
        let m = self.engine.model();
        let q = m.initial_q(&vec![0.0; m.n() - 6]);
        ArrayD::from_shape_vec(IxDyn(&[q.len()]), q).expect("a vector")
    }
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

    /// The model file's continuous parameters: `[(path, value)]`, in order.
    #[getter]
    fn parameters(&self) -> Vec<(String, f64)> {
        let f = &self.engine.model().file;
        let names = f.parameter_names().into_iter().map(|(p, _)| p);
        names.zip(f.parameter_values()).collect()
    }

    /// The initial pose: torso at rest height, tail coordinates 0.
    fn initial_q<'py>(&self, py: Python<'py>) -> Array<'py> {
        self.q0().into_pyarray(py)
    }

    /// `ID(q, q̇, q̈)`, the right-hand side of Eq. 3: `(n,)`, or `(B, n)`.
    fn inverse_dynamics<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
        qdd: &Bound<'py, PyAny>,
    ) -> PyResult<Array<'py>> {
        let n = self.n();
        let args = [("q", q, n), ("qd", qd, n), ("qdd", qdd, n)];
        self.map(py, "the inverse dynamics", &args, &[n], |e, x, o| {
            e.inverse_dynamics_into(x[0], x[1], x[2], o);
            Ok(())
        })
    }

    /// `M(q)` (Eq. 80–83): `(n, n)`, or `(B, n, n)`.
    fn mass_matrix<'py>(&self, py: Python<'py>, q: &Bound<'py, PyAny>) -> PyResult<Array<'py>> {
        let n = self.n();
        self.map(py, "the mass matrix", &[("q", q, n)], &[n, n], |e, x, o| {
            row_major(&e.mass_matrix(x[0]), o);
            Ok(())
        })
    }

    /// `ID(q, q̇, 0)`: `(n,)`, or `(B, n)`.
    fn bias<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
    ) -> PyResult<Array<'py>> {
        let n = self.n();
        self.map(
            py,
            "the bias",
            &[("q", q, n), ("qd", qd, n)],
            &[n],
            |e, x, o| {
                o.copy_from_slice(e.bias(x[0], x[1]).as_slice());
                Ok(())
            },
        )
    }

    /// The actuation matrix `[J_qaᵀ J_taᵀ]`: `(n, inputs)`, or `(B, n, inputs)`.
    fn actuation<'py>(&self, py: Python<'py>, q: &Bound<'py, PyAny>) -> PyResult<Array<'py>> {
        let (n, c) = (self.n(), self.c());
        self.map(
            py,
            "the actuation matrix",
            &[("q", q, n)],
            &[n, c],
            |e, x, o| {
                row_major(&e.actuation(x[0]), o);
                Ok(())
            },
        )
    }

    /// `q̈` of Eq. 79, `M q̈ = A u − ID(q, q̇, 0)`: `(n,)`, or `(B, n)`. A
    /// singular M is a `ValueError` naming the leg, never a NaN.
    fn forward_dynamics<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
        u: &Bound<'py, PyAny>,
    ) -> PyResult<Array<'py>> {
        let (n, c) = (self.n(), self.c());
        let args = [("q", q, n), ("qd", qd, n), ("u", u, c)];
        self.map(py, "the forward dynamics", &args, &[n], |e, x, o| {
            e.forward_dynamics(x[0], x[1], x[2], o)
        })
    }

    /// `(∂τ/∂q, ∂τ/∂q̇)` of the inverse dynamics, rows by output: each
    /// `(n, n)`, or `(B, n, n)`; exact to round-off, as `quadtail
    /// derivatives`.
    fn inverse_dynamics_derivatives<'py>(
        &self,
        py: Python<'py>,
        q: Arg<'py>,
        qd: Arg<'py>,
        qdd: Arg<'py>,
    ) -> PyResult<(Array<'py>, Array<'py>)> {
        let n = self.n();
        let args = self.state_and(&q, &qd, ("qdd", &qdd, n));
        // row i: [∂τ_i/∂q | ∂τ_i/∂q̇]
        let what = "the inverse dynamics' derivatives";
        let a = self.map_rows(py, what, args, &[n, 2 * n], |e, x, o| {
            let (dq, dqd) = e.inverse_dynamics_derivatives(x[0], x[1], x[2])?;
            for ((row, a), b) in o.chunks_exact_mut(2 * n).zip(&dq).zip(&dqd) {
                row[..n].copy_from_slice(a);
                row[n..].copy_from_slice(b);
            }
            Ok(())
        })?;
        let [dq, dqd] = split_py(py, &a, &[(0, Some(n)), (n, Some(2 * n))]);
        Ok((dq, dqd))
    }

    /// `(q̈, ∂q̈/∂q, ∂q̈/∂q̇, ∂q̈/∂u)` of the forward dynamics: `(n,)`, `(n, n)`,
    /// `(n, n)`, `(n, inputs)`, each with a leading B for a batch.
    fn forward_dynamics_derivatives<'py>(
        &self,
        py: Python<'py>,
        q: Arg<'py>,
        qd: Arg<'py>,
        u: Arg<'py>,
    ) -> PyResult<(Array<'py>, Array<'py>, Array<'py>, Array<'py>)> {
        let (n, c) = (self.n(), self.c());
        let args = self.state_and(&q, &qd, ("u", &u, c));
        // row i: [q̈_i, ∂q̈_i/∂q, ∂q̈_i/∂q̇, ∂q̈_i/∂u]
        let w = 1 + 2 * n + c;
        let what = "the forward dynamics' derivatives";
        let a = self.map_rows(py, what, args, &[n, w], |e, x, o| {
            let (mut qdd, mut jac) = (vec![0.0; n], vec![0.0; n * (w - 1)]);
            e.forward_dynamics_derivatives_into(x[0], x[1], x[2], &mut qdd, &mut jac)?;
            for ((row, v), j) in o.chunks_exact_mut(w).zip(&qdd).zip(jac.chunks_exact(w - 1)) {
                row[0] = *v;
                row[1..].copy_from_slice(j);
            }
            Ok(())
        })?;
        let cuts = [
            (0, None),
            (1, Some(1 + n)),
            (1 + n, Some(1 + 2 * n)),
            (1 + 2 * n, Some(w)),
        ];
        let [qdd, dq, dqd, du] = split_py(py, &a, &cuts);
        Ok((qdd, dq, dqd, du))
    }

    /// The task-space points at `(q, q̇)` (q̇ default 0), world frame:
    /// `{name: (x, J, J̇ q̇)}` with `x` (3,), the Jacobian in q `J` (3, n) and
    /// the bias acceleration `J̇ q̇` (3,), each with a leading B for a batch.
    /// The points: torso (P), torso_rotation (x the angles φ, `J q̇` the
    /// angular velocity), foot_1..4 (from P in the torso's axes), tail_tip,
    /// tail_com and com (the robot's).
    #[pyo3(signature = (q, qd = None))]
    fn task_space<'py>(
        &self,
        py: Python<'py>,
        q: Arg<'py>,
        qd: Option<Arg<'py>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let n = self.n();
        let q = q.as_array();
        let zeros = ArrayD::zeros(q.raw_dim());
        let qd = qd.as_ref().map_or(zeros.view(), |a| a.as_array());
        let args = vec![("q", q, n), ("qd", qd, n)];
        let w = 6 + 3 * n;
        let what = "the task-space kinematics";
        let a = self.map_rows(py, what, args, &[TASK_POINTS.len(), w], |e, x, o| {
            let points = e.model().task_space(e.mode(), x[0], x[1]);
            for (row, p) in o.chunks_exact_mut(w).zip(&points) {
                row[..3].copy_from_slice(p.x.as_slice());
                row[3..3 + 3 * n].copy_from_slice(&p.j);
                row[3 + 3 * n..].copy_from_slice(p.jdqd.as_slice());
            }
            Ok(())
        })?;
        let d = PyDict::new(py);
        let points = Axis(a.ndim() - 2);
        for (k, name) in TASK_POINTS.iter().enumerate() {
            let p = a.index_axis(points, k).to_owned();
            let cuts = [(0, Some(3)), (3, Some(3 + 3 * n)), (3 + 3 * n, Some(w))];
            let [x, j, jdqd]: [ArrayD<f64>; 3] =
                split_last(&p, &cuts).try_into().expect("three parts");
            // J: (…, 3n) as (…, 3, n)
            let mut shape = j.shape().to_vec();
            shape.pop();
            shape.extend([3, n]);
            let j = j
                .into_shape_with_order(IxDyn(&shape))
                .map_err(|e| value_err(format!("internal shape error: {e}")))?;
            let [x, j, jdqd] = [x, j, jdqd].map(|a| a.into_pyarray(py));
            d.set_item(*name, (x, j, jdqd))?;
        }
        Ok(d)
    }

    /// The minimum-norm static inputs at `q` (default: the initial pose),
    /// legs first, as `quadtail statics`.
    #[pyo3(signature = (q = None))]
    fn statics<'py>(&self, py: Python<'py>, q: Option<Arg<'py>>) -> PyResult<Array<'py>> {
        let (n, c) = (self.n(), self.c());
        let q0 = self.q0();
        let q = q.as_ref().map_or(q0.view(), |a| a.as_array());
        let args = vec![("q", q, n)];
        let u = self.map_rows(py, "the static inputs", args, &[c], |e, x, o| {
            o.copy_from_slice(static_inputs(e, x[0])?.as_slice());
            Ok(())
        })?;
        Ok(u.into_pyarray(py))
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
