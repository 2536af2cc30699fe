//! The math the generated functions call (`quadtail_generated::math`):
//! its inline sine, cosine, atan2 and `x / sin x`, scalar and four lanes at
//! a time, give `libm`'s digits. The AVX2 lanes are checked where the CPU
//! has them: the workspace builds the generated crate with `dispatch`, as
//! the runtime crate asks for it.

use quadtail_generated::math;

/// The inline `sin_cos` gives `libm::sincos`'s digits on both sides of
/// its switch at π/4, and `sin`/`cos` give `libm`'s (as the reference
/// model's `Real for f64` does).
#[test]
fn sin_cos_is_libms() {
    let mut x = -7.0_f64;
    let mut inline = 0;
    while x < 7.0 {
        for y in [x, core::f64::consts::FRAC_PI_4.next_down(), 1e-9, -3e-8] {
            let (s, c) = math::sin_cos(y);
            let (ls, lc) = libm::sincos(y);
            assert_eq!(
                (s.to_bits(), c.to_bits()),
                (ls.to_bits(), lc.to_bits()),
                "x = {y}"
            );
            assert_eq!(math::sin(y).to_bits(), libm::sin(y).to_bits());
            assert_eq!(math::cos(y).to_bits(), libm::cos(y).to_bits());
            inline += usize::from(y.abs() <= core::f64::consts::FRAC_PI_4);
        }
        x += 1.0e-3 * core::f64::consts::E;
    }
    assert!(inline > 1000, "the inline branch ran {inline} times");
    assert!(math::sin_cos(f64::NAN).0.is_nan());
}

/// Where the entry check of the kernel-only bodies passes, the kernels
/// alone give `libm::sincos`'s bits: +0, tiny and subnormal angles below
/// the kernels' range, its edges; −0, NaN and angles beyond π/4 fail it.
#[test]
fn the_kernel_only_bodies_take_libms_bits() {
    let quarter = core::f64::consts::FRAC_PI_4;
    let small = f64::from_bits(0x3e46_a09e_0000_0000); // the kernels' lower edge
    let xs = [
        0.0,
        5e-324,
        1e-310,
        1e-300,
        1e-20,
        1e-10,
        2f64.powi(-27),
        small,
        small.next_down(),
        small.next_up(),
        1e-8,
        0.3,
        quarter,
        f64::from_bits(0x3fe9_21fb_ffff_ffff), // the last with π/4's high word
    ];
    // each with its negative (but −0, which fails)
    for x in xs
        .iter()
        .flat_map(|&x| [x, -x])
        .filter(|x| x.to_bits() != (-0.0f64).to_bits())
    {
        assert!(math::all_in_kernel_n([x]), "x = {x:e} passes");
        let want = libm::sincos(x);
        let bits = |p: (f64, f64)| (p.0.to_bits(), p.1.to_bits());
        assert_eq!(bits(math::sin_cos_kernel(x)), bits(want), "x = {x:e}");
        let four = math::f4::sin_cos_kernel([x; 4]);
        assert_eq!(bits((four.0[3], four.1[3])), bits(want), "x = {x:e}, lanes");
        #[cfg(target_arch = "x86_64")]
        if math::has_avx2_fma() {
            // SAFETY: the CPU has AVX2
            let four = unsafe { math::x4::sin_cos_kernel([x; 4]) };
            assert_eq!(bits((four.0[1], four.1[1])), bits(want), "x = {x:e}, AVX");
        }
    }
    for x in [
        -0.0,
        f64::NAN,
        f64::INFINITY,
        0.8,
        -0.8,
        f64::from_bits(0x3fe9_21fc_0000_0000),
    ] {
        assert!(!math::all_in_kernel_n([0.1, x]), "x = {x:e} fails");
    }
}

/// Four angles at once give `libm::sincos`'s digits in every lane, in
/// the baseline lanes and (where the CPU has it) the AVX2 ones: all in
/// the kernels' range, and with one lane outside it (lane by lane then).
#[test]
fn sin_cos_of_four_lanes_is_libms() {
    let mut x = -1.0_f64;
    let mut cases = 0;
    while x < 1.0 {
        let all_in = [x, 0.5 * x + 0.1, -0.7 * x, 0.3 - 0.2 * x];
        for (k, odd) in [(0, 2.0), (1, 0.0), (2, 1e-9), (3, f64::NAN)] {
            for a in [all_in, {
                let mut a = all_in;
                a[k] = odd;
                a
            }] {
                let want = a.map(libm::sincos);
                let check = |(s, c): ([f64; 4], [f64; 4])| {
                    let same =
                        |g: f64, w: f64| g.to_bits() == w.to_bits() || (g.is_nan() && w.is_nan());
                    for i in 0..4 {
                        assert!(
                            same(s[i], want[i].0) && same(c[i], want[i].1),
                            "lane {i} of {a:?}"
                        );
                    }
                };
                check(math::f4::sin_cos(a));
                #[cfg(target_arch = "x86_64")]
                if math::has_avx2_fma() {
                    // SAFETY: the CPU has AVX2
                    check(unsafe { math::x4::sin_cos(a) });
                }
                cases += 1;
            }
        }
        x += 1.0e-3 * core::f64::consts::E;
    }
    assert!(cases > 5000, "{cases} cases");
}

