//! Tracing, simplification, reports, interpretation and emission.

mod common;

use common::{close, end_position, jacobian};
use nalgebra::{Matrix3, Vector3};
use quadtail_codegen::{
    emit_module, CodegenError, EmitOptions, FnSpec, Function, Output, Shape, Sym, Tracer,
};
use quadtail_model::Real;

fn vector_fn(t: &Tracer, name: &str, inputs: &[&str], out: Vec<Sym>) -> Function {
    t.function(FnSpec::new(name, inputs, Output::Vector(out)))
        .unwrap()
}

fn arm_functions() -> Vec<Function> {
    let mut t = Tracer::new();
    let q = t.input("q", &["q1", "q2"]);
    let p = end_position(&q);
    let pos = t
        .function(
            FnSpec::new(
                "end_position",
                &["q"],
                Output::Vector(p.iter().copied().collect()),
            )
            .doc("Tip position of the 2-link arm.\n\nIn the base frame."),
        )
        .unwrap();
    let jac = t
        .function(
            FnSpec::new(
                "end_jacobian",
                &["q"],
                Output::Matrix {
                    rows: 3,
                    cols: 2,
                    data: jacobian(&q),
                },
            )
            .doc("Positional Jacobian of the tip."),
        )
        .unwrap();
    vec![pos, jac]
}

#[test]
fn hash_consing_makes_a_repeated_sum_one_node() {
    let mut t = Tracer::new();
    let x = t.input("x", &["a", "b"]);
    let f = vector_fn(&t, "f", &["x"], vec![(x[0] + x[1]) * (x[0] + x[1])]);
    let r = f.report();
    assert_eq!((r.after.add_sub, r.after.mul), (1, 1));
    assert_eq!((r.before.add_sub, r.before.mul), (2, 1));
}

#[test]
fn constants_fold() {
    let _t = Tracer::new();
    let v = Sym::c(2.0) * Sym::c(3.0) + Sym::c(1.0);
    assert_eq!(v.as_const(), Some(7.0));
    assert_eq!(Sym::c(0.0).sin().as_const(), Some(0.0));
    assert_eq!(Sym::c(4.0).sqrt().as_const(), Some(2.0));
    assert_eq!(Sym::c(1.0).div_or_zero(Sym::c(0.0)).as_const(), Some(0.0));
    assert_eq!(Sym::c(0.0).x_over_sin(Sym::c(0.0)).as_const(), Some(1.0));
}

#[test]
fn identities_simplify() {
    let mut t = Tracer::new();
    let v = t.input("v", &["x", "y"]);
    let (x, y) = (v[0], v[1]);
    let (zero, one) = (Sym::c(0.0), Sym::c(1.0));
    assert_eq!(x * zero, zero);
    assert_eq!(zero * x, zero);
    assert_eq!(x * one, x);
    assert_eq!(one * x, x);
    assert_eq!(x + zero, x);
    assert_eq!(zero + x, x);
    assert_eq!(x - zero, x);
    assert_eq!(zero - x, -x);
    assert_eq!(x - x, zero);
    assert_eq!(x / one, x);
    assert_eq!(x / x, one);
    assert_eq!(-(-x), x);
    assert_eq!((-x) * y, -(x * y));
    assert_eq!((-x) * (-y), x * y);
    assert_eq!(x - (-y), x + y);
    assert_eq!(x + (-y), x - y);
    assert_eq!(-(x - y), y - x);
    assert_eq!(Sym::c(2.0) * (Sym::c(3.0) * x), Sym::c(6.0) * x);
    assert_eq!(Sym::c(2.0) * (x * Sym::c(3.0)), Sym::c(6.0) * x);
    assert_eq!(Sym::c(-1.0) * x, -x);
    assert_eq!(x.div_or_zero(Sym::c(2.0)), x / Sym::c(2.0));
    assert_eq!((-x).cos(), x.cos());
    assert_eq!((-x).sin(), -x.sin());
}

#[test]
fn sine_and_cosine_of_one_argument_are_one_sin_cos_call() {
    let fns = arm_functions();
    let src = fns[0].emit(&EmitOptions::default()).unwrap();
    assert!(src.contains("let (s_q1, c_q1) = m::sin_cos(q1);"), "{src}");
    assert!(
        src.contains("let (s_q12, c_q12) = m::sin_cos(q12);"),
        "{src}"
    );
    assert!(
        !src.contains("m::sin(") && !src.contains("m::cos("),
        "{src}"
    );
    assert_eq!(fns[0].report().sin_cos_pairs, 2);
}

