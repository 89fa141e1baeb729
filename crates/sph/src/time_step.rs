//! The time-step criteria (docs in ARCHITECTURE.md, "Time step"): dt is the minimum over
//! particles of
//!
//! - the Courant limit C h/(c_sig + 1.2(α c_sig + β max μ_ab)) (Monaghan 1992), which bounds
//!   how far a signal travels in one step against the kernel: the stability limit of every
//!   explicit SPH scheme;
//! - the acceleration limit C sqrt(h/|a|), which bounds the distance a particle moves under
//!   its acceleration against h (the position error of the drift);
//! - for particles with enough neighbours, the rate limits C (|q| + floor)/|dq/dt| on ρ and u,
//!   which bound the relative change of each in one step;
//! - the stress limit C (‖(1 − D) S‖ + f Y)/‖(1 − D) dS/dt‖ on the von Mises norm of the
//!   stress that acts, with f = `stress_floor` and Y the yield stress (the material's stress
//!   scale): it bounds the stress increment of one step against the size of the yield surface
//!   (at most C Y from an unstressed state), so that the elastic–plastic transition and the
//!   radial return are resolved. Per component with a floor of 1e-3 Y (as before) it bounded
//!   the relative change of components that are a thousandth of what can act, and set half
//!   the steps of an impact without changing its answer (ARCHITECTURE.md, "Time step");
//! - the cap on the change of D^(1/3) in one step, `RunConfig::max_damage_change` (0.05), on
//!   the larger of the last step's predictor and corrector rates: the growth
//!   d(D^(1/3))/dt = n_now c_g/R_s follows the flaws active at the current strain, and with a
//!   steep flaw distribution it breaks a particle within a few Courant steps, a time the step
//!   must resolve to keep the damaged mass within a point of its converged value
//!   (ARCHITECTURE.md, "Time step"). A particle within the cap's reach of its cap
//!   n_act/n_flaws cannot pass it, and sets no limit. Under local time steps
//!   ([`crate::local_time_steps`]) the cap does not enter dt: each particle's damage step is
//!   returned, and the particles it limits take sub-steps instead.

use crate::artificial_viscosity::coefficients;
use crate::config::RunConfig;
use crate::fracture::damage_cap;
use crate::material::Material;
use crate::particles::Particles;
use crate::rates::Rates;
use crate::rheology::von_mises::equivalent_stress;
use rayon::prelude::*;
use std::ops::Range;

/// What limited a time step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StepLimit {
    Courant,
    Acceleration,
    Density,
    Energy,
    Stress,
    Damage,
    MaxDt,
    EndTime,
}

impl StepLimit {
    pub fn name(self) -> &'static str {
        match self {
            StepLimit::Courant => "courant",
            StepLimit::Acceleration => "acceleration",
            StepLimit::Density => "density rate",
            StepLimit::Energy => "energy rate",
            StepLimit::Stress => "stress rate",
            StepLimit::Damage => "damage rate",
            StepLimit::MaxDt => "max_dt",
            StepLimit::EndTime => "end time",
        }
    }
}

/// The step the criteria allow.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Choice {
    pub dt: f64,
    pub limit: StepLimit,
    /// Index of the particle that set dt, where one did.
    pub particle: Option<usize>,
    /// The smallest Courant limit of any particle.
    pub courant_min: f64,
    /// Mean number of neighbours.
    pub neighbours_mean: f64,
    /// Under local time steps ([`crate::local_time_steps`]), the damage step of every
    /// particle whose cap binds, by index, ascending; `dt` is then the other criteria's.
    /// Empty otherwise (`dt` includes the cap).
    pub damage: Vec<(usize, f64)>,
}

/// The damage cap's step for particle `a`, where it binds: the cap on the change of D^(1/3)
/// over the larger of the last step's two rates where known (growth at the current strain
/// switches on and off with the load, so the rate at one end of a step alone can miss the
/// growth within it); none for a particle within the cap's reach of its own cap
/// n_act/n_flaws, which it cannot pass in any dt.
fn damage_step(p: &Particles, cfg: &RunConfig, rates: &Rates, a: usize) -> Option<f64> {
    let max_change = cfg.max_damage_change?;
    let r = &rates.particle[a];
    let growth = rates.damage_rate_bound.get(a).copied().unwrap_or(r.ddamage_cbrt);
    if growth.is_nan() || growth <= 0.0 {
        return None;
    }
    let n_flaws = p.flaws.of(p.id[a]).len() as u32;
    let headroom = damage_cap(r.active_flaws, n_flaws) - p.damage_cbrt[a];
    (headroom > max_change).then(|| max_change / growth)
}

