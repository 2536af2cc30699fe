//! quadtail: the runtime around the model — statics, forward simulation.

pub mod ode;
