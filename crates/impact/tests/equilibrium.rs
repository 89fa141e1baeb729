//! A lone self-gravitating body stays undamaged and at rest for two sound-crossing times
//! (issue 4; docs/physics.md "Self-gravity") when it starts from its hydrostatic profile.
//!
//! The velocity scale of the test: a body started out of equilibrium by its whole central
//! pressure P_c answers with an acoustic wave whose particle speed is v_* = P_c/(ρ0 c)
//! (the impedance relation Δp = ρ c Δv). A start in equilibrium must stay far below that.
//! The SPH pressure gradient of a lattice sphere is exact in the interior only to
//! O((Δx/R)²) and at the surface to O(Δx/R); with R ≈ 9 Δx the surface particles start
//! out of balance by some 10% of the local pressure, whose own scale near the surface is a
//! fraction Δx/R of P_c, so a hydrostatic start should keep every particle below
//! v_*/10, the bound used here. The uncompressed start exceeds it, which shows the test
//! can fail. (A strengthless body needs a second bound: see its test.)

use impact::scenario::Scenario;
use nalgebra::Vector3;
use sph::{Particles, Simulation};

const G: f64 = 6.674_30e-11;

fn lone_body(body: &str, equilibrium: &str, end_time: f64) -> Scenario {
    let text = format!(
        r#"
name = "lone_body"
end_time = {end_time}
self_gravity = true
equilibrium = "{equilibrium}"

[resolution]
particles = {{ body = "body", count = 2500 }}

[[bodies]]
name = "body"
{body}
"#
    );
    Scenario::from_toml_str(&text, "lone_body").unwrap()
}

struct Outcome {
    max_speed: f64,
    /// The largest speed inside 0.6 of the body's initial outer radius.
    max_inner_speed: f64,
    max_damage: f64,
    active_flaws: u64,
    com_shift: f64,
}

fn centre_of_mass(p: &Particles) -> Vector3<f64> {
    let m: f64 = p.mass.iter().sum();
    p.pos.iter().zip(&p.mass).map(|(x, &mi)| x * mi).sum::<Vector3<f64>>() / m
}

fn run(scenario: &Scenario) -> Outcome {
    let ic = scenario.build("lone_body").unwrap();
    let mut sim =
        Simulation::new(ic.particles.clone(), ic.materials.clone(), ic.config.clone(), ic.domain).unwrap();
    let com0 = centre_of_mass(sim.particles());
    let mut max_speed: f64 = 0.0;
    let mut max_inner_speed: f64 = 0.0;
    let outer = ic.particles.pos.iter().map(|x| (x - com0).norm()).fold(0.0, f64::max);
    while sim.time() < ic.end_time {
        sim.step(ic.end_time - sim.time()).unwrap();
        let p = sim.particles();
        max_speed = p.vel.iter().map(|v| v.norm()).fold(max_speed, f64::max);
        max_inner_speed = (0..p.len())
            .filter(|&a| (p.pos[a] - com0).norm() < 0.6 * outer)
            .map(|a| p.vel[a].norm())
            .fold(max_inner_speed, f64::max);
        assert!(sim.steps() < 5000, "too many steps");
    }
    let p = sim.particles();
    Outcome {
        max_speed,
        max_inner_speed,
        max_damage: p.damage_cbrt.iter().map(|d| d.powi(3)).fold(0.0, f64::max),
        active_flaws: p.active_flaws.iter().map(|&n| n as u64).sum(),
        com_shift: (centre_of_mass(p) - com0).norm(),
    }
}

