//! Artificial stress against the tensile instability: Monaghan (2000), J. Comput. Phys.
//! 159, 290; Gray, Monaghan & Swift (2001), CMAME 190, 6641.
//!
//! R_a = Q diag(r_i) Qᵀ in the principal frame of σ_a, r_i = −ε σ_i/ρ_a² for σ_i > 0
//! (tension), 0 otherwise. The pair term (R_a + R_b) f_abⁿ with f_ab = W(r_ab)/W(Δx) joins
//! the momentum equation.

use nalgebra::{Matrix3, SymmetricEigen};

/// R_a for one particle from its full stress σ_a and density ρ_a.
pub fn tensor(sigma: &Matrix3<f64>, rho: f64, epsilon: f64) -> Matrix3<f64> {
    let eig = SymmetricEigen::new(*sigma);
    let mut r = Matrix3::zeros();
    for i in 0..3 {
        let s = eig.eigenvalues[i];
        if s > 0.0 {
            let q = eig.eigenvectors.column(i);
            r += q * q.transpose() * (-epsilon * s / (rho * rho));
        }
    }
    r
}
