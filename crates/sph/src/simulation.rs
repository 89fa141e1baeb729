//! The simulation: particles, materials, configuration, and the time integrator.

use crate::config::MomentumForm;
use crate::config::RunConfig;
use crate::diagnostics::Diagnostics;
use crate::domain::Domain;
use crate::error::SphError;
use crate::fracture::{damage_cap, FlawTable, Fracture};
use crate::gravity::{self, Sources};
use crate::local_time_steps::{renumber, Region, StepSizes};
use crate::material::Material;
use crate::neighbours::{CellGrid, NeighbourList};
use crate::particles::Particles;
use crate::rates::{evaluate, predicted_growth, Context, DamageStep, Detail, ParticleRate, Rates};
use crate::rheology::YieldState;
use crate::symmetric::Symmetric;
use crate::time_step;
use crate::validation::{check_finite, validate};
use crate::verlet::VerletList;
use nalgebra::Vector3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::ops::{ControlFlow, Range};

pub use crate::time_step::StepLimit;

/// The outcome of one step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepInfo {
    pub dt: f64,
    pub limit: StepLimit,
    /// Index (not id) of the particle that set dt, where one did.
    pub limiting_particle: Option<usize>,
    /// Mean number of neighbours at the start of the step.
    pub neighbours_mean: f64,
    /// Sub-steps of dt/`substeps` the fracturing region took inside the step
    /// ([`crate::local_time_steps`]); 1 where there was none.
    pub substeps: u32,
    /// Particles that took them (the ones the damage cap limits and their neighbours).
    pub fine_particles: usize,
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
    /// The right-hand side the next step starts from (the integrator's memory: it was
    /// evaluated at the predicted state of the step that reached this one); None before the
    /// first step, when the next step evaluates it.
    #[serde(default)]
    pub rates: Option<Rates>,
    /// The bodies whose velocity is prescribed ([`Simulation::with_held_bodies`]).
    #[serde(default)]
    pub held_bodies: Vec<u32>,
}

/// An SPH simulation of elastic-plastic solids and fluids.
///
/// Integration is a second-order predictor–corrector with one evaluation of the right-hand
/// side per step (ARCHITECTURE.md, "One step"), the scheme of Phantom's leapfrog (Price et
/// al. 2018, §2.3.4) and OpenSPH's predictor–corrector: with fₙ the rates the previous step
/// evaluated,
///
/// - positions drift xₙ₊₁ = xₙ + dt ẋₙ + dt²/2 aₙ (exact for constant acceleration);
/// - every first-order field q (v, ρ, u, S, D^(1/3), α, h) is predicted, q* = qₙ + dt fₙ;
/// - f* = f(xₙ₊₁, q*) is evaluated once, and corrects qₙ₊₁ = qₙ + dt/2 (fₙ + f*) (the
///   trapezoid);
/// - f* is the next step's fₙ₊₁: it differs from f(xₙ₊₁, qₙ₊₁) by O(dt²), which keeps the
///   scheme second order.
///
/// After each stage the yield limit is applied to S, ρ is kept above its floor, D at its
/// cap, and positions are wrapped into a periodic box.
pub struct Simulation {
    particles: Particles,
    materials: Vec<Material>,
    ranges: Vec<Range<usize>>,
    config: RunConfig,
    domain: Domain,
    time: f64,
    steps: u64,
    first_courant_dt: Option<f64>,
    /// The rates the next step starts from ([`Checkpoint::rates`]); None when the next step
    /// must evaluate them (before the first step, after `particles_mut`).
    rates: Option<Rates>,
    /// Right-hand sides evaluated so far by this object (not part of the state: for
    /// benchmarks).
    evaluations: u64,
    /// Neighbour lists built so far by this object (not part of the state: for benchmarks).
    list_builds: u64,
    /// The fracturing region's own evaluations so far, and the particles they evaluated
    /// (not part of the state: for benchmarks).
    region_evaluations: u64,
    region_particle_evaluations: u64,
    /// The first-order fields at the start of the step being taken (scratch space kept
    /// between steps for its allocation).
    start: StepStart,
    /// The Verlet list and the positions and h it was built at, kept across steps while
    /// it holds every pair (`refresh_list`); dropped when particles are reordered or handed
    /// out through `particles_mut` (the only ways their order or number can change). Not part
    /// of the state: rows are in index order, so results do not depend on when it was built.
    list: Option<VerletList>,
    /// Which particles took the fracturing region's sub-steps in the step being taken
    /// (scratch space kept between steps for its allocation; empty where none did).
    fine: Vec<bool>,
    /// Scratch space for the fracturing region's marks, one a particle (kept for its
    /// allocation).
    marks: Vec<u32>,
    /// The bodies whose particles keep their velocity ([`Simulation::with_held_bodies`]),
    /// ascending; empty in most runs.
    held_bodies: Vec<u32>,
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
            rates: None,
            evaluations: 0,
            list_builds: 0,
            region_evaluations: 0,
            region_particle_evaluations: 0,
            start: StepStart::default(),
            fine: Vec::new(),
            marks: Vec::new(),
            list: None,
            held_bodies: Vec::new(),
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

