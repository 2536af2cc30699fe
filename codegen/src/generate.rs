//! Whole outputs of the generator: the `OUT_DIR` files of the generated
//! crate's `build.rs`, and a standalone `no_std` crate for one model file.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use quadtail_model::{Model, ModelError, ModelFile};

use crate::error::CodegenError;
use crate::module::{
    emit_model_module, emit_parametric_module, has_table_entry, raw_string, report_text,
    ModuleOptions, TABLE_MODULE,
};
use crate::schedule::sanitize;
use crate::topology::{trace_selected, ModelCode, Selection};
use crate::MATH_MODULE;

/// What can go wrong generating files.
#[derive(Debug, thiserror::Error)]
pub enum GenerateError {
    #[error("{path}: cannot {action}: {source}")]
    Io {
        path: PathBuf,
        action: &'static str,
        source: std::io::Error,
    },
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error("{path}: {message}")]
    List { path: PathBuf, message: String },
    #[error("{path}: {message}")]
    OutDir { path: PathBuf, message: String },
    #[error("two model files are named `{name}` ({first} and {second}); model names must differ")]
    DuplicateName {
        name: String,
        first: PathBuf,
        second: PathBuf,
    },
    #[error("{path}: {source}")]
    Codegen { path: PathBuf, source: CodegenError },
    #[error("quadtail_codegen::Builder: {0}")]
    Builder(String),
}

/// A model file read for generation: its text and what it parses to.
#[derive(Clone, Debug)]
pub struct ModelSource {
    pub path: PathBuf,
    pub text: String,
    pub model: Model,
}

impl ModelSource {
    pub fn read(path: &Path) -> Result<ModelSource, GenerateError> {
        let text = read(path)?;
        let model = Model::new(ModelFile::parse(&text, path)?);
        Ok(ModelSource {
            path: path.to_owned(),
            text,
            model,
        })
    }

    /// The Rust module name: the model's `name`, made an identifier. A
    /// name that is a Rust keyword, or that would collide with a module or
    /// crate the generated code has already (`lib`, `math`, `libm`, …), is an
    /// error.
    pub fn module_name(&self) -> Result<String, GenerateError> {
        let name = self.model.name();
        let module = sanitize(&name.to_lowercase());
        let plain: String = name
            .to_lowercase()
            .chars()
            .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
            .collect();
        let why = if RESERVED_MODULES.contains(&module.as_str()) {
            Some("which the generated crate has already")
        } else if !plain.starts_with(|c: char| c.is_ascii_digit())
            && syn::parse_str::<syn::Ident>(&plain).is_err()
        {
            Some("a Rust keyword")
        } else {
            None
        };
        match why {
            None => Ok(module),
            Some(why) => Err(GenerateError::Codegen {
                path: self.path.clone(),
                source: CodegenError::ReservedName {
                    name: name.to_owned(),
                    module: plain,
                    why,
                },
            }),
        }
    }

    /// Traces the functions `sel` wants and emits the model's module, and
    /// with `sel.parametric` its parametric flavour's, which the first names
    /// as its child module `parametric` (when it has a table entry).
    pub fn emit(&self, opts: &ModuleOptions, sel: &Selection) -> Result<Emitted, GenerateError> {
        let err = |source| GenerateError::Codegen {
            path: self.path.clone(),
            source,
        };
        let parametric = if sel.parametric {
            let code = trace_selected(&self.model, true, sel).map_err(err)?;
            let src = emit_parametric_module(&code, opts).map_err(err)?;
            Some((code, src))
        } else {
            None
        };
        let folded = Selection {
            functions: if sel.folded {
                sel.functions.clone()
            } else {
                Some(Vec::new())
            },
            ..sel.clone()
        };
        let code = trace_selected(&self.model, false, &folded).map_err(err)?;
        let child = (parametric.as_ref())
            .filter(|(c, _)| has_table_entry(c, true))
            .map(|_| "parametric");
        let src =
            emit_model_module(self.model.name(), &self.text, &code, child, opts).map_err(err)?;
        Ok(Emitted {
            code,
            src,
            parametric,
        })
    }

