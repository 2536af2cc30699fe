//! The figures of `quadtail reproduce`: Fig. 9–16 of the paper, drawn from
//! in-memory [`RunResult`]s, each as SVG and PNG.
//!
//! One figure per base mode: `fig09_exact.svg`, `fig09_exact.png`,
//! `fig09_paper.svg`, … (the two modes are separate runs with separate
//! figures, so every figure reads like the paper's and its title names the
//! mode). Sizes are in [`FIGURES`].
//!
//! Missing and failed runs never make an error:
//! - a figure without its runs (PT and R3, or R3 and USR) is skipped and said
//!   so in [`FigureReport::skipped`];
//! - a run that stopped early is drawn as far as it got in the time-series
//!   figures (9, 11, 13–16), with a red footnote in the figure saying where
//!   and why; in the sweeps (10, 12) its point is left out, since its "net
//!   rotation" is not one; both are listed in [`FigureReport::notes`];
//! - R3d is drawn where its runs exist, and left out otherwise.
//!
//! | file | content |
//! | --- | --- |
//! | `fig09` | E1 θ_b = 40°, 80° (rows): torso roll/pitch/yaw (left) and rates (right); colour = angle, line = tail (PT solid, R3 dashed, R3d dotted) |
//! | `fig10` | E1 net torso yaw vs θ_b, PT / R3 / R3d |
//! | `fig11` | E2 θ_com = 40°, 80°: as Fig. 9 |
//! | `fig12` | E2 net torso roll vs θ_com |
//! | `fig13` | E3 time-lapse: columns PT and R3, rows side view (y–z, seen from +x) and top view (from above: y to the right, x downwards), one frame per 0.06 s, the first opaque and later ones fainter; all panels at one scale |
//! | `fig14` | E3 torso angles and rates, as Fig. 9 |
//! | `fig15` | E4 free-torso runs: torso pitch and both segments' curvature, R3 vs USR, the planned curvature dashed |
//! | `fig16` | E4 curvature tracking errors (target − actual) per segment, with their means; the 1.2 s fixed-torso runs if both are present, else the free-torso ones (the title says which) |
//!
//! Text in the PNGs is drawn with DejaVu Sans, embedded in the binary
//! (`assets/DejaVuSans.ttf`, licence in `assets/DejaVuSans-LICENSE.txt`), so
//! no system font is needed; the SVGs name the family `sans-serif`.

use crate::experiments::{curvatures, Experiment, RunResult, Variant};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use quadtail::control::CableLaw;
use quadtail_model::{BaseMode, Model};
use std::ops::Range;
use std::path::{Path, PathBuf};

static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
const FAMILY: &str = "sans-serif";

/// What can stop [`write_figures`]: only I/O and drawing faults, never a
/// missing run.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    #[error("cannot create the output folder {path}: {source}")]
    CreateDir {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("cannot write {path}: {source}")]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("cannot draw {figure}: {message}")]
    Draw { figure: String, message: String },
    #[error("cannot encode {path}: {message}")]
    Png { path: PathBuf, message: String },
    #[error("the embedded font (assets/DejaVuSans.ttf) could not be loaded")]
    Font,
}

/// One of the eight figures: file stem, pixel size (PNG and SVG alike), subject.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FigureInfo {
    /// Fig. number in the paper
    pub number: u32,
    /// file stem; the files are `{stem}_{mode}.svg` and `.png`
    pub stem: &'static str,
    pub size: (u32, u32),
    pub subject: &'static str,
}

/// The figures, in order.
pub const FIGURES: [FigureInfo; 8] = [
    FigureInfo {
        number: 9,
        stem: "fig09",
        size: (1400, 1000),
        subject: "E1 torso responses, θ_b = 40° and 80°",
    },
    FigureInfo {
        number: 10,
        stem: "fig10",
        size: (1200, 800),
        subject: "E1 net torso yaw vs θ_b",
    },
    FigureInfo {
        number: 11,
        stem: "fig11",
        size: (1400, 1000),
        subject: "E2 torso responses, θ_com = 40° and 80°",
    },
    FigureInfo {
        number: 12,
        stem: "fig12",
        size: (1200, 800),
        subject: "E2 net torso roll vs θ_com",
    },
    FigureInfo {
        number: 13,
        stem: "fig13",
        size: (1400, 1000),
        subject: "E3 time-lapse, PT and R3",
    },
    FigureInfo {
        number: 14,
        stem: "fig14",
        size: (1400, 640),
        subject: "E3 torso responses",
    },
    FigureInfo {
        number: 15,
        stem: "fig15",
        size: (1800, 680),
        subject: "E4 torso pitch and tail curvature",
    },
    FigureInfo {
        number: 16,
        stem: "fig16",
        size: (1400, 640),
        subject: "E4 curvature tracking errors",
    },
];

/// What [`write_figures_report`] did.
#[derive(Clone, Debug, Default)]
pub struct FigureReport {
    /// every file written (SVG and PNG of each figure)
    pub written: Vec<PathBuf>,
    /// figures not drawn, with the reason (`fig13_paper: no completed E3 R3 run`)
    pub skipped: Vec<String>,
    /// figures drawn without some of their runs (a failed sweep point, no R3d, …)
    pub notes: Vec<String>,
}

/// Writes into `out` every figure whose runs are present (see the module
/// docs) and returns the files written. Figures without their runs are
/// skipped silently here; [`write_figures_report`] says which and why.
pub fn write_figures(results: &[RunResult], out: &Path) -> Result<Vec<PathBuf>, PlotError> {
    Ok(write_figures_report(results, out)?.written)
}

/// [`write_figures`], also reporting the figures skipped and the runs left out.
pub fn write_figures_report(results: &[RunResult], out: &Path) -> Result<FigureReport, PlotError> {
    register_font()?;
    std::fs::create_dir_all(out).map_err(|source| PlotError::CreateDir {
        path: out.to_path_buf(),
        source,
    })?;
    let mut rep = FigureReport::default();
    for mode in [BaseMode::Exact, BaseMode::Paper] {
        let runs = Runs {
            all: results.iter().filter(|r| r.spec.mode == mode).collect(),
            mode,
            partial: Default::default(),
        };
        if runs.all.is_empty() {
            continue;
        }
        for info in &FIGURES {
            let name = format!("{}_{}", info.stem, mode);
            runs.partial.borrow_mut().clear();
            let built = build(info.number, &runs, &mut rep.notes, &name);
            // a partial run used by a figure that was then skipped needs no footnote
            let mut partial = runs.partial.take();
            partial.dedup();
            match built {
                Ok(mut plot) => {
                    rep.notes.extend(
                        partial
                            .iter()
                            .map(|p| format!("{name}: drawn as far as it got: {p}")),
                    );
                    plot.footnotes = partial;
                    rep.written
                        .extend(write_plot(&plot, info.size, out, &name)?);
                }
                Err(why) => rep.skipped.push(format!("{name}: {why}")),
            }
        }
    }
    Ok(rep)
}

