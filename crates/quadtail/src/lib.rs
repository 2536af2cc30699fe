//! quadtail: the runtime around the model — engines, statics, forward
//! dynamics and simulation.

pub mod control;
pub mod engine;
pub mod experiments;
pub mod generated;
pub mod ode;
pub mod plots;
pub mod report;
pub mod scenario;
pub mod sim;
pub mod statics;
pub mod trajectory;

pub use engine::{Engine, Reference};
