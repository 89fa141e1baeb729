//! The damage step (ARCHITECTURE.md, "Time step") on the seed's impact at Δx = 0.6 m
//! (`maindl2013_impact_quick.toml`, 4,848 particles) run to 6 ms after contact, judged by the
//! target mass with D > 0.5 against the accuracy the solver-core issue asks of every step
//! limit: the damaged mass within 1 percentage point.
//!
//! - Local time steps (`RunConfig::damage_substeps`, the default) keep the damaged mass of the
//!   cap taken globally within a point: they change where the cap applies, not what it is.
//! - The Courant step alone misses by far more (9 points measured), which is why the cap
//!   exists: crack growth at the current strain breaks a particle of the seed's basalt
//!   (m = 16) within about two Courant steps. How far the cap 0.05 itself is from its
//!   converged value is measured at the seed's own resolution, too slow for a test (0.5
//!   points at 6 ms with local time steps, 0.1 with the cap global); at this resolution it is
//!   1 to 2 points with either (ARCHITECTURE.md, "Time step"), which is why the comparison
//!   here is between the two schemes at one cap.
//! - Momentum: with the cap global, pair forces are antisymmetric and Σ m v changes by
//!   rounding (1e-12 of Σ m|v|). Under local time steps the pairs across the two levels act
//!   at different times on their two sides, so the total moves by the difference of the two
//!   levels' trapezoids over those pairs' impulses: the coarse step's truncation error, the
//!   same that bounds its energy conservation (1e-5 of the total energy at the Courant
//!   number 0.3, ARCHITECTURE.md "Time step"). The bound is an order above that: 1e-4.

use impact::scenario::Scenario;
use sph::{RunConfig, Simulation};
use std::path::PathBuf;

const END: f64 = 6e-3;

/// What a run to 6 ms gives: the target's mass fraction with D > 0.5, and |Δ Σ m v| over Σ m|v|.
struct Outcome {
    damaged: f64,
    momentum_change: f64,
}

fn run_to_6_ms(config: impl FnOnce(RunConfig) -> RunConfig) -> Outcome {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/maindl2013_impact_quick.toml");
    let ic = Scenario::load(&path).unwrap().build("maindl2013_impact_quick").unwrap();
    let config = config(ic.config.clone());
    let mut sim = Simulation::new(ic.particles.clone(), ic.materials.clone(), config, ic.domain)
        .unwrap()
        .with_start_time(ic.start_time);
    let d0 = sim.diagnostics();
    while sim.time() < END {
        sim.step(END - sim.time()).unwrap();
        assert!(sim.steps() < 20_000, "too many steps");
    }
    let d1 = sim.diagnostics();
    let dp = (0..3).map(|k| (d1.momentum[k] - d0.momentum[k]).powi(2)).sum::<f64>().sqrt();
    let p = sim.particles();
    let target = (0..p.len()).filter(|&a| p.body[a] == 0);
    let total: f64 = target.clone().map(|a| p.mass[a]).sum();
    let damaged: f64 = target.filter(|&a| p.damage_cbrt[a].powi(3) > 0.5).map(|a| p.mass[a]).sum();
    Outcome { damaged: damaged / total, momentum_change: dp / d0.momentum_scale }
}

#[test]
fn local_time_steps_keep_the_damaged_mass_of_the_global_damage_step_on_the_seeds_impact() {
    let defaults = RunConfig::default();
    let cap = defaults.max_damage_change.expect("the cap is on by default");
    assert!(defaults.damage_substeps > 1, "local time steps are on by default");
    let local = run_to_6_ms(|c| c);
    let global = run_to_6_ms(|c| RunConfig { damage_substeps: 1, ..c });
    let courant_alone = run_to_6_ms(|c| RunConfig { max_damage_change: None, ..c });
    eprintln!(
        "D > 0.5 at the cap {cap}: local {:.4} (Δp {:.1e}), global {:.4} (Δp {:.1e}); Courant alone {:.4}",
        local.damaged, local.momentum_change, global.damaged, global.momentum_change, courant_alone.damaged
    );
    assert!(global.damaged > 0.3, "the impact damages the target: {}", global.damaged);
    let points = |x: f64, y: f64| 100.0 * (x - y).abs();
    assert!(
        points(local.damaged, global.damaged) <= 1.0,
        "local time steps are {:.2} points from the global damage step",
        points(local.damaged, global.damaged)
    );
    assert!(
        points(courant_alone.damaged, global.damaged) > 1.0,
        "the Courant step alone is within a point: the cap would not be needed"
    );
    assert!(global.momentum_change <= 1e-12, "the global step moved Σ m v by {:e}", global.momentum_change);
    assert!(local.momentum_change <= 1e-4, "local time steps moved Σ m v by {:e}", local.momentum_change);
}
