//! The von Mises yield criterion as a return onto the yield surface.
//!
//! Radial return (PHYSICS.md default; the standard plasticity return, Wilkins 1964):
//! S ← f S with f = min[1, sqrt(2Y²/(3 S:S))], which puts sqrt(3/2 S:S) exactly on Y.
//! The seed and Benz & Asphaug (1994) print f = min[1, 2Y²/(3 S:S)], the square of that,
//! which over-relaxes past the surface and depends on the step; it is kept as an option.

use nalgebra::Matrix3;
use serde::{Deserialize, Serialize};

/// Which von Mises scaling factor to apply.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum VonMisesReturn {
    /// f = min[1, sqrt(2Y²/(3 S:S))].
    #[default]
    Radial,
    /// f = min[1, 2Y²/(3 S:S)], as printed in the seed (eq. for S_vM) and BA94.
    SeedSquared,
}

/// The von Mises equivalent stress sqrt(3/2 S:S).
#[inline]
pub fn equivalent_stress(s: &Matrix3<f64>) -> f64 {
    (1.5 * s.component_mul(s).sum()).sqrt()
}

/// Limits S to the yield stress `y`; S is returned untouched below yield.
#[inline]
pub fn limit(s: &Matrix3<f64>, y: f64, mode: VonMisesReturn) -> Matrix3<f64> {
    let j2x3 = 3.0 * s.component_mul(s).sum();
    let y2x2 = 2.0 * y * y;
    if j2x3 <= y2x2 {
        return *s;
    }
    let ratio = y2x2 / j2x3;
    let f = match mode {
        VonMisesReturn::Radial => ratio.sqrt(),
        VonMisesReturn::SeedSquared => ratio,
    };
    s * f
}
