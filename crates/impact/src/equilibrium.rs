//! Self-gravitating bodies in hydrostatic equilibrium at the start of a run.
//!
//! docs/physics.md ("Self-gravity"): self-gravitating bodies must start in equilibrium, either
//! from a hydrostatic profile P(r), ρ(r) from the EOS or from a damped relaxation. We use the
//! profile: it is deterministic, costs no simulated time, and needs no damping term in the
//! solver. A body started at its uncompressed density instead collapses under its own weight,
//! rings at its sound-crossing time and, with strength, cracks its surface in tension.
//!
//! For a sphere of layers (each a material with its EOS, at a fixed specific energy) the
//! profile solves hydrostatic balance with the enclosed mass,
//!
//!   dP/dr = −ρ(r) G M(r)/r²,  dM/dr = 4π r² ρ(r),  P(R) = 0,  P(r) = P_eos(ρ(r), u),
//!
//! by fixed-point iteration on a radial grid: with ρ(r) fixed, M(r) is integrated outwards
//! and P(r) inwards (by the midpoint rule), then ρ(r) is updated by inverting the EOS
//! at P(r). Compression is a small correction for rock and ice up to hundreds of km (0.4% at
//! the centre of a 300 km basalt body, where P_c ≈ 0.1 GPa against A = 26.7 GPa), so the
//! iteration converges in a few rounds.
//!
//! Particles then get ρ(r) at their own radius from their own material's EOS and mass
//! ρ(r) Δx³, so that each particle's SPH volume m/ρ stays the lattice cell Δx³ and the
//! discrete pressure gradient sees the profile's ∇P. The deviatoric stress starts at zero:
//! an isotropic pressure is an equilibrium for every rheology. Non-spherical bodies use the
//! profile of the sphere of equal volume along their normalised radius (exact for spheres,
//! an approximation for spheroids, whose true equilibrium needs strength or rotation).
//!
//! The profile is the continuum's equilibrium, not the particles': SPH's pressure gradient
//! is wrong by O(1) in the outermost kernel's depth (the kernel misses its outer half), so
//! the surface layer of a profile-built body drifts, at a speed that grows over several
//! sound-crossing times (~0.7 P_c/(ρ c) after two of them for a 9 Δx body). [`relax`] then
//! lets the body find its discrete equilibrium: a damped relaxation (docs/physics.md,
//! "Self-gravity"), with damage off, started from the profile so that only the surface has to move.

use nalgebra::Vector3;
use sph::symmetric::Symmetric;
use sph::{Eos, Fracture, Material, Particles, RunConfig, Simulation, SphError};
use thiserror::Error;

/// Grid cells of the radial profile over the whole radius: the midpoint rule's error in P is
/// O((R/n)²), ~1e-7 here, far below the SPH discretisation error.
const SHELLS: usize = 4000;
/// Cells of the thinnest layer at least.
const MIN_LAYER_CELLS: usize = 200;
/// Fixed-point rounds at most; each round multiplies the change of ρ by about the central
/// compression P_c/K (≤ 1e-2 for bodies below 1000 km), so 1e-13 needs a handful.
const MAX_ROUNDS: usize = 60;
/// Relative change of ρ at which the iteration stops.
const TOLERANCE: f64 = 1e-13;

/// One layer of a body, from the centre outwards.
#[derive(Clone, Copy, Debug)]
pub struct ProfileLayer<'a> {
    /// The layer's outer radius (m); the last one is the body's radius.
    pub outer_radius: f64,
    pub eos: &'a Eos,
    /// The layer's specific internal energy (J/kg).
    pub energy: f64,
}

/// Why a hydrostatic profile could not be found.
#[derive(Clone, Debug, Error, PartialEq)]
pub enum EquilibriumError {
    #[error("layer {layer}: a hydrostatic profile needs a material with a reference density ρ0")]
    NoReferenceDensity { layer: usize },
    #[error(
        "layer {layer}: the EOS reaches no density for the hydrostatic pressure {pressure:.4e} Pa \
         (the body is too large for this material to hold itself up)"
    )]
    NoDensity { layer: usize, pressure: f64 },
    #[error("layer radii must be positive and increasing outwards (layer {layer})")]
    BadRadii { layer: usize },
    #[error("the profile did not converge in {rounds} rounds (last relative change {change:.3e})")]
    NotConverged { rounds: usize, change: f64 },
}

