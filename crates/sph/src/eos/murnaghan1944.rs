//! The Murnaghan (1944) equation of state, P = (K0/n) ((ρ/ρ0)ⁿ − 1), independent of u;
//! c² = dP/dρ = (K0/ρ0) (ρ/ρ0)ⁿ⁻¹. Murnaghan, F. D. (1944), PNAS 30, 244.

use super::PressureSoundSpeed;
use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Murnaghan {
    /// Reference density ρ0 (kg/m³).
    pub rho0: f64,
    /// Bulk modulus K0 at zero pressure (Pa).
    pub k0: f64,
    /// Pressure derivative of the bulk modulus, n = dK/dP.
    pub n: f64,
}

impl Murnaghan {
    /// P and c at density `rho`. P does not depend on u, so the thermodynamic
    /// c² = ∂P/∂ρ|_u + (P/ρ²) ∂P/∂u|_ρ reduces to dP/dρ.
    pub fn pressure_sound_speed_from_density_energy(&self, rho: f64, _u: f64) -> PressureSoundSpeed {
        let eta = rho / self.rho0;
        let etan1 = eta.powf(self.n - 1.0);
        PressureSoundSpeed {
            pressure: self.k0 / self.n * (etan1 * eta - 1.0),
            sound_speed: (self.k0 / self.rho0 * etan1).sqrt(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Water-like parameters (K0 = 2.2 GPa, n = 7), chosen so that the values below can be
    /// worked by hand: (1.1)⁷ = 1.9487171 and (1.1)⁶ = 1.771561 exactly in decimals.
    const WATER: Murnaghan = Murnaghan { rho0: 1000.0, k0: 2.2e9, n: 7.0 };

    #[test]
    fn analytic_values() {
        let s = WATER.pressure_sound_speed_from_density_energy(1000.0, 0.0);
        assert_eq!(s.pressure, 0.0);
        // c = sqrt(K0/ρ0) at the reference density; 1e-15 relative is float rounding.
        assert!((s.sound_speed - 2.2e6_f64.sqrt()).abs() <= 1e-15 * s.sound_speed);
        // η = 1.1: P = 2.2e9/7 × 0.9487171 = 298168231.43 Pa, c² = 2.2e6 × 1.771561.
        let s = WATER.pressure_sound_speed_from_density_energy(1100.0, 1e6);
        // 1e-13 relative: powf and the hand-worked decimals agree to a few ulps.
        assert!((s.pressure - 298_168_231.428_571_4).abs() <= 1e-13 * s.pressure);
        let c2 = 2.2e6 * 1.771561;
        assert!((s.sound_speed * s.sound_speed - c2).abs() <= 1e-13 * c2);
        // Tension below ρ0: η = 0.9 gives (0.9⁷ − 1) = −0.5217031 × K0/n.
        let s = WATER.pressure_sound_speed_from_density_energy(900.0, 0.0);
        assert!((s.pressure + 2.2e9 / 7.0 * 0.521_703_1).abs() <= 1e-13 * s.pressure.abs());
    }

    #[test]
    fn pressure_is_independent_of_energy() {
        let cold = WATER.pressure_sound_speed_from_density_energy(1234.0, 0.0);
        let hot = WATER.pressure_sound_speed_from_density_energy(1234.0, 1e9);
        assert_eq!(cold, hot);
    }

    #[test]
    fn sound_speed_squared_is_dp_drho_by_central_differences() {
        let p = |rho: f64| WATER.pressure_sound_speed_from_density_energy(rho, 0.0).pressure;
        for eta in [0.7, 0.95, 1.0, 1.05, 1.3, 2.0] {
            let rho = eta * WATER.rho0;
            // Relative step 1e-6: truncation ~1e-12 × n², rounding ~eps P/(h dP/dρ) ≲ 1e-9;
            // 1e-7 relative is above both and far below any wrong-formula error.
            let h = 1e-6 * rho;
            let dp_drho = (p(rho + h) - p(rho - h)) / (2.0 * h);
            let c = WATER.pressure_sound_speed_from_density_energy(rho, 0.0).sound_speed;
            assert!(
                (c * c - dp_drho).abs() <= 1e-7 * dp_drho,
                "η = {eta}: c² = {}, dP/dρ = {dp_drho}",
                c * c
            );
        }
    }
}
