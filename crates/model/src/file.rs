//! Model files (TOML): reading, and validation that names the file, the field
//! and the bad value.

use crate::quadruped::QuadrupedParams;
use crate::tail::TailParams;
use crate::ModelError;
use serde::{Deserialize, Serialize};
use std::fmt::Display;
use std::path::{Path, PathBuf};

/// A model file as written: the quadruped and one tail (Table 1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelFile {
    /// A short name for reports and generated code (`pendulum`, `r3`, …).
    pub name: String,
    /// `g` (m/s²)
    pub gravity: f64,
    pub quadruped: QuadrupedParams,
    pub tail: TailParams,
    /// The tail's tracking controller (Sect. 5; EXPERIMENTS.md), if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub control: Option<Control>,
}

/// PD gains of the tail controller `u = u_static + Kp·(q_d − q) + Kd·(q̇_d − q̇)`:
/// one per tail input in its own units per rad (PT: N·m/rad on θ_ta, θ_tb;
/// R3: N·m/rad on α, N/rad on each β_j), or for the USRT one per segment, on the
/// segment's total bending (N·m/rad), turned into cable tensions by the cable law.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Control {
    pub kp: Vec<f64>,
    pub kd: Vec<f64>,
}

/// The three model files of the paper, built in.
pub mod builtin {
    pub const PENDULUM: &str = include_str!("../../../models/pendulum.toml");
    pub const R3: &str = include_str!("../../../models/r3.toml");
    pub const USRT: &str = include_str!("../../../models/usrt.toml");
}

impl ModelFile {
    /// Parses and validates model-file text; `path` names it in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Self, ModelError> {
        let file: ModelFile = toml::from_str(text).map_err(|e| ModelError::Parse {
            path: path.to_owned(),
            message: e.to_string().trim_end().replace('\n', " "),
        })?;
        file.validate(path)?;
        Ok(file)
    }

    /// Reads and validates a model file.
    pub fn read(path: &Path) -> Result<Self, ModelError> {
        let text = std::fs::read_to_string(path).map_err(|source| ModelError::Io {
            path: path.to_owned(),
            source,
        })?;
        Self::parse(&text, path)
    }

    fn validate(&self, path: &Path) -> Result<(), ModelError> {
        let c = Check {
            path: path.to_owned(),
        };
        if self.name.trim().is_empty() {
            return Err(c.invalid("name", "\"\"", "must not be empty"));
        }
        c.positive("gravity", self.gravity)?;
        let q = &self.quadruped;
        for (f, v) in [
            ("quadruped.torso_width", q.torso_width),
            ("quadruped.torso_length", q.torso_length),
            ("quadruped.torso_mass", q.torso_mass),
            ("quadruped.thigh_length", q.thigh_length),
            ("quadruped.shank_length", q.shank_length),
            ("quadruped.thigh_mass", q.thigh_mass),
            ("quadruped.shank_mass", q.shank_mass),
        ] {
            c.positive(f, v)?;
        }
        c.finite_vec("quadruped.tail_base", &q.tail_base)?;
        c.finite_vec("quadruped.initial_position", &q.initial_position)?;
        crate::with_tail!(&self.tail, t => crate::tail::TailTopology::validate(t, &c))?;
        if let Some(ctl) = &self.control {
            let k = match &self.tail {
                TailParams::Usrt(u) => u.segments().len(),
                t => t.n_inputs(),
            };
            for (f, g) in [("control.kp", &ctl.kp), ("control.kd", &ctl.kd)] {
                c.length(f, g.len(), k)?;
                for (i, &x) in g.iter().enumerate() {
                    c.nonnegative(&format!("{f}[{i}]"), x)?;
                }
            }
        }
        let p0 = nalgebra::Vector3::from(q.initial_position);
        q.check_reach(&p0, &nalgebra::Matrix3::identity())
            .map_err(|e| {
                c.invalid(
                    "quadruped.initial_position",
                    format!("{:?}", q.initial_position),
                    &e.to_string(),
                )
            })
    }
}

/// Field checks for one file.
pub struct Check {
    pub path: PathBuf,
}

impl Check {
    pub fn invalid(&self, field: &str, value: impl Display, reason: &str) -> ModelError {
        ModelError::Invalid {
            path: self.path.clone(),
            field: field.to_string(),
            value: value.to_string(),
            reason: reason.to_string(),
        }
    }
    pub fn finite(&self, field: &str, v: f64) -> Result<(), ModelError> {
        if v.is_finite() {
            Ok(())
        } else {
            Err(self.invalid(field, v, "must be a finite number"))
        }
    }
    pub fn positive(&self, field: &str, v: f64) -> Result<(), ModelError> {
        self.finite(field, v)?;
        if v > 0.0 {
            Ok(())
        } else {
            Err(self.invalid(field, v, "must be positive"))
        }
    }
    pub fn nonnegative(&self, field: &str, v: f64) -> Result<(), ModelError> {
        self.finite(field, v)?;
        if v >= 0.0 {
            Ok(())
        } else {
            Err(self.invalid(field, v, "must not be negative"))
        }
    }
    pub fn finite_vec(&self, field: &str, v: &[f64]) -> Result<(), ModelError> {
        v.iter()
            .enumerate()
            .try_for_each(|(i, &x)| self.finite(&format!("{field}[{i}]"), x))
    }
    pub fn count(&self, field: &str, v: usize) -> Result<(), ModelError> {
        if v >= 1 {
            Ok(())
        } else {
            Err(self.invalid(field, v, "must be at least 1"))
        }
    }
    pub fn length(&self, field: &str, got: usize, expected: usize) -> Result<(), ModelError> {
        if got == expected {
            Ok(())
        } else {
            Err(self.invalid(
                field,
                format!("a list of {got}"),
                &format!("must have {expected} entries"),
            ))
        }
    }
    /// A principal inertia is positive definite when every moment is positive.
    pub fn inertia(&self, field: &str, v: &[f64; 3]) -> Result<(), ModelError> {
        self.finite_vec(field, v)?;
        if v.iter().all(|&x| x > 0.0) {
            Ok(())
        } else {
            Err(self.invalid(
                field,
                format!("{v:?}"),
                "inertia must be positive definite (every moment > 0)",
            ))
        }
    }
}
