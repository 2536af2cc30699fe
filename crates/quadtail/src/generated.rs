//! The generated engine: the model's traced, flat functions from
//! `quadtail-generated` (twist coordinates), mapped to q by the base mode
//! with the model crate's own maps (`to_twist`, `base_map`, `force_to_q`).

use std::cell::RefCell;
use std::path::Path;
use std::sync::OnceLock;

use nalgebra::{DMatrix, DVector};
use quadtail_generated::{Module, MODULES};
use quadtail_model::{BaseMode, Model, ModelError, ModelFile};

use crate::engine::{diagnose_legs, solve_spd_augmented, Engine, Reference};

/// Why a model has no generated engine.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum GeneratedError {
    #[error("no generated code for model `{name}`; add it to generated/models.toml or use --engine reference")]
    NoCode { name: String },
    #[error(
        "the generated code for model `{name}` was made from another version of its model file \
         (geometry or parameters differ); list this file in generated/models.toml and rebuild, \
         or use --engine reference"
    )]
    Stale { name: String },
}

/// The model files the generated modules were made from, parsed once.
fn generated_files() -> &'static [Option<ModelFile>] {
    static FILES: OnceLock<Vec<Option<ModelFile>>> = OnceLock::new();
    FILES.get_or_init(|| {
        MODULES
            .iter()
            .map(|m| ModelFile::parse(m.model_file, Path::new(m.name)).ok())
            .collect()
    })
}

/// Whether two model files give the same dynamics: the parts that are
/// traced (not, e.g., controller gains).
fn same_dynamics(a: &ModelFile, b: &ModelFile) -> bool {
    a.name == b.name && a.gravity == b.gravity && a.quadruped == b.quadruped && a.tail == b.tail
}

/// The generated module whose model file gives `model`'s dynamics.
pub fn find_module(model: &Model) -> Result<&'static Module, GeneratedError> {
    let files = generated_files();
    let same = |f: &Option<ModelFile>| f.as_ref().is_some_and(|f| same_dynamics(f, &model.file));
    if let Some(i) = files.iter().position(same) {
        return Ok(&MODULES[i]);
    }
    let name = model.name().to_owned();
    if MODULES.iter().any(|m| m.name == name) {
        Err(GeneratedError::Stale { name })
    } else {
        Err(GeneratedError::NoCode { name })
    }
}

/// Names of the models that have generated code.
pub fn available() -> impl Iterator<Item = &'static str> {
    MODULES.iter().map(|m| m.name)
}

/// `f` on `len` values of this thread's scratch (kept between calls, so the
/// simulator's right-hand side does not touch the heap; contents arbitrary).
fn with_scratch<T>(len: usize, f: impl FnOnce(&mut [f64]) -> T) -> T {
    thread_local! {
        static SCRATCH: RefCell<Vec<f64>> = const { RefCell::new(Vec::new()) };
    }
    SCRATCH.with(|s| match s.try_borrow_mut() {
        Ok(mut v) => {
            if v.len() < len {
                v.resize(len, 0.0);
            }
            f(&mut v[..len])
        }
        // re-entered (an engine inside an engine): a buffer of its own
        Err(_) => f(&mut vec![0.0; len]),
    })
}

/// The generated functions of one model in one base mode.
#[derive(Clone, Debug)]
pub struct Generated {
    model: Model,
    mode: BaseMode,
    module: &'static Module,
}

impl Generated {
    /// The engine for `model`, if its model file was generated.
    pub fn new(model: Model, mode: BaseMode) -> Result<Generated, GeneratedError> {
        let module = find_module(&model)?;
        Ok(Generated {
            model,
            mode,
            module,
        })
    }

