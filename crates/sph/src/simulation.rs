//! The simulation: particles, materials, configuration, and the time integrator.

use crate::artificial_viscosity::coefficients;
use crate::config::RunConfig;
use crate::diagnostics::Diagnostics;
use crate::domain::Domain;
use crate::error::SphError;
use crate::fracture::{damage_cap, FlawTable};
use crate::gravity::{self, Sources};
use crate::material::Material;
use crate::neighbours::{CellGrid, NeighbourList};
use crate::particles::Particles;
use crate::rates::{evaluate, Context, Rates};
use crate::rheology::von_mises;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::ops::{ControlFlow, Range};

/// The largest change of D^(1/3) in one step (PHYSICS.md "Time integration").
const MAX_DAMAGE_CBRT_CHANGE: f64 = 0.1;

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

/// The outcome of one step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepInfo {
    pub dt: f64,
    pub limit: StepLimit,
    /// Index (not id) of the particle that set dt, where one did.
    pub limiting_particle: Option<usize>,
    /// Mean number of neighbours at the start of the step.
    pub neighbours_mean: f64,
}

/// Progress reported to a run's observer after every step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Progress {
    pub time: f64,
    pub t_end: f64,
    pub steps: u64,
    pub step: StepInfo,
}

/// How a call to [`Simulation::run`] ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RunEnd {
    /// t_end was reached.
    Reached,
    /// The observer asked to stop.
    Stopped,
}

/// The complete state of a simulation, from which it continues bit for bit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Checkpoint {
    pub particles: Particles,
    pub materials: Vec<Material>,
    pub config: RunConfig,
    pub domain: Domain,
    pub time: f64,
    pub steps: u64,
    pub first_courant_dt: Option<f64>,
}

/// An SPH simulation of elastic-plastic solids and fluids.
///
/// Integration is Heun's predictor–corrector (second order, two evaluations per step):
/// y* = yₙ + dt f(yₙ), yₙ₊₁ = yₙ + dt/2 (f(yₙ) + f(y*)), with dt from the criteria at yₙ.
/// After each stage the yield limit is applied to S and positions are wrapped into a
/// periodic box.
pub struct Simulation {
    particles: Particles,
    materials: Vec<Material>,
    ranges: Vec<Range<usize>>,
    config: RunConfig,
    domain: Domain,
    time: f64,
    steps: u64,
    first_courant_dt: Option<f64>,
    start: Particles,
    /// The Verlet list and the positions and h it was built at, kept across steps while
    /// it holds every pair (`refresh_list`); dropped when particles are reordered or handed
    /// out through `particles_mut` (the only ways their order or number can change). Not part
    /// of the state: rows are in index order, so results do not depend on when it was built.
    list: Option<VerletList>,
}

/// A neighbour list out to 2 h_ab (1 + skin), with the state it was built at.
struct VerletList {
    list: NeighbourList,
    pos: Vec<nalgebra::Vector3<f64>>,
    h: Vec<f64>,
}

impl Simulation {
    /// Takes ownership of `particles`, sorts them by material (each a contiguous range) and
    /// by cell inside a range.
    pub fn new(
        particles: Particles,
        materials: Vec<Material>,
        config: RunConfig,
        domain: Domain,
    ) -> Result<Self, SphError> {
        let mut particles = particles;
        if particles.flaws.is_empty() {
            particles.flaws = FlawTable::without_flaws(particles.len());
        }
        // Under the switch every particle starts fully viscous (α_max) unless the set brings
        // its own α: the decay term brings smooth regions to α_min within a few h/c_sig.
        // Without it the field stays empty.
        match config.viscosity_switch {
            Some(_) if particles.av_alpha.is_empty() => {
                particles.av_alpha = vec![config.av_alpha; particles.len()]
            }
            Some(_) => {}
            None => particles.av_alpha.clear(),
        }
        validate(&particles, &materials, &config, &domain)?;
        let mut sim = Self {
            particles,
            ranges: Vec::new(),
            materials,
            config,
            domain,
            time: 0.0,
            steps: 0,
            first_courant_dt: None,
            start: Particles::default(),
            list: None,
        };
        for x in sim.particles.pos.iter_mut() {
            domain.wrap(x);
        }
        sim.reorder()?;
        Ok(sim)
    }

    /// Sets the time of the initial state (before the first step), e.g. negative so that
    /// t = 0 is first contact.
    pub fn with_start_time(mut self, time: f64) -> Self {
        if self.steps == 0 {
            self.time = time;
        }
        self
    }

