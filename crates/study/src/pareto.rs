//! Pareto fronts of sweep results (issue 19): how much a tail turns the
//! torso against what it costs, per tail kind, and where the paper's three
//! shipped tails stand.
//!
//! Input: the `results.csv` of one or more sweep folders (`sweep --out` or
//! `sweep-merge --out`) of one experiment. Stabilisation is the net torso
//! rotation `|(Δφx, Δφy, Δφz)|` (deg, larger is better); the costs are the
//! tail mass (kg) and the peak tail input (smaller is better). Rows whose
//! status is not `ok` are skipped and counted.
//!
//! Output folder: `summary.md`, `pareto.svg`, `pareto.png` and the marker
//! `.quadtail-pareto`; a folder with other files is refused.

use crate::sweep::{self, hash16, specs_of_signature, Signed};
use quadtail_model::file::{folder_problem, write_atomic};
use quadtail_model::TailKind;
use std::path::{Path, PathBuf};

/// The marker file of a pareto output folder.
pub const MARKER: &str = ".quadtail-pareto";

/// A front: minimise `cost`, maximise the net rotation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Cost {
    TailMass,
    PeakInput,
}

impl Cost {
    pub const ALL: [Cost; 2] = [Cost::TailMass, Cost::PeakInput];
    pub fn title(self) -> &'static str {
        match self {
            Cost::TailMass => "net rotation vs tail mass",
            Cost::PeakInput => "net rotation vs peak tail input",
        }
    }
    pub fn axis(self) -> &'static str {
        match self {
            Cost::TailMass => "tail mass (kg)",
            Cost::PeakInput => "peak tail input",
        }
    }
    pub fn of(self, d: &Design) -> f64 {
        match self {
            Cost::TailMass => d.tail_mass,
            Cost::PeakInput => d.peak_input,
        }
    }
}

/// One `ok` design of a sweep (or a shipped tail evaluated for comparison).
#[derive(Clone, Debug, PartialEq)]
pub struct Design {
    pub id: String,
    /// `path = value` of each swept parameter
    pub params: Vec<(String, f64)>,
    /// |(Δφx, Δφy, Δφz)| (deg)
    pub net_rotation: f64,
    pub tail_mass: f64,
    pub per_kg: f64,
    pub peak_input: f64,
    pub peak_power: f64,
    pub model_sha256: String,
}

/// The designs of one tail kind, from one or more folders.
#[derive(Clone, Debug)]
pub struct Group {
    pub tail: TailKind,
    /// how its (first) sweep ran the tail (the R3 as R3, Eq. 86)
    pub experiment: Signed,
    pub sources: Vec<PathBuf>,
    pub designs: Vec<Design>,
    pub infeasible: usize,
    pub failed: usize,
    /// the shipped tail: a row of the sweep (index) or evaluated, or why not
    pub shipped: Shipped,
}

#[derive(Clone, Debug)]
pub enum Shipped {
    Row(usize),
    Evaluated(Box<Design>),
    Unavailable(String),
}

/// Indices of the points `(cost, benefit)` that no other point dominates
/// (no more cost and no less benefit, one of them strictly), by rising cost.
/// Equal points are all on the front.
pub fn front(points: &[(f64, f64)]) -> Vec<usize> {
    let mut on: Vec<usize> = (0..points.len())
        .filter(|&i| dominated_by(points, points[i]) == 0)
        .collect();
    on.sort_by(|&a, &b| {
        points[a]
            .0
            .total_cmp(&points[b].0)
            .then(points[b].1.total_cmp(&points[a].1))
    });
    on
}

/// How many of `points` dominate `p`.
pub fn dominated_by(points: &[(f64, f64)], p: (f64, f64)) -> usize {
    points
        .iter()
        .filter(|q| q.0 <= p.0 && q.1 >= p.1 && (q.0 < p.0 || q.1 > p.1))
        .count()
}

