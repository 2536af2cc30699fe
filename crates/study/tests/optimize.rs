//! Gradient-based design: the sensitivity gradient against central
//! differences of J, J against the sweep's own rows, and the optimiser
//! against the best point of a sweep of the same space.

use quadtail::ode::OdeOptions;
use quadtail_study::optimize::{optimize, Design, Objective, Settings};
use quadtail_study::sweep::{self, Shard, Space};
use std::path::PathBuf;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("quadtail-opt-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn pendulum() -> String {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models/pendulum.toml");
    p.canonicalize().unwrap().display().to_string()
}

/// A space file in its own folder: the PT, `params` as `(path, lo, hi, count)`.
fn space(name: &str, params: &[(&str, f64, f64, usize)], experiment: &str) -> Space {
    let dir = tmp(name);
    let mut t = format!("model = {:?}\n", pendulum());
    for (path, lo, hi, count) in params {
        t +=
            &format!("[[parameter]]\npath = {path:?}\nrange = [{lo:?}, {hi:?}]\ncount = {count}\n");
    }
    t += experiment;
    let path = dir.join("space.toml");
    std::fs::write(&path, t).unwrap();
    Space::read(&path).unwrap()
}

/// ∂J/∂p̂ by the 4th-order central difference of J, step `d` on the unit scale.
fn central(design: &Design, p: &[f64], d: f64) -> Vec<f64> {
    (0..p.len())
        .map(|k| {
            let f = &design.free[k];
            let j = |s: f64| {
                let mut x = p.to_vec();
                x[k] += s * d * (f.hi - f.lo);
                design.value(&x).unwrap().j
            };
            (8.0 * (j(1.0) - j(-1.0)) - (j(2.0) - j(-2.0))) / (12.0 * d)
        })
        .collect()
}

#[test]
fn sensitivity_gradient_equals_central_differences_of_j() {
    // a tail field, a quadruped field, the tail mass and a controller gain
    // (no model parameter: it enters through ∂u/∂p alone)
    let s = space(
        "grad",
        &[
            ("tail.length", 0.3, 0.6, 2),
            ("quadruped.tail_base.2", -0.1, 0.1, 2),
            ("tail.mass", 0.5, 2.0, 2),
            ("control.kp.1", 1000.0, 5000.0, 2),
        ],
        "[experiment]\nkind = \"e2\"\nangle_deg = 40.0\nduration = 0.1\n",
    );
    let cases = [
        (Objective::NetRotation, [0.48, 0.0, 1.0, 3000.0]),
        (Objective::NetRotation, [0.37, 0.06, 1.7, 1500.0]),
        (Objective::NetRotationPerKg, [0.55, -0.04, 0.7, 4000.0]),
    ];
    for (objective, p) in cases {
        let mut d = Design::new(&s, None, objective).unwrap();
        // tight tolerances: the differences of J must not see the integrator's error
        d.opts = OdeOptions {
            rtol: 1e-10,
            atol: 1e-12,
            ..OdeOptions::default()
        };
        {
            let clock = std::time::Instant::now();
            let e = d.evaluate(&p).unwrap();
            let t_sens = clock.elapsed().as_secs_f64();
            let clock = std::time::Instant::now();
            let cd = central(&d, &p, 1e-3);
            let t_cd = clock.elapsed().as_secs_f64();
            let norm = e.grad_unit.iter().map(|g| g * g).sum::<f64>().sqrt();
            eprintln!(
                "{objective:?} at {p:?}: J = {}, sensitivities {:?} ({t_sens:.2} s, {} rhs), central {cd:?} ({t_cd:.2} s)",
                e.j, e.grad_unit, e.rhs_evals
            );
            for (k, (g, c)) in e.grad_unit.iter().zip(&cd).enumerate() {
                let err = (g - c).abs();
                eprintln!(
                    "  {}: |Δ| = {err:.2e}, relative {:.2e}, of |∇J| {:.2e}",
                    d.free[k].path,
                    err / c.abs(),
                    err / norm
                );
                assert!(
                    err <= 1e-6 * c.abs(),
                    "{}: sensitivity {g} vs central difference {c}",
                    d.free[k].path
                );
            }
        }
    }
}

/// The metric as the sweep's row gives it.
fn row_metric(space: &Space, values: &[f64]) -> f64 {
    let point = space
        .points()
        .into_iter()
        .find(|p| p.values == values)
        .unwrap();
    let row = space.evaluate(&point);
    let header = space.header();
    let cols: Vec<&str> = header.split(',').collect();
    let fields: Vec<&str> = row.split(',').collect();
    let get = |name: &str| -> f64 {
        let i = cols.iter().position(|c| *c == name).unwrap();
        fields[i].parse().unwrap()
    };
    ["net_phi_x_deg", "net_phi_y_deg", "net_phi_z_deg"]
        .iter()
        .map(|c| get(c).powi(2))
        .sum::<f64>()
        .sqrt()
}

