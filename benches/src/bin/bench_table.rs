//! Regenerates the tables of BENCHMARKS.md from criterion's output:
//! `cargo bench -p quadtail-benches && cargo run --release -p quadtail-benches --bin bench-table`
//! (reads `target/criterion/**/new/{benchmark,estimates}.json`, prints Markdown).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return;
    };
    for e in rd.flatten() {
        let p = e.path();
        if p.is_dir() {
            if p.file_name().is_some_and(|n| n == "new") && p.join("estimates.json").exists() {
                out.push(p);
            } else {
                walk(&p, out);
            }
        }
    }
}

fn read(p: &Path) -> Option<serde_json::Value> {
    serde_json::from_str(&std::fs::read_to_string(p).ok()?).ok()
}

/// Operation count after simplification of `function` of `model`, and the
/// instructions they need at one per scalar op or per four-lane op (the
/// report's `lanes:` line), from the generator's report.
fn ops(model: &str, function: &str) -> Option<(f64, f64)> {
    let m = quadtail_generated::MODULES
        .iter()
        .find(|m| m.name == model)?;
    let mut in_fn = false;
    let mut ops = None;
    for line in m.report.lines() {
        let line = line.trim_start();
        if let Some(f) = line.strip_prefix("fn ") {
            in_fn = f.trim() == function;
        } else if in_fn && line.starts_with("ops") {
            ops = line.split_whitespace().last()?.parse::<f64>().ok();
        } else if let (true, Some(lanes)) = (in_fn, line.strip_prefix("lanes: ")) {
            // "360 ops on 4 lanes for 1440 nodes, …"
            let w: Vec<&str> = lanes.split_whitespace().collect();
            let (lane_ops, nodes): (f64, f64) = (w.first()?.parse().ok()?, w.get(6)?.parse().ok()?);
            return ops.map(|o| (o, o - nodes + lane_ops));
        }
    }
    ops.map(|o| (o, o))
}

fn cpu() -> (String, f64) {
    let info = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let field = |k: &str| {
        info.lines()
            .find(|l| l.starts_with(k))
            .and_then(|l| l.split(':').nth(1))
            .map(|s| s.trim().to_string())
    };
    let mhz = field("cpu MHz").and_then(|s| s.parse().ok()).unwrap_or(0.0);
    (
        field("model name").unwrap_or_else(|| "unknown CPU".into()),
        mhz,
    )
}

fn fmt_ns(ns: f64) -> String {
    if ns < 1e3 {
        format!("{ns:.0} ns")
    } else if ns < 1e6 {
        format!("{:.2} µs", ns / 1e3)
    } else {
        format!("{:.2} ms", ns / 1e6)
    }
}

fn main() {
    let root = std::env::args()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("target/criterion"));
    let mut dirs = vec![];
    walk(&root, &mut dirs);
    if dirs.is_empty() {
        eprintln!(
            "error: no criterion results under {} (run `cargo bench -p quadtail-benches` first)",
            root.display()
        );
        std::process::exit(1);
    }
    // group → function → median (ns)
    let mut groups: BTreeMap<String, BTreeMap<String, f64>> = BTreeMap::new();
    for d in dirs {
        let (Some(b), Some(e)) = (
            read(&d.join("benchmark.json")),
            read(&d.join("estimates.json")),
        ) else {
            continue;
        };
        let (Some(g), Some(f), Some(m)) = (
            b["group_id"].as_str(),
            b["function_id"].as_str(),
            e["median"]["point_estimate"].as_f64(),
        ) else {
            continue;
        };
        groups
            .entry(g.to_string())
            .or_default()
            .insert(f.to_string(), m);
    }
    let (name, mhz) = cpu();
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    println!("Machine: {name}, {cores} cores, {mhz:.0} MHz (from /proc/cpuinfo).\n");
    println!(
        "Lower limit = generated instructions ÷ (4 per cycle × clock), one instruction per scalar op and one \
         per four-lane op of the legs (AVX2): two FMA ports, every add and mul fused, sin, cos, sqrt and \
         division counted as one op each — an optimistic peak.\n"
    );
    println!("| group | engine | median | reference ÷ this | Eq. 84 ÷ this | ops | lower limit |");
    println!("|---|---|---|---|---|---|---|");
    for (g, fs) in &groups {
        let eq84 = fs.get("reference_eq84").copied();
        let (kind, tail) = g.split_once('/').unwrap_or((g, ""));
        for (f, m) in fs {
            // the reference of the same mode (`generated_paper` ↔ `reference_paper`), else the exact one
            let suffix = f.split_once('_').map_or("", |(_, s)| s);
            let reference = fs
                .get(&format!("reference_{suffix}"))
                .or_else(|| fs.get("reference_exact"))
                .or_else(|| fs.get("reference_eq80"))
                .or_else(|| fs.get("reference"))
                .copied();
            let ratio = reference.map_or(String::new(), |r| format!("{:.1}×", r / m));
            let r84 = eq84.map_or(String::new(), |r| format!("{:.1}×", r / m));
            let op = if f.starts_with("generated") && !g.starts_with("experiment") {
                let func = match kind {
                    "forward_dynamics" => None,
                    k => Some(k),
                };
                func.and_then(|k| ops(tail, k))
            } else {
                None
            };
            let limit = op
                .filter(|_| mhz > 0.0)
                .map_or(String::new(), |(_, i)| fmt_ns(i / (4.0 * mhz * 1e-3)));
            let ops = op.map_or(String::new(), |(o, _)| format!("{o:.0}"));
            println!(
                "| {g} | {f} | {} | {ratio} | {r84} | {ops} | {limit} |",
                fmt_ns(*m)
            );
        }
    }
}
