//! The momentum equation of a solid, dv_a/dt = Σ_b m_b (σ_a/ρ_a² + σ_b/ρ_b²) ∇_a W_ab, and
//! its conjugate in the energy equation, du_a/dt = −Σ_b m_b v_ab · (σ_a/ρ_a²) ∇_a W_ab
//! (Libersky & Petschek 1991; Maindl et al. 2013, the equations for v and u): the energy the
//! stress does work with is exactly what the momentum equation exchanges, so the pair sums
//! conserve energy to rounding.

use super::{sym_mul, LaneSums, Pair, PairTerm};
use crate::lanes::F64s;

pub struct MomentumEnergy;

impl PairTerm for MomentumEnergy {
    #[inline(always)]
    fn pair(&self, pair: &Pair, force: &mut [F64s; 3], sums: &mut LaneSums) {
        // (σ_a/ρ_a²)·∇W serves both momentum and, conjugately, energy:
        // (1/ρ_a²) σ_a : Σ m_b (v_b − v_a) ⊗ ∇W = −Σ m_b v_ab · (σ_a/ρ_a²)∇W.
        let sa_grad = sym_mul(&pair.me.sigma_over_rho2, &pair.grad);
        let v = &pair.v;
        sums.du_stress -= pair.nb.mass * (v[0] * sa_grad[0] + v[1] * sa_grad[1] + v[2] * sa_grad[2]);
        let sb_grad = sym_mul(&pair.nb.sigma_over_rho2, &pair.grad);
        *force = [sa_grad[0] + sb_grad[0], sa_grad[1] + sb_grad[1], sa_grad[2] + sb_grad[2]];
    }
}
