//! Self-gravity (docs/physics.md, "Self-gravity"): the tree against direct summation, the
//! potential energy of a uniform sphere, a Kepler orbit, momentum and energy with gravity on,
//! and bit-identical results for 1 and 2 threads.

use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use sph::eos::IdealGas;
use sph::gravity::{self, Field, Octree, Sources};
use sph::lattice::{push_uniform, sphere_points, Uniform};
use sph::{
    Domain, Eos, Fracture, Kernel, Material, ParticleInit, Particles, Rheology, RunConfig, SelfGravity,
    Simulation, Summation,
};
use std::f64::consts::PI;
use std::time::Instant;

/// CODATA 2018, as [`SelfGravity::default`] has it.
const G: f64 = 6.674_30e-11;

/// A particle set of owned arrays, to lend as [`Sources`].
struct Set {
    pos: Vec<Vector3<f64>>,
    mass: Vec<f64>,
    h: Vec<f64>,
}

impl Set {
    fn sources(&self) -> Sources<'_> {
        Sources { pos: &self.pos, mass: &self.mass, h: &self.h }
    }
}

/// A clustered random set of `n` particles (seeded): four Plummer (1911) spheres of different
/// scale radii (0.5–3 m), masses and particle masses, centred at random in a 20 m box, plus a
/// uniform background holding a fifth of the particles and a tenth of the mass. Each particle
/// gets the SPH smoothing length of its local density, h = 1.2 (m/ρ)^(1/3) (docs/physics.md's
/// 1.2 Δx with Δx = (m/ρ)^(1/3)), so the softening reaches about 58 neighbours as in a run.
/// Total mass 1e12 kg (relative errors do not depend on it).
fn clustered(n: usize, seed: u64) -> Set {
    let mut rng = Pcg64::seed_from_u64(seed);
    let box_size = 20.0;
    let total_mass = 1e12;
    let clusters = [(0.5, 0.15), (1.0, 0.25), (2.0, 0.2), (3.0, 0.3)];
    let mut set = Set { pos: Vec::with_capacity(n), mass: Vec::with_capacity(n), h: Vec::with_capacity(n) };
    let n_background = n / 5;
    let n_cluster = (n - n_background) / clusters.len();
    for (k, &(a, mass_fraction)) in clusters.iter().enumerate() {
        let centre = Vector3::from_fn(|_, _| rng.gen_range(0.2..0.8) * box_size);
        let count = if k + 1 == clusters.len() { n - n_background - n_cluster * k } else { n_cluster };
        let m_cluster = total_mass * mass_fraction;
        let m = m_cluster / count as f64;
        for _ in 0..count {
            // Plummer's cumulative mass M(<r)/M = r³/(r² + a²)^(3/2), inverted; cut at 5a.
            let r = loop {
                let u: f64 = rng.gen_range(1e-12..1.0);
                let r = a / (u.powf(-2.0 / 3.0) - 1.0).sqrt();
                if r < 5.0 * a {
                    break r;
                }
            };
            let dir = random_direction(&mut rng);
            let rho = 3.0 * m_cluster / (4.0 * PI * a.powi(3)) * (1.0 + r * r / (a * a)).powf(-2.5);
            set.pos.push(centre + dir * r);
            set.mass.push(m);
            set.h.push(1.2 * (m / rho).cbrt());
        }
    }
    let m = 0.1 * total_mass / n_background as f64;
    let rho = 0.1 * total_mass / box_size.powi(3);
    for _ in 0..n_background {
        set.pos.push(Vector3::from_fn(|_, _| rng.gen_range(0.0..box_size)));
        set.mass.push(m);
        set.h.push(1.2 * (m / rho).cbrt());
    }
    set
}

fn random_direction(rng: &mut Pcg64) -> Vector3<f64> {
    let z: f64 = rng.gen_range(-1.0..1.0);
    let phi: f64 = rng.gen_range(0.0..2.0 * PI);
    let s = (1.0 - z * z).sqrt();
    Vector3::new(s * phi.cos(), s * phi.sin(), z)
}

