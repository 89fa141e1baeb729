//! Gravitational softening with the SPH kernel itself, after Price & Monaghan (2007),
//! MNRAS 374, 1347, "An energy-conserving formalism for adaptive gravitational force
//! softening in SPH and N-body codes", section 2 and appendix A. The forms below are
//! derived here from the kernels of [`crate::kernel`] and checked against the defining
//! integrals by the unit tests.
//!
//! # Derivation
//!
//! SPH spreads a particle's mass m over the kernel, ρ(x) = m W(|x − x_b|, h). Its potential
//! Φ solves Poisson's equation ∇²Φ = 4πGρ; with Φ = G m φ(r, h) and spherical symmetry,
//!
//!   (1/r²) d/dr (r² dφ/dr) = 4π W(r, h)   ⇒   dφ/dr = (4π/r²) ∫₀^r W(s, h) s² ds = F(r/h)/r²,
//!
//! where F(q) is the kernel mass inside radius r = qh (the constant of integration vanishes
//! for a regular field at r = 0). Since W = w(q)/h³ with the dimensionless shape w,
//! F(q) = 4π ∫₀^q w(s) s² ds, F(q) = 1 for q ≥ 2, so dφ/dr = 1/r² (the Newtonian force) there.
//! The potential follows by integrating inwards from φ(2h) = −1/(2h) (continuity with −1/r):
//!
//!   φ(r, h) = −1/(2h) − ∫_r^{2h} (dφ/dr) dr'.
//!
//! Both scale with h: dφ/dr = g(q)/h² with g(q) = F(q)/q², and φ = p(q)/h. The acceleration of
//! particle a due to b is then a_a = −G m_b g(q)/h² x̂_ab, the potential at a is
//! G m_b p(q)/h, q = r_ab/h_ab.
//!
//! ## M4 cubic spline (w = (1/π)(1 − 3/2 q² + 3/4 q³) on [0, 1), (1/(4π))(2 − q)³ on [1, 2))
//!
//! F(q) = 4/3 q³ − 6/5 q⁵ + 1/2 q⁶ on [0, 1) (F(1) = 19/30); and on [1, 2)
//! F(q) = 19/30 + ∫₁^q (2 − s)³ s² ds = −1/15 + 8/3 q³ − 3q⁴ + 6/5 q⁵ − 1/6 q⁶, which reaches
//! F(2) = 1. Hence
//!
//!   g(q) = 4/3 q − 6/5 q³ + 1/2 q⁴                              (0 ≤ q < 1),
//!   g(q) = 8/3 q − 3q² + 6/5 q³ − 1/6 q⁴ − 1/(15 q²)            (1 ≤ q < 2),
//!   p(q) = 2/3 q² − 3/10 q⁴ + 1/10 q⁵ − 7/5                     (0 ≤ q < 1),
//!   p(q) = 4/3 q² − q³ + 3/10 q⁴ − 1/30 q⁵ − 8/5 + 1/(15 q)     (1 ≤ q < 2),
//!
//! the forms listed in Price & Monaghan (2007), appendix A, for this kernel with support 2h.
//! p(2) = −1/2 and g(2) = 1/4 join the Newtonian values.
//!
//! ## Wendland C2 (w = (21/(16π))(1 − q/2)⁴(1 + 2q) on [0, 2))
//!
//! The same integrals, on one piece:
//!
//!   g(q) = 7/4 q − 21/8 q³ + 35/16 q⁴ − 45/64 q⁵ + 21/256 q⁶,
//!   p(q) = −3/2 + 7/8 q² − 21/32 q⁴ + 7/16 q⁵ − 15/128 q⁶ + 3/256 q⁷,
//!
//! with g(2) = 1/4 and p(2) = −1/2. The unit tests check both kernels' g and p against the
//! defining integrals numerically.

use crate::kernel::Kernel;

