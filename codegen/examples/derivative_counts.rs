//! Operation counts of the generated derivatives by each sweep, traced as
//! the generator traces them (twist coordinates; docs/codegen.md,
//! "Derivatives"):
//! `cargo run --release -p quadtail-codegen --example derivative_counts`.

use quadtail_codegen::{FnSpec, Output, Sweep, Sym, Tracer};
use quadtail_model::{Model, Real, TailKind};

fn main() {
    println!("model     ID ops   ∂ID/∂(q, ν): forward  reverse   ∂(A u)/∂q: forward  reverse");
    for kind in [TailKind::Pendulum, TailKind::R3, TailKind::Usrt] {
        let model = Model::builtin(kind);
        let (n, c) = (model.n(), model.n_inputs());
        let mut t = Tracer::new();
        let q = t.input_indexed("q", n);
        let nu = t.input_indexed("nu", n);
        let nud = t.input_indexed("nud", n);
        let u = t.input_indexed("u", c);
        let id = model.inverse_dynamics_twist(&q, &nu, &nud);
        let act = model.actuation_twist(&q);
        let au: Vec<Sym> = (0..n)
            .map(|r| (0..c).fold(Sym::c(0.0), |s, j| s + act[r * c + j] * u[j]))
            .collect();
        let x: Vec<Sym> = q.iter().chain(&nu).copied().collect();
        let ops = |t: &Tracer, data: Vec<Sym>| {
            let f = t
                .function(FnSpec::new(
                    "f",
                    &["q", "nu", "nud", "u"],
                    Output::Vector(data),
                ))
                .expect("traced");
            f.report().after.ops()
        };
        let mut line = format!("{:<8} {:>7}", kind.to_string(), ops(&t, id.clone()));
        for (out, wrt, pad) in [(&id, &x, 22), (&au, &q, 20)] {
            let f = ops(&t, t.jacobian(out, wrt, Sweep::Forward));
            let r = ops(&t, t.jacobian(out, wrt, Sweep::Reverse));
            line += &format!("{f:>pad$} {r:>8}");
        }
        println!("{line}");
    }
}
