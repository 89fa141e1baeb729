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
    deviatoric * (2.0 * shear_modulus) + rotation * s - s * rotation
}
