//! Plane compression waves in basalt: the longitudinal speed of an elastic solid and the bulk
//! speed of a fluid (docs/physics.md, "Equations": Hooke + Jaumann for S, the Tillotson EOS for
//! P).
//!
//! Set-up. A slab of basalt on the simple cubic lattice, periodic along all three axes. The
//! cross-section (y, z) is 6 Δx wide, above twice the neighbour reach that the periodic grid
//! needs (2 × 2h = 4.8 Δx, or 5.76 Δx with the solver's 20 % Verlet skin); periodic y and z make
//! the motion uniaxial strain. The box is [−50, 50) Δx long in x. The pulse is a Gaussian in
//! compressive strain ε(x) = ε₀ exp(−x²/2σ²), σ = 10 Δx (full width at half maximum 23.5 Δx ≥
//! the 20 Δx asked for; it is 4·10⁻⁶ ε₀ at the box ends, so the periodic seam is smooth),
//! ε₀ = 1e-4, set up as the right-going simple wave of linear elasticity: ρ = ρ0 (1 + ε),
//! v_x = c ε, and for the solid the deviatoric stress of uniaxial strain,
//! S = 2μ dev(−ε x̂x̂) = με diag(−4/3, 2/3, 2/3), so that the pulse does not split.
//! Particles stay on the undisplaced lattice: the density is integrated (continuity), so ρ
//! is the state, and the lattice displacement of a 1e-4 strain would change the kernel sums
//! only at second order in ε (the stress vanishes in the unperturbed state).
//!
//! Measurement. The two stations, 100 Δx apart along the direction of travel, are the
//! unwrapped positions 30.5 Δx and 130.5 Δx: on the periodic 100 Δx box this is the same
//! lattice layer, passed twice by the pulse, which halves the particle count of a 200 Δx slab
//! with two layers. The station records the x-velocity averaged over its layer after every
//! step. A pass's arrival time is the mid-point of the rising and falling crossings of half
//! that pass's maximum; the speed is 100 Δx over the difference of the two arrival times.
//! The speed from the leading (rising) half-maximum crossings alone is checked too, but it is
//! the less faithful of the two: the artificial viscosity (on only in the compressing,
//! leading half) and the lattice dispersion broaden the pulse as it travels, which moves the
//! leading half-maximum forward by a fraction of the broadening, while the centre of the
//! half-maximum interval moves with the wave.
//!
//! The set-up is the simple wave of the continuum, not of the discrete equations (whose speed
//! is lower, see [`SPEED_TOLERANCE`]); the mismatch sends a small left-going residual (of
//! order (1 − M)/2 ≈ 1% of the pulse, estimated), which passes the station at 69.5 Δx of
//! travel, at least 39 Δx (4σ) from either pass.

mod common;

use nalgebra::{Matrix3, Vector3};
use sph::lattice::{cubic_points, push_uniform};
use sph::{Domain, Material, Particles, Periodic, Rheology, RunConfig, Simulation};
use std::ops::ControlFlow;

/// Lattice spacing Δx (m). Only ratios to Δx matter for the test.
const DX: f64 = 0.01;
/// Cross-section in lattice cells along y and z.
const CROSS: usize = 6;
/// The periodic x-interval, in units of Δx; the pulse starts centred on x = 0.
const X_LO: f64 = -50.0;
const X_HI: f64 = 50.0;
/// Gaussian width σ of the strain pulse, in Δx.
const SIGMA: f64 = 10.0;
/// Peak compressive strain (≤ 1e-4, the linear regime asked for).
const STRAIN: f64 = 1e-4;
/// The station layer (its centre, in Δx): 3σ ahead of the initial centre, so that the first
/// pass starts below 2% of the peak.
const STATION: f64 = 30.5;
/// Unwrapped distance between the two passes (Δx): the box length.
const DISTANCE: f64 = X_HI - X_LO;
/// The run ends when the pulse centre has travelled this far (Δx): past the second pass by
/// 2.5σ, enough for its falling half-maximum crossing (1.18σ behind the centre) even if the
/// wave is a few per cent slow.
const TRAVEL: f64 = STATION + DISTANCE + 2.5 * SIGMA;
/// 2% on the wave speed (the brief's bound). The solver's own error is below this, but not
/// by much, and it is a property of the discretisation, not noise: on the simple cubic
/// lattice with h = 1.2 Δx, M = Σ_b V_b x_ba ∂_x W_ab is 0.9817 rather than 1, and the
/// continuity and momentum equations use the uncorrected ∇W, so for long waves the bulk part
/// of the modulus is scaled by M² and the shear part (whose strain rate is corrected) by M:
/// c'² = (M² K + M 4μ/3)/ρ0, i.e. −1.83% for the fluid and −1.35% for basalt. This run
/// measures −1.86% and −1.38% (the rest: lattice dispersion and artificial viscosity).
const SPEED_TOLERANCE: f64 = 0.02;

/// The station's record: time and layer-averaged x-velocity after every step.
#[derive(Default)]
struct Station {
    t: Vec<f64>,
    v: Vec<f64>,
}

/// Half-maximum crossing times of one pass: the rising one and the centre of the interval.
struct Arrival {
    leading: f64,
    centre: f64,
}

impl Station {
    fn record(&mut self, t: f64, p: &Particles) {
        let (mut sum, mut n) = (0.0, 0usize);
        for (x, v) in p.pos.iter().zip(&p.vel) {
            if (x.x / DX - STATION).abs() < 0.5 {
                sum += v.x;
                n += 1;
            }
        }
        assert_eq!(n, CROSS * CROSS, "the station is one lattice layer");
        self.t.push(t);
        self.v.push(sum / n as f64);
    }

