//! Whole outputs of the generator: the `OUT_DIR` files of the generated
//! crate's `build.rs`, and a standalone `no_std` crate for one model file.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use quadtail_model::{Model, ModelError, ModelFile};

use crate::error::CodegenError;
use crate::module::{emit_model_module, raw_string, report_text, ModuleOptions, TABLE_MODULE};
use crate::schedule::sanitize;
use crate::topology::{trace_model, ModelCode};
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
    #[error("two model files are named `{name}` ({first} and {second}); model names must differ")]
    DuplicateName {
        name: String,
        first: PathBuf,
        second: PathBuf,
    },
    #[error("{path}: {source}")]
    Codegen { path: PathBuf, source: CodegenError },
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

    /// The Rust module name: the model's `name`, made an identifier.
    pub fn module_name(&self) -> String {
        sanitize(&self.model.name().to_lowercase())
    }

    /// Traces the model and emits its module.
    pub fn emit(&self, opts: &ModuleOptions) -> Result<(ModelCode, String), GenerateError> {
        let err = |source| GenerateError::Codegen {
            path: self.path.clone(),
            source,
        };
        let code = trace_model(&self.model).map_err(err)?;
        let src = emit_model_module(self.model.name(), &self.text, &code, opts).map_err(err)?;
        Ok((code, src))
    }
}

fn read(path: &Path) -> Result<String, GenerateError> {
    std::fs::read_to_string(path).map_err(|source| GenerateError::Io {
        path: path.to_owned(),
        action: "read",
        source,
    })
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
        std::fs::create_dir_all(dir).map_err(io("create the folder of"))?;
    }
    // unchanged files keep their mtime, so nothing downstream rebuilds
    if std::fs::read_to_string(path).is_ok_and(|old| old == text) {
        return Ok(());
    }
    std::fs::write(path, text).map_err(io("write"))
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

/// What the generated crate's `build.rs` does: for every model of the list
/// file, `OUT_DIR/<name>.rs`, then `models.rs` (the modules and `MODULES`),
/// `math.rs`, `table.rs` and `report.txt`. Returns every file read, for
/// `cargo:rerun-if-changed`.
pub fn generate_out_dir(
    list: &Path,
    out_dir: &Path,
    opts: &ModuleOptions,
) -> Result<Vec<PathBuf>, GenerateError> {
    let paths = read_model_list(list)?;
    let mut read = vec![list.to_owned()];
    read.extend(paths.iter().cloned());
    let sources = paths
        .iter()
        .map(|p| ModelSource::read(p))
        .collect::<Result<Vec<_>, _>>()?;
    check_unique(&sources)?;
    let mut models_rs = String::from(crate::HEADER);
    let mut report = String::new();
    let mut names = Vec::new();
    for s in &sources {
        let (code, src) = s.emit(opts)?;
        let name = s.module_name();
        write(&out_dir.join(format!("{name}.rs")), &src)?;
        models_rs.push_str(&format!(
            "/// The model `{}` (from `{}`).\npub mod {name} {{\n    \
             include!(concat!(env!(\"OUT_DIR\"), \"/{name}.rs\"));\n}}\n\n",
            s.model.name(),
            file_name(&s.path),
        ));
        report.push_str(&report_text(s.model.name(), &code));
        report.push('\n');
        names.push(name);
    }
    let entries: Vec<String> = names.iter().map(|n| format!("{n}::MODULE")).collect();
    models_rs.push_str(&format!(
        "/// Every generated model, in the order of the list file.\n\
         pub static MODULES: &[Module] = &[{}];\n\n\
         /// Operation counts of every generated function, before and after simplification.\n\
         pub const REPORT: &str = {};\n",
        entries.join(", "),
        raw_string(&report),
    ));
    write(&out_dir.join("models.rs"), &models_rs)?;
    write(&out_dir.join("math.rs"), MATH_MODULE)?;
    write(&out_dir.join("table.rs"), TABLE_MODULE)?;
    write(&out_dir.join("report.txt"), &report)?;
    Ok(read)
}

fn check_unique(sources: &[ModelSource]) -> Result<(), GenerateError> {
    let mut seen = BTreeSet::new();
    for (i, s) in sources.iter().enumerate() {
        let name = s.module_name();
        if !seen.insert(name.clone()) {
            let first = sources[..i]
                .iter()
                .find(|o| o.module_name() == name)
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
/// table type), `src/math.rs`, `src/<name>.rs` (re-exported at the root)
/// and `REPORT.txt`. Deterministic: the same file gives the same bytes.
/// Returns the crate's package name.
pub fn write_standalone_crate(model_file: &Path, out_dir: &Path) -> Result<String, GenerateError> {
    let s = ModelSource::read(model_file)?;
    let (code, src) = s.emit(&ModuleOptions::default())?;
    let name = s.module_name();
    let package = format!("{}-dynamics", name.replace('_', "-"));
    let cargo = format!(
        "# @generated by quadtail-codegen from `{file}`. Do not edit.\n\
         [package]\n\
         name = \"{package}\"\n\
         version = \"0.1.0\"\n\
         edition = \"2021\"\n\
         # the AVX-512 target features of the ID's and the bias's AVX-512 body\n\
         rust-version = \"1.89\"\n\
         description = \"Whole-body dynamics of the quadruped-tail model `{model}`, as flat no_std code\"\n\
         publish = false\n\n\
         [features]\n\
         default = []\n\
         # sqrt, acos and asin through f64's std methods instead of libm\n\
         std = []\n\n\
         [dependencies]\n\
         libm = \"{LIBM_VERSION}\"\n\n\
         # a crate of its own, even when written inside another workspace\n\
         [workspace]\n",
        file = file_name(model_file),
        model = s.model.name(),
    );
    let lib =
        format!(
        "{header}//! Whole-body dynamics of the quadruped-tail model `{model}` (from `{file}`),\n\
         //! traced by quadtail-codegen into straight-line code: no heap, no loops,\n\
         //! no panics on valid input, `no_std` (math through `libm`; sqrt from `std`\n\
         //! with the `std` feature). Functions take twist coordinates `ν = [v; ω; q̇_t]`.\n\n\
         #![no_std]\n\n\
         // the `std` feature takes sqrt (and acos, asin) from f64's own methods\n\
         #[cfg(feature = \"std\")]\n\
         extern crate std;\n\n\
         pub mod math;\n\
         pub mod {name};\n\n\
         pub use {name}::*;\n\n{table}",
        header = crate::HEADER,
        model = s.model.name(),
        file = file_name(model_file),
        table = TABLE_MODULE.strip_prefix(crate::HEADER).unwrap_or(TABLE_MODULE),
    );
    write(&out_dir.join("Cargo.toml"), &cargo)?;
    write(&out_dir.join("src/lib.rs"), &lib)?;
    write(&out_dir.join("src/math.rs"), MATH_MODULE)?;
    write(&out_dir.join(format!("src/{name}.rs")), &src)?;
    write(
        &out_dir.join("REPORT.txt"),
        &report_text(s.model.name(), &code),
    )?;
    Ok(package)
}