    /// Everything needed to continue this run with identical results.
    pub fn checkpoint(&self) -> Checkpoint {
        Checkpoint {
            particles: self.particles.clone(),
            materials: self.materials.clone(),
            config: self.config.clone(),
            domain: self.domain,
            time: self.time,
            steps: self.steps,
            first_courant_dt: self.first_courant_dt,
        }
    }

    /// Continues from a checkpoint. The particle order is kept as saved (so results are
    /// bit-identical to the uninterrupted run); materials must be contiguous ranges.
    pub fn from_checkpoint(c: Checkpoint) -> Result<Self, SphError> {
        validate(&c.particles, &c.materials, &c.config, &c.domain)?;
        let mut ranges = vec![0..0; c.materials.len()];
        let mut at = 0;
        for (m, range) in ranges.iter_mut().enumerate() {
            let start = at;
            while at < c.particles.len() && c.particles.material[at] as usize == m {
                at += 1;
            }
            *range = start..at;
        }
        if at != c.particles.len() {
            return Err(SphError::InvalidSetup("checkpoint particles are not sorted by material".into()));
        }
        Ok(Self {
            particles: c.particles,
            materials: c.materials,
            ranges,
            config: c.config,
            domain: c.domain,
            time: c.time,
            steps: c.steps,
            first_courant_dt: c.first_courant_dt,
            start: Particles::default(),
            list: None,
        })
    }

    pub fn particles(&self) -> &Particles {
        &self.particles
    }

    /// Mutable access for set-up and kinematic tests (prescribed velocity fields).
    pub fn particles_mut(&mut self) -> &mut Particles {
        self.list = None;
        &mut self.particles
    }

    pub fn materials(&self) -> &[Material] {
        &self.materials
    }

    /// The index range of each material, by material index.
    pub fn material_ranges(&self) -> &[Range<usize>] {
        &self.ranges
    }

    pub fn config(&self) -> &RunConfig {
        &self.config
    }

    pub fn domain(&self) -> &Domain {
        &self.domain
    }

    pub fn time(&self) -> f64 {
        self.time
    }

    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The conserved quantities of the current state; with self-gravity on, the potential
    /// energy is evaluated with the run's own summation (tree or direct).
    pub fn diagnostics(&self) -> Diagnostics {
        let p = &self.particles;
        match &self.config.self_gravity {
            Some(g) => {
                let fields =
                    gravity::field(&Sources { pos: &p.pos, mass: &p.mass, h: &p.h }, g, self.config.kernel);
                let potential: Vec<f64> = fields.iter().map(|f| f.potential).collect();
                Diagnostics::with_potential(p, &potential)
            }
            None => Diagnostics::of(p),
        }
    }

    /// One right-hand side of the current state.
    pub fn rates(&self) -> Result<Rates, SphError> {
        let list = self.candidates()?;
        Ok(self.rates_on(&self.particles, &list))
    }

    fn rates_on(&self, p: &Particles, candidates: &NeighbourList) -> Rates {
        let ctx = Context {
            materials: &self.materials,
            ranges: &self.ranges,
            config: &self.config,
            domain: &self.domain,
        };
        evaluate(p, candidates, &ctx)
    }

    /// The Verlet list of the current state: partners out to 2 h_ab (1 + skin).
    fn candidates(&self) -> Result<NeighbourList, SphError> {
        let reach = 1.0 + self.config.neighbour_skin;
        let grid = CellGrid::with_reach(&self.particles.pos, &self.particles.h, &self.domain, reach)?;
        Ok(grid.neighbour_list())
    }

    /// Keeps the Verlet list if it still holds every pair of the current state, else builds
    /// a new one: no pair can have closed in by more than twice the largest displacement d
    /// since the list was built, and h_ab grew by at most the factor g, so the list (built
    /// out to 2 h_ab (1 + skin)) suffices while d ≤ h_min (1 + skin − g), h_min its
    /// smallest h.
    fn refresh_list(&mut self) -> Result<(), SphError> {
        let p = &self.particles;
        let holds = self.list.as_ref().is_some_and(|v| {
            let domain = &self.domain;
            let (d, g, h_min) = (0..p.len())
                .into_par_iter()
                .map(|a| (domain.separation(&p.pos[a], &v.pos[a]).norm(), p.h[a] / v.h[a], v.h[a]))
                .reduce(|| (0.0, 0.0, f64::INFINITY), |x, y| (x.0.max(y.0), x.1.max(y.1), x.2.min(y.2)));
            d <= h_min * (1.0 + self.config.neighbour_skin - g)
        });
        if !holds {
            let list = self.candidates()?;
            self.list = Some(VerletList { list, pos: p.pos.clone(), h: p.h.clone() });
        }
        Ok(())
    }

