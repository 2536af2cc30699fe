//! The C interface of one model's folded functions: a Rust module of
//! `extern "C"` functions over pointers (every function as
//! `<model>_<function>`, returning a status), and, with the `c` feature,
//! its header written by cbindgen.

use proc_macro2::{Literal, TokenStream};
use quote::{format_ident, quote};

use crate::error::CodegenError;
use crate::function::Shape;
use crate::topology::{ModelCode, UNCHECKED};

/// The status codes every C function returns, `(name, value, meaning)`.
pub const STATUS: [(&str, i32, &str); 5] = [
    ("QUADTAIL_OK", 0, "Success: `out` holds the result."),
    ("QUADTAIL_NULL_POINTER", -1, "A pointer argument is null; nothing was written."),
    (
        "QUADTAIL_NOT_POSITIVE_DEFINITE",
        1,
        "The mass matrix is not positive definite; nothing was written.",
    ),
    (
        "QUADTAIL_RANK_DEFICIENT",
        2,
        "The actuation loses row rank (as the statics judge it); nothing was written.",
    ),
    (
        "QUADTAIL_NOT_FINITE",
        3,
        "The result is not finite (an input was not, or the state is beyond the model); nothing was written.",
    ),
];

/// The source of the FFI module of model module `module` (its path from the
/// crate root), whose functions are `code`'s.
pub fn ffi_source(module: &str, code: &ModelCode) -> Result<String, CodegenError> {
    let m: TokenStream = format!("crate::{module}")
        .parse()
        .map_err(|_| CodegenError::BadMathPath(module.to_owned()))?;
    let upper = module.to_uppercase();
    let (n_name, c_name) = (
        format_ident!("{upper}_N"),
        format_ident!("{upper}_N_INPUTS"),
    );
    let (n, c) = (
        Literal::usize_unsuffixed(code.n),
        Literal::usize_unsuffixed(code.n_inputs),
    );
    let status = STATUS.iter().map(|(name, value, doc)| {
        let name = format_ident!("{name}");
        let doc = format!(" {doc}");
        quote!(#[doc = #doc] pub const #name: i32 = #value;)
    });
    let fns = code.all().map(|f| {
        let fname = f.name();
        let (public, checked) = match fname.strip_suffix(UNCHECKED) {
            Some(p) => (p, true),
            None => (fname, false),
        };
        let symbol = format_ident!("{module}_{public}");
        let call = format_ident!("{public}");
        let args: Vec<_> = f
            .inputs()
            .iter()
            .map(|a| format_ident!("{}", a.name))
            .collect();
        let lens: Vec<Literal> = (f.inputs().iter())
            .map(|a| Literal::usize_unsuffixed(a.elements.len()))
            .collect();
        let out_len = if checked {
            // the checked form's result: q̈ (n) or the inputs / leg torques
            Literal::usize_unsuffixed(crate::module::checked_len(public, code))
        } else {
            Literal::usize_unsuffixed(f.shape().len())
        };
        let sizes = (f.inputs().iter())
            .map(|a| format!("`{}`: {}", a.name, a.elements.len()))
            .collect::<Vec<_>>()
            .join(", ");
        let major = if matches!(f.shape(), Shape::Matrix { .. }) && !checked {
            " (row-major)"
        } else {
            ""
        };
        let doc = format!(
            "{}\n\nC form of `{public}`. Lengths (doubles): {sizes}, `out`: {out_len}{major}.\n\
             Returns `QUADTAIL_OK`, or a status for which nothing was written.\n\n\
             # Safety\nEach pointer is null or points to that many doubles.",
            if checked {
                checked_doc(public).to_owned()
            } else {
                f.doc().to_owned()
            }
        );
        let doc: String = doc.lines().map(|l| format!(" {l}\n")).collect();
        let body = if checked {
            quote! {
                match #m::#call(#(&*#args.cast::<[f64; #lens]>()),*) {
                    Ok(x) => {
                        *out.cast::<[f64; #out_len]>() = x;
                        QUADTAIL_OK
                    }
                    Err(e) => status(e),
                }
            }
        } else {
            let value = quote!(#m::#call(#(&*#args.cast::<[f64; #lens]>()),*));
            let flat = match f.shape() {
                Shape::Vector(_) => quote!(&#value),
                Shape::Matrix { .. } => quote!(#value.as_flattened()),
            };
            quote! {
                (*out.cast::<[f64; #out_len]>()).copy_from_slice(#flat);
                QUADTAIL_OK
            }
        };
        quote! {
            #[doc = #doc]
            #[no_mangle]
            pub unsafe extern "C" fn #symbol(#(#args: *const f64,)* out: *mut f64) -> i32 {
                if #(#args.is_null() ||)* out.is_null() {
                    return QUADTAIL_NULL_POINTER;
                }
                #body
            }
        }
    });
    let fns: Vec<TokenStream> = fns.collect();
    // no inner attributes: the file may be `include!`d (crate::Builder)
    let tokens = quote! {
        /// The number of coordinates n (q, q̇, q̈, τ).
        pub const #n_name: usize = #n;
        /// The number of inputs (12 leg torques, then the tail's).
        pub const #c_name: usize = #c;
        #(#status)*

        fn status(e: crate::SolveError) -> i32 {
            match e {
                crate::SolveError::NotPositiveDefinite { .. } => QUADTAIL_NOT_POSITIVE_DEFINITE,
                crate::SolveError::RankDeficient { .. } => QUADTAIL_RANK_DEFICIENT,
                crate::SolveError::NotFinite { .. } => QUADTAIL_NOT_FINITE,
            }
        }

        #(#fns)*
    };
    let file: syn::File =
        syn::parse2(tokens).map_err(|e| CodegenError::Unparsable(e.to_string()))?;
    Ok(format!("{}{}", crate::HEADER, prettyplease::unparse(&file)))
}

/// What a checked function gives (its `…_unchecked` form's doc is the
/// Rust wrapper's business).
fn checked_doc(public: &str) -> &'static str {
    match public {
        "forward_dynamics" => {
            "Eq. 79 solved in q: `q̈` with `M q̈ + bias = A u` (`mass_matrix_q`, `bias_q`,\n\
             `actuation_q`) by LDLᵀ of M; `QUADTAIL_NOT_POSITIVE_DEFINITE` if M is not."
        }
        "min_norm_actuation" => {
            "The minimum-norm inputs for `q̈`: `u = A⁺ ID(q, q̇, q̈)`; `QUADTAIL_RANK_DEFICIENT`\n\
             where A (n × inputs) loses row rank, so that no input gives every `q̈`."
        }
        "hybrid_dynamics" => {
            "Hybrid dynamics of the stance: the torso's `q̈` (6) and the tail's inputs given,\n\
             the 12 minimum-norm leg torques then the tail's `q̈` (n − 6);\n\
             `QUADTAIL_NOT_POSITIVE_DEFINITE` or `QUADTAIL_RANK_DEFICIENT` where they fail."
        }
        _ => {
            "The minimum-norm leg torques (12) for the torso rows of Eq. 3 at `q̈`, the\n\
             tail's inputs `u_tail` given; `QUADTAIL_RANK_DEFICIENT` where the legs' block\n\
             loses rank."
        }
    }
}

/// The C header of the FFI module at `ffi_rs`, by cbindgen.
#[cfg(feature = "c")]
pub fn c_header(ffi_rs: &std::path::Path, guard: &str, about: &str) -> Result<String, String> {
    let bindings = cbindgen::Builder::new()
        .with_src(ffi_rs)
        .with_language(cbindgen::Language::C)
        .with_include_guard(guard)
        .with_header(format!(
            "/* @generated by quadtail-codegen (cbindgen). Do not edit. */\n/* {about} */"
        ))
        .with_no_includes()
        .with_sys_include("stdint.h")
        .with_sys_include("stddef.h")
        .with_documentation(true)
        .generate()
        .map_err(|e| e.to_string())?;
    let mut out = Vec::new();
    bindings.write(&mut out);
    String::from_utf8(out).map_err(|e| e.to_string())
}
