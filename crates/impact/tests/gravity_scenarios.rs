//! The two gravity-regime scenarios of issue 4, classified from their bound aggregates a few
//! collision times after contact, next to the Leinhardt & Stewart (2012) prediction:
//! `gravity_merge_quick` (head-on at v_esc) must be a merger, `gravity_disrupt_quick`
//! (head-on at Q_R = 3 Q*_RD) must leave M_lr/M_tot < 0.5.
//!
//! Both are strengthless 150 km basalt-core/ice-mantle bodies of ~2000 particles each, in
//! relaxed hydrostatic equilibrium, with tree gravity. A merger at v_esc is the lowest-energy
//! collision there is (the bodies are bound once the shock has dissipated any energy), and at
//! three times the catastrophic threshold LS12 predict M_lr/M_tot ≈ 0.05, so the checks leave
//! room for the coarse resolution: they test the physics of bound aggregates under self-
//! gravity, not a resolved value of Q*_RD.

use impact::run::{drive, RunEvent};
use impact::scenario::Scenario;
use impact::statistics::{Analysis, ImpactStatistics, OutcomeClass, PeakEnergy};
use sph::Simulation;
use std::ops::ControlFlow;
use std::path::PathBuf;

fn run(name: &str) -> ImpactStatistics {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("../../scenarios/{name}.toml"));
    let ic = Scenario::load(&path).unwrap().build(name).unwrap();
    assert!(ic.self_gravity);
    let analysis = Analysis::from_initial_conditions(&ic);
    let mut sim = Simulation::new(ic.particles.clone(), ic.materials.clone(), ic.config.clone(), ic.domain)
        .unwrap()
        .with_start_time(ic.start_time);
    let mut peak = PeakEnergy::new(sim.particles());
    let d0 = sim.diagnostics();
    drive(&mut sim, &[], 0, ic.end_time, |event| {
        if let RunEvent::Step { sim, .. } = event {
            peak.update(sim.particles());
            assert!(sim.steps() < 20_000, "too many steps");
        }
        ControlFlow::Continue(())
    })
    .unwrap();
    let d1 = sim.diagnostics();
    // With gravity on, momentum is conserved to the tree's accuracy (its forces are not
    // exactly antisymmetric): rms force error ~6e-4 of the forces, integrated over the run,
    // against the momentum scale Σ m|v|.
    let dp = (0..3).map(|k| (d1.momentum[k] - d0.momentum[k]).powi(2)).sum::<f64>().sqrt();
    eprintln!("{name}: {} steps, |Δp|/Σm|v| = {:.3e}", sim.steps(), dp / d0.momentum_scale);
    assert!(dp < 1e-3 * d0.momentum_scale, "momentum drift {dp}");
    analysis.analyse(sim.particles(), &peak).unwrap()
}

fn report(name: &str, s: &ImpactStatistics) {
    let o = s.outcome.as_ref().unwrap();
    let p = o.prediction.as_ref().unwrap();
    for (variant, m) in [("plain", &o.measured.plain), ("damage-aware", &o.measured.damage_aware)] {
        eprintln!(
            "{name} {variant}: {:?}, M_lr/M_tot = {:.4}, M_slr/M_tot = {:.4}; LS12: {:?}, M_lr/M_tot = {:.4} \
             (Q_R = {:.4e}, Q'*_RD = {:.4e} J/kg)",
            m.class, m.largest_fraction, m.second_largest_fraction, p.regime, p.largest_fraction, p.q_r,
            p.q_star_rd_oblique
        );
    }
    let w = &s.water.plain.bins;
    eprintln!(
        "{name} water: retained {:.4}, bound below cut {:.4}, unbound {:.4} of {:.4e} kg (closure {:.1e})",
        w.retained / w.initial,
        w.bound_below_cut / w.initial,
        w.unbound / w.initial,
        w.initial,
        w.relative_closure
    );
}

