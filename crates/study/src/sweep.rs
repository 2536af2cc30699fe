//! Design sweeps (issue 19): one experiment run on every point of a grid of
//! model-file parameters, or of a Latin-hypercube or Sobol sample of their
//! ranges, one CSV row per point, resumable and shardable.
//!
//! A space file names the base model file, the parameters to vary (dotted
//! paths into it), optionally a `[sample]` and the experiment. Each point's model file is the base
//! with those fields set, loaded through the model's own validation, so a
//! design out of limits is an `infeasible` row and never stops the sweep.
//!
//! Output folder: `.quadtail-sweep` (the space's signature; a folder holding
//! another sweep is refused), `rows/<id>.csv` (one per point, written when
//! the point is done, so a preempted run resumes where it stopped) and
//! `results.csv` (every row, sorted by id).

use crate::experiments::{run, Experiment, RunResult, RunSpec, Variant};
use quadtail::generated::EngineKind;
use quadtail::ode::Integrator;
use quadtail::scenario::Scenario;
use quadtail::Engine;
use quadtail_model::file::{from_toml, num, read_text, write_atomic, Check};
use quadtail_model::{BaseMode, Model, ModelFile, TailKind};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

/// The most points one space may have: beyond it a typo in `count` is more
/// likely than a wish for a week of computing.
pub const MAX_POINTS: usize = 100_000;

/// The marker and signature file of a sweep's output folder.
pub const MARKER: &str = ".quadtail-sweep";

/// `E`: one `[experiment]` table, or a `[[experiment]]` array of them.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SpaceToml<E> {
    model: String,
    #[serde(default)]
    parameter: Vec<ParameterToml>,
    sample: Option<SampleToml>,
    experiment: E,
}

impl<E> SpaceToml<E> {
    /// The file without its experiments, and the experiments.
    fn split(self) -> (SpaceToml<()>, E) {
        let SpaceToml {
            model,
            parameter,
            sample,
            experiment,
        } = self;
        let rest = SpaceToml {
            model,
            parameter,
            sample,
            experiment: (),
        };
        (rest, experiment)
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SampleToml {
    method: String,
    count: usize,
    #[serde(default)]
    seed: u64,
}

/// How the ranges without a count are drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// Latin hypercube: each range cut into `count` equal strata, one point
    /// in each, the strata of the parameters paired by seeded permutations.
    Lhs,
    /// Owen-scrambled Sobol points (`sobol_burley`), the seed picks the scramble.
    Sobol,
}

impl Method {
    pub fn name(self) -> &'static str {
        match self {
            Method::Lhs => "lhs",
            Method::Sobol => "sobol",
        }
    }
}

/// A `[sample]` table: `count` joint draws of the sampled parameters.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Sample {
    pub method: Method,
    pub count: usize,
    pub seed: u64,
}

/// Sobol points of `sobol_burley`: at most 2^16 per sequence, 256 dimensions.
pub const MAX_SOBOL: usize = 1 << 16;
const MAX_SOBOL_DIMS: usize = 256;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ParameterToml {
    path: String,
    values: Option<Vec<f64>>,
    range: Option<Vec<f64>>,
    count: Option<usize>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ExperimentToml {
    /// the column prefix when there are several (default `e2_40`, `e3`,
    /// the scenario file's stem)
    name: Option<String>,
    kind: Option<String>,
    /// a scenario file (relative to the space file) instead of `kind`
    scenario: Option<String>,
    angle_deg: Option<f64>,
    duration: Option<f64>,
    mode: Option<BaseMode>,
    /// `"dopri5"` (default) or `"rodas4"`, at the paper's tolerances
    integrator: Option<String>,
}

/// What a design is run through.
#[derive(Clone, Debug)]
pub enum Exp {
    /// one of E1–E4
    Run(RunSpec),
    /// a scenario file with the design's model in place of its own
    Scenario {
        path: PathBuf,
        /// SHA-256 (16 hex digits) of the file's text, for the signature
        hash: String,
        /// the file's text, for a [`Design`]
        text: String,
        scenario: Box<Scenario>,
    },
}

/// One varied model-file field and its values, in the order they are swept
/// (a sampled one: its value in each draw, in draw order).
#[derive(Clone, Debug, PartialEq)]
pub struct Parameter {
    pub path: String,
    pub values: Vec<f64>,
    /// The base file has an integer there (a link count): values stay integers.
    integer: bool,
    /// `Some([lo, hi])` when drawn by the `[sample]`, `None` on a grid.
    pub sampled: Option<[f64; 2]>,
}

/// A parsed, checked design space.
#[derive(Clone, Debug)]
pub struct Space {
    pub path: PathBuf,
    pub model_path: PathBuf,
    base: toml::Table,
    base_hash: String,
    pub parameters: Vec<Parameter>,
    pub sample: Option<Sample>,
    /// The factors of the Cartesian product, slowest first: each grid
    /// parameter is one, the sampled parameters together are one.
    factors: Vec<usize>,
    /// Each parameter's factor.
    factor_of: Vec<usize>,
    /// What each design is run through, with the prefix of its columns
    /// (at least one; several with `[[experiment]]`).
    pub experiments: Vec<(String, Exp)>,
    /// Several experiments: metric columns prefixed by their names.
    prefixed: bool,
}

/// One design: its index in the canonical order (the first parameter
/// varies slowest), its id and its parameter values.
#[derive(Clone, Debug, PartialEq)]
pub struct Point {
    pub index: usize,
    pub id: String,
    pub values: Vec<f64>,
}

/// `--shard K/N`: the points whose index ≡ K−1 (mod N).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    pub k: usize,
    pub n: usize,
}

impl Default for Shard {
    fn default() -> Self {
        Shard { k: 1, n: 1 }
    }
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("`{s}`: expected K/N with 1 ≤ K ≤ N, e.g. 1/4");
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let (k, n): (usize, usize) = (
            k.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if k == 0 || k > n {
            return Err(bad());
        }
        Ok(Shard { k, n })
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.k, self.n)
    }
}

impl Shard {
    pub fn contains(&self, index: usize) -> bool {
        index % self.n == self.k - 1
    }
}

impl Parameter {
    /// Whether the base file has an integer there (a count), which only
    /// takes whole values.
    pub fn is_integer(&self) -> bool {
        self.integer
    }
}

