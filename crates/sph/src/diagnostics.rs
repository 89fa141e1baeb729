//! Conservation diagnostics. Sums run in particle-index order, so they do not depend on the
//! thread count.

use crate::particles::Particles;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Global conserved quantities of a particle set (SI).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Diagnostics {
    /// Σ m (kg).
    pub mass: f64,
    /// Σ m v (kg m/s).
    pub momentum: [f64; 3],
    /// Σ m x × v about the origin (kg m²/s).
    pub angular_momentum: [f64; 3],
    /// Σ m |v| (kg m/s): the scale against which momentum errors are judged.
    pub momentum_scale: f64,
    /// Σ ½ m v² (J).
    pub kinetic_energy: f64,
    /// Σ m u (J). The shear elastic energy is part of u (the energy equation books the work
    /// of S on ε̇ into u), so it is reported here, not added again.
    pub internal_energy: f64,
    /// Gravitational potential energy ½ Σ m Φ (J, negative), Φ the softened potential of
    /// [`crate::gravity`] (self terms included); zero when self-gravity is off.
    #[serde(default)]
    pub potential_energy: f64,
    /// Kinetic plus internal plus gravitational potential energy (J).
    pub total_energy: f64,
}

impl Diagnostics {
    /// The diagnostics without self-gravity (potential energy zero).
    pub fn of(p: &Particles) -> Self {
        Self::with_potential(p, &[])
    }

    /// The diagnostics with the gravitational potential Φ of each particle (J/kg, by index;
    /// empty for none), which adds ½ Σ m Φ to the total energy.
    pub fn with_potential(p: &Particles, potential: &[f64]) -> Self {
        let mut mass = 0.0;
        let mut momentum = Vector3::zeros();
        let mut angular = Vector3::zeros();
        let mut scale = 0.0;
        let mut kinetic = 0.0;
        let mut internal = 0.0;
        for i in 0..p.len() {
            let m = p.mass[i];
            let v = p.vel[i];
            mass += m;
            momentum += v * m;
            angular += p.pos[i].cross(&v) * m;
            scale += m * v.norm();
            kinetic += 0.5 * m * v.norm_squared();
            internal += m * p.energy[i];
        }
        let potential_energy = crate::gravity::potential_energy(&p.mass, potential);
        Self {
            mass,
            momentum: momentum.into(),
            angular_momentum: angular.into(),
            momentum_scale: scale,
            kinetic_energy: kinetic,
            internal_energy: internal,
            potential_energy,
            total_energy: kinetic + internal + potential_energy,
        }
    }
}