/// rms(|Δa|)/rms(|a|) and the 99th percentile of |Δa|/|a| of `approx` against `exact`.
fn force_errors(approx: &[Field], exact: &[Field]) -> (f64, f64) {
    let (mut num, mut den) = (0.0, 0.0);
    let mut rel: Vec<f64> = approx
        .iter()
        .zip(exact)
        .map(|(t, d)| {
            let e = (t.acceleration - d.acceleration).norm();
            let a = d.acceleration.norm();
            num += e * e;
            den += a * a;
            e / a
        })
        .collect();
    rel.sort_by(f64::total_cmp);
    let p99 = rel[((rel.len() - 1) as f64 * 0.99).round() as usize];
    ((num / den).sqrt(), p99)
}

fn tree_field(set: &Set, theta: f64) -> Vec<Field> {
    let src = set.sources();
    Octree::build(&src, theta, SelfGravity::default().leaf_size).field(Kernel::CubicSpline, G)
}

/// The tree against direct summation on 10 000 clustered particles.
///
/// The brief's bounds at θ = 0.5 (issue 4): rms(|Δa|)/rms(|a|) < 0.5% and the 99th
/// percentile of |Δa|/|a| below 2%; both must fall as θ falls (0.7 → 0.5 → 0.3). With θ = 0
/// every cell is opened and the tree sums the same pairs as direct summation, in another
/// order and in single precision (the tree's sums are f32, `gravity/octree.rs`): equal to
/// that rounding, 1e-5 relative (sums of 1e4 terms of relative rounding 6e-8, ε √N).
/// Measured with the group walk: rms 3.3e-4, 2.2e-4, 3.2e-5 and 99th percentiles 1.2e-3,
/// 6.7e-4, 1.2e-4 at θ = 0.7, 0.5, 0.3 (the per-particle walk before it: 1.1e-3, 5.7e-4,
/// 8.0e-5 and 2.9e-3, 1.5e-3, 2.3e-4); 1.1e-7 and 4.0e-7 at θ = 0.
#[test]
fn tree_matches_direct_summation_and_improves_as_theta_falls() {
    let set = clustered(10_000, 7);
    let src = set.sources();
    let exact = gravity::direct(&src, Kernel::CubicSpline, G);
    let mut last = (f64::INFINITY, f64::INFINITY);
    for theta in [0.7, 0.5, 0.3] {
        let (rms, p99) = force_errors(&tree_field(&set, theta), &exact);
        println!("θ = {theta}: rms {rms:.3e}, 99th percentile {p99:.3e}");
        assert!(
            rms < last.0 && p99 < last.1,
            "θ = {theta}: errors ({rms}, {p99}) did not fall from {last:?}"
        );
        if theta == 0.5 {
            assert!(rms < 5e-3, "rms error {rms} at θ = 0.5");
            assert!(p99 < 2e-2, "99th percentile {p99} at θ = 0.5");
        }
        last = (rms, p99);
    }
    let all = tree_field(&set, 0.0);
    let (rms, p99) = force_errors(&all, &exact);
    assert!(rms < 1e-5 && p99 < 1e-5, "θ = 0: {rms}, {p99}");
    let scale = exact.iter().map(|f| f.potential.abs()).fold(0.0, f64::max);
    for (t, d) in all.iter().zip(&exact) {
        assert!((t.potential - d.potential).abs() < 1e-5 * scale);
    }
}

/// A cold ideal gas (γ = 5/3): no strength, and a pressure only where the test gives it
/// energy, so gravity is the force that matters.
fn gas() -> Material {
    Material {
        name: "gas".into(),
        eos: Eos::IdealGas(IdealGas { gamma: 5.0 / 3.0 }),
        rheology: Rheology::Fluid,
        fracture: Fracture::None,
    }
}

/// A uniform lattice sphere of `radius` (m) at density `rho`, spacing `dx`, h = 1.2 Δx, as
/// body `body`.
fn lattice_sphere(
    p: &mut Particles,
    centre: Vector3<f64>,
    radius: f64,
    dx: f64,
    rho: f64,
    energy: f64,
    body: u32,
) {
    let u = Uniform {
        dx,
        h_over_dx: Kernel::CubicSpline.h_over_dx(),
        density: rho,
        energy,
        velocity: Vector3::zeros(),
        material: 0,
        body,
    };
    push_uniform(p, &sphere_points(centre, radius, dx), &u);
}

