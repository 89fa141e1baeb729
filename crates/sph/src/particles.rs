//! Particle storage: one array per field (structure of arrays), SI units.
//!
//! Each material is a contiguous range once a [`crate::Simulation`] owns the particles;
//! inside a range, particles are in cell order. `id` keeps each particle's identity across
//! that reordering.

use crate::fracture::FlawTable;
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// The evolved and identifying fields of every particle.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Particles {
    /// Position x (m).
    pub pos: Vec<Vector3<f64>>,
    /// Velocity v (m/s).
    pub vel: Vec<Vector3<f64>>,
    /// Mass m (kg).
    pub mass: Vec<f64>,
    /// Density ρ (kg/m³), integrated by the continuity equation.
    pub density: Vec<f64>,
    /// Specific internal energy u (J/kg); includes the shear elastic energy.
    pub energy: Vec<f64>,
    /// Smoothing length h (m), half the kernel support.
    pub h: Vec<f64>,
    /// Deviatoric stress S (Pa), symmetric and traceless.
    pub stress: Vec<Matrix3<f64>>,
    /// D^(1/3), the cube root of the scalar damage D ∈ [0, 1] (integrated in this form, as
    /// Benz & Asphaug 1995 do, so that growth is linear in time).
    pub damage_cbrt: Vec<f64>,
    /// Each particle's artificial-viscosity α under the viscosity switch
    /// ([`crate::config::ViscositySwitch`]); empty when the switch is off (α is then the
    /// run's fixed value). A run with the switch fills it with α_max where it is empty.
    pub av_alpha: Vec<f64>,
    /// Number of activated flaws (never decreases).
    pub active_flaws: Vec<u32>,
    /// Every particle's flaws, by id (so reordering leaves the table alone). Empty means no
    /// particle has flaws.
    pub flaws: FlawTable,
    /// Index into the run's material list.
    pub material: Vec<u16>,
    /// Which body the particle belongs to (target, projectile, …).
    pub body: Vec<u32>,
    /// Stable identity, unchanged by reordering.
    pub id: Vec<u32>,
}

/// One particle's values, for building particle sets.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParticleInit {
    pub pos: Vector3<f64>,
    pub vel: Vector3<f64>,
    pub mass: f64,
    pub density: f64,
    pub energy: f64,
    pub h: f64,
    pub material: u16,
    pub body: u32,
}

impl Particles {
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// Appends one unstressed particle; its id is its index at insertion.
    pub fn push(&mut self, p: ParticleInit) {
        self.id.push(self.pos.len() as u32);
        self.pos.push(p.pos);
        self.vel.push(p.vel);
        self.mass.push(p.mass);
        self.density.push(p.density);
        self.energy.push(p.energy);
        self.h.push(p.h);
        self.stress.push(Matrix3::zeros());
        self.damage_cbrt.push(0.0);
        self.active_flaws.push(0);
        self.material.push(p.material);
        self.body.push(p.body);
    }

    /// Reorders every field by `order` (new index i takes old index order[i]).
    pub fn permute(&mut self, order: &[usize]) {
        fn apply<T: Copy>(v: &mut Vec<T>, order: &[usize]) {
            *v = order.iter().map(|&i| v[i]).collect();
        }
        apply(&mut self.pos, order);
        apply(&mut self.vel, order);
        apply(&mut self.mass, order);
        apply(&mut self.density, order);
        apply(&mut self.energy, order);
        apply(&mut self.h, order);
        apply(&mut self.stress, order);
        apply(&mut self.damage_cbrt, order);
        apply(&mut self.active_flaws, order);
        if !self.av_alpha.is_empty() {
            apply(&mut self.av_alpha, order);
        }
        apply(&mut self.material, order);
        apply(&mut self.body, order);
        apply(&mut self.id, order);
    }
}
