//! The scalar trait the whole model is written against.
//!
//! `f64` gives the reference implementation; the generator's symbolic scalar
//! records the same code as an expression graph. The model code must therefore
//! be branch-free in values of this type: every state-dependent choice is one
//! of the primitives below, never an `if` on a value.

use core::fmt::Debug;
use core::ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Sub, SubAssign};

/// Arithmetic, elementary functions and the model's few special primitives.
pub trait Real:
    Copy
    + Debug
    + PartialEq
    + 'static
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
    + DivAssign
    + num_traits::Zero
    + num_traits::One
{
    /// A constant (a literal, or a number derived from the topology).
    fn c(x: f64) -> Self;
    /// A model parameter, read from its field of the model file: its value
    /// for numeric scalars. The generator makes the fields it is told of
    /// inputs of the generated code (by address), the rest constants, so the
    /// model reads every length, mass and stiffness through this.
    #[inline]
    fn param(x: &f64) -> Self {
        Self::c(*x)
    }
    fn sin(self) -> Self;
    fn cos(self) -> Self;
    fn sqrt(self) -> Self;
    /// `(sin, cos)`, for numeric scalars in one call.
    #[inline]
    fn sin_cos(self) -> (Self, Self) {
        (self.sin(), self.cos())
    }
    /// `self.atan2(x)` is the angle of the point `(x, self)`.
    fn atan2(self, x: Self) -> Self;
    fn acos(self) -> Self;
    fn asin(self) -> Self;
    /// `x / sin x` given `sin = sin x` (so no sine is evaluated again),
    /// continued by 1 at `x = 0` (finite and smooth on (−π, π)).
    fn x_over_sin(self, sin: Self) -> Self;
    /// `self / den`, defined as 0 where `den == 0` (removable 0/0 of Eq. 64).
    fn div_or_zero(self, den: Self) -> Self;

    fn sq(self) -> Self {
        self * self
    }

    /// A name for this value, as a hint to the code generator (`theta_k_2`);
    /// numeric scalars ignore it.
    #[inline]
    fn named(self, _name: &str) -> Self {
        self
    }

    /// `[f(0), …, f(N − 1)]`: N computations that make the same sequence of
    /// operations on different data (the four legs). The generator may run
    /// them side by side as SIMD lanes; numeric scalars just call `f`.
    #[inline]
    fn lanes<T, const N: usize>(f: impl FnMut(usize) -> T) -> [T; N] {
        core::array::from_fn(f)
    }

    /// `f(0); …; f(n − 1)`, as [`lanes`](Self::lanes) but for a count known
    /// only at run time and for effects (`f` writes its lane's results): the
    /// generator runs them side by side four at a time.
    #[inline]
    fn lanes_for(n: usize, f: impl FnMut(usize)) {
        (0..n).for_each(f)
    }
}

/// Angles through `libm`: the generated code's math does too (faster than
/// glibc here), so reference, interpreter and generated code agree to the
/// bit on every platform.
impl Real for f64 {
    #[inline]
    fn c(x: f64) -> Self {
        x
    }
    #[inline]
    fn sin(self) -> Self {
        libm::sin(self)
    }
    #[inline]
    fn cos(self) -> Self {
        libm::cos(self)
    }
    #[inline]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline]
    fn sin_cos(self) -> (Self, Self) {
        libm::sincos(self)
    }
    #[inline]
    fn atan2(self, x: Self) -> Self {
        libm::atan2(self, x)
    }
    #[inline]
    fn acos(self) -> Self {
        f64::acos(self)
    }
    #[inline]
    fn asin(self) -> Self {
        f64::asin(self)
    }
    #[inline]
    fn x_over_sin(self, sin: Self) -> Self {
        x_over_sin(self, sin)
    }
    #[inline]
    fn div_or_zero(self, den: Self) -> Self {
        if den == 0.0 {
            0.0
        } else {
            self / den
        }
    }
}

/// `x / sin x` given `sin = sin x`, with a series near 0, where the quotient
/// loses digits.
#[inline]
pub fn x_over_sin(x: f64, sin: f64) -> f64 {
    let x2 = x * x;
    if x2 < 1e-4 {
        // 1 + x²/6 + 7x⁴/360 + 31x⁶/15120: error < 1e-18 for |x| < 1e-2
        1.0 + x2 * (1.0 / 6.0 + x2 * (7.0 / 360.0 + x2 * (31.0 / 15120.0)))
    } else {
        x / sin
    }
}

/// `(∂/∂x, ∂/∂sin)` of [`x_over_sin`] as a function of its two arguments:
/// `(1/sin, −x/sin²)` where it divides, `(g'(x), 0)` on its series, so that
/// `dg = ∂x·dx + ∂sin·d(sin x)` has no 0/0 near 0.
#[inline]
pub fn x_over_sin_partials(x: f64, sin: f64) -> (f64, f64) {
    let x2 = x * x;
    if x2 < 1e-4 {
        // g' = x/3 + 7x³/90 + 31x⁵/2520: error < 1e-16 for |x| < 1e-2
        (
            x * (1.0 / 3.0 + x2 * (7.0 / 90.0 + x2 * (31.0 / 2520.0))),
            0.0,
        )
    } else {
        let inv = 1.0 / sin;
        (inv, -x * inv * inv)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn x_over_sin_is_continuous_across_the_series_switch() {
        for &x in &[0.0, 1e-9, 9.99e-3, 1.0001e-2, 0.5, -0.3] {
            let exact = if x == 0.0 { 1.0 } else { x / f64::sin(x) };
            assert!((x_over_sin(x, x.sin()) - exact).abs() < 1e-15, "x = {x}");
        }
    }

    #[test]
    fn div_or_zero_is_zero_only_at_zero_denominator() {
        assert_eq!(Real::div_or_zero(0.0, 0.0), 0.0);
        assert_eq!(Real::div_or_zero(1.0, 4.0), 0.25);
    }
}
