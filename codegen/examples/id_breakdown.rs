//! Where the operations go: the traced ID split by the bodies whose loads
//! it sums (each part counted with the kinematics it needs), and the mass
//! matrix with both triangles traced or the upper one mirrored. `cargo run --release -p quadtail-codegen --example id_breakdown`.

use quadtail_codegen::{FnSpec, Output, Sym, Tracer};
use quadtail_model::{Model, Real, TailKind};

fn main() {
    for kind in [TailKind::Pendulum, TailKind::R3, TailKind::Usrt] {
        let model = Model::builtin(kind);
        let n = model.n();
        let mut t = Tracer::new();
        let q = t.input_indexed("q", n);
        let nu = t.input_indexed("nu", n);
        let nud = t.input_indexed("nud", n);
        let k = model.kinematics(&q, &nu, &nud);
        let bodies = model.bodies(&k);
        let g = model.file.gravity;
        let sum = |range: std::ops::Range<usize>| {
            let mut out = vec![Sym::c(0.0); n];
            for b in &bodies[range] {
                b.add_load(g, &mut out);
            }
            out
        };
        let nb = bodies.len();
        let parts = [
            ("torso", sum(0..1)),
            ("legs (8 bars)", sum(1..9)),
            ("tail bodies", sum(9..nb)),
            ("all bodies", sum(0..nb)),
            ("ID total", model.inverse_dynamics_twist(&q, &nu, &nud)),
        ];
        let m = model.mass_matrix_twist(&q);
        let upper: Vec<Sym> = (0..n * n)
            .map(|i| {
                let (r, c) = (i / n, i % n);
                if r <= c {
                    m[i]
                } else {
                    m[c * n + r]
                }
            })
            .collect();
        for (name, data) in [
            ("M both triangles", m.clone()),
            ("M upper, mirrored", upper),
        ] {
            let f = t
                .function(FnSpec::new(
                    "m",
                    &["q"],
                    Output::Matrix {
                        rows: n,
                        cols: n,
                        data,
                    },
                ))
                .unwrap();
            println!("  {name:<16} {:>6} ops", f.report().after.ops());
        }
        println!("== {kind} ({nb} bodies)");
        for (name, out) in parts {
            let f = t
                .function(FnSpec::new("f", &["q", "nu", "nud"], Output::Vector(out)))
                .unwrap();
            println!("  {name:<16} {:>6} ops", f.report().after.ops());
        }
    }
}