/// The first 16 hex digits of SHA-256: stable across Rust versions and
/// machines (std's hasher is not).
pub fn hash16(text: &str) -> String {
    Sha256::digest(text.as_bytes())
        .iter()
        .take(8)
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// A number in its shortest round-trip form (Rust's `Display` of f64), so
/// equal values always print, hash and compare alike.
fn exact(x: f64) -> String {
    format!("{x}")
}

impl Space {
    /// Reads and checks a space file; errors name the file, the field and the value.
    pub fn read(path: &Path) -> Result<Space, String> {
        let text = read_text(path).map_err(|e| e.to_string())?;
        // `[[experiment]]` (an array) or `[experiment]`: each parsed with its field paths in errors
        let array = toml::from_str::<toml::Table>(&text)
            .ok()
            .and_then(|t| t.get("experiment").map(toml::Value::is_array))
            .unwrap_or(false);
        let (raw, experiments) = if array {
            let r: SpaceToml<Vec<ExperimentToml>> =
                from_toml(&text, path).map_err(|e| e.to_string())?;
            r.split()
        } else {
            let r: SpaceToml<ExperimentToml> = from_toml(&text, path).map_err(|e| e.to_string())?;
            let (raw, e) = r.split();
            (raw, vec![e])
        };
        let c = Check {
            path: path.to_owned(),
        };
        let bad =
            |field: &str, value: String, reason: &str| c.invalid(field, value, reason).to_string();
        let model_path = path.parent().unwrap_or(Path::new("")).join(&raw.model);
        let model_text = read_text(&model_path)
            .map_err(|e| format!("{}: model = \"{}\": {e}", path.display(), raw.model))?;
        let base_file = ModelFile::parse(&model_text, &model_path).map_err(|e| e.to_string())?;
        let base: toml::Table = toml::from_str(&model_text).map_err(|e| e.to_string())?;

        if base_file.control.is_none() {
            return Err(bad(
                "model",
                format!("\"{}\"", raw.model),
                "the model file has no [control] gains, which the experiments need",
            ));
        }
        if experiments.is_empty() {
            return Err(bad(
                "experiment",
                "[]".into(),
                "give at least one [[experiment]]",
            ));
        }
        let many = experiments.len() > 1;
        let mut named: Vec<(String, Exp)> = Vec::new();
        for (i, e) in experiments.iter().enumerate() {
            let f = |x: &str| {
                if array {
                    format!("experiment[{i}].{x}")
                } else {
                    format!("experiment.{x}")
                }
            };
            let exp = match &e.scenario {
                None => Exp::Run(experiment_spec(
                    e,
                    &c,
                    &f,
                    base_file.tail.kind(),
                    &model_path,
                )?),
                Some(file) => scenario_exp(e, file, path, &c, &f, base_file.tail.kind())?,
            };
            let name = match (&e.name, &exp) {
                (Some(n), _) => n.clone(),
                (None, Exp::Run(spec)) if spec.experiment == Experiment::E3 => "e3".to_string(),
                (None, Exp::Run(spec)) => format!(
                    "{}_{}",
                    spec.experiment.name(),
                    exact(spec.angle_deg).replace(['.', '-'], "_")
                ),
                (None, Exp::Scenario { path, .. }) => (path.file_stem())
                    .map(|s| {
                        s.to_string_lossy()
                            .to_ascii_lowercase()
                            .replace(['-', '.', ' '], "_")
                    })
                    .unwrap_or_default(),
            };
            // a single experiment's name prefixes nothing
            if many
                && (!(1..=32).contains(&name.len())
                    || !name
                        .chars()
                        .all(|ch| ch.is_ascii_lowercase() || ch.is_ascii_digit() || ch == '_'))
            {
                return Err(bad(
                    &f("name"),
                    format!("\"{name}\""),
                    "1 to 32 of a–z, 0–9 and _ (a column prefix)",
                ));
            }
            if many && named.iter().any(|(n, _)| *n == name) {
                return Err(bad(&f("name"), format!("\"{name}\""), "two experiments have this name (their columns would clash); give each a name = \"…\""));
            }
            named.push((name, exp));
        }

        if raw.parameter.is_empty() {
            return Err(bad(
                "parameter",
                "[]".into(),
                "give at least one [[parameter]] (path = \"tail.length\", values = [..] or range = [lo, hi] with count = n)",
            ));
        }
        let sample = match &raw.sample {
            None => None,
            Some(s) => {
                let method = match s.method.as_str() {
                    "lhs" => Method::Lhs,
                    "sobol" => Method::Sobol,
                    m => {
                        return Err(bad(
                            "sample.method",
                            format!("\"{m}\""),
                            "expected \"lhs\" (Latin hypercube) or \"sobol\"",
                        ))
                    }
                };
                let most = if method == Method::Sobol {
                    MAX_SOBOL
                } else {
                    MAX_POINTS
                };
                if s.count == 0 || s.count > most {
                    return Err(bad(
                        "sample.count",
                        s.count.to_string(),
                        &format!("must be 1 to {most} draws ({})", method.name()),
                    ));
                }
                // sobol_burley takes a 32-bit seed; a larger one would be cut silently
                if method == Method::Sobol && s.seed > u64::from(u32::MAX) {
                    return Err(bad(
                        "sample.seed",
                        s.seed.to_string(),
                        &format!("must be 0 to {} for sobol", u32::MAX),
                    ));
                }
                Some(Sample {
                    method,
                    count: s.count,
                    seed: s.seed,
                })
            }
        };
        let mut parameters: Vec<Parameter> = Vec::new();
        for (i, p) in raw.parameter.iter().enumerate() {
            let field = |f: &str| format!("parameter[{i}].{f}");
            if parameters.iter().any(|q| q.path == p.path) {
                return Err(bad(
                    &field("path"),
                    format!("\"{}\"", p.path),
                    "listed twice",
                ));
            }
            let integer = match lookup(&base, &p.path) {
                Some(toml::Value::Float(_)) => false,
                Some(toml::Value::Integer(_)) => true,
                Some(v) => {
                    return Err(bad(
                        &field("path"),
                        format!("\"{}\"", p.path),
                        &format!("is a {} in {}, not a number", v.type_str(), model_path.display()),
                    ))
                }
                None => {
                    return Err(bad(
                        &field("path"),
                        format!("\"{}\"", p.path),
                        &format!(
                            "no such field in {} (a dotted path to a number, e.g. tail.length; array entries by index, e.g. quadruped.tail_base.1)",
                            model_path.display()
                        ),
                    ))
                }
            };
            let range = |r: &[f64]| -> Result<(f64, f64), String> {
                let &[lo, hi] = r else {
                    return Err(bad(
                        &field("range"),
                        quadtail_model::file::num_list(r),
                        "must be [lo, hi]",
                    ));
                };
                if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                    return Err(bad(
                        &field("range"),
                        quadtail_model::file::num_list(r),
                        "must be two finite numbers, lo ≤ hi",
                    ));
                }
                Ok((lo, hi))
            };
            let mut sampled = None;
            let values = match (&p.values, &p.range, p.count) {
                (Some(v), None, None) => {
                    if v.is_empty() {
                        return Err(bad(
                            &field("values"),
                            "[]".into(),
                            "must list at least one value",
                        ));
                    }
                    v.clone()
                }
                (None, Some(r), Some(n)) => {
                    let (lo, hi) = range(r)?;
                    if n == 0 || n > MAX_POINTS || (n == 1 && lo != hi) || (n > 1 && lo == hi) {
                        return Err(bad(
                            &field("count"),
                            n.to_string(),
                            &format!("must be 2 to {MAX_POINTS} for lo < hi (1 only for lo = hi); both ends are included"),
                        ));
                    }
                    grid(lo, hi, n)
                }
                (None, Some(r), None) if sample.is_some() => {
                    let (lo, hi) = range(r)?;
                    if lo == hi {
                        return Err(bad(
                            &field("range"),
                            quadtail_model::file::num_list(r),
                            "a sampled range needs lo < hi (or give values = [x])",
                        ));
                    }
                    if integer {
                        return Err(bad(
                            &field("range"),
                            quadtail_model::file::num_list(r),
                            &format!("{} is an integer (a count) and cannot be sampled; give values = [..]", p.path),
                        ));
                    }
                    sampled = Some([lo, hi]);
                    Vec::new() // drawn below, with the other sampled parameters
                }
                (None, None, None) if sample.is_some() => {
                    return Err(c
                        .invalid(
                            &field("range"),
                            "(missing)",
                            "give range = [lo, hi] to sample it, or values = [..] (a grid)",
                        )
                        .to_string())
                }
                _ => {
                    return Err(c
                        .invalid(
                            &field("path"),
                            format!("\"{}\"", p.path),
                            "give either values = [..] or range = [lo, hi] with count = n (or, with a [sample] table, range = [lo, hi] alone)",
                        )
                        .to_string())
                }
            };
            for (j, &x) in values.iter().enumerate() {
                if !x.is_finite() {
                    return Err(bad(&field("values"), num(x), "must be finite"));
                }
                if integer && x.fract() != 0.0 {
                    return Err(bad(
                        &field("values"),
                        num(x),
                        &format!("{} is an integer (a count)", p.path),
                    ));
                }
                if values[..j].contains(&x) {
                    return Err(bad(
                        &field("values"),
                        num(x),
                        "listed twice (the design would run twice)",
                    ));
                }
            }
            parameters.push(Parameter {
                path: p.path.clone(),
                values,
                integer,
                sampled,
            });
        }
        // the factors: each grid parameter, and the draws at the first sampled one
        let mut factors = Vec::new();
        let mut factor_of = Vec::new();
        let mut sample_factor = None;
        for p in &parameters {
            match (p.sampled, sample_factor) {
                (None, _) => {
                    factor_of.push(factors.len());
                    factors.push(p.values.len());
                }
                (Some(_), Some(f)) => factor_of.push(f),
                (Some(_), None) => {
                    sample_factor = Some(factors.len());
                    factor_of.push(factors.len());
                    factors.push(sample.map_or(0, |s| s.count));
                }
            }
        }
        if let Some(s) = sample {
            if sample_factor.is_none() {
                return Err(bad(
                    "sample",
                    format!("method = \"{}\", count = {}", s.method.name(), s.count),
                    "no parameter to sample: give at least one [[parameter]] a range = [lo, hi] without count",
                ));
            }
            let dims = parameters.iter().filter(|p| p.sampled.is_some()).count();
            if s.method == Method::Sobol && dims > MAX_SOBOL_DIMS {
                return Err(bad(
                    "sample.method",
                    "\"sobol\"".into(),
                    &format!("{dims} sampled parameters; sobol draws at most {MAX_SOBOL_DIMS}"),
                ));
            }
            draw(&mut parameters, s)
                .map_err(|why| bad("sample.count", s.count.to_string(), &why))?;
        }
        let total = factors.iter().try_fold(1usize, |n, &f| {
            n.checked_mul(f).filter(|&n| n <= MAX_POINTS)
        });
        if total.is_none() {
            let sizes: Vec<String> = factors.iter().map(|f| f.to_string()).collect();
            return Err(bad(
                "parameter",
                format!("{} points", sizes.join(" × ")),
                &format!("at most {MAX_POINTS} points per space"),
            ));
        }
        Ok(Space {
            path: path.to_owned(),
            model_path,
            base,
            base_hash: hash16(&model_text),
            parameters,
            sample,
            factors,
            factor_of,
            experiments: named,
            prefixed: many,
        })
    }

    /// The experiment when the first is one of E1–E4.
    pub fn spec(&self) -> Option<RunSpec> {
        match &self.experiments[0].1 {
            Exp::Run(s) => Some(*s),
            Exp::Scenario { .. } => None,
        }
    }

    /// The number of points (≤ [`MAX_POINTS`]).
    pub fn len(&self) -> usize {
        self.factors.iter().product()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Every point in the canonical order (the first factor varies slowest:
    /// a grid parameter, or the draws of the sampled ones at the first of them).
    pub fn points(&self) -> Vec<Point> {
        (0..self.len())
            .map(|index| {
                let mut rest = index;
                let mut digit = vec![0; self.factors.len()];
                for (f, &n) in self.factors.iter().enumerate().rev() {
                    digit[f] = rest % n;
                    rest /= n;
                }
                let values: Vec<f64> = (self.parameters.iter().zip(&self.factor_of))
                    .map(|(p, &f)| p.values[digit[f]])
                    .collect();
                Point {
                    index,
                    id: self.point_id(&values),
                    values,
                }
            })
            .collect()
    }

    /// The id of a design: a hash of its `path=value` lines, so it depends on
    /// the parameters alone, not on the run order or the shard.
    pub fn point_id(&self, values: &[f64]) -> String {
        let text: String = self
            .parameters
            .iter()
            .zip(values)
            .map(|(p, v)| format!("{}={}\n", p.path, exact(*v)))
            .collect();
        hash16(&text)
    }

    /// What makes two runs the same sweep: the base model, the experiment and
    /// every parameter's values. Shards of one sweep share it.
    pub fn signature(&self) -> String {
        let line = |e: &Exp| match e {
            Exp::Run(s) => spec_line(s),
            Exp::Scenario { hash, scenario, .. } => format!(
                "scenario {} sha256={hash} mode={}",
                scenario.model.tail().kind(),
                scenario.mode
            ),
        };
        let experiments: String = if self.prefixed {
            (self.experiments.iter())
                .map(|(n, e)| format!("experiment {n} = {}\n", line(e)))
                .collect()
        } else {
            format!("experiment = {}\n", line(&self.experiments[0].1))
        };
        let mut t = format!(
            "# quadtail sweep (written by `quadtail sweep`; do not edit)\nbase_model_sha256 = {}\n{experiments}points = {}\n",
            self.base_hash,
            self.len()
        );
        for p in &self.parameters {
            match p.sampled {
                None => {
                    let v: Vec<String> = p.values.iter().map(|&x| exact(x)).collect();
                    t += &format!("parameter {} = {}\n", p.path, v.join(","));
                }
                // the draws follow from the range, the method and the seed; their
                // hash below catches a crate that would draw other points
                Some([lo, hi]) => {
                    t += &format!(
                        "parameter {} = sampled {},{}\n",
                        p.path,
                        exact(lo),
                        exact(hi)
                    )
                }
            }
        }
        if let Some(s) = &self.sample {
            let draws: String = (self.parameters.iter().filter(|p| p.sampled.is_some()))
                .flat_map(|p| p.values.iter().map(|&x| exact(x) + "\n"))
                .collect();
            t += &format!(
                "sample = {} count={} seed={} draws_sha256={}\n",
                s.method.name(),
                s.count,
                s.seed,
                hash16(&draws)
            );
        }
        t
    }

    /// The model-file text of a point: the base with the point's fields set.
    pub fn design_text(&self, values: &[f64]) -> String {
        let mut t = self.base.clone();
        for (p, &v) in self.parameters.iter().zip(values) {
            let new = if p.integer {
                toml::Value::Integer(v as i64)
            } else {
                toml::Value::Float(v)
            };
            if let Some(slot) = lookup_mut(&mut t, &p.path) {
                *slot = new;
            }
        }
        toml::to_string(&t).unwrap_or_default()
    }

    /// The CSV header of the rows.
    pub fn header(&self) -> String {
        let params: Vec<String> = self.parameters.iter().map(|p| p.path.clone()).collect();
        let prefixes: Vec<Option<String>> = (self.experiments.iter())
            .map(|(n, _)| self.prefixed.then(|| n.clone()))
            .collect();
        columns(&params, &prefixes).join(",")
    }

    /// A point as a self-contained [`Design`].
    pub fn design(&self, point: &Point) -> Design {
        let experiments = (self.experiments.iter())
            .map(|(n, e)| {
                let run = match e {
                    Exp::Run(spec) => DesignRun::Run(spec_line(spec)),
                    Exp::Scenario { path, text, .. } => DesignRun::Scenario {
                        path: path.clone(),
                        text: text.clone(),
                    },
                };
                (self.prefixed.then(|| n.clone()), run)
            })
            .collect();
        Design {
            index: point.index,
            id: point.id.clone(),
            parameters: (self.parameters.iter().zip(&point.values))
                .map(|(p, &v)| (p.path.clone(), v))
                .collect(),
            model: self.design_text(&point.values),
            experiments,
        }
    }

    /// Evaluates one point: its CSV row (no newline), the fields of
    /// [`Design::evaluate`] from the experiments parsed once. Never panics
    /// on a design.
    pub fn evaluate(&self, point: &Point) -> String {
        let text = self.design_text(&point.values);
        let label = PathBuf::from(format!("design {}", point.id));
        let rows = (self.experiments.iter())
            .map(|(n, e)| {
                let row = match e {
                    Exp::Run(spec) => evaluate_design(&text, &label, spec),
                    Exp::Scenario { scenario, .. } => evaluate_scenario(&text, &label, scenario),
                };
                (self.prefixed.then_some(n.as_str()), row)
            })
            .collect();
        let fields = row_fields(&point.id, &point.values, &text, rows);
        let cell = |f: Field| match f {
            Field::Text(s) => csv_field(&s),
            Field::Number(v) => v.map(exact).unwrap_or_default(),
        };
        fields.into_iter().map(cell).collect::<Vec<_>>().join(",")
    }
}

/// A run's line in a sweep's signature, `e2 pt angle_deg=40 duration=0.3
/// mode=exact` (then `integrator=rodas4` if not DOPRI5), read back by
/// [`spec_of_signature`].
fn spec_line(s: &RunSpec) -> String {
    let mut l = format!(
        "{} {} angle_deg={} duration={} mode={}",
        s.experiment.name(),
        s.variant.name(),
        exact(s.angle_deg),
        exact(s.duration),
        s.mode
    );
    // DOPRI5 adds nothing: the signatures of before the key stay valid
    if s.integrator != Integrator::Dopri5 {
        l += &format!(" integrator={}", s.integrator);
    }
    l
}

/// One design of a space, self-contained: what a worker of a distributed
/// sweep needs to evaluate it without the space file and the base model
/// (a scenario experiment's own `model = "…"` file excepted: it is read
/// again where the design runs). Serialised as JSON for Python.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Design {
    /// its index in the space's canonical order
    pub index: usize,
    pub id: String,
    /// `(path, value)` of each varied parameter, in the space's order
    pub parameters: Vec<(String, f64)>,
    /// the design's model-file text
    pub model: String,
    /// each experiment's column prefix (`None`: the only one, no prefix)
    /// and what it runs
    pub experiments: Vec<(Option<String>, DesignRun)>,
}

/// What a design is run through ([`Exp`], as text).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum DesignRun {
    /// one of E1–E4, as its signature line ([`spec_of_signature`])
    Run(String),
    /// a scenario file: its path (which anchors its `model = "…"`) and text
    Scenario { path: PathBuf, text: String },
}

