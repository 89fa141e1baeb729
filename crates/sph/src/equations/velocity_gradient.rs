//! The velocity gradient (∇v_a)^{αβ} = −Σ_b V_b v_ab^α ∂_β W_ab and the correction matrix
//! M_a = −Σ_b V_b x_ab ⊗ ∇_a W_ab, whose inverse makes the gradient exact for linear fields
//! (Bonet & Lok 1999; Schäfer et al. 2016; Maindl et al. 2013).

use super::{LaneSums, Pair, PairTerm, Sums};
use crate::config::RunConfig;
use crate::lanes::F64s;
use nalgebra::Matrix3;

pub struct VelocityGradient;

impl PairTerm for VelocityGradient {
    #[inline(always)]
    fn pair(&self, pair: &Pair, _: &mut [F64s; 3], sums: &mut LaneSums) {
        let [dx, dy, dz] = pair.x;
        let v = pair.nb.volume;
        let (wx, wy, wz) = (pair.grad[0] * v, pair.grad[1] * v, pair.grad[2] * v);
        let m = &mut sums.m_corr;
        m[0] -= dx * wx;
        m[1] -= dy * wy;
        m[2] -= dz * wz;
        m[3] -= dx * wy;
        m[4] -= dx * wz;
        m[5] -= dy * wz;
        for (row, v) in sums.grad_v.iter_mut().zip(pair.v) {
            row[0] -= v * wx;
            row[1] -= v * wy;
            row[2] -= v * wz;
        }
    }
}

/// The particle's velocity gradient from its sums: corrected, G M⁻¹, when the correction is
/// on, the particle has at least `min_neighbours` partners and M is invertible with a
/// condition number ‖M‖ ‖M⁻¹‖ (Frobenius) within `correction_max_condition`; uncorrected
/// otherwise. Returns the gradient and whether it was corrected.
pub fn finish(sums: &Sums, cfg: &RunConfig) -> (Matrix3<f64>, bool) {
    let m = &sums.m_corr;
    let m_corr = Matrix3::new(m[0], m[3], m[4], m[3], m[1], m[5], m[4], m[5], m[2]);
    let g = Matrix3::from_fn(|i, j| sums.grad_v[i][j]);
    if cfg.velocity_gradient_correction && sums.count as usize >= cfg.min_neighbours {
        if let Some(c) = m_corr.try_inverse() {
            if m_corr.norm() * c.norm() <= cfg.correction_max_condition {
                return (g * c, true);
            }
        }
    }
    (g, false)
}
