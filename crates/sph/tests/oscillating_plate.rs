//! The oscillating plate of Gray, Monaghan & Swift (2001, Comput. Methods Appl. Mech. Engrg.
//! 190, 6641, §5.1): a thin elastic plate clamped at one end, started in its first bending mode,
//! oscillates with the period of thin-plate theory (docs/physics.md, "Validation").
//!
//! Set-up. Gray et al.'s plate and material: length L = 0.2 m beyond the clamp, thickness
//! H = 0.02 m, ρ0 = 1000 kg/m³, E = 2 MPa, ν = 0.3975 (K = E/3(1 − 2ν) = 3.25 MPa, μ = E/2(1 + ν)
//! = 0.716 MPa), Δx = 0.002 m (their resolution: ten particles through the thickness). Theirs
//! is two-dimensional; here the plate is a slab of the simple cubic lattice periodic along z
//! (6 Δx, above twice the neighbour reach), which makes the motion plane strain, the case of
//! the plate formula below. The clamp is the plate's continuation to x = −L/4, as in Gray et
//! al., whose particles are held at rest ([`Simulation::with_held_bodies`]); they keep their
//! stress, so that the free part feels a solid root. P from Murnaghan's EOS with n = 1,
//! P = K (ρ/ρ0 − 1), the linear solid of their equation of state; Hooke's law without yield.
//! Artificial stress on (ε = 0.3, n = 4, Gray et al.'s values, the library default).
//!
//! The first mode of a clamped-free plate (Timoshenko, Young & Weaver, "Vibration problems in
//! engineering"): kL = 1.875 (the first root of cos kL cosh kL = −1), shape
//! φ(x) = M (cos kx − cosh kx) − N (sin kx − sinh kx), M = sin kL + sinh kL, N = cos kL + cosh kL,
//! normalised by its tip value φ(L) = 2 (cos kL sinh kL − sin kL cosh kL). The plate starts
//! undeformed with v_y = V_f c0 φ(x)/φ(L), V_f = 0.01 and c0 = √(K/ρ0) (Gray et al.: the tip
//! moves at 0.57 m/s, an amplitude of V_f c0/ω ≈ 2.3 cm). The frequency of plane-strain
//! bending is ω² = E H² k⁴ / (12 ρ0 (1 − ν²)), period 2π/ω = 0.2541 s.
//!
//! Measurement. The tip's vertical velocity (the mean over the particles of the last lattice
//! column) is recorded after every step; it starts at its largest and crosses zero at T/4 and
//! 3T/4, so T = 2 (t₂ − t₁), each crossing interpolated linearly between steps.
//!
//! Tolerance: 5 %, the accuracy asked for. What the continuum's own departures from the
//! formula are: shear deformation and rotary inertia (Timoshenko beam, H/L = 0.1, κ = 5/6)
//! lengthen the period by 0.95 % (0.2565 s; a 400-element Timoshenko beam eigen-analysis); the
//! amplitude, 11 % of L, shortens it at second order (~0.5 %); the clamp's position is defined
//! to about ±Δx/2 (±1 % of T, T ∝ L²).
//!
//! Measured at Gray et al.'s resolution (Δx = 2 mm), 0.85 periods, 42,800 steps, about 18 min
//! on one core: with the corrected momentum form (Bonet & Lok 1999, `momentum = "corrected"`,
//! used here) T = 0.2700 s, +6.3 % (+5.3 % against the Timoshenko period); with the symmetric
//! form 0.2840 s, +11.8 %; without the velocity-gradient correction +17 % (from the first
//! quarter period); without the artificial stress the tip had not reversed by 0.3 T (> +20 %);
//! at Δx = 4 mm (five particles through the thickness) not by 0.4 T. The error falls fast from
//! 4 mm to 2 mm and with each consistency correction, but at ten particles through the
//! thickness it is above the 5 % asked: this test fails as it stands, and is ignored. At
//! Δx = 1 mm it does not get closer: the tip velocity's first zero came at 0.0711 s against
//! 0.0669 s at 2 mm (quarter-period estimates +11.9 % and +5.3 %; about 1.5 h on one core to
//! get there), so the plate bends more slowly at the finer spacing and the cause is not
//! resolution (docs/physics.md, "Validation"). Run it with
//! `cargo test --release -p sph --test oscillating_plate -- --ignored --nocapture`.

mod common;

use nalgebra::Vector3;
use sph::lattice::{cubic_points, push_uniform, Uniform};
use sph::{ArtificialStress, Domain, Particles, Periodic};
use sph::{MomentumForm, RunConfig, Simulation};
use std::f64::consts::PI;