    /// The right-hand side of the current particles on the kept Verlet list.
    fn rates_on_list(&self) -> Rates {
        let list = &self.list.as_ref().expect("refresh_list ran before").list;
        self.rates_on(&self.particles, list)
    }

    /// Sorts particles by material, and by cell inside each material range.
    fn reorder(&mut self) -> Result<(), SphError> {
        let grid = CellGrid::new(&self.particles.pos, &self.particles.h, &self.domain)?;
        let mut buckets: Vec<Vec<usize>> = vec![Vec::new(); self.materials.len()];
        for &i in grid.cell_order() {
            buckets[self.particles.material[i as usize] as usize].push(i as usize);
        }
        let mut order = Vec::with_capacity(self.particles.len());
        self.ranges.clear();
        for b in buckets {
            let start = order.len();
            order.extend(b);
            self.ranges.push(start..order.len());
        }
        self.particles.permute(&order);
        self.list = None;
        Ok(())
    }

    /// Advances by one step of at most `dt_max` seconds.
    ///
    /// Stages, in order: keep the Verlet list (cell grid, skin) or rebuild it if particles
    /// moved beyond the skin since it was built; evaluate f(yₙ); choose dt; predict
    /// y* = yₙ + dt f(yₙ), apply yield and wrap; check y* is finite; keep or rebuild the list
    /// again and evaluate f(y*); correct yₙ₊₁ = yₙ + dt/2 (f(yₙ) + f(y*)), apply yield and
    /// wrap; check finiteness; reorder by cell (and drop the list) every `reorder_interval`
    /// steps.
    pub fn step(&mut self, dt_max: f64) -> Result<StepInfo, SphError> {
        self.refresh_list()?;
        let r0 = self.rates_on_list();
        let mut info = self.time_step(&r0)?;
        if dt_max < info.dt {
            info.dt = dt_max;
            info.limit = StepLimit::EndTime;
            info.limiting_particle = None;
        }
        let dt = info.dt;
        self.start.clone_from(&self.particles);
        advance(&mut self.particles, &self.start, &r0, None, dt);
        self.finish_stage(self.time + dt)?;
        self.refresh_list()?;
        let r1 = self.rates_on_list();
        advance(&mut self.particles, &self.start, &r0, Some(&r1), dt);
        self.time += dt;
        self.steps += 1;
        self.finish_stage(self.time)?;
        if self.config.reorder_interval > 0 && self.steps % self.config.reorder_interval == 0 {
            self.reorder()?;
        }
        Ok(info)
    }

    /// Runs until `t_end`, calling `observer` after every step; the observer may stop the run.
    pub fn run(
        &mut self,
        t_end: f64,
        mut observer: impl FnMut(&Progress) -> ControlFlow<()>,
    ) -> Result<RunEnd, SphError> {
        while self.time < t_end {
            let step = self.step(t_end - self.time)?;
            if step.limit == StepLimit::EndTime {
                self.time = t_end;
            }
            let progress = Progress { time: self.time, t_end, steps: self.steps, step };
            if observer(&progress).is_break() {
                return Ok(RunEnd::Stopped);
            }
        }
        Ok(RunEnd::Reached)
    }

