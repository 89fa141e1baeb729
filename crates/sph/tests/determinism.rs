//! One thread and two threads give bit-identical results: every loop is a gather over a
//! fixed neighbour order and every reduction runs in a fixed order. So does any Verlet skin:
//! the list is kept over steps until particles move beyond the skin, and its rows are in
//! index order, so a pair sum meets its partners in the same order whichever list it reads.

mod common;

use nalgebra::Vector3;
use sph::{Domain, Particles, RunConfig, Simulation};

fn collide(threads: usize) -> (Vec<u64>, f64) {
    collide_with(threads, RunConfig::default().neighbour_skin, 4)
}

fn collide_with(threads: usize, neighbour_skin: f64, reorder_interval: u64) -> (Vec<u64>, f64) {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| {
        let (p, materials) = common::basalt_ball_and_ice_bullet(Vector3::new(0.75, 0.3, 0.0), 300.0);
        let config = RunConfig { reorder_interval, neighbour_skin, ..RunConfig::default() };
        let mut sim = Simulation::new(p, materials, config, Domain::open()).unwrap();
        for _ in 0..30 {
            sim.step(f64::INFINITY).unwrap();
        }
        (bits(sim.particles()), sim.time())
    })
}

fn bits(p: &Particles) -> Vec<u64> {
    let mut out = Vec::new();
    for i in 0..p.len() {
        out.extend(p.pos[i].iter().chain(p.vel[i].iter()).chain(p.stress[i].0.iter()).map(|x| x.to_bits()));
        out.extend([p.density[i], p.energy[i], p.h[i], p.mass[i]].map(f64::to_bits));
        out.extend([p.id[i] as u64, p.material[i] as u64, p.body[i] as u64]);
    }
    out
}

#[test]
fn one_and_two_threads_are_bit_identical() {
    let (a, ta) = collide(1);
    let (b, tb) = collide(2);
    assert_eq!(ta.to_bits(), tb.to_bits());
    assert!(a == b, "states differ between 1 and 2 threads");
}

/// A thin skin rebuilds the list nearly every stage, a thick one keeps it for the whole run
/// (no reordering): the candidate sets differ, the results must not, bit for bit.
#[test]
fn the_verlet_skin_and_list_reuse_do_not_change_a_bit() {
    let (a, ta) = collide_with(2, 0.001, 0);
    let (b, tb) = collide_with(2, 0.5, 0);
    assert_eq!(ta.to_bits(), tb.to_bits());
    assert!(a == b, "states differ between skins 0.001 and 0.5");
}
