//! Scenario files for `quadtail simulate`: which model, which base mode, how
//! long, and the inputs (TOML, validated like model files).

use crate::engine::{check_result, Engine};
use crate::ode::OdeOptions;
use crate::sim::{
    sample_times, sampled_inputs, samples_and_failure, simulate, Constant, InputLaw, Trajectory,
};
use crate::statics::static_inputs;
use quadtail_model::file::{limits as Lim, num, num_list, Check};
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
    integrator: Option<String>,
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
#[derive(Clone, Debug)]
enum TrackFile {
    Cubic(CubicFile),
    Sine(SineFile),
}

/// cubic point-to-point from `tail_initial_deg` to `to_deg` over `over` s
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CubicFile {
    to_deg: Vec<f64>,
    over: f64,
}

/// `tail_initial_deg + amplitude_deg·sin(2π t / period)`
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SineFile {
    amplitude_deg: Vec<f64>,
    period: f64,
}

/// By hand, so that an error names its field (`inputs.track.over`).
impl<'de> Deserialize<'de> for TrackFile {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use quadtail_model::file::{split_tag, variant};
        let (shape, rest) = split_tag(d, "shape", &["cubic", "sine"])?;
        if shape == "cubic" {
            variant(rest).map(TrackFile::Cubic)
        } else {
            variant(rest).map(TrackFile::Sine)
        }
    }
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
#[derive(Clone, Debug)]
enum Values {
    Word(String),
    Numbers(Vec<f64>),
}

/// By hand: serde's untagged enums say only "did not match any variant".
impl<'de> Deserialize<'de> for Values {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Values;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("\"static\" or a list of numbers")
            }
            fn visit_str<E: serde::de::Error>(self, s: &str) -> Result<Values, E> {
                Ok(Values::Word(s.to_owned()))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut a: A) -> Result<Values, A::Error> {
                let mut v = Vec::new();
                while let Some(x) = a.next_element::<f64>()? {
                    v.push(x);
                }
                Ok(Values::Numbers(v))
            }
        }
        d.deserialize_any(V)
    }
}

/// The plausible ranges of a scenario's numbers; see also
/// [`quadtail_model::file::limits`].
pub mod limits {
    use quadtail_model::file::limits::Range;
    /// `duration` (s).
    pub const DURATION: Range = Range::new(1e-3, 60.0, "s");
    /// `sample` (s); also at most `duration`.
    pub const SAMPLE: Range = Range::new(1e-5, 60.0, "s");
    /// Rows of a trajectory, `duration / sample + 1`.
    pub const SAMPLES: usize = 100_000;
    /// `rtol` and `atol`.
    pub const TOLERANCE: Range = Range::new(1e-14, 0.1, "");
    /// A track's `over` or `period` (s).
    pub const TRACK_TIME: Range = Range::new(1e-2, 60.0, "s");
    /// Integrator steps of one run (accepted and rejected); E4's 1.2 s USRT
    /// run takes about 2 000.
    pub const STEPS: usize = 200_000;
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
    /// Tolerances, step limit and the integrator (`integrator`, default DOPRI5).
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
        Self::parse(&quadtail_model::file::read_text(path)?, path)
    }

    /// Parses scenario text; `path` names it in errors and anchors `model = "…"`.
    pub fn parse(text: &str, path: &Path) -> Result<Scenario, ModelError> {
        let f: ScenarioFile = quadtail_model::file::from_toml(text, path)?;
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
        c.within("duration", f.duration, limits::DURATION)?;
        c.within("sample", f.sample, limits::SAMPLE)?;
        if f.sample > f.duration {
            return Err(c.invalid("sample", num(f.sample), "must not exceed `duration`"));
        }
        let rows = f.duration / f.sample + 1.0;
        if rows > limits::SAMPLES as f64 {
            return Err(c.invalid(
                "sample",
                num(f.sample),
                &format!(
                    "gives {} rows over duration = {}; at most {} (make `sample` larger)",
                    num(rows.floor()),
                    num(f.duration),
                    limits::SAMPLES
                ),
            ));
        }
        let mut opts = OdeOptions {
            max_steps: limits::STEPS,
            ..OdeOptions::default()
        };
        if let Some(r) = f.rtol {
            c.within("rtol", r, limits::TOLERANCE)?;
            opts.rtol = r;
        }
        if let Some(a) = f.atol {
            c.within("atol", a, limits::TOLERANCE)?;
            opts.atol = a;
        }
        if let Some(name) = &f.integrator {
            opts.integrator = name
                .parse()
                .map_err(|why: String| c.invalid("integrator", format!("\"{name}\""), &why))?;
        }
        let m = model.n() - 6;
        let tail_initial = match f.tail_initial_deg {
            None => vec![0.0; m],
            Some(v) => {
                c.length("tail_initial_deg", v.len(), m)?;
                c.within_vec("tail_initial_deg", &v, Lim::ANGLE_DEG)?;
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
                let field = format!("inputs.cables[{j}]");
                if t < 0.0 {
                    return Err(c.invalid(
                        &field,
                        num(t),
                        "a cable only pulls: tension must be ≥ 0",
                    ));
                }
                c.within(&field, t, Lim::FORCE)?;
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
            c.within_vec("inputs.tail_add", &add, Lim::FORCE)?;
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
                    TrackFile::Cubic(CubicFile { to_deg, over }) => (
                        false,
                        "inputs.track.to_deg",
                        to_deg,
                        over,
                        "inputs.track.over",
                    ),
                    TrackFile::Sine(SineFile {
                        amplitude_deg,
                        period,
                    }) => (
                        true,
                        "inputs.track.amplitude_deg",
                        amplitude_deg,
                        period,
                        "inputs.track.period",
                    ),
                };
                c.length(field, v.len(), m)?;
                c.within_vec(field, &v, Lim::ANGLE_DEG)?;
                c.within(tfield, time, limits::TRACK_TIME)?;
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
                    num_list(
                        &tail_initial
                            .iter()
                            .map(|x| x.to_degrees())
                            .collect::<Vec<_>>(),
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
            c.within_vec(field, &v, Lim::FORCE)?;
            Ok(InputSpec::Given(v))
        }
    }
}

