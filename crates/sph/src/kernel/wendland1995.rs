//! The Wendland (1995) C2 kernel in 3D (Dehnen & Aly 2012, table 1), written with support
//! 2h: W = (21/(16π h³)) (1 − q/2)⁴ (1 + 2q), q = r/h.

use crate::lanes::F64s;
use std::f64::consts::PI;

const SIGMA: f64 = 21.0 / (16.0 * PI);

#[inline]
pub(super) fn w(q: f64) -> f64 {
    if q < 2.0 {
        let t = 1.0 - 0.5 * q;
        let t2 = t * t;
        SIGMA * t2 * t2 * (1.0 + 2.0 * q)
    } else {
        0.0
    }
}

#[inline]
pub(super) fn dw_dq(q: f64) -> f64 {
    if q < 2.0 {
        let t = 1.0 - 0.5 * q;
        -SIGMA * 5.0 * q * t * t * t
    } else {
        0.0
    }
}

/// [`w`] for each lane.
#[inline(always)]
pub(super) fn w_lanes(q: F64s) -> F64s {
    let t = 1.0 - 0.5 * q;
    let t2 = t * t;
    F64s::select(q.lt(F64s::splat(2.0)), SIGMA * t2 * t2 * (1.0 + 2.0 * q), F64s::ZERO)
}

/// [`dw_dq`] for each lane.
#[inline(always)]
pub(super) fn dw_dq_lanes(q: F64s) -> F64s {
    let t = 1.0 - 0.5 * q;
    F64s::select(q.lt(F64s::splat(2.0)), -SIGMA * 5.0 * q * t * t * t, F64s::ZERO)
}
