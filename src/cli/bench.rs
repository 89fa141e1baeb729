//! `collide bench`: the solver's speed, as one JSON object.
//!
//! Without `--scenario`, a basalt sphere with full solid physics except fracture: the seed's
//! basalt (Tillotson EOS, Hooke + Jaumann, von Mises), the corrected velocity gradient and
//! artificial viscosity, on a simple cubic lattice with h = 1.2 Δx (≈ 57 neighbours inside),
//! for a fixed number of steps. A smooth velocity perturbation of 1 m/s keeps every rate
//! non-zero.
//!
//! With `--scenario FILE`, that scenario's run from its initial state to its end time (the
//! build, and the relaxation of self-gravitating bodies, are timed apart), with the steps by
//! limiting criterion, the damaged mass fractions and the energy conservation at the end:
//! what a change of the time-step criteria must keep.
//!
//! Particle-evaluations per second per core counts every derivative evaluation of every
//! particle, divided by the wall time and the threads.

use clap::Args;
use impact::run::damaged_mass_fractions;
use impact::scenario::Scenario;
use nalgebra::Vector3;
use serde_json::json;
use sph::lattice::{push_uniform, sphere_points, Uniform};
use sph::{Domain, Kernel, Particles, RunConfig, Simulation};
use std::collections::BTreeMap;
use std::ops::ControlFlow;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Approximate number of particles in the sphere (without --scenario).
    #[arg(long, default_value_t = 40_000)]
    particles: usize,
    /// Number of time steps to time (without --scenario).
    #[arg(long, default_value_t = 20)]
    steps: u64,
    /// Smoothing length over lattice spacing of the sphere (without --scenario); the cubic
    /// spline's default 1.2 gives ≈ 52 neighbours on average, 1.25 ≈ 74 (a simple cubic
    /// lattice has no count between: its next shell of 24 points lies at √6 Δx, which
    /// 2h passes at h = 1.225 Δx).
    #[arg(long)]
    h_over_dx: Option<f64>,
    /// Time a scenario's whole run instead (TOML; see `scenarios/`).
    #[arg(long, conflicts_with_all = ["particles", "steps", "h_over_dx"])]
    scenario: Option<PathBuf>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
}

pub fn run(args: &BenchArgs) -> anyhow::Result<serde_json::Value> {
    let threads = args.threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    crate::cli::with_threads(Some(threads), || match &args.scenario {
        Some(path) => scenario(path, threads),
        None => sphere(args, threads),
    })
}

fn sphere(args: &BenchArgs, threads: usize) -> anyhow::Result<serde_json::Value> {
    anyhow::ensure!(args.particles >= 100, "--particles must be at least 100, got {}", args.particles);
    anyhow::ensure!(args.steps >= 1, "--steps must be at least 1");
    let h_over_dx = args.h_over_dx.unwrap_or(Kernel::CubicSpline.h_over_dx());
    anyhow::ensure!(
        h_over_dx.is_finite() && (0.5..=3.0).contains(&h_over_dx),
        "--h-over-dx must lie in [0.5, 3], got {h_over_dx}"
    );
    let basalt = impact::materials::builtin("basalt").expect("basalt is a built-in material");
    let dx = 1.0;
    let radius = dx * (3.0 * args.particles as f64 / (4.0 * std::f64::consts::PI)).cbrt();
    let rho0 = basalt.eos.reference_density().expect("basalt has ρ0");
    let mut p = Particles::default();
    let points = sphere_points(Vector3::zeros(), radius, dx);
    let uniform = Uniform {
        dx,
        h_over_dx,
        density: rho0,
        energy: 0.0,
        velocity: Vector3::zeros(),
        material: 0,
        body: 0,
    };
    push_uniform(&mut p, &points, &uniform);
    let k = std::f64::consts::PI / radius;
    for (v, x) in p.vel.iter_mut().zip(&p.pos) {
        *v = Vector3::new((k * x.x).sin(), (k * x.y).sin(), (k * x.z).sin());
    }
    let n = p.len();
    let mut sim = Simulation::new(p, vec![basalt], RunConfig::default(), Domain::open())?;
    // The first step evaluates the initial state as well; it is timed apart, so that the
    // figure is that of the steps of a long run.
    sim.step(f64::INFINITY)?;
    let before = sim.evaluations();
    let start = Instant::now();
    let mut neighbours = 0.0;
    for _ in 0..args.steps {
        neighbours += sim.step(f64::INFINITY)?.neighbours_mean;
    }
    let wall = start.elapsed().as_secs_f64();
    let evaluations = sim.evaluations() - before;
    let peak = super::peak_rss_bytes();
    Ok(json!({
        "particles": n,
        "neighbours_mean": neighbours / args.steps as f64,
        "steps": args.steps,
        "evaluations": evaluations,
        "derivative_evaluations_per_step": evaluations as f64 / args.steps as f64,
        "wall_seconds": wall,
        "particle_steps_per_second": n as f64 * args.steps as f64 / wall,
        "particle_evaluations_per_second_per_core": n as f64 * evaluations as f64 / wall / threads as f64,
        "threads": threads,
        "peak_rss_bytes": peak,
        "peak_rss_bytes_per_particle": peak.map(|b| b as f64 / n as f64),
    }))
}