/// The Pareto rank of `p` among `points`: 1 on the front, 2 on the front
/// of what is left without the first, and so on (non-dominated sorting).
pub fn rank(points: &[(f64, f64)], p: (f64, f64)) -> usize {
    let mut left: Vec<(f64, f64)> = points.to_vec();
    let mut r = 1;
    loop {
        if dominated_by(&left, p) == 0 {
            return r;
        }
        let layer = front(&left);
        left = (0..left.len())
            .filter(|i| !layer.contains(i))
            .map(|i| left[i])
            .collect();
        r += 1;
    }
}

/// Splits one CSV line into fields (quotes as [`sweep`] writes them).
fn csv_fields(line: &str) -> Result<Vec<String>, String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut chars = line.chars().peekable();
    let mut quoted = false;
    while let Some(c) = chars.next() {
        match (quoted, c) {
            (false, ',') => out.push(std::mem::take(&mut cur)),
            (false, '"') if cur.is_empty() => quoted = true,
            (true, '"') if chars.peek() == Some(&'"') => {
                chars.next();
                cur.push('"');
            }
            (true, '"') => quoted = false,
            _ => cur.push(c),
        }
    }
    if quoted {
        return Err("a quoted field is not closed".into());
    }
    out.push(cur);
    Ok(out)
}

/// One folder's rows.
struct Folder {
    tail: TailKind,
    spec: Signed,
    designs: Vec<Design>,
    /// the rows not ok: (model_sha256, infeasible rather than failed)
    skipped: Vec<(String, bool)>,
}

fn read_folder(dir: &Path, experiment: Option<&str>) -> Result<Folder, String> {
    let marker = dir.join(sweep::MARKER);
    let signature = std::fs::read_to_string(&marker).map_err(|e| {
        format!(
            "{}: not a sweep folder ({}: {e}); give the --out folder of `quadtail sweep` or `quadtail sweep-merge`",
            dir.display(),
            sweep::MARKER
        )
    })?;
    let specs = specs_of_signature(&signature).map_err(|e| format!("{}: {e}", marker.display()))?;
    // a sweep of several experiments: the columns of the one asked for
    let (prefix, spec) = match (specs.as_slice(), experiment) {
        ([(None, s)], _) => (String::new(), s.clone()),
        (_, Some(want)) => match specs.iter().find(|(n, _)| n.as_deref() == Some(want)) {
            Some((_, s)) => (format!("{want}_"), s.clone()),
            None => {
                return Err(format!(
                    "--experiment {want}: {} has no such experiment (it has {})",
                    dir.display(),
                    names(&specs)
                ))
            }
        },
        (_, None) => {
            return Err(format!(
                "{}: holds several experiments ({}); choose one with --experiment NAME",
                dir.display(),
                names(&specs)
            ))
        }
    };
    let path = dir.join("results.csv");
    let text = std::fs::read_to_string(&path).map_err(|e| {
        format!(
            "{}: cannot read: {e} (has the sweep finished?)",
            path.display()
        )
    })?;
    let mut lines = text.lines();
    let header = csv_fields(lines.next().unwrap_or(""))
        .map_err(|e| format!("{}: line 1: {e}", path.display()))?;
    let col = |name: &str| {
        header.iter().position(|h| h == name).ok_or_else(|| {
            format!(
                "{}: no column `{name}` in its header (not a sweep's results.csv?)",
                path.display()
            )
        })
    };
    let (id, status, flags, hash) = (
        col("id")?,
        col("status")?,
        col("flags")?,
        col("model_sha256")?,
    );
    let metric = |m: &str| col(&format!("{prefix}{m}"));
    let nets = [
        metric("net_phi_x_deg")?,
        metric("net_phi_y_deg")?,
        metric("net_phi_z_deg")?,
    ];
    let (mass, per_kg, input, power) = (
        metric("tail_mass_kg")?,
        metric("net_rotation_per_kg_deg")?,
        metric("peak_tail_input")?,
        metric("peak_tail_power_w")?,
    );
    // the parameters are the columns between `flags` and the first metric
    let first = (header.iter())
        .position(|h| h.ends_with("net_phi_x_deg"))
        .unwrap_or(nets[0]);
    let params: Vec<usize> = (flags + 1..first).collect();
    let mut f = Folder {
        tail: spec.tail(),
        spec,
        designs: Vec::new(),
        skipped: Vec::new(),
    };
    for (n, line) in lines.enumerate() {
        let at = format!("{}: line {}", path.display(), n + 2);
        let row = csv_fields(line).map_err(|e| format!("{at}: {e}"))?;
        if row.len() != header.len() {
            return Err(format!(
                "{at}: {} fields, the header has {}",
                row.len(),
                header.len()
            ));
        }
        if row[status] != "ok" {
            f.skipped
                .push((row[hash].clone(), row[status] == "infeasible"));
            continue;
        }
        let number = |c: usize| -> Result<f64, String> {
            row[c]
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| format!("{at}: {} = \"{}\": not a finite number", header[c], row[c]))
        };
        let net = nets
            .iter()
            .map(|&c| number(c))
            .collect::<Result<Vec<_>, _>>()?;
        f.designs.push(Design {
            id: row[id].clone(),
            params: params
                .iter()
                .map(|&c| Ok((header[c].clone(), number(c)?)))
                .collect::<Result<_, String>>()?,
            net_rotation: net.iter().map(|x| x * x).sum::<f64>().sqrt(),
            tail_mass: number(mass)?,
            per_kg: number(per_kg)?,
            peak_input: number(input)?,
            peak_power: number(power)?,
            model_sha256: row[hash].clone(),
        });
    }
    Ok(f)
}

