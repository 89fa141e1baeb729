//! The ideal gas, P = (γ − 1) ρ u, c² = γ (γ − 1) u. Used for the Sod shock tube.

use super::PressureSoundSpeed;
use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IdealGas {
    /// Adiabatic index γ.
    pub gamma: f64,
}

impl IdealGas {
    pub fn pressure_sound_speed_from_density_energy(&self, rho: f64, u: f64) -> PressureSoundSpeed {
        let g = self.gamma;
        PressureSoundSpeed {
            pressure: (g - 1.0) * rho * u,
            sound_speed: (g * (g - 1.0) * u.max(0.0)).sqrt(),
        }
    }
}
