//! Forward-mode derivatives: a [`Real`] that carries its value and its
//! derivatives along `D` directions at once, so the reference model gives
//! exact Jacobians (to round-off) by running its own code on it.
//!
//! Seed input `i` of a function with [`Dual::var`] (derivative 1 along one
//! direction, 0 along the others); every output then holds, in `d[k]`, its
//! derivative along direction `k`. [`jacobian`] does this in chunks of `D`
//! for any number of inputs.

use core::cell::RefCell;
use core::ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Sub, SubAssign};

use crate::Real;

/// `v + Σ_k d[k]·ε_k` with `ε_j ε_k = 0`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dual<const D: usize> {
    pub v: f64,
    pub d: [f64; D],
}

impl<const D: usize> Dual<D> {
    /// A constant: no derivative.
    pub const fn constant(v: f64) -> Self {
        Dual { v, d: [0.0; D] }
    }

    /// The variable of direction `k`: derivative 1 along it.
    pub fn var(v: f64, k: usize) -> Self {
        let mut d = [0.0; D];
        d[k] = 1.0;
        Dual { v, d }
    }

    /// `f(v)` with derivative `f'(v)`: the chain rule.
    #[inline]
    fn chain(self, f: f64, df: f64) -> Self {
        Dual {
            v: f,
            d: self.d.map(|x| df * x),
        }
    }
}

/// `∂f/∂x` (rows: outputs, columns: inputs) of `f` at `x`, by forward
/// derivatives along `D` inputs per call of `f`, and `f(x)`.
pub fn jacobian<const D: usize>(
    x: &[f64],
    f: impl Fn(&[Dual<D>]) -> Vec<Dual<D>>,
) -> (Vec<f64>, Vec<Vec<f64>>) {
    let mut values = Vec::new();
    let mut jac: Vec<Vec<f64>> = Vec::new();
    for start in (0..x.len().max(1)).step_by(D) {
        let seeded: Vec<Dual<D>> = (x.iter().enumerate())
            .map(|(i, &v)| match i.checked_sub(start) {
                Some(k) if k < D => Dual::var(v, k),
                _ => Dual::constant(v),
            })
            .collect();
        let out = f(&seeded);
        if jac.is_empty() {
            values = out.iter().map(|y| y.v).collect();
            jac = vec![vec![0.0; x.len()]; out.len()];
        }
        for (row, y) in jac.iter_mut().zip(&out) {
            for (k, col) in (start..x.len().min(start + D)).enumerate() {
                row[col] = y.d[k];
            }
        }
    }
    (values, jac)
}

std::thread_local! {
    /// Model parameters seeded as variables: (field address, direction).
    static SEEDED: RefCell<Vec<(usize, usize)>> = const { RefCell::new(Vec::new()) };
}

/// Runs `f` with the model parameters at `fields` as variables: while it
/// runs, `Dual::param(&field)` on this thread of the k-th field is the
/// variable of direction k (any other field a constant). The fields must
/// stay where they are while `f` runs.
pub fn with_parameters<R>(fields: &[*const f64], f: impl FnOnce() -> R) -> R {
    struct Reset;
    impl Drop for Reset {
        fn drop(&mut self) {
            SEEDED.with(|s| s.borrow_mut().clear());
        }
    }
    SEEDED.with(|s| {
        let mut s = s.borrow_mut();
        s.clear();
        s.extend(fields.iter().enumerate().map(|(k, p)| (*p as usize, k)));
    });
    let _reset = Reset;
    f()
}

impl<const D: usize> Add for Dual<D> {
    type Output = Self;
    #[inline]
    fn add(self, o: Self) -> Self {
        Dual {
            v: self.v + o.v,
            d: core::array::from_fn(|k| self.d[k] + o.d[k]),
        }
    }
}

impl<const D: usize> Sub for Dual<D> {
    type Output = Self;
    #[inline]
    fn sub(self, o: Self) -> Self {
        Dual {
            v: self.v - o.v,
            d: core::array::from_fn(|k| self.d[k] - o.d[k]),
        }
    }
}

impl<const D: usize> Mul for Dual<D> {
    type Output = Self;
    #[inline]
    fn mul(self, o: Self) -> Self {
        Dual {
            v: self.v * o.v,
            d: core::array::from_fn(|k| self.d[k] * o.v + self.v * o.d[k]),
        }
    }
}

impl<const D: usize> Div for Dual<D> {
    type Output = Self;
    #[inline]
    fn div(self, o: Self) -> Self {
        let q = self.v / o.v;
        Dual {
            v: q,
            d: core::array::from_fn(|k| (self.d[k] - q * o.d[k]) / o.v),
        }
    }
}

impl<const D: usize> Neg for Dual<D> {
    type Output = Self;
    #[inline]
    fn neg(self) -> Self {
        Dual {
            v: -self.v,
            d: self.d.map(|x| -x),
        }
    }
}

macro_rules! assign_ops {
    ($($Assign:ident $assign:ident $op:tt;)*) => {$(
        impl<const D: usize> $Assign for Dual<D> {
            #[inline]
            fn $assign(&mut self, o: Self) {
                *self = *self $op o;
            }
        }
    )*};
}

assign_ops! {
    AddAssign add_assign +;
    SubAssign sub_assign -;
    MulAssign mul_assign *;
    DivAssign div_assign /;
}

impl<const D: usize> num_traits::Zero for Dual<D> {
    fn zero() -> Self {
        Dual::constant(0.0)
    }
    fn is_zero(&self) -> bool {
        self.v == 0.0 && self.d.iter().all(|x| *x == 0.0)
    }
}

