//! A plane compressive pulse in basalt reaching an ice layer: what a material interface
//! transmits and reflects, with both forms of the continuity equation (docs/physics.md,
//! "Equations").
//!
//! Set-up. A slab on the simple cubic lattice, periodic in y and z (6 Δx across, as in
//! `elastic_waves.rs`, so that the motion is uniaxial strain), open in x: elastic basalt for
//! x < 0 (200 Δx), elastic ice for x > 0 (100 Δx), every particle of mass ρ0 Δx³ of its own
//! material. In the basalt, a right-going simple wave of linear elasticity, Gaussian in
//! compressive strain, ε(x) = ε₀ exp(−(x − x₀)²/2s²), s = 8 Δx, x₀ = −82 Δx, ε₀ = 1e-2 (about
//! 0.5 GPa: strong enough that the ice beside the interface is compressed by ~1.7 %, so that
//! its density is a test of the continuity form, and still elastic, the materials having no
//! yield and no fracture): ρ = ρ0 (1 + ε), v_x = c_L ε, S = με diag(−4/3, 2/3, 2/3).
//!
//! Linear elasticity (e.g. Kolsky 1963, "Stress waves in solids"): at normal incidence on an
//! interface between impedances Z₁ = ρ₁ c₁ and Z₂ = ρ₂ c₂ (c the longitudinal speeds) the
//! transmitted stress σ_xx is T = 2Z₂/(Z₁ + Z₂) times the incident one, the reflected
//! R = (Z₂ − Z₁)/(Z₁ + Z₂) times it (negative: ice is the softer medium, a compression comes
//! back as a tension). The ice at the interface carries the transmitted stress, so its
//! density is ρ₂ (1 + T |σ_i|/(ρ₂ c₂²)).
//!
//! Measurement. Stations, lattice layers 28.5 and 48.5 Δx either side of the interface,
//! record the layer-averaged σ_xx = −P + S_xx after every step: the incident pulse's largest
//! compression in the basalt before it reaches the interface, the reflected one's largest
//! tension after, the transmitted one's largest compression in the ice. Each amplitude is
//! extrapolated to the interface linearly in the distance travelled, which removes the
//! artificial viscosity's and the lattice's damping to first order (without it, with one
//! station at 28.5 Δx, the transmitted pulse had lost 7–10 % to 57 Δx of travel, mostly in
//! the ice, whose narrower pulse is damped more). The ice layer next to the interface
//! records its largest density.
//!
//! Measured (ε₀ = 1e-2): Monaghan's form (masses) R = −0.583 and T = 0.437 against the
//! elastic −0.562 and 0.438 (+3.7 %, −0.3 %), the interface ice 0.92 % of ρ below the elastic
//! density; Randles & Libersky's form (volumes) R = −0.568 and T = 0.448 (+1.1 %, +2.2 %), the
//! interface ice 0.60 % below. Both are within the 5 % and 2 % asked; the volume form is
//! closer on the reflection and the interface density, so it is the default for solids.

mod common;

use nalgebra::{Matrix3, Vector3};
use sph::lattice::{cubic_points, push_uniform, Uniform};
use sph::{ContinuityForm, Domain, Material, Particles, Periodic, RunConfig, Simulation};
use std::ops::ControlFlow;

const DX: f64 = 0.01;
const CROSS: usize = 6;
const BASALT_CELLS: f64 = 200.0;
const ICE_CELLS: f64 = 100.0;
const WIDTH: f64 = 8.0;
const START: f64 = -82.0;
const STRAIN: f64 = 1e-2;
/// The stations' distances from the interface (Δx, layer centres).
const NEAR: f64 = 28.5;
const FAR: f64 = 48.5;

struct Media {
    basalt: Material,
    ice: Material,
}

impl Media {
    fn new() -> Self {
        Self { basalt: common::elastic(common::basalt()), ice: common::elastic(common::ice()) }
    }

    fn longitudinal(m: &Material) -> (f64, f64) {
        let rho = m.eos.reference_density().unwrap();
        let k = m.eos.bulk_modulus().unwrap();
        let mu = m.rheology.cold_shear_modulus();
        (rho, ((k + 4.0 * mu / 3.0) / rho).sqrt())
    }
}

