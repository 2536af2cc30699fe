//! quadtail-model: the whole-body dynamics of a quadruped standing on four
//! pinned feet with a robotic tail (pendulum, R3, USRT), written once and
//! generic over the scalar type ([`Real`]).

pub mod scalar;

pub use scalar::Real;