#[test]
fn dead_code_is_removed() {
    let mut t = Tracer::new();
    let x = t.input("x", &["a", "b"]);
    let unused = (x[0] * x[1]).sqrt().named("unused");
    let f = vector_fn(&t, "f", &["x"], vec![x[0] + x[1]]);
    assert!(t.node_count() > f.report().after.nodes());
    assert_eq!(f.report().after.sqrt, 0);
    assert_eq!(f.report().after.mul, 0);
    let src = f.emit(&EmitOptions::default()).unwrap();
    assert!(
        !src.contains("let unused") && !src.contains("sqrt"),
        "{src}"
    );
    let _ = unused;
}

#[test]
fn interpreter_matches_the_f64_instantiation() {
    let fns = arm_functions();
    for q in [[0.0, 0.0], [0.3, -1.2], [2.5, 0.7], [-3.0, 3.1]] {
        let p: Vec<f64> = end_position(&q).iter().copied().collect();
        assert!(close(&fns[0].eval(&[&q]).unwrap(), &p), "q = {q:?}");
        assert!(
            close(&fns[1].eval(&[&q]).unwrap(), &jacobian(&q)),
            "q = {q:?}"
        );
    }
}

#[test]
fn nalgebra_products_trace_like_f64() {
    fn f<T: Real>(v: &[T]) -> Vec<T> {
        let m = Matrix3::new(
            v[0],
            v[1],
            T::c(2.0),
            T::zero(),
            v[2],
            v[0],
            v[1],
            T::one(),
            v[2],
        );
        let a = Vector3::new(v[0], v[1], v[2]);
        let b = m * a;
        let c = a.cross(&b);
        let d = m.transpose() * c;
        vec![b[0], b[1], b[2], c[0], c[1], c[2], d.dot(&a)]
    }
    let mut t = Tracer::new();
    let v = t.input_indexed("v", 3);
    let func = vector_fn(&t, "f", &["v"], f(&v));
    let x = [0.7, -1.3, 2.1];
    assert!(close(&func.eval(&[&x]).unwrap(), &f(&x)));
}

#[test]
fn emitted_code_parses() {
    let src = emit_module(&arm_functions(), &EmitOptions::default()).unwrap();
    let file = syn::parse_file(&src).unwrap();
    // per function: the public entry and one body per target of the
    // default profile (the kernel-only one as these functions take sines of
    // their inputs)
    assert_eq!(file.items.len(), 10);
    for f in ["end_position", "end_jacobian"] {
        for item in [
            format!("pub fn {f}("),
            format!("fn {f}_avx2("),
            format!("fn {f}_avx2_kernel("),
            format!("fn {f}_sse2("),
            format!("fn {f}_scalar("),
        ] {
            assert!(src.contains(&item), "{item}\n{src}");
        }
    }
    // with the scalar profile, one body and no target features
    let scalar = EmitOptions {
        profile: quadtail_codegen::Profile::scalar(),
        ..EmitOptions::default()
    };
    let src = emit_module(&arm_functions(), &scalar).unwrap();
    assert_eq!(syn::parse_file(&src).unwrap().items.len(), 4);
    assert!(
        src.contains("fn end_position_scalar(")
            && !src.contains("target_feature")
            && !src.contains("cfg("),
        "{src}"
    );
    assert!(
        src.contains("pub fn end_jacobian(q: &[f64; 2]) -> [[f64; 2]; 3]"),
        "{src}"
    );
    assert!(src.contains("/// Tip position of the 2-link arm.\n///\n/// In the base frame."));
    assert!(src.starts_with(quadtail_codegen::HEADER));
}

#[test]
fn emission_is_deterministic() {
    let opts = EmitOptions::default();
    let a = emit_module(&arm_functions(), &opts).unwrap();
    let b = emit_module(&arm_functions(), &opts).unwrap();
    assert_eq!(a, b);
}

#[test]
fn common_subexpressions_shrink_the_report() {
    let fns = arm_functions();
    for f in &fns {
        let r = f.report();
        assert!(r.after.ops() < r.before.ops(), "{r}");
        assert!(r.after.nodes() < r.before.nodes(), "{r}");
    }
    let table = fns[1].report().to_string();
    assert!(
        table.contains("add/sub") && table.contains("before"),
        "{table}"
    );
}

#[test]
fn names_are_hints_inputs_or_temporaries() {
    let mut t = Tracer::new();
    let q = t.input("q", &["theta k", "q"]);
    let a = (q[0] * q[1]).named("r[0]");
    let b = (q[0] + q[1]).named("r[0]");
    let c = (a / b).sqrt();
    let f = vector_fn(&t, "names", &["q"], vec![c, q[1].cos(), Sym::c(-0.5)]);
    let src = f.emit(&EmitOptions::default()).unwrap();
    for line in [
        "let theta_k = q[0];",
        "let q_2 = q[1];",
        "let r_0_ = theta_k * q_2;",
        "let r_0__2 = theta_k + q_2;",
        "let c_q_2 = m::cos(q_2);",
        "[t5, c_q_2, -0.5_f64]",
    ] {
        assert!(src.contains(line), "missing `{line}` in\n{src}");
    }
}

