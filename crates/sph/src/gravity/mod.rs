//! Self-gravity (docs/physics.md, "Self-gravity"): the gravitational acceleration and potential of
//! every particle, from all the others, softened with the SPH kernel.
//!
//! # The pair law
//!
//! A particle's mass is spread as the density estimate spreads it, m W(r, h); the field of
//! that distribution is Newton's beyond the kernel support and softened inside it
//! ([`price_monaghan2007`] derives the forms). Particle b acts on a with h_ab = (h_a + h_b)/2,
//! the pair rule of every SPH pair term (docs/physics.md, "Conventions"), so the pair force is
//! exactly antisymmetric and direct summation conserves momentum to rounding:
//!
//!   a_a = −G Σ_b m_b g(r_ab/h_ab)/h_ab² x̂_ab   (g = q⁻² for q ≥ 2: Newton),
//!   Φ_a = G Σ_b m_b p(r_ab/h_ab)/h_ab          (p = −1/q for q ≥ 2).
//!
//! The sum for Φ_a includes b = a (p(0) = −7/5 for the cubic spline): Φ_a is then the
//! potential of the smoothed density Σ_b m_b W(|x − x_b|, h_ab) at x_a, whose continuum limit
//! is the body's potential. The potential energy is ½ Σ_a m_a Φ_a (Price & Monaghan 2007,
//! whose Lagrangian also keeps the self term). With h fixed, a_a = −∇_a of that energy over
//! m_a, so gravity exchanges energy exactly with the kinetic energy in direct summation; with
//! variable h the "grad-h" terms of Price & Monaghan are not included (the solids of collide
//! run with fixed h).
//!
//! # Summation
//!
//! [`direct`] sums all pairs, O(N²), exact to rounding: the reference, and the cheaper choice
//! for a few hundred particles. [`Octree`] is a Barnes & Hut (1986) tree with monopole and
//! quadrupole moments, O(N log N), with an rms force error of ~2e-4 at θ = 0.5. Both are gathers:
//! each particle sums its own field in a fixed order (the tree is built serially in a fixed
//! order), so results are bit-identical for any number of threads.
//!
//! Open domains only: a periodic box would need Ewald summation, which collide does not do;
//! [`crate::Simulation::new`] refuses the combination.

mod octree;
pub mod price_monaghan2007;

pub use octree::Octree;

use crate::config::{SelfGravity, Summation};
use crate::kernel::Kernel;
use nalgebra::Vector3;
use rayon::prelude::*;

/// The particles that make the field: positions (m), masses (kg) and smoothing lengths (m),
/// by particle index.
#[derive(Clone, Copy, Debug)]
pub struct Sources<'a> {
    pub pos: &'a [Vector3<f64>],
    pub mass: &'a [f64],
    pub h: &'a [f64],
}

impl Sources<'_> {
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }
}

/// The gravitational field at one particle.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Field {
    /// Acceleration (m/s²).
    pub acceleration: Vector3<f64>,
    /// Potential Φ (J/kg), negative.
    pub potential: f64,
}

/// Adds the field of a mass `m_b` at separation `x_ab` = x_a − x_b (squared length `r2`) with
/// pair smoothing length `h_ab` to `acc` and `pot`, in units of G.
#[inline]
pub(crate) fn add_pair(
    kernel: Kernel,
    x_ab: &Vector3<f64>,
    r2: f64,
    m_b: f64,
    h_ab: f64,
    acc: &mut Vector3<f64>,
    pot: &mut f64,
) {
    if r2 >= 4.0 * h_ab * h_ab {
        let inv_r = 1.0 / r2.sqrt();
        let m_inv_r = m_b * inv_r;
        *pot -= m_inv_r;
        *acc -= x_ab * (m_inv_r * inv_r * inv_r);
    } else {
        let inv_h = 1.0 / h_ab;
        let r = r2.sqrt();
        let q = r * inv_h;
        *pot += m_b * price_monaghan2007::potential_shape(kernel, q) * inv_h;
        if r > 0.0 {
            *acc -= x_ab * (m_b * price_monaghan2007::force_shape(kernel, q) * inv_h * inv_h / r);
        }
    }
}

/// The field at particle `a` by direct summation over every particle (including a itself, for
/// the potential), in index order.
pub fn direct_at(src: &Sources, kernel: Kernel, gravitational_constant: f64, a: usize) -> Field {
    let (xa, ha) = (src.pos[a], src.h[a]);
    let mut acc = Vector3::zeros();
    let mut pot = 0.0;
    for b in 0..src.len() {
        let x_ab = xa - src.pos[b];
        add_pair(kernel, &x_ab, x_ab.norm_squared(), src.mass[b], 0.5 * (ha + src.h[b]), &mut acc, &mut pot);
    }
    Field { acceleration: acc * gravitational_constant, potential: pot * gravitational_constant }
}

/// The field at every particle by direct summation, O(N²).
pub fn direct(src: &Sources, kernel: Kernel, gravitational_constant: f64) -> Vec<Field> {
    (0..src.len()).into_par_iter().map(|a| direct_at(src, kernel, gravitational_constant, a)).collect()
}

/// The field at every particle, by the summation `cfg` chooses.
pub fn field(src: &Sources, cfg: &SelfGravity, kernel: Kernel) -> Vec<Field> {
    match cfg.summation {
        Summation::Direct => direct(src, kernel, cfg.gravitational_constant),
        Summation::Tree => {
            Octree::build(src, cfg.opening_angle, cfg.leaf_size).field(kernel, cfg.gravitational_constant)
        }
    }
}

/// The acceleration at every particle, by the summation `cfg` chooses: [`field`]'s, without
/// the potential where the tree can skip it.
pub fn accelerations(src: &Sources, cfg: &SelfGravity, kernel: Kernel) -> Vec<Vector3<f64>> {
    match cfg.summation {
        Summation::Direct => {
            direct(src, kernel, cfg.gravitational_constant).into_iter().map(|f| f.acceleration).collect()
        }
        Summation::Tree => Octree::build(src, cfg.opening_angle, cfg.leaf_size)
            .accelerations(kernel, cfg.gravitational_constant),
    }
}

/// ½ Σ m Φ (J), summed in index order.
pub fn potential_energy(mass: &[f64], potential: &[f64]) -> f64 {
    0.5 * mass.iter().zip(potential).map(|(m, p)| m * p).sum::<f64>()
}
