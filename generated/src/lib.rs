//! quadtail-generated: the whole-body dynamics of every model file listed in
//! `models.toml`, traced from the model crate's own generic code by
//! quadtail-codegen at build time: straight-line code over fixed-size
//! arrays, every constant of the geometry folded in, no heap, no loops.
//!
//! One module per model (`pendulum`, `r3`, `usrt`, …) with `N`, `N_INPUTS`,
//! `NAME`, `MODEL_FILE`, the functions in twist coordinates
//! `ν = [v; ω; q̇_t]` — `inverse_dynamics`, `mass_matrix`, `bias`,
//! `actuation`, `leg_angles`, and `forward_system` (Eq. 79 as one augmented
//! system `[M | A u − bias]`) — their `_slice` forms, and its [`Module`]
//! entry of [`MODULES`]. In the `Paper` base mode twist and q̇ coincide; in
//! `Exact` mode map with `E(φ)` (the runtime's generated engine does).
//!
//! For controllers, the same in q with the exact base map `E(φ)` traced in
//! (docs/controllers.md): `inverse_dynamics_q`, `mass_matrix_q`, `bias_q`,
//! `actuation_q`; `forward_dynamics(q, q̇, u) → Result<q̈, SolveError>`
//! (Eq. 79 solved by LDLᵀ on the stack); `min_norm_actuation(q, q̇, q̈)`
//! (`u = A⁺ ID`, where A has full row rank) and `min_norm_leg_torques(q, q̇,
//! q̈, u_tail)` (the torso rows by the legs); and `task_points(q, q̇)`: the
//! torso, its rotation, the feet from the torso, the tail's tip and COM and
//! the robot's COM, each with its Jacobian in q and `J̇ q̇` ([`TaskPoint`]).
//!
//! Each model module has a child module `parametric`: the same functions
//! with the model file's continuous parameters (`parametric::PARAMETERS`,
//! `UNITS`, `VALUES`) as their first argument `p`, so that one topology
//! serves every geometry without a rebuild.
//!
//! `no_std`: angles through `libm` (inline for small arguments, with libm's
//! digits); square roots through `libm`, or `f64::sqrt` with `std`. The four
//! legs run as lanes of [`math::F4`]. On x86-64 each function runs a body
//! compiled for AVX2 and FMA where the CPU has them: chosen at compile time
//! when the crate is built for such a CPU (`-C target-cpu=native`, with or
//! without `std`), else at run time with the `dispatch` feature (which needs
//! `std`), else the baseline body.
//! [`REPORT`] holds the operation counts before and after simplification.
//!
//! ```
//! use quadtail_generated::usrt;
//!
//! let mut q = [0.0; usrt::N];
//! q[2] = 0.4; // the torso at its rest height (m), tail straight
//! let (nu, nud) = ([0.0; usrt::N], [0.0; usrt::N]);
//! let tau = usrt::inverse_dynamics(&q, &nu, &nud); // Eq. 3, right-hand side
//! let m = usrt::mass_matrix(&q); // [[f64; N]; N], Eq. 80–83
//! assert!(tau[2] > 0.0 && m[2][2] > 0.0); // the legs carry the weight
//!
//! // the same robot with a heavier tail link, no rebuild
//! let mut p = usrt::parametric::VALUES;
//! let k = usrt::parametric::PARAMETERS.iter().position(|s| *s == "tail.link.mass").unwrap();
//! p[k] *= 2.0;
//! let heavier = usrt::parametric::inverse_dynamics(&p, &q, &nu, &nud);
//! assert!(heavier[2] > tau[2]);
//!
//! // in q: the accelerations the inputs give, and the inputs for them back
//! let u = [0.0; usrt::N_INPUTS];
//! let qdd = usrt::forward_dynamics(&q, &nu, &u).unwrap();
//! assert!(qdd[2] < 0.0); // limp legs: the torso falls
//! let legs = usrt::min_norm_leg_torques(&q, &nu, &qdd, &[0.0; 6]).unwrap();
//! assert!(legs.iter().all(|t| t.abs() < 1e-9));
//! ```

#![no_std]

// the `std` feature takes sqrt (and acos, asin) from f64's own methods
#[cfg(feature = "std")]
extern crate std;

// `math` (the math the generated functions call), the table type and one
// module per model
include!(concat!(env!("OUT_DIR"), "/quadtail.rs"));