/// A 100 km basalt sphere with strength and the seed's Weibull flaws: P_c = (2π/3) G ρ0² R²
/// ≈ 10 MPa (uniform-density estimate), c_L = sqrt((A + 4μ/3)/ρ0) ≈ 4.59 km/s, v_* ≈
/// 0.82 m/s, two crossings 2 × 2R/c_L ≈ 87 s.
#[test]
fn strong_basalt_body_stays_undamaged_and_at_rest() {
    let (radius, rho0) = (100e3, 2700.0_f64);
    let (bulk, shear) = (26.7e9_f64, 22.7e9_f64);
    let c_l = ((bulk + 4.0 / 3.0 * shear) / rho0).sqrt();
    let p_c = 2.0 * std::f64::consts::PI / 3.0 * G * rho0 * rho0 * radius * radius;
    let v_star = p_c / (rho0 * c_l);
    let end = 2.0 * 2.0 * radius / c_l;
    let body = r#"shape = { sphere = 100e3 }
material = "basalt"
weibull = "seed""#;
    let settled = run(&lone_body(body, "relaxed", end));
    eprintln!(
        "relaxed: max |v| = {:.4e} m/s = {:.4} v_*, max D = {:.3e}, active flaws {}, COM shift {:.3e} m",
        settled.max_speed,
        settled.max_speed / v_star,
        settled.max_damage,
        settled.active_flaws,
        settled.com_shift
    );
    assert_eq!(settled.active_flaws, 0, "no flaw activates in a body in equilibrium");
    assert_eq!(settled.max_damage, 0.0);
    assert!(
        settled.max_speed < 0.1 * v_star,
        "max |v| {} against v_*/10 = {}",
        settled.max_speed,
        0.1 * v_star
    );
    // Gravity and pressure forces are pairwise antisymmetric: the centre of mass stays put
    // to rounding (tree forces are not exactly antisymmetric: within the tree's 1e-3).
    assert!(settled.com_shift < 1e-6 * radius, "COM moved {} m", settled.com_shift);

    let collapsing = run(&lone_body(body, "uncompressed", end));
    eprintln!(
        "uncompressed: max |v| = {:.4e} m/s = {:.4} v_*, max D = {:.3e}, active flaws {}",
        collapsing.max_speed,
        collapsing.max_speed / v_star,
        collapsing.max_damage,
        collapsing.active_flaws
    );
    assert!(collapsing.max_speed > 0.1 * v_star, "the uncompressed start is out of equilibrium");
}

/// The strengthless basalt-core/ice-mantle body of the gravity scenarios (R = 150 km, 70/30
/// by mass, 2 × 2R/c ≈ 190 s with the slower layer's bulk sound speed, ice's
/// sqrt(A/ρ0) ≈ 3.2 km/s).
///
/// A fluid body on a cubic lattice is not in equilibrium at the scale of Δx: its surface is
/// a staircase, and without strength gravity makes the steps flow, on the gravity-wave time
/// sqrt(Δx/g) ≈ 660 s here, far longer than the relaxation's three crossing times. The
/// relaxation removes the compression ringing of the whole body but not this slow surface
/// flow (~1 m/s after two crossing times; SEAGen-like spherical shells, Kegerreis et al.
/// 2019, would remove it). What matters for a collision is the flow against the speeds
/// that decide what stays bound: the bound here is 2% of the body's surface escape speed
/// sqrt(2GM/R) ≈ 147 m/s, a 0.04% change of the specific kinetic energy against the binding
/// energy, far below what the aggregate analysis resolves. (The surface flow reaches into
/// the core: inside 0.6 R the speed is ~0.2 P_c/(ρ̄ c), so the strong body's v_*/10 is not
/// met here; measured and reported, not asserted.)
#[test]
fn strengthless_layered_body_stays_at_rest() {
    let (radius, rho_mean) = (150e3, 1706.0_f64);
    let c = (9.47e9_f64 / 917.0).sqrt();
    let p_c = 2.0 * std::f64::consts::PI / 3.0 * G * rho_mean * rho_mean * radius * radius;
    let v_star = p_c / (rho_mean * c);
    let end = 2.0 * 2.0 * radius / c;
    let mass = 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3) * rho_mean;
    let v_esc = (2.0 * G * mass / radius).sqrt();
    let body = r#"shape = { sphere = 150e3 }
layers = [{ material = "basalt", mass_fraction = 0.7 }, { material = "ice", mass_fraction = 0.3 }]
strengthless = true"#;
    let settled = run(&lone_body(body, "relaxed", end));
    eprintln!(
        "relaxed: max |v| = {:.4e} m/s = {:.4} v_esc, inside 0.6 R {:.4e} m/s = {:.4} v_*, COM shift {:.3e} m",
        settled.max_speed,
        settled.max_speed / v_esc,
        settled.max_inner_speed,
        settled.max_inner_speed / v_star,
        settled.com_shift
    );
    assert!(
        settled.max_speed < 0.02 * v_esc,
        "max |v| {} against 2% of v_esc = {}",
        settled.max_speed,
        0.02 * v_esc
    );
    assert!(settled.com_shift < 1e-6 * radius, "COM moved {} m", settled.com_shift);
}
