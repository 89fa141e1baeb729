//! XSPH (Monaghan 1989): the particles move with their velocity smoothed over the
//! neighbourhood, dx_a/dt = v_a + ε Σ_b m_b/ρ̄_ab v_ba W_ab.

use super::{LaneSums, Pair, PairTerm};
use crate::kernel::Kernel;
use crate::lanes::F64s;

pub struct Xsph {
    pub kernel: Kernel,
}

impl PairTerm for Xsph {
    #[inline(always)]
    fn pair(&self, pair: &Pair, _: &mut [F64s; 3], sums: &mut LaneSums) {
        let rho_mean = 0.5 * (pair.me.density + pair.nb.density);
        let w = pair.nb.mass / rho_mean * self.kernel.w_lanes(pair.r, pair.h_ab);
        for (s, v) in sums.xsph.iter_mut().zip(pair.v) {
            *s -= v * w;
        }
    }
}