fn register_font() -> Result<(), PlotError> {
    static DONE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = *DONE
        .get_or_init(|| plotters::style::register_font(FAMILY, FontStyle::Normal, FONT).is_ok());
    if ok {
        Ok(())
    } else {
        Err(PlotError::Font)
    }
}

// ---------------------------------------------------------------------------
// selecting the runs

struct Runs<'a> {
    all: Vec<&'a RunResult>,
    mode: BaseMode,
    /// runs drawn although they stopped early (footnotes of the figure being built)
    partial: std::cell::RefCell<Vec<String>>,
}

impl<'a> Runs<'a> {
    /// The completed run of (experiment, variant, angle, fixed torso), or why not.
    fn get(
        &self,
        e: Experiment,
        v: Variant,
        angle: Option<f64>,
        fixed: bool,
    ) -> Result<&'a RunResult, String> {
        let (r, what) = self.find(e, v, angle, fixed)?;
        match &r.failure {
            None => Ok(r),
            Some(f) => Err(format!("the {what} run failed ({f})")),
        }
    }
    /// The run, completed or stopped early with at least two samples: a time
    /// series is drawn as far as it got, and the figure says where it stopped.
    fn get_drawn(
        &self,
        e: Experiment,
        v: Variant,
        angle: Option<f64>,
        fixed: bool,
    ) -> Result<&'a RunResult, String> {
        let (r, what) = self.find(e, v, angle, fixed)?;
        if let Some(f) = &r.failure {
            let t = r.t.last().copied().unwrap_or(0.0);
            let msg = if f.starts_with("at t") {
                format!("the {what} run stopped {f}")
            } else {
                format!("the {what} run stopped at t = {t:.3} s: {f}")
            };
            self.partial.borrow_mut().push(msg);
        }
        Ok(r)
    }
    /// The run of (experiment, variant, angle, fixed torso) with at least two
    /// samples, and its name for messages.
    fn find(
        &self,
        e: Experiment,
        v: Variant,
        angle: Option<f64>,
        fixed: bool,
    ) -> Result<(&'a RunResult, String), String> {
        let what = match angle {
            Some(a) => format!(
                "{} {} {a}°{}",
                e.name().to_uppercase(),
                v.label(),
                if fixed { " fixed-torso" } else { "" }
            ),
            None => format!(
                "{} {}{}",
                e.name().to_uppercase(),
                v.label(),
                if fixed { " fixed-torso" } else { "" }
            ),
        };
        let mut found = self.all.iter().filter(|r| {
            r.spec.experiment == e
                && r.spec.variant == v
                && r.spec.fixed_torso == fixed
                && angle.is_none_or(|a| (r.spec.angle_deg - a).abs() < 1e-9)
                && r.spec.cable == CableLaw::Loose
        });
        match found.next() {
            None => Err(format!("no {what} run")),
            Some(r) if r.t.len() < 2 => Err(match &r.failure {
                Some(f) => format!("the {what} run failed at its start ({f})"),
                None => format!("the {what} run has fewer than two samples"),
            }),
            Some(r) => Ok((*r, what)),
        }
    }
    /// The completed runs of a sweep, by angle.
    fn sweep(
        &self,
        e: Experiment,
        v: Variant,
        notes: &mut Vec<String>,
        name: &str,
    ) -> Vec<&'a RunResult> {
        let mut angles: Vec<f64> = self
            .all
            .iter()
            .filter(|r| r.spec.experiment == e && r.spec.variant == v && !r.spec.fixed_torso)
            .map(|r| r.spec.angle_deg)
            .collect();
        angles.sort_by(f64::total_cmp);
        angles.dedup();
        let mut out = vec![];
        for a in angles {
            match self.get(e, v, Some(a), false) {
                Ok(r) => out.push(r),
                Err(why) => notes.push(format!("{name}: point left out: {why}")),
            }
        }
        out
    }
}

fn mode_title(mode: BaseMode) -> &'static str {
    match mode {
        BaseMode::Exact => "exact base kinematics",
        BaseMode::Paper => "paper base kinematics, Eq. 5–6",
    }
}

// ---------------------------------------------------------------------------
// what a figure shows, independent of the backend

#[derive(Clone, Copy, PartialEq)]
enum Dash {
    Solid,
    Dashed,
    Dotted,
    /// markers only (a scatter)
    None,
}

#[derive(Clone, Copy, PartialEq)]
enum Marker {
    Circle,
    Triangle,
    Cross,
    /// a small dot (a cloud of designs)
    Dot,
    /// a large open circle around a point (a design singled out)
    Ring,
}

/// Okabe–Ito colours (distinct also for colour-blind readers).
const C_BLUE: RGBColor = RGBColor(0, 114, 178);
const C_VERMILLION: RGBColor = RGBColor(213, 94, 0);
const C_GREEN: RGBColor = RGBColor(0, 158, 115);
const C_PURPLE: RGBColor = RGBColor(204, 121, 167);
const C_BLACK: RGBColor = RGBColor(30, 30, 30);
const C_GREY: RGBColor = RGBColor(120, 120, 120);

fn variant_color(v: Variant) -> RGBColor {
    match v {
        Variant::Pt => C_BLUE,
        Variant::R3 => C_VERMILLION,
        Variant::R3d => C_PURPLE,
        Variant::Usrt => C_GREEN,
    }
}
fn variant_dash(v: Variant) -> Dash {
    match v {
        Variant::Pt | Variant::Usrt => Dash::Solid,
        Variant::R3 => Dash::Dashed,
        Variant::R3d => Dash::Dotted,
    }
}
fn variant_marker(v: Variant) -> Marker {
    match v {
        Variant::Pt | Variant::Usrt => Marker::Circle,
        Variant::R3 => Marker::Triangle,
        Variant::R3d => Marker::Cross,
    }
}

/// The torso angles: (index in q, name, colour).
const ANGLES: [(usize, &str, RGBColor); 3] = [
    (4, "roll φy", C_BLUE),
    (3, "pitch φx", C_GREEN),
    (5, "yaw φz", C_VERMILLION),
];

#[derive(Clone)]
struct LegendItem {
    label: String,
    color: RGBColor,
    dash: Dash,
    marker: Option<Marker>,
    alpha: f64,
}

impl LegendItem {
    fn line(label: impl Into<String>, color: RGBColor, dash: Dash) -> Self {
        LegendItem {
            label: label.into(),
            color,
            dash,
            marker: None,
            alpha: 1.0,
        }
    }
}

