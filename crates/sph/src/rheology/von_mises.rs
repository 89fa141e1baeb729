//! The von Mises yield criterion as a return onto the yield surface.
//!
//! Radial return (docs/physics.md default; the standard plasticity return, Wilkins 1964):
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

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(k: u32) -> Matrix3<f64> {
        let f = |i: u32| ((i as f64 * 12.9898 + k as f64 * 78.233).sin() * 43758.5453).fract() - 0.5;
        let m = Matrix3::from_fn(|i, j| f((i * 3 + j) as u32) * 1e9);
        let m = (m + m.transpose()) * 0.5;
        m - Matrix3::identity() * (m.trace() / 3.0)
    }

    /// Beyond yield the radial return lands on the yield surface (to rounding, 1e-14) and
    /// the seed's squared factor lands inside it; below yield S is returned bit for bit.
    #[test]
    fn return_respects_the_yield_surface() {
        for k in 0..200 {
            let s = sample(k);
            let eq = equivalent_stress(&s);
            for y in [0.1 * eq, 0.5 * eq, 0.999 * eq] {
                let radial = equivalent_stress(&limit(&s, y, VonMisesReturn::Radial));
                assert!((radial - y).abs() <= 1e-14 * y, "radial: {radial} vs Y = {y}");
                let squared = equivalent_stress(&limit(&s, y, VonMisesReturn::SeedSquared));
                assert!(squared < y, "squared factor over-relaxes inside the surface");
            }
            for y in [eq * 1.000001, 2.0 * eq] {
                assert_eq!(limit(&s, y, VonMisesReturn::Radial), s);
                assert_eq!(limit(&s, y, VonMisesReturn::SeedSquared), s);
            }
        }
    }
}
