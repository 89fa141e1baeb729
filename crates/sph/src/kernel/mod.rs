//! Smoothing kernels.
//!
//! Convention (docs/physics.md, "Conventions"): `h` is half the kernel support, W(r, h) = 0 for
//! r ≥ 2h. Pairs use h_ab = (h_a + h_b)/2 and W_ab = W(r_ab, h_ab), so every pair term is
//! exactly antisymmetric.

mod monaghan_lattanzio1985;
mod wendland1995;

use crate::lanes::F64s;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// The kernel shapes collide supports. Both have compact support 2h.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Kernel {
    /// The M4 cubic B-spline (Monaghan & Lattanzio 1985): the field's default.
    #[default]
    CubicSpline,
    /// Wendland (1995) C2: no pairing instability, needs more neighbours.
    WendlandC2,
}

impl Kernel {
    /// W(r, h) in 3D, in 1/m³.
    #[inline]
    pub fn w(self, r: f64, h: f64) -> f64 {
        let q = r / h;
        let norm = 1.0 / (h * h * h);
        match self {
            Kernel::CubicSpline => norm * monaghan_lattanzio1985::w(q),
            Kernel::WendlandC2 => norm * wendland1995::w(q),
        }
    }

    /// dW/dr (r, h) in 1/m⁴.
    #[inline]
    pub fn dw_dr(self, r: f64, h: f64) -> f64 {
        let q = r / h;
        let norm = 1.0 / (h * h * h * h);
        match self {
            Kernel::CubicSpline => norm * monaghan_lattanzio1985::dw_dq(q),
            Kernel::WendlandC2 => norm * wendland1995::dw_dq(q),
        }
    }

    /// ∇_a W(|x_ab|, h) = x_ab/r dW/dr, with x_ab = x_a − x_b. Zero at r = 0.
    #[inline]
    pub fn gradient(self, x_ab: &Vector3<f64>, r: f64, h: f64) -> Vector3<f64> {
        if r > 0.0 {
            x_ab * (self.dw_dr(r, h) / r)
        } else {
            Vector3::zeros()
        }
    }

    /// The dimensionless shape w(q) = h³ W(q h, h), used where only ratios of W matter
    /// (the artificial-stress factor f_ab of Monaghan 2000).
    #[inline]
    pub fn shape(self, q: f64) -> f64 {
        match self {
            Kernel::CubicSpline => monaghan_lattanzio1985::w(q),
            Kernel::WendlandC2 => wendland1995::w(q),
        }
    }

    /// dw/dq of the dimensionless shape; dW/dr = h⁻⁴ dw/dq.
    #[inline]
    pub fn shape_derivative(self, q: f64) -> f64 {
        match self {
            Kernel::CubicSpline => monaghan_lattanzio1985::dw_dq(q),
            Kernel::WendlandC2 => wendland1995::dw_dq(q),
        }
    }

    /// The smoothing length in units of the lattice spacing that gives about 58 neighbours
    /// on a simple cubic lattice (docs/physics.md: 1.2 Δx for the cubic spline, 1.55 Δx for
    /// Wendland C2).
    /// [`Kernel::w`] of each lane, to the bit.
    #[inline(always)]
    pub fn w_lanes(self, r: F64s, h: F64s) -> F64s {
        let q = r / h;
        let norm = 1.0 / (h * h * h);
        norm * self.shape_lanes(q)
    }

    /// [`Kernel::shape`] of each lane, to the bit.
    #[inline(always)]
    pub fn shape_lanes(self, q: F64s) -> F64s {
        match self {
            Kernel::CubicSpline => monaghan_lattanzio1985::w_lanes(q),
            Kernel::WendlandC2 => wendland1995::w_lanes(q),
        }
    }

    /// [`Kernel::shape_derivative`] of each lane, to the bit.
    #[inline(always)]
    pub fn shape_derivative_lanes(self, q: F64s) -> F64s {
        match self {
            Kernel::CubicSpline => monaghan_lattanzio1985::dw_dq_lanes(q),
            Kernel::WendlandC2 => wendland1995::dw_dq_lanes(q),
        }
    }

    pub fn h_over_dx(self) -> f64 {
        match self {
            Kernel::CubicSpline => 1.2,
            Kernel::WendlandC2 => 1.55,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    const KERNELS: [Kernel; 2] = [Kernel::CubicSpline, Kernel::WendlandC2];

    /// ∫ W dV = ∫₀^{2h} 4π r² W dr = 1. Composite Simpson with 20 000 intervals on a
    /// piecewise polynomial integrates to ~1e-15; 1e-12 leaves room for summation.
    #[test]
    fn kernels_are_normalised() {
        for k in KERNELS {
            for h in [0.3, 1.0, 7.5] {
                let n = 20_000;
                let dr = 2.0 * h / n as f64;
                let f = |r: f64| 4.0 * PI * r * r * k.w(r, h);
                let mut s = f(0.0) + f(2.0 * h);
                for i in 1..n {
                    s += if i % 2 == 1 { 4.0 } else { 2.0 } * f(i as f64 * dr);
                }
                let integral = s * dr / 3.0;
                assert!((integral - 1.0).abs() < 1e-12, "{k:?} h={h}: ∫W dV = {integral}");
            }
        }
    }

    /// dW/dr matches a central difference of W; the error of a central difference with step
    /// δ is O(δ² W'''), below 1e-7 relative to max|W'| for δ = 1e-5 h.
    #[test]
    fn gradient_is_the_derivative_of_the_kernel() {
        for k in KERNELS {
            let h = 0.7;
            let scale = (0..400).map(|i| k.dw_dr(i as f64 * 0.005 * h, h).abs()).fold(0.0, f64::max);
            for i in 1..400 {
                let r = i as f64 * 0.005 * h;
                let d = 1e-5 * h;
                let numeric = (k.w(r + d, h) - k.w(r - d, h)) / (2.0 * d);
                assert!((numeric - k.dw_dr(r, h)).abs() < 1e-7 * scale, "{k:?} r/h={}", r / h);
            }
            assert_eq!(k.w(2.0 * h, h), 0.0);
            assert_eq!(k.dw_dr(2.0 * h, h), 0.0);
        }
    }

    /// ∇_a W(x_ab) = −∇_b W(x_ba), bit for bit: the basis of exact momentum conservation.
    #[test]
    fn lane_shapes_are_the_scalar_shapes_to_the_bit() {
        for k in KERNELS {
            for i in 0..=700 {
                let q = F64s::from_fn(|l| (4 * i + l) as f64 * 7.5e-4);
                let (w, dw) = (k.shape_lanes(q), k.shape_derivative_lanes(q));
                for l in 0..crate::lanes::LANES {
                    assert_eq!(w.0[l].to_bits(), k.shape(q.0[l]).to_bits(), "{k:?} q={}", q.0[l]);
                    assert_eq!(dw.0[l].to_bits(), k.shape_derivative(q.0[l]).to_bits(), "{k:?} q={}", q.0[l]);
                }
            }
        }
    }

    #[test]
    fn gradient_is_antisymmetric() {
        let x = Vector3::new(0.3, -0.41, 0.77);
        for k in KERNELS {
            let r = x.norm();
            assert_eq!(k.gradient(&x, r, 0.9), -k.gradient(&(-x), r, 0.9));
        }
    }
}