/// (x, y) points of one curve.
type Curve = Vec<(f64, f64)>;

struct Line {
    pts: Curve,
    color: RGBColor,
    dash: Dash,
    marker: Option<Marker>,
}

/// One panel of curves.
struct Panel {
    title: String,
    x_desc: String,
    y_desc: String,
    lines: Vec<Line>,
    /// force 0 into the y range (net-rotation sweeps, errors)
    include_zero: bool,
    /// x range forced (sweeps: the angle axis)
    x_range: Option<Range<f64>>,
}

/// One robot drawn at one instant, in the world frame.
struct Frame {
    t: f64,
    torso: Vec<[f64; 3]>,
    legs: Vec<Vec<[f64; 3]>>,
    tail: Vec<[f64; 3]>,
}

struct Robot {
    label: &'static str,
    tail_color: RGBColor,
    frames: Vec<Frame>,
}

enum Body {
    /// rows × cols of curve panels
    Curves { cols: usize, panels: Vec<Panel> },
    /// Fig. 13
    TimeLapse { robots: Vec<Robot> },
}

struct Plot {
    title: String,
    legend: Vec<LegendItem>,
    body: Body,
    /// runs that stopped early, drawn as far as they got
    footnotes: Vec<String>,
}

// ---------------------------------------------------------------------------
// building each figure from the runs

fn build(fig: u32, runs: &Runs, notes: &mut Vec<String>, name: &str) -> Result<Plot, String> {
    let mode = mode_title(runs.mode);
    match fig {
        9 => responses(
            runs,
            notes,
            name,
            Experiment::E1,
            &[40.0, 80.0],
            "θ_b",
            format!("Fig. 9 — E1 yaw bending: torso responses, PT vs R3 ({mode})"),
        ),
        10 => sweep(
            runs,
            notes,
            name,
            Experiment::E1,
            5,
            "net torso yaw φz (deg)",
            "tail bending angle θ_b (deg)",
            format!("Fig. 10 — E1: net torso yaw vs bending angle θ_b ({mode})"),
        ),
        11 => responses(
            runs,
            notes,
            name,
            Experiment::E2,
            &[40.0, 80.0],
            "θ_com",
            format!("Fig. 11 — E2 pure rolling: torso responses, PT vs R3 ({mode})"),
        ),
        12 => sweep(
            runs,
            notes,
            name,
            Experiment::E2,
            4,
            "net torso roll φy (deg)",
            "tail COM angle θ_com (deg)",
            format!("Fig. 12 — E2: net torso roll vs COM angle θ_com ({mode})"),
        ),
        13 => time_lapse(runs, format!("Fig. 13 — E3 coupled rolling: time-lapse, one frame every 0.06 s, fading with time ({mode})")),
        14 => responses(
            runs,
            notes,
            name,
            Experiment::E3,
            &[],
            "",
            format!("Fig. 14 — E3 coupled rolling: torso responses, PT vs R3 ({mode})"),
        ),
        15 => e4_response(runs, mode),
        16 => e4_errors(runs, mode),
        _ => Err(format!("no figure {fig}")),
    }
}

fn series_of(r: &RunResult, f: impl Fn(usize) -> f64) -> Vec<(f64, f64)> {
    r.t.iter().enumerate().map(|(i, &t)| (t, f(i))).collect()
}

/// Fig. 9, 11, 14: one row per angle (none for E3), angles left, rates right.
fn responses(
    runs: &Runs,
    notes: &mut Vec<String>,
    name: &str,
    e: Experiment,
    angles: &[f64],
    angle_name: &str,
    title: String,
) -> Result<Plot, String> {
    let rows: Vec<Option<f64>> = if angles.is_empty() {
        vec![None]
    } else {
        angles.iter().map(|&a| Some(a)).collect()
    };
    let mut panels = vec![];
    let mut any_r3d = false;
    let mut why = vec![];
    for a in rows {
        let (pt, r3) = match (
            runs.get_drawn(e, Variant::Pt, a, false),
            runs.get_drawn(e, Variant::R3, a, false),
        ) {
            (Ok(pt), Ok(r3)) => (pt, r3),
            (p, r) => {
                let w: Vec<String> = [p.err(), r.err()].into_iter().flatten().collect();
                why.push(w.join("; "));
                continue;
            }
        };
        let mut set = vec![(Variant::Pt, pt), (Variant::R3, r3)];
        match runs.get_drawn(e, Variant::R3d, a, false) {
            Ok(r) => {
                set.push((Variant::R3d, r));
                any_r3d = true;
            }
            Err(w) => notes.push(format!("{name}: without R3d: {w}")),
        }
        let prefix = a.map_or(String::new(), |a| format!("{angle_name} = {a}°: "));
        for rates in [false, true] {
            let mut lines = vec![];
            for &(k, _, color) in &ANGLES {
                for &(v, r) in &set {
                    let pts = if rates {
                        series_of(r, |i| r.qd[i][k].to_degrees())
                    } else {
                        series_of(r, |i| r.q[i][k].to_degrees())
                    };
                    lines.push(Line {
                        pts,
                        color,
                        dash: variant_dash(v),
                        marker: None,
                    });
                }
            }
            panels.push(Panel {
                title: format!(
                    "{prefix}{}",
                    if rates {
                        "torso angular rates"
                    } else {
                        "torso angles"
                    }
                ),
                x_desc: "time t (s)".into(),
                y_desc: if rates { "rate (deg/s)" } else { "angle (deg)" }.into(),
                lines,
                include_zero: true,
                x_range: None,
            });
        }
    }
    if panels.is_empty() {
        return Err(why.join("; "));
    }
    if !why.is_empty() {
        notes.push(format!("{name}: rows left out: {}", why.join("; ")));
    }
    let mut legend: Vec<LegendItem> = ANGLES
        .iter()
        .map(|&(_, n, c)| LegendItem::line(n, c, Dash::Solid))
        .collect();
    let mut vs = vec![Variant::Pt, Variant::R3];
    if any_r3d {
        vs.push(Variant::R3d);
    }
    legend.extend(
        vs.into_iter()
            .map(|v| LegendItem::line(v.label(), C_BLACK, variant_dash(v))),
    );
    Ok(Plot {
        title,
        legend,
        body: Body::Curves { cols: 2, panels },
        footnotes: vec![],
    })
}