/// One cell of a sweep row: text, or a number (`None`: empty).
#[derive(Clone, Debug, PartialEq)]
pub enum Field {
    Text(String),
    Number(Option<f64>),
}

/// The columns of a sweep's rows for these parameters and experiment
/// prefixes.
fn columns(parameters: &[String], prefixes: &[Option<String>]) -> Vec<String> {
    let mut h: Vec<String> = ["id", "status", "reason", "flags"]
        .map(String::from)
        .to_vec();
    h.extend(parameters.iter().cloned());
    for p in prefixes {
        match p {
            None => h.extend(METRICS.map(String::from)),
            Some(n) => h.extend(METRICS.map(|m| format!("{n}_{m}"))),
        }
    }
    h.extend(["engine", "model_sha256", "version"].map(String::from));
    h
}

impl Design {
    /// The names of [`Design::evaluate`]'s fields, as in `results.csv`.
    pub fn columns(&self) -> Vec<String> {
        let params: Vec<String> = self.parameters.iter().map(|(p, _)| p.clone()).collect();
        let prefixes: Vec<Option<String>> =
            self.experiments.iter().map(|(n, _)| n.clone()).collect();
        columns(&params, &prefixes)
    }

    /// Runs the design through its experiments: its row's fields, as the
    /// sweep writes them. Never panics; an experiment that cannot be read
    /// back makes the row `infeasible`.
    pub fn evaluate(&self) -> Vec<Field> {
        let label = PathBuf::from(format!("design {}", self.id));
        let run = |e: &DesignRun| -> Row {
            match e {
                DesignRun::Run(line) => match parse_spec(line) {
                    Ok(spec) => evaluate_design(&self.model, &label, &spec),
                    Err(e) => Row::infeasible(e),
                },
                DesignRun::Scenario { path, text } => match Scenario::parse(text, path) {
                    Ok(sc) => evaluate_scenario(&self.model, &label, &sc),
                    Err(e) => Row::infeasible(e.to_string()),
                },
            }
        };
        let rows = (self.experiments.iter())
            .map(|(n, e)| (n.as_deref(), run(e)))
            .collect();
        let values: Vec<f64> = self.parameters.iter().map(|(_, v)| *v).collect();
        row_fields(&self.id, &values, &self.model, rows)
    }
}

