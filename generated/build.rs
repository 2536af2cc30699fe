//! Traces every model file of `models.toml` into `OUT_DIR` (see
//! `quadtail_codegen::generate_out_dir`). A change in the generator or the
//! model crate rebuilds this script, which reruns it; otherwise it reruns
//! only when the list or a listed model file changes.

use std::path::{Path, PathBuf};

fn main() {
    let out = PathBuf::from(std::env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    let list = Path::new("models.toml");
    println!("cargo:rerun-if-changed={}", list.display());
    match quadtail_codegen::generate_out_dir(list, &out) {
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
