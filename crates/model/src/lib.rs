//! quadtail-model: the whole-body dynamics of a quadruped standing on four
//! pinned feet with a robotic tail (pendulum, R3, USRT), written once and
//! generic over the scalar type ([`Real`]).
//!
//! Instantiated with `f64` this is the reference implementation; the
//! generator in `codegen/` runs the same code on symbols.

pub mod body;
pub mod chain;
pub mod controller;
pub mod derivatives;
pub mod dual;
pub mod error;
pub mod file;
pub mod kin;
pub mod local;
pub mod model;
pub mod params;
pub mod quadruped;
pub mod scalar;
pub mod solve;
pub mod tail;

pub use dual::Dual;
pub use error::ModelError;
pub use file::ModelFile;
pub use model::{BaseMode, Kinematics, Model};
pub use scalar::Real;
pub use tail::{TailKind, TailParams};

impl Model {
    /// One of the paper's three models, built in.
    pub fn builtin(kind: TailKind) -> Model {
        let (text, name) = match kind {
            TailKind::Pendulum => (file::builtin::PENDULUM, "models/pendulum.toml"),
            TailKind::R3 => (file::builtin::R3, "models/r3.toml"),
            TailKind::Usrt => (file::builtin::USRT, "models/usrt.toml"),
        };
        let f = ModelFile::parse(text, std::path::Path::new(name))
            .expect("built-in model files are valid");
        Model::new(f)
    }
}
