//! Particle lattices: the simple cubic lattice the seed's particle counts come from
//! (docs/physics.md, "The seed's scenarios": N ρ0 Δx³ per particle).

use crate::particles::{ParticleInit, Particles};
use nalgebra::Vector3;

/// Points of the simple cubic lattice of spacing `dx` with cell centres at
/// `lo + (i + ½) dx`, inside the box [lo, hi) and accepted by `inside`, in x-fastest order.
pub fn cubic_points(
    lo: Vector3<f64>,
    hi: Vector3<f64>,
    dx: f64,
    inside: impl Fn(&Vector3<f64>) -> bool,
) -> Vec<Vector3<f64>> {
    let n: Vec<usize> = (0..3).map(|k| (((hi[k] - lo[k]) / dx).round().max(0.0)) as usize).collect();
    let mut out = Vec::new();
    for k in 0..n[2] {
        for j in 0..n[1] {
            for i in 0..n[0] {
                let x = lo + Vector3::new(i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5) * dx;
                if inside(&x) {
                    out.push(x);
                }
            }
        }
    }
    out
}

/// Lattice points within a sphere of `radius` about `centre`, on a lattice whose nodes are
/// symmetric about the centre (no node at the centre for an even count across).
pub fn sphere_points(centre: Vector3<f64>, radius: f64, dx: f64) -> Vec<Vector3<f64>> {
    let cells = (2.0 * radius / dx).ceil() + 2.0;
    let half = Vector3::repeat(0.5 * cells * dx);
    cubic_points(centre - half, centre + half, dx, |x| (x - centre).norm_squared() <= radius * radius)
}

/// What every particle of a uniform block shares.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Uniform {
    /// Lattice spacing Δx (m); each particle gets mass ρ Δx³.
    pub dx: f64,
    /// h/Δx (1.2 for the cubic spline, docs/physics.md).
    pub h_over_dx: f64,
    pub density: f64,
    pub energy: f64,
    pub velocity: Vector3<f64>,
    pub material: u16,
    pub body: u32,
}

impl Uniform {
    /// Unstressed material 0 of body 0 at rest with u = 0 and h = 1.2 Δx (the cubic spline's
    /// ratio, docs/physics.md): the set-up of most single-body tests.
    pub fn at_rest(dx: f64, density: f64) -> Self {
        Self { dx, h_over_dx: 1.2, density, energy: 0.0, velocity: Vector3::zeros(), material: 0, body: 0 }
    }
}

/// Appends one particle per point, with mass ρ Δx³ and h = (h/Δx) Δx.
pub fn push_uniform(p: &mut Particles, points: &[Vector3<f64>], u: &Uniform) {
    p.reserve_exact(points.len());
    for x in points {
        p.push(ParticleInit {
            pos: *x,
            vel: u.velocity,
            mass: u.density * u.dx.powi(3),
            density: u.density,
            energy: u.energy,
            h: u.h_over_dx * u.dx,
            material: u.material,
            body: u.body,
        });
    }
}

/// Points of a hexagonal close-packed lattice filling the box [lo, hi) and accepted by
/// `inside`, with the same volume per particle as a simple cubic lattice of spacing `dx`
/// (nearest-neighbour distance a = 2^(1/6) dx, since HCP has a³/√2 per site), so that the
/// particle mass stays ρ Δx³.
pub fn hcp_points(
    lo: Vector3<f64>,
    hi: Vector3<f64>,
    dx: f64,
    inside: impl Fn(&Vector3<f64>) -> bool,
) -> Vec<Vector3<f64>> {
    let a = 2f64.powf(1.0 / 6.0) * dx;
    let row = a * 3f64.sqrt() / 2.0;
    let layer = a * (2.0f64 / 3.0).sqrt();
    let count = |k: usize, step: f64| ((hi[k] - lo[k]) / step).ceil() as usize + 1;
    let (nx, ny, nz) = (count(0, a), count(1, row), count(2, layer));
    let mut out = Vec::new();
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let shift_x = if (j + k) % 2 == 1 { 0.5 * a } else { 0.0 };
                let shift_y = if k % 2 == 1 { row / 3.0 } else { 0.0 };
                let x = lo + Vector3::new(i as f64 * a + shift_x, j as f64 * row + shift_y, k as f64 * layer);
                if x.iter().zip(hi.iter()).all(|(c, h)| c < h) && inside(&x) {
                    out.push(x);
                }
            }
        }
    }
    out
}
