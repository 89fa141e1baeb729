//! A rigidly spinning elastic sphere: the Jaumann rate and the linear-consistency correction
//! of ∇v (docs/physics.md, "Equations") against the conservation of angular momentum.
//!
//! The momentum equation's pair forces are antisymmetric but, once S ≠ 0, not central, so
//! SPH with strength conserves linear momentum to rounding but angular momentum only to
//! discretisation error. Rigid rotation is where that error shows: the exact solution has
//! no strain rate beyond the slow centrifugal stretch, but the uncorrected SPH gradient of
//! v = ω ẑ × x, Ω M, is not antisymmetric near the surface, where the kernel-moment matrix
//! M is not isotropic (in the bulk M = 0.98 I, a mere 2% error in the rotation rate), so it
//! reads a spurious strain rate, builds a spurious S and a torque. With the correction a
//! linear velocity field's gradient is exact.
//!
//! Set-up: basalt (Tillotson EOS, elastic, no yield, so the test is about elasticity and
//! rotation, not plasticity) on the simple cubic lattice inside a sphere of radius R = 8 Δx
//! (2176 particles), unstressed, at ρ0 and u = 0, spinning at ω = 0.06 c_L/R about z
//! (surface speed 0.06 c_L = 276 m/s), for one full turn T = 2π/ω (5100–5500 steps).
//!
//! Measured (and held, with margin, as regression bounds): over the turn |ΔL_z|/L_z reaches
//! 1.8e-4 with the correction, a steady drift. Without it the spurious surface stress takes
//! over: L_z falls by 60% in the first quarter turn and reaches −0.52 L_z(0) after half a
//! turn (|ΔL_z|/L_z = 1.52), while the total energy is kept to 1e-7: the spin is traded for
//! spurious elastic stress (the largest von Mises stress, printed, is GPa-level near the
//! surface against ~0.1 GPa with the correction) and back. This is the reason the correction
//! is on by default; the option is exercised here so that the figure is on record.

mod common;

use nalgebra::Vector3;
use sph::lattice::{push_uniform, sphere_points};
use sph::rheology::von_mises;
use sph::{Material, Particles, Rheology, RunConfig, Simulation};
use std::ops::ControlFlow;

/// Lattice spacing Δx (m).
const DX: f64 = 0.01;
/// Sphere radius in units of Δx.
const RADIUS: f64 = 8.0;
/// Surface speed as a fraction of the longitudinal sound speed (ω = 0.06 c_L/R).
const SPIN: f64 = 0.06;
/// |Σ m v(t) − Σ m v(0)| / Σ m|v|: the pair forces are exactly antisymmetric (docs/physics.md,
/// "Pairs"), so only rounding moves the total momentum: each step adds sums of ~60 pair
/// terms per particle with relative error ~1e-16, over ~5000 steps.
const MOMENTUM_TOLERANCE: f64 = 1e-12;
/// The largest distance of a particle from the centre of mass may grow by at most 3%. The
/// static centrifugal stretch is about ρ ω² R²/E = 0.06² ρ c_L²/E ≈ 0.4% (E = 53 GPa for
/// basalt), and a suddenly applied load at most doubles it; 3% is a few times that, while a
/// sphere that sheds particles or breaks up exceeds it at once.
const RADIUS_GROWTH_TOLERANCE: f64 = 0.03;
/// Regression bound on max |ΔL_z|/L_z over the turn with the correction: measured 1.84e-4,
/// held at 2.7× that.
const ANGULAR_MOMENTUM_BOUND_CORRECTED: f64 = 5e-4;
/// The same without the correction: measured 1.52, held at 2× that (it only guards against a
/// blow-up; see the module notes).
const ANGULAR_MOMENTUM_BOUND_UNCORRECTED: f64 = 3.0;

/// What one turn did.
struct Turn {
    /// max over the turn of |L_z(t) − L_z(0)| / L_z(0).
    max_dl: f64,
    /// (L_z(T) − L_z(0)) / L_z(0).
    final_dl: f64,
    /// max over the turn of |Σ m v(t) − Σ m v(0)| / Σ m|v|.
    max_dp: f64,
    /// max over the turn of the largest particle distance from the centre of mass, over its
    /// initial value.
    max_radius_ratio: f64,
    /// Total-energy change at T relative to the initial kinetic energy (printed only).
    final_de: f64,
    steps: u64,
}

fn largest_radius(p: &Particles) -> f64 {
    let m: f64 = p.mass.iter().sum();
    let com = p.pos.iter().zip(&p.mass).fold(Vector3::zeros(), |s, (x, &mi)| s + x * mi) / m;
    p.pos.iter().map(|x| (x - com).norm()).fold(0.0, f64::max)
}

