//! The pair terms of the right-hand side, one type per equation,
//! composed into the one fused pair loop of [`crate::rates`] at compile time.
//!
//! The loop takes a particle's interacting partners [`LANES`] at a time
//! ([`crate::lanes`]): every term reads the same [`Pair`] of lanes (the separations, the
//! kernel gradients computed once, the relative velocities) and adds to the particle's
//! [`LaneSums`]; where a scalar term would branch, a lane term computes both sides and
//! selects. The momentum terms add to the pair's specific force, which enters Σ m_b (…) once
//! all of them have added to it.
//! The loop is generic over the optional terms: a term that is off is the [`Off`] type, whose
//! `pair` is empty, so each combination is its own monomorphised loop without a branch per
//! pair, and no trait object is ever called in it. A new pair term is one file here with a
//! [`PairTerm`] implementation, a field of [`LaneSums`] and [`Sums`] if it sums something new,
//! and one call in the loop.
//!
//! Within one accumulator the terms add in a fixed order (momentum, then artificial
//! viscosity, then artificial stress), and each lane sums the pairs l, l + LANES, … of the
//! partners that interact, in index order, so that the sums do not depend on the Verlet
//! list's skin, the thread count or the instruction set.

pub mod artificial_stress;
pub mod artificial_viscosity;
pub mod continuity;
pub mod corrected_momentum;
pub mod momentum_energy;
pub mod velocity_gradient;
pub mod xsph;

use crate::lanes::{F64s, LANES};
use std::ops::Mul;

/// What a particle's partners read of it in the pair pass, packed in one record (128 bytes)
/// so that an interacting neighbour costs two or three cache lines rather than one per field
/// (aligning the records to lines measured no faster, and the aligned allocation raised the
/// matched benchmark's peak memory by a quarter). The pair rule reads the positions and h from the particles' own
/// arrays: a candidate the rule rejects touches 32 bytes of them, not its record.
#[derive(Clone, Copy)]
pub struct Partner {
    pub h: f64,
    pub vel: [f64; 3],
    pub mass: f64,
    /// V = m/ρ.
    pub volume: f64,
    pub density: f64,
    /// The sound speed of the artificial viscosity's c̄ (`RunConfig::av_sound_speed`).
    pub av_sound_speed: f64,
    /// Artificial-viscosity α and β (fixed, or the particle's own under the switch).
    pub av_alpha: f64,
    pub av_beta: f64,
    /// σ/ρ², symmetric: xx, yy, zz, xy, xz, yz.
    pub sigma_over_rho2: [f64; 6],
}

/// The partner records of the [`LANES`] partners one pass of the pair loop takes, field by
/// field in lanes.
pub struct Partners {
    pub h: F64s,
    pub vel: [F64s; 3],
    pub mass: F64s,
    pub volume: F64s,
    pub density: F64s,
    pub av_sound_speed: F64s,
    pub av_alpha: F64s,
    pub av_beta: F64s,
    pub sigma_over_rho2: [F64s; 6],
}

impl Partners {
    /// The records `records[b[l]]`, lane by lane.
    #[inline(always)]
    pub fn gather(records: &[Partner], b: &[usize; LANES]) -> Self {
        let p: [&Partner; LANES] = std::array::from_fn(|l| &records[b[l]]);
        let lanes = |f: fn(&Partner) -> f64| F64s::from_fn(|l| f(p[l]));
        Self {
            h: lanes(|p| p.h),
            vel: [lanes(|p| p.vel[0]), lanes(|p| p.vel[1]), lanes(|p| p.vel[2])],
            mass: lanes(|p| p.mass),
            volume: lanes(|p| p.volume),
            density: lanes(|p| p.density),
            av_sound_speed: lanes(|p| p.av_sound_speed),
            av_alpha: lanes(|p| p.av_alpha),
            av_beta: lanes(|p| p.av_beta),
            sigma_over_rho2: std::array::from_fn(|k| F64s::from_fn(|l| p[l].sigma_over_rho2[k])),
        }
    }
}