/// The inline `atan2` gives `libm::atan2`'s digits in all four quadrants,
/// across atan's reduction ranges, and at the edges it leaves to libm.
#[test]
fn atan2_is_libms() {
    let specials = [
        0.0,
        -0.0,
        1.0,
        -1.0,
        1e-300,
        5e-324,
        1e300,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NAN,
        0.4375,
        0.6875,
        1.1875,
        2.4375,
        1e20,
        1e-20,
    ];
    let mut state = 0x2545_f491_4f6c_dd1d_u64;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        // log-uniform magnitude in about [1e-6, 1e6], either sign
        let u = (state >> 11) as f64 / (1u64 << 53) as f64;
        let m = libm::exp((u - 0.5) * 27.6);
        if state & 1 == 0 {
            m
        } else {
            -m
        }
    };
    let check = |y: f64, x: f64| {
        let (got, want) = (math::atan2(y, x), libm::atan2(y, x));
        assert!(
            got.to_bits() == want.to_bits() || (got.is_nan() && want.is_nan()),
            "atan2({y:e}, {x:e}) = {got:e}, libm {want:e}"
        );
    };
    for _ in 0..20_000 {
        let (y, x) = (next(), next());
        check(y, x);
    }
    for &a in &specials {
        for &b in &specials {
            check(a, b);
        }
    }
    // four at a time: every lane libm's, whether its neighbours leave
    // the fast path or not; a lane not in use is 0
    let same = |g: f64, w: f64| g.to_bits() == w.to_bits() || (g.is_nan() && w.is_nan());
    for round in 0..6_000 {
        let mut y: [f64; 4] = core::array::from_fn(|_| next());
        let x: [f64; 4] = core::array::from_fn(|_| next());
        if round % 3 == 0 {
            y[round % 4] = specials[round % specials.len()];
        }
        let want: [f64; 4] = core::array::from_fn(|i| libm::atan2(y[i], x[i]));
        let check4 = |got: [f64; 4], live: i32| {
            for i in 0..4 {
                let w = if live >> i & 1 == 1 { want[i] } else { 0.0 };
                assert!(same(got[i], w), "lane {i} of atan2({y:?}, {x:?}): {got:?}");
            }
        };
        let (fy, fx) = (math::f4::new(y), math::f4::new(x));
        check4(math::f4::lanes(math::f4::atan2::<0b1111>(fy, fx)), 0b1111);
        check4(math::f4::lanes(math::f4::atan2::<0b0011>(fy, fx)), 0b0011);
        #[cfg(target_arch = "x86_64")]
        if math::has_avx2_fma() {
            // SAFETY: the CPU has AVX2
            unsafe {
                let (vy, vx) = (math::x4::new(y), math::x4::new(x));
                check4(math::x4::lanes(math::x4::atan2::<0b1111>(vy, vx)), 0b1111);
                let two = math::x4::lanes(math::x4::atan2::<0b0011>(vy, vx));
                assert!(same(two[0], want[0]) && same(two[1], want[1]));
            }
        }
    }
}

/// `x / sin x` four at a time has the scalar function's digits on both
/// sides of its switch to the series (x² = 1e-4).
#[test]
fn x_over_sin_of_four_lanes_is_the_scalars() {
    let mut x = -0.05_f64;
    while x < 0.05 {
        let a = [x, -x, 0.5 * x, 1e-3 + x];
        let s = a.map(libm::sin);
        let want = core::array::from_fn::<f64, 4, _>(|i| math::x_over_sin(a[i], s[i]));
        let got = math::f4::lanes(math::f4::x_over_sin(math::f4::new(a), math::f4::new(s)));
        assert_eq!(got.map(f64::to_bits), want.map(f64::to_bits), "{a:?}");
        #[cfg(target_arch = "x86_64")]
        if math::has_avx2_fma() {
            // SAFETY: the CPU has AVX2
            let got = unsafe {
                math::x4::lanes(math::x4::x_over_sin(math::x4::new(a), math::x4::new(s)))
            };
            assert_eq!(got.map(f64::to_bits), want.map(f64::to_bits), "{a:?}");
        }
        x += 1.0e-5 * core::f64::consts::E;
    }
}
