//! Pareto fronts: the front and ranks of a hand-built set, reading sweep
//! folders (skipped rows, bad cells), and the shipped tail found or evaluated.

use quadtail_study::pareto::{self, dominated_by, front, rank, Cost, Shipped};
use quadtail_study::sweep::{self, Shard, Space};
use std::path::{Path, PathBuf};

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("quadtail-pareto-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn the_front_of_a_hand_built_set() {
    // (cost, benefit): less cost and more benefit are better
    let pts = [
        (1.0, 10.0), // 0 front
        (2.0, 12.0), // 1 front
        (2.0, 11.0), // 2 dominated by 1 (same cost, less benefit)
        (3.0, 12.0), // 3 dominated by 1 (same benefit, more cost)
        (0.5, 5.0),  // 4 front (cheapest)
        (4.0, 20.0), // 5 front (best)
        (1.0, 10.0), // 6 equal to 0: both on the front
        (3.0, 11.0), // 7 dominated by 1, 2, 3
    ];
    assert_eq!(front(&pts), vec![4, 0, 6, 1, 5]);
    assert_eq!(dominated_by(&pts, pts[7]), 3);
    assert_eq!(dominated_by(&pts, pts[2]), 1);
    assert_eq!(dominated_by(&pts, pts[5]), 0);
    let ranks: Vec<usize> = pts.iter().map(|&p| rank(&pts, p)).collect();
    assert_eq!(ranks, vec![1, 1, 2, 2, 1, 1, 1, 3]);
    // a point outside the set ranks among it
    assert_eq!(rank(&pts, (2.5, 11.5)), 2);
    assert_eq!(rank(&pts, (0.1, 0.0)), 1);
    assert!(front(&[]).is_empty());
}

/// A hand-written sweep folder: its marker and results.csv.
fn folder(d: &Path, rows: &str) -> PathBuf {
    std::fs::create_dir_all(d).unwrap();
    std::fs::write(
        d.join(sweep::MARKER),
        "# quadtail sweep\nbase_model_sha256 = 0\nexperiment = e2 pt angle_deg=40 duration=0.05 mode=exact\npoints = 4\n",
    )
    .unwrap();
    let header = format!(
        "id,status,reason,flags,tail.mass,{},engine,model_sha256,version",
        sweep::METRICS.join(",")
    );
    std::fs::write(d.join("results.csv"), format!("{header}\n{rows}")).unwrap();
    d.to_path_buf()
}

#[test]
fn a_folder_s_rows_are_read_skipped_and_checked() {
    let d = dir("read");
    let rows = "a,ok,,,0.5,3,4,0,0.1,0.5,10,1.0,2.0,reference,h1,0.1.0\n\
                b,infeasible,\"tail.mass = -1: must be positive, say\",,-1,,,,,,,,,,h2,0.1.0\n\
                c,failed,\"the run stopped at t = 0.01 s\",,9,,,,,,,,,reference,h3,0.1.0\n\
                d,ok,,,2,0,6,8,0.1,2,5,3.0,4.0,reference,h4,0.1.0\n";
    let f = folder(&d.join("s"), rows);
    let (spec, groups) = pareto::read(&[f.clone(), f.clone()], None).unwrap();
    let sweep::Signed::Run(run) = &spec else {
        panic!("{spec:?}")
    };
    assert_eq!(run.angle_deg, 40.0);
    assert_eq!(groups.len(), 1);
    let g = &groups[0];
    // the folder given twice counts once
    assert_eq!((g.designs.len(), g.infeasible, g.failed), (2, 1, 1));
    assert_eq!(g.designs[0].net_rotation, 5.0);
    assert_eq!(g.designs[1].net_rotation, 10.0);
    assert_eq!(g.designs[0].params, vec![("tail.mass".to_string(), 0.5)]);
    // no row is the shipped PT: it is evaluated, as the sweep would
    let Shipped::Evaluated(shipped) = &g.shipped else {
        panic!("{:?}", g.shipped)
    };
    assert!(shipped.net_rotation > 0.0 && (shipped.tail_mass - 1.0).abs() < 1e-9);
    let s = pareto::summary(&spec, &groups);
    assert!(
        s.contains("| PT | `") && s.contains("| 2 | 2 (1 infeasible, 1 failed) |"),
        "{s}"
    );
    assert!(
        s.contains("models/pendulum.toml (evaluated; not a row of the sweep)"),
        "{s}"
    );

    // a bad cell names the file, the line, the column and the value
    let bad = folder(
        &d.join("bad"),
        "a,ok,,,0.5,3,x4,0,0.1,0.5,10,1.0,2.0,reference,h1,0.1.0\n",
    );
    let e = pareto::read(&[bad], None).unwrap_err();
    assert!(
        e.contains("results.csv: line 2: net_phi_y_deg = \"x4\""),
        "{e}"
    );
    let short = folder(&d.join("short"), "a,ok,,,0.5\n");
    let e = pareto::read(&[short], None).unwrap_err();
    assert!(e.contains("line 2: 5 fields, the header has 16"), "{e}");
    let e = pareto::read(&[d.clone()], None).unwrap_err();
    assert!(e.contains("not a sweep folder"), "{e}");
    // another experiment is not compared
    let other = folder(&d.join("other"), rows);
    let m = std::fs::read_to_string(other.join(sweep::MARKER)).unwrap();
    std::fs::write(
        other.join(sweep::MARKER),
        m.replace("angle_deg=40", "angle_deg=60"),
    )
    .unwrap();
    let e = pareto::read(&[f, other], None).unwrap_err();
    assert!(
        e.contains("another experiment") && e.contains("E2 at 60°"),
        "{e}"
    );
}

#[test]
fn the_shipped_pt_is_its_row_and_equals_its_evaluation() {
    let d = dir("shipped");
    let models = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models");
    let space = d.join("space.toml");
    std::fs::write(
        &space,
        format!(
            "model = \"{}\"\n[[parameter]]\npath = \"tail.mass\"\nvalues = [0.5, 1.0, 2.0]\n\
             [experiment]\nkind = \"e2\"\nangle_deg = 40.0\nduration = 0.05\n",
            models.join("pendulum.toml").display()
        ),
    )
    .unwrap();
    let space = Space::read(&space).unwrap();
    let out = d.join("out");
    sweep::sweep(&space, &out, Shard::default(), Some(2), &|_| {}).unwrap();
    let (signed, groups) = pareto::read(std::slice::from_ref(&out), None).unwrap();
    let sweep::Signed::Run(spec) = signed else {
        panic!("{signed:?}")
    };
    let g = &groups[0];
    let Shipped::Row(i) = g.shipped else {
        panic!("{:?}", g.shipped)
    };
    assert_eq!(g.designs[i].params, vec![("tail.mass".to_string(), 1.0)]);
    // the same design evaluated from the built-in text gives the same numbers
    let row = sweep::evaluate_design(
        quadtail_model::file::builtin::PENDULUM,
        Path::new("models/pendulum.toml"),
        &spec,
    );
    assert_eq!(row.metrics[4], Some(g.designs[i].tail_mass));
    let net = row.metrics[..3]
        .iter()
        .map(|x| x.unwrap().powi(2))
        .sum::<f64>()
        .sqrt();
    assert!(
        (net - g.designs[i].net_rotation).abs() < 1e-9 * net,
        "{net}"
    );
    // front membership agrees with the domination count
    let pts = g.points(Cost::TailMass);
    let on = front(&pts);
    assert!(!on.is_empty() && on.len() <= 3);
    for k in 0..3 {
        assert_eq!(on.contains(&k), dominated_by(&pts, pts[k]) == 0);
    }
}
