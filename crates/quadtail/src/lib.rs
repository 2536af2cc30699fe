//! quadtail: the runtime around the model — engines, statics, forward
//! dynamics and simulation.

pub mod engine;
pub mod generated;
pub mod ode;
pub mod scenario;
pub mod sim;
pub mod statics;

pub use engine::{Engine, Reference};