    /// The generated module (fixed-size functions through its `name`).
    pub fn module(&self) -> &'static Module {
        self.module
    }

    /// `E(φ)` of the mode (`q̇` only enters `Ė q̇`, unused here).
    fn e(&self, q: &[f64]) -> nalgebra::Matrix3<f64> {
        let zero = [0.0; 6];
        Model::base_map(self.mode, q, &zero).0
    }

    /// Eq. 79 in q as the augmented system `[M | A u − ID(q, q̇, 0)]`,
    /// row-major n × (n + 1), into `sys`, from the generated
    /// `forward_system` in twist coordinates. With `ν = B q̇` and
    /// `ν̇ = B q̈ + Ḃ q̇`, `Bᵀ(M_ν ν̇ − f_ν) = 0` is
    /// `(Bᵀ M_ν B) q̈ = Bᵀ(f_ν − M_ν Ḃ q̇)`, `f_ν = A_ν u − ID_ν(q, ν, 0)`;
    /// `Ḃ q̇` lives in the rows of ω alone. `full`: also map M's rows and
    /// columns of ω (the tail block and the tail rows need neither).
    fn q_system(&self, q: &[f64], qd: &[f64], u: &[f64], sys: &mut [f64], full: bool) {
        let n = self.module.n;
        let (e, edot) = Model::base_map(self.mode, q, qd);
        let (sys, nu) = sys.split_at_mut(n * (n + 1));
        nu.copy_from_slice(qd);
        if self.mode == BaseMode::Exact {
            let w = e * nalgebra::Vector3::new(qd[3], qd[4], qd[5]);
            nu[3..6].copy_from_slice(w.as_slice());
        }
        (self.module.forward_system)(q, nu, u, sys);
        if self.mode == BaseMode::Paper {
            return;
        }
        for row in sys.chunks_exact_mut(n + 1) {
            row[n] -= row[3] * edot[0] + row[4] * edot[1] + row[5] * edot[2];
        }
        if full {
            // Bᵀ on the rows (with the right-hand side), then B on the columns
            Model::force_to_q(&e, sys, n + 1);
            for row in sys.chunks_exact_mut(n + 1) {
                let g = e.transpose() * nalgebra::Vector3::new(row[3], row[4], row[5]);
                row[3..6].copy_from_slice(g.as_slice());
            }
        }
    }
}

impl Engine for Generated {
    fn model(&self) -> &Model {
        &self.model
    }

    fn mode(&self) -> BaseMode {
        self.mode
    }

    fn inverse_dynamics(&self, q: &[f64], qd: &[f64], qdd: &[f64]) -> DVector<f64> {
        let mut f = DVector::zeros(self.module.n);
        self.inverse_dynamics_into(q, qd, Some(qdd), f.as_mut_slice());
        f
    }

    fn bias(&self, q: &[f64], qd: &[f64]) -> DVector<f64> {
        let n = self.module.n;
        match self.mode {
            // ν̇ = 0 exactly: the traced bias, and B = I
            BaseMode::Paper => {
                let mut f = DVector::zeros(n);
                (self.module.bias)(q, qd, f.as_mut_slice());
                f
            }
            // ν̇ = Ė q̇ ≠ 0: the full inverse dynamics at q̈ = 0
            BaseMode::Exact => {
                let mut f = DVector::zeros(n);
                self.inverse_dynamics_into(q, qd, None, f.as_mut_slice());
                f
            }
        }
    }

    fn mass_matrix(&self, q: &[f64]) -> DMatrix<f64> {
        let n = self.module.n;
        let e = self.e(q);
        let mut m = vec![0.0; n * n];
        (self.module.mass_matrix)(q, &mut m);
        // Bᵀ M B = (Bᵀ (Bᵀ M)ᵀ)ᵀ, each Bᵀ applied to rows by force_to_q
        Model::force_to_q(&e, &mut m, n);
        // column-major storage of X is row-major Xᵀ
        let mut xt = DMatrix::from_row_slice(n, n, &m).as_slice().to_vec();
        Model::force_to_q(&e, &mut xt, n);
        DMatrix::from_column_slice(n, n, &xt)
    }

    fn actuation(&self, q: &[f64]) -> DMatrix<f64> {
        let (n, c) = (self.module.n, self.module.n_inputs);
        let mut a = vec![0.0; n * c];
        (self.module.actuation)(q, &mut a);
        Model::force_to_q(&self.e(q), &mut a, c);
        DMatrix::from_row_slice(n, c, &a)
    }