/// Fig. 10, 12: net rotation of coordinate k against the experiment's angle.
#[allow(clippy::too_many_arguments)]
fn sweep(
    runs: &Runs,
    notes: &mut Vec<String>,
    name: &str,
    e: Experiment,
    k: usize,
    y_desc: &str,
    x_desc: &str,
    title: String,
) -> Result<Plot, String> {
    let mut lines = vec![];
    let mut legend = vec![];
    for v in [Variant::Pt, Variant::R3, Variant::R3d] {
        let rs = runs.sweep(e, v, notes, name);
        if rs.is_empty() {
            if v != Variant::R3d {
                return Err(format!(
                    "no completed {} {} run",
                    e.name().to_uppercase(),
                    v.label()
                ));
            }
            continue;
        }
        let pts = rs
            .iter()
            .map(|r| (r.spec.angle_deg, r.net_deg(k)))
            .collect();
        let (color, dash, marker) = (variant_color(v), variant_dash(v), Some(variant_marker(v)));
        lines.push(Line {
            pts,
            color,
            dash,
            marker,
        });
        legend.push(LegendItem {
            label: v.label().into(),
            color,
            dash,
            marker,
            alpha: 1.0,
        });
    }
    let xs: Vec<f64> = lines
        .iter()
        .flat_map(|l| l.pts.iter().map(|p| p.0))
        .collect();
    let (lo, hi) = (
        xs.iter().copied().fold(f64::INFINITY, f64::min),
        xs.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    );
    let x_range = (lo.min(0.0).min(hi - 10.0))..(hi + 5.0);
    let panel = Panel {
        title: String::new(),
        x_desc: x_desc.into(),
        y_desc: y_desc.into(),
        lines,
        include_zero: true,
        x_range: Some(x_range),
    };
    Ok(Plot {
        title,
        legend,
        body: Body::Curves {
            cols: 1,
            panels: vec![panel],
        },
        footnotes: vec![],
    })
}

/// Fig. 13: the skeletons of PT and R3 at t = 0, 0.06, … s.
fn time_lapse(runs: &Runs, title: String) -> Result<Plot, String> {
    let mut robots = vec![];
    let mut times = vec![];
    for (v, color) in [(Variant::Pt, C_BLUE), (Variant::R3, C_VERMILLION)] {
        let r = runs.get_drawn(Experiment::E3, v, None, false)?;
        let model = Model::builtin(v.tail());
        let t_end = *r.t.last().unwrap_or(&0.0);
        let mut frames = vec![];
        let mut k = 0;
        loop {
            let tk = 0.06 * k as f64;
            if tk > t_end + 1e-9 {
                break;
            }
            let i = nearest(&r.t, tk);
            let sk = model.skeleton(&r.q[i]);
            let p = |x: &nalgebra::Vector3<f64>| [x.x, x.y, x.z];
            frames.push(Frame {
                t: r.t[i],
                torso: sk
                    .torso
                    .iter()
                    .chain(std::iter::once(&sk.torso[0]))
                    .map(p)
                    .collect(),
                legs: sk.legs.iter().map(|l| l.iter().map(p).collect()).collect(),
                tail: sk.tail.iter().map(p).collect(),
            });
            k += 1;
        }
        if frames.len() > times.len() {
            times = frames.iter().map(|f| f.t).collect();
        }
        robots.push(Robot {
            label: v.label(),
            tail_color: color,
            frames,
        });
    }
    let n = times.len();
    let mut legend = vec![
        LegendItem::line("torso", C_BLACK, Dash::Solid),
        LegendItem::line("legs", C_GREY, Dash::Solid),
    ];
    for (j, t) in times.iter().enumerate() {
        legend.push(LegendItem {
            label: format!("t = {t:.2} s"),
            color: C_BLACK,
            dash: Dash::Solid,
            marker: Some(Marker::Circle),
            alpha: fade(j, n),
        });
    }
    Ok(Plot {
        title,
        legend,
        body: Body::TimeLapse { robots },
        footnotes: vec![],
    })
}

/// Opacity of frame j of n: opaque first, fading to 0.3.
fn fade(j: usize, n: usize) -> f64 {
    if n <= 1 {
        1.0
    } else {
        1.0 - 0.7 * j as f64 / (n - 1) as f64
    }
}

fn nearest(t: &[f64], x: f64) -> usize {
    (0..t.len())
        .min_by(|&a, &b| (t[a] - x).abs().total_cmp(&(t[b] - x).abs()))
        .unwrap_or(0)
}

/// Curvatures of each sample of a run: (actual, target), segment-major.
fn run_curvatures(r: &RunResult) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let model = Model::builtin(r.spec.variant.tail());
    let act: Vec<Vec<f64>> = r.q.iter().map(|q| curvatures(&model, &q[6..])).collect();
    let tgt: Vec<Vec<f64>> = r.target.iter().map(|d| curvatures(&model, d)).collect();
    let segs = act.first().map_or(0, |c| c.len());
    let by_seg = |x: &Vec<Vec<f64>>| {
        (0..segs)
            .map(|s| x.iter().map(|c| c[s]).collect())
            .collect()
    };
    (by_seg(&act), by_seg(&tgt))
}