fn scenario(path: &std::path::Path, threads: usize) -> anyhow::Result<serde_json::Value> {
    let text = std::fs::read_to_string(path).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    let origin = path.display().to_string();
    let built = Instant::now();
    let mut ic = Scenario::from_toml_str(&text, &origin)?.build(&origin)?;
    let build_seconds = built.elapsed().as_secs_f64();
    // The solver's memory alone: the run takes the initial particles (the CLI and the
    // coupling keep a copy for their books, which this does not count).
    let particles = std::mem::take(&mut ic.particles);
    let mut sim = Simulation::new(particles, ic.materials.clone(), ic.config.clone(), ic.domain)?
        .with_start_time(ic.start_time);
    let n = sim.particles().len();
    let d0 = sim.diagnostics();
    let mut steps_by_limit: BTreeMap<&'static str, u64> = BTreeMap::new();
    let mut neighbours = 0.0;
    let (mut stepped, mut substeps, mut fine) = (0u64, 0u64, 0u64);
    let start = Instant::now();
    sim.run(ic.end_time, |p| {
        *steps_by_limit.entry(p.step.limit.name()).or_default() += 1;
        neighbours += p.step.neighbours_mean;
        if p.step.substeps > 1 {
            stepped += 1;
            substeps += u64::from(p.step.substeps);
            fine += p.step.fine_particles as u64;
        }
        ControlFlow::Continue(())
    })?;
    let wall = start.elapsed().as_secs_f64();
    let d1 = sim.diagnostics();
    let steps = sim.steps();
    let evaluations = sim.evaluations();
    let (region_evaluations, region_particles) = sim.region_evaluations();
    let p = sim.particles();
    let half = damaged_mass_fractions(p, ic.bodies.len(), 0.5);
    let most = damaged_mass_fractions(p, ic.bodies.len(), 0.9);
    let damage: Vec<_> = ic
        .bodies
        .iter()
        .zip(half.iter().zip(&most))
        .map(|(b, (h, m))| json!({"body": b.name, "mass_fraction_d_above_0_5": h, "mass_fraction_d_above_0_9": m}))
        .collect();
    let energy_scale = d0.kinetic_energy + d0.internal_energy.abs() + d0.potential_energy.abs();
    let peak = super::peak_rss_bytes();
    Ok(json!({
        "scenario": ic.name,
        "particles": n,
        "neighbours_mean": neighbours / steps.max(1) as f64,
        "simulated_seconds": ic.end_time - ic.start_time,
        "steps": steps,
        "steps_by_limit": steps_by_limit,
        "evaluations": evaluations,
        "derivative_evaluations_per_step": evaluations as f64 / steps.max(1) as f64,
        "fracturing_region": {
            "steps_with_substeps": stepped,
            "substeps_mean": substeps as f64 / stepped.max(1) as f64,
            "fine_particles_mean": fine as f64 / stepped.max(1) as f64,
            "evaluations": region_evaluations,
            "particle_evaluations": region_particles,
        },
        "neighbour_list_builds": sim.list_builds(),
        "build_seconds": build_seconds,
        "wall_seconds": wall,
        "particle_evaluations_per_second_per_core":
            (n as f64 * evaluations as f64 + region_particles as f64) / wall / threads as f64,
        "threads": threads,
        "peak_rss_bytes": peak,
        "peak_rss_bytes_per_particle": peak.map(|b| b as f64 / n as f64),
        "damage": damage,
        "energy_change_relative": (d1.total_energy - d0.total_energy) / energy_scale,
        "momentum_change_relative": momentum_change(&d0, &d1),
    }))
}

/// |p₁ − p₀| over the momentum scale Σ m|v| of the start.
fn momentum_change(d0: &sph::Diagnostics, d1: &sph::Diagnostics) -> f64 {
    let dp: f64 = (0..3).map(|k| (d1.momentum[k] - d0.momentum[k]).powi(2)).sum::<f64>().sqrt();
    dp / d0.momentum_scale
}