/// [`LANES`] interacting pairs (a, b_l), r_ab < 2 h_ab, as every term sees them: particle a
/// and its partners b_0 … b_3. Where a has fewer partners left than lanes, the spare lanes
/// hold a itself at zero separation, which adds exactly nothing to any sum (∇W = 0 at
/// r = 0, v_aa = 0).
pub struct Pair<'a> {
    /// The particles' indices.
    pub a: usize,
    pub b: [usize; LANES],
    pub me: &'a Partner,
    pub nb: &'a Partners,
    /// x_ab = x_a − x_b (the minimum image in a periodic box), r_ab = |x_ab|.
    pub x: [F64s; 3],
    pub r: F64s,
    /// h_ab = (h_a + h_b)/2 and its inverse.
    pub h_ab: F64s,
    pub inv_h: F64s,
    /// ∇_a W_ab.
    pub grad: [F64s; 3],
    /// v_ab = v_a − v_b, and v_ab · ∇_a W_ab.
    pub v: [F64s; 3],
    pub v_dot_grad: F64s,
}

/// A particle's sums over its pairs, one partial sum per lane; [`LaneSums::total`] adds the
/// lanes in a fixed order.
#[derive(Default)]
pub struct LaneSums {
    /// dρ/dt.
    pub ddensity: F64s,
    /// The correction matrix M = −Σ V_b x_ab ⊗ ∇W, symmetric (∇W ∥ x_ab): xx, yy, zz, xy,
    /// xz, yz.
    pub m_corr: [F64s; 6],
    /// The uncorrected velocity gradient −Σ V_b v_ab ⊗ ∇W, by rows.
    pub grad_v: [[F64s; 3]; 3],
    /// du/dt from the stress (the conjugate of the momentum equation's σ_a term) and the
    /// artificial stress's work.
    pub du_stress: F64s,
    /// dv/dt: Σ m_b times each pair's specific force.
    pub acc: [F64s; 3],
    /// du/dt from the artificial viscosity.
    pub du_av: F64s,
    /// max_b |μ_ab| over approaching pairs, for the Courant limit.
    pub max_av_mu: F64s,
    /// The XSPH velocity correction Σ m_b/ρ̄_ab v_ba W_ab.
    pub xsph: [F64s; 3],
}

impl LaneSums {
    /// The sums over all lanes, for a particle with `count` interacting pairs.
    pub fn total(&self, count: u32) -> Sums {
        let sum3 = |v: &[F64s; 3]| v.map(F64s::sum);
        Sums {
            ddensity: self.ddensity.sum(),
            m_corr: self.m_corr.map(F64s::sum),
            grad_v: self.grad_v.each_ref().map(sum3),
            du_stress: self.du_stress.sum(),
            acc: sum3(&self.acc),
            du_av: self.du_av.sum(),
            max_av_mu: self.max_av_mu.max_lane(),
            xsph: sum3(&self.xsph),
            count,
        }
    }
}

/// A particle's sums over its pairs (the fields of [`LaneSums`], added over the lanes).
#[derive(Default)]
pub struct Sums {
    pub ddensity: f64,
    pub m_corr: [f64; 6],
    pub grad_v: [[f64; 3]; 3],
    pub du_stress: f64,
    pub acc: [f64; 3],
    pub du_av: f64,
    pub max_av_mu: f64,
    pub xsph: [f64; 3],
    /// Interacting pairs.
    pub count: u32,
}

/// One equation's contribution of [`LANES`] pairs.
pub trait PairTerm {
    /// Adds the pairs' contributions: to `force`, each pair's specific force (per m_b), for
    /// momentum terms; to `sums` otherwise.
    fn pair(&self, pair: &Pair, force: &mut [F64s; 3], sums: &mut LaneSums);
}

/// A term that is off.
pub struct Off;

impl PairTerm for Off {
    #[inline(always)]
    fn pair(&self, _: &Pair, _: &mut [F64s; 3], _: &mut LaneSums) {}
}

/// The six components of a symmetric matrix (xx, yy, zz, xy, xz, yz).
#[inline]
pub fn sym6(m: &nalgebra::Matrix3<f64>) -> [f64; 6] {
    [m[(0, 0)], m[(1, 1)], m[(2, 2)], m[(0, 1)], m[(0, 2)], m[(1, 2)]]
}

/// S x for a symmetric S in [`sym6`] form, S either the same for every lane (f64) or one per
/// lane ([`F64s`]).
#[inline(always)]
pub fn sym_mul<S: Copy + Mul<F64s, Output = F64s>>(s: &[S; 6], x: &[F64s; 3]) -> [F64s; 3] {
    [
        s[0] * x[0] + s[3] * x[1] + s[4] * x[2],
        s[3] * x[0] + s[1] * x[1] + s[5] * x[2],
        s[4] * x[0] + s[5] * x[1] + s[2] * x[2],
    ]
}
