//! The damage-change cap of the time step (`RunConfig::max_damage_change`) is set by
//! convergence (ARCHITECTURE.md, "Time step"): on the seed's impact at Δx = 0.6 m
//! (`maindl2013_impact_quick.toml`, 4,848 particles) run to 6 ms after contact, the target mass
//! with D > 0.5 at the default cap lies within 1 percentage point of a run at half of it,
//! the accuracy the solver-core issue asks of every step limit ("the damaged mass within
//! 1 percentage point when it is relaxed"). The Courant step alone misses it by far more (9
//! points measured), which is why the cap exists: crack growth at the current strain breaks
//! a particle of the seed's basalt (m = 16) within about two Courant steps. This resolution
//! is forgiving: here twice the default cap is within a point too, but at the seed's own
//! (Δx = 0.3 m, too slow for a test) it is 3 points short at 6 ms, and the default is set
//! there (ARCHITECTURE.md, "Time step").

use impact::scenario::Scenario;
use sph::{RunConfig, Simulation};
use std::path::PathBuf;

const END: f64 = 6e-3;

/// The target's mass fraction with D > 0.5 at 6 ms after contact under `config`.
fn damaged_at_6_ms(config: impl FnOnce(RunConfig) -> RunConfig) -> f64 {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/maindl2013_impact_quick.toml");
    let ic = Scenario::load(&path).unwrap().build("maindl2013_impact_quick").unwrap();
    let config = config(ic.config.clone());
    let mut sim = Simulation::new(ic.particles.clone(), ic.materials.clone(), config, ic.domain)
        .unwrap()
        .with_start_time(ic.start_time);
    while sim.time() < END {
        sim.step(END - sim.time()).unwrap();
        assert!(sim.steps() < 20_000, "too many steps");
    }
    let p = sim.particles();
    let target = (0..p.len()).filter(|&a| p.body[a] == 0);
    let total: f64 = target.clone().map(|a| p.mass[a]).sum();
    let damaged: f64 = target.filter(|&a| p.damage_cbrt[a].powi(3) > 0.5).map(|a| p.mass[a]).sum();
    damaged / total
}

#[test]
fn the_default_damage_cap_is_converged_to_a_point_on_the_seeds_impact() {
    let default_cap = RunConfig::default().max_damage_change.expect("the cap is on by default");
    let at_default = damaged_at_6_ms(|c| c);
    let converged = damaged_at_6_ms(|c| RunConfig { max_damage_change: Some(0.5 * default_cap), ..c });
    let courant_alone = damaged_at_6_ms(|c| RunConfig { max_damage_change: None, ..c });
    eprintln!(
        "D > 0.5: cap {default_cap}: {at_default:.4}, half of it: {converged:.4}, none: {courant_alone:.4}"
    );
    assert!(converged > 0.3, "the impact damages the target: {converged}");
    assert!(
        (at_default - converged).abs() <= 0.01,
        "the default cap is {:.2} points from the converged damaged mass",
        100.0 * (at_default - converged).abs()
    );
    assert!(
        (courant_alone - converged).abs() > 0.01,
        "the Courant step alone is within a point: the cap would not be needed"
    );
}