    /// The operation counts of what [`ModelSource::emit`] emitted.
    fn report(&self, e: &Emitted) -> String {
        let mut r = report_text(self.model.name(), &e.code);
        if let Some((code, _)) = &e.parametric {
            r.push('\n');
            r.push_str(&report_text(
                &format!("{} (parametric)", self.model.name()),
                code,
            ));
        }
        r
    }
}

/// One model's emitted modules.
#[derive(Clone, Debug)]
pub struct Emitted {
    pub code: ModelCode,
    /// The folded module.
    pub src: String,
    /// The parametric flavour's code and module, if emitted.
    pub parametric: Option<(ModelCode, String)>,
}

/// Module names of the generated crates' own (and of the crates they use).
const RESERVED_MODULES: &[&str] = &["lib", "math", "tests", "libm", "core", "std", "alloc"];

/// The file a standalone crate's folder carries to show that
/// [`write_standalone_crate`] made it, and may write it again.
pub const MARKER: &str = ".quadtail-codegen";

fn read(path: &Path) -> Result<String, GenerateError> {
    Ok(quadtail_model::file::read_text(path)?)
}

fn write(path: &Path, text: &str) -> Result<(), GenerateError> {
    let io = |action| {
        move |source| GenerateError::Io {
            path: path.to_owned(),
            action,
            source,
        }
    };
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(io("create its folder"))?;
    }
    // unchanged files keep their mtime, so nothing downstream rebuilds
    if std::fs::read_to_string(path).is_ok_and(|old| old == text) {
        return Ok(());
    }
    quadtail_model::file::write_atomic(path, text.as_bytes()).map_err(io("write"))
}

/// The model files named by a list file (`models = ["a.toml", …]`, paths
/// relative to the list's folder), in order.
pub fn read_model_list(list: &Path) -> Result<Vec<PathBuf>, GenerateError> {
    let err = |message: String| GenerateError::List {
        path: list.to_owned(),
        message,
    };
    let value: toml::Table = read(list)?
        .parse()
        .map_err(|e: toml::de::Error| err(e.to_string().trim_end().replace('\n', " ")))?;
    let models = value
        .get("models")
        .and_then(toml::Value::as_array)
        .ok_or_else(|| err("needs `models = [\"file.toml\", …]`".into()))?;
    let base = list.parent().unwrap_or(Path::new(""));
    models
        .iter()
        .map(|m| {
            m.as_str()
                .map(|p| base.join(p))
                .ok_or_else(|| err(format!("`models` holds {m}, not a path string")))
        })
        .collect()
}

/// [`crate::Builder`]'s output for the model files named by the list file
/// `list`, the functions `sel` wants. Returns every file read.
pub fn generate_out_dir(
    list: &Path,
    out_dir: &Path,
    opts: &ModuleOptions,
    sel: &Selection,
) -> Result<Vec<PathBuf>, GenerateError> {
    let paths = read_model_list(list)?;
    write_out_dir(&paths, out_dir, opts, sel, false)?;
    let mut read = vec![list.to_owned()];
    read.extend(paths);
    Ok(read)
}

/// The include file [`write_out_dir`] writes beside the modules.
pub const INCLUDE_FILE: &str = "quadtail.rs";

