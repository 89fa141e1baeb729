//! von Mises yielding and thermal softening inside full solver steps.

mod common;

use nalgebra::{Matrix3, Vector3};
use sph::rheology::von_mises::equivalent_stress;
use sph::{Domain, Particles, RunConfig, Simulation};

fn sheared_block(energy: f64) -> Simulation {
    let basalt = common::basalt();
    let mut p = Particles::default();
    common::sphere(&mut p, Vector3::zeros(), 0.5, 0.1, &basalt, 0);
    // Simple shear v_x = γ̇ y at γ̇ = 2e4 /s: S_xy grows at μ γ̇ = 4.5e14 Pa/s and reaches
    // the yield value Y/√3 = 2.0e9 Pa after ~4.5 µs, a few Courant steps.
    for i in 0..p.len() {
        p.vel[i] = Vector3::new(2e4 * p.pos[i].y, 0.0, 0.0);
        p.energy[i] = energy;
    }
    Simulation::new(p, vec![basalt], RunConfig::default(), Domain::open()).unwrap()
}

/// After every step sqrt(3/2 S:S) ≤ Y (radial return: to rounding, 1e-12), and the
/// shear is strong enough that material does reach Y, so the bound is exercised.
#[test]
fn stress_stays_on_or_inside_the_yield_surface() {
    let mut sim = sheared_block(0.0);
    let y = sim.materials()[0].rheology.yield_stress(0.0).unwrap();
    let mut reached = false;
    let mut steps_after = 0;
    while steps_after < 10 && sim.steps() < 300 {
        steps_after += reached as u32;
        sim.step(f64::INFINITY).unwrap();
        let p = sim.particles();
        for (i, s) in p.stress.iter().enumerate() {
            let y_i = sim.materials()[0].rheology.yield_stress(p.energy[i]).unwrap();
            let eq = equivalent_stress(&s.to_matrix());
            assert!(eq <= y_i * (1.0 + 1e-12), "particle {i}: {eq} > Y = {y_i}");
            reached |= eq >= y_i * (1.0 - 1e-9);
        }
    }
    assert!(reached, "the shear never reached Y = {y}: the test does not exercise yielding");
}

/// Below yield the return is the identity: a tiny elastic shear gives the same stress with
/// and without a yield limit.
#[test]
fn below_yield_stress_is_untouched() {
    let basalt = common::basalt();
    let mut plastic = sheared_block(0.0);
    let mut elastic = Simulation::new(
        plastic.particles().clone(),
        vec![common::elastic(basalt)],
        RunConfig::default(),
        Domain::open(),
    )
    .unwrap();
    // The same fixed dt for both (the rate limits differ between the two rheologies).
    for sim in [&mut plastic, &mut elastic] {
        sim.particles_mut().vel.iter_mut().for_each(|v| *v *= 1e-3);
        sim.step(1e-9).unwrap();
    }
    assert_eq!(plastic.particles().stress, elastic.particles().stress);
}

/// Molten material (u ≥ u_melt) carries no deviatoric stress (docs/physics.md: μ ← 0).
#[test]
fn molten_material_has_no_shear_stress() {
    let u_melt = match common::basalt().rheology {
        sph::Rheology::VonMises { melt_energy: Some(u), .. } => u,
        other => panic!("basalt should be von Mises with a melt energy, got {other:?}"),
    };
    let mut sim = sheared_block(1.01 * u_melt);
    sim.step(f64::INFINITY).unwrap();
    assert!(sim.particles().stress.iter().all(|s| s.0.iter().all(|&x| x == 0.0)));
}

/// The library's basalt with its Collins et al. (2004) rheology set (`materials/basalt.toml`,
/// `[rheology_sets.collins2004]`), as a scenario's `rheology = "collins2004"` picks it.
fn collins_basalt() -> sph::Material {
    let m = common::material_with_rheology("basalt", Some("collins2004"));
    assert!(matches!(m.rheology, sph::Rheology::Collins2004 { .. }), "the set's rheology is read");
    m
}

/// Collins et al. (2004) through the rheology, given the state: a fully damaged particle
/// under hydrostatic compression P carries deviatoric stress up to μ_d P and no more; an
/// intact one below Y_i(P) is untouched, above it is returned to Y_i(P); damaged material
/// in tension carries none. The pressure is the EOS's at the particle's density (bisection to
/// 1e-12 of P), the return radial, so each check is to 1e-9.
#[test]
fn the_pressure_dependent_yield_limits_by_pressure_and_damage() {
    let m = collins_basalt();
    let sph::Rheology::Collins2004 { strength, .. } = m.rheology else { unreachable!() };
    let rho0 = m.eos.reference_density().unwrap();
    let target = 100e6;
    let density = common::density_at_pressure(&m.eos, target, rho0, 1.1 * rho0);
    let state =
        |damage: f64, density: f64| sph::rheology::YieldState { eos: &m.eos, density, energy: 0.0, damage };
    let p = state(0.0, density).pressure();
    assert!((p / target - 1.0).abs() < 1e-9);
    let shear = |y: f64| Matrix3::new(0.0, y / 3f64.sqrt(), 0.0, y / 3f64.sqrt(), 0.0, 0.0, 0.0, 0.0, 0.0);
    let mode = sph::rheology::VonMisesReturn::Radial;
    let returned = |s: &Matrix3<f64>, d: f64, rho: f64| {
        equivalent_stress(&m.rheology.plastic_return(s, &state(d, rho), mode))
    };

    let y_d = 0.8 * p;
    let damaged = returned(&shear(5.0 * y_d), 1.0, density);
    assert!((damaged / y_d - 1.0).abs() < 1e-9, "damaged under P carries {damaged} Pa, μ_d P = {y_d} Pa");
    let y_i = strength.intact(p);
    assert!(y_i > 2.5 * y_d, "intact rock is the stronger: {y_i} Pa");
    let below = shear(0.9 * y_i);
    assert_eq!(m.rheology.plastic_return(&below, &state(0.0, density), mode), below, "below Y_i untouched");
    let intact = returned(&shear(2.0 * y_i), 0.0, density);
    assert!((intact / y_i - 1.0).abs() < 1e-9, "intact returned to {intact} Pa, Y_i(P) = {y_i} Pa");
    let half = returned(&shear(2.0 * y_i), 0.5, density);
    assert!((half / (0.5 * y_i + 0.5 * y_d) - 1.0).abs() < 1e-9, "D = 1/2 blends the two: {half} Pa");
    let tension = returned(&shear(y_d), 1.0, 0.999 * rho0);
    assert_eq!(tension, 0.0, "fully damaged rock in tension carries no shear");
}
