//! The continuity equation dρ_a/dt = Σ_b m_b v_ab · ∇_a W_ab (Monaghan 1992, eq. 2.17).

use super::{LaneSums, Pair, PairTerm};
use crate::lanes::F64s;

pub struct Continuity;

impl PairTerm for Continuity {
    #[inline(always)]
    fn pair(&self, pair: &Pair, _: &mut [F64s; 3], sums: &mut LaneSums) {
        sums.ddensity += pair.nb.mass * pair.v_dot_grad;
    }
}