    /// The half-maximum crossings (linearly interpolated) of the pass recorded in the time
    /// window [t0, t1).
    fn arrival(&self, t0: f64, t1: f64) -> Arrival {
        let window: Vec<usize> = (0..self.t.len()).filter(|&i| self.t[i] >= t0 && self.t[i] < t1).collect();
        let peak_i = window
            .iter()
            .copied()
            .max_by(|&i, &j| self.v[i].total_cmp(&self.v[j]))
            .expect("the window holds samples");
        let half = 0.5 * self.v[peak_i];
        let cross = |i: usize| {
            let (ta, tb, va, vb) = (self.t[i - 1], self.t[i], self.v[i - 1], self.v[i]);
            ta + (half - va) / (vb - va) * (tb - ta)
        };
        let first = window[0].max(1);
        let last = *window.last().unwrap();
        let rise = (first..=peak_i)
            .find(|&i| self.v[i - 1] < half && self.v[i] >= half)
            .expect("the signal rises through half its maximum in the window");
        let fall = (peak_i + 1..=last)
            .find(|&i| self.v[i - 1] >= half && self.v[i] < half)
            .expect("the signal falls through half its maximum in the window");
        let leading = cross(rise);
        Arrival { leading, centre: 0.5 * (leading + cross(fall)) }
    }
}

/// Runs the right-going pulse in `material` at the given wave speed `c` (used for the set-up
/// and the run length) and returns the measured speed from the centres, and from the
/// leading edges.
fn measure_speed(material: Material, c: f64) -> (f64, f64) {
    let rho0 = material.eos.reference_density().unwrap();
    let mu = material.rheology.cold_shear_modulus();
    let lo = Vector3::new(X_LO * DX, 0.0, 0.0);
    let hi = Vector3::new(X_HI * DX, CROSS as f64 * DX, CROSS as f64 * DX);
    let points = cubic_points(lo, hi, DX, |_| true);
    let mut p = Particles::default();
    push_uniform(&mut p, &points, &sph::lattice::Uniform::at_rest(DX, rho0));
    let uniaxial = Matrix3::from_diagonal(&Vector3::new(-4.0 / 3.0, 2.0 / 3.0, 2.0 / 3.0));
    for a in 0..p.len() {
        let xi = p.pos[a].x / DX;
        let eps = STRAIN * (-0.5 * (xi / SIGMA).powi(2)).exp();
        p.density[a] = rho0 * (1.0 + eps);
        p.vel[a] = Vector3::new(c * eps, 0.0, 0.0);
        p.stress[a] = sph::symmetric::Symmetric::from_upper(&(uniaxial * (mu * eps)));
    }
    let periodic = |lo: f64, hi: f64| Some(Periodic { lo, hi });
    let domain = Domain { periodic: [periodic(lo.x, hi.x), periodic(lo.y, hi.y), periodic(lo.z, hi.z)] };
    let mut sim = Simulation::new(p, vec![material], RunConfig::default(), domain).unwrap();
    let mut station = Station::default();
    station.record(0.0, sim.particles());
    let t_end = TRAVEL * DX / c;
    while sim.time() < t_end {
        sim.run(t_end, |_| ControlFlow::Break(())).unwrap();
        station.record(sim.time(), sim.particles());
    }
    // The passes are split half-way between their nominal times (30.5 and 130.5 Δx of travel).
    let split = (STATION + 0.5 * DISTANCE) * DX / c;
    let first = station.arrival(0.0, split);
    let second = station.arrival(split, f64::INFINITY);
    let distance = DISTANCE * DX;
    (distance / (second.centre - first.centre), distance / (second.leading - first.leading))
}

fn check(name: &str, material: Material, expected: f64) {
    let (speed, leading) = measure_speed(material, expected);
    let err = speed / expected - 1.0;
    let err_leading = leading / expected - 1.0;
    eprintln!(
        "{name}: c = {expected:.2} m/s; measured {speed:.2} m/s from the half-maximum centres \
         (error {:+.3}%), {leading:.2} m/s from the leading half-maximum ({:+.3}%)",
        100.0 * err,
        100.0 * err_leading
    );
    assert!(
        err.abs() <= SPEED_TOLERANCE,
        "{name}: wave speed {speed} m/s is off c = {expected} m/s by {:.3}%",
        100.0 * err
    );
    assert!(
        err_leading.abs() <= SPEED_TOLERANCE,
        "{name}: leading-edge speed {leading} m/s is off c = {expected} m/s by {:.3}%",
        100.0 * err_leading
    );
}

/// Elastic basalt (no yield): c_L = sqrt((K + 4μ/3)/ρ0) with K = A.
#[test]
fn elastic_pulse_travels_at_the_longitudinal_speed() {
    let basalt = common::basalt();
    let mu = basalt.rheology.cold_shear_modulus();
    let k = basalt.eos.bulk_modulus().unwrap();
    let rho0 = basalt.eos.reference_density().unwrap();
    let material = Material { rheology: Rheology::Elastic { shear_modulus: mu }, ..basalt };
    check("elastic", material, ((k + 4.0 * mu / 3.0) / rho0).sqrt());
}

/// Basalt without strength (μ = 0): the bulk speed sqrt(K/ρ0).
#[test]
fn fluid_pulse_travels_at_the_bulk_speed() {
    let basalt = common::basalt();
    let k = basalt.eos.bulk_modulus().unwrap();
    let rho0 = basalt.eos.reference_density().unwrap();
    let material = Material { rheology: Rheology::Fluid, ..basalt };
    check("fluid", material, (k / rho0).sqrt());
}
