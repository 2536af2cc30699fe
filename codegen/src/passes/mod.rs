//! The passes between extraction and scheduling, each a plan the backends
//! read: which ops run as four lanes ([`lanes`]), then which products fuse
//! into multiply–adds ([`fuse`], for backends that fuse). Neither changes
//! the nodes, so every body computes the same graph; the interpreter
//! reproduces each plan's rounding ([`crate::Function::eval`],
//! [`crate::Function::eval_fma`]).

pub(crate) mod fuse;
pub(crate) mod lanes;
