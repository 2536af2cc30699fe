//! `reproduce`: every run of E1–E4 in both base modes, in parallel, one CSV
//! per run, and `summary.md` with each claim of the paper beside our numbers.

use crate::experiments::{curvatures, run, Experiment, RunResult, RunSpec, Variant};
use quadtail::control::CableLaw;
use quadtail::engine::Engine;
use quadtail_model::{BaseMode, Model};
use rayon::prelude::*;
use std::fmt::Write as _;
use std::io::Write;
use std::path::Path;

/// Builds the engine for a run (reference or generated).
pub type EngineFactory = dyn Fn(Variant, BaseMode) -> Result<Box<dyn Engine>, String> + Sync;

/// A run that could not even start (bad model, no gains…), or its result.
pub type Outcome = Result<RunResult, (RunSpec, String)>;

/// Runs every spec on the cores, calling `done` after each.
pub fn run_all(
    specs: &[RunSpec],
    engines: &EngineFactory,
    done: &(dyn Fn(&RunSpec) + Sync),
) -> Vec<Outcome> {
    specs
        .par_iter()
        .map(|s| {
            let r = engines(s.variant, s.mode)
                .and_then(|e| run(s, e.as_ref()))
                .map_err(|e| (*s, e));
            done(s);
            r
        })
        .collect()
}

/// Writes a study's folder `dir` (which must exist): `runs/<id>.csv` of
/// every run that started, Fig. 9–16 in `figures/`, and `summary.md` (the
/// summary and a note on the figures), whose text it returns.
pub fn write_study(outcomes: &[Outcome], modes: &[BaseMode], dir: &Path) -> Result<String, String> {
    let runs_dir = dir.join("runs");
    std::fs::create_dir_all(&runs_dir)
        .map_err(|e| format!("{}: cannot create: {e}", runs_dir.display()))?;
    for r in outcomes.iter().flatten() {
        write_run_csv(&runs_dir, r).map_err(|e| format!("{}: {e}", runs_dir.display()))?;
    }
    let results: Vec<_> = outcomes.iter().flatten().cloned().collect();
    let figures_dir = dir.join("figures");
    let figs =
        crate::plots::write_figures_report(&results, &figures_dir).map_err(|e| e.to_string())?;
    let mut text = summary(outcomes, modes);
    text += &format!(
        "\n## Figures\n\n{} files in `figures/` (Fig. 9–16 as SVG and PNG, per base mode).\n",
        figs.written.len()
    );
    for s in figs.skipped.iter().chain(&figs.notes) {
        text += &format!("- {s}\n");
    }
    let path = dir.join("summary.md");
    quadtail_model::file::write_atomic(&path, text.as_bytes())
        .map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(text)
}

/// One CSV per run: `t`, q, then each tail target `<name>_d` and its error
/// `<name>_err` (rad), the tail COM, and segment curvatures when the tail has them.
pub fn write_run_csv(dir: &Path, r: &RunResult) -> std::io::Result<()> {
    let model = Model::builtin(r.spec.variant.tail());
    let path = dir.join(format!("{}.csv", r.spec.id()));
    quadtail_model::file::write_atomic_with(&path, |w| write_run_rows(w, &model, r))
}

fn write_run_rows(w: &mut dyn Write, model: &Model, r: &RunResult) -> std::io::Result<()> {
    let tail = &r.coordinates[6..];
    let mut head = vec!["t".to_string()];
    head.extend(r.coordinates.iter().cloned());
    head.extend(tail.iter().map(|c| format!("{c}_d")));
    head.extend(tail.iter().map(|c| format!("{c}_err")));
    head.extend(["com_x", "com_y", "com_z"].map(String::from));
    let nseg = curvatures(model, &r.q[0][6..]).len();
    head.extend((1..=nseg).flat_map(|s| [format!("kappa{s}"), format!("kappa{s}_d")]));
    writeln!(w, "{}", head.join(","))?;
    for i in 0..r.t.len() {
        let (q, d) = (&r.q[i], &r.target[i]);
        let mut row = vec![r.t[i]];
        row.extend(q);
        row.extend(d);
        row.extend(d.iter().zip(&q[6..]).map(|(d, q)| d - q));
        row.extend(r.tail_com[i]);
        let (k, kd) = (curvatures(model, &q[6..]), curvatures(model, d));
        row.extend(k.iter().zip(&kd).flat_map(|(a, b)| [*a, *b]));
        writeln!(
            w,
            "{}",
            row.iter()
                .map(|x| x.to_string())
                .collect::<Vec<_>>()
                .join(",")
        )?;
    }
    Ok(())
}

