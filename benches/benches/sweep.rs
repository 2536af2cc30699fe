//! Design evaluations per second: one point of `sweeps/pt_length_mass.toml`
//! (E2 rolling at 40°, 0.3 s, ode45's tolerances) evaluated as the sweep
//! does, model file text to CSV row. The shipped PT runs on the folded
//! generated code, any other design of its topology on the parametric code.

use criterion::{criterion_group, criterion_main, Criterion};
use quadtail_study::sweep::Space;
use std::path::Path;
use std::time::Duration;

fn designs(c: &mut Criterion) {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("../sweeps/pt_length_mass.toml");
    let space = Space::read(&file).expect("the shipped space file reads");
    let points = space.points();
    // the paper's PT (0.48 m, 1 kg) and its neighbour in length
    let pick = |length: f64| {
        (points.iter())
            .find(|p| p.values == [length, 1.0])
            .expect("the shipped grid has the point")
            .clone()
    };
    let mut grp = c.benchmark_group("design/e2_pt_40");
    grp.sample_size(20)
        .measurement_time(Duration::from_secs(8))
        .warm_up_time(Duration::from_secs(1));
    for (name, point, engine) in [
        ("shipped_folded", pick(0.48), ",generated,"),
        ("other_parametric", pick(0.58), ",generated-parametric,"),
    ] {
        let row = space.evaluate(&point);
        assert!(row.contains(",ok,") && row.contains(engine), "{row}");
        grp.bench_function(name, |b| b.iter(|| space.evaluate(&point)));
    }
    grp.finish();
}

criterion_group!(benches, designs);
criterion_main!(benches);
