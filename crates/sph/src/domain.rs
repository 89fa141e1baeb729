//! The simulation domain: open, or periodic along chosen axes.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// A periodic interval [lo, hi) along one axis.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Periodic {
    pub lo: f64,
    pub hi: f64,
}

impl Periodic {
    #[inline]
    pub fn length(&self) -> f64 {
        self.hi - self.lo
    }
}

/// Open boundaries by default; each axis may be periodic (shock tubes, plane waves).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Domain {
    pub periodic: [Option<Periodic>; 3],
}

impl Domain {
    pub fn open() -> Self {
        Self::default()
    }

    /// x_a − x_b under the minimum-image convention on periodic axes. Positions are kept
    /// inside the box ([`Domain::wrap`]), so |d| < L and one shift by ±L suffices.
    #[inline]
    pub fn separation(&self, xa: &Vector3<f64>, xb: &Vector3<f64>) -> Vector3<f64> {
        let mut d = xa - xb;
        for k in 0..3 {
            if let Some(p) = self.periodic[k] {
                let l = p.length();
                if d[k] > 0.5 * l {
                    d[k] -= l;
                } else if d[k] < -0.5 * l {
                    d[k] += l;
                }
            }
        }
        d
    }

    /// Maps a position back into the periodic box.
    #[inline]
    pub fn wrap(&self, x: &mut Vector3<f64>) {
        for k in 0..3 {
            if let Some(p) = self.periodic[k] {
                let l = p.length();
                x[k] = p.lo + (x[k] - p.lo).rem_euclid(l);
                if x[k] >= p.hi {
                    x[k] = p.lo;
                }
            }
        }
    }
}