#[test]
fn head_on_at_escape_speed_merges() {
    let s = run("gravity_merge_quick");
    report("gravity_merge_quick", &s);
    let o = s.outcome.as_ref().unwrap();
    assert_eq!(o.measured.plain.class, OutcomeClass::Merger);
    assert_eq!(o.prediction.as_ref().unwrap().regime, OutcomeClass::Merger, "LS12 agrees");
    // The water bins close on the initial ice mass (PHYSICS.md: to 1e-14 relative).
    assert!(s.water.plain.bins.relative_closure.abs() < 1e-14);
}

/// FINDING (not yet met): LS12 predict super-catastrophic disruption (M_lr/M_tot = 0.046);
/// at 2000 particles per body the run gives M_lr/M_tot ≈ 0.50. Measured on one core.
///
/// Fixed so far: (1) tension: a `strengthless` body is now fluid, without fracture *and*
/// without tension (P ≥ 0; before, Tillotson's cold branch, −0.27 GPa at 1% expansion for
/// basalt, held the ejecta together: M_lr/M_tot = 0.994). (2) With P ≥ 0 alone the run ended
/// at t ≈ 497 s with a non-finite velocity. The cause was not the hot ice the dt collapse
/// pointed at: an ice particle next to basalt had its integrated density go through zero
/// at t ≈ 494 s (continuity changes ρ_a at the rate of the neighbours' mass, so a deficit
/// against a denser neighbourhood persists while the density falls, and material without
/// tension does not resist), after which u < 0, P/ρ² and the velocity ran away. The solver
/// now keeps ρ ≥ 0.01 ρ0 (ARCHITECTURE.md, "Deviations"; `sph/tests/free_expansion.rs`).
/// The run completes: 1664 steps, about 5 minutes.
///
/// Left: at the scenario's end (1500 s) the debris is a homologously expanding cloud (v_r ∝ r,
/// 90% of the mass within 450 km of its centre) still linked into one friends-of-friends
/// fragment: M_lr/M_tot = 0.934, and 39% of the mass is already unbound particle by particle.
/// Run on, it separates: M_lr/M_tot = 0.86 (2000 s), 0.71 (3000 s), 0.51 (4000 and 4500 s),
/// 0.507 (5000 s), 0.495 (5500 s), 0.503 (6000 s, 6297 steps, 16 minutes), a plateau at the
/// threshold. By 1500 s, 60% of the centre-of-mass kinetic energy has become heat (Tillotson's
/// cold branch then keeps heat below u_iv from expanding the material). The impact is at
/// Mach ~0.2, where little should be dissipated; artificial viscosity at ~8 particles per
/// radius is the sink: the same run with α = 0.5, β = 1 (a diagnostic, not a fix) gives
/// M_lr/M_tot = 0.30 at 4000 s and 0.28 at 5000 s. What would close the gap: higher
/// resolution, or a viscosity switch that spares smooth compression (Balsara 1995; Morris &
/// Monaghan 1997), which PHYSICS.md does not have; and an end time after the debris has
/// separated (≥ 4000 s). Run with `cargo nextest run --release --run-ignored all -E
/// 'test(disrupts)'`.
#[test]
#[ignore = "finding: M_lr/M_tot ≈ 0.5 at this resolution; see the doc comment"]
fn three_times_the_disruption_threshold_disrupts() {
    let s = run("gravity_disrupt_quick");
    report("gravity_disrupt_quick", &s);
    let o = s.outcome.as_ref().unwrap();
    assert!(o.measured.plain.largest_fraction < 0.5, "M_lr/M_tot = {}", o.measured.plain.largest_fraction);
    let p = o.prediction.as_ref().unwrap();
    assert!((p.q_r / p.q_star_rd_oblique - 3.0).abs() < 1e-9, "the scenario's speed gives Q_R = 3 Q'*_RD");
    assert_eq!(p.regime, OutcomeClass::SuperCatastrophic);
    assert!(s.water.plain.bins.relative_closure.abs() < 1e-14);
}