/// The potential energy of a uniform sphere, −3GM²/(5R), at two resolutions.
///
/// The lattice sphere of N particles of volume Δx³ is compared with the uniform sphere of the
/// same mass and volume, R = (3NΔx³/(4π))^(1/3). The SPH estimate differs from it at second
/// order in h/R: smoothing moves mass across the surface symmetrically (the first moment of a
/// symmetric kernel vanishes), and Φ is sampled at the particles rather than smoothed again,
/// an error ~h²∇²Φ/Φ ~ 4πGρh²/(GM/R) = 3(h/R)². At ~10k particles (R ≈ 11 h) that is ~2%:
/// the brief's bound. Halving Δx must shrink the error (the brief: it "converges with N").
/// Measured: +1.07% at 1 328 particles, +0.29% at 10 059 (a ratio of 3.7 for half the Δx:
/// second order).
#[test]
fn uniform_sphere_has_the_potential_energy_of_newton() {
    let rho = 2700.0;
    let radius = 10.0;
    let mut errors = Vec::new();
    for cells in [6.7, 13.4] {
        let dx = radius / cells;
        let mut p = Particles::default();
        lattice_sphere(&mut p, Vector3::zeros(), radius, dx, rho, 0.0, 0);
        let n = p.len();
        let mass: f64 = p.mass.iter().sum();
        let r_eq = (3.0 * n as f64 * dx.powi(3) / (4.0 * PI)).cbrt();
        let exact = -3.0 * G * mass * mass / (5.0 * r_eq);
        let config = RunConfig { self_gravity: Some(SelfGravity::default()), ..RunConfig::default() };
        let sim = Simulation::new(p, vec![gas()], config, Domain::open()).unwrap();
        let d = sim.diagnostics();
        let p = sim.particles();
        let direct =
            gravity::direct(&Sources { pos: &p.pos, mass: &p.mass, h: &p.h }, Kernel::CubicSpline, G);
        let w_direct =
            gravity::potential_energy(&p.mass, &direct.iter().map(|f| f.potential).collect::<Vec<_>>());
        let error = (d.potential_energy - exact) / exact.abs();
        println!(
            "N = {n}: W = {:.6e} J (direct {:.6e}), −3GM²/(5R) = {exact:.6e}, error {error:+.3e}",
            d.potential_energy, w_direct
        );
        // The tree's potential against direct summation: its rms force error at θ = 0.5 is
        // ~6e-4 and the potential, one order smoother, is better still; 1e-4 is ample.
        assert!(((d.potential_energy - w_direct) / w_direct).abs() < 1e-4);
        assert_eq!(d.total_energy, d.kinetic_energy + d.internal_energy + d.potential_energy);
        errors.push((n, error));
    }
    let (n_fine, fine) = errors[1];
    assert!(n_fine > 9_000, "{n_fine} particles");
    assert!(fine.abs() < 0.02, "error {fine} at {n_fine} particles");
    assert!(fine.abs() < errors[0].1.abs(), "error did not fall with N: {errors:?}");
}

/// What one Kepler run measured.
#[derive(Debug, Clone, Copy)]
struct Orbit {
    /// Time at which the separation vector crosses its start direction again (s).
    period: f64,
    /// |r(T) − r(0)| at the analytic period T (m): the drift along the orbit.
    drift: f64,
    /// |r| at that crossing (m): the periapsis distance after one orbit, the orbit's shape.
    periapsis: f64,
    steps: u64,
}

/// The cubic Hermite interpolant of x(t) between (t0, x0, v0) and (t1, x1, v1), at t:
/// exact to fourth order in t1 − t0.
fn hermite(
    t0: f64,
    x0: Vector3<f64>,
    v0: Vector3<f64>,
    t1: f64,
    x1: Vector3<f64>,
    v1: Vector3<f64>,
    t: f64,
) -> Vector3<f64> {
    let dt = t1 - t0;
    let s = (t - t0) / dt;
    let (s2, s3) = (s * s, s * s * s);
    x0 * (2.0 * s3 - 3.0 * s2 + 1.0)
        + v0 * (dt * (s3 - 2.0 * s2 + s))
        + x1 * (-2.0 * s3 + 3.0 * s2)
        + v1 * (dt * (s3 - s2))
}