/// For every model file, `<name>.rs` (and `<name>_parametric.rs`) in
/// `out_dir`, then `models.rs` (the modules and `MODULES`), `math.rs`,
/// `table.rs`, `report.txt` and [`INCLUDE_FILE`], which includes the rest
/// by paths relative to itself; `c`: also `<name>_ffi.rs` (the module
/// `<name>::ffi`) and the header `<name>.h`.
pub(crate) fn write_out_dir(
    paths: &[PathBuf],
    out_dir: &Path,
    opts: &ModuleOptions,
    sel: &Selection,
    c: bool,
) -> Result<(), GenerateError> {
    let sources = paths
        .iter()
        .map(|p| ModelSource::read(p))
        .collect::<Result<Vec<_>, _>>()?;
    check_unique(&sources)?;
    let mut models_rs = String::from(crate::HEADER);
    let mut report = String::new();
    let mut entries = Vec::new();
    for s in &sources {
        let e = s.emit(opts, sel)?;
        let name = s.module_name()?;
        write(&out_dir.join(format!("{name}.rs")), &e.src)?;
        let child = match &e.parametric {
            Some((_, src)) => {
                write(&out_dir.join(format!("{name}_parametric.rs")), src)?;
                format!(
                    "    /// Its parametric flavour: the parameters a runtime input `p`.\n    \
                     pub mod parametric {{\n        include!(\"{name}_parametric.rs\");\n    }}\n"
                )
            }
            None => String::new(),
        };
        let child = if c {
            let ffi = out_dir.join(format!("{name}_ffi.rs"));
            let src = crate::ffi::ffi_source(&name, &e.code).map_err(|source| {
                GenerateError::Codegen {
                    path: s.path.clone(),
                    source,
                }
            })?;
            write(&ffi, &src)?;
            write(
                &out_dir.join(format!("{name}.h")),
                &header(&ffi, &name, &s.path)?,
            )?;
            format!(
                "{child}    /// Its C interface (the header `{name}.h`).\n    \
                 pub mod ffi {{\n        include!(\"{name}_ffi.rs\");\n    }}\n"
            )
        } else {
            child
        };
        models_rs.push_str(&format!(
            "/// The model `{}` (from `{}`).\npub mod {name} {{\n    include!(\"{name}.rs\");\n{child}}}\n\n",
            s.model.name(),
            file_name(&s.path),
        ));
        report.push_str(&s.report(&e));
        report.push('\n');
        if has_table_entry(&e.code, false) {
            entries.push(format!("{name}::MODULE"));
        }
    }
    models_rs.push_str(&format!(
        "/// Every generated model with a table entry, in the order given.\n\
         pub static MODULES: &[Module] = &[{}];\n\n\
         /// Operation counts of every generated function, before and after simplification.\n\
         pub const REPORT: &str = {};\n",
        entries.join(", "),
        raw_string(&report),
    ));
    let include = format!(
        "{}/// The math the generated functions call.\npub mod math {{\n    include!(\"math.rs\");\n}}\n\n\
         include!(\"table.rs\");\ninclude!(\"models.rs\");\n",
        crate::HEADER
    );
    write(&out_dir.join("models.rs"), &models_rs)?;
    write(&out_dir.join("math.rs"), MATH_MODULE)?;
    write(&out_dir.join("table.rs"), TABLE_MODULE)?;
    write(&out_dir.join("report.txt"), &report)?;
    write(&out_dir.join(INCLUDE_FILE), &include)?;
    Ok(())
}

fn check_unique(sources: &[ModelSource]) -> Result<(), GenerateError> {
    let mut seen = BTreeSet::new();
    for (i, s) in sources.iter().enumerate() {
        let name = s.module_name()?;
        if !seen.insert(name.clone()) {
            let first = sources[..i]
                .iter()
                .find(|o| o.module_name().is_ok_and(|n| n == name))
                .expect("seen before");
            return Err(GenerateError::DuplicateName {
                name,
                first: first.path.clone(),
                second: s.path.clone(),
            });
        }
    }
    Ok(())
}

fn file_name(path: &Path) -> String {
    path.file_name().map_or_else(
        || path.display().to_string(),
        |f| f.to_string_lossy().into_owned(),
    )
}

/// The version of `libm` a standalone crate asks for.
pub const LIBM_VERSION: &str = "0.2";

