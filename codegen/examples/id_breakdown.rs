//! Where the operations go: the traced ID of each built-in model against the
//! same model with one part's masses or stiffnesses zeroed (the part's ops
//! fold away, so the difference is what it costs, kinematics included), and
//! the mass matrix with both triangles traced or the upper one mirrored.
//! `cargo run --release -p quadtail-codegen --example id_breakdown`.

use quadtail_codegen::{trace_model, FnSpec, Output, Sym, Tracer};
use quadtail_model::file::ModelFile;
use quadtail_model::tail::TailParams;
use quadtail_model::{Model, TailKind};

/// Ops after simplification of the generated ID of `file`.
fn id_ops(file: &ModelFile) -> usize {
    let code = trace_model(&Model::new(file.clone())).unwrap();
    code.function("inverse_dynamics")
        .unwrap()
        .report()
        .after
        .ops()
}

/// `file` with one part zeroed.
fn without(file: &ModelFile, part: &str) -> ModelFile {
    let mut f = file.clone();
    let quad = &mut f.quadruped;
    match (part, &mut f.tail) {
        ("legs", _) => (quad.thigh_mass, quad.shank_mass) = (0.0, 0.0),
        ("torso", _) => quad.torso_mass = 0.0,
        ("tail links", TailParams::Pendulum(p)) => p.mass = 0.0,
        ("tail links", TailParams::R3(r)) => {
            r.base_link.mass = 0.0;
            r.base_link.inertia = [0.0; 3];
            r.link.mass = 0.0;
            r.link.inertia = [0.0; 3];
        }
        ("tail links", TailParams::Usrt(u)) => {
            u.link.mass = 0.0;
            u.link.inertia = [0.0; 3];
        }
        ("compression springs", TailParams::Usrt(u)) => u.compression_stiffness = 0.0,
        ("extension springs", TailParams::Usrt(u)) => {
            u.extension_springs
                .stiffness
                .iter_mut()
                .for_each(|k| *k = 0.0);
        }
        ("damping", TailParams::Usrt(u)) => u.damping = 0.0,
        _ => {}
    }
    f
}

fn main() {
    for kind in [TailKind::Pendulum, TailKind::R3, TailKind::Usrt] {
        let model = Model::builtin(kind);
        let file = &model.file;
        let total = id_ops(file);
        println!("== {kind}: ID {total} ops");
        let parts: &[&str] = match kind {
            TailKind::Usrt => &[
                "legs",
                "torso",
                "tail links",
                "compression springs",
                "extension springs",
                "damping",
            ],
            _ => &["legs", "torso", "tail links"],
        };
        for part in parts {
            let rest = id_ops(&without(file, part));
            println!("  {part:<20} {:>6} ops", total - rest);
        }
        let n = model.n();
        let mut t = Tracer::new();
        let q = t.input_indexed("q", n);
        let m = model.mass_matrix_twist(&q);
        let upper: Vec<Sym> = (0..n * n)
            .map(|i| {
                let (r, c) = (i / n, i % n);
                m[r.min(c) * n + r.max(c)]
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
            println!("  {name:<20} {:>6} ops", f.report().after.ops());
        }
    }
}
