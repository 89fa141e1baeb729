//! Smoothing kernels.
//!
//! Convention (PHYSICS.md, "Conventions"): `h` is half the kernel support, W(r, h) = 0 for
//! r ≥ 2h. Pairs use h_ab = (h_a + h_b)/2 and W_ab = W(r_ab, h_ab), so every pair term is
//! exactly antisymmetric.

mod monaghan_lattanzio1985;
mod wendland1995;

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

    /// The smoothing length in units of the lattice spacing that gives about 58 neighbours
    /// on a simple cubic lattice (PHYSICS.md: 1.2 Δx for the cubic spline, 1.55 Δx for
    /// Wendland C2).
    pub fn h_over_dx(self) -> f64 {
        match self {
            Kernel::CubicSpline => 1.2,
            Kernel::WendlandC2 => 1.55,
        }
    }
}
