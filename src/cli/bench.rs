//! `collide bench`: the solver's speed on a basalt sphere with full solid physics.
//!
//! The set-up exercises every term of an impact run except fracture: the seed's basalt
//! (Tillotson EOS, Hooke + Jaumann, von Mises), the corrected velocity gradient and
//! artificial viscosity, on a simple cubic lattice with h = 1.2 Δx (≈ 57 neighbours
//! inside). A smooth velocity perturbation of 1 m/s keeps every rate non-zero.

use clap::Args;
use nalgebra::Vector3;
use serde_json::json;
use sph::lattice::{push_uniform, sphere_points, Uniform};
use sph::{Domain, Kernel, Particles, RunConfig, Simulation};
use std::time::Instant;

#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Approximate number of particles in the sphere.
    #[arg(long, default_value_t = 40_000)]
    particles: usize,
    /// Number of time steps to time.
    #[arg(long, default_value_t = 20)]
    steps: u64,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
}

/// Evaluations of the right-hand side per step of Heun's predictor–corrector.
const EVALUATIONS_PER_STEP: u64 = 2;

pub fn run(args: &BenchArgs) -> anyhow::Result<serde_json::Value> {
    anyhow::ensure!(args.particles >= 100, "--particles must be at least 100, got {}", args.particles);
    anyhow::ensure!(args.steps >= 1, "--steps must be at least 1");
    let threads = args.threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    anyhow::ensure!(threads >= 1, "--threads must be at least 1");
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build()?;
    let basalt = impact::materials::builtin("basalt").expect("basalt is a built-in material");
    pool.install(|| {
        let dx = 1.0;
        let radius = dx * (3.0 * args.particles as f64 / (4.0 * std::f64::consts::PI)).cbrt();
        let rho0 = basalt.eos.reference_density().expect("basalt has ρ0");
        let mut p = Particles::default();
        let points = sphere_points(Vector3::zeros(), radius, dx);
        let uniform = Uniform {
            dx,
            h_over_dx: Kernel::CubicSpline.h_over_dx(),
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
        let start = Instant::now();
        let mut neighbours = 0.0;
        for _ in 0..args.steps {
            neighbours += sim.step(f64::INFINITY)?.neighbours_mean;
        }
        let wall = start.elapsed().as_secs_f64();
        Ok(json!({
            "particles": n,
            "neighbours_mean": neighbours / args.steps as f64,
            "steps": args.steps,
            "derivative_evaluations_per_step": EVALUATIONS_PER_STEP,
            "wall_seconds": wall,
            "particle_steps_per_second": n as f64 * args.steps as f64 / wall,
            "threads": threads,
            "peak_rss_bytes": super::peak_rss_bytes(),
        }))
    })
}