/// Fig. 15: torso pitch and both segments' curvature, R3 vs USR, targets dashed.
fn e4_response(runs: &Runs, mode: &str) -> Result<Plot, String> {
    let set: Vec<(Variant, &RunResult)> = [Variant::R3, Variant::Usrt]
        .into_iter()
        .map(|v| {
            runs.get_drawn(Experiment::E4, v, None, false)
                .map(|r| (v, r))
        })
        .collect::<Result<_, _>>()?;
    let title = format!(
        "Fig. 15 — E4 pitch bending ({} s, free torso): R3 vs USR ({mode})",
        set[0].1.spec.duration
    );
    let mut pitch = vec![];
    let mut seg: Vec<Vec<Line>> = vec![vec![], vec![]];
    let mut targets: Vec<Vec<(Variant, Curve)>> = vec![vec![], vec![]];
    for &(v, r) in &set {
        pitch.push(Line {
            pts: series_of(r, |i| r.q[i][3].to_degrees()),
            color: variant_color(v),
            dash: Dash::Solid,
            marker: None,
        });
        let (act, tgt) = run_curvatures(r);
        for s in 0..2.min(act.len()) {
            seg[s].push(Line {
                pts: series_of(r, |i| act[s][i]),
                color: variant_color(v),
                dash: Dash::Solid,
                marker: None,
            });
            targets[s].push((v, series_of(r, |i| tgt[s][i])));
        }
    }
    // one black dashed target when both tails plan the same curvature, else one per tail
    let mut shared = true;
    for (s, lines) in seg.iter_mut().enumerate() {
        let same = targets[s].len() == 2 && same_curve(&targets[s][0].1, &targets[s][1].1);
        shared &= same;
        if same {
            lines.push(Line {
                pts: targets[s][0].1.clone(),
                color: C_BLACK,
                dash: Dash::Dashed,
                marker: None,
            });
        } else {
            for (v, pts) in &targets[s] {
                lines.push(Line {
                    pts: pts.clone(),
                    color: variant_color(*v),
                    dash: Dash::Dashed,
                    marker: None,
                });
            }
        }
    }
    let [s1, s2]: [Vec<Line>; 2] = seg
        .try_into()
        .map_err(|_| "two segments expected".to_string())?;
    let curv = |title: &str, lines| Panel {
        title: title.into(),
        x_desc: "time t (s)".into(),
        y_desc: "curvature (m⁻¹)".into(),
        lines,
        include_zero: true,
        x_range: None,
    };
    let panels = vec![
        Panel {
            title: "torso pitch φx".into(),
            x_desc: "time t (s)".into(),
            y_desc: "pitch (deg)".into(),
            lines: pitch,
            include_zero: true,
            x_range: None,
        },
        curv("segment 1 curvature", s1),
        curv("segment 2 curvature", s2),
    ];
    let mut legend = vec![
        LegendItem::line("R3", variant_color(Variant::R3), Dash::Solid),
        LegendItem::line("USR", variant_color(Variant::Usrt), Dash::Solid),
    ];
    if shared {
        legend.push(LegendItem::line("target", C_BLACK, Dash::Dashed));
    } else {
        legend.push(LegendItem::line(
            "R3 target",
            variant_color(Variant::R3),
            Dash::Dashed,
        ));
        legend.push(LegendItem::line(
            "USR target",
            variant_color(Variant::Usrt),
            Dash::Dashed,
        ));
    }
    Ok(Plot {
        title,
        legend,
        body: Body::Curves { cols: 3, panels },
        footnotes: vec![],
    })
}

fn same_curve(a: &[(f64, f64)], b: &[(f64, f64)]) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(p, q)| (p.0 - q.0).abs() < 1e-12 && (p.1 - q.1).abs() < 1e-9 * (1.0 + p.1.abs()))
}

/// Fig. 16: curvature tracking errors (target − actual), R3 vs USR.
fn e4_errors(runs: &Runs, mode: &str) -> Result<Plot, String> {
    let get = |fixed| -> Result<Vec<(Variant, &RunResult)>, String> {
        [Variant::R3, Variant::Usrt]
            .into_iter()
            .map(|v| {
                runs.get_drawn(Experiment::E4, v, None, fixed)
                    .map(|r| (v, r))
            })
            .collect()
    };
    let (set, which) = match get(true) {
        Ok(s) => (s, "torso held fixed"),
        Err(_) => (get(false)?, "free torso"),
    };
    let which = format!("{} s runs, {which}", set[0].1.spec.duration);
    let mut panels: Vec<Panel> = (1..=2)
        .map(|s| Panel {
            title: format!("segment {s}"),
            x_desc: "time t (s)".into(),
            y_desc: "curvature error, target − actual (m⁻¹)".into(),
            lines: vec![],
            include_zero: true,
            x_range: None,
        })
        .collect();
    let mut means: Vec<Vec<String>> = vec![vec![], vec![]];
    for &(v, r) in &set {
        let (act, tgt) = run_curvatures(r);
        for s in 0..2.min(act.len()) {
            let pts = series_of(r, |i| tgt[s][i] - act[s][i]);
            let mean = pts.iter().map(|p| p.1).sum::<f64>() / pts.len() as f64;
            let m = tick(mean, 2);
            let sign = if m.starts_with('−') || m == "0.00" {
                ""
            } else {
                "+"
            };
            means[s].push(format!("{} {sign}{m}", v.label()));
            panels[s].lines.push(Line {
                pts,
                color: variant_color(v),
                dash: Dash::Solid,
                marker: None,
            });
        }
    }
    for (s, p) in panels.iter_mut().enumerate() {
        p.title = format!(
            "segment {} — mean error: {} m⁻¹",
            s + 1,
            means[s].join(", ")
        );
    }
    let legend = vec![
        LegendItem::line("R3", variant_color(Variant::R3), Dash::Solid),
        LegendItem::line("USR", variant_color(Variant::Usrt), Dash::Solid),
    ];
    Ok(Plot {
        title: format!("Fig. 16 — E4: curvature tracking errors, R3 vs USR ({which}; {mode})"),
        legend,
        body: Body::Curves { cols: 2, panels },
        footnotes: vec![],
    })
}

// ---------------------------------------------------------------------------
// drawing, the same code for SVG and bitmap

type DResult<T = ()> = Result<T, Box<dyn std::error::Error + Send + Sync>>;
type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

const TITLE_H: u32 = 50;
const LEGEND_H: u32 = 40;
const PANEL_TITLE_H: u32 = 30;
const FOOTNOTE_H: u32 = 24;
const LINE_W: u32 = 3;
const MARGIN: u32 = 14;
const X_LABEL_AREA: u32 = 56;
const Y_LABEL_AREA: u32 = 84;

fn font(size: u32) -> TextStyle<'static> {
    (FAMILY, size).into_font().color(&C_BLACK)
}

fn write_plot(
    plot: &Plot,
    size: (u32, u32),
    out: &Path,
    name: &str,
) -> Result<Vec<PathBuf>, PlotError> {
    let draw_err = |e: Box<dyn std::error::Error + Send + Sync>| PlotError::Draw {
        figure: name.into(),
        message: e.to_string(),
    };
    let svg_path = out.join(format!("{name}.svg"));
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        draw_plot(plot, &root).map_err(draw_err)?;
        root.present().map_err(|e| draw_err(e.into()))?;
    }
    quadtail_model::file::write_atomic(&svg_path, svg.as_bytes()).map_err(|source| {
        PlotError::Write {
            path: svg_path.clone(),
            source,
        }
    })?;

    let png_path = out.join(format!("{name}.png"));
    let mut buf = vec![255u8; size.0 as usize * size.1 as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buf, size).into_drawing_area();
        draw_plot(plot, &root).map_err(draw_err)?;
        root.present().map_err(|e| draw_err(e.into()))?;
    }
    let bytes = encode_png(&buf, size).map_err(|e| PlotError::Png {
        path: png_path.clone(),
        message: e.to_string(),
    })?;
    quadtail_model::file::write_atomic(&png_path, &bytes).map_err(|source| PlotError::Write {
        path: png_path.clone(),
        source,
    })?;
    Ok(vec![svg_path, png_path])
}

fn encode_png(rgb: &[u8], (w, h): (u32, u32)) -> Result<Vec<u8>, png::EncodingError> {
    let mut bytes = Vec::new();
    let mut enc = png::Encoder::new(&mut bytes, w, h);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut wr = enc.write_header()?;
    wr.write_image_data(rgb)?;
    wr.finish()?;
    Ok(bytes)
}