impl<const D: usize> num_traits::One for Dual<D> {
    fn one() -> Self {
        Dual::constant(1.0)
    }
}

impl<const D: usize> Real for Dual<D> {
    #[inline]
    fn c(x: f64) -> Self {
        Dual::constant(x)
    }
    /// A variable inside [`with_parameters`] for a seeded field, else a constant.
    fn param(x: &f64) -> Self {
        let addr = core::ptr::from_ref(x) as usize;
        let k = SEEDED.with(|s| s.borrow().iter().find(|(a, _)| *a == addr).map(|(_, k)| *k));
        match k {
            Some(k) if k < D => Dual::var(*x, k),
            _ => Dual::constant(*x),
        }
    }
    #[inline]
    fn sin(self) -> Self {
        let (s, c) = libm::sincos(self.v);
        self.chain(s, c)
    }
    #[inline]
    fn cos(self) -> Self {
        let (s, c) = libm::sincos(self.v);
        self.chain(c, -s)
    }
    #[inline]
    fn sin_cos(self) -> (Self, Self) {
        let (s, c) = libm::sincos(self.v);
        (self.chain(s, c), self.chain(c, -s))
    }
    #[inline]
    fn sqrt(self) -> Self {
        let r = libm::sqrt(self.v);
        self.chain(r, 0.5 / r)
    }
    /// `d atan2(y, x) = (x dy − y dx) / (x² + y²)`
    fn atan2(self, x: Self) -> Self {
        let r2 = x.v * x.v + self.v * self.v;
        Dual {
            v: libm::atan2(self.v, x.v),
            d: core::array::from_fn(|k| (x.v * self.d[k] - self.v * x.d[k]) / r2),
        }
    }
    fn acos(self) -> Self {
        self.chain(libm::acos(self.v), -1.0 / libm::sqrt(1.0 - self.v * self.v))
    }
    fn asin(self) -> Self {
        self.chain(libm::asin(self.v), 1.0 / libm::sqrt(1.0 - self.v * self.v))
    }
    /// `dg = ∂x·dx + ∂sin·d(sin)` with [`crate::scalar::x_over_sin_partials`]
    /// (the series of `g'` near 0, where the quotient's rule loses digits).
    fn x_over_sin(self, sin: Self) -> Self {
        let (gx, gs) = crate::scalar::x_over_sin_partials(self.v, sin.v);
        Dual {
            v: crate::scalar::x_over_sin(self.v, sin.v),
            d: core::array::from_fn(|k| gx * self.d[k] + gs * sin.d[k]),
        }
    }
    /// 0, with no derivative, where `den` is 0 (as the `f64` form).
    fn div_or_zero(self, den: Self) -> Self {
        if den.v == 0.0 {
            Dual::constant(0.0)
        } else {
            self / den
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each primitive's derivative against a central difference of its
    /// `f64` form.
    #[test]
    fn primitives_match_central_differences() {
        type D2 = Dual<2>;
        let h = 1e-6;
        let cases: [(f64, fn(D2) -> D2, fn(f64) -> f64); 7] = [
            (0.7, |x| x.sin(), |x| x.sin()),
            (0.7, |x| x.cos(), |x| x.cos()),
            (2.3, |x| x.sqrt(), |x| x.sqrt()),
            (0.4, |x| x.acos(), |x| x.acos()),
            (0.4, |x| x.asin(), |x| x.asin()),
            (0.3, |x| x.x_over_sin(x.sin()), |x| x / x.sin()),
            (0.004, |x| x.x_over_sin(x.sin()), |x| x / x.sin()),
        ];
        for (i, (x, f, g)) in cases.into_iter().enumerate() {
            let d = f(Dual::var(x, 1)).d;
            let fd = (g(x + h) - g(x - h)) / (2.0 * h);
            assert!(
                (d[1] - fd).abs() < 1e-8 && d[0] == 0.0,
                "case {i}: {} vs {fd}",
                d[1]
            );
        }
        let (y, x) = (Dual::<2>::var(0.3, 0), Dual::<2>::var(-1.2, 1));
        let a = y.atan2(x);
        let fy = ((0.3 + h).atan2(-1.2) - (0.3 - h).atan2(-1.2)) / (2.0 * h);
        let fx = (0.3f64.atan2(-1.2 + h) - 0.3f64.atan2(-1.2 - h)) / (2.0 * h);
        assert!((a.d[0] - fy).abs() < 1e-8 && (a.d[1] - fx).abs() < 1e-8);
        // x/sin x at 0: value 1, slope 0
        let z = Dual::<1>::var(0.0, 0);
        assert_eq!(z.x_over_sin(z.sin()), Dual { v: 1.0, d: [0.0] });
    }

    #[test]
    fn jacobian_covers_more_inputs_than_directions() {
        // f(x) = [x0·x1·x2, x3 / x0], 4 inputs in chunks of 3
        let x = [1.5, -2.0, 0.5, 3.0];
        let (v, j) = jacobian::<3>(&x, |x| vec![x[0] * x[1] * x[2], x[3] / x[0]]);
        assert_eq!(v, vec![-1.5, 2.0]);
        let want = [[-1.0, 0.75, -3.0, 0.0], [-3.0 / 2.25, 0.0, 0.0, 1.0 / 1.5]];
        for (r, w) in j.iter().zip(want) {
            for (a, b) in r.iter().zip(w) {
                assert!((a - b).abs() < 1e-15, "{j:?}");
            }
        }
    }
}
