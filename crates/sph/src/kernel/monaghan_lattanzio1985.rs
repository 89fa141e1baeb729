//! The M4 cubic B-spline in 3D, Monaghan & Lattanzio (1985), A&A 149, 135, eq. (21), with
//! support 2h: W = (1/(π h³)) w(q), q = r/h.

use crate::lanes::F64s;
use std::f64::consts::PI;

const SIGMA: f64 = 1.0 / PI;

#[inline]
pub(super) fn w(q: f64) -> f64 {
    if q < 1.0 {
        SIGMA * (1.0 - 1.5 * q * q + 0.75 * q * q * q)
    } else if q < 2.0 {
        let t = 2.0 - q;
        SIGMA * 0.25 * t * t * t
    } else {
        0.0
    }
}

#[inline]
pub(super) fn dw_dq(q: f64) -> f64 {
    if q < 1.0 {
        SIGMA * (-3.0 * q + 2.25 * q * q)
    } else if q < 2.0 {
        let t = 2.0 - q;
        -SIGMA * 0.75 * t * t
    } else {
        0.0
    }
}

/// [`w`] for each lane.
#[inline(always)]
pub(super) fn w_lanes(q: F64s) -> F64s {
    let inner = SIGMA * (1.0 - 1.5 * q * q + 0.75 * q * q * q);
    let t = 2.0 - q;
    let outer = SIGMA * 0.25 * t * t * t;
    F64s::select(q.lt(F64s::splat(1.0)), inner, F64s::select(q.lt(F64s::splat(2.0)), outer, F64s::ZERO))
}

/// [`dw_dq`] for each lane.
#[inline(always)]
pub(super) fn dw_dq_lanes(q: F64s) -> F64s {
    let inner = SIGMA * (-3.0 * q + 2.25 * q * q);
    let t = 2.0 - q;
    let outer = -SIGMA * 0.75 * t * t;
    F64s::select(q.lt(F64s::splat(1.0)), inner, F64s::select(q.lt(F64s::splat(2.0)), outer, F64s::ZERO))
}
