//! A fixed number of f64 lanes with element-wise arithmetic, for the pair loop's SIMD across
//! pairs (docs/physics.md, "Equations"; ARCHITECTURE.md, "Speed").
//!
//! Every operation is the IEEE-754 operation of each lane (no fused multiply–add, no
//! reassociation), so a lane's result is the bits the same scalar expression gives, on any
//! instruction set: the compiler turns the element loops into SSE2, AVX2 or AVX-512
//! instructions as the function it is inlined into allows, and results do not change with
//! the machine. Branches become [`F64s::select`]: both sides are computed and one kept,
//! which is why a value a lane discards may be infinite or NaN.

use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

/// How many pairs one pass of the pair loop takes at once: four f64 fill an AVX2 register.
/// The lane count fixes the order of every pair sum (lane l sums the pairs l, l + LANES, …,
/// then the lanes are added in a fixed tree), so it is a constant, not a property of the
/// machine.
pub const LANES: usize = 4;

/// [`LANES`] f64 values.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C, align(32))]
pub struct F64s(pub [f64; LANES]);

/// A comparison's result per lane.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Mask(pub [bool; LANES]);

impl F64s {
    pub const ZERO: Self = Self([0.0; LANES]);

    #[inline(always)]
    pub fn splat(x: f64) -> Self {
        Self([x; LANES])
    }

    #[inline(always)]
    pub fn from_fn(f: impl FnMut(usize) -> f64) -> Self {
        Self(std::array::from_fn(f))
    }

    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        Self(self.0.map(f))
    }

    #[inline(always)]
    fn zip(self, o: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        Self(std::array::from_fn(|l| f(self.0[l], o.0[l])))
    }

    #[inline(always)]
    pub fn sqrt(self) -> Self {
        self.map(f64::sqrt)
    }

    #[inline(always)]
    pub fn abs(self) -> Self {
        self.map(f64::abs)
    }

    /// Lane-wise [`f64::max`].
    #[inline(always)]
    pub fn max(self, o: Self) -> Self {
        self.zip(o, f64::max)
    }

    #[inline(always)]
    pub fn lt(self, o: Self) -> Mask {
        Mask(std::array::from_fn(|l| self.0[l] < o.0[l]))
    }

    #[inline(always)]
    pub fn gt(self, o: Self) -> Mask {
        o.lt(self)
    }

    /// Per lane, `if m { a } else { b }`.
    #[inline(always)]
    pub fn select(m: Mask, a: Self, b: Self) -> Self {
        Self(std::array::from_fn(|l| if m.0[l] { a.0[l] } else { b.0[l] }))
    }

    /// The lanes' sum in a fixed tree, ((l0 + l1) + (l2 + l3)).
    #[inline(always)]
    pub fn sum(self) -> f64 {
        let [a, b, c, d] = self.0;
        (a + b) + (c + d)
    }

    /// The largest lane ([`f64::max`] in the tree of [`F64s::sum`]).
    #[inline(always)]
    pub fn max_lane(self) -> f64 {
        let [a, b, c, d] = self.0;
        a.max(b).max(c.max(d))
    }
}

macro_rules! binary {
    ($tr:ident, $f:ident, $tra:ident, $fa:ident, $op:tt) => {
        impl $tr for F64s {
            type Output = F64s;
            #[inline(always)]
            fn $f(self, o: F64s) -> F64s {
                self.zip(o, |a, b| a $op b)
            }
        }
        impl $tr<f64> for F64s {
            type Output = F64s;
            #[inline(always)]
            fn $f(self, o: f64) -> F64s {
                self.map(|a| a $op o)
            }
        }
        impl $tr<F64s> for f64 {
            type Output = F64s;
            #[inline(always)]
            fn $f(self, o: F64s) -> F64s {
                o.map(|b| self $op b)
            }
        }
        impl $tra for F64s {
            #[inline(always)]
            fn $fa(&mut self, o: F64s) {
                *self = *self $op o;
            }
        }
    };
}

binary!(Add, add, AddAssign, add_assign, +);
binary!(Sub, sub, SubAssign, sub_assign, -);
binary!(Mul, mul, MulAssign, mul_assign, *);

impl Div for F64s {
    type Output = F64s;
    #[inline(always)]
    fn div(self, o: F64s) -> F64s {
        self.zip(o, |a, b| a / b)
    }
}

impl Div<F64s> for f64 {
    type Output = F64s;
    #[inline(always)]
    fn div(self, o: F64s) -> F64s {
        o.map(|b| self / b)
    }
}

impl Div<f64> for F64s {
    type Output = F64s;
    #[inline(always)]
    fn div(self, o: f64) -> F64s {
        self.map(|a| a / o)
    }
}

impl Neg for F64s {
    type Output = F64s;
    #[inline(always)]
    fn neg(self) -> F64s {
        self.map(|a| -a)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lanes_compute_what_each_scalar_expression_computes() {
        let a = F64s([1.5, -2.25, 1e-300, 7.0]);
        let b = F64s([0.1, 3.0, 1e300, -0.0]);
        let r = (a * b + a / b - 3.0 * a).sqrt().max(b);
        for l in 0..LANES {
            let (x, y) = (a.0[l], b.0[l]);
            let s = (x * y + x / y - 3.0 * x).sqrt().max(y);
            assert_eq!(r.0[l].to_bits(), s.to_bits(), "lane {l}");
        }
        assert_eq!(F64s::select(a.lt(b), a, b).0, [0.1, -2.25, 1e-300, -0.0]);
        assert_eq!(F64s([1.0, 2.0, 4.0, 8.0]).sum(), 15.0);
        assert_eq!(F64s([1.0, 9.0, 4.0, 8.0]).max_lane(), 9.0);
    }
}