/// The hydrostatic pressure and density of a layered sphere on a radial grid.
///
/// Each layer has its own uniform cells, so every layer boundary is a grid node and the
/// density is smooth inside every cell; the midpoint rule is then second order throughout.
#[derive(Clone, Debug)]
pub struct HydrostaticProfile {
    /// Node radii, 0 to R.
    nodes: Vec<f64>,
    /// P at the nodes.
    pressure: Vec<f64>,
    /// Enclosed mass at the nodes.
    mass: Vec<f64>,
}

impl HydrostaticProfile {
    /// Solves the profile for `layers` (centre outwards) with the gravitational constant `g`.
    pub fn solve(layers: &[ProfileLayer], g: f64) -> Result<Self, EquilibriumError> {
        let mut inner = 0.0;
        for (k, l) in layers.iter().enumerate() {
            if !(l.outer_radius.is_finite() && l.outer_radius > inner) {
                return Err(EquilibriumError::BadRadii { layer: k });
            }
            inner = l.outer_radius;
        }
        let radius = inner;
        let mut nodes = vec![0.0];
        let mut layer_of = Vec::new();
        let mut inner = 0.0;
        for (k, l) in layers.iter().enumerate() {
            let cells =
                ((SHELLS as f64 * (l.outer_radius - inner) / radius).ceil() as usize).max(MIN_LAYER_CELLS);
            for j in 1..=cells {
                nodes.push(if j == cells {
                    l.outer_radius
                } else {
                    inner + (l.outer_radius - inner) * j as f64 / cells as f64
                });
                layer_of.push(k);
            }
            inner = l.outer_radius;
        }
        let cells = layer_of.len();
        let mut density = Vec::with_capacity(cells);
        for &k in &layer_of {
            density.push(
                layers[k].eos.reference_density().ok_or(EquilibriumError::NoReferenceDensity { layer: k })?,
            );
        }
        let mut pressure = vec![0.0; cells + 1];
        let mut mass = vec![0.0; cells + 1];
        let mut change = f64::INFINITY;
        for _ in 0..MAX_ROUNDS {
            for i in 0..cells {
                let (r0, r1) = (nodes[i], nodes[i + 1]);
                mass[i + 1] =
                    mass[i] + 4.0 / 3.0 * std::f64::consts::PI * (r1.powi(3) - r0.powi(3)) * density[i];
            }
            pressure[cells] = 0.0;
            for i in (0..cells).rev() {
                let (r0, r1) = (nodes[i], nodes[i + 1]);
                let mid = 0.5 * (r0 + r1);
                let enclosed =
                    mass[i] + 4.0 / 3.0 * std::f64::consts::PI * (mid.powi(3) - r0.powi(3)) * density[i];
                pressure[i] = pressure[i + 1] + density[i] * g * enclosed / (mid * mid) * (r1 - r0);
            }
            change = 0.0;
            for i in 0..cells {
                let l = &layers[layer_of[i]];
                let p = 0.5 * (pressure[i] + pressure[i + 1]);
                let rho = density_at_pressure(l.eos, p, l.energy)
                    .ok_or(EquilibriumError::NoDensity { layer: layer_of[i], pressure: p })?;
                change = f64::max(change, ((rho - density[i]) / rho).abs());
                density[i] = rho;
            }
            if change < TOLERANCE {
                for i in 0..cells {
                    let (r0, r1) = (nodes[i], nodes[i + 1]);
                    mass[i + 1] =
                        mass[i] + 4.0 / 3.0 * std::f64::consts::PI * (r1.powi(3) - r0.powi(3)) * density[i];
                }
                return Ok(Self { nodes, pressure, mass });
            }
        }
        Err(EquilibriumError::NotConverged { rounds: MAX_ROUNDS, change })
    }

    /// The body's outer radius (m).
    pub fn radius(&self) -> f64 {
        *self.nodes.last().expect("a profile has nodes")
    }

    /// P(r) (Pa), linear between grid nodes; 0 at and beyond the surface.
    pub fn pressure_at(&self, r: f64) -> f64 {
        if r >= self.radius() {
            return 0.0;
        }
        let r = r.max(0.0);
        let i = self.nodes.partition_point(|&x| x <= r).saturating_sub(1);
        let f = (r - self.nodes[i]) / (self.nodes[i + 1] - self.nodes[i]);
        self.pressure[i] * (1.0 - f) + self.pressure[i + 1] * f
    }