    /// Holds the velocity of every particle of `bodies` at its value in the initial state: a
    /// kinematic boundary, such as the clamp of Gray, Monaghan & Swift (2001)'s oscillating
    /// plate (its particles inside the clamp) or a rigid wall moving at a set speed. A held
    /// particle takes part in every sum as any other (it has density, stress and energy, which
    /// evolve), but its acceleration is zero and it moves with its own velocity, XSPH aside;
    /// the forces its neighbours feel from it are the clamp's reaction, so momentum and
    /// energy are not conserved across it (docs/physics.md, "Boundaries"). Only before the
    /// first step; a body without particles is an error.
    pub fn with_held_bodies(mut self, bodies: &[u32]) -> Result<Self, SphError> {
        if self.steps > 0 {
            return Err(SphError::InvalidSetup("held bodies: must be set before the first step".into()));
        }
        let mut held = bodies.to_vec();
        held.sort_unstable();
        held.dedup();
        check_held(&self.particles, &held)?;
        self.held_bodies = held;
        self.rates = None;
        Ok(self)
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
            rates: self.rates.clone(),
            held_bodies: self.held_bodies.clone(),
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
        check_held(&c.particles, &c.held_bodies)?;
        if c.rates.as_ref().is_some_and(|r| r.particle.len() != c.particles.len()) {
            return Err(SphError::InvalidSetup("checkpoint rates do not match its particles".into()));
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
            rates: c.rates,
            evaluations: 0,
            list_builds: 0,
            region_evaluations: 0,
            region_particle_evaluations: 0,
            start: StepStart::default(),
            fine: Vec::new(),
            marks: Vec::new(),
            list: None,
            held_bodies: c.held_bodies,
        })
    }

    pub fn particles(&self) -> &Particles {
        &self.particles
    }

    /// Mutable access for set-up and kinematic tests (prescribed velocity fields).
    pub fn particles_mut(&mut self) -> &mut Particles {
        self.list = None;
        self.rates = None;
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

    /// How many right-hand sides this object has evaluated in its steps (one per step, plus
    /// one at the first step and after `particles_mut`); outputs' [`Simulation::rates`] are
    /// not counted. Not part of the state: a resumed run counts from zero.
    pub fn evaluations(&self) -> u64 {
        self.evaluations
    }

    /// How many evaluations of the fracturing region's sub-steps this object has made
    /// ([`crate::local_time_steps`]; the last sub-step of a step is the step's own
    /// evaluation, counted in [`Simulation::evaluations`]), and how many particles' rates
    /// they gave in all. Not part of the state.
    pub fn region_evaluations(&self) -> (u64, u64) {
        (self.region_evaluations, self.region_particle_evaluations)
    }

    /// How many neighbour lists this object has built (at most one per evaluation; the
    /// Verlet criterion of the list decides). Not part of the state.
    pub fn list_builds(&self) -> u64 {
        self.list_builds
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

    /// One right-hand side of the current state, with what [`Detail::Full`] adds to a step's
    /// (pressure, sound speed, velocity gradient and, with self-gravity, potential).
    pub fn rates(&self) -> Result<Rates, SphError> {
        let list = self.candidates()?;
        Ok(self.rates_on(&self.particles, &self.ranges, &list, Detail::Full, None))
    }

    fn rates_on(
        &self,
        p: &Particles,
        ranges: &[Range<usize>],
        candidates: &NeighbourList,
        detail: Detail,
        damage_step: Option<DamageStep>,
    ) -> Rates {
        let ctx = Context {
            materials: &self.materials,
            ranges,
            config: &self.config,
            domain: &self.domain,
            damage_step,
        };
        let mut rates = evaluate(p, candidates, &ctx, detail);
        if !self.held_bodies.is_empty() {
            hold(p, &self.held_bodies, &mut rates);
        }
        rates
    }

    /// The Verlet list of the current state: partners out to 2 h_ab (1 + skin).
    fn candidates(&self) -> Result<NeighbourList, SphError> {
        let reach = 1.0 + self.config.neighbour_skin;
        let grid = CellGrid::with_reach(&self.particles.pos, &self.particles.h, &self.domain, reach)?;
        Ok(grid.neighbour_list())
    }

    /// Keeps the Verlet list if it still holds every pair of the current state
    /// ([`VerletList::holds`]), else builds a new one.
    fn refresh_list(&mut self) -> Result<(), SphError> {
        let p = &self.particles;
        let holds = self
            .list
            .as_ref()
            .is_some_and(|v| v.holds(&self.domain, self.config.neighbour_skin, |a| (p.pos[a], p.h[a])));
        if !holds {
            // The old list goes before the new one is built, so that the two never coexist.
            self.list = None;
            let list = self.candidates()?;
            self.list_builds += 1;
            let p = &self.particles;
            self.list = Some(VerletList { list, pos: p.pos.clone(), h: p.h.clone() });
        }
        Ok(())
    }

    /// The right-hand side of the current particles, on the Verlet list kept or rebuilt; at
    /// a step's predicted state (`sizes` each particle's dt of the step) with the step's
    /// end-of-step damage ([`DamageStep`]).
    fn evaluate_now(&mut self, sizes: Option<StepSizes>) -> Result<Rates, SphError> {
        self.refresh_list()?;
        self.evaluations += 1;
        let list = &self.list.as_ref().expect("refresh_list keeps a list").list;
        let damage_step = sizes.map(|sizes| DamageStep { half: &self.start.damage_cbrt, sizes });
        Ok(self.rates_on(&self.particles, &self.ranges, list, Detail::Step, damage_step))
    }

    /// Whether the fracturing region's own evaluations are possible: its right-hand side must
    /// be local to its particles' neighbours, which self-gravity's and the corrected momentum
    /// equation's (it reads the neighbours' correction matrices, whose rows the region does
    /// not hold for its ring) are not.
    fn local_damage_steps(&self) -> bool {
        self.config.damage_substeps > 1
            && self.config.max_damage_change.is_some()
            && self.config.self_gravity.is_none()
            && self.config.momentum != MomentumForm::Corrected
    }

    /// The fracturing region's sub-steps of one step of `dt` ([`crate::local_time_steps`]):
    /// the region of `seeds` takes `n` − 1 sub-steps of dt/n on its own, each with the
    /// one-evaluation predictor–corrector of [`Simulation`], its ring at the prediction from
    /// the step's start; then its state and its rates replace those of the step's start, so
    /// that the step's last sub-step is the step itself. Returns which particles are fine,
    /// by index, and how many.
    fn substep_region(
        &mut self,
        seeds: Vec<usize>,
        r0: &mut Rates,
        dt: f64,
        n: u32,
        flags: &mut Vec<bool>,
    ) -> Result<usize, SphError> {
        self.refresh_list()?;
        let delta = dt / f64::from(n);
        let n_materials = self.materials.len();
        let rings = self.config.damage_substep_rings as usize;
        let list = &self.list.as_ref().expect("refresh_list keeps a list").list;
        let marks = std::mem::take(&mut self.marks);
        let mut region = Region::new(&seeds, rings, &self.particles, list, n_materials, &self.domain, marks);
        drop(seeds);
        let mut set = region.gather(&self.particles);
        let mut set_rates = r0.gather_step(&region.members);
        // The global half-step save is idle until the step's own: the sub-steps keep theirs
        // in its allocation.
        let mut start = std::mem::take(&mut self.start);
        for j in 1..n {
            let tau = f64::from(j) * delta;
            // The ring starts every sub-step from the step's start: its state at τ is its
            // prediction from there.
            set.copy_from(&region.ring_local, &self.particles, &region.ring);
            renumber(&mut set);
            while !self.region_list_holds(&region, &set, &set_rates, tau, delta) {
                // The list does not hold the sub-step's predicted state: build it there (the
                // region's particles predicted, the others at the step's start), and the
                // ring of the same fine particles anew on it.
                let sizes = StepSizes { dt: tau, fine: &region.is_fine, fine_dt: delta };
                let predicted = Self::region_predicted(&set, &set_rates, sizes);
                let fine_state = set.gather(&region.fine_local);
                let fine_rates = set_rates.gather_step(&region.fine_local);
                let (members, fine) = (std::mem::take(&mut region.members), std::mem::take(&mut region.fine));
                let marks = std::mem::take(&mut region.local);
                // The old set goes before the list and the new set are built, so that no two
                // of them are held at once (the peak of a run's memory).
                drop(region);
                drop(set);
                drop(set_rates);
                self.rebuild_list_with(&members, predicted)?;
                drop(members);
                let k: Vec<usize> = (0..fine.len()).collect();
                let list = &self.list.as_ref().expect("rebuild_list_with keeps a list").list;
                region = Region::new(&fine, 0, &self.particles, list, n_materials, &self.domain, marks);
                set = region.gather(&self.particles);
                set.copy_from(&region.fine_local, &fine_state, &k);
                renumber(&mut set);
                set_rates = r0.gather_step(&region.members);
                set_rates.copy_step_from(&region.fine_local, &fine_rates, &k);
            }
            let sizes = StepSizes { dt: tau, fine: &region.is_fine, fine_dt: delta };
            let time = self.time + tau;
            start.save_half(&set, &set_rates, sizes, false);
            predict(&mut set, &set_rates, sizes);
            self.finish_region(&mut set, &region, time)?;
            let damage_step = Some(DamageStep { half: &start.damage_cbrt, sizes });
            let mut r = self.rates_on(&set, &region.ranges, &region.list, Detail::Step, damage_step);
            self.region_evaluations += 1;
            self.region_particle_evaluations += region.fine.len() as u64;
            // The ring is not evaluated (its rows are empty): it keeps the step's start's rates.
            r.copy_step_from(&region.ring_local, &set_rates, &region.ring_local);
            correct(&mut set, &start, &mut r, sizes);
            self.finish_region(&mut set, &region, time)?;
            set_rates.copy_step_from(&region.fine_local, &r, &region.fine_local);
        }
        for (&i, &g) in region.fine_local.iter().zip(&region.fine) {
            set.id[i] = self.particles.id[g];
        }
        self.start = start;
        self.marks = std::mem::take(&mut region.local);
        self.particles.copy_from(&region.fine, &set, &region.fine_local);
        r0.copy_step_from(&region.fine, &set_rates, &region.fine_local);
        flags.resize(self.particles.len(), false);
        for &g in &region.fine {
            flags[g] = true;
        }
        Ok(region.fine.len())
    }

    /// The region's predicted positions and h of one sub-step (as [`predict`] gives them).
    fn region_predicted(set: &Particles, rates: &Rates, sizes: StepSizes) -> (Vec<Vector3<f64>>, Vec<f64>) {
        let pos = (0..set.len())
            .map(|i| {
                let (dt, r) = (sizes.of(i), &rates.particle[i]);
                set.pos[i] + (r.dpos * dt + r.dvel * (0.5 * dt * dt))
            })
            .collect();
        let h = (0..set.len())
            .map(|i| rates.dh.get(i).map_or(set.h[i], |dh| set.h[i] + dh * sizes.of(i)))
            .collect();
        (pos, h)
    }

    /// Whether the Verlet list holds the sub-step's predicted state: the region's particles
    /// predicted, the others at the step's start.
    fn region_list_holds(
        &self,
        region: &Region,
        set: &Particles,
        rates: &Rates,
        tau: f64,
        delta: f64,
    ) -> bool {
        let Some(v) = self.list.as_ref() else { return false };
        let sizes = StepSizes { dt: tau, fine: &region.is_fine, fine_dt: delta };
        let (pos, h) = Self::region_predicted(set, rates, sizes);
        let p = &self.particles;
        v.holds(&self.domain, self.config.neighbour_skin, |g| match region.local[g] {
            u32::MAX => (p.pos[g], p.h[g]),
            i => (pos[i as usize], h[i as usize]),
        })
    }

    /// Builds the Verlet list at the sub-step's predicted state: the particles `members` at
    /// `predicted` (their positions and h, as [`Simulation::region_predicted`] gives them),
    /// the others at the step's start.
    fn rebuild_list_with(
        &mut self,
        members: &[usize],
        predicted: (Vec<Vector3<f64>>, Vec<f64>),
    ) -> Result<(), SphError> {
        let (mut pos, h) = predicted;
        let domain = self.domain;
        pos.iter_mut().for_each(|x| domain.wrap(x));
        let kept: Vec<(Vector3<f64>, f64)> =
            members.iter().map(|&g| (self.particles.pos[g], self.particles.h[g])).collect();
        for (k, &g) in members.iter().enumerate() {
            self.particles.pos[g] = pos[k];
            self.particles.h[g] = h[k];
        }
        drop((pos, h));
        self.list = None;
        let built = self.candidates();
        let at = (self.particles.pos.clone(), self.particles.h.clone());
        for (&g, &(x, h)) in members.iter().zip(&kept) {
            self.particles.pos[g] = x;
            self.particles.h[g] = h;
        }
        self.list_builds += 1;
        self.list = Some(VerletList { list: built?, pos: at.0, h: at.1 });
        Ok(())
    }

    /// [`finish`] on the region's particles, with a failure reported by the particle's id.
    fn finish_region(&self, set: &mut Particles, region: &Region, time: f64) -> Result<(), SphError> {
        let cfg = &self.config;
        finish(set, &self.materials, &region.ranges, cfg, &self.domain, time).map_err(|e| match e {
            SphError::NonFinite { particle_id, field, value, time } => SphError::NonFinite {
                particle_id: self.particles.id[region.members[particle_id as usize]],
                field,
                value,
                time,
            },
            e => e,
        })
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
        if let Some(r) = self.rates.as_mut() {
            r.permute(&order);
        }
        self.list = None;
        Ok(())
    }

    /// Advances by one step of at most `dt_max` seconds.
    ///
    /// Stages, in order ([`Simulation`] gives the scheme): the rates fₙ the last step left
    /// (or, before the first, an evaluation of the current state); dt from the criteria;
    /// the drift and prediction, then yield, floors, caps and wrap, and the finiteness check;
    /// keep the Verlet list or rebuild it if particles moved beyond the skin, and evaluate f*;
    /// the correction, then yield, floors, caps, wrap and the check again; reorder by cell
    /// (and drop the list) every `reorder_interval` steps. Where the damage cap limits some
    /// particles below dt, they and their neighbours first take their sub-steps but the last
    /// ([`crate::local_time_steps`]), which the stages above then finish with dt/n for them.
    pub fn step(&mut self, dt_max: f64) -> Result<StepInfo, SphError> {
        let mut r0 = match self.rates.take() {
            Some(r) => r,
            None => self.evaluate_now(None)?,
        };
        let (mut info, seeds) = self.time_step(&r0, dt_max)?;
        let dt = info.dt;
        // The fine flags are scratch space kept between steps for their allocation.
        let mut fine = std::mem::take(&mut self.fine);
        fine.clear();
        if info.substeps > 1 {
            info.fine_particles = self.substep_region(seeds, &mut r0, dt, info.substeps, &mut fine)?;
        }
        let sizes = StepSizes { dt, fine: &fine, fine_dt: dt / f64::from(info.substeps) };
        // The damage cap's predictor rate, only where something can fracture.
        let capped = self.config.max_damage_change.is_some()
            && self.materials.iter().any(|m| m.fracture != Fracture::None);
        self.start.save_half(&self.particles, &r0, sizes, capped);
        predict(&mut self.particles, &r0, sizes);
        drop(r0);
        self.finish_stage(self.time + dt)?;
        let mut r1 = self.evaluate_now(Some(sizes))?;
        correct(&mut self.particles, &self.start, &mut r1, sizes);
        self.fine = fine;
        self.time += dt;
        self.steps += 1;
        self.finish_stage(self.time)?;
        self.rates = Some(r1);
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

    /// [`finish`] on every particle.
    fn finish_stage(&mut self, time: f64) -> Result<(), SphError> {
        finish(&mut self.particles, &self.materials, &self.ranges, &self.config, &self.domain, time)
    }

    /// dt from the criteria of [`crate::time_step`], at most `dt_max`, and under local time
    /// steps the fracturing region's sub-steps and its seeds (the particles whose damage step
    /// is below dt, by index); a step below `dt_collapse_fraction` of the first step's
    /// Courant limit (the fine level's, where it has one) ends the run.
    ///
    /// The region takes n = ⌈dt/dt_d⌉ sub-steps, dt_d the smallest damage step, at most
    /// `RunConfig::damage_substeps`: beyond that dt shrinks to that many damage steps.
    fn time_step(&mut self, rates: &Rates, dt_max: f64) -> Result<(StepInfo, Vec<usize>), SphError> {
        let local = self.local_damage_steps();
        let choice =
            time_step::choose(&self.particles, &self.materials, &self.ranges, &self.config, rates, local);
        let mut info = StepInfo {
            dt: choice.dt,
            limit: choice.limit,
            limiting_particle: choice.particle,
            neighbours_mean: choice.neighbours_mean,
            substeps: 1,
            fine_particles: 0,
        };
        // The damage steps of the growth at the step's predicted end too, where it is faster
        // than the bound (it starts or speeds up within the step).
        let mut damage = choice.damage;
        if local {
            if let Some(max_change) = self.config.max_damage_change {
                let p = &self.particles;
                let ahead = predicted_growth(
                    p,
                    rates,
                    info.dt.min(dt_max),
                    &self.materials,
                    &self.ranges,
                    &self.config,
                );
                damage.extend(ahead.into_iter().filter_map(|(a, rate, active)| {
                    let headroom = damage_cap(active, p.flaws.of(p.id[a]).len() as u32) - p.damage_cbrt[a];
                    (headroom > max_change).then(|| (a, max_change / rate))
                }));
                damage.sort_by(|x, y| x.0.cmp(&y.0).then(x.1.total_cmp(&y.1)));
                damage.dedup_by_key(|x| x.0);
            }
        }
        // The smallest damage step (the first particle of the smallest), if below dt.
        let smallest =
            damage.iter().copied().reduce(|x, y| if y.1 < x.1 { y } else { x }).filter(|&(_, d)| d < info.dt);
        let cfg = &self.config;
        let first = *self.first_courant_dt.get_or_insert(choice.courant_min);
        let (shortest, criterion, particle) = match smallest {
            Some((a, d)) => (d, StepLimit::Damage, Some(a)),
            None => (info.dt, info.limit, info.limiting_particle),
        };
        let collapsed = shortest.is_nan() || shortest < cfg.dt_collapse_fraction * first;
        if collapsed {
            let a = particle.unwrap_or(0);
            return Err(SphError::TimeStepCollapse {
                dt: shortest,
                first_dt: first,
                fraction: cfg.dt_collapse_fraction,
                particle_id: self.particles.id.get(a).copied().unwrap_or(0),
                criterion: criterion.name(),
                time: self.time,
            });
        }
        if dt_max < info.dt {
            info.dt = dt_max;
            info.limit = StepLimit::EndTime;
            info.limiting_particle = None;
        }
        let mut seeds = Vec::new();
        if let Some((a, d)) = smallest.filter(|&(_, d)| d < info.dt) {
            let most = f64::from(cfg.damage_substeps);
            let n = (info.dt / d).ceil();
            if n > most {
                info.dt = most * d;
                info.limit = StepLimit::Damage;
                info.limiting_particle = Some(a);
            }
            info.substeps = n.min(most) as u32;
            seeds = damage.iter().filter(|&&(_, d)| d < info.dt).map(|&(b, _)| b).collect();
        }
        Ok((info, seeds))
    }
}

/// Yield limit, density floor, damage cap, periodic wrap and the finiteness check after a
/// stage, on the particles `p` whose materials lie in `ranges`.
fn finish(
    p: &mut Particles,
    materials: &[Material],
    ranges: &[Range<usize>],
    config: &RunConfig,
    domain: &Domain,
    time: f64,
) -> Result<(), SphError> {
    let mode = config.von_mises_return;
    for (mat, range) in materials.iter().zip(ranges) {
        let (rheology, eos) = (&mat.rheology, &mat.eos);
        let r = range.clone();
        p.stress[r.clone()]
            .par_iter_mut()
            .zip(p.energy[r.clone()].par_iter())
            .zip(p.density[r.clone()].par_iter())
            .zip(p.damage_cbrt[r].par_iter())
            .for_each(|(((s, &energy), &density), &d)| {
                let state = YieldState { eos, density, energy, damage: d * d * d };
                *s = Symmetric::from_upper(&rheology.plastic_return(&s.to_matrix(), &state, mode));
            });
    }
    // Continuity in docs/physics.md's form changes ρ_a at the rate of its neighbours' mass, so
    // a particle whose ρ_a lags its neighbourhood (ice beside basalt) reaches ρ = 0 in
    // finite time in a free expansion, where material without tension does not resist
    // (`tests/free_expansion.rs`). The density is kept at or above `density_floor` ρ0,
    // the scale docs/physics.md's rate limit already resolves ρ to (ARCHITECTURE.md,
    // "Deviations"). A non-finite density fails the comparison and is reported below.
    for (mat, range) in materials.iter().zip(ranges) {
        if let Some(rho0) = mat.eos.reference_density() {
            let floor = config.density_floor * rho0;
            p.density[range.clone()].par_iter_mut().for_each(|rho| {
                if *rho < floor {
                    *rho = floor;
                }
            });
        }
    }
    if let Some(switch) = config.viscosity_switch {
        let (lo, hi) = (switch.alpha_min, config.av_alpha);
        p.av_alpha.par_iter_mut().for_each(|alpha| *alpha = alpha.clamp(lo, hi));
    }
    let flaws = &p.flaws;
    p.damage_cbrt.par_iter_mut().zip(&p.active_flaws).zip(&p.id).for_each(|((d, &act), &id)| {
        let n_flaws = if flaws.is_empty() { 0 } else { flaws.of(id).len() as u32 };
        *d = d.clamp(0.0, damage_cap(act, n_flaws));
    });
    p.pos.par_iter_mut().for_each(|x| domain.wrap(x));
    check_finite(p, time)
}

/// The first-order fields at the start of a step, which the correction starts from (the
/// clamps after the prediction, the yield return, the density floor and the damage cap,
/// must not leak into the corrected state).
#[derive(Default)]
struct StepStart {
    vel: Vec<nalgebra::Vector3<f64>>,
    density: Vec<f64>,
    energy: Vec<f64>,
    h: Vec<f64>,
    stress: Vec<Symmetric>,
    damage_cbrt: Vec<f64>,
    av_alpha: Vec<f64>,
    /// The predictor's d(D^(1/3))/dt, kept only under the damage-change cap, which bounds
    /// the larger of it and the corrector's ([`Rates::damage_rate_bound`]).
    ddamage_cbrt: Vec<f64>,
}

impl StepStart {
    /// Keeps qₙ + dt/2 q̇ₙ of every first-order field: the start of the step with the first
    /// half of the trapezoid already added, so that the rates q̇ₙ are not needed again and
    /// are dropped before the evaluation that replaces them (one set of rates in memory, not
    /// two).
    fn save_half(&mut self, p: &Particles, r0: &Rates, sizes: StepSizes, keep_damage_rate: bool) {
        let f = |a: usize| 0.5 * sizes.of(a);
        let r = &r0.particle;
        let half = |dst: &mut Vec<f64>, q: &[f64], rate: fn(&ParticleRate) -> f64| {
            dst.clear();
            dst.par_extend(q.par_iter().zip(r.par_iter()).enumerate().map(|(a, (&q, r))| q + rate(r) * f(a)));
        };
        half(&mut self.density, &p.density, |r| r.ddensity);
        half(&mut self.energy, &p.energy, |r| r.denergy);
        // h moves only under variable h (`Rates::dh` is empty otherwise).
        self.h.clear();
        self.h
            .par_extend(p.h.par_iter().zip(r0.dh.par_iter()).enumerate().map(|(a, (&h, &dh))| h + dh * f(a)));
        half(&mut self.damage_cbrt, &p.damage_cbrt, |r| r.ddamage_cbrt);
        // α moves only under the viscosity switch (both fields are empty otherwise).
        self.av_alpha.clear();
        self.av_alpha.par_extend(
            p.av_alpha.par_iter().zip(&r0.dav_alpha).enumerate().map(|(a, (&alpha, &da))| alpha + da * f(a)),
        );
        self.ddamage_cbrt.clear();
        if keep_damage_rate {
            self.ddamage_cbrt.par_extend(r.par_iter().map(|r| r.ddamage_cbrt));
        }
        self.vel.clear();
        self.vel
            .par_extend(p.vel.par_iter().zip(r.par_iter()).enumerate().map(|(a, (&v, r))| v + r.dvel * f(a)));
        self.stress.clear();
        self.stress.par_extend(
            p.stress.par_iter().zip(r.par_iter()).enumerate().map(|(a, (&s, r))| s + r.dstress * f(a)),
        );
    }
}

/// The drift and prediction: x ← x + dt ẋ₀ + dt²/2 a₀, and q ← q + dt q̇₀ for every
/// first-order field; the activated flaws become those the rates found.
/// Every held body must have particles (a misspelt body id would otherwise hold nothing).
fn check_held(p: &Particles, held: &[u32]) -> Result<(), SphError> {
    match held.iter().find(|b| !p.body.contains(b)) {
        Some(b) => Err(SphError::InvalidSetup(format!("held bodies: body {b} has no particles"))),
        None => Ok(()),
    }
}

/// The kinematic boundary of [`Simulation::with_held_bodies`]: a held particle's acceleration
/// is zero and its drift its own velocity.
fn hold(p: &Particles, held: &[u32], rates: &mut Rates) {
    rates.particle.par_iter_mut().enumerate().for_each(|(a, r)| {
        if held.binary_search(&p.body[a]).is_ok() {
            r.dvel = Vector3::zeros();
            r.dpos = p.vel[a];
        }
    });
    let Rates { gravity_acceleration, .. } = rates;
    gravity_acceleration.par_iter_mut().enumerate().for_each(|(a, g)| {
        if held.binary_search(&p.body[a]).is_ok() {
            *g = Vector3::zeros();
        }
    });
}

fn predict(p: &mut Particles, r0: &Rates, sizes: StepSizes) {
    let Particles { pos, vel, density, energy, h, stress, damage_cbrt, active_flaws, av_alpha, .. } = p;
    pos.par_iter_mut()
        .zip(vel.par_iter_mut())
        .zip(density.par_iter_mut())
        .zip(energy.par_iter_mut())
        .zip(stress.par_iter_mut())
        .zip(damage_cbrt.par_iter_mut().zip(active_flaws.par_iter_mut()))
        .zip(r0.particle.par_iter())
        .enumerate()
        .for_each(|(a, ((((((x, v), rho), u), s), (d, act)), r))| {
            let dt = sizes.of(a);
            let half_dt2 = 0.5 * dt * dt;
            *x += r.dpos * dt + r.dvel * half_dt2;
            *v += r.dvel * dt;
            *rho += r.ddensity * dt;
            *u += r.denergy * dt;
            *s = *s + r.dstress * dt;
            *d += r.ddamage_cbrt * dt;
            *act = r.active_flaws;
        });
    av_alpha
        .par_iter_mut()
        .zip(&r0.dav_alpha)
        .enumerate()
        .for_each(|(a, (alpha, da))| *alpha += da * sizes.of(a));
    h.par_iter_mut().zip(&r0.dh).enumerate().for_each(|(a, (h, dh))| *h += dh * sizes.of(a));
}

/// The correction q ← qₙ + dt/2 (q̇₀ + q̇₁) of every first-order field, from the half-stepped
/// start qₙ + dt/2 q̇₀ that [`StepStart::save_half`] kept (positions are not corrected: their
/// drift is already second order); flaws activated at either state stay activated (the
/// prediction gave the particles the count of q̇₀'s evaluation).
///
/// Then the energy rate `r1` hands to the next step is made consistent with the velocity the
/// particles now have. The pair sums conserve energy at the state they see, Σ m u̇ =
/// −Σ m v*·a_sph, but r1 saw the predicted v*, which the correction moved by −e, e = v* −
/// vₙ₊₁ = −dt/2 (a₁ − a₀). Used as the next step's u̇₀ unchanged, the mismatch Σ m e·a_sph
/// makes the energy error of a step O(dt³) instead of the trapezoid's O(dt⁴) (measured: 60×
/// the drift of two evaluations per step in `tests/conservation.rs`). Adding each
/// particle's e·a_sph to its u̇ removes it: the total work is then that at the velocities
/// the particles have, and the step's energy error is Heun's, dt²/8 Σ m |a₁ − a₀|². Per
/// particle this books the O(dt²) work on the particle itself rather than on its pairs,
/// within the scheme's local error. Gravity is left out: its force does not depend on v.
fn correct(p: &mut Particles, half: &StepStart, r1: &mut Rates, sizes: StepSizes) {
    let f = |a: usize| 0.5 * sizes.of(a);
    let gravity = &r1.gravity_acceleration;
    let Particles { vel, density, energy, h, stress, damage_cbrt, active_flaws, av_alpha, .. } = p;
    vel.par_iter_mut()
        .zip(density.par_iter_mut())
        .zip(energy.par_iter_mut())
        .zip(stress.par_iter_mut())
        .zip(damage_cbrt.par_iter_mut().zip(active_flaws.par_iter_mut()))
        .zip(r1.particle.par_iter_mut())
        .enumerate()
        .for_each(|(a, (((((v, rho), u), s), (d, act)), y))| {
            let a_gravity = gravity.get(a).copied().unwrap_or_else(Vector3::zeros);
            let f = f(a);
            let v1 = half.vel[a] + y.dvel * f;
            let e = *v - v1;
            *v = v1;
            *rho = half.density[a] + y.ddensity * f;
            *u = half.energy[a] + y.denergy * f;
            *s = half.stress[a] + y.dstress * f;
            *d = half.damage_cbrt[a] + y.ddamage_cbrt * f;
            *act = y.active_flaws.max(*act);
            y.denergy += e.dot(&(y.dvel - a_gravity));
        });
    av_alpha
        .par_iter_mut()
        .zip(&half.av_alpha)
        .zip(&r1.dav_alpha)
        .enumerate()
        .for_each(|(a, ((alpha, &alpha_half), &da))| *alpha = alpha_half + da * f(a));
    h.par_iter_mut()
        .zip(&half.h)
        .zip(&r1.dh)
        .enumerate()
        .for_each(|(a, ((h, &h_half), &dh))| *h = h_half + dh * f(a));
    r1.damage_rate_bound =
        half.ddamage_cbrt.par_iter().zip(&r1.particle).map(|(&d0, y)| d0.max(y.ddamage_cbrt)).collect();
    // Its only reader was the energy bookkeeping above: the rates the next step starts from
    // do not carry it.
    r1.gravity_acceleration = Vec::new();
}