/// The largest dt the criteria allow for `p` with the rates `rates`; the minimum is taken
/// in a fixed order (ties to the lowest index), so it is the same for any thread count.
/// With `local_damage_steps` the damage cap is left out of the minimum and each particle's
/// damage step returned instead ([`Choice::damage`]).
pub(crate) fn choose(
    p: &Particles,
    materials: &[Material],
    ranges: &[Range<usize>],
    cfg: &RunConfig,
    rates: &Rates,
    local_damage_steps: bool,
) -> Choice {
    let c = cfg.courant;
    let mut best = (f64::INFINITY, usize::MAX, StepLimit::Courant);
    let mut courant_min = f64::INFINITY;
    let mut neighbours_total = 0u64;
    let mut damage = Vec::new();
    for (mat, range) in materials.iter().zip(ranges) {
        let rho_floor = mat.eos.reference_density().map(|r| cfg.density_floor * r);
        let u_floor = mat.eos.energy_scale().map(|e| cfg.energy_floor * e);
        let s_floor = mat.rheology.stress_scale().map(|s| cfg.stress_floor * s);
        let local = range
            .clone()
            .into_par_iter()
            .map(|a| {
                let r = &rates.particle[a];
                let h = p.h[a];
                let cs = r.signal_speed;
                let (alpha, beta) = coefficients(&p.av_alpha, cfg, a);
                let courant = c * h / (cs + 1.2 * (alpha * cs + beta * r.max_av_mu));
                let mut best = (courant, a, StepLimit::Courant);
                let mut consider = |dt: f64, limit: StepLimit| {
                    if dt < best.0 {
                        best = (dt, a, limit);
                    }
                };
                let acc = r.dvel.norm();
                if acc > 0.0 {
                    consider(c * (h / acc).sqrt(), StepLimit::Acceleration);
                }
                if r.neighbours as usize >= cfg.min_neighbours {
                    let rate = |q: f64, dq: f64, floor: f64| {
                        if dq != 0.0 {
                            c * (q.abs() + floor) / dq.abs()
                        } else {
                            f64::INFINITY
                        }
                    };
                    if let Some(f) = rho_floor {
                        consider(rate(p.density[a], r.ddensity, f), StepLimit::Density);
                    }
                    if let Some(f) = u_floor {
                        consider(rate(p.energy[a], r.denergy, f), StepLimit::Energy);
                    }
                    // The stress that acts is (1 − D) S; fully damaged material carries none
                    // and sets no limit, however fast its (inert) S changes.
                    let intact = 1.0 - p.damage_cbrt[a].powi(3);
                    if let Some(f) = s_floor.filter(|_| intact > 0.0) {
                        let s = intact * equivalent_stress(&p.stress[a].to_matrix());
                        let ds = intact * equivalent_stress(&r.dstress.to_matrix());
                        consider(rate(s, ds, f), StepLimit::Stress);
                    }
                    if !local_damage_steps {
                        if let Some(dt) = damage_step(p, cfg, rates, a) {
                            consider(dt, StepLimit::Damage);
                        }
                    }
                }
                (best, courant, r.neighbours as u64)
            })
            .reduce(
                || ((f64::INFINITY, usize::MAX, StepLimit::Courant), f64::INFINITY, 0),
                |x, y| {
                    let best = if (y.0 .0, y.0 .1) < (x.0 .0, x.0 .1) { y.0 } else { x.0 };
                    (best, x.1.min(y.1), x.2 + y.2)
                },
            );
        if local_damage_steps {
            let steps: Vec<(usize, f64)> = range
                .clone()
                .into_par_iter()
                .filter(|&a| rates.particle[a].neighbours as usize >= cfg.min_neighbours)
                .filter_map(|a| damage_step(p, cfg, rates, a).map(|dt| (a, dt)))
                .collect();
            damage.extend(steps);
        }
        if (local.0 .0, local.0 .1) < (best.0, best.1) {
            best = local.0;
        }
        courant_min = courant_min.min(local.1);
        neighbours_total += local.2;
    }
    let mut choice = Choice {
        dt: best.0,
        limit: best.2,
        particle: (best.1 != usize::MAX).then_some(best.1),
        courant_min,
        neighbours_mean: neighbours_total as f64 / p.len().max(1) as f64,
        damage,
    };
    if let Some(max_dt) = cfg.max_dt {
        if max_dt < choice.dt {
            choice.dt = max_dt;
            choice.limit = StepLimit::MaxDt;
            choice.particle = None;
        }
    }
    choice
}