/// The shapes g and p, written once for each float type: [`force_shape`] and
/// [`potential_shape`] in f64, and their f32 forms for the tree's single-precision sums.
macro_rules! shapes {
    ($t:ty, $force:ident, $potential:ident) => {
        /// g(q) = h² dφ/dr: the softened inverse-square law in units of 1/h² (q = r/h < 2).
        #[inline(always)]
        pub fn $force(kernel: Kernel, q: $t) -> $t {
            match kernel {
                Kernel::CubicSpline => {
                    if q < 1.0 {
                        q * (4.0 / 3.0 + q * q * (-1.2 + 0.5 * q))
                    } else {
                        let q2 = q * q;
                        q * (8.0 / 3.0 + q * (-3.0 + q * (1.2 - q / 6.0))) - 1.0 / (15.0 * q2)
                    }
                }
                Kernel::WendlandC2 => {
                    let q2 = q * q;
                    q * (1.75
                        + q2 * (-21.0 / 8.0 + q * (35.0 / 16.0 + q * (-45.0 / 64.0 + q * (21.0 / 256.0)))))
                }
            }
        }

        /// p(q) = h φ: the softened potential −1/r in units of 1/h (q = r/h < 2).
        #[inline(always)]
        pub fn $potential(kernel: Kernel, q: $t) -> $t {
            match kernel {
                Kernel::CubicSpline => {
                    let q2 = q * q;
                    if q < 1.0 {
                        -1.4 + q2 * (2.0 / 3.0 + q2 * (-0.3 + 0.1 * q))
                    } else {
                        -1.6 + 1.0 / (15.0 * q) + q2 * (4.0 / 3.0 + q * (-1.0 + q * (0.3 - q / 30.0)))
                    }
                }
                Kernel::WendlandC2 => {
                    let q2 = q * q;
                    -1.5 + q2
                        * (0.875
                            + q2 * (-21.0 / 32.0
                                + q * (7.0 / 16.0 + q * (-15.0 / 128.0 + q * (3.0 / 256.0)))))
                }
            }
        }
    };
}

shapes!(f64, force_shape, potential_shape);
shapes!(f32, force_shape_f32, potential_shape_f32);

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    const KERNELS: [Kernel; 2] = [Kernel::CubicSpline, Kernel::WendlandC2];

    /// F(q) = 4π ∫₀^q w(s) s² ds by composite Simpson (20 000 intervals on a piecewise
    /// polynomial: error ~1e-15).
    fn enclosed(kernel: Kernel, q: f64) -> f64 {
        let n = 20_000;
        let d = q / n as f64;
        let f = |s: f64| 4.0 * PI * s * s * kernel.shape(s);
        let mut sum = f(0.0) + f(q);
        for i in 1..n {
            sum += if i % 2 == 1 { 4.0 } else { 2.0 } * f(i as f64 * d);
        }
        sum * d / 3.0
    }

    /// g(q) = F(q)/q²: the closed forms against the defining integral. 1e-12 is above the
    /// quadrature error (~1e-15) and rounding, and far below any wrong coefficient (the
    /// smallest, 1/15 q⁻², changes g by ≥ 1.6e-2 on [1, 2)).
    #[test]
    fn force_shape_is_the_enclosed_kernel_mass_over_q_squared() {
        for k in KERNELS {
            for i in 1..200 {
                let q = i as f64 * 0.01;
                let exact = enclosed(k, q) / (q * q);
                assert!((force_shape(k, q) - exact).abs() < 1e-12, "{k:?} q = {q}");
            }
        }
    }

    /// p joins −1/q at q = 2 and dp/dq = g: a central difference of step 1e-6 has
    /// truncation error ~1e-12 g''' and rounding ~1e-10; 1e-8 sits above both.
    #[test]
    fn potential_shape_integrates_the_force_and_joins_newton() {
        for k in KERNELS {
            assert!((potential_shape(k, 2.0) + 0.5).abs() < 1e-14, "{k:?}");
            assert!((force_shape(k, 2.0) - 0.25).abs() < 1e-14, "{k:?}");
            for i in 1..200 {
                let q = i as f64 * 0.01;
                let d = 1e-6;
                let dp = (potential_shape(k, q + d) - potential_shape(k, q - d)) / (2.0 * d);
                assert!((dp - force_shape(k, q)).abs() < 1e-8, "{k:?} q = {q}");
            }
            // Continuity across the cubic spline's knot at q = 1 (rounding only).
            let e = 1e-12;
            assert!((potential_shape(k, 1.0 - e) - potential_shape(k, 1.0 + e)).abs() < 1e-10);
            assert!((force_shape(k, 1.0 - e) - force_shape(k, 1.0 + e)).abs() < 1e-10);
        }
    }
}