    /// Yield limit, density floor, damage cap, periodic wrap and the finiteness check after a
    /// stage.
    fn finish_stage(&mut self, time: f64) -> Result<(), SphError> {
        let mode = self.config.von_mises_return;
        for (mat, range) in self.materials.iter().zip(&self.ranges) {
            let rheology = mat.rheology;
            let r = range.clone();
            self.particles.stress[r.clone()]
                .par_iter_mut()
                .zip(self.particles.energy[r].par_iter())
                .for_each(|(s, &u)| {
                    if rheology.shear_modulus(u) == 0.0 {
                        *s = nalgebra::Matrix3::zeros();
                    } else if let Some(y) = rheology.yield_stress(u) {
                        *s = von_mises::limit(s, y, mode);
                    }
                });
        }
        // Continuity in PHYSICS.md's form changes ρ_a at the rate of its neighbours' mass, so
        // a particle whose ρ_a lags its neighbourhood (ice beside basalt) reaches ρ = 0 in
        // finite time in a free expansion, where material without tension does not resist
        // (`tests/free_expansion.rs`). The density is kept at or above `density_floor` ρ0,
        // the scale PHYSICS.md's rate limit already resolves ρ to (ARCHITECTURE.md,
        // "Deviations"). A non-finite density fails the comparison and is reported below.
        for (mat, range) in self.materials.iter().zip(&self.ranges) {
            if let Some(rho0) = mat.eos.reference_density() {
                let floor = self.config.density_floor * rho0;
                self.particles.density[range.clone()].par_iter_mut().for_each(|rho| {
                    if *rho < floor {
                        *rho = floor;
                    }
                });
            }
        }
        if let Some(switch) = self.config.viscosity_switch {
            let (lo, hi) = (switch.alpha_min, self.config.av_alpha);
            self.particles.av_alpha.par_iter_mut().for_each(|alpha| *alpha = alpha.clamp(lo, hi));
        }
        let p = &mut self.particles;
        let flaws = &p.flaws;
        p.damage_cbrt.par_iter_mut().zip(&p.active_flaws).zip(&p.id).for_each(|((d, &act), &id)| {
            let n_flaws = if flaws.is_empty() { 0 } else { flaws.of(id).len() as u32 };
            *d = d.clamp(0.0, damage_cap(act, n_flaws));
        });
        let domain = self.domain;
        p.pos.par_iter_mut().for_each(|x| domain.wrap(x));
        check_finite(p, time)
    }

