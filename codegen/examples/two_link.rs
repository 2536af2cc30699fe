//! Traces the 2-link arm of the tests and prints the reports and the code:
//! `cargo run -p quadtail-codegen --example two_link`.

#[path = "../tests/common/mod.rs"]
mod common;

use quadtail_codegen::{emit_module, EmitOptions, FnSpec, Output, Tracer};

fn main() {
    let mut t = Tracer::new();
    let q = t.input("q", &["q1", "q2"]);
    let p = common::end_position(&q).iter().copied().collect();
    let pos = FnSpec::new("end_position", &["q"], Output::Vector(p)).doc("Tip position.");
    let jac = FnSpec::new(
        "end_jacobian",
        &["q"],
        Output::Matrix {
            rows: 3,
            cols: 2,
            data: common::jacobian(&q),
        },
    )
    .doc("Positional Jacobian of the tip, 3x2.");
    let fns = [t.function(pos).unwrap(), t.function(jac).unwrap()];
    for f in &fns {
        println!("{}", f.report());
    }
    print!("{}", emit_module(&fns, &EmitOptions::default()).unwrap());
}