    fn leg_angles(&self, q: &[f64]) -> Vec<f64> {
        let mut a = vec![0.0; 12];
        (self.module.leg_angles)(q, &mut a);
        a
    }

    /// M and `A u − bias` from one generated call, mapped to q in place and
    /// solved in place: the same checks, errors and result (to round-off)
    /// as [`default_forward_dynamics`](crate::engine::default_forward_dynamics).
    fn forward_dynamics(
        &self,
        q: &[f64],
        qd: &[f64],
        u: &[f64],
        qdd: &mut [f64],
    ) -> Result<(), ModelError> {
        self.check_state(q, qd)?;
        self.solve_q_system(q, qd, u, 0, qdd)
            .map_err(|e| diagnose_legs(&self.leg_angles(q)).unwrap_or(e))
    }

    /// As [`Engine::forward_dynamics`] on the tail block (rows and columns
    /// 6..n, which `B` leaves alone).
    fn tail_dynamics(
        &self,
        q: &[f64],
        qd: &[f64],
        u: &[f64],
        qdd_tail: &mut [f64],
    ) -> Result<(), ModelError> {
        self.check_state(q, qd)?;
        self.solve_q_system(q, qd, u, 6, qdd_tail)
    }
}

impl Generated {
    /// The inverse dynamics in q at `qdd` (`None`: q̈ = 0) into `f`, the
    /// twist in this thread's scratch, so the caller's result is the one
    /// allocation.
    fn inverse_dynamics_into(&self, q: &[f64], qd: &[f64], qdd: Option<&[f64]>, f: &mut [f64]) {
        let n = self.module.n;
        with_scratch(3 * n, |s| {
            let (nu, rest) = s.split_at_mut(n);
            let (nud, zero) = rest.split_at_mut(n);
            let qdd = qdd.unwrap_or_else(|| {
                zero.fill(0.0);
                zero
            });
            let e = Model::to_twist_into(self.mode, q, qd, qdd, nu, nud);
            (self.module.inverse_dynamics)(q, nu, nud, f);
            Model::force_to_q(&e, f, 1);
        });
    }

    /// Eq. 79's block from row and column `lo` on (0: all of it; 6: the tail
    /// with the torso held) at a checked state, solved in this thread's scratch.
    fn solve_q_system(
        &self,
        q: &[f64],
        qd: &[f64],
        u: &[f64],
        lo: usize,
        out: &mut [f64],
    ) -> Result<(), ModelError> {
        let n = self.module.n;
        with_scratch(n * (n + 2), |sys| {
            self.q_system(q, qd, u, sys, lo == 0);
            let (sys, scratch) = sys.split_at_mut(n * (n + 1));
            solve_spd_augmented(sys, n + 1, lo, n - lo, n, out, scratch)
        })
    }
}

/// Which engine evaluates the dynamics (`--engine generated|reference`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum EngineKind {
    /// The traced, flat code of `quadtail-generated` (the default).
    #[default]
    Generated,
    /// The generic model code on `f64`.
    Reference,
}

impl EngineKind {
    /// The engine of this kind for `model` in `mode`.
    pub fn build(
        self,
        model: Model,
        mode: BaseMode,
    ) -> Result<Box<dyn Engine + Send + Sync>, GeneratedError> {
        Ok(match self {
            EngineKind::Generated => Box::new(Generated::new(model, mode)?),
            EngineKind::Reference => Box::new(Reference::new(model, mode)),
        })
    }
}

impl std::str::FromStr for EngineKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "generated" => Ok(EngineKind::Generated),
            "reference" => Ok(EngineKind::Reference),
            _ => Err(format!(
                "unknown engine `{s}` (expected generated or reference)"
            )),
        }
    }
}

impl std::fmt::Display for EngineKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            EngineKind::Generated => "generated",
            EngineKind::Reference => "reference",
        })
    }
}
