//! The Grady–Kipp damage model as docs/physics.md ("Fracture") fixes it: explicit Weibull
//! flaws, activation by the largest principal strain, growth at n_now 0.4 c_L / R_s (the flaws
//! active at the current strain, R_s = 2h) up to n_act/n_flaws, and the (1 − D) reduction of
//! tension and shear.

mod common;

use nalgebra::{Matrix3, Vector3};
use rand::SeedableRng;
use rand_pcg::Pcg64;
use sph::fracture::{largest_principal_value, seed_flaws, young_modulus, FlawTable, GradyKipp};
use sph::{Domain, Fracture, Material, Particles, RunConfig, Simulation};

/// ε_j = (j/(k V))^(1/m).
/// ε_j as the flaw table keeps it, in single precision (`sph::fracture::flaws`).
fn threshold(j: usize, k: f64, m: f64, volume: f64) -> f64 {
    f64::from((j as f64 / (k * volume)).powf(1.0 / m) as f32)
}

#[test]
fn flaw_count_thresholds_and_seed_reproduce() {
    let (n, volume, k, m) = (5000usize, 3.7, 5e34, 8.5);
    let lists = seed_flaws(n, volume, k, m, &mut Pcg64::seed_from_u64(42));
    let n_f = ((n as f64) * (n as f64).ln()).floor() as usize;
    let empty_after_draws = {
        // Particles that got no flaw in the first n_f draws each get one more: the total is
        // n_f plus the number of particles whose only flaw has j > n_f.
        let last = threshold(n_f, k, m, volume);
        lists.iter().filter(|l| l.len() == 1 && l[0] > last).count()
    };
    let total: usize = lists.iter().map(Vec::len).sum();
    assert_eq!(total, n_f + empty_after_draws);
    assert!(lists.iter().all(|l| !l.is_empty()), "every particle has a flaw");
    let mut all: Vec<f64> = lists.iter().flatten().copied().collect();
    all.sort_by(f64::total_cmp);
    for (j, t) in all.iter().enumerate() {
        assert_eq!(*t, threshold(j + 1, k, m, volume), "threshold {j} follows ε_j exactly");
    }
    for l in &lists {
        assert!(l.windows(2).all(|w| w[0] < w[1]), "each list ascends");
    }
    let again = seed_flaws(n, volume, k, m, &mut Pcg64::seed_from_u64(42));
    assert_eq!(lists, again, "a fixed seed reproduces the flaws bit for bit");
    let other = seed_flaws(n, volume, k, m, &mut Pcg64::seed_from_u64(43));
    assert_ne!(lists, other);
}

fn fracturing_basalt() -> Material {
    let mut m = common::elastic(common::basalt());
    m.fracture = Fracture::GradyKipp(GradyKipp { weibull_k: 5e34, weibull_m: 8.5 });
    m
}

/// A cube of basalt at rest, with explicit flaws on the particle nearest the centre.
fn cube_with_flawed_centre(flaws: &[f64]) -> (Simulation, usize) {
    cube_with_flawed_centre_in(flaws, RunConfig::default())
}

fn cube_with_flawed_centre_in(flaws: &[f64], config: RunConfig) -> (Simulation, usize) {
    let m = fracturing_basalt();
    let rho0 = m.eos.reference_density().unwrap();
    let mut p = Particles::default();
    let dx = 0.01;
    let points = sph::lattice::cubic_points(Vector3::repeat(-0.05), Vector3::repeat(0.05), dx, |_| true);
    sph::lattice::push_uniform(&mut p, &points, &sph::lattice::Uniform::at_rest(dx, rho0));
    let centre = (0..p.len()).min_by(|&a, &b| p.pos[a].norm().total_cmp(&p.pos[b].norm())).unwrap();
    let mut lists = vec![Vec::new(); p.len()];
    lists[centre] = flaws.to_vec();
    p.flaws = FlawTable::from_lists(&lists);
    let id = p.id[centre];
    let sim = Simulation::new(p, vec![m], config, Domain::open()).unwrap();
    let index = sim.particles().id.iter().position(|&i| i == id).unwrap();
    (sim, index)
}

