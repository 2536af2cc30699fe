//! Scenario files for `quadtail simulate`: which model, which base mode, how
//! long, and the inputs (TOML, validated like model files).

use crate::engine::Engine;
use crate::ode::OdeOptions;
use crate::sim::Trajectory;
use crate::statics::static_inputs;
use quadtail_model::file::Check;
use quadtail_model::{BaseMode, Model, ModelError, ModelFile, TailKind};
use serde::Deserialize;
use std::io::Write;
use std::path::{Path, PathBuf};

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ScenarioFile {
    tail: Option<TailKind>,
    model: Option<PathBuf>,
    #[serde(default)]
    base: BaseMode,
    duration: f64,
    sample: f64,
    rtol: Option<f64>,
    atol: Option<f64>,
    tail_initial_deg: Option<Vec<f64>>,
    #[serde(default)]
    inputs: InputsFile,
}

#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct InputsFile {
    legs: Option<Values>,
    tail: Option<Values>,
    tail_add: Option<Vec<f64>>,
    cables: Option<Vec<f64>>,
    track: Option<TrackFile>,
}

/// A planned tail motion tracked by the model file's tail controller.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, tag = "shape", rename_all = "lowercase")]
enum TrackFile {
    /// cubic point-to-point from `tail_initial_deg` to `to_deg` over `over` s
    Cubic { to_deg: Vec<f64>, over: f64 },
    /// `tail_initial_deg + amplitude_deg·sin(2π t / period)`
    Sine {
        amplitude_deg: Vec<f64>,
        period: f64,
    },
}

/// A tracking input: the tail coordinates follow this plan under the model
/// file's `[control]` law (PD for PT and R3, the cable law for the USRT).
#[derive(Clone, Debug, PartialEq)]
pub struct Track {
    pub sine: bool,
    /// start (rad)
    pub from: Vec<f64>,
    /// cubic: end (rad); sine: amplitude (rad)
    pub to: Vec<f64>,
    /// cubic: duration; sine: period (s)
    pub time: f64,
}

impl crate::control::Target for Track {
    fn at(&self, t: f64) -> Vec<f64> {
        use crate::trajectory::{cubic, sine};
        self.from
            .iter()
            .zip(&self.to)
            .map(|(&a, &b)| {
                if self.sine {
                    a + sine(b, self.time, t)
                } else {
                    cubic(a, b, t, self.time)
                }
            })
            .collect()
    }
}

/// `"static"` or a list of numbers.
#[derive(Clone, Debug, Deserialize)]
#[serde(untagged)]
enum Values {
    Word(String),
    Numbers(Vec<f64>),
}

/// One input group: the static solution or given numbers.
#[derive(Clone, Debug, PartialEq)]
pub enum InputSpec {
    Static,
    Given(Vec<f64>),
}

/// A validated scenario.
#[derive(Clone, Debug)]
pub struct Scenario {
    pub model: Model,
    pub mode: BaseMode,
    pub duration: f64,
    pub sample: f64,
    pub opts: OdeOptions,
    /// Tail coordinates at t = 0 (rad).
    pub tail_initial: Vec<f64>,
    pub legs: InputSpec,
    /// PT/R3 tail inputs, or the USRT's cable tensions.
    pub tail: InputSpec,
    pub tail_add: Vec<f64>,
    /// Track a plan instead of holding the tail inputs constant.
    pub track: Option<Track>,
}

impl Scenario {
    pub fn read(path: &Path) -> Result<Scenario, ModelError> {
        let text = std::fs::read_to_string(path).map_err(|source| ModelError::Io {
            path: path.into(),
            source,
        })?;
        Self::parse(&text, path)
    }

