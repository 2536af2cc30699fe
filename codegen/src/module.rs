//! One model's module: its constants, the six traced functions over
//! fixed-size arrays, slice wrappers and its entry of the uniform table
//! ([`TABLE_MODULE`]).

use proc_macro2::{Literal, TokenStream};
use quote::{format_ident, quote};

use crate::backend::{Avx2Fma, Profile, Scalar, Sse2, Target};
use crate::emit::{emit_module, EmitOptions, HEADER};
use crate::error::CodegenError;
use crate::function::Shape;
use crate::topology::{
    ModelCode, CONTROLLER_NAMES, DERIVATIVE_NAMES, FUNCTION_NAMES, PARAMETER_DERIVATIVE_NAMES,
    UNCHECKED,
};
use quadtail_model::controller::{LEG_INPUTS, TASK_POINTS};

/// Source of the `Module` table type and the `array` helper the model
/// modules refer to, at [`ModuleOptions::table_path`].
pub const TABLE_MODULE: &str = include_str!("../templates/table.rs");

/// Where a model module finds its helpers, and how its functions are emitted.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ModuleOptions {
    /// Path of the item holding [`TABLE_MODULE`] (`Module`, `array`).
    pub table_path: String,
    /// The math module's path, the parts' size and the bodies' profile.
    pub emit: EmitOptions,
    /// The bodies of the derivative functions: ten times the operations of
    /// the others, so by default without the kernel-only copy
    /// ([`derivative_profile`]; docs/codegen.md, "Derivatives").
    pub derivative_profile: Profile,
    /// The bodies of the parametric flavour's derivative functions
    /// ([`parametric_derivative_profile`]).
    pub parametric_derivative_profile: Profile,
    /// The bodies of the q-space and task-space functions
    /// ([`crate::CONTROLLER_NAMES`]): by default [`derivative_profile`]'s,
    /// without the kernel-only copy (21 % on the USRT's ID, 5 % on its M,
    /// BENCHMARKS.md), whose third body per function made every build of
    /// the generated crate minutes longer.
    pub controller_profile: Profile,
    /// Also the module `na` of every function on nalgebra's types, under
    /// `#[cfg(feature = "nalgebra")]`: for a crate that declares that
    /// feature (the generated crate does; a standalone one does not).
    pub nalgebra: bool,
    /// Statements per part of a derivative function at most (with
    /// `emit.max_statements`, the smaller): with debug info LLVM recurses
    /// once per nested `let` and per inlined call in it, and these bodies
    /// inline more, so [`DERIVATIVE_PART`] by default.
    pub derivative_part: usize,
}

/// [`ModuleOptions::derivative_part`]'s default, safe with debug info.
pub const DERIVATIVE_PART: usize = 500;

/// [`ModuleOptions::derivative_part`] for a build without debug info (what
/// `generated/`'s build script picks then): parts as long as the other
/// functions', which compile in two thirds of the time and run about 6 %
/// faster (fewer values passed between parts).
pub const DERIVATIVE_PART_NO_DEBUG_INFO: usize = 1500;

/// [`ModuleOptions::derivative_profile`]'s default: AVX2 with FMA, the
/// SSE2 baseline, scalar elsewhere (no kernel-only copy: sines and cosines
/// are a small share of these functions, their compile time is not).
pub fn derivative_profile() -> Profile {
    Profile::new(vec![
        Target::new(&Avx2Fma),
        Target::new(&Sse2),
        Target::new(&Scalar),
    ])
    .expect("a valid profile")
}

/// [`ModuleOptions::parametric_derivative_profile`]'s default: the SSE2
/// baseline alone on x86-64, scalar elsewhere. One body instead of two
/// keeps a clean release build of the workspace under five minutes; it runs
/// about 1.7× slower than the AVX2 body and 20× faster than the duals.
pub fn parametric_derivative_profile() -> Profile {
    Profile::new(vec![Target::new(&Sse2), Target::new(&Scalar)]).expect("a valid profile")
}

