//! quadtail-study: the paper's comparative study (Sect. 5) on top of the
//! runtime — the runs of E1–E4 ([`experiments`]), the summary that sets
//! them next to the paper's claims ([`report`]) and Fig. 9–16 ([`plots`]).
//! A controller that depends on `quadtail` alone builds none of this.

pub mod balance;
pub mod experiments;
pub mod optimize;
pub mod pareto;
pub mod plots;
pub mod report;
pub mod sweep;
