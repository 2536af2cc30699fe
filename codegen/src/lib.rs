//! quadtail-codegen: a small compiler from the generic model to flat Rust.
//!
//! The pipeline, one module per stage (docs/codegen.md):
//!
//! 1. **Trace** (`trace`) — run generic code (`fn f<T: Real>`) on [`Sym`],
//!    the symbolic scalar, inside a [`Tracer`]; every op becomes a node.
//! 2. **Simplify** (`simplify`) — as nodes are made: hash-consing (equal
//!    `(op, args)` is one node), constant folding, algebraic identities.
//! 3. **Extract** (`function`) — [`Tracer::function`] keeps what an
//!    [`FnSpec`]'s outputs need (dead-code elimination) as a [`Function`].
//! 4. **Passes** (`passes`) — lanes: a region the model marks with
//!    `Real::lanes` or `Real::lanes_for` (the four legs, the USRT's joints,
//!    the mass matrix's column forces) is traced lane by lane, and where the
//!    lanes make the same arithmetic op it becomes one op on four lanes;
//!    FMA contraction: a product read only by one add fuses into it.
//! 5. **Schedule** (`schedule`) — the order of the `let`s, `sin`/`cos`
//!    pairs (the inputs' four at a time), variable names.
//! 6. **Backends** (`backend`, `emit`) — one body of the same statements
//!    per target of the [`Profile`] in [`EmitOptions`] ([`Backend`]:
//!    [`Avx2Fma`], also as a kernel-only copy; [`Sse2`]; [`Scalar`]
//!    elsewhere), and the public function that picks one: at compile time
//!    when the crate is built for a CPU with AVX2 and FMA, else at run
//!    time under the generated crate's `dispatch` feature, else the
//!    architecture's baseline. A function longer than
//!    [`EmitOptions::max_statements`] is cut into parts (rustc's debug
//!    info overflows its stack on ~10 000 nested `let`s). Math goes
//!    through a module written beside the code ([`MATH_MODULE`]).
//!
//! [`Function::eval`] gives the bits of the bodies that do not fuse,
//! [`Function::eval_fma`] the fused body's.
//!
//! For the quadruped–tail model: [`trace_model`] traces the six functions
//! of a model ([`FUNCTION_NAMES`], twist coordinates), [`emit_model_module`]
//! writes one model's module (constants, functions, slice wrappers, its
//! [`TABLE_MODULE`] entry), [`Builder`] is the build API a `build.rs` calls
//! (the generated crate's, or a user's for their own model files), and
//! [`write_standalone_crate`] writes a `no_std` crate for a user's own model
//! file (behind `quadtail codegen --model FILE --out DIR`).
//!
//! ```
//! use quadtail_codegen::{emit_module, EmitOptions, FnSpec, Output, Tracer};
//! use quadtail_model::Real;
//!
//! fn tip<T: Real>(q: &[T]) -> [T; 2] {
//!     [q[0].cos() + (q[0] + q[1]).cos(), q[0].sin() + (q[0] + q[1]).sin()]
//! }
//!
//! let mut t = Tracer::new();
//! let q = t.input("q", &["q1", "q2"]);
//! let f = t
//!     .function(FnSpec::new("tip", &["q"], Output::Vector(tip(&q).to_vec())).doc("Tip position."))
//!     .unwrap();
//! assert_eq!(f.eval(&[&[0.0, 0.0]]).unwrap(), tip(&[0.0, 0.0]).to_vec());
//! let src = emit_module(&[f], &EmitOptions::default()).unwrap();
//! assert!(src.contains("m::sin_cos(q1)"));
//! ```
//!
//! What traced code must respect: no `if`/`match`/comparison on values (a
//! `Sym` has no value; `==` is node identity), every state-dependent choice
//! goes through a [`quadtail_model::Real`] primitive.

mod backend;
mod builder;
mod diff;
mod emit;
mod error;
mod ffi;
mod function;
mod generate;
mod graph;
mod interp;
mod module;
mod passes;
mod report;
mod schedule;
mod simplify;
mod topology;
mod trace;

pub use backend::{Avx2Fma, Backend, Features, Profile, Scalar, Sse2, Target};
pub use builder::{Builder, Flavour};
pub use diff::Sweep;
pub use emit::{emit_module, EmitOptions, HEADER, MAX_STATEMENTS};
pub use error::CodegenError;
#[cfg(feature = "c")]
pub use ffi::c_header;
pub use ffi::{ffi_source, STATUS};
pub use function::{Function, InputArg, Shape};
pub use generate::{
    generate_out_dir, read_model_list, write_standalone_crate, Emitted, GenerateError, ModelSource,
    INCLUDE_FILE, LIBM_VERSION, MARKER,
};
pub use module::{
    derivative_profile, emit_model_module, emit_parametric_module, parametric_derivative_profile,
    report_text, ModuleOptions, DERIVATIVE_PART, DERIVATIVE_PART_NO_DEBUG_INFO, TABLE_MODULE,
};
pub use report::{OpCounts, Report};
pub use topology::{
    all_function_names, trace_model, trace_parametric, trace_selected, ModelCode, Selection,
    CONTROLLER_NAMES, DERIVATIVE_NAMES, FUNCTION_NAMES, PARAMETER_DERIVATIVE_NAMES,
};
pub use trace::{FnSpec, Output, Sym, Tracer};

/// Source of the math module the emitted code calls (`m::sin`, …): `f64`
/// methods under the generated crate's `std` feature, `libm` otherwise.
/// Write it beside the generated functions, at [`EmitOptions::math_path`].
pub const MATH_MODULE: &str = include_str!("../templates/math.rs");
