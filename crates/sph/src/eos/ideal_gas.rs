//! The ideal gas, P = (γ − 1) ρ u, c² = γ (γ − 1) u = γ P/ρ. Used for the Sod shock tube.
//!
//! The sound speed is the adiabatic one, c² = (∂P/∂ρ)_s: along an adiabat du = (P/ρ²) dρ,
//! so c² = ∂P/∂ρ|_u + (P/ρ²) ∂P/∂u|_ρ = (γ − 1) u + (γ − 1)² u.

use super::PressureSoundSpeed;
use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IdealGas {
    /// Adiabatic index γ.
    pub gamma: f64,
}

impl IdealGas {
    /// P and c at (ρ, u). A negative u (which an integrator can overshoot to) gives c = 0
    /// rather than NaN, so that the time step stays defined and the Courant limit falls back
    /// on the other particles' signal speeds.
    pub fn pressure_sound_speed_from_density_energy(&self, rho: f64, u: f64) -> PressureSoundSpeed {
        let g = self.gamma;
        PressureSoundSpeed { pressure: (g - 1.0) * rho * u, sound_speed: (g * (g - 1.0) * u.max(0.0)).sqrt() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const AIR: IdealGas = IdealGas { gamma: 1.4 };

    #[test]
    fn analytic_values() {
        // The Sod tube's left state: ρ = 1, P = 1 needs u = P/((γ − 1) ρ) = 2.5, and then
        // c = sqrt(γ P/ρ) = sqrt(1.4). 1e-15 relative is float rounding.
        let s = AIR.pressure_sound_speed_from_density_energy(1.0, 2.5);
        assert!((s.pressure - 1.0).abs() <= 1e-15);
        assert!((s.sound_speed - 1.4_f64.sqrt()).abs() <= 1e-15);
        // Its right state: ρ = 0.125, P = 0.1, so u = 2 and c = sqrt(1.4 × 0.8).
        let s = AIR.pressure_sound_speed_from_density_energy(0.125, 2.0);
        assert!((s.pressure - 0.1).abs() <= 1e-16);
        assert!((s.sound_speed - 1.12_f64.sqrt()).abs() <= 1e-15);
        // Cold gas: no pressure and no sound speed, even from a slightly negative u.
        assert_eq!(AIR.pressure_sound_speed_from_density_energy(1.0, -1e-12).sound_speed, 0.0);
    }

    #[test]
    fn sound_speed_squared_is_dp_drho_along_the_adiabat() {
        // Along an adiabat P = K ρ^γ, so u(ρ) = K ρ^(γ−1)/(γ − 1); dP/dρ there is c².
        for gamma in [1.4, 5.0 / 3.0] {
            let gas = IdealGas { gamma };
            let k = 2.0;
            let u_of = |rho: f64| k * rho.powf(gamma - 1.0) / (gamma - 1.0);
            let p = |rho: f64| gas.pressure_sound_speed_from_density_energy(rho, u_of(rho)).pressure;
            for rho in [0.01, 0.125, 1.0, 7.5] {
                // Relative step 1e-6: truncation ~1e-12, rounding ~1e-10; 1e-7 relative is
                // above both and far below any wrong-formula error.
                let h = 1e-6 * rho;
                let dp_drho = (p(rho + h) - p(rho - h)) / (2.0 * h);
                let c = gas.pressure_sound_speed_from_density_energy(rho, u_of(rho)).sound_speed;
                assert!(
                    (c * c - dp_drho).abs() <= 1e-7 * dp_drho,
                    "γ = {gamma} ρ = {rho}: c² = {}, dP/dρ = {dp_drho}",
                    c * c
                );
            }
        }
    }

    #[test]
    fn sound_speed_is_the_thermodynamic_one_by_central_differences() {
        let p = |rho: f64, u: f64| AIR.pressure_sound_speed_from_density_energy(rho, u).pressure;
        for (rho, u) in [(1.0, 2.5), (0.125, 2.0), (3.0, 1e5)] {
            let (hr, hu) = (1e-6 * rho, 1e-6 * u);
            let dp_drho = (p(rho + hr, u) - p(rho - hr, u)) / (2.0 * hr);
            let dp_du = (p(rho, u + hu) - p(rho, u - hu)) / (2.0 * hu);
            let c2 = dp_drho + p(rho, u) / (rho * rho) * dp_du;
            let c = AIR.pressure_sound_speed_from_density_energy(rho, u).sound_speed;
            // P is linear in ρ and u: central differences are exact up to rounding, ~1e-10.
            assert!((c * c - c2).abs() <= 1e-8 * c2, "ρ = {rho} u = {u}");
        }
    }
}
