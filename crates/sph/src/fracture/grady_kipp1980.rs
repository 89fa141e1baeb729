//! Grady & Kipp (1980), Int. J. Rock Mech. Min. Sci. 17, 147, in the SPH form of Benz &
//! Asphaug (1994, Icarus 107, 98; 1995, CoPhC 87, 253), with crack growth as miluphcuda
//! (Schäfer et al. 2016) and OpenSPH (Ševeček et al. 2017) integrate it (docs/physics.md,
//! "Fracture"):
//!
//! - local strain ε = σ_max / ((1 − D) E), σ_max the largest principal value of the
//!   damage-reduced stress (tension positive), E = 9Kμ/(3K + μ) with K the bulk modulus;
//! - n_now = the number of the particle's flaws with ε_j < ε at the current strain;
//!   n_act = the largest n_now reached so far (it never decreases);
//! - d(D^(1/3))/dt = n_now c_g / R_s, c_g = 0.4 sqrt((K + 4μ/3)/ρ) (0.4 times the intact
//!   longitudinal speed), R_s = 2h, the kernel's support radius: cracks grow only while the
//!   particle is loaded past its flaws and stop when it unloads;
//! - D ≤ n_act/n_flaws and D ≤ 1.

use serde::{Deserialize, Serialize};

/// Weibull flaw distribution n(ε) = k ε^m (Weibull 1939; Jaeger & Cook 1969).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GradyKipp {
    /// k (m⁻³).
    pub weibull_k: f64,
    /// m (dimensionless).
    pub weibull_m: f64,
}

/// The crack-growth speed as a fraction of the longitudinal sound speed (BA94).
pub const CRACK_SPEED_FRACTION: f64 = 0.4;

/// Young's modulus E = 9Kμ/(3K + μ) (the seed, after BA99).
#[inline]
pub fn young_modulus(bulk_modulus: f64, shear_modulus: f64) -> f64 {
    9.0 * bulk_modulus * shear_modulus / (3.0 * bulk_modulus + shear_modulus)
}

/// n_now, the number of flaws active at the current strain: those with ε_j < ε, `thresholds`
/// ascending. σ_max ≤ 0 (compression) activates none; at D = 1 the strain of the intact
/// fraction is undefined and there is nothing left to grow, so none either.
#[inline]
pub fn flaws_at_strain(thresholds: &[f32], sigma_max: f64, damage: f64, young: f64) -> u32 {
    if sigma_max <= 0.0 || damage >= 1.0 {
        return 0;
    }
    let strain = sigma_max / ((1.0 - damage) * young);
    thresholds.partition_point(|&t| f64::from(t) < strain) as u32
}

/// The cap on D^(1/3): D ≤ n_act/n_flaws (and ≤ 1).
#[inline]
pub fn damage_cap(active: u32, flaws: u32) -> f64 {
    if flaws == 0 {
        0.0
    } else {
        (active as f64 / flaws as f64).min(1.0).cbrt()
    }
}

/// d(D^(1/3))/dt = n_now c_g / R_s with c_g = 0.4 sqrt((K + 4μ/3)/ρ) and R_s = 2h (the
/// kernel's support radius, as miluphcuda's `sml` and OpenSPH's kernel radius times h), until
/// D reaches its cap. The rate is the growth's at the current count, also at the cap: the
/// integrator clamps D^(1/3) there after every stage ([`damage_cap`]), which integrates
/// D^(1/3)(t) = min(D₀^(1/3) + rate t, cap) exactly for any step.
#[inline]
pub fn damage_growth_rate(now: u32, bulk_modulus: f64, shear_modulus: f64, density: f64, h: f64) -> f64 {
    if now == 0 {
        return 0.0;
    }
    let crack_speed = CRACK_SPEED_FRACTION * ((bulk_modulus + 4.0 * shear_modulus / 3.0) / density).sqrt();
    now as f64 * crack_speed / (2.0 * h)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn young_modulus_of_basalt() {
        // K = 26.7 GPa, μ = 22.7 GPa: E = 9Kμ/(3K + μ) = 53.0 GPa (hand arithmetic).
        let e = young_modulus(26.7e9, 22.7e9);
        assert!((e - 9.0 * 26.7e9 * 22.7e9 / (3.0 * 26.7e9 + 22.7e9)).abs() < 1.0);
        assert!((e / 1e9 - 53.0).abs() < 0.1);
    }

    #[test]
    fn the_count_at_strain_follows_the_current_strain() {
        let t = [1e-4f32, 2e-4, 3e-4];
        let e = 1e10;
        assert_eq!(flaws_at_strain(&t, 0.5e-4 * e, 0.0, e), 0);
        assert_eq!(flaws_at_strain(&t, 2.5e-4 * e, 0.0, e), 2);
        assert_eq!(flaws_at_strain(&t, 3.5e-4 * e, 0.0, e), 3);
        assert_eq!(flaws_at_strain(&t, 0.5e-4 * e, 0.0, e), 0, "unloaded: none active now");
        assert_eq!(flaws_at_strain(&t, -1e9, 0.0, e), 0, "compression activates nothing");
        // Damage raises the strain of the intact fraction: σ/((1 − D)E).
        assert_eq!(flaws_at_strain(&t, 1.5e-4 * e, 0.5, e), 2);
        assert_eq!(flaws_at_strain(&t, 1.0 * e, 1.0, e), 0, "nothing grows at D = 1");
    }

    #[test]
    fn growth_rate_and_cap() {
        let cap = damage_cap(1, 8);
        assert!((cap - 0.5).abs() < 1e-15);
        assert_eq!(damage_growth_rate(0, 1e10, 1e10, 2700.0, 0.1), 0.0, "no flaw, no growth");
        let rate = damage_growth_rate(2, 1e10, 1e10, 2700.0, 0.1);
        // R_s = 2h = 0.2 m.
        let expected = 2.0 * 0.4 * ((1e10 + 4.0e10 / 3.0) / 2700.0f64).sqrt() / 0.2;
        assert!((rate - expected).abs() <= 1e-12 * expected);
    }
}
