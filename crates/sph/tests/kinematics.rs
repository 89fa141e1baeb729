//! Kinematic checks of the velocity gradient and the Jaumann stress rate, with the
//! velocity field prescribed (no momentum update).

mod common;

use nalgebra::{Matrix3, Rotation3, Vector3};
use sph::{Domain, Particles, RunConfig, Simulation};

fn basalt_sphere(radius: f64, dx: f64) -> Simulation {
    let m = common::elastic(common::basalt());
    let mut p = Particles::default();
    common::sphere(&mut p, Vector3::zeros(), radius, dx, &m, 0);
    Simulation::new(p, vec![m], RunConfig::default(), Domain::open()).unwrap()
}

/// With the linear-consistency correction, ∇v of a linear field v = v₀ + L x is exact to
/// rounding at every particle, the free surface included (Randles & Libersky 1996): the
/// correction makes Σ V_b (x_b − x_a) ⊗ ∇W C = I by construction. Rounding: sums of ~50
/// terms of size |L| with cancellation, so 1e-11 |L| is generous and still 5 orders below
/// the uncorrected surface error.
#[test]
fn linear_velocity_field_gradient_is_exact_with_correction() {
    let mut sim = basalt_sphere(1.0, 0.2);
    let l = Matrix3::new(0.3, -1.2, 0.5, 2.0, 0.1, -0.7, 0.4, 0.9, -0.6);
    let v0 = Vector3::new(3.0, -1.0, 2.0);
    let p = sim.particles_mut();
    for i in 0..p.len() {
        p.vel[i] = v0 + l * p.pos[i];
    }
    let rates = sim.rates().unwrap();
    for (a, r) in rates.particle.iter().enumerate() {
        assert!(r.corrected, "particle {a} with {} neighbours fell back to C = I", r.neighbours);
        let err = (rates.velocity_gradient[a] - l).abs().max();
        assert!(err < 1e-11 * l.abs().max(), "particle {a}: |∇v − L| = {err}");
    }
    let off = sim_without_correction(&sim);
    let rates = off.rates().unwrap();
    let surface_error = rates.velocity_gradient.iter().map(|g| (g - l).abs().max()).fold(0.0, f64::max);
    assert!(
        surface_error > 0.05 * l.abs().max(),
        "without the correction the surface error must show ({surface_error})"
    );
}

fn sim_without_correction(sim: &Simulation) -> Simulation {
    let config = RunConfig { velocity_gradient_correction: false, ..RunConfig::default() };
    Simulation::new(sim.particles().clone(), sim.materials().to_vec(), config, Domain::open()).unwrap()
}

/// Rigid rotation v = ω ẑ × x, positions advanced exactly, S advanced by Heun's method
/// with the solver's stress rate. After a 45° turn S must equal Q S₀ Qᵀ; for
/// S₀ = diag(s, −s, 0) that is S_xy = +s (docs/physics.md's sign check). The components of
/// Q S Qᵀ turn at twice the material's rate, so Heun's phase error is (2ω dt)³/6 per step,
/// (π/3)(ω dt)² over the 45° turn: 1.05e-6 at ω dt = 1e-3, 2.6e-7 at the 5e-4 used here,
/// inside the 1e-6 bound.
#[test]
fn jaumann_rate_rotates_stress_with_the_material() {
    let mut sim = basalt_sphere(0.8, 0.2);
    let omega = 50.0;
    let steps = 1571;
    let angle = std::f64::consts::FRAC_PI_4;
    let dt = angle / omega / steps as f64;
    assert!(omega * dt <= 1e-3);
    let s = 1e7;
    let s0 = Matrix3::from_diagonal(&Vector3::new(s, -s, 0.0));
    let field = |x: &Vector3<f64>| Vector3::z().cross(x) * omega;
    let set_kinematics = |p: &mut Particles, x0: &[Vector3<f64>], turned: f64| {
        let q = Rotation3::from_axis_angle(&Vector3::z_axis(), turned);
        for ((x, v), x_start) in p.pos.iter_mut().zip(p.vel.iter_mut()).zip(x0) {
            *x = q * x_start;
            *v = field(x);
        }
    };
    let x0 = sim.particles().pos.clone();
    {
        let p = sim.particles_mut();
        set_kinematics(p, &x0, 0.0);
        p.stress.iter_mut().for_each(|st| *st = sph::symmetric::Symmetric::from_upper(&s0));
    }
    for n in 0..steps {
        let s_n = sim.particles().stress.clone();
        let r0 = sim.rates().unwrap();
        {
            let p = sim.particles_mut();
            set_kinematics(p, &x0, omega * dt * (n + 1) as f64);
            for ((st, s_start), r) in p.stress.iter_mut().zip(&s_n).zip(&r0.particle) {
                *st = *s_start + r.dstress * dt;
            }
        }
        let r1 = sim.rates().unwrap();
        let p = sim.particles_mut();
        for (((st, s_start), a), b) in p.stress.iter_mut().zip(&s_n).zip(&r0.particle).zip(&r1.particle) {
            *st = *s_start + (a.dstress + b.dstress) * (0.5 * dt);
        }
    }
    let q = Rotation3::from_axis_angle(&Vector3::z_axis(), angle);
    let expected = q.matrix() * s0 * q.matrix().transpose();
    assert!((expected[(0, 1)] - s).abs() < 1e-9 * s, "Q S₀ Qᵀ has S_xy = +s");
    for (i, st) in sim.particles().stress.iter().enumerate() {
        let err = (st.to_matrix() - expected).abs().max() / s;
        assert!(err < 1e-6, "particle {i}: relative error {err}, S = {:?}", st);
    }
}