/// The completed run of the study's cable law.
fn find(
    rs: &[RunResult],
    e: Experiment,
    v: Variant,
    angle: f64,
    mode: BaseMode,
    fixed: bool,
) -> Option<&RunResult> {
    find_law(rs, e, v, angle, mode, fixed, CableLaw::Loose)
}

fn find_law(
    rs: &[RunResult],
    e: Experiment,
    v: Variant,
    angle: f64,
    mode: BaseMode,
    fixed: bool,
    cable: CableLaw,
) -> Option<&RunResult> {
    rs.iter().find(|r| {
        let s = &r.spec;
        s.experiment == e
            && s.variant == v
            && s.mode == mode
            && s.fixed_torso == fixed
            && s.cable == cable
            && (e == Experiment::E3 || (s.angle_deg - angle).abs() < 1e-9)
            && r.completed()
    })
}

/// E4's USRT run of `cable` (20°).
fn usrt_e4(rs: &[RunResult], m: BaseMode, fixed: bool, cable: CableLaw) -> Option<&RunResult> {
    find_law(rs, Experiment::E4, Variant::Usrt, 20.0, m, fixed, cable)
}

/// `(|b| − |a|)/|a|` in percent.
fn pct(a: f64, b: f64) -> f64 {
    100.0 * (b.abs() - a.abs()) / a.abs()
}

/// One claim of the paper with what each mode measured.
pub struct Claim {
    pub claim: String,
    pub paper: String,
    /// per mode: (measured, holds?)
    pub measured: Vec<(BaseMode, String, Option<bool>)>,
}

const ROLL: usize = 4;
const PITCH: usize = 3;
const YAW: usize = 5;

/// The smallest angle from which on `|b| < |a|` at every angle measured.
fn crossover(rs: &[RunResult], e: Experiment, k: usize, v: Variant, mode: BaseMode) -> Option<f64> {
    let mut from = None;
    for i in (1..=8).rev() {
        let a = 10.0 * i as f64;
        let (p, r) = (
            find(rs, e, Variant::Pt, a, mode, false)?,
            find(rs, e, v, a, mode, false)?,
        );
        if r.net(k).abs() < p.net(k).abs() {
            from = Some(a);
        } else {
            break;
        }
    }
    from
}

/// A segment's curvature tracking error (target − actual, m⁻¹) over a run.
pub fn curvature_error(r: &RunResult, seg: usize) -> Vec<f64> {
    let model = Model::builtin(r.spec.variant.tail());
    r.q.iter()
        .zip(&r.target)
        .map(|(q, d)| curvatures(&model, d)[seg] - curvatures(&model, &q[6..])[seg])
        .collect()
}

