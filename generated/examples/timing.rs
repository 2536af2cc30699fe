//! Throwaway timing: generated vs reference, per call.
use quadtail_generated as g;
use quadtail_model::{BaseMode, Model, TailKind};
use std::hint::black_box;
use std::time::Instant;

fn time<F: FnMut() -> f64>(mut f: F) -> f64 {
    // calibrate to ~0.3 s
    let mut iters = 1u64;
    loop {
        let t = Instant::now();
        let mut acc = 0.0;
        for _ in 0..iters {
            acc += f();
        }
        black_box(acc);
        let e = t.elapsed().as_secs_f64();
        if e > 0.3 {
            return e / iters as f64 * 1e9;
        }
        iters *= 2;
    }
}

fn main() {
    for (kind, m) in [(TailKind::Pendulum, &g::pendulum::MODULE), (TailKind::R3, &g::r3::MODULE), (TailKind::Usrt, &g::usrt::MODULE)] {
        let model = Model::builtin(kind);
        let n = model.n();
        let mut q = model.initial_q(&vec![0.1; n - 6]);
        q[3] = 0.05; q[4] = -0.03; q[5] = 0.02;
        let nu: Vec<f64> = (0..n).map(|i| 0.1 * i as f64 - 0.5).collect();
        let nud: Vec<f64> = (0..n).map(|i| 0.3 - 0.05 * i as f64).collect();
        let mut out = vec![0.0; n * n];
        let gid = time(|| { (m.inverse_dynamics)(black_box(&q), black_box(&nu), black_box(&nud), &mut out[..n]); out[0] });
        let gm = time(|| { (m.mass_matrix)(black_box(&q), &mut out); out[0] });
        let rid = time(|| model.inverse_dynamics_twist(black_box(&q), black_box(&nu), black_box(&nud))[0]);
        let rm = time(|| model.mass_matrix_twist(black_box(&q))[0]);
        let r84 = time(|| model.mass_matrix_eq84(BaseMode::Paper, black_box(&q), black_box(&nu))[0]);
        println!("{kind}: ID gen {gid:.0} ns ref {rid:.0} ns ({:.1}x) | M gen {gm:.0} ns ref-composite {rm:.0} ns eq84 {r84:.0} ns ({:.1}x vs eq84)", rid / gid, r84 / gm);
    }
}
