//! The generated functions never touch the heap: a counting global
//! allocator (per thread, so other test threads do not count) sees no
//! allocation across calls of every generated function, fixed-size and
//! slice forms, nor across the generated engine's forward dynamics once its
//! scratch is sized. A binary of its own, since the allocator is per binary.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::hint::black_box;

use quadtail::generated::Generated;
use quadtail::Engine;
use quadtail_generated::{pendulum, r3, usrt, MODULES};
use quadtail_model::{BaseMode, Model, TailKind};
use quadtail_tests::{random_state, rng};

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

struct Counting;

// SAFETY: forwards to the system allocator; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations_in(f: impl FnOnce()) -> usize {
    let before = ALLOCATIONS.with(Cell::get);
    f();
    ALLOCATIONS.with(Cell::get) - before
}

/// A valid state of the model, as arrays.
fn state<const N: usize>(kind: TailKind) -> ([f64; N], [f64; N], [f64; N]) {
    let (q, qd, qdd) = random_state(&Model::builtin(kind), &mut rng(500));
    let a = |v: Vec<f64>| <[f64; N]>::try_from(v).unwrap();
    (a(q), a(qd), a(qdd))
}

macro_rules! call_all {
    ($m:ident, $kind:expr) => {{
        let (q, nu, nud) = state::<{ $m::N }>($kind);
        let n = allocations_in(|| {
            black_box($m::inverse_dynamics(black_box(&q), &nu, &nud));
            black_box($m::mass_matrix(black_box(&q)));
            black_box($m::bias(black_box(&q), &nu));
            black_box($m::actuation(black_box(&q)));
            black_box($m::leg_angles(black_box(&q)));
            black_box($m::forward_system(black_box(&q), &nu, &[0.5; $m::N_INPUTS]));
        });
        assert_eq!(n, 0, "{}: fixed-size functions allocated", $m::NAME);
    }};
}

#[test]
fn generated_functions_do_not_allocate() {
    assert_eq!(
        allocations_in(|| drop(black_box(vec![1.0]))),
        1,
        "the counter counts"
    );
    call_all!(pendulum, TailKind::Pendulum);
    call_all!(r3, TailKind::R3);
    call_all!(usrt, TailKind::Usrt);

    for kind in [TailKind::Pendulum, TailKind::R3, TailKind::Usrt] {
        let m = MODULES.iter().find(|m| m.name == kind.name()).unwrap();
        let (q, nu, nud) = random_state(&Model::builtin(kind), &mut rng(501));
        let u = vec![0.5; m.n_inputs];
        let mut out = vec![0.0; m.n * (m.n + m.n_inputs)];
        let n = allocations_in(|| {
            (m.inverse_dynamics)(&q, &nu, &nud, &mut out[..m.n]);
            (m.mass_matrix)(&q, &mut out[..m.n * m.n]);
            (m.bias)(&q, &nu, &mut out[..m.n]);
            (m.actuation)(&q, &mut out[..m.n * m.n_inputs]);
            (m.leg_angles)(&q, &mut out[..12]);
            (m.forward_system)(&q, &nu, &u, &mut out[..m.n * (m.n + 1)]);
        });
        assert_eq!(n, 0, "{}: slice functions allocated", m.name);
        assert!(out.iter().all(|x| x.is_finite()));
    }
}

#[test]
fn the_generated_engines_forward_dynamics_does_not_allocate_once_warm() {
    for kind in [TailKind::Pendulum, TailKind::R3, TailKind::Usrt] {
        for mode in [BaseMode::Exact, BaseMode::Paper] {
            let model = Model::builtin(kind);
            let g = Generated::new(model.clone(), mode).unwrap();
            let (q, qd, _) = random_state(&model, &mut rng(502));
            let u = vec![0.5; model.n_inputs()];
            let mut qdd = vec![0.0; model.n()];
            // the first call sizes this thread's scratch
            g.forward_dynamics(&q, &qd, &u, &mut qdd).unwrap();
            let n = allocations_in(|| {
                g.forward_dynamics(&q, &qd, &u, &mut qdd).unwrap();
                g.tail_dynamics(&q, &qd, &u, &mut qdd[6..]).unwrap();
            });
            assert_eq!(n, 0, "{kind} {mode}: forward dynamics allocated");
            assert!(qdd.iter().all(|x| x.is_finite()));
        }
    }
}