/// Reversals of a signal by more than `tol` (hysteresis, so that round-off
/// wiggles do not count): a smooth sine over one period has two.
pub fn swings(e: &[f64], tol: f64) -> usize {
    let (mut n, mut dir, mut ext) = (0, 0.0f64, e.first().copied().unwrap_or(0.0));
    for &x in e {
        if dir == 0.0 {
            if (x - ext).abs() > tol {
                dir = (x - ext).signum();
                ext = x;
            }
        } else if (x - ext) * dir > 0.0 {
            ext = x;
        } else if (x - ext).abs() > tol {
            n += 1;
            dir = -dir;
            ext = x;
        }
    }
    n
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

/// Swings of both segments' curvature errors beyond `band` (m⁻¹).
fn segment_swings(r: &RunResult, band: f64) -> usize {
    (0..2).map(|s| swings(&curvature_error(r, s), band)).sum()
}

/// The swing count's band: 1 % of the planned curvature's amplitude.
fn swing_band(r: &RunResult) -> f64 {
    let model = Model::builtin(r.spec.variant.tail());
    0.01 * (r.target.iter())
        .map(|d| curvatures(&model, d)[0].abs())
        .fold(0.0, f64::max)
}

/// Per segment, the mean curvature error and its mean magnitude (m⁻¹).
fn curvature_stats(r: &RunResult) -> Vec<(f64, f64)> {
    (0..2)
        .map(|s| {
            let e = curvature_error(r, s);
            (
                mean(&e),
                mean(&e.iter().map(|v| v.abs()).collect::<Vec<_>>()),
            )
        })
        .collect()
}

fn show_stats(v: &[(f64, f64)]) -> String {
    v.iter()
        .map(|(a, b)| format!("{a:+.3} [{b:.3}]"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// E4's pitch row (0.3 s, torso free), the USRT on `cable`: the R3's extra
/// net torso pitch over the USRT's; holds when it is more.
fn e4_pitch(rs: &[RunResult], m: BaseMode, cable: CableLaw) -> Option<(String, bool)> {
    let (u, r) = (
        usrt_e4(rs, m, false, cable)?,
        find(rs, Experiment::E4, Variant::R3, 20.0, m, false)?,
    );
    let d = r.net_deg(PITCH).abs() - u.net_deg(PITCH).abs();
    Some((
        format!(
            "{d:+.2}° more ({:+.1} %; R3 {:+.2}°, USRT {:+.2}°)",
            pct(u.net(PITCH), r.net(PITCH)),
            r.net_deg(PITCH),
            u.net_deg(PITCH)
        ),
        d > 0.0,
    ))
}

/// E4's oscillation rows (1.2 s, torso held): swings of `a` and of `b` in
/// `b`'s band; holds when `a` swings more than twice as often.
fn more_swings(a: (&str, &RunResult), b: (&str, &RunResult)) -> (String, bool) {
    let band = swing_band(b.1);
    let (wa, wb) = (segment_swings(a.1, band), segment_swings(b.1, band));
    (
        format!("{} {wa} swings, {} {wb} (both segments)", a.0, b.0),
        wa > 2 * wb.max(1),
    )
}

/// R3's net change of coordinate k relative to PT's, in percent, with the
/// text `"+x % (PT a°, R3 b°); R3d y %"` (R3d when that run exists).
fn r3_vs_pt(
    rs: &[RunResult],
    e: Experiment,
    angle: f64,
    k: usize,
    m: BaseMode,
) -> Option<(f64, String)> {
    let p = find(rs, e, Variant::Pt, angle, m, false)?;
    let r = find(rs, e, Variant::R3, angle, m, false)?;
    let c = pct(p.net(k), r.net(k));
    let d = find(rs, e, Variant::R3d, angle, m, false).map_or(String::new(), |d| {
        format!("; R3d {:+.1} %", pct(p.net(k), d.net(k)))
    });
    Some((
        c,
        format!(
            "{c:+.1} % (PT {:+.2}°, R3 {:+.2}°){d}",
            p.net_deg(k),
            r.net_deg(k)
        ),
    ))
}

pub fn claims(rs: &[RunResult], modes: &[BaseMode]) -> Vec<Claim> {
    type Measure<'a> = Box<dyn Fn(BaseMode) -> Option<(String, bool)> + 'a>;
    let mut out: Vec<(String, String, Measure)> = Vec::new();
    let f = |x: f64| format!("{x:+.2}°");
    out.push((
        "E1 θ_b = 80°: the torso roll is strongly affected, the pitch little (PT)".into(),
        "strong roll, little pitch".into(),
        Box::new(move |m| {
            let p = find(rs, Experiment::E1, Variant::Pt, 80.0, m, false)?;
            let (r, pi) = (p.net_deg(ROLL), p.net_deg(PITCH));
            Some((
                format!("roll {}, pitch {}", f(r), f(pi)),
                r.abs() > 2.0 * pi.abs(),
            ))
        }),
    ));
    out.push((
        "E1 θ_b = 40°: PT and R3 are close (net yaw)".into(),
        "close".into(),
        Box::new(move |m| {
            let (c, text) = r3_vs_pt(rs, Experiment::E1, 40.0, YAW, m)?;
            Some((text, c.abs() < 20.0))
        }),
    ));
    for (e, k, what, paper) in [
        (
            Experiment::E1,
            YAW,
            "E1: R3 gives less net yaw than PT above about 50°",
            "from ≈ 50° on",
        ),
        (
            Experiment::E2,
            ROLL,
            "E2: R3 gives more net roll up to about 50°, less beyond",
            "crossover ≈ 50°",
        ),
    ] {
        out.push((
            what.into(),
            paper.into(),
            Box::new(move |m| {
                let c = crossover(rs, e, k, Variant::R3, m);
                let d = crossover(rs, e, k, Variant::R3d, m);
                let s = |x: Option<f64>| {
                    x.map_or("never (10–80°)".to_string(), |a| {
                        format!("from {a:.0}° on")
                    })
                };
                Some((
                    format!("R3 less {}; R3d less {}", s(c), s(d)),
                    c.is_some_and(|a| (40.0..=70.0).contains(&a)),
                ))
            }),
        ));
    }
    for (angle, paper, more) in [(40.0, "+11.6 %", true), (80.0, "−41.4 %", false)] {
        out.push((
            format!("E2 θ_com = {angle:.0}°: R3 net roll vs PT"),
            paper.into(),
            Box::new(move |m| {
                let (c, text) = r3_vs_pt(rs, Experiment::E2, angle, ROLL, m)?;
                Some((text, (c > 0.0) == more))
            }),
        ));
    }
    out.push((
        "E3: R3 gives more torso roll than PT".into(),
        "+33.2 %".into(),
        Box::new(move |m| {
            let (c, text) = r3_vs_pt(rs, Experiment::E3, 0.0, ROLL, m)?;
            Some((text, c > 0.0))
        }),
    ));
    out.push((
        "E3: pitch and yaw of PT and R3 are close".into(),
        "close".into(),
        Box::new(move |m| {
            let (p, r) = (
                find(rs, Experiment::E3, Variant::Pt, 0.0, m, false)?,
                find(rs, Experiment::E3, Variant::R3, 0.0, m, false)?,
            );
            let (cp, cy) = (pct(p.net(PITCH), r.net(PITCH)), pct(p.net(YAW), r.net(YAW)));
            Some((
                format!("pitch {cp:+.1} %, yaw {cy:+.1} %"),
                cp.abs() < 25.0 && cy.abs() < 25.0,
            ))
        }),
    ));
    out.push((
        "E4: R3 gives more torso pitch than the USRT (0.3 s)".into(),
        "≈ 4° more (+66.6 %)".into(),
        Box::new(move |m| e4_pitch(rs, m, CableLaw::Loose)),
    ));
    out.push((
        "E4 at equal tracking: R3 gives more torso pitch than the USRT (0.3 s; the USRT on the tracking cable law)".into(),
        "≈ 4° more (+66.6 %), with a USRT that lags its plan".into(),
        Box::new(move |m| e4_pitch(rs, m, CableLaw::Tracking)),
    ));
    out.push((
        "E4: the USRT oscillates (swings of the curvature error, torso held, 1.2 s)".into(),
        "noticeable oscillations".into(),
        Box::new(move |m| {
            let (u, r) = (
                find(rs, Experiment::E4, Variant::Usrt, 20.0, m, true)?,
                find(rs, Experiment::E4, Variant::R3, 20.0, m, true)?,
            );
            Some(more_swings(("USRT", u), ("R3", r)))
        }),
    ));
    out.push((
        "E4: the USRT oscillates under a switching (bang-bang) cable law, not under the smooth tracking one (torso held, 1.2 s)".into(),
        "oscillations from the cables' switching".into(),
        Box::new(move |m| {
            let (b, t) = (
                usrt_e4(rs, m, true, CableLaw::BangBang)?,
                usrt_e4(rs, m, true, CableLaw::Tracking)?,
            );
            Some(more_swings(("bang-bang", b), ("tracking", t)))
        }),
    ));
    out.push((
        "E4: mean curvature tracking errors, R3 seg. 1, 2 / USRT seg. 1, 2 (m⁻¹, 0.3 s; mean \\|error\\| in brackets)".into(),
        "0.07, 0.07 / −0.57, −0.69".into(),
        Box::new(move |m| {
            let (u, r) = (find(rs, Experiment::E4, Variant::Usrt, 20.0, m, false)?, find(rs, Experiment::E4, Variant::R3, 20.0, m, false)?);
            let (su, sr) = (curvature_stats(u), curvature_stats(r));
            Some((format!("{} / {}", show_stats(&sr), show_stats(&su)), su.iter().zip(&sr).all(|(a, b)| a.1 > 2.0 * b.1)))
        }),
    ));
    out.push((
        "E4 at equal tracking: mean curvature tracking errors of the USRT on the tracking cable law, seg. 1, 2 (m⁻¹, 0.3 s; mean \\|error\\| in brackets; holds when both ≤ 0.05)".into(),
        "— (the paper's USRT lags)".into(),
        Box::new(move |m| {
            let s = curvature_stats(usrt_e4(rs, m, false, CableLaw::Tracking)?);
            Some((show_stats(&s), s.iter().all(|a| a.1 <= 0.05)))
        }),
    ));
    out.into_iter()
        .map(|(claim, paper, f)| Claim {
            claim,
            paper,
            measured: modes
                .iter()
                .map(|&m| {
                    f(m).map_or((m, "run missing or failed".into(), None), |(s, h)| {
                        (m, s, Some(h))
                    })
                })
                .collect(),
        })
        .collect()
}

/// `summary.md`: the claims table, the tracking check, failures and flags, gains.
pub fn summary(outcomes: &[Outcome], modes: &[BaseMode]) -> String {
    let rs: Vec<RunResult> = outcomes
        .iter()
        .filter_map(|o| o.as_ref().ok().cloned())
        .collect();
    let mut s = String::new();
    let _ = writeln!(s, "# quadtail — Sect. 5 reproduced\n");
    let _ = writeln!(
        s,
        "Each row is one claim of the paper (EXPERIMENTS.md). Percentages compare magnitudes, R3 relative to PT (E1–E3) \
         and R3 relative to USRT (E4). \"R3\" bends by Eq. 86 as the paper does; \"R3d\" matches the chain's actual COM angle exactly. \
         Net rotation = value at the end of the run minus the value at t = 0.\n"
    );
    let mut head = "| claim | paper |".to_string();
    let mut rule = "|---|---|".to_string();
    for m in modes {
        let _ = write!(head, " {m} | holds |");
        rule += "---|---|";
    }
    let _ = writeln!(s, "{head}\n{rule}");
    for c in claims(&rs, modes) {
        let mut row = format!("| {} | {} |", c.claim, c.paper);
        for (_, v, h) in &c.measured {
            let _ = write!(
                row,
                " {v} | {} |",
                h.map_or("—", |h| if h { "yes" } else { "no" })
            );
        }
        let _ = writeln!(s, "{row}");
    }
    // tracking check of E1–E3
    let _ = writeln!(
        s,
        "\n## Tracking (E1–E3: every actuated coordinate under 0.5°)\n"
    );
    let mut worst: Vec<(String, f64)> = rs
        .iter()
        .filter(|r| r.spec.experiment != Experiment::E4)
        .map(|r| {
            (
                r.spec.id(),
                r.max_tracking_error_deg().into_iter().fold(0.0, f64::max),
            )
        })
        .collect();
    worst.sort_by(|a, b| b.1.total_cmp(&a.1));
    let over: Vec<&(String, f64)> = worst.iter().filter(|w| w.1 >= 0.5).collect();
    if let Some(w) = worst.first() {
        let _ = writeln!(
            s,
            "{} of {} runs under 0.5°; the largest error is {:.3}° ({}).",
            worst.len() - over.len(),
            worst.len(),
            w.1,
            w.0
        );
    }
    for o in over {
        let _ = writeln!(s, "- over: {} ({:.3}°)", o.0, o.1);
    }
    let seg: f64 = rs
        .iter()
        .filter(|r| r.spec.experiment != Experiment::E4 && r.spec.variant != Variant::Pt)
        .map(|r| {
            6.0 * r.max_tracking_error_deg()[1..]
                .iter()
                .fold(0.0f64, |a, b| a.max(*b))
        })
        .fold(0.0, f64::max);
    let _ = writeln!(
        s,
        "The R3's largest segment bending error (6β) is {seg:.3}°."
    );
    // failures and contact flags
    let _ = writeln!(
        s,
        "\n## Runs that stopped or crossed what the model ignores\n"
    );
    let mut any = false;
    for o in outcomes {
        match o {
            Err((spec, e)) => {
                any = true;
                let _ = writeln!(s, "- {}: did not run: {e}", spec.id());
            }
            Ok(r) => {
                if let Some(f) = &r.failure {
                    any = true;
                    let _ = writeln!(s, "- {}: stopped {f}", r.spec.id());
                }
                for f in &r.flags {
                    any = true;
                    let _ = writeln!(s, "- {}: {f}", r.spec.id());
                }
            }
        }
    }
    if !any {
        let _ = writeln!(s, "None.");
    }
    let _ = writeln!(s, "\n## Controllers and gains (from the model files)\n");
    let _ = writeln!(
        s,
        "PT and R3: `u = u_static + Kp·(q_d − q) + Kd·(q̇_d − q̇)` on the tail inputs, u_static the minimum-norm static \
         solution at the initial state; the legs get their static torques, constant, no feedback.\n\n\
         USRT: per segment, the pitch bending b = Σφ of its joints is driven to a moment M = Kp·(b_d − b) + Kd·(ḃ_d − ḃ); \
         segment 2 first, then segment 1 less the moment of segment 2's cables on it; M > 0 pulls the segment's bottom cable, \
         M < 0 its two upper cables with equal tension (the switching μ_j); tensions are never negative. The sine target \
         starts with a non-zero rate while the tail is at rest, so the D term spikes at t = 0, and the USRT starts from its \
         passive equilibrium (bent slightly) while the plan starts straight.\n\n\
         The USRT's E4 runs named `_tracking` use the tracking cable law instead (computed torque on each segment's bending \
         through the dynamics, tensions ≥ 0 by non-negative least squares), those named `_bangbang` full tension or none on \
         the cables that pull the way the PD moment wants (docs/controllers.md, \"USRT cable laws\").\n"
    );
    let mut seen = std::collections::HashSet::new();
    for r in &rs {
        if seen.insert(r.spec.variant.tail()) {
            let _ = writeln!(
                s,
                "- {}: Kp = {:?}, Kd = {:?}",
                r.spec.variant.tail(),
                r.gains.0,
                r.gains.1
            );
        }
    }
    s
}

/// The chain's actual COM angle for Eq. 86's bending (R3 at 10°, for the report).
pub fn r3_chain_angle_note() -> String {
    let m = Model::builtin(quadtail_model::TailKind::R3);
    let th = 10f64.to_radians();
    let beta = quadtail::trajectory::arc_angle(th).unwrap_or(0.0) / 12.0;
    format!(
        "With β = α_c/12 from Eq. 86 the R3 chain's actual COM angle is {:.2}° for θ_com = 10°.",
        crate::experiments::r3_chain_com_angle(&m, beta).to_degrees()
    )
}