fn draw_plot<DB: DrawingBackend>(plot: &Plot, root: &DrawingArea<DB, Shift>) -> DResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let (title, rest) = root.split_vertically(TITLE_H);
    let (w, _) = title.dim_in_pixel();
    title.draw(&Text::new(
        plot.title.clone(),
        (w as i32 / 2, TITLE_H as i32 / 2 + 4),
        font(26).pos(Pos::new(HPos::Center, VPos::Center)),
    ))?;
    let (legend, body) = rest.split_vertically(LEGEND_H);
    draw_legend(&legend, &plot.legend)?;
    let body = if plot.footnotes.is_empty() {
        body
    } else {
        let (_, h) = body.dim_in_pixel();
        let (body, foot) =
            body.split_vertically(h.saturating_sub(FOOTNOTE_H * plot.footnotes.len() as u32 + 6));
        let style = font(17).color(&RGBColor(170, 30, 30));
        let (w, _) = foot.dim_in_pixel();
        for (i, f) in plot.footnotes.iter().enumerate() {
            let y = (FOOTNOTE_H * i as u32 + FOOTNOTE_H / 2) as i32;
            // shortened to the figure's width (the report has it whole)
            let mut f = f.clone();
            while f.chars().count() > 20
                && foot.estimate_text_size(&format!("Note: {f}"), &style)?.0 + 32 > w
            {
                f = f.chars().take(f.chars().count() - 4).collect::<String>() + "…";
                f = f.replacen("……", "…", 1);
            }
            foot.draw(&Text::new(
                format!("Note: {f}"),
                (16, y),
                style.pos(Pos::new(HPos::Left, VPos::Center)),
            ))?;
        }
        body
    };
    match &plot.body {
        Body::Curves { cols, panels } => {
            let rows = panels.len().div_ceil(*cols);
            let areas = body.margin(0, 6, 6, 10).split_evenly((rows, *cols));
            for (p, a) in panels.iter().zip(&areas) {
                draw_panel(a, p)?;
            }
        }
        Body::TimeLapse { robots } => draw_time_lapse(&body.margin(0, 6, 6, 10), robots)?,
    }
    Ok(())
}

fn draw_legend<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, items: &[LegendItem]) -> DResult
where
    DB::ErrorType: 'static,
{
    const SAMPLE: i32 = 46;
    const GAP: i32 = 8;
    const SPACE: i32 = 30;
    let style = font(19);
    let widths: Vec<i32> = items
        .iter()
        .map(|it| {
            area.estimate_text_size(&it.label, &style)
                .map(|(w, _)| SAMPLE + GAP + w as i32)
        })
        .collect::<Result<_, _>>()?;
    let total: i32 = widths.iter().sum::<i32>() + SPACE * (items.len() as i32 - 1).max(0);
    let (w, h) = area.dim_in_pixel();
    let mut x = (w as i32 - total).max(0) / 2;
    let y = h as i32 / 2;
    for (it, wd) in items.iter().zip(widths) {
        let color = it.color.mix(it.alpha);
        draw_sample(area, (x, y), SAMPLE, color, it.dash, it.marker)?;
        area.draw(&Text::new(
            it.label.clone(),
            (x + SAMPLE + GAP, y),
            style.pos(Pos::new(HPos::Left, VPos::Center)),
        ))?;
        x += wd + SPACE;
    }
    Ok(())
}

/// A legend sample: a short line in the item's dash, with its marker in the middle.
fn draw_sample<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    (x, y): (i32, i32),
    len: i32,
    color: RGBAColor,
    dash: Dash,
    marker: Option<Marker>,
) -> DResult
where
    DB::ErrorType: 'static,
{
    let style = color.stroke_width(LINE_W);
    let pts = vec![(x, y), (x + len, y)];
    match dash {
        Dash::Solid => area.draw(&PathElement::new(pts, style))?,
        Dash::Dashed => area.draw(&DashedPathElement::new(pts, 12, 7, style))?,
        Dash::Dotted => area.draw(&DashedPathElement::new(pts, 3, 6, style))?,
        Dash::None => {}
    }
    if let Some(m) = marker {
        draw_marker(area, (x + len / 2, y), color, m)?;
    }
    Ok(())
}

fn draw_marker<DB: DrawingBackend, CT: CoordTranslate>(
    area: &DrawingArea<DB, CT>,
    at: CT::From,
    color: RGBAColor,
    m: Marker,
) -> DResult
where
    DB::ErrorType: 'static,
    CT::From: Clone,
{
    match m {
        Marker::Circle => area.draw(&Circle::new(at, 7, color.filled()))?,
        Marker::Triangle => area.draw(&TriangleMarker::new(at, 9, color.filled()))?,
        Marker::Cross => area.draw(&Cross::new(at, 7, color.stroke_width(LINE_W)))?,
        Marker::Dot => area.draw(&Circle::new(at, 4, color.filled()))?,
        Marker::Ring => area.draw(&Circle::new(at, 11, color.stroke_width(LINE_W)))?,
    }
    Ok(())
}

/// Splits off a panel's title band and draws the title.
fn panel_title<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
) -> DResult<DrawingArea<DB, Shift>>
where
    DB::ErrorType: 'static,
{
    if title.is_empty() {
        return Ok(area.clone());
    }
    let (top, rest) = area.split_vertically(PANEL_TITLE_H);
    let (w, h) = top.dim_in_pixel();
    let x = (Y_LABEL_AREA as i32 + MARGIN as i32 + w as i32) / 2;
    top.draw(&Text::new(
        title.to_string(),
        (x, h as i32 / 2 + 2),
        font(21).pos(Pos::new(HPos::Center, VPos::Center)),
    ))?;
    Ok(rest)
}

fn chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    x: Range<f64>,
    y: Range<f64>,
) -> DResult<Chart<'a, DB>>
where
    DB::ErrorType: 'static,
{
    Ok(ChartBuilder::on(area)
        .margin(MARGIN)
        .margin_right(MARGIN + 10)
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(Y_LABEL_AREA)
        .build_cartesian_2d(x, y)?)
}

/// Decimals for the tick labels of an axis spanning `r` (≈ 8 labels, 1-2-5 steps).
fn tick_decimals(r: &Range<f64>) -> usize {
    let raw = ((r.end - r.start).abs() / 8.0).max(1e-12);
    let p = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * p)
        .find(|&st| st >= raw * (1.0 - 1e-9))
        .unwrap_or(10.0 * p);
    (-step.log10().floor()).max(0.0) as usize
}

