//! The force of b on a is minus the force of a on b, with every term on (full stress,
//! artificial viscosity, artificial stress): the pair rule and ∇_a W_ab = −∇_b W_ba make
//! each pair term antisymmetric, so Σ_a m_a dv_a/dt vanishes to rounding.

mod common;

use nalgebra::{Matrix3, Vector3};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use sph::{ArtificialStress, Domain, Particles, RunConfig, Simulation};

fn random_symmetric_traceless(rng: &mut Pcg64, scale: f64) -> Matrix3<f64> {
    let mut m = Matrix3::from_fn(|_, _| rng.gen_range(-1.0..1.0) * scale);
    m = (m + m.transpose()) * 0.5;
    let t = m.trace() / 3.0;
    m - Matrix3::identity() * t
}

fn total_force(config: RunConfig, n_side: usize, seed: u64) -> (Vector3<f64>, f64) {
    let basalt = common::elastic(common::basalt());
    let mut rng = Pcg64::seed_from_u64(seed);
    let dx = 0.1;
    let mut p = Particles::default();
    common::sphere(&mut p, Vector3::zeros(), dx * n_side as f64 / 2.0, dx, &basalt, 0);
    for i in 0..p.len() {
        p.pos[i] += Vector3::new(rng.gen(), rng.gen(), rng.gen()) * (0.2 * dx);
        p.vel[i] = Vector3::new(rng.gen(), rng.gen(), rng.gen()) * 50.0 - Vector3::repeat(25.0);
        p.density[i] *= rng.gen_range(0.97..1.03);
        p.h[i] *= rng.gen_range(0.9..1.1);
        p.mass[i] *= rng.gen_range(0.8..1.2);
        p.stress[i] = sph::symmetric::Symmetric::from_upper(&random_symmetric_traceless(&mut rng, 1e8));
    }
    let sim = Simulation::new(p, vec![basalt], config, Domain::open()).unwrap();
    let rates = sim.rates().unwrap();
    let p = sim.particles();
    let mut sum = Vector3::zeros();
    let mut scale = 0.0;
    for (a, r) in rates.particle.iter().enumerate() {
        sum += r.dvel * p.mass[a];
        scale += (r.dvel * p.mass[a]).norm();
    }
    (sum, scale)
}

/// |Σ m a| / Σ |m a| at the level of double rounding: each pair's two contributions are
/// the same products in a different order (≲ 1e-16 relative each) and sum over ~10⁵
/// pairs with random signs, so 1e-13 holds with a wide margin, while a single
/// non-antisymmetric term would show at 1e-3 or more.
#[test]
fn pair_forces_cancel() {
    let configs = [
        RunConfig::default(),
        RunConfig { artificial_stress: Some(ArtificialStress::default()), ..RunConfig::default() },
    ];
    for (k, config) in configs.into_iter().enumerate() {
        let (sum, scale) = total_force(config, 10, 7 + k as u64);
        assert!(scale > 0.0);
        assert!(sum.norm() / scale < 1e-13, "config {k}: |Σ m a|/Σ|m a| = {}", sum.norm() / scale);
    }
}