    /// dt from PHYSICS.md "Time integration": the minimum over particles of the Courant
    /// limit C h/(c_sig + 1.2(α c_sig + β max μ_ab)), the acceleration limit C sqrt(h/|a|),
    /// and for particles with enough neighbours the rate limits C (|q| + floor)/|dq/dt| on
    /// ρ, u and each component of S.
    fn time_step(&mut self, rates: &Rates) -> Result<StepInfo, SphError> {
        let cfg = &self.config;
        let c = cfg.courant;
        let p = &self.particles;
        let mut best = (f64::INFINITY, usize::MAX, StepLimit::Courant);
        let mut courant_min = f64::INFINITY;
        let mut neighbours_total = 0u64;
        for (mat, range) in self.materials.iter().zip(&self.ranges) {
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
                        // The stress that acts is the damage-reduced (1 − D) S (PHYSICS.md
                        // "Fracture"), so the limit is on its change: C (|(1 − D) S| + floor)
                        // /|(1 − D) dS/dt|. Fully damaged material carries no deviatoric stress
                        // and sets no limit, however fast its (inert) S changes.
                        let intact = 1.0 - p.damage_cbrt[a].powi(3);
                        if let Some(f) = s_floor.filter(|_| intact > 0.0) {
                            let s = &p.stress[a];
                            for k in 0..9 {
                                consider(rate(intact * s[k], intact * r.dstress[k], f), StepLimit::Stress);
                            }
                        }
                        // D^(1/3) changes by at most 0.1 per step. The change is also clamped
                        // at the cap n_act/n_flaws, so a particle within 0.1 of its cap
                        // cannot exceed it in any dt and sets no limit.
                        if r.ddamage_cbrt > 0.0 {
                            let n_flaws = p.flaws.of(p.id[a]).len() as u32;
                            let headroom = damage_cap(r.active_flaws, n_flaws) - p.damage_cbrt[a];
                            if headroom > MAX_DAMAGE_CBRT_CHANGE {
                                consider(MAX_DAMAGE_CBRT_CHANGE / r.ddamage_cbrt, StepLimit::Damage);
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
            if (local.0 .0, local.0 .1) < (best.0, best.1) {
                best = local.0;
            }
            courant_min = courant_min.min(local.1);
            neighbours_total += local.2;
        }
        let mut info = StepInfo {
            dt: best.0,
            limit: best.2,
            limiting_particle: (best.1 != usize::MAX).then_some(best.1),
            neighbours_mean: neighbours_total as f64 / p.len().max(1) as f64,
        };
        if let Some(max_dt) = cfg.max_dt {
            if max_dt < info.dt {
                info.dt = max_dt;
                info.limit = StepLimit::MaxDt;
                info.limiting_particle = None;
            }
        }
        let first = *self.first_courant_dt.get_or_insert(courant_min);
        let collapsed = info.dt.is_nan() || info.dt < cfg.dt_collapse_fraction * first;
        if collapsed {
            let a = info.limiting_particle.unwrap_or(0);
            return Err(SphError::TimeStepCollapse {
                dt: info.dt,
                first_dt: first,
                fraction: cfg.dt_collapse_fraction,
                particle_id: p.id.get(a).copied().unwrap_or(0),
                criterion: info.limit.name(),
                time: self.time,
            });
        }
        Ok(info)
    }
}

/// y = y₀ + dt r₀ (predictor) or y = y₀ + dt/2 (r₀ + r₁) (corrector).
fn advance(p: &mut Particles, y0: &Particles, r0: &Rates, r1: Option<&Rates>, dt: f64) {
    let rate = |a: usize| match r1 {
        None => (r0.particle[a], dt),
        Some(r1) => {
            let (x, y) = (&r0.particle[a], &r1.particle[a]);
            let mut m = *x;
            m.dpos += y.dpos;
            m.dvel += y.dvel;
            m.ddensity += y.ddensity;
            m.denergy += y.denergy;
            m.dh += y.dh;
            m.dstress += y.dstress;
            m.ddamage_cbrt += y.ddamage_cbrt;
            m.dav_alpha += y.dav_alpha;
            m.active_flaws = y.active_flaws.max(x.active_flaws);
            (m, 0.5 * dt)
        }
    };
    let Particles { pos, vel, density, energy, h, stress, damage_cbrt, active_flaws, .. } = p;
    pos.par_iter_mut()
        .zip(vel.par_iter_mut())
        .zip(density.par_iter_mut())
        .zip(energy.par_iter_mut())
        .zip(h.par_iter_mut())
        .zip(stress.par_iter_mut())
        .zip(damage_cbrt.par_iter_mut().zip(active_flaws.par_iter_mut()))
        .enumerate()
        .for_each(|(a, ((((((x, v), rho), u), h), s), (d, act)))| {
            let (r, f) = rate(a);
            *d = y0.damage_cbrt[a] + r.ddamage_cbrt * f;
            *act = r.active_flaws;
            *x = y0.pos[a] + r.dpos * f;
            *v = y0.vel[a] + r.dvel * f;
            *rho = y0.density[a] + r.ddensity * f;
            *u = y0.energy[a] + r.denergy * f;
            *h = y0.h[a] + r.dh * f;
            *s = y0.stress[a] + r.dstress * f;
        });
    if !p.av_alpha.is_empty() {
        p.av_alpha.par_iter_mut().enumerate().for_each(|(a, alpha)| {
            let (r, f) = rate(a);
            *alpha = y0.av_alpha[a] + r.dav_alpha * f;
        });
    }
}

/// The first particle (lowest index) with a non-finite evolved field, as an error.
fn check_finite(p: &Particles, time: f64) -> Result<(), SphError> {
    let bad = (0..p.len()).into_par_iter().find_first(|&a| {
        !(p.pos[a].iter().all(|x| x.is_finite())
            && p.vel[a].iter().all(|x| x.is_finite())
            && p.density[a].is_finite()
            && p.energy[a].is_finite()
            && p.h[a].is_finite()
            && p.stress[a].iter().all(|x| x.is_finite())
            && p.damage_cbrt[a].is_finite()
            && p.av_alpha.get(a).is_none_or(|x| x.is_finite()))
    });
    let Some(a) = bad else { return Ok(()) };
    let first_bad = |v: &[f64]| v.iter().copied().find(|x| !x.is_finite());
    let fields: [(&'static str, Option<f64>); 8] = [
        ("position", first_bad(p.pos[a].as_slice())),
        ("velocity", first_bad(p.vel[a].as_slice())),
        ("density", first_bad(&[p.density[a]])),
        ("energy", first_bad(&[p.energy[a]])),
        ("smoothing length", first_bad(&[p.h[a]])),
        ("stress", first_bad(p.stress[a].as_slice())),
        ("damage", first_bad(&[p.damage_cbrt[a]])),
        ("viscosity alpha", p.av_alpha.get(a).copied().filter(|x| !x.is_finite())),
    ];
    let (field, value) =
        fields.into_iter().find_map(|(f, v)| v.map(|v| (f, v))).unwrap_or(("state", f64::NAN));
    Err(SphError::NonFinite { particle_id: p.id[a], field, value, time })
}

fn validate(
    p: &Particles,
    materials: &[Material],
    config: &RunConfig,
    domain: &Domain,
) -> Result<(), SphError> {
    let n = p.len();
    let lens = [
        p.vel.len(),
        p.mass.len(),
        p.density.len(),
        p.energy.len(),
        p.h.len(),
        p.stress.len(),
        p.material.len(),
        p.body.len(),
        p.id.len(),
        p.damage_cbrt.len(),
        p.active_flaws.len(),
    ];
    if lens.iter().any(|&l| l != n) {
        return Err(SphError::InvalidSetup("particle fields have different lengths".into()));
    }
    if let Some(&bad) = p.id.iter().find(|&&id| id as usize >= p.flaws.len()) {
        return Err(SphError::InvalidSetup(format!(
            "particle id {bad} has no row in the flaw table ({} rows)",
            p.flaws.len()
        )));
    }
    if let Some(a) = (0..n).find(|&a| !(0.0..=1.0).contains(&p.damage_cbrt[a])) {
        return Err(SphError::InvalidSetup(format!(
            "particle {}: damage must lie in [0, 1], got D^(1/3) = {}",
            p.id[a], p.damage_cbrt[a]
        )));
    }
    if materials.len() > u16::MAX as usize {
        return Err(SphError::InvalidSetup("too many materials".into()));
    }
    for a in 0..n {
        let m = p.material[a] as usize;
        if m >= materials.len() {
            return Err(SphError::InvalidSetup(format!(
                "particle {} has material index {m}, but only {} materials are given",
                p.id[a],
                materials.len()
            )));
        }
        if !(p.mass[a] > 0.0 && p.mass[a].is_finite()) {
            return Err(SphError::InvalidSetup(format!(
                "particle {}: mass must be positive and finite, got {}",
                p.id[a], p.mass[a]
            )));
        }
        if !(p.density[a] > 0.0 && p.density[a].is_finite()) {
            return Err(SphError::InvalidSetup(format!(
                "particle {}: density must be positive and finite, got {}",
                p.id[a], p.density[a]
            )));
        }
    }
    if !(config.courant > 0.0 && config.courant <= 1.0) {
        return Err(SphError::InvalidSetup(format!("courant must be in (0, 1], got {}", config.courant)));
    }
    if let Some(switch) = &config.viscosity_switch {
        if !(config.av_alpha > 0.0 && config.av_alpha.is_finite()) {
            return Err(SphError::InvalidSetup(format!(
                "viscosity_switch needs av_alpha (its α_max) positive and finite, got {}",
                config.av_alpha
            )));
        }
        if !(switch.alpha_min >= 0.0 && switch.alpha_min <= config.av_alpha) {
            return Err(SphError::InvalidSetup(format!(
                "viscosity_switch.alpha_min must lie in [0, av_alpha = {}], got {}",
                config.av_alpha, switch.alpha_min
            )));
        }
        if !(switch.decay > 0.0 && switch.decay.is_finite()) {
            return Err(SphError::InvalidSetup(format!(
                "viscosity_switch.decay must be positive and finite, got {}",
                switch.decay
            )));
        }
        if p.av_alpha.len() != n {
            return Err(SphError::InvalidSetup(format!(
                "viscosity_switch is on, but {} of {n} particles carry an α",
                p.av_alpha.len()
            )));
        }
    } else if !p.av_alpha.is_empty() {
        return Err(SphError::InvalidSetup(
            "particles carry viscosity α, but viscosity_switch is off".into(),
        ));
    }
    if let Some(g) = &config.self_gravity {
        if !(g.opening_angle >= 0.0 && g.opening_angle.is_finite()) {
            return Err(SphError::InvalidSetup(format!(
                "self_gravity.opening_angle must be non-negative and finite, got {}",
                g.opening_angle
            )));
        }
        if !(g.gravitational_constant > 0.0 && g.gravitational_constant.is_finite()) {
            return Err(SphError::InvalidSetup(format!(
                "self_gravity.gravitational_constant must be positive and finite, got {}",
                g.gravitational_constant
            )));
        }
        if g.leaf_size == 0 {
            return Err(SphError::InvalidSetup("self_gravity.leaf_size must be at least 1".into()));
        }
        if domain.periodic.iter().any(Option::is_some) {
            return Err(SphError::InvalidSetup(
                "self-gravity needs an open domain (a periodic one would need Ewald summation)".into(),
            ));
        }
    }
    check_finite(p, 0.0)
}