/// Imposes a uniaxial deviatoric stress σ_xx = s (S = diag(2s/3, −s/3, −s/3) at P = −s/3,
/// i.e. σ = diag(s, 0, 0)) on every particle; the EOS pressure is set through the density.
fn impose_uniaxial_tension(sim: &mut Simulation, s: f64) {
    let m = sim.materials()[0].clone();
    let rho0 = m.eos.reference_density().unwrap();
    // Find ρ with P(ρ, 0) = −s/3 by bisection on the monotone cold curve.
    let density = common::density_at_pressure(&m.eos, -s / 3.0, 0.95 * rho0, rho0);
    let p = sim.particles_mut();
    for a in 0..p.len() {
        p.density[a] = density;
        p.stress[a] = sph::symmetric::Symmetric([2.0 * s / 3.0, -s / 3.0, -s / 3.0, 0.0, 0.0, 0.0]);
    }
}

/// No flaw activates until σ_max/((1 − D)E) crosses the weakest threshold; found here
/// within 1% by raising the imposed tension in steps of 0.2%. After activation the growth
/// rate is n_now · 0.4 c_L / R_s (R_s = 2h, the kernel support) to 1e-6 (rounding only).
#[test]
fn activation_threshold_and_growth_rate() {
    let m = fracturing_basalt();
    let k = m.eos.bulk_modulus().unwrap();
    let mu = m.rheology.cold_shear_modulus();
    let e = young_modulus(k, mu);
    let flaws = [1e-4, 2e-4, 4e-4];
    let (mut sim, c) = cube_with_flawed_centre(&flaws);
    let mut activated_at = None;
    for i in 0..1000 {
        let s = e * 0.5e-4 * (1.0 + 0.002 * i as f64);
        impose_uniaxial_tension(&mut sim, s);
        let rates = sim.rates().unwrap();
        let r = rates.particle[c];
        if r.active_flaws > 0 {
            activated_at = Some((s, r));
            break;
        }
        assert_eq!(r.ddamage_cbrt, 0.0, "no growth before activation");
    }
    let (s, r) = activated_at.expect("the weakest flaw activates");
    // The stress used is σ = −P_eos I + S with P_eos = −s/3 to bisection precision.
    let strain = s / e;
    assert!((strain / flaws[0] - 1.0).abs() < 0.01, "activated at ε = {strain}, weakest flaw {}", flaws[0]);
    assert_eq!(r.active_flaws, 1);
    let rho = sim.particles().density[c];
    let h = sim.particles().h[c];
    let expected = 0.4 * ((k + 4.0 * mu / 3.0) / rho).sqrt() / (2.0 * h);
    assert!((r.ddamage_cbrt / expected - 1.0).abs() < 1e-6, "rate {} vs {expected}", r.ddamage_cbrt);
}

/// Cracks grow with the flaws active at the current strain, n_now, and the largest count
/// reached, n_act, only caps D (Grady & Kipp 1980 as miluphcuda and OpenSPH integrate it;
/// docs/physics.md, "Fracture"). A particle pulled past two of its three flaws grows at
/// 2 c_g/R_s; released (unstressed, at rest, at the reference density), it keeps D to the bit
/// and n_act = 2 over several steps; pulled again past the weakest flaw only, it grows at
/// c_g/R_s, half the rate, while D may still rise to the cap n_act/n_flaws = 2/3, above the
/// 1/3 that n_now alone would allow. The rates are checked to 1e-6 (rounding only).
#[test]
fn growth_stops_on_unloading_and_the_cap_follows_the_maximum() {
    let m = fracturing_basalt();
    let k = m.eos.bulk_modulus().unwrap();
    let mu = m.rheology.cold_shear_modulus();
    let e = young_modulus(k, mu);
    let rho0 = m.eos.reference_density().unwrap();
    let (mut sim, c) = cube_with_flawed_centre(&[1e-4, 2e-4, 4e-4]);
    let growth = |sim: &Simulation, n: f64| {
        let p = sim.particles();
        n * 0.4 * ((k + 4.0 * mu / 3.0) / p.density[c]).sqrt() / (2.0 * p.h[c])
    };
    impose_uniaxial_tension(&mut sim, 2.5e-4 * e);
    let r = sim.rates().unwrap().particle[c];
    assert_eq!(r.active_flaws, 2);
    assert!((r.ddamage_cbrt / growth(&sim, 2.0) - 1.0).abs() < 1e-6, "two flaws grow at twice c_g/R_s");
    for _ in 0..3 {
        sim.step(1e-7).unwrap();
    }
    let grown = sim.particles().damage_cbrt[c];
    assert!(grown > 0.0, "loaded, the crack grew");
    assert_eq!(sim.particles().active_flaws[c], 2);

    let p = sim.particles_mut();
    for a in 0..p.len() {
        p.density[a] = rho0;
        p.energy[a] = 0.0;
        p.stress[a] = sph::symmetric::Symmetric::default();
        p.vel[a] = Vector3::zeros();
    }
    assert_eq!(sim.rates().unwrap().particle[c].ddamage_cbrt, 0.0, "unloaded, nothing grows");
    for _ in 0..5 {
        sim.step(1e-7).unwrap();
        assert_eq!(sim.particles().damage_cbrt[c], grown, "released, D stays where it was");
        assert_eq!(sim.particles().active_flaws[c], 2, "n_act keeps its maximum");
    }

    impose_uniaxial_tension(&mut sim, 1.5e-4 * e);
    let r = sim.rates().unwrap().particle[c];
    assert_eq!(r.active_flaws, 2, "n_act keeps its maximum");
    assert!((r.ddamage_cbrt / growth(&sim, 1.0) - 1.0).abs() < 1e-6, "one flaw active now: c_g/R_s");
    let third = (1.0f64 / 3.0).cbrt();
    let cap = (2.0f64 / 3.0).cbrt();
    sim.particles_mut().damage_cbrt[c] = third;
    sim.step(1e-6).unwrap();
    let d = sim.particles().damage_cbrt[c];
    assert!(d > third && d <= cap, "D^(1/3) = {d}: above n_now's 1/3 ({third}), at most n_act's 2/3 ({cap})");
}