/// The units of a tail's inputs, for the peak-input axis.
pub fn input_units(kind: TailKind) -> &'static str {
    match kind {
        TailKind::Pendulum => "τ_ta, τ_tb: N·m",
        TailKind::R3 => "τ_α N·m, T_β N",
        TailKind::Usrt => "cable tensions: N",
    }
}

fn names(specs: &[(Option<String>, Signed)]) -> String {
    let n: Vec<&str> = specs.iter().filter_map(|(n, _)| n.as_deref()).collect();
    n.join(", ")
}

fn builtin_text(kind: TailKind) -> (&'static str, &'static str) {
    use quadtail_model::file::builtin;
    match kind {
        TailKind::Pendulum => (builtin::PENDULUM, "models/pendulum.toml"),
        TailKind::R3 => (builtin::R3, "models/r3.toml"),
        TailKind::Usrt => (builtin::USRT, "models/usrt.toml"),
    }
}

/// The `model_sha256` a sweep row has when its model file is the shipped
/// one field for field (a sweep writes the base table with its fields set).
pub fn shipped_hash(kind: TailKind) -> Option<String> {
    let t: toml::Table = toml::from_str(builtin_text(kind).0).ok()?;
    Some(hash16(&toml::to_string(&t).ok()?))
}

/// Reads the folders and groups their `ok` designs by tail kind; the
/// shipped tail of each kind is its row if there is one, else it is
/// evaluated as the sweep evaluates a design.
pub fn read(dirs: &[PathBuf], experiment: Option<&str>) -> Result<(Signed, Vec<Group>), String> {
    let first = dirs.first().ok_or("give at least one sweep folder")?;
    let mut spec: Option<Signed> = None;
    let mut groups: Vec<Group> = Vec::new();
    let mut seen = std::collections::HashSet::new();
    for d in dirs {
        let f = read_folder(d, experiment)?;
        // the tail may differ, the experiment may not
        let same = |a: &Signed, b: &Signed| match (a, b) {
            (Signed::Run(a), Signed::Run(b)) => {
                (a.experiment, a.mode, a.angle_deg, a.duration, a.integrator)
                    == (b.experiment, b.mode, b.angle_deg, b.duration, b.integrator)
            }
            (Signed::Scenario { hash: a, .. }, Signed::Scenario { hash: b, .. }) => a == b,
            _ => false,
        };
        match &spec {
            None => spec = Some(f.spec.clone()),
            Some(s) if !same(s, &f.spec) => {
                return Err(format!(
                    "{}: another experiment than {} ({} vs {}); fronts compare one experiment",
                    d.display(),
                    first.display(),
                    describe(&f.spec),
                    describe(s)
                ))
            }
            _ => {}
        }
        let g = match groups.iter_mut().position(|g| g.tail == f.tail) {
            Some(i) => &mut groups[i],
            None => {
                groups.push(Group {
                    tail: f.tail,
                    experiment: f.spec.clone(),
                    sources: Vec::new(),
                    designs: Vec::new(),
                    infeasible: 0,
                    failed: 0,
                    shipped: Shipped::Unavailable(String::new()),
                });
                groups.last_mut().expect("just pushed")
            }
        };
        g.sources.push(d.clone());
        // a folder given twice, or a design in two sweeps, counts once
        for x in f.designs {
            if seen.insert((g.tail, x.model_sha256.clone())) {
                g.designs.push(x);
            }
        }
        for (h, infeasible) in f.skipped {
            if seen.insert((g.tail, h)) {
                *(if infeasible {
                    &mut g.infeasible
                } else {
                    &mut g.failed
                }) += 1;
            }
        }
    }
    let spec = spec.ok_or("give at least one sweep folder")?;
    for g in &mut groups {
        let hash = shipped_hash(g.tail);
        g.shipped = match g
            .designs
            .iter()
            .position(|d| Some(&d.model_sha256) == hash.as_ref())
        {
            Some(i) => Shipped::Row(i),
            None => {
                let (text, name) = builtin_text(g.tail);
                let Signed::Run(s) = &g.experiment else {
                    g.shipped = Shipped::Unavailable(format!(
                        "{name}: not a row of the sweep, and its scenario file is not in the sweep folder to run it"
                    ));
                    continue;
                };
                let row = sweep::evaluate_design(text, Path::new(name), s);
                match row.metrics {
                    [Some(x), Some(y), Some(z), _, Some(m), Some(k), Some(u), Some(p)]
                        if row.status == "ok" =>
                    {
                        Shipped::Evaluated(Box::new(Design {
                            id: name.to_string(),
                            params: Vec::new(),
                            net_rotation: (x * x + y * y + z * z).sqrt(),
                            tail_mass: m,
                            per_kg: k,
                            peak_input: u,
                            peak_power: p,
                            model_sha256: hash.unwrap_or_default(),
                        }))
                    }
                    _ => Shipped::Unavailable(format!("{name}: {} ({})", row.status, row.reason)),
                }
            }
        };
    }
    Ok((spec, groups))
}

