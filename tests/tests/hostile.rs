//! Hostile input, generated: the shipped model and scenario files with a
//! few lines changed, and command lines built from the CLI's own flags and
//! hostile values, through the command line in-process
//! ([`quadtail_cli::main_with`]). Every case must end in a result whose
//! numbers are all finite or in a one-line error, exit code 0, 1 or 2 — no
//! panic (proptest reports one as a failing case), no NaN printed.
//!
//! A fixed seed and about 12 000 cases under `cargo test`; the long run is
//! `cargo test --release -p quadtail-tests --test hostile -- --ignored`
//! (10⁶ cases, about 6 minutes, its counts printed).

use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed, TestCaseError, TestRunner};
use quadtail::scenario::Scenario;
use quadtail::sim::{sample_times, simulate, Constant};
use quadtail_model::file::builtin;
use std::cell::RefCell;
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::sync::{Mutex, Once};
use std::thread::ThreadId;
use std::time::{Duration, Instant};

/// A case that runs longer than this is a hang: the watchdog prints it and
/// aborts the test binary (proptest cannot stop a case that never returns).
const HANG: Duration = Duration::from_secs(60);

/// The case each test thread is running, since when.
static RUNNING: Mutex<Option<HashMap<ThreadId, (Instant, String)>>> = Mutex::new(None);