/// A design's row from its experiments' runs (prefix `None`: the only
/// experiment): its id, status, reason and flags, its parameter values, the
/// metrics, the engine, its model text's hash and the version.
fn row_fields(id: &str, values: &[f64], model: &str, rows: Vec<(Option<&str>, Row)>) -> Vec<Field> {
    let (row, metrics) = match rows.as_slice() {
        [] => (
            Row::infeasible("the design has no experiment".into()),
            vec![],
        ),
        [(None, r)] => {
            let m = r.metrics.to_vec();
            (rows.into_iter().next().expect("one row").1, m)
        }
        _ => {
            let named: Vec<(&str, Row)> = (rows.into_iter())
                .map(|(n, r)| (n.unwrap_or(""), r))
                .collect();
            combine(&named)
        }
    };
    let mut f = vec![
        Field::Text(id.to_owned()),
        Field::Text(row.status.to_string()),
        Field::Text(row.reason),
        Field::Text(row.flags.join("; ")),
    ];
    f.extend(values.iter().map(|&v| Field::Number(Some(v))));
    f.extend(metrics.into_iter().map(Field::Number));
    f.push(Field::Text(row.engine));
    f.push(Field::Text(hash16(model)));
    f.push(Field::Text(env!("CARGO_PKG_VERSION").to_string()));
    f
}

/// An experiment as a sweep folder's [`MARKER`] records it.
#[derive(Clone, Debug, PartialEq)]
pub enum Signed {
    Run(RunSpec),
    /// a scenario file: its tail, its text's hash and its base mode
    Scenario {
        tail: TailKind,
        hash: String,
        mode: BaseMode,
    },
}

impl Signed {
    pub fn tail(&self) -> TailKind {
        match self {
            Signed::Run(s) => s.variant.tail(),
            Signed::Scenario { tail, .. } => *tail,
        }
    }
}

