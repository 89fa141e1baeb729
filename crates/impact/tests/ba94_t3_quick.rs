//! The quick T3 code test (3,000 target particles, to 10 µs): damage appears only in the
//! target and first near the contact point, the one-particle lucite bullet stays undamaged
//! and does not stick, mass is conserved exactly and momentum to rounding (to the coarse
//! step's truncation error where the fracturing region took local time steps).

use impact::scenario::Scenario;
use sph::Simulation;
use std::path::PathBuf;

#[test]
fn t3_quick_damage_pattern_and_conservation() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/ba94_t3_quick.toml");
    let ic = Scenario::load(&path).unwrap().build("ba94_t3_quick").unwrap();
    let contact = ic.contact_point.unwrap();
    let mut sim = Simulation::new(ic.particles.clone(), ic.materials.clone(), ic.config.clone(), ic.domain)
        .unwrap()
        .with_start_time(ic.start_time);
    let d0 = sim.diagnostics();
    let mut first_damage: Option<f64> = None;
    let mut substepped = 0;
    while sim.time() < ic.end_time {
        if sim.step(ic.end_time - sim.time()).unwrap().substeps > 1 {
            substepped += 1;
        }
        let p = sim.particles();
        if first_damage.is_none() {
            let damaged: Vec<usize> = (0..p.len()).filter(|&a| p.damage_cbrt[a] > 0.0).collect();
            if !damaged.is_empty() {
                // The first damaged particles lie within 3h of the contact point.
                let far = damaged.iter().map(|&a| (p.pos[a] - contact).norm() / p.h[a]).fold(0.0, f64::max);
                assert!(far <= 3.0, "first damage {far:.2} h from the contact point");
                first_damage = Some(sim.time());
            }
        }
        if sim.steps() > 20_000 {
            panic!("too many steps");
        }
    }
    assert!(first_damage.is_some(), "the impact damages the target");
    let p = sim.particles();
    let bullet = (0..p.len()).find(|&a| p.body[a] == 1).unwrap();
    assert_eq!(p.damage_cbrt[bullet], 0.0, "the lucite bullet does not fracture");
    assert!((0..p.len()).all(|a| p.body[a] == 0 || p.damage_cbrt[a] == 0.0), "damage only in the target");
    // Not stuck: the bullet is outside the target and moving away from its centre.
    let (mut m, mut c, mut v) = (0.0, nalgebra::Vector3::zeros(), nalgebra::Vector3::zeros());
    for a in (0..p.len()).filter(|&a| p.body[a] == 0) {
        m += p.mass[a];
        c += p.pos[a] * p.mass[a];
        v += p.vel[a] * p.mass[a];
    }
    let (c, v) = (c / m, v / m);
    let r = p.pos[bullet] - c;
    let nearest = (0..p.len())
        .filter(|&a| p.body[a] == 0)
        .map(|a| (p.pos[a] - p.pos[bullet]).norm() / (p.h[a] + p.h[bullet]))
        .fold(f64::INFINITY, f64::min);
    assert!(nearest > 1.0 || (p.vel[bullet] - v).dot(&r) > 0.0, "the bullet sticks to the target");
    let d1 = sim.diagnostics();
    // Mass: particle masses never change. Momentum: pair forces are antisymmetric, so the
    // total changes by rounding only (1e-12 of Σ m|v|, as for the elastic collision), except
    // across the two levels of local time steps, where it moves by the coarse step's
    // truncation error (1e-4: `damage_time_step.rs` argues the bound).
    assert_eq!(d1.mass, d0.mass);
    let dp = (0..3).map(|k| (d1.momentum[k] - d0.momentum[k]).powi(2)).sum::<f64>().sqrt();
    let bound = if substepped > 0 { 1e-4 } else { 1e-12 };
    eprintln!("{substepped} steps with local time steps, Δp {:e} of Σ m|v|", dp / d0.momentum_scale);
    assert!(dp <= bound * d0.momentum_scale.max(d1.momentum_scale), "Δp = {dp}");
    eprintln!(
        "T3-quick: {} steps, first damage at {:e} s, energy drift {:e} of E0",
        sim.steps(),
        first_damage.unwrap(),
        (d1.total_energy - d0.total_energy) / d0.total_energy
    );
}
