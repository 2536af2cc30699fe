//! `Model::tail_points` (positions alone) gives `Model::skeleton`'s tail
//! points and tail COM (the full kinematics) to the bit.

use quadtail_model::{Model, TailKind};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[test]
fn tail_points_are_the_skeletons_to_the_bit() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for kind in [TailKind::Pendulum, TailKind::R3, TailKind::Usrt] {
        let m = Model::builtin(kind);
        for k in 0..200 {
            let tail: Vec<f64> = (0..m.n() - 6)
                .map(|_| {
                    if k == 0 {
                        0.0
                    } else {
                        rng.random_range(-1.2..1.2)
                    }
                })
                .collect();
            let mut q = m.initial_q(&tail);
            for x in &mut q[..6] {
                *x += if k == 0 {
                    0.0
                } else {
                    rng.random_range(-0.05..0.05)
                };
            }
            let (sk, tp) = (m.skeleton(&q), m.tail_points(&q));
            assert_eq!(tp.points, sk.tail, "{kind} at {q:?}");
            assert_eq!(tp.com, sk.tail_com, "{kind} at {q:?}");
            assert_eq!(m.tail_com(&q), sk.tail_com);
        }
    }
}
