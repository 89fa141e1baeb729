//! Symmetric 3×3 tensors kept as their six independent components, for the per-particle
//! arrays that hold one (the deviatoric stress, its rate, the half-step stress): 48 bytes
//! instead of 72.
//!
//! The deviatoric stress and its Hooke–Jaumann rate are symmetric (docs/physics.md,
//! "Equations"); the rate is computed so that its lower triangle is its upper one to the bit
//! (`rheology::hooke_jaumann`), and the yield return scales the whole tensor, so keeping six
//! components loses nothing, and a stress that is not symmetric cannot be given.

use nalgebra::Matrix3;
use serde::{Deserialize, Serialize};
use std::ops::{Add, Mul};

/// The components xx, yy, zz, xy, xz, yz (the order of [`crate::equations::sym6`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Symmetric(pub [f64; 6]);

impl Symmetric {
    /// The tensor whose components are `m`'s upper triangle.
    #[inline]
    pub fn from_upper(m: &Matrix3<f64>) -> Self {
        Self([m[(0, 0)], m[(1, 1)], m[(2, 2)], m[(0, 1)], m[(0, 2)], m[(1, 2)]])
    }

    #[inline]
    pub fn to_matrix(&self) -> Matrix3<f64> {
        let [xx, yy, zz, xy, xz, yz] = self.0;
        Matrix3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz)
    }
}

impl Add for Symmetric {
    type Output = Self;
    #[inline]
    fn add(self, o: Self) -> Self {
        Self(std::array::from_fn(|k| self.0[k] + o.0[k]))
    }
}

impl Mul<f64> for Symmetric {
    type Output = Self;
    #[inline]
    fn mul(self, f: f64) -> Self {
        Self(self.0.map(|v| v * f))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_symmetric_matrix_goes_there_and_back_to_the_bit() {
        let m = Matrix3::new(1.5, -2.0, 0.25, -2.0, 3.0, 1e-300, 0.25, 1e-300, -7.0);
        assert_eq!(Symmetric::from_upper(&m).to_matrix(), m);
        let s = Symmetric::from_upper(&m);
        assert_eq!((s + s * 2.0).to_matrix(), m + m * 2.0);
    }
}
