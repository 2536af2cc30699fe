//! The parametric generated code equals the reference to 1e-12 (relative,
//! absolute near zero) at 10 000 random (state, parameters) pairs per
//! topology, every parameter drawn within ±50 % of its shipped value: ID,
//! bias, M, actuation and leg angles through the runtime's engine (which
//! must pick the parametric flavour), `forward_system` called directly.

use quadtail::generated::{Flavour, Generated};
use quadtail::Reference;
use quadtail_model::{BaseMode, Model, TailKind};
use quadtail_tests::{engines_err, random_design, rng, system_err};

const PAIRS: usize = 10_000;
const TOL: f64 = 1e-12;

fn parametric_equals_reference(kind: TailKind, seed: u64) {
    let base = Model::builtin(kind);
    let mut rand = rng(seed);
    let (mut worst, mut redrawn) = (0.0f64, 0);
    for i in 0..PAIRS {
        let (model, (q, qd, qdd), redraws) = random_design(&base, &mut rand);
        redrawn += redraws;
        let mode = [BaseMode::Exact, BaseMode::Paper][i % 2];
        let g = Generated::new(model.clone(), mode).unwrap();
        assert_eq!(g.flavour(), Flavour::Parametric);
        let r = Reference::new(model.clone(), mode);
        let pm = g.module().parametric.expect("parametric code");
        let p = model.file.parameter_values();
        let sys = |q: &[f64], nu: &[f64], u: &[f64], out: &mut [f64]| {
            (pm.forward_system)(&p, q, nu, u, out)
        };
        let e = engines_err(&g, &r, &q, &qd, &qdd).max(system_err(sys, &model, &q, &qd));
        assert!(
            e <= TOL,
            "{kind} {mode} pair {i}: error {e:.2e}\np = {p:?}\nq = {q:?}\nqd = {qd:?}"
        );
        worst = worst.max(e);
    }
    assert!(
        redrawn < PAIRS,
        "{redrawn} designs redrawn: the draw rarely stands"
    );
    println!("{kind}: worst error over {PAIRS} pairs {worst:.2e} ({redrawn} designs redrawn)");
}

#[test]
fn parametric_equals_reference_pendulum() {
    parametric_equals_reference(TailKind::Pendulum, 900);
}

#[test]
fn parametric_equals_reference_r3() {
    parametric_equals_reference(TailKind::R3, 901);
}

#[test]
fn parametric_equals_reference_usrt() {
    parametric_equals_reference(TailKind::Usrt, 902);
}

/// The exported names match the model file's, with units, and the values
/// are the shipped file's; every parameter changes some output (none is
/// silently folded in).
#[test]
fn parameters_are_exported_and_every_one_is_live() {
    for kind in [TailKind::Pendulum, TailKind::R3, TailKind::Usrt] {
        let model = Model::builtin(kind);
        let g = Generated::new(model.clone(), BaseMode::Exact).unwrap();
        let pm = g.module().parametric.unwrap();
        let names = model.file.parameter_names();
        assert_eq!(pm.parameters.len(), names.len());
        for (k, (path, unit)) in names.iter().enumerate() {
            assert_eq!((pm.parameters[k], pm.units[k]), (path.as_str(), *unit));
        }
        assert_eq!(pm.values, model.file.parameter_values().as_slice());
        let (q, qd, _) = quadtail_tests::random_state(&model, &mut rng(903));
        let n = model.n();
        let u: Vec<f64> = (0..model.n_inputs()).map(|j| 1.0 + j as f64).collect();
        let at = |p: &[f64]| {
            let mut out = vec![0.0; n * (n + 1)];
            (pm.forward_system)(p, &q, &qd, &u, &mut out);
            out
        };
        let base = at(pm.values);
        for k in 0..pm.values.len() {
            let mut p = pm.values.to_vec();
            p[k] = p[k] * 1.25 + 0.01;
            assert_ne!(at(&p), base, "{kind}: {} changes nothing", pm.parameters[k]);
        }
    }
}
