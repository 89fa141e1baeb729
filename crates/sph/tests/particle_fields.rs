//! Every declared particle field (`Particles::fields`) is carried through a reordering, a
//! checkpoint and a resume. The fields are declared once, so these checks cover a field added
//! later without being edited: a field that `permute` forgot, or that the checkpoint dropped,
//! fails here by name.

mod common;

use nalgebra::Vector3;
use sph::particles::{Field, FieldValues};
use sph::{Checkpoint, Domain, RunConfig, Simulation, ViscositySwitch};

/// The bits of element `i` of a field.
fn bits(values: &FieldValues, i: usize) -> Vec<u64> {
    match values {
        FieldValues::Scalar(v) => vec![v[i].to_bits()],
        FieldValues::Vector(v) => v[i].iter().map(|x| x.to_bits()).collect(),
        FieldValues::Tensor(v) => v[i].0.iter().map(|x| x.to_bits()).collect(),
        FieldValues::Count(v) => vec![v[i] as u64],
        FieldValues::Index(v) => vec![v[i] as u64],
    }
}

fn find<'a>(fields: &'a [Field<'a>], name: &str) -> &'a Field<'a> {
    fields.iter().find(|f| f.name == name).unwrap()
}

/// Two bodies of two materials, moving, with the viscosity switch on (so the optional α is
/// carried), a few steps into their collision so that every evolved field varies.
fn colliding(threads: usize) -> Simulation {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| {
        let (p, materials) = common::basalt_ball_and_ice_bullet(Vector3::new(0.72, 0.2, 0.0), 800.0);
        let config = RunConfig { viscosity_switch: Some(ViscositySwitch::default()), ..RunConfig::default() };
        let mut sim = Simulation::new(p, materials, config, Domain::open()).unwrap();
        for _ in 0..25 {
            sim.step(f64::INFINITY).unwrap();
        }
        sim
    })
}

#[test]
fn permute_moves_every_declared_field() {
    let sim = colliding(2);
    let mut p = sim.particles().clone();
    // Make every field vary from particle to particle, so that a field left unpermuted shows.
    for (a, d) in p.damage_cbrt.iter_mut().enumerate() {
        *d = (a % 7) as f64 / 7.0;
    }
    for (a, n) in p.active_flaws.iter_mut().enumerate() {
        *n = (a % 5) as u32;
    }
    for (a, h) in p.h.iter_mut().enumerate() {
        *h *= 1.0 + (a % 3) as f64 * 0.01;
    }
    let before = p.clone();
    let original = before.fields();
    for f in &original {
        assert!(!f.values.is_empty(), "field {} is empty: the set-up must fill it", f.name);
        let first = bits(&f.values, 0);
        assert!(
            (1..f.values.len()).any(|i| bits(&f.values, i) != first),
            "field {} has one value for every particle: the set-up must vary it",
            f.name
        );
    }
    let n = p.len();
    let order: Vec<usize> = (0..n).map(|i| (i * 7919 + 13) % n).collect();
    assert!((7919 % n) != 0 && n % 7919 != 0, "the order is a permutation");
    p.permute(&order);
    let moved = p.fields();
    assert_eq!(moved.len(), original.len());
    for f in &original {
        let g = find(&moved, f.name);
        for (i, &from) in order.iter().enumerate() {
            assert_eq!(bits(&g.values, i), bits(&f.values, from), "field {} at {i}", f.name);
        }
    }
}

#[test]
fn a_checkpoint_carries_every_field_and_the_resumed_run_is_bit_identical() {
    let mut sim = colliding(2);
    let saved: Checkpoint = serde_json::from_str(&serde_json::to_string(&sim.checkpoint()).unwrap()).unwrap();
    assert!(saved.rates.is_some(), "the integrator's rates are part of the state");
    let now = sim.particles().fields();
    let restored = saved.particles.fields();
    for f in &now {
        let g = find(&restored, f.name);
        assert_eq!(g.values.len(), f.values.len(), "field {}", f.name);
        for i in 0..f.values.len() {
            assert_eq!(bits(&g.values, i), bits(&f.values, i), "field {} at {i}", f.name);
        }
    }
    let mut resumed = Simulation::from_checkpoint(saved).unwrap();
    for _ in 0..60 {
        sim.step(f64::INFINITY).unwrap();
        resumed.step(f64::INFINITY).unwrap();
    }
    assert_eq!(sim.time().to_bits(), resumed.time().to_bits());
    let (a, b) = (sim.particles().fields(), resumed.particles().fields());
    for f in &a {
        let g = find(&b, f.name);
        for i in 0..f.values.len() {
            assert_eq!(bits(&g.values, i), bits(&f.values, i), "field {} at {i} after resuming", f.name);
        }
    }
}
