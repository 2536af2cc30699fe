//! A geometry change is covered without rebuilding: the generator traces a
//! modified model file through the library API, emits its module (compiling
//! nothing), and the traced functions, run by the DAG interpreter, equal
//! the reference for that modified model.

use quadtail_codegen::{emit_model_module, trace_model, ModelCode, ModuleOptions};
use quadtail_model::{Model, ModelFile, TailKind, TailParams};
use quadtail_tests::{random_state, rng};

fn err(g: &[f64], r: &[f64]) -> f64 {
    assert_eq!(g.len(), r.len());
    g.iter()
        .zip(r)
        .map(|(a, b)| (a - b).abs() / b.abs().max(1.0))
        .fold(0.0, f64::max)
}

/// The builtin file of `kind`, changed by `edit`, round-tripped through TOML
/// so that it passes the model file's validation.
fn modified(kind: TailKind, edit: impl FnOnce(&mut ModelFile)) -> (Model, String) {
    let mut file = Model::builtin(kind).file;
    file.control = None; // gains sized for the original tail
    edit(&mut file);
    let text = toml::to_string(&file).unwrap();
    let file = ModelFile::parse(&text, std::path::Path::new("modified.toml")).unwrap();
    (Model::new(file), text)
}

/// The reference's `[M | A u − ID(q, ν, 0)]` in twist coordinates, row-major.
fn system(model: &Model, q: &[f64], nu: &[f64], u: &[f64]) -> Vec<f64> {
    let (n, c) = (model.n(), model.n_inputs());
    let m = model.mass_matrix_twist(q);
    let a = model.actuation_twist(q);
    let b = model.inverse_dynamics_twist(q, nu, &vec![0.0; n]);
    (0..n)
        .flat_map(|r| {
            let f = (0..c).map(|j| a[r * c + j] * u[j]).sum::<f64>() - b[r];
            m[r * n..(r + 1) * n].iter().copied().chain([f])
        })
        .collect()
}

fn check(model: &Model, code: &ModelCode, seed: u64) {
    let f = |name: &str| code.function(name).unwrap();
    let mut r = rng(seed);
    for _ in 0..100 {
        let (q, nu, nud) = random_state(model, &mut r);
        let zero = vec![0.0; model.n()];
        let u: Vec<f64> = (0..model.n_inputs()).map(|j| nud[j % model.n()]).collect();
        let pairs = [
            (
                f("inverse_dynamics").eval(&[&q, &nu, &nud]).unwrap(),
                model.inverse_dynamics_twist(&q, &nu, &nud),
            ),
            (
                f("bias").eval(&[&q, &nu]).unwrap(),
                model.inverse_dynamics_twist(&q, &nu, &zero),
            ),
            (
                f("mass_matrix").eval(&[&q]).unwrap(),
                model.mass_matrix_twist(&q),
            ),
            (
                f("actuation").eval(&[&q]).unwrap(),
                model.actuation_twist(&q),
            ),
            (f("leg_angles").eval(&[&q]).unwrap(), model.leg_angles(&q)),
            (
                f("forward_system").eval(&[&q, &nu, &u]).unwrap(),
                system(model, &q, &nu, &u),
            ),
        ];
        for (i, (g, want)) in pairs.iter().enumerate() {
            let e = err(g, want);
            assert!(e <= 1e-12, "{}: function {i}: error {e:.2e}", model.name());
        }
    }
}

#[test]
fn r3_with_three_segments_of_four_links_traces_to_its_reference() {
    let (model, text) = modified(TailKind::R3, |f| {
        f.name = "r3_3x4".into();
        let TailParams::R3(t) = &mut f.tail else {
            unreachable!()
        };
        t.segments = 3;
        t.links_per_segment = 4;
        t.joint_spacing = 0.05;
    });
    assert_eq!(model.n(), 10);
    let code = trace_model(&model).unwrap();
    check(&model, &code, 400);
    let src =
        emit_model_module(model.name(), &text, &code, None, &ModuleOptions::default()).unwrap();
    assert!(src.contains(
        "pub fn inverse_dynamics(q: &[f64; 10], nu: &[f64; 10], nud: &[f64; 10]) -> [f64; 10]"
    ));
    assert!(src.contains("pub const N_INPUTS: usize = 16;"));
}

#[test]
fn usrt_with_four_joints_traces_to_its_reference() {
    let (model, text) = modified(TailKind::Usrt, |f| {
        f.name = "usrt4".into();
        let TailParams::Usrt(t) = &mut f.tail else {
            unreachable!()
        };
        t.joints = 4;
        t.joint_spacing = 0.1;
        t.extension_springs.stiffness.truncate(4);
        t.extension_springs.rest_length.truncate(4);
        t.cables.end_link = vec![2, 2, 2, 4, 4, 4];
    });
    assert_eq!(model.n(), 14);
    let code = trace_model(&model).unwrap();
    check(&model, &code, 410);
    let src =
        emit_model_module(model.name(), &text, &code, None, &ModuleOptions::default()).unwrap();
    assert!(src.contains("pub fn mass_matrix(q: &[f64; 14]) -> [[f64; 14]; 14]"));
}
