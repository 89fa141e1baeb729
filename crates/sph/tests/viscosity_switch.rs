//! The Morris & Monaghan (1997) viscosity switch: its rate against the formula for a
//! prescribed compression, and its decay at rest against the exponential it integrates.
//! (That it still captures a shock is the Sod test's `…_with_the_viscosity_switch…`.)

mod common;

use nalgebra::{Matrix3, Vector3};
use sph::{Domain, Particles, RunConfig, Simulation, ViscositySwitch};
use std::ops::ControlFlow;

fn switched() -> RunConfig {
    RunConfig { viscosity_switch: Some(ViscositySwitch::default()), ..RunConfig::default() }
}

fn basalt_sphere(radius: f64, dx: f64, config: RunConfig) -> Simulation {
    let m = common::elastic(common::basalt());
    let mut p = Particles::default();
    common::sphere(&mut p, Vector3::zeros(), radius, dx, &m, 0);
    Simulation::new(p, vec![m], config, Domain::open()).unwrap()
}

/// v = −k x compresses uniformly: ∇·v = −3k at every particle (the corrected gradient is
/// exact for a linear field, `kinematics.rs`), so dα/dt must be
/// −(α − α_min) ℓ c_sig/h + 3k (α_max − α) exactly, to rounding; a receding field
/// (v = +k x) leaves only the decay. Each particle gets its own α, to check that the rate
/// is the particle's and not a neighbour's.
#[test]
fn rate_follows_the_formula_in_compression_and_expansion() {
    let cfg = switched();
    let switch = cfg.viscosity_switch.unwrap();
    let alpha_max = cfg.av_alpha;
    let mut sim = basalt_sphere(1.0, 0.2, cfg);
    let k = 40.0;
    for sign in [-1.0, 1.0] {
        let p = sim.particles_mut();
        for a in 0..p.len() {
            p.vel[a] = p.pos[a] * (sign * k);
            p.av_alpha[a] = 0.1 + 0.8 * (a % 7) as f64 / 6.0;
        }
        let rates = sim.rates().unwrap();
        let p = sim.particles();
        for (a, r) in rates.particle.iter().enumerate() {
            assert!(r.corrected);
            let grad_v = rates.velocity_gradient[a];
            assert!((grad_v - Matrix3::identity() * (sign * k)).abs().max() < 1e-11 * k);
            let alpha = p.av_alpha[a];
            let decay = -(alpha - switch.alpha_min) * switch.decay * r.signal_speed / p.h[a];
            let source = if sign < 0.0 { 3.0 * k * (alpha_max - alpha) } else { 0.0 };
            let expected = decay + source;
            assert!(
                (rates.dav_alpha[a] - expected).abs() <= 1e-10 * (decay.abs() + source.abs()),
                "particle {a} (v = {sign} k x): dα/dt = {}, formula {expected}",
                rates.dav_alpha[a]
            );
        }
    }
}

/// A body at rest starts at α_max and must relax as α_min + (α_max − α_min) e^(−t/τ),
/// τ = h/(ℓ c_sig): at rest c_sig and h are constant and the source is zero. The integrator
/// (the trapezoid on the rate of the predicted state, which lags by O(x²)) with
/// x = dt/τ ≤ 0.3 ℓ/(1 + 1.2 α) < 0.03 errs by 5x³/12 per step relative (the trapezoid's
/// x³/6 plus x³/4 from the lag), so over the 3/x steps of 3τ by 5x²/4 of the remaining
/// e^(−3) (α_max − α_min): at most 5.6e-5 of α_max − α_min; the bound is 1e-4. Over 3τ α falls 20-fold towards α_min, and the
/// floor is never crossed.
#[test]
fn at_rest_alpha_decays_exponentially_to_its_floor() {
    let cfg = switched();
    let switch = cfg.viscosity_switch.unwrap();
    let alpha_max = cfg.av_alpha;
    let mut sim = basalt_sphere(1.0, 0.25, cfg);
    assert!(sim.particles().av_alpha.iter().all(|&a| a == alpha_max), "a switched run starts at α_max");
    let r0 = sim.rates().unwrap();
    let tau: Vec<f64> = (0..sim.particles().len())
        .map(|a| sim.particles().h[a] / (switch.decay * r0.particle[a].signal_speed))
        .collect();
    let t_end = 3.0 * tau.iter().cloned().fold(f64::INFINITY, f64::min);
    sim.run(t_end, |_| ControlFlow::Continue(())).unwrap();
    let p = sim.particles();
    let mut worst: f64 = 0.0;
    for (a, tau_a) in tau.iter().enumerate() {
        // The body is unloaded and at rest: nothing moves to change h or c_sig.
        assert!(p.vel[a].norm() < 1e-9, "particle {a} moved: {}", p.vel[a].norm());
        let exact = switch.alpha_min + (alpha_max - switch.alpha_min) * (-t_end / tau_a).exp();
        worst = worst.max((p.av_alpha[a] - exact).abs());
        assert!(p.av_alpha[a] >= switch.alpha_min);
    }
    eprintln!("α decay over {t_end:.3e} s: worst |α − exact| = {worst:.2e}");
    assert!(worst < 1e-4 * (alpha_max - switch.alpha_min), "worst error {worst}");
}

/// The switch's settings are checked: α_min outside [0, α_max], a non-positive decay, or a
/// set whose α count does not match its particles is refused, naming the field.
#[test]
fn bad_switch_settings_are_refused_by_name() {
    let m = common::elastic(common::basalt());
    let mut p = Particles::default();
    common::sphere(&mut p, Vector3::zeros(), 1.0, 0.25, &m, 0);
    let try_with = |switch: ViscositySwitch, p: &Particles| {
        let cfg = RunConfig { viscosity_switch: Some(switch), ..RunConfig::default() };
        Simulation::new(p.clone(), vec![m.clone()], cfg, Domain::open()).err().map(|e| e.to_string())
    };
    let low = try_with(ViscositySwitch { alpha_min: -0.1, ..Default::default() }, &p).unwrap();
    assert!(low.contains("viscosity_switch.alpha_min"), "{low}");
    let high = try_with(ViscositySwitch { alpha_min: 1.5, ..Default::default() }, &p).unwrap();
    assert!(high.contains("viscosity_switch.alpha_min"), "{high}");
    let decay = try_with(ViscositySwitch { decay: 0.0, ..Default::default() }, &p).unwrap();
    assert!(decay.contains("viscosity_switch.decay"), "{decay}");
    let mut short = p.clone();
    short.av_alpha = vec![1.0; p.len() - 1];
    let count = try_with(ViscositySwitch::default(), &short).unwrap();
    assert!(count.contains("carry an α"), "{count}");
    assert!(try_with(ViscositySwitch::default(), &p).is_none());
}
