//! Traces the three built-in models and prints each function's report:
//! `cargo run --release -p quadtail-codegen --example model_report`.

use quadtail_codegen::{emit_module, trace_model, EmitOptions};
use quadtail_model::{Model, TailKind};

fn main() {
    for kind in [TailKind::Pendulum, TailKind::R3, TailKind::Usrt] {
        let t0 = std::time::Instant::now();
        let code = trace_model(&Model::builtin(kind)).unwrap();
        let t1 = t0.elapsed();
        let src = emit_module(&code.functions, &EmitOptions::default()).unwrap();
        println!(
            "== {kind}: traced in {t1:.2?}, emitted in {:.2?}, {} lines",
            t0.elapsed() - t1,
            src.lines().count()
        );
        for f in &code.functions {
            println!("{}", f.report());
        }
    }
}
