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
    // The water bins close on the initial ice mass (docs/physics.md: to 1e-14 relative).
    assert!(s.water.plain.bins.relative_closure.abs() < 1e-14);
}

/// At three times LS12's threshold the bodies must disrupt: M_lr/M_tot < 0.5 (LS12 predict
/// super-catastrophic disruption, 0.046; the coarse resolution is expected to leave more, as
/// Q*_RD measured by SPH falls with resolution, Genda et al. 2015).
///
/// What it took, each step measured on this scenario: (1) a `strengthless` body is fluid
/// without tension (P ≥ 0; with Tillotson's cold-branch tension M_lr/M_tot was 0.994);
/// (2) the density floor ρ ≥ 0.01 ρ0 (ARCHITECTURE.md, "Deviations"; an ice particle's
/// density went through zero at t ≈ 494 s); (3) the Morris & Monaghan (1997) viscosity
/// switch: the impact is at Mach ~0.2, where fixed α = 1 had turned 60% of the kinetic
/// energy into heat by 1500 s and left a plateau M_lr/M_tot ≈ 0.50 from 4000 to 6000 s;
/// with the switch it is 0.27 at 4000 s. (4) The end time, 4000 s: at 1500 s the expanding
/// debris is still linked into one friends-of-friends fragment (0.93 with fixed α), by
/// 4000 s it has separated. About 2 minutes on two cores.
#[test]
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
