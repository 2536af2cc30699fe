//! Traces every model file of `models.toml` into `OUT_DIR` (see
//! `quadtail_codegen::generate_out_dir`). A change in the generator or the
//! model crate rebuilds this script, which reruns it; otherwise it reruns
//! only when the list or a listed model file changes.

use std::path::{Path, PathBuf};

use quadtail_codegen::ModuleOptions;

/// Overrides the statements per emitted function part (0: never split).
const MAX_STATEMENTS_VAR: &str = "QUADTAIL_CODEGEN_MAX_STATEMENTS";

fn main() {
    let out = PathBuf::from(std::env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    let list = Path::new("models.toml");
    println!("cargo:rerun-if-changed={}", list.display());
    println!("cargo:rerun-if-env-changed={MAX_STATEMENTS_VAR}");
    let mut opts = ModuleOptions::default();
    // cargo's DEBUG: whether this crate is built with debug info
    if std::env::var("DEBUG").as_deref() == Ok("false") {
        opts.derivative_part = quadtail_codegen::DERIVATIVE_PART_NO_DEBUG_INFO;
    }
    if let Ok(v) = std::env::var(MAX_STATEMENTS_VAR) {
        opts.emit.max_statements = v
            .parse()
            .unwrap_or_else(|_| panic!("{MAX_STATEMENTS_VAR} = `{v}` is not a count"));
    }
    match quadtail_codegen::generate_out_dir(list, &out, &opts) {
        Ok(read) => {
            for path in read.iter().skip(1) {
                println!("cargo:rerun-if-changed={}", path.display());
            }
        }
        Err(e) => {
            // the list and whatever it named stay watched, so a fix reruns
            if let Ok(paths) = quadtail_codegen::read_model_list(list) {
                for path in paths {
                    println!("cargo:rerun-if-changed={}", path.display());
                }
            }
            eprintln!("error: {e}");
            std::process::exit(1);
        }
    }
}
