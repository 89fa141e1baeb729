//! The largest eigenvalue of a symmetric 3×3 tensor in closed form (the trigonometric
//! solution of the characteristic cubic; Smith 1961, CACM 4, 168), with a fallback to the
//! iterative symmetric eigen-solver where the deviatoric part is too small for the closed
//! form to be accurate.

use nalgebra::{Matrix3, SymmetricEigen};

/// The eigenvalues' mean tr(s)/3 and p² = (1/6) ‖s − mean I‖²_F, the amplitude of the
/// closed form: λ = mean + 2p cos(φ/3 + 2πk/3).
#[inline]
fn mean_and_p2(s: &Matrix3<f64>) -> (f64, f64) {
    let mean = s.trace() / 3.0;
    let off = s[(0, 1)].powi(2) + s[(0, 2)].powi(2) + s[(1, 2)].powi(2);
    let d = [s[(0, 0)] - mean, s[(1, 1)] - mean, s[(2, 2)] - mean];
    (mean, (d[0] * d[0] + d[1] * d[1] + d[2] * d[2] + 2.0 * off) / 6.0)
}

/// The largest principal value of a symmetric tensor (tension positive).
pub fn largest_principal_value(s: &Matrix3<f64>) -> f64 {
    let (mean, p2) = mean_and_p2(s);
    let scale = s.abs().max();
    if p2 <= (1e-7 * scale).powi(2) {
        return SymmetricEigen::new(*s).eigenvalues.max();
    }
    let p = p2.sqrt();
    let b = (s - Matrix3::identity() * mean) / p;
    let r = (0.5 * b.determinant()).clamp(-1.0, 1.0);
    mean + 2.0 * p * (r.acos() / 3.0).cos()
}

/// An upper bound on [`largest_principal_value`] that costs no root of the cubic: the
/// eigenvalues' mean plus 2p, p² = ‖s − mean I‖²_F / 6 (the closed form's own
/// λ_max = mean + 2p cos(φ/3) ≤ mean + 2p; Samuelson's inequality), raised by 1e-9 of the
/// tensor's scale to cover the closed form's rounding. Where it is below what the next flaw
/// needs, no eigenvalue has to be found.
#[inline]
pub fn principal_value_bound(s: &Matrix3<f64>) -> f64 {
    let (mean, p2) = mean_and_p2(s);
    mean + 2.0 * p2.sqrt() + 1e-9 * s.abs().max()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Uniform numbers in [−0.5, 0.5), reproducible from `seed` (the generator the other tests
    /// use).
    fn uniform(seed: u64) -> impl FnMut() -> f64 {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        move || rng.gen_range(-0.5..0.5)
    }

    /// The bound is never below the largest principal value, and exceeds it by at most p
    /// (plus its 1e-9 margin): λ_max = mean + 2p cos(φ/3) with φ/3 ≤ π/3, so λ_max ≥ mean + p.
    #[test]
    fn the_bound_holds() {
        let mut next = uniform(777);
        for k in 0..5000 {
            let m = Matrix3::from_fn(|_, _| next() * 1e8);
            let mut s = (m + m.transpose()) * 0.5;
            if k % 3 == 0 {
                s += Matrix3::identity() * 3e8 * next();
            }
            if k % 5 == 0 {
                s[(0, 1)] = 0.0;
                s[(1, 0)] = 0.0;
                s[(1, 2)] *= 1e-9;
                s[(2, 1)] = s[(1, 2)];
            }
            let (exact, bound) = (largest_principal_value(&s), principal_value_bound(&s));
            assert!(bound >= exact, "{s:?}: bound {bound} < {exact}");
            let p = mean_and_p2(&s).1.sqrt();
            let scale = s.abs().max();
            assert!(bound - exact <= p + 2e-9 * scale, "{s:?}: bound {bound}, λ_max {exact}, p {p}");
        }
    }

    /// The closed form agrees with the iterative solver to 1e-10 of the tensor's scale
    /// (the trigonometric form loses at most a few digits near repeated roots).
    #[test]
    fn closed_form_matches_the_eigen_solver() {
        let mut next = uniform(12345);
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
