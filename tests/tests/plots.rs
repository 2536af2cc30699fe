//! The figures of `reproduce` (Fig. 9–16) from short runs: every PNG decodes,
//! has its figure's size and is not blank; every SVG is an `<svg>` document;
//! figures whose runs are missing are skipped, not errors.
//!
//! The figures stay in `target/tmp/plots-test/` to be looked at. Set
//! `QUADTAIL_PLOTS_FULL=1` to draw them from the full 0.3 s / 1.2 s runs of
//! `reproduce` instead (slow: minutes), into `target/tmp/plots-full/`.

use quadtail::Reference;
use quadtail_model::BaseMode;
use quadtail_study::experiments::{
    all_runs, model_for, run, Experiment, RunResult, RunSpec, Variant,
};
use quadtail_study::plots::{write_figures, write_figures_report, FIGURES};
use std::path::{Path, PathBuf};

fn spec(
    experiment: Experiment,
    variant: Variant,
    angle_deg: f64,
    duration: f64,
    fixed_torso: bool,
) -> RunSpec {
    RunSpec {
        experiment,
        variant,
        mode: BaseMode::Exact,
        angle_deg,
        duration,
        fixed_torso,
        integrator: quadtail::ode::Integrator::Dopri5,
        cable: quadtail::control::CableLaw::Loose,
    }
}

fn run_one(s: &RunSpec) -> RunResult {
    let engine = Reference::new(model_for(s.variant), s.mode);
    run(s, &engine).unwrap_or_else(|e| panic!("{}: {e}", s.id()))
}

/// The short runs: every figure's runs, 0.06 s each (two time-lapse frames).
fn short_runs() -> Vec<RunResult> {
    use Experiment::*;
    use Variant::*;
    let d = 0.06;
    let mut specs = vec![];
    for a in [40.0, 80.0] {
        for v in [Pt, R3] {
            specs.push(spec(E1, v, a, d, false));
            specs.push(spec(E2, v, a, d, false));
        }
    }
    specs.push(spec(E1, R3d, 40.0, d, false));
    specs.push(spec(E3, Pt, 0.0, d, false));
    specs.push(spec(E3, R3, 0.0, d, false));
    for v in [R3, Usrt] {
        specs.push(spec(E4, v, 20.0, d, false));
    }
    specs.iter().map(run_one).collect()
}

fn out_dir(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// Decodes a PNG: (width, height, share of non-white pixels).
fn check_png(path: &Path) -> (u32, u32, f64) {
    let bytes = std::fs::read(path).unwrap();
    let mut reader = png::Decoder::new(std::io::Cursor::new(bytes))
        .read_info()
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.bit_depth, png::BitDepth::Eight, "{}", path.display());
    let ch = info.color_type.samples();
    let px = &buf[..info.buffer_size()];
    let bg = &px[..ch];
    let differ = px.chunks_exact(ch).filter(|p| p != &bg).count();
    (
        info.width,
        info.height,
        differ as f64 / (info.width * info.height) as f64,
    )
}

fn check_svg(path: &Path) {
    let s = std::fs::read_to_string(path).unwrap();
    assert!(
        s.contains("<svg") && s.trim_end().ends_with("</svg>"),
        "{} is not an SVG document",
        path.display()
    );
    assert!(
        s.contains("<text") && (s.contains("<polyline") || s.contains("<path")),
        "{} draws nothing",
        path.display()
    );
    assert_eq!(
        s.matches('<').count(),
        s.matches('>').count(),
        "{}: unbalanced tags",
        path.display()
    );
}

fn check_all(files: &[PathBuf], mode: &str) {
    for f in FIGURES {
        for ext in ["svg", "png"] {
            let p = files.iter().find(|p| {
                p.file_name().unwrap().to_str() == Some(&format!("{}_{mode}.{ext}", f.stem))
            });
            let p = p.unwrap_or_else(|| panic!("{}_{mode}.{ext} not written", f.stem));
            assert!(p.exists());
            if ext == "png" {
                let (w, h, ink) = check_png(p);
                assert_eq!((w, h), f.size, "{}", p.display());
                assert!(
                    ink > 0.01,
                    "{} is blank ({:.3} % ink)",
                    p.display(),
                    100.0 * ink
                );
            } else {
                check_svg(p);
            }
        }
    }
}

