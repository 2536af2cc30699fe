//! Latency of the floating-point ops the generated kernels are made of, in
//! cycles of this machine's core: a chain of dependent instructions each, timed
//! against a chain of `imul`s (3 cycles on every x86-64 core of the last
//! decade), so the clock needs no reading; and the divider's cycles per
//! square root or division when they do not wait on each other, which
//! llvm-mca's Sapphire Rapids model takes for one (BENCHMARKS.md's history in git).
//!
//! `cargo run --release -p quadtail-benches --bin op_latency [ROUNDS]`

use std::time::Instant;

#[cfg(target_arch = "x86_64")]
fn main() {
    if !(std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")) {
        eprintln!("op_latency: this CPU has no AVX2 and FMA, which the generated kernels use");
        std::process::exit(1);
    }
    let rounds = match std::env::args().nth(1).map(|s| s.parse::<usize>()) {
        None => 3,
        Some(Ok(r)) if r > 0 => r,
        Some(_) => {
            eprintln!("usage: op_latency [ROUNDS] (a positive integer, default 3)");
            std::process::exit(2);
        }
    };
    for _ in 0..rounds {
        let cycle = chain::imul() / 3.0;
        let cycles = |ops: &[chain::Op]| {
            let row: Vec<String> = (ops.iter())
                .map(|(name, f)| format!("{name} {:.2}", f() / cycle))
                .collect();
            row.join(", ")
        };
        println!(
            "{:.2} GHz; latency in cycles: {}",
            1e-9 / cycle,
            cycles(&chain::ALL)
        );
        println!(
            "  divider, cycles per independent op: {}",
            cycles(&chain::DIVIDER)
        );
    }
}

#[cfg(not(target_arch = "x86_64"))]
fn main() {
    eprintln!("op_latency measures x86-64 instructions; this is another architecture");
    std::process::exit(1);
}

/// Each function runs its instruction eight to an `asm!` block, in a chain of
/// dependent ones (`8 N`) or, for the divider, independent ones (`N`), and
/// returns seconds per instruction.
#[cfg(target_arch = "x86_64")]
mod chain {
    use super::*;
    use std::arch::asm;
    use std::hint::black_box;

    const N: u64 = 50_000_000;

    type Chain = fn() -> f64;
    /// An instruction's name and its timing function.
    pub type Op = (&'static str, Chain);
    pub const ALL: [Op; 5] = [
        ("vaddsd", addsd),
        ("vmulsd", mulsd),
        ("vfmadd (from a factor)", fma_factor),
        ("vfmadd (from the addend)", fma_addend),
        ("vaddpd ymm", addpd),
    ];

    pub const DIVIDER: [Op; 4] = [
        ("vsqrtpd ymm", sqrtpd4),
        ("vsqrtpd xmm", sqrtpd2),
        ("vdivpd ymm", divpd4),
        ("vdivpd xmm", divpd2),
    ];

    fn per_op(t: Instant, count: u64) -> f64 {
        t.elapsed().as_secs_f64() / count as f64
    }

    pub fn imul() -> f64 {
        let (mut a, m) = (black_box(3u64), black_box(5u64));
        let t = Instant::now();
        for _ in 0..N {
            // SAFETY: register arithmetic only
            unsafe {
                asm!("imul {a}, {m}", "imul {a}, {m}", "imul {a}, {m}", "imul {a}, {m}",
                     "imul {a}, {m}", "imul {a}, {m}", "imul {a}, {m}", "imul {a}, {m}",
                     a = inout(reg) a, m = in(reg) m, options(nomem, nostack, pure));
            }
        }
        black_box(a);
        per_op(t, 8 * N)
    }

    /// `x = op(x, y, z)` eight times per iteration, `N` iterations, `x` in an
    /// xmm register.
    macro_rules! fp_chain {
        ($name:ident, $ins:literal) => {
            fn $name() -> f64 {
                let (mut x, y, z) = (black_box(1.0f64), black_box(1.0f64), black_box(0.0f64));
                let t = Instant::now();
                for _ in 0..N {
                    // SAFETY: register arithmetic only; main checked AVX2 and FMA
                    unsafe {
                        asm!($ins, $ins, $ins, $ins, $ins, $ins, $ins, $ins, "/* {y} {z} */",
                             x = inout(xmm_reg) x, y = in(xmm_reg) y, z = in(xmm_reg) z,
                             options(nomem, nostack, pure));
                    }
                }
                black_box(x);
                per_op(t, 8 * N)
            }
        };
    }
    fp_chain!(addsd, "vaddsd {x}, {x}, {z}");
    fp_chain!(mulsd, "vmulsd {x}, {x}, {y}");
    // x = y·x + z and x = y·z + x
    fp_chain!(fma_factor, "vfmadd213sd {x}, {y}, {z}");
    fp_chain!(fma_addend, "vfmadd231sd {x}, {y}, {z}");
    fp_chain!(addpd, "vaddpd {x:y}, {x:y}, {z:y}");

    /// `r = op(y)` eight times per iteration, `N / 8` iterations, no result
    /// read: the ops wait only for the divider.
    macro_rules! independent {
        ($name:ident, $ins:literal) => {
            fn $name() -> f64 {
                let y = black_box(2.0f64);
                let t = Instant::now();
                for _ in 0..N / 8 {
                    // SAFETY: register arithmetic only; main checked AVX2
                    unsafe {
                        asm!($ins, $ins, $ins, $ins, $ins, $ins, $ins, $ins,
                             y = in(xmm_reg) y, r = out(xmm_reg) _,
                             options(nomem, nostack));
                    }
                }
                per_op(t, N)
            }
        };
    }
    independent!(sqrtpd4, "vsqrtpd {r:y}, {y:y}");
    independent!(sqrtpd2, "vsqrtpd {r}, {y}");
    independent!(divpd4, "vdivpd {r:y}, {y:y}, {y:y}");
    independent!(divpd2, "vdivpd {r}, {y}, {y}");
}