/// Two single particles (2e6 and 1e6 kg) on a Kepler ellipse of semi-major axis a = 10 m and
/// eccentricity 0.5, started at periapsis in the centre-of-mass frame, with Courant number
/// `courant` (which scales the acceleration criterion C sqrt(h/|a|) that sets dt here).
/// Returns the run's figures, r_p and the period T.
fn kepler(courant: f64) -> (Orbit, f64, f64) {
    let (m1, m2) = (2e6, 1e6);
    let (a, e) = (10.0, 0.5);
    let gm = G * (m1 + m2);
    let r_p = a * (1.0 - e);
    let v_p = (gm * (1.0 + e) / r_p).sqrt();
    let period = 2.0 * PI * (a.powi(3) / gm).sqrt();
    // h = 0.01 m: the pair stays beyond 2h by a factor 250 (softening is irrelevant) and the
    // acceleration criterion gives ~540 steps per orbit at C = 0.3. A cold gas of u = 1e-12
    // J/kg has c ≈ 1e-6 m/s: its Courant limit (~1e3 s) never binds, and no SPH force acts
    // between particles that far apart.
    let mut p = Particles::default();
    for (m, share) in [(m1, -m2 / (m1 + m2)), (m2, m1 / (m1 + m2))] {
        p.push(ParticleInit {
            pos: Vector3::new(share * r_p, 0.0, 0.0),
            vel: Vector3::new(0.0, share * v_p, 0.0),
            mass: m,
            density: 1.0,
            energy: 1e-12,
            h: 0.01,
            material: 0,
            body: 0,
        });
    }
    let config = RunConfig {
        courant,
        self_gravity: Some(SelfGravity { summation: Summation::Direct, ..SelfGravity::default() }),
        ..RunConfig::default()
    };
    let mut sim = Simulation::new(p, vec![gas()], config, Domain::open()).unwrap();
    // The separation x₂ − x₁ and its rate, by particle id (reordering may swap the indices).
    let relative = |s: &Simulation| {
        let p = s.particles();
        let (i, j) = if p.id[0] == 0 { (0, 1) } else { (1, 0) };
        (s.time(), p.pos[j] - p.pos[i], p.vel[j] - p.vel[i])
    };
    let start = relative(&sim).1;
    // Step to T exactly (the last step clamped), then on to the next crossing of the start
    // direction (y from − to +), found on the cubic Hermite interpolant between steps.
    let mut prev = relative(&sim);
    let (mut drift, mut crossing, mut steps) = (None, None, 0);
    while drift.is_none() || crossing.is_none() {
        let dt_max = if drift.is_none() { period - sim.time() } else { f64::INFINITY };
        sim.step(dt_max).unwrap();
        let now = relative(&sim);
        if drift.is_none() && now.0 >= period * (1.0 - 1e-14) {
            drift = Some((now.1 - start).norm());
            steps = sim.steps();
        }
        if crossing.is_none() && prev.1.y < 0.0 && now.1.y >= 0.0 && now.1.x > 0.0 {
            let at = |t: f64| hermite(prev.0, prev.1, prev.2, now.0, now.1, now.2, t);
            let (mut lo, mut hi) = (prev.0, now.0);
            for _ in 0..100 {
                let mid = 0.5 * (lo + hi);
                if at(mid).y < 0.0 {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            crossing = Some((hi, at(hi).norm()));
        }
        prev = now;
    }
    let (t_cross, periapsis) = crossing.unwrap();
    (Orbit { period: t_cross, drift: drift.unwrap(), periapsis, steps }, r_p, period)
}

/// Two particles follow the Kepler orbit.
///
/// The integrator is second order: after a fixed time its error is K dt^p + O(dt^(p+1)) with
/// p = 2 for the phase along the orbit, which sets the period and the drift |r(T) − r(0)|.
/// The shape of the orbit (the periapsis distance after one orbit) is one order better, p = 3:
/// for a rotation at rate ω the amplification factor of a step, |1 + iωdt − (ωdt)²/2| =
/// 1 + (ωdt)⁴/8, changes the radius by O(dt⁴) per step and O(dt³) per orbit, while its phase
/// is off by (ωdt)³/6 per step, O(dt²) per orbit. The run is repeated with half the Courant
/// number (half of every step): each error must fall by 2^p, within [0.75, 1.33] × 2^p (the
/// O(dt^(p+1)) remainder and the adaptive step, dt ∝ r, blur the exact ratio; measured 4.03,
/// 4.03 and 7.99), and the error of the finer run must match its Richardson estimate
/// |X_fine − X_coarse|/(2^p − 1) within a factor 2. That bound fails if the runs converge to
/// anything but the Kepler orbit (a wrong G, softening acting, an SPH force between the
/// particles).
#[test]
fn two_bodies_follow_the_kepler_orbit() {
    let (coarse, r_p, period) = kepler(0.3);
    let (fine, _, _) = kepler(0.15);
    println!("C = 0.3: {coarse:?}\nC = 0.15: {fine:?}");
    assert!(fine.steps > coarse.steps, "halving C must add steps: {} and {}", coarse.steps, fine.steps);
    for (name, order, c, f, exact) in [
        ("period", 2, coarse.period - period, fine.period - period, period),
        ("drift", 2, coarse.drift, fine.drift, r_p),
        ("periapsis", 3, coarse.periapsis - r_p, fine.periapsis - r_p, r_p),
    ] {
        let (ec, ef) = (c.abs() / exact, f.abs() / exact);
        let expected = 2f64.powi(order);
        let richardson = (f - c).abs() / (expected - 1.0) / exact;
        println!(
            "{name}: relative errors {ec:.3e} (C = 0.3), {ef:.3e} (C = 0.15), ratio {:.2}; Richardson estimate {richardson:.3e}",
            ec / ef
        );
        assert!(
            (0.75 * expected..1.33 * expected).contains(&(ec / ef)),
            "{name}: error ratio {} for order {order}",
            ec / ef
        );
        assert!((0.5 * richardson..=2.0 * richardson).contains(&ef), "{name}: {ef} against {richardson}");
    }
}

/// Two cold gas spheres falling together and collapsing, in units G = 1 (a scaled problem:
/// radius 1 and 0.6, density 1, the larger of mass 4π/3), u = 0.05 (Evrard's 1988 cold
/// sphere: thermal energy a fiftieth of the binding energy), lattice spacing `dx`
/// (0.125: 2 600 particles).
fn falling_spheres(summation: Summation, courant: f64, dx: f64) -> Simulation {
    let mut p = Particles::default();
    lattice_sphere(&mut p, Vector3::zeros(), 1.0, dx, 1.0, 0.05, 0);
    lattice_sphere(&mut p, Vector3::new(2.2, 0.5, 0.3), 0.6, dx, 1.0, 0.05, 1);
    let gravity = SelfGravity { gravitational_constant: 1.0, summation, ..SelfGravity::default() };
    let config = RunConfig { courant, self_gravity: Some(gravity), ..RunConfig::default() };
    Simulation::new(p, vec![gas()], config, Domain::open()).unwrap()
}

/// The end of the momentum and energy runs: 0.8 of the spheres' free-fall time
/// (π/2) sqrt(R³/(2GM)) = 0.54, deep into the collapse, with the gas heated and the
/// artificial viscosity at work.
const T_FALL: f64 = 0.45;

/// What a falling-spheres run measured.
#[derive(Debug)]
struct Fall {
    /// max over steps of |Σ m v(t) − Σ m v(0)|.
    max_dp: f64,
    /// ∫ sqrt(M Σ m |a_g|²) dt over the run: the impulse scale of the gravitational force.
    impulse_scale: f64,
    /// max over steps of |E(t) − E(0)| / |W(0)|, E = kinetic + internal + potential.
    max_de: f64,
    steps: u64,
}

/// Runs the falling spheres to [`T_FALL`]; the impulse scale costs one more field per step
/// and is only summed when `impulse` is set.
fn fall(summation: Summation, courant: f64, dx: f64, impulse: bool) -> Fall {
    let mut sim = falling_spheres(summation, courant, dx);
    let d0 = sim.diagnostics();
    let p0 = Vector3::from(d0.momentum);
    let g = sim.config().self_gravity.unwrap();
    let mut out = Fall { max_dp: 0.0, impulse_scale: 0.0, max_de: 0.0, steps: 0 };
    while sim.time() < T_FALL {
        let p = sim.particles();
        let scale = if impulse {
            let field =
                gravity::field(&Sources { pos: &p.pos, mass: &p.mass, h: &p.h }, &g, Kernel::CubicSpline);
            let m_a2: f64 = p.mass.iter().zip(&field).map(|(m, f)| m * f.acceleration.norm_squared()).sum();
            (d0.mass * m_a2).sqrt()
        } else {
            0.0
        };
        let step = sim.step(T_FALL - sim.time()).unwrap();
        out.impulse_scale += scale * step.dt;
        let d = sim.diagnostics();
        out.max_dp = out.max_dp.max((Vector3::from(d.momentum) - p0).norm());
        out.max_de = out.max_de.max((d.total_energy - d0.total_energy).abs() / d0.potential_energy.abs());
    }
    out.steps = sim.steps();
    out
}

/// Linear momentum with gravity on.
///
/// Direct summation: the pair force uses h_ab = (h_a + h_b)/2 and is exactly antisymmetric,
/// like every SPH pair term, so Σ m v moves by rounding only: sums of ~2 600 terms per
/// particle of relative rounding ~1e-16, over 14 steps, against the impulse scale
/// ∫ M rms_m(a) dt: 1e-12 leaves three orders for the accumulation (measured 5e-16).
///
/// Tree: the force on a from a cell is not the reverse of the cell's particles' forces on a,
/// so the net force Σ m_a δa_a is the sum of the tree errors δa. By Cauchy–Schwarz
/// |Σ m_a δa_a| ≤ sqrt(M Σ m_a |δa_a|²) = ε M rms_m(a), with ε the mass-weighted rms
/// relative error of the tree, below 5e-3 at θ = 0.5 (the brief's bound, checked above; the
/// SPH forces add nothing), so |Δp(t)| ≤ 5e-3 ∫ M rms_m(a) dt. The errors of different
/// particles largely cancel, so the drift is far below the bound (measured 3.4e-5 of the
/// impulse scale).
#[test]
fn momentum_is_conserved_to_the_tree_accuracy() {
    let direct = fall(Summation::Direct, 0.3, 0.125, true);
    let tree = fall(Summation::Tree, 0.3, 0.125, true);
    println!("direct: {direct:?}, Δp/scale = {:.3e}", direct.max_dp / direct.impulse_scale);
    println!("tree: {tree:?}, Δp/scale = {:.3e}", tree.max_dp / tree.impulse_scale);
    assert!(direct.max_dp <= 1e-12 * direct.impulse_scale, "direct: {direct:?}");
    assert!(tree.max_dp <= 5e-3 * tree.impulse_scale, "tree: {tree:?}");
    // The tree must differ from direct summation, or the bound above tested nothing.
    assert!(tree.max_dp > 10.0 * direct.max_dp, "{tree:?} against {direct:?}");
}

/// Kinetic + internal + gravitational energy with gravity on.
///
/// With h fixed, direct summation's force is exactly −∇ of ½ Σ m Φ (the pair law is the
/// gradient of the pair potential; docs/physics.md's energy equation books the SPH work and the
/// viscous heating into u), so the total moves by the integrator's error alone, which falls
/// at the integrator's second order: halving every step must divide the largest error by at least 3.
/// (2² = 4 is reached only for small steps: the artificial viscosity switches on and off
/// with the sign of v_ab·x_ab, a kink in the right-hand side, and the ratio measured on
/// 630 particles is 3.0 from C = 0.15 to 0.075, 3.59 from 0.075 to 0.0375, the pair used
/// here, and 3.81 from 0.0375 to 0.01875; without viscosity 3.5, 3.69, 3.85.) A missing
/// factor ½ in the potential energy, or a potential inconsistent with the force, would
/// leave an error that does not fall.
#[test]
fn total_energy_with_gravity_converges_at_second_order() {
    let coarse = fall(Summation::Direct, 0.075, 0.2, false);
    let fine = fall(Summation::Direct, 0.0375, 0.2, false);
    println!("C = 0.075: {coarse:?}\nC = 0.0375: {fine:?}");
    assert!(coarse.max_de / fine.max_de > 3.0, "{coarse:?} {fine:?}");
}

/// The state after 10 steps of the falling spheres (tree gravity) as bits, on `threads`
/// threads.
fn fall_bits(threads: usize) -> Vec<u64> {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| {
        let mut sim = falling_spheres(Summation::Tree, 0.3, 0.125);
        for _ in 0..10 {
            sim.step(f64::INFINITY).unwrap();
        }
        let p = sim.particles();
        let d = sim.diagnostics();
        let mut bits: Vec<u64> = (0..p.len())
            .flat_map(|i| {
                p.pos[i]
                    .iter()
                    .chain(p.vel[i].iter())
                    .chain([&p.density[i], &p.energy[i]])
                    .map(|x| x.to_bits())
            })
            .chain((0..p.len()).map(|i| p.id[i] as u64))
            .collect();
        bits.extend([sim.time(), d.potential_energy, d.total_energy].map(f64::to_bits));
        bits
    })
}

/// One and two threads give bit-identical states with tree gravity on: the tree is built
/// serially in a fixed order and each particle sums its own field in the tree's order.
#[test]
fn gravity_is_bit_identical_for_one_and_two_threads() {
    assert!(fall_bits(1) == fall_bits(2), "states differ between 1 and 2 threads");
}

/// Times `f`, returning its value and the wall time in seconds.
fn timed<T>(f: impl FnOnce() -> T) -> (T, f64) {
    let start = Instant::now();
    let out = f();
    (out, start.elapsed().as_secs_f64())
}

/// The tree's accuracy and speed against direct summation at 10k and 100k particles of the
/// clustered set, for θ = 0.3, 0.5 and 0.7 (tree times include the build). At 100k the
/// direct sums are done for a random subset of 2 000 particles (each against all 100k), and
/// the full direct time is that time scaled by N/2000. Run with
/// `cargo test --release -p sph --test gravity gravity_speed_report -- --ignored --nocapture`.
///
/// Measured on two shared, loaded cores (timings ±50% between runs), θ = 0.5, leaf size 16:
/// 10k: rms 5.6e-4, 99% 1.8e-3, tree 0.22 s against 1.26 s direct (6×);
/// 100k: rms 4.3e-4, 99% 1.5e-3, tree 4.1 s against ~81 s direct (20×).
#[test]
#[ignore = "a report, not a check: prints timings"]
fn gravity_speed_report() {
    println!("threads: {}", rayon::current_num_threads());
    for n in [10_000usize, 100_000] {
        let set = clustered(n, 11);
        let src = set.sources();
        let subset: Vec<usize> = if n <= 10_000 {
            (0..n).collect()
        } else {
            let mut rng = Pcg64::seed_from_u64(5);
            rand::seq::index::sample(&mut rng, n, 2_000).into_vec()
        };
        let (exact, t_direct) = timed(|| {
            use rayon::prelude::*;
            subset
                .par_iter()
                .map(|&a| gravity::direct_at(&src, Kernel::CubicSpline, G, a))
                .collect::<Vec<_>>()
        });
        let t_direct_full = t_direct * n as f64 / subset.len() as f64;
        println!(
            "N = {n}: direct {t_direct:.3} s for {} particles (all N: {t_direct_full:.2} s)",
            subset.len()
        );
        for theta in [0.7, 0.5, 0.3] {
            let (tree, t_build) = timed(|| Octree::build(&src, theta, SelfGravity::default().leaf_size));
            let (fields, t_walk) = timed(|| tree.field(Kernel::CubicSpline, G));
            let picked: Vec<Field> = subset.iter().map(|&a| fields[a]).collect();
            let (rms, p99) = force_errors(&picked, &exact);
            let t_tree = t_build + t_walk;
            println!(
                "  θ = {theta}: rms {rms:.2e}, 99% {p99:.2e}; tree {t_tree:.3} s (build {t_build:.3} s, {} cells), {:.0}× faster than direct",
                tree.cells(),
                t_direct_full / t_tree
            );
        }
    }
}

/// The field of the default encounter's two bodies (lattice spheres of 150 and 100 km,
/// Δx = 9.6 km, h = 1.2 Δx, ~20.7k particles, touching at first contact) by the tree, best
/// of 15 builds and walks, with its rms force error against direct summation: the figure
/// gravity's share of a gravity-regime step follows (ARCHITECTURE.md, "Gravity").
/// `cargo test --release -p sph --test gravity encounter_bodies_speed_report -- --ignored --nocapture`
/// (add `RAYON_NUM_THREADS=1` for one thread).
#[test]
#[ignore = "a report, not a check: prints timings"]
fn encounter_bodies_speed_report() {
    let dx = 9_600.0;
    let mut pos = sphere_points(Vector3::zeros(), 150e3, dx);
    pos.extend(sphere_points(Vector3::new(0.0, 250e3, 0.0), 100e3, dx));
    let n = pos.len();
    let mass = vec![3000.0 * dx * dx * dx; n];
    let h = vec![1.2 * dx; n];
    let src = Sources { pos: &pos, mass: &mass, h: &h };
    let exact = gravity::direct(&src, Kernel::CubicSpline, G);
    println!("{n} particles, {} threads", rayon::current_num_threads());
    for theta in [0.5, 0.6, 0.7] {
        let mut best = f64::INFINITY;
        let mut fields = Vec::new();
        for _ in 0..15 {
            let (f, t) = timed(|| {
                Octree::build(&src, theta, SelfGravity::default().leaf_size).field(Kernel::CubicSpline, G)
            });
            fields = f;
            best = best.min(t);
        }
        let (mut num, mut den) = (0.0, 0.0);
        for (f, e) in fields.iter().zip(&exact) {
            num += (f.acceleration - e.acceleration).norm_squared();
            den += e.acceleration.norm_squared();
        }
        let mut best_step = f64::INFINITY;
        for _ in 0..15 {
            let leaf = SelfGravity::default().leaf_size;
            let (_, t) = timed(|| Octree::build(&src, theta, leaf).accelerations(Kernel::CubicSpline, G));
            best_step = best_step.min(t);
        }
        println!(
            "  θ = {theta}: {best:.4} s per build and field, {best_step:.4} s per build and accelerations (a step's), rms force error {:.2e}",
            (num / den).sqrt()
        );
    }
}

/// Settings that cannot work are refused at set-up, naming the setting: a periodic box (its
/// images would need Ewald summation), a negative opening angle, a non-positive G.
#[test]
fn unusable_gravity_settings_are_refused() {
    let mut p = Particles::default();
    lattice_sphere(&mut p, Vector3::zeros(), 1.0, 0.25, 1.0, 0.05, 0);
    let with = |g: SelfGravity, domain: Domain| {
        let config = RunConfig { self_gravity: Some(g), ..RunConfig::default() };
        Simulation::new(p.clone(), vec![gas()], config, domain)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default()
    };
    let mut periodic = Domain::open();
    periodic.periodic[0] = Some(sph::Periodic { lo: -2.0, hi: 2.0 });
    assert!(with(SelfGravity::default(), periodic).contains("open domain"));
    assert!(with(SelfGravity { opening_angle: -0.1, ..SelfGravity::default() }, Domain::open())
        .contains("opening_angle"));
    assert!(with(SelfGravity { gravitational_constant: 0.0, ..SelfGravity::default() }, Domain::open())
        .contains("gravitational_constant"));
    assert_eq!(with(SelfGravity::default(), Domain::open()), "");
}