#[test]
fn figures_from_short_runs() {
    let results = short_runs();
    let dir = out_dir("plots-test");
    let rep = write_figures_report(&results, &dir).unwrap();
    assert!(rep.skipped.is_empty(), "skipped: {:?}", rep.skipped);
    assert_eq!(rep.written.len(), 2 * FIGURES.len(), "{:?}", rep.written);
    check_all(&rep.written, "exact");
    // R3d only where it was run: the notes say so for the others
    assert!(
        rep.notes
            .iter()
            .any(|n| n.starts_with("fig11_exact") && n.contains("R3d")),
        "{:?}",
        rep.notes
    );

    // only the E1 runs: Fig. 9 and 10 are drawn, the others skipped with a reason
    let e1: Vec<RunResult> = results
        .iter()
        .filter(|r| r.spec.experiment == Experiment::E1)
        .cloned()
        .collect();
    let dir2 = out_dir("plots-test-e1");
    let rep = write_figures_report(&e1, &dir2).unwrap();
    let names: Vec<String> = rep
        .written
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        names,
        [
            "fig09_exact.svg",
            "fig09_exact.png",
            "fig10_exact.svg",
            "fig10_exact.png"
        ]
    );
    assert_eq!(rep.skipped.len(), 6, "{:?}", rep.skipped);
    assert!(
        rep.skipped
            .iter()
            .any(|s| s.starts_with("fig13_exact") && s.contains("E3")),
        "{:?}",
        rep.skipped
    );

    // a run that stopped early is drawn as far as it got (with a footnote) in
    // the time series, left out of the sweep; one that failed at its start is
    // left out of both; nothing at all gives no figure
    let mut failed = e1.clone();
    for r in failed.iter_mut() {
        let keep = match (r.spec.variant, r.spec.angle_deg) {
            (Variant::R3, 80.0) => r.t.len() / 2,
            (Variant::R3d, _) => 1,
            _ => continue,
        };
        r.t.truncate(keep);
        r.q.truncate(keep);
        r.qd.truncate(keep);
        r.target.truncate(keep);
        r.failure = Some("a leg leaves its workspace".into());
    }
    let rep = write_figures_report(&failed, &out_dir("plots-test-failed")).unwrap();
    assert_eq!(rep.written.len(), 4, "{:?}", rep.skipped);
    let has = |s: &str| rep.notes.iter().any(|n| n.contains(s));
    assert!(
        has("fig09_exact: drawn as far as it got: the E1 R3 80° run stopped at t = 0.0"),
        "{:?}",
        rep.notes
    );
    assert!(
        has("fig09_exact: without R3d: the E1 R3d 40° run failed at its start"),
        "{:?}",
        rep.notes
    );
    assert!(
        has("fig10_exact: point left out: the E1 R3 80° run failed (a leg leaves its workspace)"),
        "{:?}",
        rep.notes
    );
    let (w, h, ink) = check_png(&rep.written[1]);
    assert_eq!((w, h), FIGURES[0].size);
    assert!(ink > 0.01);
    assert!(write_figures(&[], &out_dir("plots-test-none"))
        .unwrap()
        .is_empty());
}

/// The figures from the full runs of `reproduce`, both modes (slow; on demand).
#[test]
fn figures_from_full_runs() {
    if std::env::var_os("QUADTAIL_PLOTS_FULL").is_none() {
        return;
    }
    let specs: Vec<RunSpec> = [BaseMode::Exact, BaseMode::Paper]
        .into_iter()
        .flat_map(all_runs)
        .collect();
    let results: Vec<RunResult> = std::thread::scope(|s| {
        let chunks: Vec<&[RunSpec]> = specs.chunks(specs.len().div_ceil(2)).collect();
        let hs: Vec<_> = chunks
            .into_iter()
            .map(|c| s.spawn(move || c.iter().map(run_one).collect::<Vec<_>>()))
            .collect();
        hs.into_iter().flat_map(|h| h.join().unwrap()).collect()
    });
    let dir = out_dir("plots-full");
    let rep = write_figures_report(&results, &dir).unwrap();
    eprintln!("skipped: {:#?}\nnotes: {:#?}", rep.skipped, rep.notes);
    for mode in ["exact", "paper"] {
        check_all(&rep.written, mode);
    }
}