/// The experiments a sweep folder's [`MARKER`] names (written by
/// [`Space::signature`]): `(None, e)` for a sweep of one experiment,
/// `(Some(name), e)` for each of several.
pub fn specs_of_signature(signature: &str) -> Result<Vec<(Option<String>, Signed)>, String> {
    let mut out = Vec::new();
    for l in signature.lines() {
        if let Some(line) = l.strip_prefix("experiment = ") {
            out.push((None, parse_signed(line)?));
        } else if let Some((name, line)) = l
            .strip_prefix("experiment ")
            .and_then(|r| r.split_once(" = "))
        {
            out.push((Some(name.to_string()), parse_signed(line)?));
        }
    }
    if out.is_empty() {
        return Err("no `experiment = ` line".into());
    }
    Ok(out)
}

/// The experiment of a sweep of one of E1–E4 (see [`specs_of_signature`]).
pub fn spec_of_signature(signature: &str) -> Result<RunSpec, String> {
    match specs_of_signature(signature)?.remove(0).1 {
        Signed::Run(s) => Ok(s),
        Signed::Scenario { .. } => Err("the sweep ran a scenario file, not one of E1–E4".into()),
    }
}

fn parse_signed(line: &str) -> Result<Signed, String> {
    let Some(rest) = line.strip_prefix("scenario ") else {
        return parse_spec(line).map(Signed::Run);
    };
    let bad = || format!("`{line}`: not of the form `scenario pendulum sha256=… mode=exact`");
    let words: Vec<&str> = rest.split_whitespace().collect();
    let &[t, h, m] = words.as_slice() else {
        return Err(bad());
    };
    Ok(Signed::Scenario {
        tail: t.parse().map_err(|_| bad())?,
        hash: h.strip_prefix("sha256=").ok_or_else(bad)?.to_string(),
        mode: m
            .strip_prefix("mode=")
            .ok_or_else(bad)?
            .parse()
            .map_err(|_| bad())?,
    })
}

fn parse_spec(line: &str) -> Result<RunSpec, String> {
    let bad = || {
        format!("`{line}`: not of the form `e2 pt angle_deg=40 duration=0.3 mode=exact` (then `integrator=rodas4` if not DOPRI5)")
    };
    let words: Vec<&str> = line.split_whitespace().collect();
    // DOPRI5's line has no integrator word (the folders of before it had none)
    let (fields, integrator) = match words.as_slice() {
        [head @ .., i] if words.len() == 6 => (head, Some(*i)),
        all => (all, None),
    };
    let &[e, v, a, d, m] = fields else {
        return Err(bad());
    };
    let integrator = match integrator {
        None => Integrator::Dopri5,
        Some(w) => value(w, "integrator=")
            .ok_or_else(bad)?
            .parse()
            .map_err(|_| bad())?,
    };
    fn value<'a>(w: &'a str, key: &str) -> Option<&'a str> {
        w.strip_prefix(key)
    }
    let variant = match v {
        "pt" => Variant::Pt,
        "r3" => Variant::R3,
        "r3d" => Variant::R3d,
        "usrt" => Variant::Usrt,
        _ => return Err(bad()),
    };
    let spec = RunSpec {
        experiment: e.parse().map_err(|_| bad())?,
        variant,
        mode: value(m, "mode=")
            .ok_or_else(bad)?
            .parse()
            .map_err(|_| bad())?,
        angle_deg: value(a, "angle_deg=")
            .ok_or_else(bad)?
            .parse()
            .map_err(|_| bad())?,
        duration: value(d, "duration=")
            .ok_or_else(bad)?
            .parse()
            .map_err(|_| bad())?,
        fixed_torso: false,
        integrator,
        cable: quadtail::control::CableLaw::Loose,
    };
    // the space file's limits, for a line written by hand (a design's)
    let angle = quadtail_model::file::limits::ANGLE_DEG;
    let (a, d) = (spec.angle_deg, spec.duration);
    if !(a >= angle.lo && a <= angle.hi && d > 0.0 && d <= 60.0) {
        return Err(format!(
            "`{line}`: angle_deg must be within [{}, {}], duration within (0, 60] s",
            angle.lo, angle.hi
        ));
    }
    Ok(spec)
}

/// The row of a design under several experiments: `ok` when every run is;
/// else `infeasible` when one cannot start, else `failed`; each reason and
/// flag named by its experiment, the metrics of the finished runs kept.
fn combine(rows: &[(&str, Row)]) -> (Row, Vec<Option<f64>>) {
    let status = if rows.iter().all(|(_, r)| r.status == "ok") {
        "ok"
    } else if rows.iter().any(|(_, r)| r.status == "infeasible") {
        "infeasible"
    } else {
        "failed"
    };
    let reasons: Vec<String> = (rows.iter())
        .filter(|(_, r)| !r.reason.is_empty())
        .map(|(n, r)| format!("{n}: {}", r.reason))
        .collect();
    let flags = (rows.iter())
        .flat_map(|(n, r)| r.flags.iter().map(move |f| format!("{n}: {f}")))
        .collect();
    let engine = rows
        .iter()
        .map(|(_, r)| r.engine.clone())
        .find(|e| !e.is_empty())
        .unwrap_or_default();
    let metrics = rows.iter().flat_map(|(_, r)| r.metrics).collect();
    (
        Row {
            status,
            reason: reasons.join("; "),
            flags,
            metrics: [None; 8],
            engine,
        },
        metrics,
    )
}

/// The engine a design runs on: the generated code (folded for a shipped
/// model file, parametric for one of a shipped topology), else the generic
/// code.
pub fn design_engine(
    model: Model,
    mode: BaseMode,
) -> Result<Box<dyn Engine + Send + Sync>, String> {
    match EngineKind::Generated.build(model.clone(), mode) {
        Ok(e) => Ok(e),
        Err(_) => EngineKind::Reference
            .build(model, mode)
            .map_err(|e| e.to_string()),
    }
}

/// Runs `spec` on the model-file text of one design, as the sweep does, on
/// [`design_engine`]. Never panics; a design that cannot start is
/// `infeasible`, a run that stops is `failed`.
pub fn evaluate_design(text: &str, label: &Path, spec: &RunSpec) -> Row {
    // Err: the design cannot even start (out of limits, unreachable pose…)
    let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        let file = ModelFile::parse(text, label).map_err(|e| e.to_string())?;
        let model = Model::new(file);
        let tail_mass = tail_mass(&model);
        let engine = design_engine(model, spec.mode)?;
        let r = run(spec, engine.as_ref())?;
        let power = peak_tail_power(&r, engine.as_ref());
        Ok::<Row, String>(Row::from_run(&r, tail_mass, power, engine.name()))
    }));
    match outcome {
        Ok(Ok(r)) => r,
        Ok(Err(reason)) => Row::infeasible(reason),
        Err(p) => {
            let msg = p
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            Row {
                status: "failed",
                reason: format!("internal error (panic): {msg}"),
                ..Row::default()
            }
        }
    }
}

