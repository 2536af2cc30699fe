//! `quadtail._quadtail`: the Rust side of the Python package. `dynamics`
//! holds `Model` (the dynamics of one model on numpy arrays); `runs` the
//! simulations, the study and the sweeps. `python/quadtail/__init__.py` is
//! the API users see.

mod dynamics;
mod runs;

use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use quadtail_model::ModelError;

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

#[pymodule]
fn _quadtail(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<dynamics::Model>()?;
    runs::register(m)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
