//! Equations of state: pressure and sound speed from density and specific internal energy.
//!
//! Names follow SWIFT's `<quantity>_from_<inputs>` habit. Each model is a variant of one enum
//! over its typed parameters; the solver dispatches once per material range
//! ([`Eos::evaluate_range`]), never inside the particle loop.

mod ideal_gas;
mod murnaghan1944;
mod tillotson1962;

pub use ideal_gas::IdealGas;
pub use murnaghan1944::Murnaghan;
pub use tillotson1962::{Tillotson, TillotsonRegion};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Pressure (Pa, compression positive) and sound speed (m/s) at one state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PressureSoundSpeed {
    pub pressure: f64,
    pub sound_speed: f64,
}

/// An equation of state, tagged by `model` in material files.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "snake_case")]
pub enum Eos {
    Tillotson(Tillotson),
    Murnaghan(Murnaghan),
    IdealGas(IdealGas),
}

impl Eos {
    /// P and c at density `rho` (kg/m³) and specific internal energy `u` (J/kg).
    pub fn pressure_sound_speed_from_density_energy(&self, rho: f64, u: f64) -> PressureSoundSpeed {
        match self {
            Eos::Tillotson(t) => t.pressure_sound_speed_from_density_energy(rho, u),
            Eos::Murnaghan(m) => m.pressure_sound_speed_from_density_energy(rho, u),
            Eos::IdealGas(g) => g.pressure_sound_speed_from_density_energy(rho, u),
        }
    }

    /// Fills `pressure` and `sound_speed` for a contiguous range of particles of this
    /// material. The match is taken once, outside the loop.
    pub fn evaluate_range(&self, rho: &[f64], u: &[f64], pressure: &mut [f64], sound_speed: &mut [f64]) {
        fn fill(
            f: impl Fn(f64, f64) -> PressureSoundSpeed + Sync,
            rho: &[f64],
            u: &[f64],
            pressure: &mut [f64],
            sound_speed: &mut [f64],
        ) {
            pressure
                .par_iter_mut()
                .zip(sound_speed.par_iter_mut())
                .zip(rho.par_iter().zip(u.par_iter()))
                .for_each(|((p, c), (&r, &e))| {
                    let s = f(r, e);
                    *p = s.pressure;
                    *c = s.sound_speed;
                });
        }
        match self {
            Eos::Tillotson(t) => {
                fill(|r, e| t.pressure_sound_speed_from_density_energy(r, e), rho, u, pressure, sound_speed)
            }
            Eos::Murnaghan(m) => {
                fill(|r, e| m.pressure_sound_speed_from_density_energy(r, e), rho, u, pressure, sound_speed)
            }
            Eos::IdealGas(g) => {
                fill(|r, e| g.pressure_sound_speed_from_density_energy(r, e), rho, u, pressure, sound_speed)
            }
        }
    }

    /// The uncompressed density ρ0, where the model has one. Sets the density floor of the
    /// time-step rate limit (PHYSICS.md, "Time integration").
    pub fn reference_density(&self) -> Option<f64> {
        match self {
            Eos::Tillotson(t) => Some(t.rho0),
            Eos::Murnaghan(m) => Some(m.rho0),
            Eos::IdealGas(_) => None,
        }
    }

    /// The energy scale of the rate limit on u (PHYSICS.md: 1e-3 u_iv for Tillotson); None
    /// where the model has no natural energy scale and the Courant limit alone governs u.
    pub fn energy_scale(&self) -> Option<f64> {
        match self {
            Eos::Tillotson(t) => Some(t.u_iv),
            Eos::Murnaghan(_) | Eos::IdealGas(_) => None,
        }
    }

    /// The bulk modulus K at zero pressure, for solids (Tillotson: K = A, as the seed sets
    /// A to the bulk modulus; Murnaghan: K0). None for a gas.
    pub fn bulk_modulus(&self) -> Option<f64> {
        match self {
            Eos::Tillotson(t) => Some(t.a_bulk),
            Eos::Murnaghan(m) => Some(m.k0),
            Eos::IdealGas(_) => None,
        }
    }
}