/// One experiment table checked against the base model's tail; `f` names
/// its fields (`experiment.kind` or `experiment[1].kind`).
fn experiment_spec(
    e: &ExperimentToml,
    c: &Check,
    f: &dyn Fn(&str) -> String,
    tail: TailKind,
    model_path: &Path,
) -> Result<RunSpec, String> {
    let bad =
        |field: &str, value: String, reason: &str| c.invalid(field, value, reason).to_string();
    let Some(kind_name) = &e.kind else {
        return Err(bad(
            &f("kind"),
            "(missing)".into(),
            "give kind = \"e1\" … \"e4\", or scenario = \"FILE\"",
        ));
    };
    let kind = kind_name
        .parse::<Experiment>()
        .map_err(|why| bad(&f("kind"), format!("\"{kind_name}\""), &why))?;
    let variant = match (kind, tail) {
        (Experiment::E1 | Experiment::E2 | Experiment::E3, TailKind::Pendulum) => Variant::Pt,
        (_, TailKind::R3) => Variant::R3,
        (Experiment::E4, TailKind::Usrt) => Variant::Usrt,
        _ => {
            return Err(bad(
                &f("kind"),
                format!("\"{kind_name}\""),
                &format!(
                    "not defined for the {tail} tail of {} (E1–E3: pendulum or r3; E4: r3 or usrt)",
                    model_path.display()
                ),
            ))
        }
    };
    let angle_deg = match (kind, e.angle_deg) {
        (Experiment::E3, None) => 0.0,
        (Experiment::E3, Some(a)) => {
            return Err(bad(&f("angle_deg"), num(a), "e3 has no angle to choose"))
        }
        (_, None) => {
            return Err(bad(
                &f("angle_deg"),
                "(missing)".into(),
                "e1, e2 and e4 need an angle (degrees)",
            ))
        }
        (_, Some(a)) => {
            c.within(&f("angle_deg"), a, quadtail_model::file::limits::ANGLE_DEG)
                .map_err(|e| e.to_string())?;
            a
        }
    };
    let d = e.duration.unwrap_or(0.3);
    if !(d.is_finite() && d > 0.0 && d <= 60.0) {
        return Err(bad(&f("duration"), num(d), "must be within (0, 60] s"));
    }
    let integrator = match &e.integrator {
        None => Integrator::Dopri5,
        Some(name) => name
            .parse()
            .map_err(|why: String| bad(&f("integrator"), format!("\"{name}\""), &why))?,
    };
    Ok(RunSpec {
        experiment: kind,
        variant,
        mode: e.mode.unwrap_or_default(),
        angle_deg,
        duration: d,
        fixed_torso: false,
        integrator,
        cable: quadtail::control::CableLaw::Loose,
    })
}

/// A scenario-file experiment: the file read and checked, its tail the
/// base model's; the other experiment fields belong to the file.
fn scenario_exp(
    e: &ExperimentToml,
    file: &str,
    space: &Path,
    c: &Check,
    f: &dyn Fn(&str) -> String,
    tail: TailKind,
) -> Result<Exp, String> {
    let bad =
        |field: &str, value: String, reason: &str| c.invalid(field, value, reason).to_string();
    let value = format!("\"{file}\"");
    for (field, given) in [
        ("kind", e.kind.is_some()),
        ("angle_deg", e.angle_deg.is_some()),
        ("duration", e.duration.is_some()),
        ("mode", e.mode.is_some()),
        ("integrator", e.integrator.is_some()),
    ] {
        if given {
            return Err(bad(
                &f(field),
                "(given)".into(),
                &format!("a scenario experiment takes its {field} from the scenario file; give either scenario or kind"),
            ));
        }
    }
    let path = space.parent().unwrap_or(Path::new("")).join(file);
    let text =
        read_text(&path).map_err(|err| bad(&f("scenario"), value.clone(), &err.to_string()))?;
    let sc = Scenario::parse(&text, &path)
        .map_err(|err| bad(&f("scenario"), value.clone(), &err.to_string()))?;
    let own = sc.model.tail().kind();
    if own != tail {
        return Err(bad(
            &f("scenario"),
            value,
            &format!("the scenario is for the {own} tail, the space's model has the {tail} tail"),
        ));
    }
    Ok(Exp::Scenario {
        path,
        hash: hash16(&text),
        text,
        scenario: Box::new(sc),
    })
}

/// Runs a scenario file with the design's model in its place, as the
/// sweep runs an experiment (engine, rows and metrics alike); the tracking
/// error is left empty when the scenario holds its inputs constant.
pub fn evaluate_scenario(text: &str, label: &Path, scenario: &Scenario) -> Row {
    let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        let file = ModelFile::parse(text, label).map_err(|e| e.to_string())?;
        let mut sc = scenario.clone();
        sc.model = Model::new(file);
        let (own, new) = (&scenario.model, &sc.model);
        if (own.n(), own.n_inputs()) != (new.n(), new.n_inputs()) {
            // its initial tail angles, inputs and plan are sized for its own model
            return Err(format!(
                "the design has {} tail coordinates and {} inputs, the scenario {} is written for {} and {}",
                new.n() - 6,
                new.n_inputs(),
                label.display(),
                own.n() - 6,
                own.n_inputs()
            ));
        }
        let tail_mass = tail_mass(&sc.model);
        let engine = design_engine(sc.model.clone(), sc.mode)?;
        let e = engine.as_ref();
        let run = sc.start(e)?.run();
        if let Some(f) = run.failure {
            return Ok(Row {
                status: "failed",
                reason: format!("the run stopped {f}"),
                engine: e.name().to_owned(),
                ..Row::default()
            });
        }
        let (tr, inputs) = (&run.trajectory, &run.inputs);
        let track = sc.track.as_ref().map(|track| {
            use quadtail::control::Target;
            (tr.t.iter().zip(&tr.q))
                .flat_map(|(&t, q)| {
                    let d = track.at(t);
                    (0..d.len())
                        .map(move |k| (d[k] - q[6 + k]).abs())
                        .collect::<Vec<_>>()
                })
                .fold(0.0, f64::max)
                .to_degrees()
        });
        let (first, last) = (&tr.q[0], &tr.q[tr.q.len() - 1]);
        let net: Vec<f64> = (3..6).map(|k| (last[k] - first[k]).to_degrees()).collect();
        let mag = net.iter().map(|x| x * x).sum::<f64>().sqrt();
        let peak = inputs
            .iter()
            .flat_map(|u| u[12..].iter().map(|x| x.abs()))
            .fold(0.0, f64::max);
        let power = peak_power(&tr.q, &tr.qd, inputs, e);
        let tails: Vec<_> = tr.q.iter().map(|q| sc.model.tail_points(q)).collect();
        Ok::<Row, String>(Row {
            status: "ok",
            reason: String::new(),
            flags: crate::experiments::contact_flags(&sc.model, tr, &tails),
            metrics: [
                Some(net[0]),
                Some(net[1]),
                Some(net[2]),
                track,
                Some(tail_mass),
                Some(mag / tail_mass),
                Some(peak),
                Some(power),
            ],
            engine: e.name().to_owned(),
        })
    }));
    match outcome {
        Ok(Ok(r)) => r,
        Ok(Err(reason)) => Row::infeasible(reason),
        Err(p) => Row {
            status: "failed",
            reason: format!("internal error (panic): {}", panic_text(&*p)),
            ..Row::default()
        },
    }
}

fn panic_text(p: &(dyn std::any::Any + Send)) -> String {
    p.downcast_ref::<String>()
        .cloned()
        .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
        .unwrap_or_default()
}

/// The significant digits a drawn value keeps: short in the CSV and in a
/// model file, and far below any tolerance a design could have.
const DRAW_DIGITS: usize = 6;

