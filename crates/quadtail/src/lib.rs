//! quadtail: the runtime around the model — engines, statics, forward
//! dynamics, simulation, scenario files and the tail controllers. The
//! paper's study (experiments, summary, figures) is `quadtail-study`.

pub mod control;
pub mod engine;
pub mod generated;
pub mod lqr;
pub mod ode;
mod qspace;
pub mod scenario;
pub mod sim;
pub mod statics;
pub mod stiff;
pub mod trajectory;

pub use engine::{Engine, Reference};
