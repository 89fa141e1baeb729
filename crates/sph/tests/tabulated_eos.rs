//! A tabulated EOS through the capability interface: a small table of the ideal gas
//! P = (γ − 1) ρ u, which is bilinear in (ρ, u), so that the table's bilinear interpolation
//! reproduces it exactly and its sound speed, c² = ∂P/∂ρ + (P/ρ²) ∂P/∂u of the interpolant,
//! is the gas's γ (γ − 1) u. What is compared is therefore the analytic value to rounding
//! (1e-13 relative: a handful of operations on values of order one), at states off the
//! table's nodes, beyond its edges, through `Eos` and in a run of the solver.

use nalgebra::Vector3;
use sph::eos::{IdealGas, Tabulated};
use sph::lattice::{cubic_points, push_uniform, Uniform};
use sph::{Domain, Eos, Fracture, Material, Particles, Rheology, RunConfig, Simulation};

const GAMMA: f64 = 1.4;

fn table() -> Tabulated {
    let density = vec![0.05, 0.1, 0.3, 1.0, 2.5];
    let energy = vec![0.5, 1.0, 2.0, 4.0];
    let pressure = density.iter().map(|&r| energy.iter().map(|&u| (GAMMA - 1.0) * r * u).collect()).collect();
    Tabulated { density, energy, pressure, rho0: None, tension_floor: None }
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-13 * b.abs().max(1e-300)
}

#[test]
fn a_table_of_the_ideal_gas_gives_its_pressure_and_sound_speed() {
    let tabulated = Eos::Tabulated(table());
    let gas = Eos::IdealGas(IdealGas { gamma: GAMMA });
    // Inside cells, on nodes, and beyond every edge (the edge cells continue linearly).
    for rho in [0.05, 0.07, 0.2, 0.31, 1.0, 1.7, 2.5, 0.02, 4.0] {
        for u in [0.5, 0.8, 1.0, 1.9, 3.3, 4.0, 0.2, 6.0] {
            let t = tabulated.pressure_sound_speed_from_density_energy(rho, u);
            let g = gas.pressure_sound_speed_from_density_energy(rho, u);
            assert!(close(t.pressure, g.pressure), "ρ = {rho}, u = {u}: P {} vs {}", t.pressure, g.pressure);
            assert!(
                close(t.sound_speed, g.sound_speed),
                "ρ = {rho}, u = {u}: c {} vs {}",
                t.sound_speed,
                g.sound_speed
            );
        }
    }
    // The range evaluation the solver uses agrees with the single-state one.
    let (rho, u) = (vec![0.08, 0.9, 2.2], vec![0.7, 2.5, 3.9]);
    let (mut p, mut c) = (vec![0.0; 3], vec![0.0; 3]);
    tabulated.evaluate_range(&rho, &u, &mut p, &mut c);
    for k in 0..3 {
        assert!(close(p[k], (GAMMA - 1.0) * rho[k] * u[k]));
        assert!(close(c[k], (GAMMA * (GAMMA - 1.0) * u[k]).sqrt()));
    }
}

#[test]
fn the_capabilities_answer_for_a_table() {
    let eos = Eos::Tabulated(table());
    assert_eq!(eos.reference_density(), None, "a gas table has no ρ0");
    assert_eq!(eos.bulk_modulus(), None);
    assert_eq!(eos.vaporisation_energies(), None);
    assert_eq!(eos.region(1.0, 1.0), None);
    assert_eq!(eos.model(), "tabulated");
    // A denser variant: the same pressure at twice the density.
    let mut dense = eos.clone();
    dense.scale_density(2.0);
    let a = eos.pressure_sound_speed_from_density_energy(0.4, 1.5).pressure;
    let b = dense.pressure_sound_speed_from_density_energy(0.8, 1.5).pressure;
    assert!(close(a, b), "{a} vs {b}");
    // Without tension: negative table pressures are floored at zero.
    let mut solid = table();
    solid.rho0 = Some(1.0);
    solid.pressure =
        solid.density.iter().map(|&r| solid.energy.iter().map(|_| 10.0 * (r - 1.0)).collect()).collect();
    let solid = Eos::Tabulated(solid);
    assert!(close(solid.bulk_modulus().unwrap(), 10.0), "K = ρ0 dP/dρ = 10");
    assert!(solid.pressure_sound_speed_from_density_energy(0.5, 1.0).pressure < 0.0);
    let strengthless = solid.without_tension().unwrap();
    assert_eq!(strengthless.pressure_sound_speed_from_density_energy(0.5, 1.0).pressure, 0.0);
    assert!(close(strengthless.pressure_sound_speed_from_density_energy(2.0, 1.0).pressure, 10.0));
}

#[test]
fn a_bad_table_is_refused_by_field() {
    let material = |eos: Tabulated| Material {
        name: "table".into(),
        eos: Eos::Tabulated(eos),
        rheology: Rheology::Fluid,
        fracture: Fracture::None,
    };
    let mut t = table();
    t.density.swap(0, 1);
    assert_eq!(material(t).validate().unwrap_err().field(), "eos.density");
    let mut t = table();
    t.energy.truncate(1);
    assert_eq!(material(t).validate().unwrap_err().field(), "eos.energy");
    let mut t = table();
    t.pressure[2].pop();
    assert_eq!(material(t).validate().unwrap_err().field(), "eos.pressure");
    assert_eq!(material(table()).validate(), Ok(()));
}

/// The solver through the interface: a compressed blob of gas expanding, once with the ideal
/// gas and once with its table, agrees to rounding after 30 steps (the two differ only in
/// how P and c are computed, by a few ulps).
#[test]
fn a_run_with_the_table_follows_the_run_with_the_gas() {
    let run = |eos: Eos| {
        let mut p = Particles::default();
        let dx = 0.1;
        let points = cubic_points(Vector3::repeat(-0.5), Vector3::repeat(0.5), dx, |_| true);
        let uniform = Uniform {
            dx,
            h_over_dx: 1.2,
            density: 1.0,
            energy: 2.0,
            velocity: Vector3::zeros(),
            material: 0,
            body: 0,
        };
        push_uniform(&mut p, &points, &uniform);
        for (u, x) in p.energy.iter_mut().zip(&p.pos) {
            *u = 1.0 + 2.0 * (-x.norm_squared() / 0.05).exp();
        }
        let material =
            Material { name: "gas".into(), eos, rheology: Rheology::Fluid, fracture: Fracture::None };
        let mut sim = Simulation::new(p, vec![material], RunConfig::default(), Domain::open()).unwrap();
        for _ in 0..30 {
            sim.step(f64::INFINITY).unwrap();
        }
        sim
    };
    let gas = run(Eos::IdealGas(IdealGas { gamma: GAMMA }));
    let tab = run(Eos::Tabulated(table()));
    assert!(gas.time() > 0.0 && (gas.time() - tab.time()).abs() <= 1e-10 * gas.time());
    let (a, b) = (gas.particles(), tab.particles());
    let mut moved: f64 = 0.0;
    for i in 0..a.len() {
        assert!((a.density[i] - b.density[i]).abs() <= 1e-10 * a.density[i], "particle {i}");
        assert!((a.energy[i] - b.energy[i]).abs() <= 1e-10 * a.energy[i], "particle {i}");
        assert!((a.vel[i] - b.vel[i]).norm() <= 1e-10 * (1.0 + a.vel[i].norm()), "particle {i}");
        moved = moved.max(a.vel[i].norm());
    }
    assert!(moved > 0.01, "the blob expands (largest speed {moved})");
}