/// What one run measured.
#[derive(Debug)]
struct Amplitudes {
    incident: f64,
    reflected: f64,
    transmitted: f64,
    /// The largest relative density change of the ice layer next to the interface.
    ice_strain: f64,
}

/// The peaks a pulse had at two stations, `NEAR` and `FAR` Δx from the interface.
#[derive(Clone, Copy, Default)]
struct Peaks {
    near: f64,
    far: f64,
}

impl Peaks {
    /// The amplitude at the interface, extrapolated linearly in the distance travelled: the
    /// artificial viscosity and the lattice's dispersion take a share per distance.
    fn at_interface(self) -> f64 {
        self.near + (self.near - self.far) * NEAR / (FAR - NEAR)
    }
}

fn layer_stress(p: &Particles, media: &Media, centre: f64) -> f64 {
    let (mut sum, mut n) = (0.0, 0usize);
    for a in (0..p.len()).filter(|&a| (p.pos[a].x / DX - centre).abs() < 0.5) {
        let m = if p.material[a] == 0 { &media.basalt } else { &media.ice };
        let pressure = m.eos.pressure_sound_speed_from_density_energy(p.density[a], p.energy[a]).pressure;
        sum += p.stress[a].0[0] - pressure;
        n += 1;
    }
    assert_eq!(n, CROSS * CROSS, "a station is one lattice layer");
    sum / n as f64
}

fn run(form: ContinuityForm) -> Amplitudes {
    let media = Media::new();
    let (rho1, c1) = Media::longitudinal(&media.basalt);
    let (rho2, c2) = Media::longitudinal(&media.ice);
    let lo = Vector3::new(-BASALT_CELLS * DX, 0.0, 0.0);
    let hi = Vector3::new(ICE_CELLS * DX, CROSS as f64 * DX, CROSS as f64 * DX);
    let mut p = Particles::default();
    let basalt = cubic_points(lo, hi, DX, |x| x.x < 0.0);
    let ice = cubic_points(lo, hi, DX, |x| x.x > 0.0);
    push_uniform(&mut p, &basalt, &Uniform::at_rest(DX, rho1));
    push_uniform(&mut p, &ice, &Uniform { material: 1, ..Uniform::at_rest(DX, rho2) });
    let mu1 = media.basalt.rheology.cold_shear_modulus();
    let uniaxial = Matrix3::from_diagonal(&Vector3::new(-4.0 / 3.0, 2.0 / 3.0, 2.0 / 3.0));
    for a in (0..p.len()).filter(|&a| p.material[a] == 0) {
        let eps = STRAIN * (-0.5 * ((p.pos[a].x / DX - START) / WIDTH).powi(2)).exp();
        p.density[a] = rho1 * (1.0 + eps);
        p.vel[a] = Vector3::new(c1 * eps, 0.0, 0.0);
        p.stress[a] = sph::symmetric::Symmetric::from_upper(&(uniaxial * (mu1 * eps)));
    }
    let periodic = |lo: f64, hi: f64| Some(Periodic { lo, hi });
    let domain = Domain { periodic: [None, periodic(lo.y, hi.y), periodic(lo.z, hi.z)] };
    let config = RunConfig { continuity: form, ..RunConfig::default() };
    let mut sim = Simulation::new(p, vec![media.basalt.clone(), media.ice.clone()], config, domain).unwrap();
    // The incident pulse reaches the interface after −START Δx at c₁; the run ends when the
    // transmitted one is 4 s past the ice station and the reflected one 4 s past the basalt
    // station.
    let arrival = -START * DX / c1;
    let t_end = arrival + ((FAR + 4.0 * WIDTH) * DX / c2).max((FAR + 4.0 * WIDTH) * DX / c1);
    let first_ice = |p: &Particles| -> f64 {
        let layer: Vec<usize> = (0..p.len()).filter(|&a| (p.pos[a].x / DX - 0.5).abs() < 0.5).collect();
        assert_eq!(layer.len(), CROSS * CROSS);
        layer.iter().map(|&a| p.density[a] / rho2 - 1.0).sum::<f64>() / layer.len() as f64
    };
    let (mut incident, mut reflected, mut transmitted) =
        (Peaks::default(), Peaks::default(), Peaks::default());
    let mut ice_strain: f64 = 0.0;
    while sim.time() < t_end {
        sim.run(t_end, |_| ControlFlow::Break(())).unwrap();
        let p = sim.particles();
        let (near, far) = (layer_stress(p, &media, -NEAR), layer_stress(p, &media, -FAR));
        if sim.time() < arrival {
            incident.near = incident.near.min(near);
            incident.far = incident.far.min(far);
        } else {
            reflected.near = reflected.near.max(near);
            reflected.far = reflected.far.max(far);
        }
        transmitted.near = transmitted.near.min(layer_stress(p, &media, NEAR));
        transmitted.far = transmitted.far.min(layer_stress(p, &media, FAR));
        ice_strain = ice_strain.max(first_ice(p));
    }
    // Linear in the distance travelled, whichever way the pulse runs: the incident one passes
    // the far station, the near one, then the interface; the outgoing ones the interface, the
    // near station, then the far one. The same formula serves both.
    let a = Amplitudes {
        incident: incident.at_interface(),
        reflected: reflected.at_interface(),
        transmitted: transmitted.at_interface(),
        ice_strain,
    };
    let (z1, z2) = (rho1 * c1, rho2 * c2);
    eprintln!(
        "{form:?}: incident {:.4e} Pa; R = {:.4} (elastic {:.4}), T = {:.4} (elastic {:.4}); \
         ice at the interface Δρ/ρ = {:.4e} (elastic {:.4e}); {} steps",
        a.incident,
        a.reflected / a.incident,
        (z2 - z1) / (z1 + z2),
        a.transmitted / a.incident,
        2.0 * z2 / (z1 + z2),
        a.ice_strain,
        -2.0 * z2 / (z1 + z2) * a.incident / (rho2 * c2 * c2),
        sim.steps()
    );
    a
}

