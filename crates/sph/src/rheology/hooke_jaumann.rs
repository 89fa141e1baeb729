//! Hooke's law with the Jaumann (co-rotational) stress rate.
//!
//! dS/dt = 2μ (ε̇ − ⅓ tr(ε̇) I) + R S − S R, with ε̇ = ½(∇v + ∇vᵀ) and
//! R = ½(∇v − ∇vᵀ), (∇v)^{αβ} = ∂v^α/∂x^β (the seed's eq. repsdot).
//!
//! Sign: the seed prints the rotation terms as S R − R S, which turns the stress against the
//! material. Benz & Asphaug (1994) write S^{αγ}R^{βγ} + S^{βγ}R^{αγ}, which is R S − S R
//! with R antisymmetric. Check: rigid rotation v = ω ẑ × x gives R = ω[[0,−1],[1,0]] in the
//! x–y block, and S₀ = diag(s, −s, 0) must reach S_xy = +s after a 45° turn (docs/physics.md).

use nalgebra::Matrix3;

/// dS/dt from the velocity gradient (∇v)^{αβ} = ∂v^α/∂x^β and the current S.
#[inline]
pub fn stress_rate(grad_v: &Matrix3<f64>, s: &Matrix3<f64>, shear_modulus: f64) -> Matrix3<f64> {
    let strain_rate = (grad_v + grad_v.transpose()) * 0.5;
    let rotation = (grad_v - grad_v.transpose()) * 0.5;
    let trace = strain_rate.trace();
    let mut deviatoric = strain_rate;
    for i in 0..3 {
        deviatoric[(i, i)] -= trace / 3.0;
    }
    // R S − S R is summed first: for a symmetric S, (R S)ᵀ = −S R to the bit, so the
    // difference is symmetric to the bit and so is the sum (added left to right, the lower
    // triangle would round differently from the upper one).
    deviatoric * (2.0 * shear_modulus) + (rotation * s - s * rotation)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// For any velocity gradient and any symmetric S the rate's lower triangle is its upper
    /// one to the bit, which is what lets the stress rate be kept as six components
    /// (`crate::symmetric`). (Summed left to right, 3 % of such cases differed in the last
    /// bit.)
    #[test]
    fn the_rate_of_a_symmetric_stress_is_symmetric_to_the_bit() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(17);
        for _ in 0..20_000 {
            let grad_v = Matrix3::from_fn(|_, _| rng.gen_range(-1e3..1e3));
            let a = Matrix3::from_fn(|_, _| rng.gen_range(-1e8..1e8));
            let s = a + a.transpose();
            let rate = stress_rate(&grad_v, &s, 2.27e10);
            assert_eq!(rate, rate.transpose(), "∇v = {grad_v}, S = {s}");
        }
    }
}
