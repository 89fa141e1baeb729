//! The largest eigenvalue of a symmetric 3×3 tensor in closed form (the trigonometric
//! solution of the characteristic cubic; Smith 1961, CACM 4, 168), with a fallback to the
//! iterative symmetric eigen-solver where the deviatoric part is too small for the closed
//! form to be accurate.

use nalgebra::{Matrix3, SymmetricEigen};

/// The largest principal value of a symmetric tensor (tension positive).
pub fn largest_principal_value(s: &Matrix3<f64>) -> f64 {
    let mean = s.trace() / 3.0;
    let off = s[(0, 1)].powi(2) + s[(0, 2)].powi(2) + s[(1, 2)].powi(2);
    let d = [s[(0, 0)] - mean, s[(1, 1)] - mean, s[(2, 2)] - mean];
    // p² = (1/6) ‖s − mean I‖²_F.
    let p2 = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2] + 2.0 * off) / 6.0;
    let scale = s.abs().max();
    if p2 <= (1e-7 * scale).powi(2) {
        return SymmetricEigen::new(*s).eigenvalues.max();
    }
    let p = p2.sqrt();
    let b = (s - Matrix3::identity() * mean) / p;
    let r = (0.5 * b.determinant()).clamp(-1.0, 1.0);
    mean + 2.0 * p * (r.acos() / 3.0).cos()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The closed form agrees with the iterative solver to 1e-10 of the tensor's scale
    /// (the trigonometric form loses at most a few digits near repeated roots).
    #[test]
    fn closed_form_matches_the_eigen_solver() {
        let mut state = 12345u64;
        let mut next = || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for k in 0..2000 {
            let mut m = Matrix3::from_fn(|_, _| next() * 1e9);
            m = (m + m.transpose()) * 0.5;
            if k % 7 == 0 {
                m = Matrix3::from_diagonal_element(next() * 1e9) + m * 1e-9;
            }
            let expected = SymmetricEigen::new(m).eigenvalues.max();
            let got = largest_principal_value(&m);
            assert!((got - expected).abs() <= 1e-10 * m.abs().max().max(1.0), "{m}: {got} vs {expected}");
        }
        let hydro = Matrix3::from_diagonal_element(-3e8);
        assert_eq!(largest_principal_value(&hydro), -3e8);
    }
}
