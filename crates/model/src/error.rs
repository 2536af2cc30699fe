//! Errors of the model: bad model files, unreachable poses, singular states.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error("{path}: cannot read: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {message}")]
    Parse { path: PathBuf, message: String },
    #[error("{path}: {field} = {value}: {reason}")]
    Invalid {
        path: PathBuf,
        field: String,
        value: String,
        reason: String,
    },
    #[error("leg {leg} cannot reach its foot: {reason}")]
    Unreachable { leg: usize, reason: String },
    #[error("state has {got} {what}, the model needs {expected}")]
    Dimension {
        what: &'static str,
        got: usize,
        expected: usize,
    },
    #[error("{what} is not finite (NaN or infinite) at index {index}")]
    NotFinite { what: &'static str, index: usize },
    #[error("{what} is not finite (entry {index}) at q = {q}, q̇ = {qd}: the state is beyond what the model can evaluate")]
    NonFiniteResult {
        what: String,
        index: usize,
        q: String,
        qd: String,
    },
    #[error("singular state: {0}")]
    Singular(String),
}