/// A tick label: fixed decimals, no "−0", a typographic minus.
fn tick(v: f64, dec: usize) -> String {
    let s = format!("{v:.dec$}");
    if s.trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        return format!("{:.dec$}", 0.0);
    }
    s.replacen('-', "−", 1)
}

fn mesh<DB: DrawingBackend>(
    c: &mut Chart<DB>,
    x_desc: &str,
    y_desc: &str,
    negate_y: bool,
) -> DResult
where
    DB::ErrorType: 'static,
{
    let (dx, dy) = (tick_decimals(&c.x_range()), tick_decimals(&c.y_range()));
    let sy = if negate_y { -1.0 } else { 1.0 };
    let fx = move |v: &f64| tick(*v, dx);
    let fy = move |v: &f64| tick(sy * *v, dy);
    c.configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style(font(17))
        .axis_desc_style(font(19))
        .bold_line_style(RGBColor(218, 218, 218))
        .light_line_style(RGBColor(243, 243, 243))
        .max_light_lines(1)
        .axis_style(C_BLACK.stroke_width(2))
        .x_labels(8)
        .y_labels(8)
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .draw()?;
    Ok(())
}

fn padded(lo: f64, hi: f64, frac: f64) -> Range<f64> {
    let (lo, hi) = if lo.is_finite() && hi.is_finite() {
        (lo, hi)
    } else {
        (-1.0, 1.0)
    };
    let span = hi - lo;
    if span < 1e-9 * (1.0 + lo.abs().max(hi.abs())) {
        let d = 1e-3_f64.max(0.1 * lo.abs());
        return (lo - d)..(hi + d);
    }
    (lo - frac * span)..(hi + frac * span)
}

fn draw_panel<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, p: &Panel) -> DResult
where
    DB::ErrorType: 'static,
{
    let area = panel_title(area, &p.title)?;
    let all = || {
        p.lines
            .iter()
            .flat_map(|l| l.pts.iter())
            .filter(|q| q.0.is_finite() && q.1.is_finite())
    };
    let x = p.x_range.clone().unwrap_or_else(|| {
        let (lo, hi) = all().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), q| {
            (a.min(q.0), b.max(q.0))
        });
        if lo.is_finite() && hi > lo {
            lo..hi
        } else {
            0.0..1.0
        }
    });
    let (mut lo, mut hi) = all().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), q| {
        (a.min(q.1), b.max(q.1))
    });
    if p.include_zero {
        lo = lo.min(0.0);
        hi = hi.max(0.0);
    }
    let y = padded(lo, hi, 0.07);
    let mut c = chart(&area, x.clone(), y)?;
    mesh(&mut c, &p.x_desc, &p.y_desc, false)?;
    if lo < 0.0 && hi > 0.0 {
        c.draw_series(LineSeries::new(
            [(x.start, 0.0), (x.end, 0.0)],
            C_GREY.stroke_width(1),
        ))?;
    }
    for l in &p.lines {
        let pts: Vec<(f64, f64)> = l
            .pts
            .iter()
            .copied()
            .filter(|q| q.0.is_finite() && q.1.is_finite())
            .collect();
        let style = l.color.stroke_width(LINE_W);
        match l.dash {
            Dash::Solid => c.draw_series(LineSeries::new(pts.clone(), style))?,
            Dash::Dashed => c.draw_series(DashedLineSeries::new(pts.clone(), 12, 7, style))?,
            Dash::Dotted => c.draw_series(DashedLineSeries::new(pts.clone(), 3, 6, style))?,
            Dash::None => c.draw_series(std::iter::empty::<PathElement<(f64, f64)>>())?,
        };
        if let Some(m) = l.marker {
            for q in pts {
                draw_marker(c.plotting_area(), q, l.color.mix(1.0), m)?;
            }
        }
    }
    Ok(())
}