#[test]
fn constants_are_printed_to_round_trip() {
    let mut t = Tracer::new();
    let x = t.input("x", &["x"])[0];
    let f = vector_fn(
        &t,
        "k",
        &["x"],
        vec![Sym::c(0.1) * x, Sym::c(1e-300), Sym::c(1.0 / 3.0)],
    );
    let src = f.emit(&EmitOptions::default()).unwrap();
    assert!(src.contains("0.1_f64 * x"), "{src}");
    assert!(
        src.contains("1e-300_f64") && src.contains("0.3333333333333333_f64"),
        "{src}"
    );
}

#[test]
fn unused_parameters_and_math_imports_do_not_warn() {
    let mut t = Tracer::new();
    let x = t.input("x", &["a"]);
    let _y = t.input("y", &["b"]);
    let f = vector_fn(&t, "f", &["x", "y"], vec![x[0] * x[0]]);
    let src = f.emit(&EmitOptions::default()).unwrap();
    assert!(
        src.contains("pub fn f(x: &[f64; 1], _y: &[f64; 1]) -> [f64; 1]"),
        "{src}"
    );
    assert!(!src.contains("use crate::math"), "{src}");
    let opts = EmitOptions {
        math_path: "super::m2".into(),
        ..EmitOptions::default()
    };
    let g = vector_fn(&t, "g", &["x"], vec![x[0].sin()]);
    assert!(g.emit(&opts).unwrap().contains("use super::m2 as m;"));
}

#[test]
fn bad_specs_are_errors() {
    let mut t = Tracer::new();
    let x = t.input("x", &["a"]);
    let y = t.input("y", &["b"]);
    let out = || Output::Vector(vec![x[0] + y[0]]);
    let err =
        |name: &str, inputs: &[&str]| t.function(FnSpec::new(name, inputs, out())).unwrap_err();
    assert!(matches!(err("f", &["x"]), CodegenError::MissingInput { input, .. } if input == "y"));
    assert!(matches!(
        err("f", &["x", "z"]),
        CodegenError::UnknownInput { .. }
    ));
    assert!(matches!(
        err("f", &["x", "x"]),
        CodegenError::DuplicateInput { .. }
    ));
    assert!(matches!(
        err("fn", &["x", "y"]),
        CodegenError::BadFunctionName(_)
    ));
    let m = FnSpec::new(
        "m",
        &["x"],
        Output::Matrix {
            rows: 2,
            cols: 2,
            data: vec![x[0]],
        },
    );
    assert!(matches!(
        t.function(m),
        Err(CodegenError::MatrixShape { .. })
    ));
    let f = t.function(FnSpec::new("f", &["y", "x"], out())).unwrap();
    assert_eq!(f.shape(), Shape::Vector(1));
    assert_eq!(f.eval(&[&[2.0], &[1.0]]).unwrap(), vec![3.0]);
    assert!(f.eval(&[&[2.0]]).is_err());
    let bad = EmitOptions {
        math_path: "not a path".into(),
        ..EmitOptions::default()
    };
    assert!(matches!(f.emit(&bad), Err(CodegenError::BadMathPath(_))));
}

#[test]
fn sines_of_inverse_trig_and_of_cheap_sums_need_no_call() {
    let mut t = Tracer::new();
    let v = t.input("v", &["x", "y"]);
    let (x, y) = (v[0], v[1]);
    assert_eq!(x.acos().cos(), x);
    assert_eq!(x.asin().sin(), x);
    let (a, b) = (x.acos(), (Sym::c(0.5) * y).asin());
    // leg-like: sin/cos of acos + asin, of acos − π, of their sum
    let k = a - Sym::c(core::f64::consts::PI);
    let out = vec![(a + b).sin(), (a + b).cos(), k.sin(), (a + b + k).cos()];
    let f = vector_fn(&t, "legs", &["v"], out.clone());
    assert_eq!(f.report().after.trig, 0, "{}", f.report());
    assert!(f.report().after.sqrt >= 1);
    let xy = [0.3, -0.7];
    let want = {
        let (a, b) = (xy[0].acos(), (0.5 * xy[1]).asin());
        let k = a - core::f64::consts::PI;
        vec![(a + b).sin(), (a + b).cos(), k.sin(), (a + b + k).cos()]
    };
    assert!(close(&f.eval(&[&xy]).unwrap(), &want));
    // a sum of plain inputs keeps its one sin_cos call
    let g = vector_fn(&t, "plain", &["v"], vec![(x + y).sin()]);
    assert_eq!(g.report().after.trig, 1);
}