/// D stops at n_act/n_flaws: with one of three flaws active, a step cannot take D above 1/3.
#[test]
fn damage_stops_at_its_cap() {
    let m = fracturing_basalt();
    let e = young_modulus(m.eos.bulk_modulus().unwrap(), m.rheology.cold_shear_modulus());
    let (mut sim, c) = cube_with_flawed_centre(&[1e-4, 1e-2, 2e-2]);
    impose_uniaxial_tension(&mut sim, 2e-4 * e);
    let cap = (1.0f64 / 3.0).cbrt();
    sim.particles_mut().damage_cbrt[c] = cap - 1e-3;
    sim.step(1e-6).unwrap();
    let p = sim.particles();
    assert_eq!(p.active_flaws[c], 1);
    assert!(p.damage_cbrt[c] <= cap, "D^(1/3) = {} above the cap {cap}", p.damage_cbrt[c]);
    assert!(p.damage_cbrt[c] > cap - 1e-3, "damage grew");
}

/// The pressure used is (1 − D) P in tension and P in compression (to rounding).
#[test]
fn damage_reduces_tension_and_shear() {
    let (mut sim, c) = cube_with_flawed_centre(&[1.0]);
    let m = sim.materials()[0].clone();
    let rho0 = m.eos.reference_density().unwrap();
    for (rho, tension) in [(0.999 * rho0, true), (1.001 * rho0, false)] {
        let p_eos = m.eos.pressure_sound_speed_from_density_energy(rho, 0.0).pressure;
        assert_eq!(p_eos < 0.0, tension);
        let p = sim.particles_mut();
        for a in 0..p.len() {
            p.density[a] = rho;
        }
        let d: f64 = 0.6;
        p.damage_cbrt[c] = d.cbrt();
        let damage = p.damage_cbrt[c].powi(3);
        let rates = sim.rates().unwrap();
        let expected = if tension { (1.0 - damage) * p_eos } else { p_eos };
        assert!((rates.pressure[c] - expected).abs() <= 1e-12 * p_eos.abs());
    }
}

/// A fully damaged cube pulled apart carries no tension: particles with D = 1 feel no
/// pressure gradient from tension and no deviatoric stress.
#[test]
fn fully_damaged_material_carries_no_tension() {
    let (mut sim, _) = cube_with_flawed_centre(&[1.0]);
    impose_uniaxial_tension(&mut sim, 1e8);
    {
        let p = sim.particles_mut();
        p.damage_cbrt.iter_mut().for_each(|d| *d = 1.0);
    }
    let rates = sim.rates().unwrap();
    assert!(rates.pressure.iter().all(|&pr| pr == 0.0), "no tension at D = 1");
    assert!(rates.particle.iter().all(|r| r.dvel.norm() == 0.0), "no force from a fully damaged solid");
}