/// Fig. 13: columns = robots, rows = side view (y–z, seen from +x) and top
/// view (seen from above, y to the right and x downwards), all panels at one
/// common scale (equal axes, the y axis shared), so the robots compare directly.
fn draw_time_lapse<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, robots: &[Robot]) -> DResult
where
    DB::ErrorType: 'static,
{
    type Proj = fn(&[f64; 3]) -> (f64, f64);
    // (projection, title, vertical axis label, vertical labels negated)
    let views: [(Proj, &str, &str, bool); 2] = [
        (|q| (q[1], q[2]), "side view (y–z)", "z (m)", false),
        (
            |q| (q[1], -q[0]),
            "top view (x–y, from above)",
            "x (m)",
            true,
        ),
    ];
    let points = || {
        robots
            .iter()
            .flat_map(|r| &r.frames)
            .flat_map(|f| f.torso.iter().chain(f.legs.iter().flatten()).chain(&f.tail))
    };
    let hull = |proj: Proj| {
        points().map(proj).fold(
            (
                (f64::INFINITY, f64::NEG_INFINITY),
                (f64::INFINITY, f64::NEG_INFINITY),
            ),
            |(bx, by), (x, y)| ((bx.0.min(x), bx.1.max(x)), (by.0.min(y), by.1.max(y))),
        )
    };
    let pad = 0.04;
    let (hy, hz) = hull(views[0].0);
    let (_, hx) = hull(views[1].0);
    let by = (hy.0 - pad, hy.1 + pad);
    let vb = [(hz.0.min(0.0) - pad, hz.1 + pad), (hx.0 - pad, hx.1 + pad)]; // side view: the ground too
    let span = |r: (f64, f64)| (r.1 - r.0).max(1e-3);
    // pixels taken by each chart's margins, label areas and title: the rest is data
    let fixed_w = (Y_LABEL_AREA + 2 * MARGIN + 10) as f64;
    let fixed_h = (X_LABEL_AREA + 2 * MARGIN + PANEL_TITLE_H) as f64;
    let (w, h) = area.dim_in_pixel();
    let cols = robots.len().max(1);
    let col_w = (w as usize / cols) as f64;
    // common scale (px/m): the y span fits a column, both views a column's height
    let s = ((col_w - fixed_w) / span(by))
        .min((h as f64 - 2.0 * fixed_h) / (span(vb[0]) + span(vb[1])));
    let spare = (h as f64 - 2.0 * fixed_h - s * (span(vb[0]) + span(vb[1]))).max(0.0);
    let top_h = (fixed_h + s * span(vb[0]) + spare / 2.0).round() as u32;
    let columns = area.split_evenly((1, cols));
    for (r, col) in robots.iter().zip(&columns) {
        let (upper, lower) = col.split_vertically(top_h);
        for (v, panel) in [upper, lower].iter().enumerate() {
            let (proj, name, vdesc, negate) = views[v];
            let inner = panel_title(panel, &format!("{} — {name}", r.label))?;
            let (pw, ph) = inner.dim_in_pixel();
            let dw = (pw as f64 - fixed_w).max(1.0) / s;
            let dh = (ph as f64 - (fixed_h - PANEL_TITLE_H as f64)).max(1.0) / s;
            let cx = 0.5 * (by.0 + by.1);
            let cy = 0.5 * (vb[v].0 + vb[v].1);
            let xr = (cx - dw / 2.0)..(cx + dw / 2.0);
            let mut c = chart(&inner, xr.clone(), (cy - dh / 2.0)..(cy + dh / 2.0))?;
            mesh(&mut c, "y (m)", vdesc, negate)?;
            if v == 0 {
                let ground = RGBColor(140, 110, 80).stroke_width(2);
                c.draw_series(LineSeries::new([(xr.start, 0.0), (xr.end, 0.0)], ground))?;
            }
            let n = r.frames.len();
            // latest frame first, so the opaque start stays on top
            for (j, f) in r.frames.iter().enumerate().rev() {
                let a = fade(j, n);
                let pr = |pts: &[[f64; 3]]| -> Vec<(f64, f64)> { pts.iter().map(proj).collect() };
                for leg in &f.legs {
                    c.draw_series(LineSeries::new(pr(leg), C_GREY.mix(a).stroke_width(2)))?;
                }
                c.draw_series(LineSeries::new(
                    pr(&f.torso),
                    C_BLACK.mix(a).stroke_width(LINE_W),
                ))?;
                let tail = pr(&f.tail);
                c.draw_series(LineSeries::new(
                    tail.clone(),
                    r.tail_color.mix(a).stroke_width(LINE_W + 1),
                ))?;
                if let Some(&tip) = tail.last() {
                    c.draw_series(std::iter::once(Circle::new(
                        tip,
                        6,
                        r.tail_color.mix(a).filled(),
                    )))?;
                }
            }
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------
// Pareto fronts of a sweep (`quadtail pareto`)

/// The pixel size of `pareto.{svg,png}` with `panels` panels in a row.
pub fn pareto_size(panels: usize) -> (u32, u32) {
    (520 * panels.max(2) as u32, 660)
}

fn tail_color(t: quadtail_model::TailKind) -> RGBColor {
    use quadtail_model::TailKind;
    match t {
        TailKind::Pendulum => C_BLUE,
        TailKind::R3 => C_VERMILLION,
        TailKind::Usrt => C_GREEN,
    }
}

/// `c` mixed with white: a fainter colour that stays opaque in both backends.
fn light(c: RGBColor, keep: f64) -> RGBColor {
    let f = |x: u8| (255.0 - (255.0 - x as f64) * keep).round() as u8;
    RGBColor(f(c.0), f(c.1), f(c.2))
}

/// `out/pareto.svg` and `out/pareto.png`, net rotation up: the tail-mass
/// fronts of every tail in one panel, then the peak-input front of each
/// tail in a panel of its own (their inputs are not in one unit); per tail
/// its designs as light dots, its front as a staircase with markers, its
/// shipped tail ringed in black.
pub fn write_pareto(
    groups: &[crate::pareto::Group],
    experiment: &str,
    out: &Path,
) -> Result<Vec<PathBuf>, PlotError> {
    use crate::pareto::{front, Cost};
    register_font()?;
    let mut panels = Vec::new();
    let mut sets: Vec<(Cost, Vec<&crate::pareto::Group>)> =
        vec![(Cost::TailMass, groups.iter().collect())];
    sets.extend(groups.iter().map(|g| (Cost::PeakInput, vec![g])));
    for (c, set) in sets {
        let mut lines = Vec::new();
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for &g in &set {
            let color = tail_color(g.tail);
            let pts = g.points(c);
            for p in &pts {
                (lo, hi) = (lo.min(p.0), hi.max(p.0));
            }
            lines.push(Line {
                pts: pts.clone(),
                color: light(color, 0.35),
                dash: Dash::None,
                marker: Some(Marker::Dot),
            });
            let on: Curve = front(&pts).into_iter().map(|i| pts[i]).collect();
            let mut stairs = Curve::new();
            for (k, p) in on.iter().enumerate() {
                if k > 0 {
                    stairs.push((p.0, on[k - 1].1));
                }
                stairs.push(*p);
            }
            lines.push(Line {
                pts: stairs,
                color,
                dash: Dash::Solid,
                marker: None,
            });
            lines.push(Line {
                pts: on,
                color,
                dash: Dash::None,
                marker: Some(Marker::Circle),
            });
            if let Some(d) = g.shipped_design() {
                let p = (c.of(d), d.net_rotation);
                (lo, hi) = (lo.min(p.0), hi.max(p.0));
                lines.push(Line {
                    pts: vec![p],
                    color: C_BLACK,
                    dash: Dash::None,
                    marker: Some(Marker::Ring),
                });
            }
        }
        let (title, x_desc) = match (c, set.as_slice()) {
            (Cost::PeakInput, [g]) => (
                format!("{}: {}", g.label(), c.title()),
                format!("peak tail input ({})", crate::pareto::input_units(g.tail)),
            ),
            _ => (c.title().to_string(), c.axis().to_string()),
        };
        panels.push(Panel {
            title,
            x_desc,
            y_desc: "net torso rotation (°)".into(),
            lines,
            include_zero: false,
            x_range: Some(padded(lo, hi, 0.04)),
        });
    }
    let mut legend = Vec::new();
    for g in groups {
        let color = tail_color(g.tail);
        legend.push(LegendItem {
            label: format!("{} designs", g.label()),
            color: light(color, 0.35),
            dash: Dash::None,
            marker: Some(Marker::Dot),
            alpha: 1.0,
        });
        legend.push(LegendItem {
            label: format!("{} front", g.label()),
            color,
            dash: Dash::Solid,
            marker: Some(Marker::Circle),
            alpha: 1.0,
        });
    }
    if groups.iter().any(|g| g.shipped_design().is_some()) {
        legend.push(LegendItem {
            label: "shipped tail (models/*.toml)".into(),
            color: C_BLACK,
            dash: Dash::None,
            marker: Some(Marker::Ring),
            alpha: 1.0,
        });
    }
    let size = pareto_size(panels.len());
    let plot = Plot {
        title: format!("Pareto fronts — {experiment}"),
        legend,
        body: Body::Curves {
            cols: panels.len(),
            panels,
        },
        footnotes: Vec::new(),
    };
    std::fs::create_dir_all(out).map_err(|source| PlotError::CreateDir {
        path: out.to_path_buf(),
        source,
    })?;
    write_plot(&plot, size, out, "pareto")
}