    /// The central pressure (Pa).
    pub fn central_pressure(&self) -> f64 {
        self.pressure[0]
    }

    /// The mass of the profile (kg).
    pub fn mass(&self) -> f64 {
        *self.mass.last().expect("a profile has nodes")
    }
}

/// How long a body relaxes and how hard it is damped, in units of its sound-crossing time
/// t_c = 2R/c (R its largest semi-axis, c its fastest longitudinal sound speed).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Relaxation {
    /// The relaxation runs for this many t_c.
    pub duration: f64,
    /// Velocities decay as exp(−t/τ) with τ this many t_c: short against the drift, so the
    /// surface creeps into balance instead of overshooting, and long against a step.
    pub damping_time: f64,
}

impl Default for Relaxation {
    /// Three crossing times at τ = t_c/4: twelve e-foldings of any motion, and time for the
    /// surface to settle (the lone-body test in `tests/equilibrium.rs` measures the result).
    fn default() -> Self {
        Self { duration: 3.0, damping_time: 0.25 }
    }
}

/// A body after relaxation: per particle, in the order of the input's ids.
#[derive(Clone, Debug)]
pub struct Relaxed {
    pub pos: Vec<Vector3<f64>>,
    pub density: Vec<f64>,
    pub energy: Vec<f64>,
    pub h: Vec<f64>,
    pub stress: Vec<Symmetric>,
    /// Steps taken.
    pub steps: u64,
    /// The largest particle speed at the end, before velocities are zeroed (m/s).
    pub final_max_speed: f64,
}

/// Relaxes one body at rest (velocities zero, centred anywhere) under `config` (with its
/// self-gravity) for `crossing_time` × `settings`: each step is followed by v ← v e^(−dt/τ).
/// Fracture is off throughout (damage off, as docs/physics.md says), and the result keeps no
/// velocity: the body then starts the run at rest in its discrete equilibrium. `stop` is
/// asked before every step; when it answers true the relaxation ends with `Ok(None)` (a job
/// cancelled while its bodies are being built stops within a step, as it does in the run).
pub fn relax(
    particles: Particles,
    materials: &[Material],
    config: &RunConfig,
    crossing_time: f64,
    settings: Relaxation,
    stop: &dyn Fn() -> bool,
) -> Result<Option<Relaxed>, SphError> {
    let materials: Vec<Material> =
        materials.iter().map(|m| Material { fracture: Fracture::None, ..m.clone() }).collect();
    let mut sim = Simulation::new(particles, materials, config.clone(), sph::Domain::open())?;
    let end = settings.duration * crossing_time;
    let tau = settings.damping_time * crossing_time;
    while sim.time() < end {
        if stop() {
            return Ok(None);
        }
        let step = sim.step(end - sim.time())?;
        let decay = (-step.dt / tau).exp();
        for v in &mut sim.particles_mut().vel {
            *v *= decay;
        }
    }
    let p = sim.particles();
    let mut order: Vec<usize> = (0..p.len()).collect();
    order.sort_unstable_by_key(|&a| p.id[a]);
    Ok(Some(Relaxed {
        pos: order.iter().map(|&a| p.pos[a]).collect(),
        density: order.iter().map(|&a| p.density[a]).collect(),
        energy: order.iter().map(|&a| p.energy[a]).collect(),
        h: order.iter().map(|&a| p.h[a]).collect(),
        stress: order.iter().map(|&a| p.stress[a]).collect(),
        steps: sim.steps(),
        final_max_speed: p.vel.iter().map(|v| v.norm()).fold(0.0, f64::max),
    }))
}

/// The fastest longitudinal sound speed sqrt((K + 4μ/3)/ρ0) of `materials` (bulk speed for
/// fluids), for the crossing time of a relaxation.
pub fn longitudinal_speed(materials: &[&Material]) -> Option<f64> {
    materials
        .iter()
        .filter_map(|m| {
            let (k, rho0) = (m.eos.bulk_modulus()?, m.eos.reference_density()?);
            Some(((k + 4.0 / 3.0 * m.rheology.shear_modulus(0.0)) / rho0).sqrt())
        })
        .reduce(f64::max)
}