/// A thin basalt bar pulled at its ends (initial velocity v = ε̇ x, so the ends separate):
/// tension builds in the bar. The first flaw to activate is a deliberately weak one placed
/// off-centre, and it activates when its particle's strain σ_max/E crosses its threshold
/// (1e-4), far below the strong flaws (1e-3). Once the material is fully damaged the bar
/// carries no tension: no pressure is negative, and the ends keep their speed.
#[test]
fn thin_bar_pulled_at_its_ends() {
    let m = fracturing_basalt();
    let rho0 = m.eos.reference_density().unwrap();
    let e = young_modulus(m.eos.bulk_modulus().unwrap(), m.rheology.cold_shear_modulus());
    let dx = 0.01;
    let half_length = 0.3;
    let mut p = Particles::default();
    let points = sph::lattice::cubic_points(
        Vector3::new(-half_length, -0.02, -0.02),
        Vector3::new(half_length, 0.02, 0.02),
        dx,
        |_| true,
    );
    let uniform = sph::lattice::Uniform::at_rest(dx, rho0);
    sph::lattice::push_uniform(&mut p, &points, &uniform);
    let strain_rate = 200.0;
    for a in 0..p.len() {
        p.vel[a] = Vector3::new(strain_rate * p.pos[a].x, 0.0, 0.0);
    }
    let site = Vector3::new(0.05, 0.0, 0.0);
    let weak =
        (0..p.len()).min_by(|&a, &b| (p.pos[a] - site).norm().total_cmp(&(p.pos[b] - site).norm())).unwrap();
    let lists: Vec<Vec<f64>> =
        (0..p.len()).map(|a| if a == weak { vec![1e-4, 2e-3] } else { vec![1e-3, 2e-3] }).collect();
    p.flaws = FlawTable::from_lists(&lists);
    let weak_id = p.id[weak];
    let mut sim = Simulation::new(p, vec![m.clone()], RunConfig::default(), Domain::open()).unwrap();
    let mut first = None;
    while first.is_none() && sim.steps() < 5000 {
        sim.step(f64::INFINITY).unwrap();
        let p = sim.particles();
        let activated: Vec<usize> = (0..p.len()).filter(|&a| p.active_flaws[a] > 0).collect();
        if let Some(&a) = activated.first() {
            assert_eq!(activated.len(), 1, "only the weak flaw activates first");
            let pressure = m.eos.pressure_sound_speed_from_density_energy(p.density[a], p.energy[a]).pressure;
            let strain =
                largest_principal_value(&(p.stress[a].to_matrix() - Matrix3::identity() * pressure)) / e;
            assert!((1e-4..1e-3).contains(&strain), "activated at strain {strain}");
            first = Some(p.id[a]);
        }
    }
    assert_eq!(first, Some(weak_id), "damage starts at the weak flaw");
    // Fully damaged: every flaw active (the cap n_act/n_flaws is then 1) and D = 1.
    let p = sim.particles_mut();
    p.active_flaws.iter_mut().for_each(|n| *n = 2);
    p.damage_cbrt.iter_mut().for_each(|d| *d = 1.0);
    let end_speeds = |sim: &Simulation| -> Vec<f64> {
        let p = sim.particles();
        let mut v: Vec<(u32, f64)> = (0..p.len())
            .filter(|&a| p.pos[a].x.abs() > half_length - dx)
            .map(|a| (p.id[a], p.vel[a].x.abs()))
            .collect();
        v.sort_by_key(|x| x.0);
        v.into_iter().map(|x| x.1).collect()
    };
    let before = end_speeds(&sim);
    let rates = sim.rates().unwrap();
    assert!(rates.pressure.iter().all(|&pr| pr >= 0.0), "no tension in fully damaged material");
    for _ in 0..5 {
        sim.step(f64::INFINITY).unwrap();
    }
    let after = end_speeds(&sim);
    assert_eq!(before.len(), after.len());
    for (b, a) in before.iter().zip(&after) {
        assert!((a - b).abs() <= 1e-9 * b, "the ends are still pulled back: {b} -> {a}");
    }
}