impl Group {
    pub fn points(&self, c: Cost) -> Vec<(f64, f64)> {
        self.designs
            .iter()
            .map(|d| (c.of(d), d.net_rotation))
            .collect()
    }

    pub fn shipped_design(&self) -> Option<&Design> {
        match &self.shipped {
            Shipped::Row(i) => self.designs.get(*i),
            Shipped::Evaluated(d) => Some(d),
            Shipped::Unavailable(_) => None,
        }
    }

    pub fn label(&self) -> &'static str {
        match self.tail {
            TailKind::Pendulum => "PT",
            TailKind::R3 => "R3",
            TailKind::Usrt => "USRT",
        }
    }
}

fn describe(s: &Signed) -> String {
    let s = match s {
        Signed::Run(s) => s,
        Signed::Scenario { hash, mode, .. } => {
            return format!("scenario file (sha256 {hash}), {mode} base kinematics")
        }
    };
    let angle = match s.experiment {
        crate::experiments::Experiment::E3 => String::new(),
        _ => format!(" at {}°", s.angle_deg),
    };
    let integrator = match s.integrator {
        quadtail::ode::Integrator::Dopri5 => String::new(),
        i => format!(", {}", i.name().to_uppercase()),
    };
    format!(
        "{}{angle}, {} s, {} base kinematics{integrator}",
        s.experiment.name().to_uppercase(),
        s.duration,
        s.mode
    )
}

