//! Traces every model file of `models.toml` into `OUT_DIR` through
//! [`quadtail_codegen::Builder`], the build API a user's own `build.rs`
//! calls too. A change in the generator or the model crate rebuilds this
//! script, which reruns it; otherwise it reruns only when the list or a
//! listed model file changes.

use quadtail_codegen::{Builder, ModuleOptions};

/// Overrides the statements per emitted function part (0: never split).
const MAX_STATEMENTS_VAR: &str = "QUADTAIL_CODEGEN_MAX_STATEMENTS";

fn main() {
    println!("cargo:rerun-if-env-changed={MAX_STATEMENTS_VAR}");
    let mut opts = ModuleOptions {
        nalgebra: true, // this crate's feature `nalgebra`
        ..ModuleOptions::default()
    };
    // cargo's DEBUG: whether this crate is built with debug info
    if std::env::var("DEBUG").as_deref() == Ok("false") {
        opts.derivative_part = quadtail_codegen::DERIVATIVE_PART_NO_DEBUG_INFO;
    }
    if let Ok(v) = std::env::var(MAX_STATEMENTS_VAR) {
        opts.emit.max_statements = v
            .parse()
            .unwrap_or_else(|_| panic!("{MAX_STATEMENTS_VAR} = `{v}` is not a count"));
    }
    let built = Builder::new()
        .model_list("models.toml")
        .module_options(opts)
        .compile();
    if let Err(e) = built {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}