impl Default for ModuleOptions {
    fn default() -> ModuleOptions {
        ModuleOptions {
            table_path: "crate".to_owned(),
            emit: EmitOptions::default(),
            derivative_profile: derivative_profile(),
            parametric_derivative_profile: parametric_derivative_profile(),
            derivative_part: DERIVATIVE_PART,
            controller_profile: derivative_profile(),
            nalgebra: false,
        }
    }
}

/// The module source for `code`, traced from the model file `model_text`
/// (kept verbatim as `MODEL_FILE`). Deterministic.
///
/// `parametric`: the path of the module of its parametric flavour
/// ([`emit_parametric_module`]), which `MODULE.parametric` then names.
pub fn emit_model_module(
    name: &str,
    model_text: &str,
    code: &ModelCode,
    parametric: Option<&str>,
    opts: &ModuleOptions,
) -> Result<String, CodegenError> {
    let table = table_path(opts)?;
    let fns = emit_functions(code, opts, &opts.derivative_profile)?;
    let mut out = HEADER.to_owned();
    out.push_str(&unparse(constants(name, model_text, code))?);
    let entry = match parametric {
        Some(path) => {
            let path: TokenStream = path
                .parse()
                .map_err(|_| CodegenError::BadMathPath(path.to_owned()))?;
            quote!(Some(&#path::MODULE))
        }
        None => quote!(None),
    };
    out.push_str(&unparse(quote! {
        /// The parametric flavour's entry, if this model has one.
        pub const PARAMETRIC: Option<&#table::ParametricModule> = #entry;
    })?);
    assemble(out, &fns, wrappers(&table, code, false, opts.nalgebra))
}

/// The functions of `code`, the derivatives with `derivative_profile`.
fn emit_functions(
    code: &ModelCode,
    opts: &ModuleOptions,
    derivative_profile: &Profile,
) -> Result<String, CodegenError> {
    let is_controller = |f: &&crate::function::Function| {
        let name = f.name();
        CONTROLLER_NAMES.contains(&name.strip_suffix(UNCHECKED).unwrap_or(name))
    };
    let (controller, twist): (Vec<_>, Vec<_>) = code
        .functions
        .iter()
        .cloned()
        .partition(|f| is_controller(&f));
    let mut fns = emit_module(&twist, &opts.emit)?;
    if !controller.is_empty() {
        let emit = EmitOptions {
            profile: opts.controller_profile.clone(),
            ..opts.emit.clone()
        };
        let c = emit_module(&controller, &emit)?;
        fns.push('\n');
        fns.push_str(c.strip_prefix(HEADER).unwrap_or(&c));
    }
    if !code.derivatives.is_empty() {
        let max = match opts.emit.max_statements {
            0 => 0,
            m => m.min(opts.derivative_part.max(1)),
        };
        let emit = EmitOptions {
            profile: derivative_profile.clone(),
            max_statements: max,
            ..opts.emit.clone()
        };
        let d = emit_module(&code.derivatives, &emit)?;
        fns.push('\n');
        fns.push_str(d.strip_prefix(HEADER).unwrap_or(&d));
    }
    Ok(fns)
}

/// `head`, then the functions `fns` (an emitted module), then `tail`.
fn assemble(mut head: String, fns: &str, tail: TokenStream) -> Result<String, CodegenError> {
    head.push('\n');
    head.push_str(fns.strip_prefix(HEADER).unwrap_or(fns));
    head.push('\n');
    head.push_str(&unparse(tail)?);
    Ok(head)
}

/// The module of the parametric flavour of `code` ([`crate::trace_parametric`]):
/// `P`, `PARAMETERS`, `UNITS`, `VALUES`, the functions with `p: &[f64; P]`
/// first, their slice forms and its `MODULE`.
pub fn emit_parametric_module(
    code: &ModelCode,
    opts: &ModuleOptions,
) -> Result<String, CodegenError> {
    let table = table_path(opts)?;
    let fns = emit_functions(code, opts, &opts.parametric_derivative_profile)?;
    let p = Literal::usize_unsuffixed(code.parameters.len());
    let paths = code.parameters.iter().map(|(path, _, _)| path);
    let units = code.parameters.iter().map(|(_, unit, _)| unit);
    let values = code
        .parameters
        .iter()
        .map(|(_, _, v)| Literal::f64_suffixed(*v));
    let mut out = HEADER.to_owned();
    out.push_str(&unparse(quote! {
        /// The number of parameters.
        pub const P: usize = #p;
        /// Each parameter's dotted path in the model file (array entries by index).
        pub const PARAMETERS: [&str; P] = [#(#paths),*];
        /// Each parameter's unit.
        pub const UNITS: [&str; P] = [#(#units),*];
        /// The values of the model file this flavour was traced from (the
        /// folded flavour's constants).
        pub const VALUES: [f64; P] = [#(#values),*];
    })?);
    assemble(out, &fns, wrappers(&table, code, true, opts.nalgebra))
}

fn table_path(opts: &ModuleOptions) -> Result<TokenStream, CodegenError> {
    opts.table_path
        .parse()
        .map_err(|_| CodegenError::BadMathPath(opts.table_path.clone()))
}

/// One `#[doc]` per line, as `///` comments print.
fn docs(text: &str) -> TokenStream {
    let lines = text.lines().map(|l| {
        let l = if l.is_empty() {
            String::new()
        } else {
            format!(" {l}")
        };
        quote!(#[doc = #l])
    });
    quote!(#(#lines)*)
}

fn unparse(tokens: TokenStream) -> Result<String, CodegenError> {
    let file: syn::File =
        syn::parse2(tokens).map_err(|e| CodegenError::Unparsable(e.to_string()))?;
    Ok(prettyplease::unparse(&file))
}

/// `r#"…"#` with enough `#`s for `text`.
pub(crate) fn raw_string(text: &str) -> Literal {
    let mut hashes = String::from("#");
    while text.contains(&format!("\"{hashes}")) {
        hashes.push('#');
    }
    format!("r{hashes}\"{text}\"{hashes}")
        .parse()
        .expect("a raw string literal")
}

/// Operation counts of every function of `code`, one block each.
pub fn report_text(name: &str, code: &ModelCode) -> String {
    let mut s = format!("model {name}: n = {}, inputs = {}\n", code.n, code.n_inputs);
    for f in code.all() {
        s.push_str(&f.report().to_string());
    }
    s
}

fn constants(name: &str, model_text: &str, code: &ModelCode) -> TokenStream {
    let (n, c) = (
        Literal::usize_unsuffixed(code.n),
        Literal::usize_unsuffixed(code.n_inputs),
    );
    let coords = &code.coordinate_names;
    let inputs = &code.input_names;
    let file = raw_string(model_text);
    let report = raw_string(&report_text(name, code));
    quote! {
        /// The model file's `name`.
        pub const NAME: &str = #name;
        /// `n = 6 + m`, the number of coordinates.
        pub const N: usize = #n;
        /// The number of actuator inputs (12 leg torques, then the tail's).
        pub const N_INPUTS: usize = #c;
        /// Names of q; ν and ν̇ follow the same order.
        pub const COORDINATES: [&str; N] = [#(#coords),*];
        /// Names of the actuator inputs, with units.
        pub const INPUTS: [&str; N_INPUTS] = [#(#inputs),*];
        /// Operation counts per function, before and after simplification.
        pub const REPORT: &str = #report;
        /// The model file this module was generated from, as read.
        pub const MODEL_FILE: &str = #file;
    }
}

/// The fields of the table entry [`TABLE_MODULE`]'s `Module`; a
/// `ParametricModule` has [`PARAMETER_DERIVATIVE_NAMES`] too.
const TABLE_FIELDS: [&str; 8] = [
    FUNCTION_NAMES[0],
    FUNCTION_NAMES[1],
    FUNCTION_NAMES[2],
    FUNCTION_NAMES[3],
    FUNCTION_NAMES[4],
    FUNCTION_NAMES[5],
    DERIVATIVE_NAMES[0],
    DERIVATIVE_NAMES[1],
];

/// The slice wrappers of every function of `code`, and the table entry if
/// `code` has every function the entry points to; `parametric`: the
/// parametric flavour's entry.
fn wrappers(
    table: &TokenStream,
    code: &ModelCode,
    parametric: bool,
    nalgebra: bool,
) -> TokenStream {
    let arr = quote!(#table::array);
    let slices = code.all().map(|f| {
        let (name, slice) = (format_ident!("{}", f.name()), format_ident!("{}_slice", f.name()));
        let doc = docs(&format!(
            "[`{}`] on slices, into `out`.\n\n# Panics\nIf a length differs from the fixed-size function's.",
            f.name()
        ));
        let args: Vec<_> = f.inputs().iter().map(|a| format_ident!("{}", a.name)).collect();
        let value = quote!(#name(#(#arr(#args)),*));
        let flat = match f.shape() {
            Shape::Vector(_) => quote!(&#value),
            Shape::Matrix { .. } => quote!(#value.as_flattened()),
        };
        quote! {
            #doc
            pub fn #slice(#(#args: &[f64],)* out: &mut [f64]) {
                out.copy_from_slice(#flat);
            }
        }
    });
    let mut slices: Vec<TokenStream> = slices.collect();
    slices.push(checked(table, code, parametric));
    if nalgebra {
        slices.push(nalgebra_forms(table, code));
    }
    if !has_table_entry(code, parametric) {
        return quote!(#(#slices)*);
    }
    let mut fields: Vec<&str> = TABLE_FIELDS.to_vec();
    if parametric {
        fields.extend(PARAMETER_DERIVATIVE_NAMES);
    }
    let fields = fields.iter().map(|f| {
        let (field, slice) = (format_ident!("{f}"), format_ident!("{f}_slice"));
        quote!(#field: #slice,)
    });
    let entry = if parametric {
        quote! {
            /// This flavour's entry of its model's table entry.
            pub const MODULE: #table::ParametricModule = #table::ParametricModule {
                parameters: &PARAMETERS,
                units: &UNITS,
                values: &VALUES,
                #(#fields)*
            };
        }
    } else {
        let id_q = match code.function("inverse_dynamics_q") {
            Some(_) => quote!(Some(inverse_dynamics_q_slice)),
            None => quote!(None),
        };
        quote! {
            /// This model's entry of the table of generated models.
            pub const MODULE: #table::Module = #table::Module {
                name: NAME,
                n: N,
                n_inputs: N_INPUTS,
                model_file: MODEL_FILE,
                coordinates: &COORDINATES,
                inputs: &INPUTS,
                report: REPORT,
                #(#fields)*
                inverse_dynamics_q: #id_q,
                parametric: PARAMETRIC,
            };
        }
    };
    quote! {
        #(#slices)*
        #entry
    }
}

/// Under the feature `nalgebra`, the module `na`: every function on
/// nalgebra's fixed-size `SVector` and `SMatrix` (in and out), and the
/// checked ones' results as `SVector`s.
fn nalgebra_forms(table: &TokenStream, code: &ModelCode) -> TokenStream {
    let ty = |rows: usize, cols: usize| {
        let (r, c) = (
            Literal::usize_unsuffixed(rows),
            Literal::usize_unsuffixed(cols),
        );
        if cols == 1 {
            quote!(nalgebra::SVector<f64, #r>)
        } else {
            quote!(nalgebra::SMatrix<f64, #r, #c>)
        }
    };
    // each argument as `&SVector`, and the array each passes on
    let arguments = |f: &crate::function::Function| -> (Vec<TokenStream>, Vec<TokenStream>) {
        (f.inputs().iter())
            .map(|a| {
                let (arg, t) = (format_ident!("{}", a.name), ty(a.elements.len(), 1));
                (quote!(#arg: &#t), quote!(&#arg.data.0[0]))
            })
            .unzip()
    };
    let fns = code.all().map(|f| {
        let name = format_ident!("{}", f.name());
        let (params, pass) = arguments(f);
        let call = quote!(super::#name(#(#pass),*));
        let (ret, value) = match f.shape() {
            Shape::Vector(n) => (ty(n, 1), quote!(nalgebra::SVector::from(#call))),
            Shape::Matrix { rows, cols } => (
                ty(rows, cols),
                quote!({
                    let rows = #call;
                    nalgebra::SMatrix::from_fn(|r, c| rows[r][c])
                }),
            ),
        };
        let doc = format!(" [`super::{}`] on nalgebra's types.", f.name());
        quote! {
            #[doc = #doc]
            #[must_use]
            pub fn #name(#(#params),*) -> #ret {
                #value
            }
        }
    });
    let checked = CHECKED
        .into_iter()
        .filter_map(|public| Some((public, code.function(&format!("{public}{UNCHECKED}"))?)))
        .map(|(public, f)| {
            let name = format_ident!("{public}");
            let (params, pass) = arguments(f);
            let ret = ty(checked_len(public, code), 1);
            let doc = format!(" [`super::{public}`] on nalgebra's types.");
            quote! {
                #[doc = #doc]
                ///
                /// # Errors
                /// As the array form's.
                pub fn #name(#(#params),*) -> Result<#ret, #table::SolveError> {
                    super::#name(#(#pass),*).map(nalgebra::SVector::from)
                }
            }
        });
    quote! {
        /// The functions on nalgebra's fixed-size vectors and matrices.
        #[cfg(feature = "nalgebra")]
        pub mod na {
            #(#fns)*
            #(#checked)*
        }
    }
}

/// The checked forms of the `…_unchecked` functions and `task_points`.
fn checked(table: &TokenStream, code: &ModelCode, parametric: bool) -> TokenStream {
    let has = |f: &str| code.function(f).is_some();
    let (pp, pa) = if parametric {
        (quote!(p: &[f64; P],), quote!(p,))
    } else {
        (quote!(), quote!())
    };
    let mut out = TokenStream::new();
    if has("forward_dynamics_unchecked") {
        out.extend(quote! {
            /// Eq. 79 solved in q: `q̈` with `M q̈ + bias = A u` (`mass_matrix_q`,
            /// `bias_q`, `actuation_q`), by an LDLᵀ factorization of the twist-space
            /// M on the stack.
            ///
            /// # Errors
            /// If M is not positive definite, or `q̈` is not finite.
            pub fn forward_dynamics(#pp q: &[f64; N], qd: &[f64; N], u: &[f64; N_INPUTS]) -> Result<[f64; N], #table::SolveError> {
                let [qdd, pivots] = forward_dynamics_unchecked(#pa q, qd, u);
                #table::check_pivots(&pivots)?;
                #table::check_finite(&qdd)?;
                Ok(qdd)
            }
        });
    }
    if has("min_norm_actuation_unchecked") {
        out.extend(quote! {
            /// The minimum-norm inputs that give `q̈`: `u = A⁺ ID(q, q̇, q̈)`, which
            /// the inputs can give only where A (n × inputs) has full row rank.
            ///
            /// # Errors
            /// If A loses row rank (as the statics judge it), or u is not finite.
            pub fn min_norm_actuation(#pp q: &[f64; N], qd: &[f64; N], qdd: &[f64; N]) -> Result<[f64; N_INPUTS], #table::SolveError> {
                let x = min_norm_actuation_unchecked(#pa q, qd, qdd);
                let (u, r) = x.split_at(N_INPUTS);
                #table::check_rank(r)?;
                #table::check_finite(u)?;
                Ok(*#table::array(u))
            }
        });
    }
    if has("min_norm_leg_torques_unchecked") {
        let tail = Literal::usize_unsuffixed(code.n_inputs - LEG_INPUTS);
        out.extend(quote! {
            /// The minimum-norm leg torques that give the torso rows of Eq. 3 at
            /// `q̈`, the tail's inputs `u_tail` (`INPUTS[12..]`) given: the legs act
            /// on the torso rows only, so the tail rows are the tail inputs' to
            /// meet.
            ///
            /// # Errors
            /// If the legs' 6 × 12 block loses row rank, or a torque is not finite.
            pub fn min_norm_leg_torques(#pp q: &[f64; N], qd: &[f64; N], qdd: &[f64; N], u_tail: &[f64; #tail]) -> Result<[f64; 12], #table::SolveError> {
                let x = min_norm_leg_torques_unchecked(#pa q, qd, qdd, u_tail);
                let (u, r) = x.split_at(12);
                #table::check_rank(r)?;
                #table::check_finite(u)?;
                Ok(*#table::array(u))
            }
        });
    }
    if has("hybrid_dynamics_unchecked") {
        let m = code.n - 6;
        let tail = Literal::usize_unsuffixed(code.n_inputs - LEG_INPUTS);
        let (len, piv) = (
            Literal::usize_unsuffixed(LEG_INPUTS + m),
            Literal::usize_unsuffixed(LEG_INPUTS + 2 * m),
        );
        out.extend(quote! {
            /// Hybrid dynamics of the stance, a balance controller's computed
            /// torque: the torso's `q̈` (`qdd_torso`, 6) and the tail's inputs
            /// `u_tail` (`INPUTS[12..]`) given, the 12 minimum-norm leg torques
            /// then the tail's `q̈` (n − 6) that follow: the tail's rows of
            /// Eq. 3 solved for its accelerations, the torso's for the legs.
            ///
            /// # Errors
            /// If the tail's mass block is not positive definite, the legs'
            /// 6 × 12 block loses row rank, or a result is not finite.
            pub fn hybrid_dynamics(#pp q: &[f64; N], qd: &[f64; N], qdd_torso: &[f64; 6], u_tail: &[f64; #tail]) -> Result<[f64; #len], #table::SolveError> {
                let x = hybrid_dynamics_unchecked(#pa q, qd, qdd_torso, u_tail);
                #table::check_pivots(&x[#len..#piv])?;
                #table::check_rank(&x[#piv..])?;
                #table::check_finite(&x[..#len])?;
                Ok(*#table::array(&x[..#len]))
            }
        });
    }
    if has("task_space") {
        let names = TASK_POINTS;
        let k = Literal::usize_unsuffixed(TASK_POINTS.len());
        out.extend(quote! {
            /// The points of `task_points`, in order.
            pub const TASK_POINTS: [&str; #k] = [#(#names),*];
            /// `task_space` as one `TaskPoint` per entry of `TASK_POINTS`.
            #[must_use]
            pub fn task_points(#pp q: &[f64; N], qd: &[f64; N]) -> [#table::TaskPoint<N>; #k] {
                let rows = task_space(#pa q, qd);
                core::array::from_fn(|i| {
                    #table::TaskPoint::from_rows([&rows[3 * i], &rows[3 * i + 1], &rows[3 * i + 2]])
                })
            }
        });
    }
    out
}

/// The functions traced as `…_unchecked` and checked by a wrapper.
pub(crate) const CHECKED: [&str; 4] = [
    "forward_dynamics",
    "min_norm_actuation",
    "min_norm_leg_torques",
    "hybrid_dynamics",
];

/// The length of a checked function's result.
pub(crate) fn checked_len(public: &str, code: &ModelCode) -> usize {
    match public {
        "forward_dynamics" => code.n,
        "min_norm_actuation" => code.n_inputs,
        "hybrid_dynamics" => LEG_INPUTS + code.n - 6,
        _ => LEG_INPUTS,
    }
}

/// Whether `code` gets a table entry ([`wrappers`]).
pub(crate) fn has_table_entry(code: &ModelCode, parametric: bool) -> bool {
    let extra: &[&str] = if parametric {
        &PARAMETER_DERIVATIVE_NAMES
    } else {
        &[]
    };
    (TABLE_FIELDS.iter().chain(extra)).all(|f| code.function(f).is_some())
}
