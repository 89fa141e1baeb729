//! A tabulated equation of state: P(ρ, u) given on a rectilinear grid of densities and
//! specific energies, as EOS tables (ANEOS, SESAME) are used in impact codes, interpolated
//! bilinearly in each cell.
//!
//! The sound speed is the adiabatic one of the interpolant itself, c² = ∂P/∂ρ|_u +
//! (P/ρ²) ∂P/∂u|_ρ (Melosh 1989, appendix II), with both derivatives taken from the cell's
//! bilinear form, so that P and c are consistent with each other; c² below zero (a
//! thermodynamically unstable region of a table) gives c = 0. Beyond the table the edge
//! cells' bilinear forms continue (linear extrapolation), so a state that leaves the table
//! gets a defined, continuous pressure; the table should cover the states a run reaches.
//!
//! A bilinear P(ρ, u) is reproduced exactly, the ideal gas P = (γ − 1) ρ u among them, which is
//! how `tests/tabulated_eos.rs` checks the interpolation and the capability interface.

use super::PressureSoundSpeed;
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Tabulated {
    /// Densities of the grid (kg/m³), strictly ascending, at least two.
    pub density: Vec<f64>,
    /// Specific internal energies of the grid (J/kg), strictly ascending, at least two.
    pub energy: Vec<f64>,
    /// P (Pa) at (density[i], energy[j]), as `pressure[i][j]`.
    pub pressure: Vec<Vec<f64>>,
    /// The uncompressed density ρ0 of a solid or liquid (kg/m³); absent for a gas.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rho0: Option<f64>,
    /// The largest tension (Pa, ≥ 0) the material carries: P ≥ −tension_floor; absent means
    /// the table's own values.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tension_floor: Option<f64>,
}

/// The index i of the cell [x_i, x_{i+1}] that holds `x`, the edge cells beyond the grid.
#[inline]
fn cell(grid: &[f64], x: f64) -> usize {
    grid.partition_point(|&g| g <= x).clamp(1, grid.len() - 1) - 1
}

impl Tabulated {
    /// P with ∂P/∂ρ and ∂P/∂u at (ρ, u), from the bilinear form of the cell that holds the
    /// state.
    fn pressure_and_derivatives(&self, rho: f64, u: f64) -> (f64, f64, f64) {
        let (i, j) = (cell(&self.density, rho), cell(&self.energy, u));
        let (r0, r1) = (self.density[i], self.density[i + 1]);
        let (u0, u1) = (self.energy[j], self.energy[j + 1]);
        let (p00, p01) = (self.pressure[i][j], self.pressure[i][j + 1]);
        let (p10, p11) = (self.pressure[i + 1][j], self.pressure[i + 1][j + 1]);
        let (dr, du) = (r1 - r0, u1 - u0);
        let (s, t) = ((rho - r0) / dr, (u - u0) / du);
        let p = p00 * (1.0 - s) * (1.0 - t) + p10 * s * (1.0 - t) + p01 * (1.0 - s) * t + p11 * s * t;
        let dp_drho = ((p10 - p00) * (1.0 - t) + (p11 - p01) * t) / dr;
        let dp_du = ((p01 - p00) * (1.0 - s) + (p11 - p10) * s) / du;
        (p, dp_drho, dp_du)
    }

    /// P and c at (ρ, u).
    pub fn pressure_sound_speed_from_density_energy(&self, rho: f64, u: f64) -> PressureSoundSpeed {
        let (p, dp_drho, dp_du) = self.pressure_and_derivatives(rho, u);
        let c2 = dp_drho + p / (rho * rho) * dp_du;
        let pressure = match self.tension_floor {
            Some(floor) => p.max(-floor),
            None => p,
        };
        PressureSoundSpeed { pressure, sound_speed: c2.max(0.0).sqrt() }
    }

    /// K = ρ0 ∂P/∂ρ at ρ0 and the table's lowest energy (the cold state), where there is a ρ0.
    pub fn bulk_modulus(&self) -> Option<f64> {
        let rho0 = self.rho0?;
        Some(rho0 * self.pressure_and_derivatives(rho0, self.energy[0]).1)
    }
}