#[test]
fn j_is_the_sweeps_metric_with_or_without_sensitivities() {
    let s = space(
        "same",
        &[
            ("tail.length", 0.3, 0.6, 4),
            ("quadruped.tail_base.2", -0.1, 0.1, 3),
        ],
        "[experiment]\nkind = \"e2\"\nangle_deg = 40.0\nduration = 0.2\n",
    );
    let d = Design::new(&s, None, Objective::NetRotation).unwrap();
    for p in [[0.3, -0.1], [0.5, 0.0], [0.6, 0.1]] {
        let sweep = row_metric(&s, &p);
        let e = d.evaluate(&p).unwrap();
        let v = d.value(&p).unwrap();
        // the sensitivities ride along without moving a step: the same bits
        assert_eq!(e.j, v.j, "at {p:?}");
        assert_eq!(e.rhs_evals, v.rhs_evals, "at {p:?}");
        // the sweep prints the three angles exactly (shortest round trip):
        // the same steps give the same bits
        assert_eq!(e.j, sweep, "at {p:?}: J vs the sweep's row");
    }
}

#[test]
fn optimize_ends_at_the_best_point_of_a_sweep_of_the_same_space() {
    // the example's space, shortened: J grows with the length (best on the
    // upper bound) and peaks inside the range of the mount height
    let s = space(
        "agree",
        &[
            ("tail.length", 0.3, 0.6, 4),
            ("quadruped.tail_base.2", -0.1, 0.1, 9),
        ],
        "[experiment]\nkind = \"e2\"\nangle_deg = 40.0\nduration = 0.2\n",
    );
    let out = tmp("agree-sweep");
    sweep::sweep(&s, &out, Shard::default(), Some(1), &|_| {}).unwrap();
    let text = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let col = |n: &str| header.iter().position(|c| *c == n).unwrap();
    let (best_j, best_p) = text
        .lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            assert_eq!(f[1], "ok", "{l}");
            let v = |n: &str| f[col(n)].parse::<f64>().unwrap();
            let j = (v("net_phi_x_deg").powi(2)
                + v("net_phi_y_deg").powi(2)
                + v("net_phi_z_deg").powi(2))
            .sqrt();
            (j, [v("tail.length"), v("quadruped.tail_base.2")])
        })
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .unwrap();
    let d = Design::new(&s, None, Objective::NetRotation).unwrap();
    let mut seen = 0;
    let r = optimize(&d, &Settings::default(), &mut |_| seen += 1).unwrap();
    eprintln!(
        "sweep best {best_p:?}: {best_j}; optimum {:?}: {} after {} iterations, {} designs, {:.1} s ({})",
        r.best.p,
        r.best.j,
        r.iterations.len() - 1,
        r.evaluations,
        r.seconds,
        r.termination
    );
    assert_eq!(seen, r.iterations.len());
    let spacing = [0.1, 0.025];
    for k in 0..2 {
        assert!(
            (r.best.p[k] - best_p[k]).abs() <= spacing[k],
            "{}: optimum {} vs the sweep's {}",
            d.free[k].path,
            r.best.p[k],
            best_p[k]
        );
    }
    // the grid's best is a design the optimiser could have stopped at
    assert!(
        r.best.j >= best_j - 1e-9 * best_j,
        "{} < {best_j}",
        r.best.j
    );
    assert!(r.termination.contains("converged"), "{}", r.termination);
}

#[test]
fn bad_spaces_and_starts_are_refused_with_what_is_wrong() {
    let one = space(
        "fixed",
        &[("tail.length", 0.5, 0.5, 1)],
        "[experiment]\nkind = \"e2\"\nangle_deg = 40.0\n",
    );
    let e = Design::new(&one, None, Objective::NetRotation)
        .err()
        .unwrap();
    assert!(e.contains("no continuous parameter to vary"), "{e}");
    let two = space(
        "two",
        &[("tail.length", 0.3, 0.6, 2)],
        "[[experiment]]\nkind = \"e2\"\nangle_deg = 40.0\n[[experiment]]\nkind = \"e1\"\nangle_deg = 40.0\n",
    );
    let e = Design::new(&two, None, Objective::NetRotation)
        .err()
        .unwrap();
    assert!(e.contains("runs 2 experiments (e2_40, e1_40)"), "{e}");
    let e = Design::new(&two, Some("e3"), Objective::NetRotation)
        .err()
        .unwrap();
    assert!(e.contains("--experiment e3: no such experiment"), "{e}");
    let d = Design::new(&two, Some("e1_40"), Objective::NetRotation).unwrap();
    let start = Settings {
        start: Some(vec![0.7]),
        ..Settings::default()
    };
    let e = optimize(&d, &start, &mut |_| {}).err().unwrap();
    assert!(
        e.contains("--start: tail.length = 0.7 is outside its range [0.3, 0.6]"),
        "{e}"
    );
    let start = Settings {
        start: Some(vec![0.4, 1.0]),
        ..Settings::default()
    };
    let e = optimize(&d, &start, &mut |_| {}).err().unwrap();
    assert!(e.contains("--start: 2 values for 1 parameters"), "{e}");
}

#[test]
fn the_example_space_is_the_documented_box() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../examples/spaces");
    let s = Space::read(&root.join("pt_optimize.toml")).unwrap();
    assert_eq!(s.len(), 63);
    let d = Design::new(&s, None, Objective::NetRotation).unwrap();
    let boxes: Vec<(&str, f64, f64)> = d
        .free
        .iter()
        .map(|f| (f.path.as_str(), f.lo, f.hi))
        .collect();
    assert_eq!(
        boxes,
        [
            ("tail.length", 0.3, 0.6),
            ("quadruped.tail_base.2", -0.1, 0.1)
        ]
    );
}
