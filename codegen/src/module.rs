//! One model's module: its constants, the six traced functions over
//! fixed-size arrays, slice wrappers and its entry of the uniform table
//! ([`TABLE_MODULE`]).

use proc_macro2::{Literal, TokenStream};
use quote::{format_ident, quote};

use crate::emit::{emit_module, EmitOptions, HEADER};
use crate::error::CodegenError;
use crate::topology::ModelCode;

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
}

impl Default for ModuleOptions {
    fn default() -> ModuleOptions {
        ModuleOptions {
            table_path: "crate".to_owned(),
            emit: EmitOptions::default(),
        }
    }
}

/// The module source for `code`, traced from the model file `model_text`
/// (kept verbatim as `MODEL_FILE`). Deterministic.
pub fn emit_model_module(
    name: &str,
    model_text: &str,
    code: &ModelCode,
    opts: &ModuleOptions,
) -> Result<String, CodegenError> {
    let table: TokenStream = opts
        .table_path
        .parse()
        .map_err(|_| CodegenError::BadMathPath(opts.table_path.clone()))?;
    let fns = emit_module(&code.functions, &opts.emit)?;
    let mut out = HEADER.to_owned();
    out.push_str(&unparse(constants(name, model_text, code))?);
    out.push('\n');
    out.push_str(fns.strip_prefix(HEADER).unwrap_or(&fns));
    out.push('\n');
    out.push_str(&unparse(wrappers(&table))?);
    Ok(out)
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
    for f in &code.functions {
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

fn wrappers(table: &TokenStream) -> TokenStream {
    let doc = |f: &str| {
        docs(&format!(
            "[`{f}`] on slices, into `out`.\n\n# Panics\nIf a length differs from the fixed-size function's."
        ))
    };
    let (id, m, b, a, l, fs) = (
        doc("inverse_dynamics"),
        doc("mass_matrix"),
        doc("bias"),
        doc("actuation"),
        doc("leg_angles"),
        doc("forward_system"),
    );
    let arr = quote!(#table::array);
    let names = [
        "inverse_dynamics_slice",
        "mass_matrix_slice",
        "bias_slice",
        "actuation_slice",
        "leg_angles_slice",
        "forward_system_slice",
    ]
    .map(|s| format_ident!("{s}"));
    let [ids, ms, bs, acts, ls, fss] = &names;
    quote! {
        #id
        pub fn #ids(q: &[f64], nu: &[f64], nud: &[f64], out: &mut [f64]) {
            out.copy_from_slice(&inverse_dynamics(#arr(q), #arr(nu), #arr(nud)));
        }
        #m
        pub fn #ms(q: &[f64], out: &mut [f64]) {
            out.copy_from_slice(mass_matrix(#arr(q)).as_flattened());
        }
        #b
        pub fn #bs(q: &[f64], nu: &[f64], out: &mut [f64]) {
            out.copy_from_slice(&bias(#arr(q), #arr(nu)));
        }
        #a
        pub fn #acts(q: &[f64], out: &mut [f64]) {
            out.copy_from_slice(actuation(#arr(q)).as_flattened());
        }
        #l
        pub fn #ls(q: &[f64], out: &mut [f64]) {
            out.copy_from_slice(&leg_angles(#arr(q)));
        }
        #fs
        pub fn #fss(q: &[f64], nu: &[f64], u: &[f64], out: &mut [f64]) {
            out.copy_from_slice(forward_system(#arr(q), #arr(nu), #arr(u)).as_flattened());
        }
        /// This model's entry of the table of generated models.
        pub const MODULE: #table::Module = #table::Module {
            name: NAME,
            n: N,
            n_inputs: N_INPUTS,
            model_file: MODEL_FILE,
            coordinates: &COORDINATES,
            inputs: &INPUTS,
            report: REPORT,
            inverse_dynamics: #ids,
            mass_matrix: #ms,
            bias: #bs,
            actuation: #acts,
            leg_angles: #ls,
            forward_system: #fss,
        };
    }
}