/// The density at which `eos` gives `pressure` at specific energy `energy`, by bisection on
/// [ρ0/2, 100 ρ0] (the pressure rises with density in every EOS here); `None` where the
/// pressure lies outside that range.
pub fn density_at_pressure(eos: &Eos, pressure: f64, energy: f64) -> Option<f64> {
    let rho0 = eos.reference_density()?;
    let p = |rho: f64| eos.pressure_sound_speed_from_density_energy(rho, energy).pressure;
    let (mut lo, mut hi) = (0.5 * rho0, 100.0 * rho0);
    if p(lo) > pressure || p(hi) < pressure {
        return None;
    }
    if p(rho0) == pressure {
        return Some(rho0);
    }
    // 80 halvings take the bracket below 1e-22 of ρ0: to the last bit.
    for _ in 0..80 {
        let mid = 0.5 * (lo + hi);
        if p(mid) < pressure {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some(0.5 * (lo + hi))
}

#[cfg(test)]
mod tests {
    use super::*;
    use sph::eos::Murnaghan;

    /// An incompressible uniform sphere has P(r) = (2π/3) G ρ² (R² − r²) (e.g. Chandrasekhar
    /// 1939; from dP/dr = −ρ G (4π/3) ρ r). A Murnaghan solid with K = 1e20 Pa is
    /// incompressible to 1e-9 at these pressures.
    #[test]
    fn incompressible_sphere_has_the_analytic_profile() {
        let eos = Eos::Murnaghan(Murnaghan { rho0: 3000.0, k0: 1e20, n: 4.0 });
        let (g, radius) = (6.674e-11, 1.0e5);
        let layers = [ProfileLayer { outer_radius: radius, eos: &eos, energy: 0.0 }];
        let profile = HydrostaticProfile::solve(&layers, g).unwrap();
        let rho = 3000.0;
        for r in [0.0, 0.3e5, 0.77e5, 0.999e5] {
            let exact = 2.0 * std::f64::consts::PI / 3.0 * g * rho * rho * (radius * radius - r * r);
            let got = profile.pressure_at(r);
            assert!((got - exact).abs() <= 1e-6 * exact, "r = {r}: {got} against {exact}");
        }
        let mass = 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3) * rho;
        assert!((profile.mass() - mass).abs() <= 1e-6 * mass);
    }

    /// A core twice as dense as its mantle: inside the mantle P follows from the total mass
    /// above; at the core boundary r_c the mantle's weight is
    /// P(r_c) = ∫_{r_c}^{R} ρ_m G M(r)/r² dr with M(r) = (4π/3)(ρ_c r_c³ + ρ_m (r³ − r_c³)),
    /// which integrates to (4π/3) G ρ_m [(ρ_c − ρ_m) r_c³ (1/r_c − 1/R) + ρ_m (R² − r_c²)/2].
    #[test]
    fn two_layer_sphere_matches_the_closed_form_at_the_boundary() {
        let core = Eos::Murnaghan(Murnaghan { rho0: 4000.0, k0: 1e20, n: 4.0 });
        let mantle = Eos::Murnaghan(Murnaghan { rho0: 2000.0, k0: 1e20, n: 4.0 });
        let (g, rc, radius) = (6.674e-11, 4.0e4, 1.0e5);
        let layers = [
            ProfileLayer { outer_radius: rc, eos: &core, energy: 0.0 },
            ProfileLayer { outer_radius: radius, eos: &mantle, energy: 0.0 },
        ];
        let profile = HydrostaticProfile::solve(&layers, g).unwrap();
        let (rho_c, rho_m) = (4000.0, 2000.0);
        let exact = 4.0 * std::f64::consts::PI / 3.0
            * g
            * rho_m
            * ((rho_c - rho_m) * rc.powi(3) * (1.0 / rc - 1.0 / radius)
                + rho_m * (radius * radius - rc * rc) / 2.0);
        let got = profile.pressure_at(rc);
        assert!((got - exact).abs() <= 1e-5 * exact, "{got} against {exact}");
    }

    #[test]
    fn density_inverts_the_eos() {
        let eos = Eos::Murnaghan(Murnaghan { rho0: 2700.0, k0: 2.67e10, n: 4.0 });
        for p in [0.0, 1e6, 1e8, 3e9] {
            let rho = density_at_pressure(&eos, p, 0.0).unwrap();
            let back = eos.pressure_sound_speed_from_density_energy(rho, 0.0).pressure;
            assert!((back - p).abs() <= 1e-9 * p.max(1.0), "{p}: {back}");
        }
    }
}
