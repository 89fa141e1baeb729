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
    pub fn pressure_sound_speed_from_density_energy(
        &self,
        rho: f64,
        _u: f64,
    ) -> PressureSoundSpeed {
        let eta = rho / self.rho0;
        let etan1 = eta.powf(self.n - 1.0);
        PressureSoundSpeed {
            pressure: self.k0 / self.n * (etan1 * eta - 1.0),
            sound_speed: (self.k0 / self.rho0 * etan1).sqrt(),
        }
    }
}
