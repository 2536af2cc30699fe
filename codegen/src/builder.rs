//! The build API, in the style of prost-build: a user's `build.rs` names
//! model files and an output folder, and includes one file of the result.
//!
//! ```no_run
//! // build.rs of a crate that depends on `libm` (and builds quadtail-codegen)
//! fn main() -> Result<(), Box<dyn std::error::Error>> {
//!     quadtail_codegen::Builder::new()
//!         .model("robot.toml")
//!         .compile()?; // into OUT_DIR
//!     Ok(())
//! }
//! // src/lib.rs: include!(concat!(env!("OUT_DIR"), "/quadtail.rs"));
//! ```

use std::path::{Path, PathBuf};

use quadtail_model::BaseMode;

use crate::generate::{write_out_dir, GenerateError};
use crate::module::ModuleOptions;
use crate::topology::{all_function_names, Selection};

/// Which flavours of each model a build emits.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Flavour {
    /// Every constant of the model file folded in.
    Folded,
    /// The model file's parameters a runtime input `p` (the model's module
    /// keeps its constants and has the functions in its child `parametric`).
    Parametric,
    /// Both; the folded module's `PARAMETRIC` names the other.
    #[default]
    Both,
}

/// Generates the dynamics of model files into a folder (by default the
/// build script's `OUT_DIR`): one module per model, named after the file's
/// `name`, and `quadtail.rs`, which includes them all with the math and
/// table modules (`include!(concat!(env!("OUT_DIR"), "/quadtail.rs"))`).
/// The including crate needs `libm`; its features `std` and `dispatch`, if
/// it declares them, act as the generated crate's do.
#[derive(Clone, Debug)]
pub struct Builder {
    models: Vec<PathBuf>,
    lists: Vec<PathBuf>,
    out_dir: Option<PathBuf>,
    functions: Option<Vec<String>>,
    flavour: Flavour,
    base: BaseMode,
    options: ModuleOptions,
    cargo_metadata: Option<bool>,
    c: bool,
}

impl Default for Builder {
    fn default() -> Builder {
        Builder::new()
    }
}

impl Builder {
    pub fn new() -> Builder {
        Builder {
            models: Vec::new(),
            lists: Vec::new(),
            out_dir: None,
            functions: None,
            flavour: Flavour::default(),
            base: BaseMode::default(),
            options: ModuleOptions::default(),
            cargo_metadata: None,
            c: false,
        }
    }

    /// A model file to generate (in the order given).
    pub fn model(mut self, path: impl AsRef<Path>) -> Builder {
        self.models.push(path.as_ref().to_owned());
        self
    }

    /// Every model file a list file names (`models = ["a.toml", …]`, paths
    /// relative to the list), after the models given before.
    pub fn model_list(mut self, path: impl AsRef<Path>) -> Builder {
        self.models.push(PathBuf::new()); // the list's place in the order
        self.lists.push(path.as_ref().to_owned());
        self
    }

    /// The output folder; by default `OUT_DIR`.
    pub fn out_dir(mut self, dir: impl AsRef<Path>) -> Builder {
        self.out_dir = Some(dir.as_ref().to_owned());
        self
    }

    /// Only these functions (see [`all_function_names`]; the table entry
    /// `MODULE` only where every function it points to is among them). By
    /// default all of the folded flavour's and the parametric flavour's
    /// twist-space ones.
    pub fn functions<S: AsRef<str>>(mut self, names: &[S]) -> Builder {
        self.functions = Some(names.iter().map(|s| s.as_ref().to_owned()).collect());
        self
    }

    pub fn flavour(mut self, flavour: Flavour) -> Builder {
        self.flavour = flavour;
        self
    }

    /// The base mode the q-space functions are traced in (`Exact` by
    /// default: `ω = E(φ) φ̇`).
    pub fn base_mode(mut self, base: BaseMode) -> Builder {
        self.base = base;
        self
    }

    /// Emission options (profiles, part sizes, the `nalgebra` forms,
    /// which the including crate must then declare as a feature).
    pub fn module_options(mut self, options: ModuleOptions) -> Builder {
        self.options = options;
        self
    }

    /// Also the C interface of each model's folded functions: its module
    /// `<name>::ffi` (`extern "C"`, needs `quadtail.rs` included at the crate
    /// root and the crate built as a `staticlib`) and the header
    /// `<name>.h` beside it in the output folder (by cbindgen: this needs
    /// quadtail-codegen's feature `c`).
    pub fn c_interface(mut self, on: bool) -> Builder {
        self.c = on;
        self
    }

    /// Whether to print `cargo:rerun-if-changed` for every file read; by
    /// default when run by cargo as a build script (`OUT_DIR` is set).
    pub fn cargo_metadata(mut self, on: bool) -> Builder {
        self.cargo_metadata = Some(on);
        self
    }

    /// Reads, traces and writes. Returns every file read. Errors name the
    /// file (and in a model file the field) that is wrong.
    pub fn compile(self) -> Result<Vec<PathBuf>, GenerateError> {
        let env_out = std::env::var_os("OUT_DIR").map(PathBuf::from);
        let out = self.out_dir.clone().or(env_out.clone()).ok_or_else(|| {
            GenerateError::Builder(
                "no output folder: give .out_dir(…), or run from a build script (OUT_DIR)".into(),
            )
        })?;
        let metadata = self.cargo_metadata.unwrap_or(env_out.is_some());
        let result = self.run(&out);
        if metadata {
            // on an error too, so that a fix reruns the script
            let read = match &result {
                Ok(read) => read.clone(),
                Err(_) => self.paths_named(),
            };
            for path in read {
                println!("cargo:rerun-if-changed={}", path.display());
            }
        }
        result
    }

    fn run(&self, out: &Path) -> Result<Vec<PathBuf>, GenerateError> {
        if self.models.is_empty() {
            return Err(GenerateError::Builder(
                "no model files: give .model(\"robot.toml\") or .model_list(…)".into(),
            ));
        }
        let known = all_function_names();
        if let Some(f) = (self.functions.iter().flatten()).find(|f| !known.contains(&f.as_str())) {
            return Err(GenerateError::Builder(format!(
                "no generated function is called `{f}`; the functions are {}",
                known.join(", ")
            )));
        }
        let mut read = Vec::new();
        let mut models = Vec::new();
        let mut lists = self.lists.iter();
        for m in &self.models {
            if m.as_os_str().is_empty() {
                let list = lists.next().expect("one list per placeholder");
                read.push(list.clone());
                models.extend(crate::generate::read_model_list(list)?);
            } else {
                models.push(m.clone());
            }
        }
        read.extend(models.iter().cloned());
        let selection = Selection {
            functions: self.functions.clone(),
            folded: self.flavour != Flavour::Parametric,
            parametric: self.flavour != Flavour::Folded,
            base: self.base,
        };
        if self.c && !cfg!(feature = "c") {
            return Err(GenerateError::Builder(
                "c_interface needs quadtail-codegen's feature `c` (cbindgen)".into(),
            ));
        }
        write_out_dir(&models, out, &self.options, &selection, self.c)?;
        Ok(read)
    }

    /// The files named so far, readable or not.
    fn paths_named(&self) -> Vec<PathBuf> {
        let mut v: Vec<PathBuf> = self.lists.clone();
        for list in &self.lists {
            v.extend(crate::generate::read_model_list(list).unwrap_or_default());
        }
        v.extend(
            self.models
                .iter()
                .filter(|m| !m.as_os_str().is_empty())
                .cloned(),
        );
        v
    }
}