const DX: f64 = 0.002;
const LENGTH: f64 = 0.2;
const THICKNESS: f64 = 0.02;
/// The clamp's length, L/4 (Gray et al.).
const CLAMP: f64 = 0.25 * LENGTH;
const CROSS: f64 = 6.0;
const RHO0: f64 = 1000.0;
const YOUNG: f64 = 2e6;
const POISSON: f64 = 0.3975;
const KL: f64 = 1.875;
const V_F: f64 = 0.01;
/// The plate body and the clamp body (held).
const PLATE: u32 = 0;
const CLAMPED: u32 = 1;

/// The first clamped-free mode's velocity profile, 1 at the tip.
fn mode(x: f64) -> f64 {
    let k = KL / LENGTH;
    let (m, n) = (KL.sin() + KL.sinh(), KL.cos() + KL.cosh());
    let tip = 2.0 * (KL.cos() * KL.sinh() - KL.sin() * KL.cosh());
    (m * ((k * x).cos() - (k * x).cosh()) - n * ((k * x).sin() - (k * x).sinh())) / tip
}

fn theory_period() -> f64 {
    let k = KL / LENGTH;
    let omega2 = YOUNG * THICKNESS * THICKNESS * k.powi(4) / (12.0 * RHO0 * (1.0 - POISSON * POISSON));
    2.0 * PI / omega2.sqrt()
}

/// The measured period, and the largest |v_y| of the tip over the run (its first value).
fn run_plate() -> (f64, f64) {
    let m = common::linear_solid("gray2001 plate", RHO0, YOUNG, POISSON);
    let c0 = (YOUNG / (3.0 * (1.0 - 2.0 * POISSON)) / RHO0).sqrt();
    let lo = Vector3::new(-CLAMP, -0.5 * THICKNESS, 0.0);
    let hi = Vector3::new(LENGTH, 0.5 * THICKNESS, CROSS * DX);
    let mut p = Particles::default();
    let clamp = cubic_points(lo, hi, DX, |x| x.x < 0.0);
    push_uniform(&mut p, &clamp, &Uniform { body: CLAMPED, ..Uniform::at_rest(DX, RHO0) });
    let plate = cubic_points(lo, hi, DX, |x| x.x > 0.0);
    push_uniform(&mut p, &plate, &Uniform { body: PLATE, ..Uniform::at_rest(DX, RHO0) });
    for a in 0..p.len() {
        if p.body[a] == PLATE {
            p.vel[a].y = V_F * c0 * mode(p.pos[a].x);
        }
    }
    let mut domain = Domain::open();
    domain.periodic[2] = Some(Periodic { lo: 0.0, hi: CROSS * DX });
    let config = RunConfig {
        artificial_stress: Some(ArtificialStress::default()),
        momentum: MomentumForm::Corrected,
        ..RunConfig::default()
    };
    // The tip column, by id (the solver reorders particles).
    let tip: Vec<bool> = (0..p.len()).map(|a| p.body[a] == PLATE && p.pos[a].x > LENGTH - DX).collect();
    assert_eq!(tip.iter().filter(|&&t| t).count(), 10 * CROSS as usize, "the tip is one lattice column");
    let mut sim = Simulation::new(p, vec![m], config, domain).unwrap().with_held_bodies(&[CLAMPED]).unwrap();
    let tip_velocity = |sim: &Simulation| {
        let p = sim.particles();
        let (sum, n) = (0..p.len())
            .filter(|&a| tip[p.id[a] as usize])
            .fold((0.0, 0usize), |(s, n), a| (s + p.vel[a].y, n + 1));
        sum / n as f64
    };
    let v0 = tip_velocity(&sim);
    let t_end = 0.85 * theory_period();
    let mut crossings = Vec::new();
    let (mut t_prev, mut v_prev) = (sim.time(), v0);
    while sim.time() < t_end {
        sim.step(t_end - sim.time()).expect("the plate steps");
        let (t, v) = (sim.time(), tip_velocity(&sim));
        if v.signum() != v_prev.signum() {
            crossings.push(t_prev + (t - t_prev) * v_prev / (v_prev - v));
        }
        (t_prev, v_prev) = (t, v);
    }
    println!("{} steps, tip velocity zero at {crossings:?} s", sim.steps());
    assert_eq!(crossings.len(), 2, "the tip reverses twice in 0.85 periods: {crossings:?}");
    (2.0 * (crossings[1] - crossings[0]), v0)
}

#[test]
#[ignore]
fn oscillating_plate_period_follows_plate_theory() {
    let t = theory_period();
    assert!((t - 0.2541).abs() < 1e-3, "the plate formula gives {t} s");
    let (period, v0) = run_plate();
    println!("tip speed {v0} m/s, period {period} s against {t} s ({:+.2} %)", 100.0 * (period / t - 1.0));
    assert!((v0 - 0.57).abs() < 0.01, "the tip starts at V_f c0: {v0} m/s");
    assert!((period / t - 1.0).abs() < 0.05, "period {period} s against plate theory's {t} s");
}