/// Fills the values of the sampled parameters with `s.count` joint draws
/// in their ranges; Err when two draws round to one design.
fn draw(parameters: &mut [Parameter], s: Sample) -> Result<(), String> {
    use rand::seq::SliceRandom;
    use rand::{RngExt, SeedableRng};
    let n = s.count;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(s.seed);
    let mut dim = 0u32;
    for p in parameters.iter_mut() {
        let Some([lo, hi]) = p.sampled else { continue };
        let unit: Vec<f64> = match s.method {
            Method::Lhs => {
                let mut strata: Vec<usize> = (0..n).collect();
                strata.shuffle(&mut rng);
                strata
                    .iter()
                    .map(|&k| (k as f64 + rng.random::<f64>()) / n as f64)
                    .collect()
            }
            Method::Sobol => (0..n as u32)
                .map(|i| f64::from(sobol_burley::sample(i, dim, s.seed as u32)))
                .collect(),
        };
        dim += 1;
        p.values = unit
            .iter()
            .map(|&u| {
                let x = lo + (hi - lo) * u;
                let x: f64 = format!("{:.*e}", DRAW_DIGITS - 1, x).parse().unwrap_or(x);
                x.clamp(lo, hi)
            })
            .collect();
    }
    let mut seen = std::collections::HashSet::new();
    for i in 0..n {
        let key: Vec<u64> = (parameters.iter().filter(|p| p.sampled.is_some()))
            .map(|p| p.values[i].to_bits())
            .collect();
        if !seen.insert(key) {
            return Err(format!(
                "draw {i} repeats an earlier design once rounded to {DRAW_DIGITS} significant digits; draw fewer points or widen the ranges"
            ));
        }
    }
    Ok(())
}

/// The linspace of a range, both ends exact.
fn grid(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    if n == 1 {
        return vec![lo];
    }
    (0..n)
        .map(|i| {
            if i == n - 1 {
                hi
            } else {
                lo + (hi - lo) * i as f64 / (n - 1) as f64
            }
        })
        .collect()
}

fn lookup<'a>(t: &'a toml::Table, path: &str) -> Option<&'a toml::Value> {
    let mut parts = path.split('.');
    let mut v = t.get(parts.next()?)?;
    for p in parts {
        v = match v {
            toml::Value::Table(t) => t.get(p)?,
            toml::Value::Array(a) => a.get(p.parse::<usize>().ok()?)?,
            _ => return None,
        };
    }
    Some(v)
}

fn lookup_mut<'a>(t: &'a mut toml::Table, path: &str) -> Option<&'a mut toml::Value> {
    let mut parts = path.split('.');
    let mut v = t.get_mut(parts.next()?)?;
    for p in parts {
        v = match v {
            toml::Value::Table(t) => t.get_mut(p)?,
            toml::Value::Array(a) => a.get_mut(p.parse::<usize>().ok()?)?,
            _ => return None,
        };
    }
    Some(v)
}

/// The tail's mass (kg): its links' bodies at the initial pose.
pub fn tail_mass(model: &Model) -> f64 {
    let q = model.initial_q(&vec![0.0; model.n() - 6]);
    let z = vec![0.0; model.n()];
    let k = model.kinematics(&q, &z, &z);
    k.tail
        .bodies
        .iter()
        .map(|b| match b {
            quadtail_model::body::Body::Rigid(r) => r.mass,
            quadtail_model::body::Body::Bar(b) => b.mass,
        })
        .sum()
}

/// The largest |u| of any tail input over the samples (N·m or N, the
/// tail's own inputs: PT τ_ta, τ_tb; R3 τ_α, T_β; USRT cable tensions).
pub fn peak_tail_input(r: &RunResult) -> f64 {
    r.inputs
        .iter()
        .flat_map(|u| u[12..].iter().map(|x| x.abs()))
        .fold(0.0, f64::max)
}

/// The largest |power| of the tail inputs over the samples (W):
/// `Σ_j u_j·(A_j · q̇)` over the tail's columns j of the actuation matrix.
pub fn peak_tail_power(r: &RunResult, engine: &dyn quadtail::engine::Engine) -> f64 {
    peak_power(&r.q, &r.qd, &r.inputs, engine)
}

fn peak_power(
    q: &[Vec<f64>],
    qd: &[Vec<f64>],
    inputs: &[Vec<f64>],
    engine: &dyn quadtail::engine::Engine,
) -> f64 {
    (q.iter().zip(qd).zip(inputs))
        .map(|((q, qd), u)| {
            let a = engine.actuation(q);
            let qd = nalgebra::DVector::from_column_slice(qd);
            (12..u.len())
                .map(|j| u[j] * a.column(j).dot(&qd))
                .sum::<f64>()
                .abs()
        })
        .fold(0.0, f64::max)
}

/// A CSV field, quoted when it holds a comma, a quote or a line break.
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\"").replace(['\n', '\r'], " "))
    } else {
        s.to_string()
    }
}

/// One design's outcome: the columns after its parameters.
#[derive(Clone, Debug, Default)]
pub struct Row {
    /// `ok`, `infeasible` or `failed`
    pub status: &'static str,
    pub reason: String,
    pub flags: Vec<String>,
    /// In the order of [`METRICS`]; `None` unless `ok`.
    pub metrics: [Option<f64>; 8],
    pub engine: String,
}

/// The metric columns of a row, in order.
pub const METRICS: [&str; 8] = [
    "net_phi_x_deg",
    "net_phi_y_deg",
    "net_phi_z_deg",
    "max_tracking_error_deg",
    "tail_mass_kg",
    "net_rotation_per_kg_deg",
    "peak_tail_input",
    "peak_tail_power_w",
];

impl Row {
    fn infeasible(reason: String) -> Row {
        Row {
            status: "infeasible",
            reason,
            ..Row::default()
        }
    }

    fn from_run(r: &RunResult, tail_mass: f64, power: f64, engine: &str) -> Row {
        let engine = engine.to_owned();
        if let Some(f) = &r.failure {
            // metrics of a partial run would rank a design that did not finish
            return Row {
                status: "failed",
                reason: format!("the run stopped {f}"),
                flags: r.flags.clone(),
                engine,
                ..Row::default()
            };
        }
        let net = [r.net_deg(3), r.net_deg(4), r.net_deg(5)];
        let mag = net.iter().map(|x| x * x).sum::<f64>().sqrt();
        let track = r.max_tracking_error_deg().into_iter().fold(0.0, f64::max);
        Row {
            status: "ok",
            reason: String::new(),
            flags: r.flags.clone(),
            metrics: [
                Some(net[0]),
                Some(net[1]),
                Some(net[2]),
                Some(track),
                Some(tail_mass),
                Some(mag / tail_mass),
                Some(peak_tail_input(r)),
                Some(power),
            ],
            engine,
        }
    }
}

/// What a sweep (or a merge) did.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Summary {
    /// points of the space
    pub points: usize,
    /// points of this shard
    pub in_shard: usize,
    /// computed in this run
    pub computed: usize,
    /// found complete in the folder and skipped
    pub skipped: usize,
    /// rows in results.csv, by status
    pub ok: usize,
    pub infeasible: usize,
    pub failed: usize,
    pub rows: usize,
}

impl Summary {
    /// `N rows (a ok, b infeasible, c failed)`
    pub fn tally(&self) -> String {
        format!(
            "{} rows ({} ok, {} infeasible, {} failed)",
            self.rows, self.ok, self.infeasible, self.failed
        )
    }
}