/// The optional cap on the change of D^(1/3) per step bounds the larger of the last step's
/// predictor and corrector rates: a particle that grew at the start of a step and was
/// unloaded by its end (its corrector rate zero) still limits the next step to
/// max_change/rate; one step later, both rates zero, it limits nothing. The particle is
/// unloaded between steps through a checkpoint, which keeps the rates the next step starts
/// from.
///
/// The cap is taken globally here (`damage_substeps = 1`), where it is the step itself;
/// under local time steps the same bound picks the particles that take sub-steps
/// (`local_time_steps_sub_step_the_particle_the_cap_limits`).
#[test]
fn the_damage_cap_bounds_the_larger_of_the_last_steps_two_rates() {
    let max_change = 1e-3;
    let config =
        RunConfig { max_damage_change: Some(max_change), damage_substeps: 1, ..RunConfig::default() };
    let m = fracturing_basalt();
    let e = young_modulus(m.eos.bulk_modulus().unwrap(), m.rheology.cold_shear_modulus());
    let rho0 = m.eos.reference_density().unwrap();
    let (mut sim, c) = cube_with_flawed_centre_in(&[1e-4, 2e-4, 4e-4], config);
    impose_uniaxial_tension(&mut sim, 2.5e-4 * e);
    let loaded = sim.rates().unwrap().particle[c].ddamage_cbrt;
    assert!(loaded > 0.0);
    let first = sim.step(f64::INFINITY).unwrap();
    assert_eq!((first.limit, first.limiting_particle), (sph::StepLimit::Damage, Some(c)));
    assert!((first.dt * loaded / max_change - 1.0).abs() < 1e-6);

    let mut cp = sim.checkpoint();
    for a in 0..cp.particles.len() {
        cp.particles.density[a] = rho0;
        cp.particles.energy[a] = 0.0;
        cp.particles.stress[a] = sph::symmetric::Symmetric::default();
        cp.particles.vel[a] = Vector3::zeros();
    }
    let mut sim = Simulation::from_checkpoint(cp).unwrap();
    let growing = sim.step(f64::INFINITY).unwrap();
    assert_eq!(growing.limit, sph::StepLimit::Damage, "the step starts from the loaded rates");
    let unloaded = sim.checkpoint().rates.unwrap();
    assert_eq!(unloaded.particle[c].ddamage_cbrt, 0.0, "the corrector saw no load");
    let next = sim.step(f64::INFINITY).unwrap();
    assert_eq!(
        (next.limit, next.limiting_particle),
        (sph::StepLimit::Damage, Some(c)),
        "the predictor's rate still limits"
    );
    let bound = unloaded.damage_rate_bound[c];
    assert!(bound > 0.0 && (next.dt * bound / max_change - 1.0).abs() < 1e-6);
    let after = sim.step(f64::INFINITY).unwrap();
    assert_ne!(after.limit, sph::StepLimit::Damage, "both rates zero: no damage limit");
}

/// Under local time steps (the default) the particle the cap limits does not shorten the
/// step: the step is what the other criteria allow, and the particle with its neighbours takes
/// n sub-steps of at most its damage step max_change/rate (n = ⌈dt/dt_d⌉; the growth at the
/// step's predicted end, at least the start's here, can only shorten dt_d).
#[test]
fn local_time_steps_sub_step_the_particle_the_cap_limits() {
    let probe = {
        let (mut sim, c) = cube_with_flawed_centre_in(&[1e-4, 2e-4, 4e-4], RunConfig::default());
        let m = fracturing_basalt();
        let e = young_modulus(m.eos.bulk_modulus().unwrap(), m.rheology.cold_shear_modulus());
        impose_uniaxial_tension(&mut sim, 2.5e-4 * e);
        let loaded = sim.rates().unwrap().particle[c].ddamage_cbrt;
        let free = Simulation::from_checkpoint(sph::Checkpoint {
            config: RunConfig { max_damage_change: None, ..RunConfig::default() },
            ..sim.checkpoint()
        })
        .unwrap()
        .step(f64::INFINITY)
        .unwrap();
        (loaded, free.dt, free.limit)
    };
    let (loaded, dt_free, limit_free) = probe;
    assert!(loaded > 0.0);
    // A cap that allows a quarter of the free step at the particle's rate.
    let max_change = 0.25 * dt_free * loaded;
    let config = RunConfig { max_damage_change: Some(max_change), ..RunConfig::default() };
    let m = fracturing_basalt();
    let e = young_modulus(m.eos.bulk_modulus().unwrap(), m.rheology.cold_shear_modulus());
    let (mut sim, _) = cube_with_flawed_centre_in(&[1e-4, 2e-4, 4e-4], config);
    impose_uniaxial_tension(&mut sim, 2.5e-4 * e);
    let step = sim.step(f64::INFINITY).unwrap();
    assert_eq!((step.dt, step.limit), (dt_free, limit_free), "the step is the other criteria's");
    assert!(
        step.substeps >= 4 && step.substeps <= RunConfig::default().damage_substeps,
        "{} sub-steps",
        step.substeps
    );
    assert!(step.dt / f64::from(step.substeps) <= max_change / loaded * (1.0 + 1e-12));
    assert!(step.fine_particles > 1, "the particle's neighbours take its sub-steps: {}", step.fine_particles);
}
