//! The continuity equation dρ_a/dt = Σ_b m_b v_ab · ∇_a W_ab (Monaghan 1992, eq. 2.17).

use super::{Pair, PairTerm, Sums};

pub struct Continuity;

impl PairTerm for Continuity {
    #[inline(always)]
    fn pair(&self, pair: &Pair, _: &mut [f64; 3], sums: &mut Sums) {
        sums.ddensity += pair.nb.mass * pair.v_dot_grad;
    }
}