/// Writes `t, q…` as CSV with the model's coordinate names.
pub fn write_trajectory_csv(
    w: &mut dyn Write,
    names: &[String],
    tr: &Trajectory,
) -> std::io::Result<()> {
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

/// A scenario ready to run on one engine: its initial state and its input
/// law, checked ([`Scenario::start`]).
pub struct Start<'a> {
    scenario: &'a Scenario,
    engine: &'a dyn Engine,
    q0: Vec<f64>,
    law: Box<dyn InputLaw + 'a>,
}

/// A scenario's run: the samples, the inputs at each (the law evaluated
/// again at the sampled state), and why it stopped early, if it did (then
/// the samples are those before).
pub struct ScenarioRun {
    pub trajectory: Trajectory,
    pub inputs: Vec<Vec<f64>>,
    pub failure: Option<String>,
}

impl Scenario {
    /// Checks the initial state and the inputs on `engine` and builds the
    /// input law: held constant, or tracking the plan.
    pub fn start<'a>(&'a self, engine: &'a dyn Engine) -> Result<Start<'a>, String> {
        let q0 = self.q0();
        let qd0 = vec![0.0; q0.len()];
        engine.check_state(&q0, &qd0).map_err(|e| e.to_string())?;
        let u = self.constant_inputs(engine).map_err(|e| e.to_string())?;
        check_result("the inputs", &u, &q0, &qd0).map_err(|e| e.to_string())?;
        let law: Box<dyn InputLaw + 'a> = match &self.track {
            None => Box::new(Constant(u)),
            Some(track) => crate::control::tail_law(engine, u, track)?,
        };
        Ok(Start {
            scenario: self,
            engine,
            q0,
            law,
        })
    }
}

impl Start<'_> {
    /// Integrates from rest over the scenario's duration.
    pub fn run(mut self) -> ScenarioRun {
        let sc = self.scenario;
        let qd0 = vec![0.0; self.q0.len()];
        let times = sample_times(sc.duration, sc.sample);
        let law = self.law.as_mut();
        let run = simulate(self.engine, &self.q0, &qd0, law, &times, &sc.opts);
        let (trajectory, failure) = samples_and_failure(run);
        let inputs = sampled_inputs(self.law.as_mut(), &trajectory, sc.model.n_inputs());
        ScenarioRun {
            trajectory,
            inputs,
            failure,
        }
    }
}