/// Makes `dir` a sweep folder of `signature`: a new or empty folder gets the
/// marker; a folder with the same marker is resumed; anything else is refused,
/// so a sweep never writes among a user's own files.
fn claim(dir: &Path, signature: &str, what: &str) -> Result<(), String> {
    if let Some(e) = quadtail_model::file::folder_problem(dir, what) {
        return Err(e);
    }
    let marker = dir.join(MARKER);
    if dir.is_dir() {
        match std::fs::read_to_string(&marker) {
            Ok(s) if s == signature => return Ok(()),
            Ok(_) => {
                return Err(format!(
                    "{}: holds another sweep (its {MARKER} names another model, experiment or parameters); give another {what}",
                    dir.display()
                ))
            }
            Err(_) => {
                let empty = std::fs::read_dir(dir)
                    .map_err(|e| format!("{}: cannot read: {e}", dir.display()))?
                    .next()
                    .is_none();
                if !empty {
                    return Err(format!(
                        "{}: is neither empty nor a sweep folder (no {MARKER}); give a new or empty folder ({what})",
                        dir.display()
                    ));
                }
            }
        }
    }
    std::fs::create_dir_all(dir.join("rows"))
        .map_err(|e| format!("{}: cannot create the folder: {e}", dir.display()))?;
    write_atomic(&marker, signature.as_bytes())
        .map_err(|e| format!("{}: cannot write: {e}", marker.display()))
}

/// A row file's row if it is complete and belongs to `id` under `header`.
fn read_row(path: &Path, header: &str, id: &str) -> Option<String> {
    let text = std::fs::read_to_string(path).ok()?;
    let mut lines = text.lines();
    (lines.next()? == header).then_some(())?;
    let row = lines.next()?;
    (row.split(',').next()? == id).then(|| row.to_string())
}

/// Runs the points of `shard` not yet complete in `dir`, on `jobs` threads
/// (all cores when `None`), then writes `dir/results.csv`. `done` is
/// called after each point computed.
pub fn sweep(
    space: &Space,
    dir: &Path,
    shard: Shard,
    jobs: Option<usize>,
    done: &(dyn Fn(&Point) + Sync),
) -> Result<Summary, String> {
    let signature = space.signature();
    claim(dir, &signature, "--out")?;
    let header = space.header();
    let rows = dir.join("rows");
    let mine: Vec<Point> = space
        .points()
        .into_iter()
        .filter(|p| shard.contains(p.index))
        .collect();
    let todo: Vec<&Point> = mine
        .iter()
        .filter(|p| read_row(&rows.join(format!("{}.csv", p.id)), &header, &p.id).is_none())
        .collect();
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(j) = jobs {
        pool = pool.num_threads(j);
    }
    let pool = pool
        .build()
        .map_err(|e| format!("cannot start the worker threads: {e}"))?;
    let computed = AtomicUsize::new(0);
    pool.install(|| {
        // one design per task: designs differ in cost up to 50× (the reference
        // engine against the generated code), and rayon's default pieces left a
        // core idle (R3 example at --jobs 2: 1.5× --jobs 1, now 2.0×)
        todo.par_iter().with_max_len(1).try_for_each(|p| {
            let row = space.evaluate(p);
            let path = rows.join(format!("{}.csv", p.id));
            write_atomic(&path, format!("{header}\n{row}\n").as_bytes())
                .map_err(|e| format!("{}: cannot write: {e}", path.display()))?;
            computed.fetch_add(1, Ordering::Relaxed);
            done(p);
            Ok::<(), String>(())
        })
    })?;
    let mut s = write_results(dir, &header)?;
    s.points = space.len();
    s.in_shard = mine.len();
    s.computed = computed.into_inner();
    s.skipped = mine.len() - todo.len();
    Ok(s)
}

/// `dir/results.csv` from every row in `dir/rows`, sorted by id.
fn write_results(dir: &Path, header: &str) -> Result<Summary, String> {
    let rows_dir = dir.join("rows");
    let mut rows = Vec::new();
    for e in std::fs::read_dir(&rows_dir)
        .map_err(|e| format!("{}: cannot read: {e}", rows_dir.display()))?
    {
        let e = e.map_err(|e| format!("{}: cannot read: {e}", rows_dir.display()))?;
        let name = e.file_name().to_string_lossy().into_owned();
        let Some(id) = name.strip_suffix(".csv") else {
            continue;
        };
        if let Some(r) = read_row(&e.path(), header, id) {
            rows.push((id.to_string(), r));
        }
    }
    rows.sort();
    let mut s = Summary::default();
    let mut text = format!("{header}\n");
    for (_, r) in &rows {
        match r.split(',').nth(1) {
            Some("ok") => s.ok += 1,
            Some("infeasible") => s.infeasible += 1,
            _ => s.failed += 1,
        }
        text += r;
        text.push('\n');
    }
    s.rows = rows.len();
    let path = dir.join("results.csv");
    write_atomic(&path, text.as_bytes())
        .map_err(|e| format!("{}: cannot write: {e}", path.display()))?;
    Ok(s)
}

/// Merges the rows of shard folders (`sweep --out` of one sweep) into `out`
/// and writes its `results.csv`. The same id with different rows is an error.
pub fn merge(inputs: &[PathBuf], out: &Path) -> Result<Summary, String> {
    let first = inputs.first().ok_or("give at least one folder to merge")?;
    let read_sig = |d: &Path| {
        std::fs::read_to_string(d.join(MARKER))
            .map_err(|e| format!("{}: not a sweep folder ({MARKER}: {e})", d.display()))
    };
    let signature = read_sig(first)?;
    for d in &inputs[1..] {
        if read_sig(d)? != signature {
            return Err(format!(
                "{}: holds another sweep than {} (their {MARKER} differ)",
                d.display(),
                first.display()
            ));
        }
    }
    let points: usize = signature
        .lines()
        .find_map(|l| l.strip_prefix("points = "))
        .and_then(|n| n.parse().ok())
        .ok_or_else(|| format!("{}: {MARKER} has no `points = ` line", first.display()))?;
    claim(out, &signature, "--out")?;
    let mut header: Option<String> = None;
    for d in inputs {
        if quadtail_model::file::same_file(d, out) {
            continue;
        }
        let rows = d.join("rows");
        let list = std::fs::read_dir(&rows)
            .map_err(|e| format!("{}: cannot read: {e}", rows.display()))?;
        for e in list {
            let e = e.map_err(|e| format!("{}: cannot read: {e}", rows.display()))?;
            let name = e.file_name().to_string_lossy().into_owned();
            if !name.ends_with(".csv") || name.starts_with('.') {
                continue;
            }
            let text = std::fs::read_to_string(e.path())
                .map_err(|err| format!("{}: cannot read: {err}", e.path().display()))?;
            let h = text.lines().next().unwrap_or("").to_string();
            match &header {
                None => header = Some(h),
                Some(x) if *x != h => {
                    return Err(format!(
                        "{}: another CSV header than the other rows (another program version?)",
                        e.path().display()
                    ))
                }
                _ => {}
            }
            let target = out.join("rows").join(&name);
            match std::fs::read_to_string(&target) {
                Ok(t) if t == text => {}
                Ok(_) => {
                    return Err(format!(
                        "{}: differs from {} for the same design",
                        e.path().display(),
                        target.display()
                    ))
                }
                Err(_) => write_atomic(&target, text.as_bytes())
                    .map_err(|e| format!("{}: cannot write: {e}", target.display()))?,
            }
        }
    }
    let header = match header {
        Some(h) => h,
        None => std::fs::read_dir(out.join("rows"))
            .ok()
            .and_then(|mut d| d.next())
            .and_then(|e| e.ok())
            .and_then(|e| std::fs::read_to_string(e.path()).ok())
            .and_then(|t| t.lines().next().map(String::from))
            .unwrap_or_default(),
    };
    let mut s = write_results(out, &header)?;
    s.points = points;
    Ok(s)
}