/// Writes a standalone `no_std` crate for the model file `model_file` into
/// `out_dir`: `Cargo.toml` (depending on `libm` only), `src/lib.rs` (the
/// table type), `src/math.rs`, `src/<name>.rs` (re-exported at the root),
/// `REPORT.txt` and the [`MARKER`]. Deterministic: the same file gives the
/// same bytes. Returns the crate's package name.
///
/// `out_dir` must be missing, empty or a folder this function wrote before
/// (it has the marker), unless `force`. Even with `force` it never writes
/// over the model file, and every file is written whole to a temporary file
/// and renamed, so nothing is written through a link planted in `out_dir`.
///
/// `c`: also the C interface, `src/ffi.rs` (every folded function as
/// `<name>_<function>` over pointers, returning a status; [`crate::STATUS`]) and
/// its header `include/<name>.h` (cbindgen, so this needs the `c`
/// feature); the crate then builds a static library too, with `std`.
pub fn write_standalone_crate(
    model_file: &Path,
    out_dir: &Path,
    force: bool,
    c: bool,
) -> Result<String, GenerateError> {
    if c && !cfg!(feature = "c") {
        return Err(GenerateError::Builder(
            "this build of quadtail-codegen has no C interface (its feature `c`)".into(),
        ));
    }
    let s = ModelSource::read(model_file)?;
    let name = s.module_name()?;
    let mut files = vec![
        PathBuf::from("Cargo.toml"),
        PathBuf::from("src/lib.rs"),
        PathBuf::from("src/math.rs"),
        PathBuf::from(format!("src/{name}.rs")),
        PathBuf::from(format!("src/{name}/parametric.rs")),
        PathBuf::from("REPORT.txt"),
        PathBuf::from(MARKER),
    ];
    if c {
        files.push(PathBuf::from("src/ffi.rs"));
        files.push(PathBuf::from(format!("include/{name}.h")));
    }
    check_out_dir(model_file, out_dir, &files, force)?;
    let e = s.emit(&ModuleOptions::default(), &Selection::default())?;
    let parametric = &e
        .parametric
        .as_ref()
        .expect("the default options emit it")
        .1;
    let src = format!(
        "{}\n/// Its parametric flavour: the parameters a runtime input `p`.\npub mod parametric;\n",
        e.src
    );
    let package = format!("{}-dynamics", name.replace('_', "-"));
    let cargo = format!(
        "# @generated by quadtail-codegen from `{file}`. Do not edit.\n\
         [package]\n\
         name = \"{package}\"\n\
         version = \"0.1.0\"\n\
         edition = \"2021\"\n\
         rust-version = \"1.89\"\n\
         description = \"Whole-body dynamics of the quadruped-tail model `{model}`, as flat no_std code\"\n\
         publish = false\n\n\
         {lib}\
         [features]\n\
         default = [{default}]\n\
         # sqrt, acos and asin through f64's std methods instead of libm\n\
         std = []\n\
         # the AVX2 body where the CPU has it, checked at run time on\n\
         # x86-64; a build for such a CPU (-C target-cpu=native) needs no check\n\
         dispatch = [\"std\"]\n\n\
         [dependencies]\n\
         libm = \"{LIBM_VERSION}\"\n\n\
         # a crate of its own, even when written inside another workspace\n\
         [workspace]\n",
        file = file_name(model_file),
        model = s.model.name(),
        lib = if c {
            "# the C interface (src/ffi.rs, include/): a static library too\n\
             [lib]\ncrate-type = [\"rlib\", \"staticlib\"]\n\n"
        } else {
            ""
        },
        // a static library for C links std (its panic handler)
        default = if c { "\"std\"" } else { "" },
    );
    let lib = format!(
        "{header}//! Whole-body dynamics of the quadruped-tail model `{model}` (from `{file}`),\n\
         //! traced by quadtail-codegen into straight-line code: no heap, no loops,\n\
         //! no panics on valid input, `no_std` (math through `libm`; sqrt from `std`\n\
         //! with the `std` feature). Functions take twist coordinates `ν = [v; ω; q̇_t]`.\n\n\
         #![no_std]\n\n\
         // the `std` feature takes sqrt (and acos, asin) from f64's own methods\n\
         #[cfg(feature = \"std\")]\n\
         extern crate std;\n\n\
         pub mod math;\n\
         pub mod {name};\n{ffi}\n\
         pub use {name}::*;\n\n{table}",
        header = crate::HEADER,
        model = s.model.name(),
        file = file_name(model_file),
        table = TABLE_MODULE
            .strip_prefix(crate::HEADER)
            .unwrap_or(TABLE_MODULE),
        ffi = if c {
            "/// The C interface (its header is `include/` of the crate).\npub mod ffi;\n"
        } else {
            ""
        },
    );
    let report = s.report(&e);
    let marker = format!(
        "This folder was written by `quadtail codegen` from `{}`; it writes here again without --force.\n",
        file_name(model_file)
    );
    for (file, text) in files.iter().zip([
        &cargo,
        &lib,
        MATH_MODULE,
        &src,
        parametric,
        &report,
        &marker,
    ]) {
        write(&out_dir.join(file), text)?;
    }
    if c {
        let ffi = out_dir.join("src/ffi.rs");
        let src =
            crate::ffi::ffi_source(&name, &e.code).map_err(|source| GenerateError::Codegen {
                path: model_file.to_owned(),
                source,
            })?;
        write(&ffi, &src)?;
        write(
            &out_dir.join(format!("include/{name}.h")),
            &header(&ffi, &name, model_file)?,
        )?;
    }
    Ok(package)
}

