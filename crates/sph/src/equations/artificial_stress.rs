//! The artificial stress's pair term (Monaghan 2000; Gray, Monaghan & Swift 2001;
//! [`crate::artificial_stress`]): m_b (R_a + R_b) f_abⁿ ∇_a W_ab in the momentum equation,
//! f_ab = W(r_ab, h_ab)/W(Δx, h_ab).

use super::{Pair, PairTerm, Sums};
use crate::kernel::Kernel;
use nalgebra::{Matrix3, Vector3};

pub struct ArtificialStress<'a> {
    /// R of every particle.
    pub tensors: &'a [Matrix3<f64>],
    /// The exponent n.
    pub exponent: i32,
    pub kernel: Kernel,
    /// The kernel's shape at the particle spacing, W(Δx)h³.
    pub w_dx: f64,
}

impl PairTerm for ArtificialStress<'_> {
    #[inline(always)]
    fn pair(&self, pair: &Pair, force: &mut [f64; 3], _: &mut Sums) {
        let fw = self.kernel.shape(pair.r * pair.inv_h) / self.w_dx;
        let grad = Vector3::from(pair.grad);
        let extra = (self.tensors[pair.a] + self.tensors[pair.b]) * grad * fw.powi(self.exponent);
        force[0] += extra.x;
        force[1] += extra.y;
        force[2] += extra.z;
    }
}