fn spin_one_turn(velocity_gradient_correction: bool) -> Turn {
    let basalt = common::basalt();
    let yield_stress = basalt.rheology.yield_stress(0.0).unwrap();
    let mu = basalt.rheology.cold_shear_modulus();
    let k = basalt.eos.bulk_modulus().unwrap();
    let rho0 = basalt.eos.reference_density().unwrap();
    let material = Material { rheology: Rheology::Elastic { shear_modulus: mu }, ..basalt };
    let c_l = ((k + 4.0 * mu / 3.0) / rho0).sqrt();
    let radius = RADIUS * DX;
    let omega = SPIN * c_l / radius;
    let points = sphere_points(Vector3::zeros(), radius, DX);
    let mut p = Particles::default();
    push_uniform(&mut p, &points, &sph::lattice::Uniform::at_rest(DX, rho0));
    for (x, v) in p.pos.iter().zip(p.vel.iter_mut()) {
        *v = Vector3::z() * omega;
        *v = v.cross(x);
    }
    // The elastic variant of basalt has no yield stress, but the rate limit on S keeps the
    // stress scale of basalt, Y, rather than the elastic rheology's 0.01 μ.
    let defaults = RunConfig::default();
    let config = RunConfig {
        velocity_gradient_correction,
        stress_floor: defaults.stress_floor * yield_stress / material.rheology.stress_scale().unwrap(),
        ..defaults
    };
    let mut sim = Simulation::new(p, vec![material], config, Default::default()).unwrap();
    let d0 = sim.diagnostics();
    let r0 = largest_radius(sim.particles());
    let (l0, p0) = (d0.angular_momentum[2], Vector3::from(d0.momentum));
    let mut turn =
        Turn { max_dl: 0.0, final_dl: 0.0, max_dp: 0.0, max_radius_ratio: 1.0, final_de: 0.0, steps: 0 };
    let t_end = 2.0 * std::f64::consts::PI / omega;
    while sim.time() < t_end {
        sim.run(t_end, |_| ControlFlow::Break(())).unwrap();
        let d = sim.diagnostics();
        let dl = (d.angular_momentum[2] - l0) / l0;
        let dp = (Vector3::from(d.momentum) - p0).norm() / d.momentum_scale;
        turn.max_dl = turn.max_dl.max(dl.abs());
        turn.final_dl = dl;
        turn.max_dp = turn.max_dp.max(dp);
        turn.max_radius_ratio = turn.max_radius_ratio.max(largest_radius(sim.particles()) / r0);
        turn.final_de = (d.total_energy - d0.total_energy) / d0.kinetic_energy;
    }
    turn.steps = sim.steps();
    let p = sim.particles();
    let (s_max, at) = (0..p.len())
        .map(|a| (von_mises::equivalent_stress(&p.stress[a].to_matrix()), a))
        .fold((0.0, 0), |b, x| if x.0 > b.0 { x } else { b });
    eprintln!(
        "correction {}: largest von Mises stress at the end {:.3e} Pa, at r = {:.2} R \
         (centrifugal scale ρ ω² R² = {:.3e} Pa)",
        if velocity_gradient_correction { "on" } else { "off" },
        s_max,
        p.pos[at].norm() / radius,
        rho0 * (omega * radius).powi(2)
    );
    eprintln!(
        "correction {}: {} particles, {} steps; ΔL_z/L_z max {:.3e}, at the end {:+.3e}; \
         |ΔP|/Σm|v| max {:.2e}; largest radius max {:.4} of initial; ΔE/E_kin at the end {:+.2e}",
        if velocity_gradient_correction { "on" } else { "off" },
        sim.particles().len(),
        turn.steps,
        turn.max_dl,
        turn.final_dl,
        turn.max_dp,
        turn.max_radius_ratio,
        turn.final_de,
    );
    turn
}

fn check(velocity_gradient_correction: bool, bound: f64) {
    let turn = spin_one_turn(velocity_gradient_correction);
    assert!(turn.max_dp <= MOMENTUM_TOLERANCE, "linear momentum moved by {:e} of Σ m|v|", turn.max_dp);
    assert!(
        turn.max_radius_ratio <= 1.0 + RADIUS_GROWTH_TOLERANCE,
        "the sphere grew to {} of its radius",
        turn.max_radius_ratio
    );
    assert!(
        turn.max_dl <= bound,
        "max |ΔL_z|/L_z over the turn = {:e} exceeds the regression bound {bound:e}",
        turn.max_dl
    );
}

#[test]
fn spinning_sphere_keeps_angular_momentum_with_correction() {
    check(true, ANGULAR_MOMENTUM_BOUND_CORRECTED);
}

#[test]
fn spinning_sphere_angular_momentum_without_correction() {
    check(false, ANGULAR_MOMENTUM_BOUND_UNCORRECTED);
}