    /// Parses scenario text; `path` names it in errors and anchors `model = "…"`.
    pub fn parse(text: &str, path: &Path) -> Result<Scenario, ModelError> {
        let f: ScenarioFile = toml::from_str(text).map_err(|e| ModelError::Parse {
            path: path.into(),
            message: e.to_string().trim_end().replace('\n', " "),
        })?;
        let c = Check { path: path.into() };
        let model = match (&f.tail, &f.model) {
            (Some(kind), None) => Model::builtin(*kind),
            (None, Some(file)) => {
                let p = path.parent().unwrap_or(Path::new(".")).join(file);
                Model::new(ModelFile::read(&p).map_err(|e| {
                    c.invalid("model", format!("\"{}\"", file.display()), &e.to_string())
                })?)
            }
            (Some(_), Some(_)) => {
                return Err(c.invalid(
                    "tail",
                    "and model",
                    "give either `tail` or `model`, not both",
                ))
            }
            (None, None) => {
                return Err(c.invalid(
                    "tail",
                    "missing",
                    "give `tail = \"pendulum\"|\"r3\"|\"usrt\"` or `model = \"FILE\"`",
                ))
            }
        };
        c.positive("duration", f.duration)?;
        c.positive("sample", f.sample)?;
        if f.sample > f.duration {
            return Err(c.invalid("sample", f.sample, "must not exceed `duration`"));
        }
        let mut opts = OdeOptions::default();
        if let Some(r) = f.rtol {
            c.positive("rtol", r)?;
            opts.rtol = r;
        }
        if let Some(a) = f.atol {
            c.positive("atol", a)?;
            opts.atol = a;
        }
        let m = model.n() - 6;
        let tail_initial = match f.tail_initial_deg {
            None => vec![0.0; m],
            Some(v) => {
                c.length("tail_initial_deg", v.len(), m)?;
                c.finite_vec("tail_initial_deg", &v)?;
                v.iter().map(|d| d.to_radians()).collect()
            }
        };
        let is_usrt = model.tail().kind() == TailKind::Usrt;
        let n_tail = model.tail().n_inputs();
        let explicit_tail =
            f.inputs.tail.is_some() || f.inputs.tail_add.is_some() || f.inputs.cables.is_some();
        let legs = values(&c, "inputs.legs", f.inputs.legs, 12)?;
        let (tail, tail_add) = if is_usrt {
            if f.inputs.tail.is_some() || f.inputs.tail_add.is_some() {
                return Err(c.invalid(
                    "inputs.tail",
                    "given",
                    "the USRT is driven by `inputs.cables` (six tensions, N)",
                ));
            }
            let cables = f.inputs.cables.unwrap_or_else(|| vec![0.0; n_tail]);
            c.length("inputs.cables", cables.len(), n_tail)?;
            for (j, &t) in cables.iter().enumerate() {
                c.nonnegative(&format!("inputs.cables[{j}]"), t)
                    .map_err(|_| {
                        c.invalid(
                            &format!("inputs.cables[{j}]"),
                            t,
                            "a cable only pulls: tension must be ≥ 0 and finite",
                        )
                    })?;
            }
            (InputSpec::Given(cables), vec![0.0; n_tail])
        } else {
            if f.inputs.cables.is_some() {
                return Err(c.invalid(
                    "inputs.cables",
                    "given",
                    "only the USRT has cables; use `inputs.tail`",
                ));
            }
            let tail = values(&c, "inputs.tail", f.inputs.tail, n_tail)?;
            let add = f.inputs.tail_add.unwrap_or_else(|| vec![0.0; n_tail]);
            c.length("inputs.tail_add", add.len(), n_tail)?;
            c.finite_vec("inputs.tail_add", &add)?;
            (tail, add)
        };
        let track = match f.inputs.track {
            None => None,
            Some(tf) => {
                if explicit_tail {
                    return Err(c.invalid(
                        "inputs.track",
                        "given",
                        "a tracked tail takes no `tail`, `tail_add` or `cables` inputs",
                    ));
                }
                if model.file.control.is_none() {
                    return Err(c.invalid(
                        "inputs.track",
                        "given",
                        "the model file has no [control] gains to track with",
                    ));
                }
                let (sine, field, v, time, tfield) = match tf {
                    TrackFile::Cubic { to_deg, over } => (
                        false,
                        "inputs.track.to_deg",
                        to_deg,
                        over,
                        "inputs.track.over",
                    ),
                    TrackFile::Sine {
                        amplitude_deg,
                        period,
                    } => (
                        true,
                        "inputs.track.amplitude_deg",
                        amplitude_deg,
                        period,
                        "inputs.track.period",
                    ),
                };
                c.length(field, v.len(), m)?;
                c.finite_vec(field, &v)?;
                c.positive(tfield, time)?;
                Some(Track {
                    sine,
                    from: tail_initial.clone(),
                    to: v.iter().map(|d| d.to_radians()).collect(),
                    time,
                })
            }
        };
        let q0 = model.initial_q(&tail_initial);
        model
            .check_state(f.base, &q0, &vec![0.0; q0.len()])
            .map_err(|e| {
                c.invalid(
                    "tail_initial_deg",
                    format!(
                        "{:?}",
                        tail_initial
                            .iter()
                            .map(|x| x.to_degrees())
                            .collect::<Vec<_>>()
                    ),
                    &e.to_string(),
                )
            })?;
        Ok(Scenario {
            model,
            mode: f.base,
            duration: f.duration,
            sample: f.sample,
            opts,
            tail_initial,
            legs,
            tail,
            tail_add,
            track,
        })
    }

    /// The initial state (at rest).
    pub fn q0(&self) -> Vec<f64> {
        self.model.initial_q(&self.tail_initial)
    }

    /// The constant inputs of the run, resolving `"static"` at the initial state.
    pub fn constant_inputs(&self, engine: &dyn Engine) -> Result<Vec<f64>, ModelError> {
        let needs_static = self.legs == InputSpec::Static || self.tail == InputSpec::Static;
        let st: Vec<f64> = if needs_static {
            static_inputs(engine, &self.q0())?.iter().copied().collect()
        } else {
            vec![0.0; self.model.n_inputs()]
        };
        let mut u = match &self.legs {
            InputSpec::Static => st[..12].to_vec(),
            InputSpec::Given(v) => v.clone(),
        };
        match &self.tail {
            InputSpec::Static => u.extend_from_slice(&st[12..]),
            InputSpec::Given(v) => u.extend_from_slice(v),
        }
        for (x, a) in u[12..].iter_mut().zip(&self.tail_add) {
            *x += a;
        }
        Ok(u)
    }
}

fn values(c: &Check, field: &str, v: Option<Values>, len: usize) -> Result<InputSpec, ModelError> {
    match v {
        None => Ok(InputSpec::Static),
        Some(Values::Word(w)) if w == "static" => Ok(InputSpec::Static),
        Some(Values::Word(w)) => Err(c.invalid(
            field,
            format!("\"{w}\""),
            "must be \"static\" or a list of numbers",
        )),
        Some(Values::Numbers(v)) => {
            c.length(field, v.len(), len)?;
            c.finite_vec(field, &v)?;
            Ok(InputSpec::Given(v))
        }
    }
}

/// Writes `t, q…` as CSV with the model's coordinate names.
pub fn write_trajectory_csv(path: &Path, names: &[String], tr: &Trajectory) -> std::io::Result<()> {
    let mut w = std::io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(w, "t,{}", names.join(","))?;
    for (t, q) in tr.t.iter().zip(&tr.q) {
        write!(w, "{t}")?;
        for x in q {
            write!(w, ",{x}")?;
        }
        writeln!(w)?;
    }
    w.flush()
}