/// The default form for solids (the volume form; both materials here have strength) meets
/// the impedance ratios within 5 % (the method's: a smooth pulse of FWHM 19 Δx, damping removed
/// to first order) and the interface density within 2 %; Monaghan's form is run and reported
/// beside it, and the volume form must be the closer of the two on the reflection and the
/// interface density, the grounds for the default.
#[test]
fn both_continuity_forms_at_a_basalt_ice_interface() {
    let media = Media::new();
    let (rho1, c1) = Media::longitudinal(&media.basalt);
    let (rho2, c2) = Media::longitudinal(&media.ice);
    let (z1, z2) = (rho1 * c1, rho2 * c2);
    let (r, t) = ((z2 - z1) / (z1 + z2), 2.0 * z2 / (z1 + z2));
    let (volumes, masses) = std::thread::scope(|s| {
        let v = s.spawn(|| run(ContinuityForm::VolumesForSolids));
        let m = s.spawn(|| run(ContinuityForm::Masses));
        (v.join().unwrap(), m.join().unwrap())
    });
    let errors = |a: &Amplitudes| {
        let density = (1.0 + a.ice_strain) / (1.0 - t * a.incident / (rho2 * c2 * c2)) - 1.0;
        (a.reflected / a.incident / r - 1.0, a.transmitted / a.incident / t - 1.0, density)
    };
    let (er, et, ed) = errors(&volumes);
    assert!(er.abs() <= 0.05, "reflection {:+.2} % off the impedance ratio", 100.0 * er);
    assert!(et.abs() <= 0.05, "transmission {:+.2} % off the impedance ratio", 100.0 * et);
    assert!(ed.abs() <= 0.02, "interface ice density {:+.2} % off the elastic one", 100.0 * ed);
    let (mr, _, md) = errors(&masses);
    assert!(er.abs() < mr.abs() && ed.abs() < md.abs(), "the mass form is as close: R {mr:+.4}, ρ {md:+.4}");
}