fn params_text(d: &Design) -> String {
    if d.params.is_empty() {
        return format!("{} (evaluated; not a row of the sweep)", d.id);
    }
    d.params
        .iter()
        .map(|(p, v)| format!("{p} = {v}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// What [`write`] did.
#[derive(Debug)]
pub struct Report {
    pub groups: Vec<Group>,
    pub written: Vec<PathBuf>,
}

/// Claims `out` for pareto output: new, empty, or written by pareto before.
fn claim(out: &Path) -> Result<(), String> {
    claim_folder(out, MARKER, "pareto")
}

/// Claims `out` for the output of `command`: a new or empty folder gets the
/// `marker`, a folder with it is written again, anything else is refused,
/// so no command writes among a user's own files.
pub(crate) fn claim_folder(out: &Path, marker: &str, command: &str) -> Result<(), String> {
    if let Some(e) = folder_problem(out, "--out") {
        return Err(e);
    }
    if out.is_dir() && !out.join(marker).is_file() {
        let empty = std::fs::read_dir(out)
            .map_err(|e| format!("{}: cannot read: {e}", out.display()))?
            .next()
            .is_none();
        if !empty {
            return Err(format!(
                "{}: is neither empty nor a{} {command} folder (no {marker}); give a new or empty folder (--out)",
                out.display(),
                if command.starts_with(['a', 'e', 'i', 'o', 'u']) { "n" } else { "" }
            ));
        }
    }
    std::fs::create_dir_all(out)
        .map_err(|e| format!("{}: cannot create the folder: {e}", out.display()))?;
    let m = out.join(marker);
    write_atomic(
        &m,
        format!(
            "# written by `quadtail {command}`; its files here are rewritten by the next run\n"
        )
        .as_bytes(),
    )
    .map_err(|e| format!("{}: cannot write: {e}", m.display()))
}

/// Reads `dirs`, writes `out/summary.md` and `out/pareto.{svg,png}`.
pub fn write(dirs: &[PathBuf], experiment: Option<&str>, out: &Path) -> Result<Report, String> {
    // read (and evaluate) before claiming, so bad input leaves no folder
    let (spec, groups) = read(dirs, experiment)?;
    claim(out)?;
    let mut written =
        crate::plots::write_pareto(&groups, &describe(&spec), out).map_err(|e| e.to_string())?;
    let path = out.join("summary.md");
    write_atomic(&path, summary(&spec, &groups).as_bytes())
        .map_err(|e| format!("{}: cannot write: {e}", path.display()))?;
    written.push(path);
    Ok(Report { groups, written })
}

fn fmt(x: f64) -> String {
    format!("{x:.4}")
}

/// The text of `summary.md`.
pub fn summary(spec: &Signed, groups: &[Group]) -> String {
    let mut s = String::from("# Pareto fronts\n\n");
    s += &format!("Experiment: {}.\n\n", describe(spec));
    s += "Stabilisation: the net torso rotation |(Δφx, Δφy, Δφz)| over the run (deg), larger is better. \
          Costs: the tail mass (kg) and the peak tail input (PT: N·m; R3: τ_α N·m or T_β N; USRT: cable tension N), smaller is better. \
          A design is on the front when no other design of its tail has no more cost and no less rotation (one of them strictly); \
          its rank is 1 on the front, 2 on the front of the rest, and so on.\n\n";
    s += "| tail | sweep folders | ok rows | skipped (status ≠ ok) |\n|---|---|---|---|\n";
    for g in groups {
        let src: Vec<String> = g
            .sources
            .iter()
            .map(|p| format!("`{}`", p.display()))
            .collect();
        s += &format!(
            "| {} | {} | {} | {} ({} infeasible, {} failed) |\n",
            g.label(),
            src.join(", "),
            g.designs.len(),
            g.infeasible + g.failed,
            g.infeasible,
            g.failed
        );
    }
    for c in Cost::ALL {
        s += &format!("\n## Front: {}\n", c.title());
        for g in groups {
            let pts = g.points(c);
            let on = front(&pts);
            let axis = match c {
                Cost::PeakInput => format!("{} ({})", c.axis(), input_units(g.tail)),
                Cost::TailMass => c.axis().to_string(),
            };
            s += &format!(
                "\n### {} ({} of {} designs on the front)\n\n| id | parameters | {axis} | net rotation (°) |\n|---|---|---|---|\n",
                g.label(),
                on.len(),
                pts.len(),
            );
            for i in on {
                let d = &g.designs[i];
                s += &format!(
                    "| `{}` | {} | {} | {} |\n",
                    d.id,
                    params_text(d),
                    fmt(c.of(d)),
                    fmt(d.net_rotation)
                );
            }
        }
    }
    s += "\n## Best design per objective\n\n| tail | objective | id | parameters | value |\n|---|---|---|---|---|\n";
    type Pick = (&'static str, fn(&Design) -> f64, bool);
    let objectives: [Pick; 5] = [
        ("largest net rotation (°)", |d| d.net_rotation, true),
        (
            "largest net rotation per kg of tail (°/kg)",
            |d| d.per_kg,
            true,
        ),
        ("smallest tail mass (kg)", |d| d.tail_mass, false),
        ("smallest peak tail input", |d| d.peak_input, false),
        ("smallest peak tail power (W)", |d| d.peak_power, false),
    ];
    for g in groups {
        for (name, f, larger) in objectives {
            let best = g.designs.iter().max_by(|a, b| {
                let o = f(a).total_cmp(&f(b));
                if larger {
                    o
                } else {
                    o.reverse()
                }
            });
            if let Some(d) = best {
                s += &format!(
                    "| {} | {name} | `{}` | {} | {} |\n",
                    g.label(),
                    d.id,
                    params_text(d),
                    fmt(f(d))
                );
            }
        }
    }
    s += "\n## The shipped tails\n\nThe paper's tail of each kind (`models/*.toml`): a row of the sweep when its model file is the shipped one, else evaluated here as the sweep evaluates a design and ranked among the sweep's designs.\n\n";
    s += "| tail | design | net rotation (°) | tail mass (kg) | peak tail input | vs tail mass | vs peak tail input |\n|---|---|---|---|---|---|---|\n";
    for g in groups {
        let Some(d) = g.shipped_design() else {
            if let Shipped::Unavailable(why) = &g.shipped {
                s += &format!("| {} | not evaluated: {why} | | | | | |\n", g.label());
            }
            continue;
        };
        let standing = |c: Cost| {
            let pts = g.points(c);
            let p = (c.of(d), d.net_rotation);
            let k = dominated_by(&pts, p);
            if k == 0 {
                format!(
                    "on the front: dominated by none of the {} designs (rank 1)",
                    pts.len()
                )
            } else {
                format!(
                    "dominated by {k} of the {} designs (rank {})",
                    pts.len(),
                    rank(&pts, p)
                )
            }
        };
        let what = match &g.shipped {
            Shipped::Row(_) => format!("`{}` ({})", d.id, params_text(d)),
            _ => params_text(d),
        };
        s += &format!(
            "| {} | {what} | {} | {} | {} | {} | {} |\n",
            g.label(),
            fmt(d.net_rotation),
            fmt(d.tail_mass),
            fmt(d.peak_input),
            standing(Cost::TailMass),
            standing(Cost::PeakInput)
        );
    }
    let missing: Vec<&str> = [TailKind::Pendulum, TailKind::R3, TailKind::Usrt]
        .into_iter()
        .filter(|k| !groups.iter().any(|g| g.tail == *k))
        .map(|k| builtin_text(k).1)
        .collect();
    if !missing.is_empty() {
        s += &format!(
            "\nNo sweep of the tail of {} was given.\n",
            missing.join(", ")
        );
    }
    s
}