/// Marks the start of a case on this thread, for the watchdog.
fn watch(case: impl FnOnce() -> String) {
    static START: Once = Once::new();
    START.call_once(|| {
        std::thread::spawn(|| loop {
            std::thread::sleep(Duration::from_secs(1));
            let running = RUNNING.lock().unwrap();
            for (t, c) in running.iter().flat_map(|m| m.values()) {
                if t.elapsed() > HANG {
                    eprintln!("a case ran longer than {HANG:?} (a hang):\n{c}");
                    std::process::abort();
                }
            }
        });
    });
    let id = std::thread::current().id();
    let case = case();
    RUNNING
        .lock()
        .unwrap()
        .get_or_insert_with(HashMap::new)
        .insert(id, (Instant::now(), case));
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// A folder of this test run's own.
fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("quadtail-hostile-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Values a careless or hostile user writes in place of a value.
const HOSTILE: &[&str] = &[
    "0",
    "-0.0",
    "-1",
    "1",
    "2",
    "7",
    "1e300",
    "-1e300",
    "1e-300",
    "5e-324",
    "nan",
    "inf",
    "-inf",
    "1e308",
    "1.7976931348623157e308",
    "9223372036854775807",
    "-9223372036854775808",
    "18446744073709551616",
    "1000",
    "100000",
    "1e6",
    "1e7",
    "1e-9",
    "3.14159265358979",
    "180.0",
    "720.5",
    "\"x\"",
    "\"\"",
    "\"static\"",
    "\"pendulum\"",
    "\"r3\"",
    "\"usrt\"",
    "\"lib\"",
    "\"math\"",
    "\"fn\"",
    "\"paper\"",
    "\"sine\"",
    "\"cubic\"",
    "true",
    "[]",
    "[1.0]",
    "[0.0, 0.0, 0.0, 0.0]",
    "[1e300, 0, 0]",
    "[nan, 0, 0]",
    "[0, 0, 0]",
    "[1, 2, 3, 4, 5, 6]",
    "[\"a\"]",
    "{}",
    "{ a = 1 }",
    "1979-05-27",
    "[[1]]",
    "\"../models/usrt.toml\"",
    "\"/dev/zero\"",
    "\"/nonexistent.toml\"",
];

/// Scale factors of a number already in the file: near-valid files reach
/// the dynamics instead of the first check.
const SCALES: &[f64] = &[
    -1.0, 0.0, 1e-7, 1e-3, 0.5, 0.9, 1.1, 2.0, 10.0, 1e3, 1e7, 1e12,
];

/// Scale factors that mostly keep a file valid, to reach the dynamics.
const MILD: &[f64] = &[0.5, 0.8, 0.95, 1.05, 1.25, 2.0];

/// One change to a file's lines.
#[derive(Clone, Debug)]
enum Edit {
    /// The value of the key line `line` (modulo the key lines) becomes `value`.
    Value {
        line: usize,
        value: String,
    },
    /// One number of the key line scaled (or replaced by `raw` bits).
    Number {
        line: usize,
        index: usize,
        scale: f64,
        raw: Option<f64>,
    },
    Delete {
        line: usize,
    },
    Duplicate {
        line: usize,
    },
    /// A new line `key = value` after `line`.
    Insert {
        line: usize,
        key: String,
        value: String,
    },
}

fn edit() -> impl Strategy<Value = Edit> {
    let value = prop_oneof![
        3 => prop::sample::select(HOSTILE).prop_map(str::to_owned),
        1 => any::<f64>().prop_map(|x| format!("{x:?}")),
        1 => any::<i64>().prop_map(|x| x.to_string()),
        1 => prop::collection::vec(prop::sample::select(HOSTILE), 0..14)
            .prop_map(|v| format!("[{}]", v.join(", "))),
    ];
    let key = prop::sample::select(
        &[
            "name", "kind", "joints", "segments", "mass", "length", "tail", "model", "duration",
            "sample", "rtol", "legs", "cables", "shape", "period", "over", "to_deg", "x",
        ][..],
    )
    .prop_map(str::to_owned);
    prop_oneof![
        4 => (any::<usize>(), value.clone()).prop_map(|(line, value)| Edit::Value { line, value }),
        8 => (
            any::<usize>(),
            any::<usize>(),
            prop_oneof![3 => prop::sample::select(MILD), 1 => prop::sample::select(SCALES)],
            prop::option::weighted(0.2, any::<f64>()),
        )
            .prop_map(|(line, index, scale, raw)| Edit::Number { line, index, scale, raw }),
        1 => any::<usize>().prop_map(|line| Edit::Delete { line }),
        1 => any::<usize>().prop_map(|line| Edit::Duplicate { line }),
        1 => (any::<usize>(), key, value).prop_map(|(line, key, value)| Edit::Insert { line, key, value }),
    ]
}

/// `text` with the edits made, in order.
fn apply(text: &str, edits: &[Edit]) -> String {
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    for e in edits {
        let keyed: Vec<usize> = (0..lines.len())
            .filter(|&i| {
                let l = lines[i].trim_start();
                !l.starts_with('#') && !l.starts_with('[') && l.contains('=')
            })
            .collect();
        match e {
            Edit::Value { line, value } if !keyed.is_empty() => {
                let i = keyed[line % keyed.len()];
                let key = lines[i].split('=').next().unwrap().to_owned();
                lines[i] = format!("{key}= {value}");
            }
            Edit::Number {
                line,
                index,
                scale,
                raw,
            } if !keyed.is_empty() => {
                let i = keyed[line % keyed.len()];
                lines[i] = scale_number(&lines[i], *index, *scale, *raw);
            }
            Edit::Delete { line } if !lines.is_empty() => {
                lines.remove(line % lines.len());
            }
            Edit::Duplicate { line } if !lines.is_empty() => {
                let l = lines[line % lines.len()].clone();
                lines.insert(line % lines.len(), l);
            }
            Edit::Insert { line, key, value } => {
                let at = line % (lines.len() + 1);
                lines.insert(at, format!("{key} = {value}"));
            }
            _ => {}
        }
    }
    lines.join("\n") + "\n"
}

/// The `index`-th number after the `=` of `line` (modulo their count) times
/// `scale`, or `raw` in its place.
fn scale_number(line: &str, index: usize, scale: f64, raw: Option<f64>) -> String {
    let Some((key, rest)) = line.split_once('=') else {
        return line.to_owned();
    };
    let value = rest.split('#').next().unwrap_or("");
    let is_num = |c: char| c.is_ascii_digit() || "+-.eE".contains(c);
    let mut spans = Vec::new();
    let mut start = None;
    for (i, c) in value.char_indices().chain([(value.len(), ' ')]) {
        match (start, is_num(c)) {
            (None, true) => start = Some(i),
            (Some(s), false) => {
                if value[s..i].parse::<f64>().is_ok() {
                    spans.push(s..i);
                }
                start = None;
            }
            _ => {}
        }
    }
    if spans.is_empty() {
        return line.to_owned();
    }
    let r = spans[index % spans.len()].clone();
    let x: f64 = value[r.clone()].parse().unwrap();
    let y = raw.unwrap_or(x * scale);
    // TOML spells the non-finite floats its own way
    let lit = if y.is_nan() {
        "nan".to_owned()
    } else if y.is_infinite() {
        if y > 0.0 { "inf" } else { "-inf" }.to_owned()
    } else {
        format!("{y:?}")
    };
    format!("{key}={}{lit}{}", &value[..r.start], &value[r.end..])
}

/// What one command line did: its exit code, stdout and stderr.
struct Run {
    code: i32,
    out: String,
    err: String,
}

fn cli(args: &[&str]) -> Run {
    let (mut out, mut err) = (Vec::new(), Vec::new());
    let code = quadtail_cli::main_with(
        std::iter::once("quadtail").chain(args.iter().copied()),
        &mut out,
        &mut err,
    );
    Run {
        code,
        out: String::from_utf8_lossy(&out).into(),
        err: String::from_utf8_lossy(&err).into(),
    }
}

/// The properties every command line keeps, whatever it was given.
fn check_run(args: &[&str], r: &Run) -> Result<(), TestCaseError> {
    let ctx = || {
        format!(
            "quadtail {}\nstdout: {}\nstderr: {}",
            args.join(" "),
            r.out,
            r.err
        )
    };
    match r.code {
        0 => {
            prop_assert!(r.err.is_empty(), "{}", ctx());
            if let Ok(v) = serde_json::from_str::<serde_json::Value>(&r.out) {
                prop_assert!(all_numbers(&v), "a null (NaN) in the JSON: {}", ctx());
            }
            let lower = r.out.to_lowercase();
            prop_assert!(
                !lower.contains("nan") && !lower.contains("inf,") && !lower.contains(" inf"),
                "NaN or inf printed: {}",
                ctx()
            );
        }
        1 => {
            prop_assert!(
                r.err.starts_with("error: ") && r.err.ends_with('\n') && r.err.lines().count() == 1,
                "not a one-line error: {}",
                ctx()
            );
            prop_assert!(!r.err.contains("panicked"), "{}", ctx());
            // a long number in an error is one the user typed, not one printed
            let given = args.join(" ");
            prop_assert!(
                long_numbers(&r.err).all(|n| given.contains(n)),
                "a number echoed with its hundreds of digits: {}",
                ctx()
            );
        }
        2 => prop_assert!(!r.err.is_empty(), "a usage error says what: {}", ctx()),
        c => prop_assert!(false, "exit code {c}: {}", ctx()),
    }
    Ok(())
}

/// Runs of 25 or more digits (with their decimal point).
fn long_numbers(s: &str) -> impl Iterator<Item = &str> {
    s.split(|c: char| !(c.is_ascii_digit() || c == '.'))
        .filter(|w| w.chars().filter(char::is_ascii_digit).count() >= 25)
}

fn all_numbers(v: &serde_json::Value) -> bool {
    match v {
        serde_json::Value::Null => false,
        serde_json::Value::Array(a) => a.iter().all(all_numbers),
        serde_json::Value::Object(o) => o.values().all(all_numbers),
        _ => true,
    }
}

/// Outcomes by kind, for the long run's report.
#[derive(Default)]
struct Tally(BTreeMap<String, usize>);

impl Tally {
    fn add(&mut self, what: &str, r: &Run) {
        let kind = match r.code {
            0 => "ok".to_owned(),
            1 => {
                // the error's kind: its words after the file name, up to the value
                let e = r.err.trim_start_matches("error: ");
                let e = e.split_once(": ").map_or(e, |(_, rest)| rest);
                let head: String = e
                    .split([':', '=', '('])
                    .next()
                    .unwrap_or("")
                    .chars()
                    .take(40)
                    .collect();
                format!("error: {}", head.trim())
            }
            c => format!("exit {c}"),
        };
        *self.0.entry(format!("{what} {kind}")).or_default() += 1;
    }
    fn print(&self, title: &str) {
        let total: usize = self.0.values().sum();
        eprintln!("{title}: {total} command lines");
        let mut v: Vec<_> = self.0.iter().collect();
        v.sort_by(|a, b| b.1.cmp(a.1));
        for (k, n) in v.iter().take(40) {
            eprintln!("  {n:>8}  {k}");
        }
    }
}

fn config(cases: u32) -> Config {
    Config {
        cases,
        rng_seed: RngSeed::Fixed(0x5eed_0023),
        failure_persistence: None,
        max_shrink_iters: 2_000,
        ..Config::default()
    }
}

const MODELS: [(&str, &str); 3] = [
    ("pendulum", builtin::PENDULUM),
    ("r3", builtin::R3),
    ("usrt", builtin::USRT),
];

/// Mutated model files through `statics` and `dynamics`, on either engine.
fn model_files(cases: u32) -> Tally {
    let dir = scratch("models");
    let tally = RefCell::new(Tally::default());
    let strategy = (
        0..MODELS.len(),
        prop::collection::vec(edit(), 1..4),
        prop::bool::ANY,
    );
    TestRunner::new(config(cases))
        .run(&strategy, |(m, edits, reference)| {
            let text = apply(MODELS[m].1, &edits);
            watch(|| format!("model file, reference = {reference}:\n{text}"));
            let path = dir.join("model.toml");
            std::fs::write(&path, &text).unwrap();
            let p = path.to_str().unwrap();
            let engine = if reference { "reference" } else { "generated" };
            for cmd in ["statics", "dynamics"] {
                let args = [cmd, "--model", p, "--json", "--engine", engine];
                let r = cli(&args);
                check_run(&args, &r)?;
                if r.code == 1 && r.err.contains("model.toml") {
                    prop_assert!(r.err.starts_with(&format!("error: {p}: ")), "{}", r.err);
                }
                tally.borrow_mut().add(cmd, &r);
            }
            Ok(())
        })
        .unwrap();
    tally.into_inner()
}

const SCENARIOS: [&str; 5] = [
    "pendulum-yaw.toml",
    "pendulum-track.toml",
    "r3-roll.toml",
    "usrt-cables.toml",
    "usrt-track.toml",
];

/// Mutated scenario files: parsed, their inputs resolved, and the first
/// samples of the run integrated (the whole run is `simulate`'s, below).
fn scenario_files(cases: u32) -> Tally {
    let texts: Vec<(PathBuf, String)> = SCENARIOS
        .iter()
        .map(|s| {
            let p = root().join("scenarios").join(s);
            let t = std::fs::read_to_string(&p).unwrap();
            (p, t)
        })
        .collect();
    let tally = RefCell::new(Tally::default());
    let strategy = (0..texts.len(), prop::collection::vec(edit(), 1..4));
    TestRunner::new(config(cases))
        .run(&strategy, |(s, edits)| {
            let (path, text) = &texts[s];
            let text = apply(text, &edits);
            watch(|| format!("scenario file {}:\n{text}", path.display()));
            let r = match Scenario::parse(&text, path) {
                Err(e) => {
                    let msg = e.to_string();
                    prop_assert!(
                        msg.starts_with(&format!("{}: ", path.display()))
                            && msg.lines().count() == 1,
                        "{msg}\n{text}"
                    );
                    Run {
                        code: 1,
                        out: String::new(),
                        err: format!("error: {msg}\n"),
                    }
                }
                Ok(sc) => first_samples(&sc, &text)?,
            };
            tally.borrow_mut().add("scenario", &r);
            Ok(())
        })
        .unwrap();
    tally.into_inner()
}

/// A valid scenario's first three samples on the generated engine (the
/// reference where there is no generated code): finite, or a clean error.
fn first_samples(sc: &Scenario, text: &str) -> Result<Run, TestCaseError> {
    let times = sample_times(sc.duration, sc.sample);
    prop_assert!(times.len() <= quadtail::scenario::limits::SAMPLES, "{text}");
    let kind = quadtail::generated::EngineKind::Generated;
    let e = kind
        .build(sc.model.clone(), sc.mode)
        .or_else(|_| quadtail::generated::EngineKind::Reference.build(sc.model.clone(), sc.mode))
        .unwrap();
    let fail = |m: String| Run {
        code: 1,
        out: String::new(),
        err: format!("error: {m}\n"),
    };
    let u = match sc.constant_inputs(e.as_ref()) {
        Ok(u) => u,
        Err(m) => return Ok(fail(m.to_string())),
    };
    prop_assert!(u.iter().all(|x| x.is_finite()), "inputs {u:?}\n{text}");
    let q0 = sc.q0();
    let mut law: Box<dyn quadtail::sim::InputLaw> = match &sc.track {
        None => Box::new(Constant(u)),
        Some(t) => match quadtail::control::tail_law(e.as_ref(), u, t) {
            Ok(l) => l,
            Err(m) => return Ok(fail(m)),
        },
    };
    let few = &times[..times.len().min(3)];
    Ok(
        match simulate(
            e.as_ref(),
            &q0,
            &vec![0.0; q0.len()],
            law.as_mut(),
            few,
            &sc.opts,
        ) {
            Ok(tr) => {
                let finite = tr.q.iter().chain(&tr.qd).flatten().all(|x| x.is_finite());
                prop_assert!(finite, "{text}");
                Run {
                    code: 0,
                    out: String::new(),
                    err: String::new(),
                }
            }
            Err(f) => {
                let msg = f.to_string();
                prop_assert!(msg.lines().count() == 1, "{msg}");
                fail(msg)
            }
        },
    )
}

/// Numbers a user types on a command line, hostile or not.
fn cli_number() -> impl Strategy<Value = String> {
    prop_oneof![
        3 => prop::sample::select(&[
            "0", "-0", "0.4", "1", "-1", "3.14159265358979", "1e308", "-1e308", "1e-308",
            "5e-324", "nan", "inf", "-inf", "x", "", "1e400", "0x10", "1,5", "1e300", "720",
        ][..]).prop_map(str::to_owned),
        1 => any::<f64>().prop_map(|x| x.to_string()),
        2 => (-4.0..4.0f64).prop_map(|x| x.to_string()),
    ]
}

/// A state vector of `n` entries near the rest pose (`p_z = 0.4` when `pz`)
/// with a hostile entry now and then, or a list of the wrong length.
fn cli_vector(n: usize, pz: bool) -> impl Strategy<Value = String> {
    let entry = prop_oneof![
        40 => (-0.6..0.6f64).prop_map(Some),
        1 => Just(None),
    ];
    prop_oneof![
        5 => (prop::collection::vec((entry, cli_number()), n)).prop_map(move |v| {
            v.into_iter()
                .enumerate()
                .map(|(i, (x, raw))| match x {
                    Some(x) if pz && i == 2 => (0.4 + x / 4.0).to_string(),
                    Some(x) => x.to_string(),
                    None => raw,
                })
                .collect::<Vec<_>>()
                .join(",")
        }),
        1 => prop::collection::vec(cli_number(), 0..2 * n).prop_map(|v| v.join(",")),
    ]
}

/// `--flag value` or nothing.
fn opt(
    flag: &'static str,
    value: impl Strategy<Value = String>,
) -> impl Strategy<Value = Vec<String>> {
    prop::option::of(value).prop_map(move |v| v.map_or(vec![], |v| vec![flag.to_owned(), v]))
}

fn words(w: &'static [&'static str]) -> impl Strategy<Value = String> {
    prop::sample::select(w).prop_map(str::to_owned)
}

/// `--base`, `--engine` and `--json`, each or not.
fn common() -> impl Strategy<Value = Vec<String>> {
    (
        opt("--base", words(BASES)),
        opt("--engine", words(ENGINES)),
        any::<bool>(),
    )
        .prop_map(|(b, e, json)| {
            let mut v = [b, e].concat();
            if json {
                v.push("--json".into());
            }
            v
        })
}

const TAILS: &[&str] = &["pendulum", "pt", "r3", "usrt", "dragon", ""];
const BASES: &[&str] = &[
    "exact", "paper", "exact", "paper", "exact", "paper", "exakt",
];
const ENGINES: &[&str] = &[
    "generated",
    "reference",
    "generated",
    "reference",
    "generated",
    "reference",
    "gpu",
];
const MODES: &[&str] = &[
    "exact",
    "paper",
    "exact,paper",
    "exact,exact",
    "paper,exact,paper",
    "",
    ",",
];
const NAMES: &[&str] = &["e1", "e2", "e3", "e4", "e5", "E1", ""];

/// Command lines: mostly well formed, with hostile values and paths, some
/// of the CLI's words in any order. Outputs go where a command must refuse
/// to write before it computes (a user's folder without codegen's marker, a
/// path under a file), so that every case stays short.
fn command_lines(cases: u32) -> Tally {
    let dir = scratch("cli");
    let user = dir.join("user");
    std::fs::create_dir_all(&user).unwrap();
    std::fs::write(user.join("notes.txt"), "mine\n").unwrap();
    let file = dir.join("a-file");
    std::fs::write(&file, "x\n").unwrap();
    let outs = [
        user.to_str().unwrap().to_owned(),
        file.to_str().unwrap().to_owned(),
        format!("{}/sub", file.to_str().unwrap()),
    ];
    let at = |rel: &str| root().join(rel).to_str().unwrap().to_owned();
    let paths: Vec<String> = vec![
        at("models/pendulum.toml"),
        at("models/r3.toml"),
        at("models/usrt.toml"),
        at("scenarios/r3-roll.toml"),
        at("scenarios/pendulum-track.toml"),
        "/dev/zero".into(),
        "/dev/null".into(),
        "/nonexistent/x.toml".into(),
        dir.to_str().unwrap().to_owned(),
        String::new(),
        "-".into(),
    ];
    let path = prop::sample::select(paths.clone());
    let model = prop_oneof![
        3 => words(TAILS).prop_map(|t| vec!["--tail".to_owned(), t]),
        1 => path.clone().prop_map(|p| vec!["--model".to_owned(), p]),
        1 => Just(vec![]),
    ];
    let dynamics = (0..3usize, prop::bool::weighted(0.8)).prop_flat_map(move |(t, named)| {
        let (tail, n) = [("pendulum", 8), ("r3", 9), ("usrt", 18)][t];
        let which = if named {
            vec!["--tail".to_owned(), tail.to_owned()]
        } else {
            vec!["--model".to_owned(), at(&format!("models/{tail}.toml"))]
        };
        (
            Just(which),
            common(),
            opt("--q", cli_vector(n, true)),
            opt("--qd", cli_vector(n, false)),
            opt("--qdd", cli_vector(n, false)),
        )
            .prop_map(|(m, c, q, qd, qdd)| [vec!["dynamics".to_owned()], m, c, q, qd, qdd].concat())
    });
    let statics =
        (model.clone(), common()).prop_map(|(m, c)| [vec!["statics".to_owned()], m, c].concat());
    let simulate = (path.clone(), opt("--engine", words(ENGINES)))
        .prop_map(|(p, e)| [vec!["simulate".to_owned(), p], e].concat());
    let codegen = path
        .clone()
        .prop_map(|p| vec!["codegen".to_owned(), "--model".into(), p]);
    let experiment = (
        words(NAMES),
        opt("--angle", cli_number()),
        opt("--tail", words(TAILS)),
        opt("--modes", words(MODES)),
        opt("--engine", words(ENGINES)),
    )
        .prop_map(|(n, a, t, m, e)| [vec!["experiment".to_owned(), n], a, t, m, e].concat());
    let reproduce = (
        opt("--modes", words(MODES)),
        opt("--engine", words(ENGINES)),
    )
        .prop_map(|(m, e)| [vec!["reproduce".to_owned()], m, e].concat());
    let word = words(&[
        "statics",
        "dynamics",
        "simulate",
        "codegen",
        "experiment",
        "reproduce",
        "e1",
        "e3",
        "pendulum",
        "r3",
        "usrt",
        "dragon",
        "exact",
        "paper",
        "exact,exact",
        "generated",
        "reference",
        "--tail",
        "--model",
        "--base",
        "--engine",
        "--q",
        "--qd",
        "--qdd",
        "--json",
        "--angle",
        "--modes",
        "--help",
        "--version",
        "-h",
        "--",
        "10",
        "40",
    ]);
    let garbage = prop::collection::vec(
        prop_oneof![4 => word, 1 => cli_vector(8, true), 1 => path.clone()],
        0..8,
    );
    let line = prop_oneof![
        5 => dynamics.boxed(),
        2 => statics.boxed(),
        1 => simulate.boxed(),
        1 => codegen.boxed(),
        1 => experiment.boxed(),
        1 => reproduce.boxed(),
        2 => garbage.boxed(),
    ];
    let tally = RefCell::new(Tally::default());
    TestRunner::new(config(cases))
        .run(&(line, 0..outs.len()), |(mut args, out)| {
            let cmd = args.first().cloned().unwrap_or_default();
            // a command that writes gets an --out it must refuse: only
            // codegen refuses the user's folder, the others a file
            let out = if cmd == "codegen" { out } else { 1 + out % 2 };
            if matches!(
                cmd.as_str(),
                "simulate" | "codegen" | "experiment" | "reproduce"
            ) {
                args.push(format!("--out={}", outs[out]));
            }
            let argv: Vec<&str> = args.iter().map(String::as_str).collect();
            watch(|| format!("quadtail {argv:?}"));
            let r = cli(&argv);
            check_run(&argv, &r)?;
            tally.borrow_mut().add(&cmd, &r);
            Ok(())
        })
        .unwrap();
    // nothing was written into the user's folder or over the file
    let mut names: Vec<_> = std::fs::read_dir(&user)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    names.sort();
    assert_eq!(
        names,
        ["notes.txt"],
        "a command wrote into the user's folder"
    );
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "x\n");
    tally.into_inner()
}

#[test]
fn mutated_model_files_give_finite_results_or_one_line_errors() {
    model_files(5_000).print("model files");
}

#[test]
fn mutated_scenario_files_give_finite_runs_or_one_line_errors() {
    scenario_files(4_000).print("scenario files");
}

#[test]
fn generated_command_lines_give_finite_results_or_one_line_errors() {
    command_lines(3_000).print("command lines");
}

/// The long run: 10⁶ cases, with what they found.
#[test]
#[ignore = "about 6 minutes in release on this 2-core machine; run with --ignored"]
fn a_million_hostile_cases() {
    let m = model_files(400_000);
    m.print("model files (each through statics and dynamics)");
    let s = scenario_files(400_000);
    s.print("scenario files");
    let c = command_lines(200_000);
    c.print("command lines");
}
