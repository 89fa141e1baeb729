//! Equations of state: pressure and sound speed from density and specific internal energy.
//!
//! Names follow SWIFT's `<quantity>_from_<inputs>` habit. Each model is a variant of one enum
//! over its typed parameters; the solver dispatches once per material range
//! ([`Eos::evaluate_range`]), never inside the particle loop.
//!
//! What the rest of the project needs of a material's EOS it asks through capabilities —
//! [`Eos::reference_density`], [`Eos::energy_scale`], [`Eos::bulk_modulus`],
//! [`Eos::vaporisation_energies`], [`Eos::without_tension`], [`Eos::scale_density`],
//! [`Eos::region`] — rather than by matching on the variants, so that a new model is one
//! file and one variant, with its answers to these here.

mod ideal_gas;
mod murnaghan1944;
mod tabulated;
mod tillotson1962;

pub use ideal_gas::IdealGas;
pub use murnaghan1944::Murnaghan;
pub use tabulated::Tabulated;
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
    Tabulated(Tabulated),
}

/// Why a body's EOS cannot be made to carry no tension.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("the {model} equation of state has no tension floor, so it cannot be made strengthless")]
pub struct NoTensionFloor {
    pub model: &'static str,
}

impl Eos {
    /// P and c at density `rho` (kg/m³) and specific internal energy `u` (J/kg).
    pub fn pressure_sound_speed_from_density_energy(&self, rho: f64, u: f64) -> PressureSoundSpeed {
        match self {
            Eos::Tillotson(t) => t.pressure_sound_speed_from_density_energy(rho, u),
            Eos::Murnaghan(m) => m.pressure_sound_speed_from_density_energy(rho, u),
            Eos::IdealGas(g) => g.pressure_sound_speed_from_density_energy(rho, u),
            Eos::Tabulated(t) => t.pressure_sound_speed_from_density_energy(rho, u),
        }
    }

    /// The model's name as material files tag it.
    pub fn model(&self) -> &'static str {
        match self {
            Eos::Tillotson(_) => "tillotson",
            Eos::Murnaghan(_) => "murnaghan",
            Eos::IdealGas(_) => "ideal_gas",
            Eos::Tabulated(_) => "tabulated",
        }
    }

    /// The incipient and complete vaporisation energies (u_iv, u_cv) where the model has them
    /// (Tillotson), for the water statistics' "heated above" bins.
    pub fn vaporisation_energies(&self) -> Option<(f64, f64)> {
        match self {
            Eos::Tillotson(t) => Some((t.u_iv, t.u_cv)),
            Eos::Murnaghan(_) | Eos::IdealGas(_) | Eos::Tabulated(_) => None,
        }
    }

    /// The same EOS carrying no tension (P ≥ 0), for strengthless bodies. A gas has none to
    /// drop; Murnaghan's has no floor to set, and says so.
    pub fn without_tension(&self) -> Result<Eos, NoTensionFloor> {
        let mut eos = self.clone();
        match &mut eos {
            Eos::Tillotson(t) => t.tension_floor = Some(0.0),
            Eos::Tabulated(t) => t.tension_floor = Some(0.0),
            Eos::IdealGas(_) => {}
            Eos::Murnaghan(_) => return Err(NoTensionFloor { model: self.model() }),
        }
        Ok(eos)
    }

    /// The material with every density multiplied by `factor` at the same pressure and energy
    /// (ρ0 scaled, and a table's density axis with it): a body of the same material made
    /// denser or more porous. A gas has no density scale and is unchanged.
    pub fn scale_density(&mut self, factor: f64) {
        match self {
            Eos::Tillotson(t) => t.rho0 *= factor,
            Eos::Murnaghan(m) => m.rho0 *= factor,
            Eos::IdealGas(_) => {}
            Eos::Tabulated(t) => {
                t.density.iter_mut().for_each(|r| *r *= factor);
                if let Some(r) = t.rho0.as_mut() {
                    *r *= factor;
                }
            }
        }
    }

    /// Which branch of its formula the model uses at (ρ, u), where it has branches
    /// (Tillotson's regions, by their snake-case names).
    pub fn region(&self, rho: f64, u: f64) -> Option<&'static str> {
        match self {
            Eos::Tillotson(t) => Some(match t.region(rho, u) {
                TillotsonRegion::Compressed => "compressed",
                TillotsonRegion::ExpandedCold => "expanded_cold",
                TillotsonRegion::PartialVaporisation => "partial_vaporisation",
                TillotsonRegion::Vaporised => "vaporised",
            }),
            Eos::Murnaghan(_) | Eos::IdealGas(_) | Eos::Tabulated(_) => None,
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
            Eos::Tabulated(t) => {
                fill(|r, e| t.pressure_sound_speed_from_density_energy(r, e), rho, u, pressure, sound_speed)
            }
        }
    }

    /// The uncompressed density ρ0, where the model has one. Sets the density floor of the
    /// time-step rate limit (docs/physics.md, "Time integration").
    pub fn reference_density(&self) -> Option<f64> {
        match self {
            Eos::Tillotson(t) => Some(t.rho0),
            Eos::Murnaghan(m) => Some(m.rho0),
            Eos::IdealGas(_) => None,
            Eos::Tabulated(t) => t.rho0,
        }
    }

    /// The energy scale of the rate limit on u (docs/physics.md: 1e-3 u_iv for Tillotson); None
    /// where the model has no natural energy scale and the Courant limit alone governs u.
    pub fn energy_scale(&self) -> Option<f64> {
        match self {
            Eos::Tillotson(t) => Some(t.u_iv),
            Eos::Murnaghan(_) | Eos::IdealGas(_) | Eos::Tabulated(_) => None,
        }
    }

    /// The bulk modulus K at zero pressure, for solids (Tillotson: K = A, as the seed sets
    /// A to the bulk modulus; Murnaghan: K0; a table: ρ0 ∂P/∂ρ cold). None for a gas.
    pub fn bulk_modulus(&self) -> Option<f64> {
        match self {
            Eos::Tillotson(t) => Some(t.a_bulk),
            Eos::Murnaghan(m) => Some(m.k0),
            Eos::IdealGas(_) => None,
            Eos::Tabulated(t) => t.bulk_modulus(),
        }
    }
}