#[cfg(feature = "c")]
fn header(ffi: &Path, name: &str, model_file: &Path) -> Result<String, GenerateError> {
    let about = format!(
        "The whole-body dynamics of the quadruped-tail model `{name}` (from `{}`).",
        file_name(model_file)
    );
    crate::ffi::c_header(ffi, &format!("{}_DYNAMICS_H", name.to_uppercase()), &about).map_err(
        |message| GenerateError::OutDir {
            path: ffi.to_owned(),
            message: format!("cbindgen: {message}"),
        },
    )
}

#[cfg(not(feature = "c"))]
fn header(_: &Path, _: &str, _: &Path) -> Result<String, GenerateError> {
    unreachable!("refused above without the `c` feature")
}

/// Refuses an output folder that is a file, holds a user's files (no
/// [`MARKER`]) without `force`, has a link where a folder goes, or would
/// have the model file written over.
fn check_out_dir(
    model_file: &Path,
    out_dir: &Path,
    files: &[PathBuf],
    force: bool,
) -> Result<(), GenerateError> {
    let refuse = |message: String| GenerateError::OutDir {
        path: out_dir.to_owned(),
        message,
    };
    match std::fs::symlink_metadata(out_dir) {
        Err(e) => {
            // a missing folder is made, but not under a file
            return match quadtail_model::file::file_above(out_dir) {
                Some(a) => Err(refuse(format!(
                    "cannot be a folder: {} is a file",
                    a.display()
                ))),
                _ if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
                _ => Err(refuse(format!("cannot be a folder: {e}"))),
            };
        }
        Ok(m) if !m.is_dir() && !std::fs::metadata(out_dir).is_ok_and(|m| m.is_dir()) => {
            return Err(refuse(
                "is a file, not a folder: give a folder for the crate".into(),
            ))
        }
        Ok(_) => {}
    }
    for f in files {
        if quadtail_model::file::same_file(&out_dir.join(f), model_file) {
            return Err(refuse(format!(
                "the crate's file `{}` is the model file itself; give another --out",
                f.display()
            )));
        }
    }
    let src = out_dir.join("src");
    if std::fs::symlink_metadata(&src).is_ok_and(|m| !m.is_dir()) {
        return Err(refuse(
            "`src` is a link or a file, not a folder; remove it or give another --out".into(),
        ));
    }
    let empty = std::fs::read_dir(out_dir)
        .map_err(|source| GenerateError::Io {
            path: out_dir.to_owned(),
            action: "read the folder",
            source,
        })?
        .next()
        .is_none();
    if !empty && !force && !out_dir.join(MARKER).exists() {
        return Err(refuse(format!(
            "the folder has files that `quadtail codegen` did not write (no `{MARKER}`); \
             give an empty or new folder, or --force to write into it"
        )));
    }
    Ok(())
}
