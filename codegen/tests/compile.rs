//! The emitted module and the math module, built as a crate of their own with
//! warnings denied; the built code must give the interpreter's bits.

mod common;

use std::path::Path;
use std::process::Command;

use common::{end_position, jacobian};
use quadtail_codegen::{emit_module, EmitOptions, FnSpec, Output, Sym, Tracer, MATH_MODULE};
use quadtail_model::Real;

// includes y = 0 for div_or_zero and x − y = 0 for the x_over_sin series
const QS: [[f64; 2]; 4] = [[0.0, 0.0], [0.3, -1.2], [2.5, 0.7], [0.4, 0.4]];

/// Whether the emitted functions run an AVX2 and FMA body on this CPU.
fn dispatches_to_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    return std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma");
    #[cfg(not(target_arch = "x86_64"))]
    false
}

fn write(dir: &Path, rel: &str, text: &str) {
    let path = dir.join(rel);
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(path, text).unwrap();
}

#[test]
fn emitted_module_builds_without_warnings_and_matches_the_interpreter() {
    let mut t = Tracer::new();
    let q = t.input("q", &["q1", "q2"]);
    let pos = FnSpec::new(
        "end_position",
        &["q"],
        Output::Vector(end_position(&q).iter().copied().collect()),
    );
    let jac = FnSpec::new(
        "end_jacobian",
        &["q"],
        Output::Matrix {
            rows: 3,
            cols: 2,
            data: jacobian(&q),
        },
    );
    let (x, y) = (q[0], q[1]);
    let mixed = vec![
        (x * x + y * y).sqrt().atan2(-x),
        (Sym::c(0.5) * x).acos() - (Sym::c(-0.25) * y).asin(),
        (x - y).x_over_sin((x - y).sin()) / (Sym::c(1.0) + x * x),
        x.div_or_zero(y) + Sym::c(-2.0) / y,
        -(x * y) * Sym::c(core::f64::consts::PI),
    ];
    let ops = FnSpec::new("mixed_ops", &["q"], Output::Vector(mixed));
    // four lanes of one computation on different constants (as the legs)
    let lanes: [Sym; 4] = Sym::lanes(|i| {
        let l = Sym::c(0.1 * (i + 1) as f64);
        let r = (x * x + l).sqrt();
        (r - y / (r * l)) * -(x + l) + (x * l - y)
    });
    let mut lane_out = lanes.to_vec();
    lane_out.push(lanes[0] * lanes[3] - lanes[1] / lanes[2]);
    // six lanes (four, then two padded) on the sines and cosines of both
    // inputs (one batch of two angles)
    let mut six = [Sym::c(0.0); 6];
    Sym::lanes_for(6, |i| {
        let l = Sym::c(0.3 * (i + 1) as f64);
        let a = (x.sin() * l - y.cos()) / (y.sin() * y.sin() + l) + x.cos() * l;
        // the lane ops with a scalar path of their own (atan2 off its fast path)
        six[i] = a.atan2(y * l - Sym::c(0.2)) + (x * l).x_over_sin((x * l).sin());
    });
    lane_out.extend(six);
    let lane_fn = FnSpec::new("lane_ops", &["q"], Output::Vector(lane_out));
    let fns = [
        t.function(pos).unwrap(),
        t.function(jac).unwrap(),
        t.function(ops).unwrap(),
        t.function(lane_fn).unwrap(),
    ];
    let src = emit_module(&fns, &EmitOptions::default()).unwrap();
    // the same functions cut into parts of 3 statements must give the same bits
    let split_opts = EmitOptions {
        max_statements: 3,
        ..EmitOptions::default()
    };
    let split = emit_module(&fns, &split_opts).unwrap();
    assert!(split.contains("fn end_jacobian_sse2_part2("), "{split}");
    assert!(
        src.contains("let lanes_0 = ") && src.contains("m::f4::") && src.contains("m::x4::"),
        "{src}"
    );
    assert!(
        split.contains("fn lane_ops_sse2_part2(")
            && split.contains("fn lane_ops_avx2_part2(")
            && split.contains("fn lane_ops_avx2_kernel_part2(")
            && split.contains("fn lane_ops_scalar_part2("),
        "{split}"
    );
    // no input angles, no kernel-only body
    assert!(
        src.contains("fn lane_ops_avx2_kernel(") && !src.contains("fn mixed_ops_avx2_kernel("),
        "{src}"
    );
    // the scalar body (the one off x86-64), whole and in parts, run here
    // as the only body of a profile
    let scalar_opts = |max_statements| EmitOptions {
        max_statements,
        profile: quadtail_codegen::Profile::scalar(),
        ..EmitOptions::default()
    };
    let scalar = emit_module(&fns, &scalar_opts(0)).unwrap();
    let scalar_split = emit_module(&fns, &scalar_opts(3)).unwrap();
    assert!(
        !scalar.contains("lanes_") && !scalar.contains("m::f4") && !scalar.contains("m::x4"),
        "{scalar}"
    );
    assert!(
        scalar_split.contains("fn lane_ops_scalar_part2("),
        "{scalar_split}"
    );
    assert!(
        src.contains("= m::f4::sin_cos([") && src.contains("= m::x4::sin_cos(["),
        "{src}"
    );
    assert!(
        src.contains("m::x4::atan2::<15>(")
            && src.contains("m::x4::atan2::<3>(")
            && src.contains("m::f4::x_over_sin("),
        "{src}"
    );
    // the AVX2 body fuses multiply–adds, scalar and on lanes
    assert!(
        src.contains("m::x4::mul_add(")
            && (src.contains("m::x4::fmadd(") || src.contains("m::x4::fmsub(")),
        "{src}"
    );

    let dir = std::env::temp_dir().join(format!("quadtail-codegen-build-{}", std::process::id()));
    write(
        &dir,
        "Cargo.toml",
        "[package]\nname = \"gen_check\"\nversion = \"0.0.0\"\nedition = \"2021\"\n\n\
         [features]\ndefault = [\"dispatch\"]\nstd = []\ndispatch = [\"std\"]\n\n\
         [dependencies]\nlibm = \"0.2\"\n\n[workspace]\n",
    );
    write(&dir, "src/math.rs", MATH_MODULE);
    write(&dir, "src/generated.rs", &src);
    write(&dir, "src/split.rs", &split);
    write(&dir, "src/scalar.rs", &scalar);
    write(&dir, "src/scalar_split.rs", &scalar_split);
    let calls: String = QS
        .iter()
        .map(|q| {
            format!(
                "    let q = {q:?};\n    show(&generated::end_position(&q));\n    \
                 show(&generated::end_jacobian(&q).concat());\n    \
                 show(&generated::mixed_ops(&q));\n    \
                 show(&generated::lane_ops(&q));\n    \
                 show(&split::end_position(&q));\n    \
                 show(&split::end_jacobian(&q).concat());\n    \
                 show(&split::mixed_ops(&q));\n    \
                 show(&split::lane_ops(&q));\n    \
                 show(&scalar::end_position(&q));\n    \
                 show(&scalar::end_jacobian(&q).concat());\n    \
                 show(&scalar::mixed_ops(&q));\n    \
                 show(&scalar::lane_ops(&q));\n    \
                 show(&scalar_split::end_position(&q));\n    \
                 show(&scalar_split::end_jacobian(&q).concat());\n    \
                 show(&scalar_split::mixed_ops(&q));\n    \
                 show(&scalar_split::lane_ops(&q));\n"
            )
        })
        .collect();
    write(
        &dir,
        "src/main.rs",
        &format!(
            "mod generated;\nmod math;\nmod scalar;\nmod scalar_split;\nmod split;\n\nfn show(v: &[f64]) {{\n    for x in v {{\n        \
             println!(\"{{}}\", x.to_bits());\n    }}\n}}\n\nfn main() {{\n{calls}}}\n"
        ),
    );

    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    // the program's output lines, each an f64's bits
    // `cpu`: target features the crate is compiled for (its own target dir)
    let run_for = |extra: &[&str], cpu: &str| -> Vec<u64> {
        let (target, flags) = if cpu.is_empty() {
            (dir.join("target"), "-D warnings".to_owned())
        } else {
            (
                dir.join(format!("target-{}", cpu.replace([',', '+'], ""))),
                format!("-D warnings -C target-feature={cpu}"),
            )
        };
        let out = Command::new(&cargo)
            .args(["run", "--quiet", "--offline"])
            .args(extra)
            .current_dir(&dir)
            .env("CARGO_TARGET_DIR", target)
            .env("RUSTFLAGS", flags)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}\n--- generated ---\n{src}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8(out.stdout)
            .unwrap()
            .lines()
            .map(|l| l.parse().unwrap())
            .collect()
    };
    let run = |extra: &[&str]| run_for(extra, "");
    // with dispatch (the default): the AVX2 body where the CPU has it
    let got = run(&[]);
    // warning-free under clippy's default lints too, where clippy is installed
    let clippy = Command::new(&cargo)
        .args(["clippy", "--quiet", "--offline", "--", "-D", "warnings"])
        .current_dir(&dir)
        .env("CARGO_TARGET_DIR", dir.join("target"))
        .output()
        .unwrap();
    let clippy_missing = String::from_utf8_lossy(&clippy.stderr).contains("no such command");
    assert!(
        clippy.status.success() || clippy_missing,
        "{}",
        String::from_utf8_lossy(&clippy.stderr)
    );
    // without std: no run-time dispatch (the baseline body), libm's sqrt;
    // the interpreter's bits but NaN signs (std's and libm's acos of |x| > 1 differ)
    let nan_as_one = |v: &[u64]| -> Vec<u64> {
        v.iter()
            .map(|&b| {
                if f64::from_bits(b).is_nan() {
                    f64::NAN.to_bits()
                } else {
                    b
                }
            })
            .collect()
    };
    let plain = run(&["--no-default-features"]);
    // the interpreter's bits of the baseline body, or of the fused AVX2 one,
    // for the default profile's modules (whole and split); the scalar
    // profile's two modules give the baseline's bits everywhere
    let want = |fused: bool| -> Vec<u64> {
        QS.iter()
            .flat_map(|q| {
                let eval = |fused: bool| {
                    let f = move |f: &quadtail_codegen::Function| {
                        if fused {
                            f.eval_fma(&[q]).unwrap()
                        } else {
                            f.eval(&[q]).unwrap()
                        }
                    };
                    fns.iter().flat_map(f).collect::<Vec<f64>>()
                };
                let (chosen, scalar) = (eval(fused), eval(false));
                [chosen.clone(), chosen, scalar.clone(), scalar].concat()
            })
            .map(f64::to_bits)
            .collect()
    };
    let (baseline, fused) = (want(false), want(true));
    // fusing rounds differently somewhere, so the check below tells them apart
    assert_ne!(baseline, fused);
    assert_eq!(
        got,
        if dispatches_to_avx2() {
            fused.clone()
        } else {
            baseline.clone()
        }
    );
    let (without, expected) = (nan_as_one(&plain), nan_as_one(&baseline));
    let differ = (without.iter().zip(&expected))
        .filter(|(a, b)| a != b)
        .count();
    assert!(
        differ == 0 && without.len() == expected.len(),
        "the baseline build (no std) and the interpreter differ in {differ} values"
    );
    // std without dispatch: no check at run time, the baseline body
    assert_eq!(
        run(&["--no-default-features", "--features", "std"]),
        baseline
    );
    // compiled for a CPU with AVX2 and FMA: that body chosen at
    // compile time, without std or dispatch
    if dispatches_to_avx2() {
        let fused_no_nan = nan_as_one(&fused);
        let avx2 = run_for(&["--no-default-features"], "+avx2,+fma");
        assert_eq!(nan_as_one(&avx2), fused_no_nan, "compiled for AVX2, no std");
    }
    // KEEP_GEN=1 keeps the crate for a look
    if std::env::var_os("KEEP_GEN").is_none() {
        let _ = std::fs::remove_dir_all(&dir);
    }
}
