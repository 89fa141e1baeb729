//! The right-hand side: time derivatives of every evolved field (docs/physics.md, "Equations").
//!
//! One evaluation is two passes:
//! 1. per particle, per material range (dispatch outside the loop): EOS → P, c; damage
//!    (P ← (1 − D)P in tension, S ← (1 − D)S), σ = −P I + S; the signal speed
//!    c_sig = sqrt(c² + 4μ(1 − D)/(3ρ)); flaw activation from σ_max and the damage growth
//!    rate; the artificial-stress tensor;
//! 2. one gather pass over neighbours (each particle sums over its own partners, in the
//!    fixed order of the cell grid), calling the pair terms of [`crate::equations`] in a
//!    fixed order: continuity, the correction matrix M and the velocity gradient, momentum
//!    with the work sum of the energy equation, artificial viscosity, artificial stress and
//!    XSPH (the last two only where on: the loop is monomorphised per combination); then per
//!    particle the corrected ∇v, the Hooke–Jaumann rate and, under the viscosity switch,
//!    dα/dt from ∇·v = tr ∇v.
//!
//! All pair terms use ∇_a W_ab = ∇W(x_a − x_b, h_ab), exactly antisymmetric.
//!
//! With self-gravity on, a third pass adds each particle's gravitational acceleration
//! ([`crate::gravity`]) to dv/dt, after the pair sum, and keeps it apart for the energy
//! bookkeeping of the correction (the potential only where [`Detail::Full`] asks for it).

use crate::artificial_stress;
use crate::artificial_viscosity::{alpha_rate, coefficients};
use crate::config::{AvSoundSpeed, MomentumForm, RunConfig};
use crate::domain::Domain;
use crate::equations::{
    self,
    artificial_viscosity::ArtificialViscosity,
    continuity::Continuity,
    corrected_momentum::{stress_of, CorrectedMomentumEnergy},
    momentum_energy::MomentumEnergy,
    sym6,
    velocity_gradient::VelocityGradient,
    LaneSums, Off, Pair, PairTerm, Partner, Partners, Sums,
};
use crate::fracture::{
    damage_cap, damage_growth_rate, damaged_pressure, flaws_at_strain, largest_principal_value,
    principal_value_bound, young_modulus, Fracture,
};
use crate::gravity::{self, Sources};
use crate::kernel::Kernel;
use crate::lanes::{F64s, LANES};
use crate::local_time_steps::StepSizes;
use crate::material::Material;
use crate::neighbours::NeighbourList;
use crate::particles::{permute_field, Particles};
use crate::rheology::hooke_jaumann::stress_rate;
use crate::rheology::YieldState;
use crate::symmetric::Symmetric;
use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::ops::Range;

/// The time derivatives of one particle, and what the time-step criteria need.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ParticleRate {
    /// dx/dt: the velocity, plus the XSPH term where on.
    pub dpos: Vector3<f64>,
    /// dv/dt, self-gravity's part included.
    pub dvel: Vector3<f64>,
    /// dρ/dt.
    pub ddensity: f64,
    /// du/dt.
    pub denergy: f64,
    /// dS/dt (symmetric).
    pub dstress: Symmetric,
    /// d(D^(1/3))/dt at the flaws active at this strain (zero for particles with too few neighbours or
    /// without an active flaw); the integrator holds D at its cap.
    pub ddamage_cbrt: f64,
    /// Activated flaws at this state (never fewer than the stored count).
    pub active_flaws: u32,
    /// Number of neighbours.
    pub neighbours: u32,
    /// max_b |μ_ab| over approaching pairs (artificial viscosity), for the Courant limit.
    pub max_av_mu: f64,
    /// The signal speed c_sig of this particle.
    pub signal_speed: f64,
    /// Whether the linear-consistency correction was applied.
    pub corrected: bool,
}

/// One full right-hand side, with the EOS results it used.
///
/// What only some runs or callers need is kept outside [`ParticleRate`], in fields that are
/// empty otherwise, so that the rates a step keeps are no larger than its integration needs.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Rates {
    pub particle: Vec<ParticleRate>,
    /// The pressure used: the EOS value, with tension reduced by (1 − D); filled only by
    /// [`crate::Simulation::rates`] (for snapshots), as is the sound speed.
    pub pressure: Vec<f64>,
    pub sound_speed: Vec<f64>,
    /// The gravitational potential Φ (J/kg) of each particle; filled only by
    /// [`crate::Simulation::rates`] with self-gravity on (a step does not sum it: the energy
    /// diagnostics evaluate it themselves).
    pub gravitational_potential: Vec<f64>,
    /// dh/dt = −h ρ̇/(3ρ) of each particle; empty unless variable h is on (h is then fixed,
    /// and a step leaves it alone).
    pub dh: Vec<f64>,
    /// dα/dt of each particle's viscosity α; empty unless the viscosity switch is on (α is
    /// then the run's fixed value).
    #[serde(default)]
    pub dav_alpha: Vec<f64>,
    /// The part of dv/dt that self-gravity gives; empty when it is off, and in the rates a
    /// step keeps for the next (the correction, its only reader, has used it).
    pub gravity_acceleration: Vec<Vector3<f64>>,
    /// The velocity gradient (∇v)^{αβ} = ∂v^α/∂x^β of each particle, corrected where
    /// [`ParticleRate::corrected`] says; filled only by [`crate::Simulation::rates`] (the
    /// steps do not keep it: the Hooke–Jaumann rate is its only use there).
    pub velocity_gradient: Vec<Matrix3<f64>>,
    /// The larger of the two d(D^(1/3))/dt of the step that produced these rates, its
    /// predictor's (the rates it started from) and its corrector's ([`ParticleRate`]), which
    /// the optional damage-change cap of the next step reads; empty unless
    /// `RunConfig::max_damage_change` is on, and before a run's first step.
    #[serde(default)]
    pub damage_rate_bound: Vec<f64>,
}

impl Rates {
    /// Reorders every per-particle entry as [`Particles::permute`] does.
    pub fn permute(&mut self, order: &[usize]) {
        let mut done = Vec::new();
        permute_field(&mut self.particle, order, &mut done);
        permute_field(&mut self.pressure, order, &mut done);
        permute_field(&mut self.sound_speed, order, &mut done);
        permute_field(&mut self.gravitational_potential, order, &mut done);
        permute_field(&mut self.dh, order, &mut done);
        permute_field(&mut self.dav_alpha, order, &mut done);
        permute_field(&mut self.gravity_acceleration, order, &mut done);
        permute_field(&mut self.velocity_gradient, order, &mut done);
        permute_field(&mut self.damage_rate_bound, order, &mut done);
    }

    /// The rates a step integrates (`particle`, `dh`, `dav_alpha`) of the particles
    /// `indices`, in that order.
    pub(crate) fn gather_step(&self, indices: &[usize]) -> Rates {
        let pick =
            |v: &[f64]| if v.is_empty() { Vec::new() } else { indices.iter().map(|&i| v[i]).collect() };
        Rates {
            particle: indices.iter().map(|&i| self.particle[i]).collect(),
            dh: pick(&self.dh),
            dav_alpha: pick(&self.dav_alpha),
            ..Rates::default()
        }
    }

    /// Particle `targets[k]` takes the rates a step integrates of `from`'s `sources[k]`.
    pub(crate) fn copy_step_from(&mut self, targets: &[usize], from: &Rates, sources: &[usize]) {
        for (&t, &s) in targets.iter().zip(sources) {
            self.particle[t] = from.particle[s];
            if !self.dh.is_empty() {
                self.dh[t] = from.dh[s];
            }
            if !self.dav_alpha.is_empty() {
                self.dav_alpha[t] = from.dav_alpha[s];
            }
        }
    }
}

/// Everything an evaluation reads besides the particles.
pub struct Context<'a> {
    pub materials: &'a [Material],
    pub ranges: &'a [Range<usize>],
    pub config: &'a RunConfig,
    pub domain: &'a Domain,
    /// Where the evaluation is a step's, at its predicted state: the damage its stresses
    /// carry is taken to the end of the step first ([`DamageStep`]). `None` evaluates the
    /// state as it is (the first evaluation of a run, outputs, tests).
    pub damage_step: Option<DamageStep<'a>>,
}

/// The end-of-step damage of a step's evaluation (docs/physics.md, "Fracture").
///
/// The growth rate d(D^(1/3))/dt = n_now c_g/R_s depends on the strain alone, and the strain
/// σ_max/((1 − D)E) of the predicted state is known before the pair pass. The correction's
/// D^(1/3)ₙ₊₁ = D^(1/3)ₙ + dt/2 (ḋₙ + ḋ*) is then known too, and pass one gives the stresses
/// of the pair pass that damage instead of the predictor's D^(1/3)ₙ + dt ḋₙ. With a steep
/// flaw distribution the rate rises many-fold within a step as the strain passes the flaws
/// (n ∝ ε^m), and a predictor's damage at the rate of the step's start left the stress the
/// forces saw a step behind the breaking: on the seed's impact at Δx = 0.6 m and 6 ms, at the
/// damage cap 0.1, the damaged mass was 1.6 points below its converged value, and is 0.5 with
/// this (ARCHITECTURE.md, "Time step"). The correction integrates the same rate, so the forces see
/// the damage the step ends with, except on a particle left with fewer than
/// `RunConfig::min_neighbours` neighbours, whose growth the pair pass then zeroes.
#[derive(Clone, Copy)]
pub struct DamageStep<'a> {
    /// D^(1/3)ₙ + dt/2 d(D^(1/3))/dtₙ of every particle: the correction's half-stepped start.
    pub half: &'a [f64],
    /// Each particle's dt.
    pub sizes: StepSizes<'a>,
}

/// The crack growth each fracturing particle will have at the end of a step of `dt` from
/// the rates `r0`: d(D^(1/3))/dt at the flaws active at the predicted state's strain, with
/// that state's activated count, for every particle where it is positive (by index,
/// ascending). The state is the prediction q + dt q̇ with the yield return applied, as the
/// step's prediction gives it ([`crate::Simulation`]); the strain follows from the stress
/// alone, as in pass one (`ARCHITECTURE.md`, "Time step": under local time steps this is how
/// a particle whose growth starts or speeds up within a step is found before the step).
pub(crate) fn predicted_growth(
    p: &Particles,
    r0: &Rates,
    dt: f64,
    materials: &[Material],
    ranges: &[Range<usize>],
    cfg: &RunConfig,
) -> Vec<(usize, f64, u32)> {
    let mut out = Vec::new();
    for (mat, range) in materials.iter().zip(ranges) {
        let Some(fc) = FractureConstants::of(mat) else { continue };
        let (eos, rheology, mode) = (&mat.eos, &mat.rheology, cfg.von_mises_return);
        let found: Vec<(usize, f64, u32)> = range
            .clone()
            .into_par_iter()
            .filter_map(|a| {
                let r = &r0.particle[a];
                let thresholds = p.flaws.of(p.id[a]);
                if thresholds.is_empty() {
                    return None;
                }
                let rho = p.density[a] + r.ddensity * dt;
                let u = p.energy[a] + r.denergy * dt;
                let dcbrt = (p.damage_cbrt[a] + r.ddamage_cbrt * dt).clamp(0.0, 1.0);
                let damage = dcbrt * dcbrt * dcbrt;
                let (mut pressure, mut sound_speed) = ([0.0], [0.0]);
                eos.evaluate_range(&[rho], &[u], &mut pressure, &mut sound_speed);
                let state = YieldState { eos, density: rho, energy: u, damage };
                let s = rheology.plastic_return(&(p.stress[a] + r.dstress * dt).to_matrix(), &state, mode);
                let sigma = s * (1.0 - damage) - Matrix3::identity() * damaged_pressure(pressure[0], damage);
                let now = fc.flaws_active(thresholds, &sigma, damage);
                let rate = damage_growth_rate(now, fc.bulk_modulus, fc.shear_modulus, rho, p.h[a]);
                (rate > 0.0).then_some((a, rate, now.max(r.active_flaws)))
            })
            .collect();
        out.extend(found);
    }
    out
}

/// Per-particle quantities of pass 1.
struct PassOne {
    /// The damage-reduced pressure.
    pressure: Vec<f64>,
    sound_speed: Vec<f64>,
    local: Vec<Local>,
    /// What the pair pass reads of each particle.
    partners: Vec<Partner>,
    /// Artificial-stress tensors R_a, when on.
    art_stress: Option<Vec<Matrix3<f64>>>,
}

/// What pass 1 finds for one particle besides its partner record (which holds the
/// artificial viscosity's sound speed and σ/ρ² with the damage-reduced σ = −P_D I + (1 − D) S).
#[derive(Clone, Copy)]
struct Local {
    /// μ at the particle's energy (Hooke's law evolves S with the intact modulus; damage
    /// acts on the stress that is used).
    shear_modulus: f64,
    /// Activated flaws, at least the stored count.
    active_flaws: u32,
    /// d(D^(1/3))/dt before the neighbour-count rule.
    damage_rate: f64,
    /// The signal speed c_sig = sqrt(c² + 4μ(1 − D)/(3ρ)), for the Courant limit and the
    /// viscosity switch.
    signal_speed: f64,
}

/// The constants of a fracturing material: the Weibull model, K, the cold μ and E.
#[derive(Clone, Copy)]
struct FractureConstants {
    bulk_modulus: f64,
    shear_modulus: f64,
    young_modulus: f64,
}

impl FractureConstants {
    /// The flaws of `thresholds` active at the strain of the stress `sigma` that acts at
    /// damage `damage`. None is active below σ_max = ε₁ (1 − D) E, ε₁ the weakest flaw's
    /// threshold; the closed-form eigenvalue is only needed above its cheap upper bound.
    fn flaws_active(&self, thresholds: &[f32], sigma: &Matrix3<f64>, damage: f64) -> u32 {
        let weakest = thresholds.first().map(|&t| f64::from(t) * (1.0 - damage) * self.young_modulus);
        if weakest.is_some_and(|needed| principal_value_bound(sigma) > needed) {
            flaws_at_strain(thresholds, largest_principal_value(sigma), damage, self.young_modulus)
        } else {
            0
        }
    }

    fn of(mat: &Material) -> Option<Self> {
        match mat.fracture {
            Fracture::None => None,
            Fracture::GradyKipp(_) => {
                let bulk_modulus = mat.eos.bulk_modulus()?;
                let shear_modulus = mat.rheology.cold_shear_modulus();
                Some(Self {
                    bulk_modulus,
                    shear_modulus,
                    young_modulus: young_modulus(bulk_modulus, shear_modulus),
                })
            }
        }
    }
}

fn pass_one(p: &Particles, ctx: &Context) -> PassOne {
    let n = p.len();
    let cfg = ctx.config;
    let mut pressure = vec![0.0; n];
    let mut sound_speed = vec![0.0; n];
    let mut local = Vec::with_capacity(n);
    let mut partners = Vec::with_capacity(n);
    for (mat, range) in ctx.materials.iter().zip(ctx.ranges) {
        let r = range.clone();
        mat.eos.evaluate_range(
            &p.density[r.clone()],
            &p.energy[r.clone()],
            &mut pressure[r.clone()],
            &mut sound_speed[r.clone()],
        );
        let rheology = mat.rheology;
        let fracture = FractureConstants::of(mat);
        let (pressure, sound_speed) = (&pressure, &sound_speed);
        let mut out = (std::mem::take(&mut local), std::mem::take(&mut partners));
        let damage_step = ctx.damage_step;
        out.par_extend(r.into_par_iter().map(move |a| {
            let rho = p.density[a];
            let mut dcbrt = p.damage_cbrt[a];
            let mut damage = dcbrt * dcbrt * dcbrt;
            let shear_modulus = rheology.shear_modulus(p.energy[a]);
            let damaged_stress = |damage: f64| {
                p.stress[a].to_matrix() * (1.0 - damage)
                    - Matrix3::identity() * damaged_pressure(pressure[a], damage)
            };
            let mut sigma = damaged_stress(damage);
            let mut active = p.active_flaws[a];
            let mut damage_rate = 0.0;
            if let Some(fc) = fracture {
                let thresholds = p.flaws.of(p.id[a]);
                let now = fc.flaws_active(thresholds, &sigma, damage);
                active = active.max(now);
                damage_rate = damage_growth_rate(now, fc.bulk_modulus, fc.shear_modulus, rho, p.h[a]);
                if let Some(step) = damage_step {
                    let cap = damage_cap(active, thresholds.len() as u32);
                    let end = (step.half[a] + 0.5 * step.sizes.of(a) * damage_rate).clamp(0.0, cap);
                    if end != dcbrt {
                        dcbrt = end;
                        damage = dcbrt * dcbrt * dcbrt;
                        sigma = damaged_stress(damage);
                    }
                }
            }
            let signal_speed =
                (sound_speed[a].powi(2) + 4.0 * shear_modulus * (1.0 - damage) / (3.0 * rho)).sqrt();
            let (av_alpha, av_beta) = coefficients(&p.av_alpha, cfg, a);
            let v = p.vel[a];
            let partner = Partner {
                h: p.h[a],
                vel: [v.x, v.y, v.z],
                mass: p.mass[a],
                volume: p.mass[a] / rho,
                density: rho,
                av_sound_speed: match cfg.av_sound_speed {
                    AvSoundSpeed::Longitudinal => signal_speed,
                    AvSoundSpeed::Bulk => sound_speed[a],
                },
                av_alpha,
                av_beta,
                sigma_over_rho2: sym6(&(sigma / (rho * rho))),
            };
            (Local { shear_modulus, active_flaws: active, damage_rate, signal_speed }, partner)
        }));
        (local, partners) = out;
    }
    for (mat, range) in ctx.materials.iter().zip(ctx.ranges) {
        if mat.fracture != Fracture::None {
            pressure[range.clone()].par_iter_mut().zip(&p.damage_cbrt[range.clone()]).for_each(|(pr, &d)| {
                *pr = damaged_pressure(*pr, d * d * d);
            });
        }
    }
    let art_stress = cfg.artificial_stress.map(|a| {
        partners
            .par_iter()
            .map(|b| {
                let s = &b.sigma_over_rho2;
                let rho2 = b.density * b.density;
                let sigma = Matrix3::new(s[0], s[3], s[4], s[3], s[1], s[5], s[4], s[5], s[2]) * rho2;
                artificial_stress::tensor(&sigma, b.density, a.epsilon)
            })
            .collect()
    });
    PassOne { pressure, sound_speed, local, partners, art_stress }
}

/// Up to [`LANES`] partners of particle `a` that pass the pair rule, with their separations,
/// for one pass of [`PairPass::lanes`]; spare lanes hold a itself at zero separation.
struct Staged {
    a: usize,
    b: [usize; LANES],
    /// x_ab and r_ab².
    x: [F64s; 3],
    r2: F64s,
}

/// The vector instructions the pair loop is compiled for, found at run time so that one
/// binary runs on any x86-64 machine at the speed it allows. Only speed differs: the lane
/// arithmetic is IEEE-754 per lane on every one ([`crate::lanes`]).
#[derive(Clone, Copy, Debug)]
enum Isa {
    #[cfg(target_arch = "x86_64")]
    Avx2,
    Baseline,
}

impl Isa {
    /// Every instruction set this machine runs, the widest first (the test of identical bits
    /// compares them all, not only the one [`Isa::detect`] picks).
    #[cfg(test)]
    fn available() -> Vec<Self> {
        let mut all = Vec::new();
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") {
            all.push(Isa::Avx2);
        }
        all.push(Isa::Baseline);
        all
    }

    fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") {
            return Isa::Avx2;
        }
        Isa::Baseline
    }
}

/// What the pair pass reads.
struct PairPass<'a> {
    p: &'a Particles,
    candidates: &'a NeighbourList,
    one: &'a PassOne,
    cfg: &'a RunConfig,
    domain: &'a Domain,
    /// Whether no axis is periodic (x_ab is then the plain difference).
    open: bool,
    /// By material, whether its particles take the volume form of continuity.
    continuity_by_volumes: Vec<bool>,
    isa: Isa,
}

impl PairPass<'_> {
    /// Every particle's rates, with the optional pair terms `art_stress` and `xsph` (each
    /// either its term or [`Off`]): one monomorphised loop per combination, compiled for the
    /// widest vector instructions the machine has ([`Isa`]; the results are the same bits on
    /// every one).
    fn rates<Mo: PairTerm + Sync, A: PairTerm + Sync, X: PairTerm + Sync>(
        &self,
        momentum: &Mo,
        art_stress: &A,
        xsph: &X,
        detail: Detail,
    ) -> PairRates {
        let one = |a: usize| {
            let sums = match self.isa {
                #[cfg(target_arch = "x86_64")]
                // SAFETY: `Isa::Avx2` is only ever `Isa::detect`'s finding on this machine.
                Isa::Avx2 => unsafe { self.sums_avx2(a, momentum, art_stress, xsph) },
                Isa::Baseline => self.sums(a, momentum, art_stress, xsph),
            };
            self.particle(a, sums)
        };
        let all = (0..self.p.len()).into_par_iter();
        let switch = self.cfg.viscosity_switch.is_some();
        let (particle, (velocity_gradient, dav_alpha)) = match (detail, switch) {
            (Detail::Full, true) => all.map(&one).map(|(r, g, d)| (r, (g, d))).unzip(),
            (Detail::Full, false) => {
                let (r, g) = all.map(&one).map(|(r, g, _)| (r, g)).unzip();
                (r, (g, Vec::new()))
            }
            (Detail::Step, true) => {
                let (r, d) = all.map(&one).map(|(r, _, d)| (r, d)).unzip();
                (r, (Vec::new(), d))
            }
            (Detail::Step, false) => (all.map(|a| one(a).0).collect(), (Vec::new(), Vec::new())),
        };
        PairRates { particle, velocity_gradient, dav_alpha }
    }

    /// [`PairPass::rates`] with the optional terms that are on.
    fn with_momentum<Mo: PairTerm + Sync>(
        &self,
        momentum: &Mo,
        art_stress: &Option<equations::artificial_stress::ArtificialStress>,
        xsph: &Option<equations::xsph::Xsph>,
        detail: Detail,
    ) -> PairRates {
        match (art_stress, xsph) {
            (Some(a), Some(x)) => self.rates(momentum, a, x, detail),
            (Some(a), None) => self.rates(momentum, a, &Off, detail),
            (None, Some(x)) => self.rates(momentum, &Off, x, detail),
            (None, None) => self.rates(momentum, &Off, &Off, detail),
        }
    }

    /// Every particle's correction matrix C = M⁻¹, M = −Σ_b V_b x_ab ⊗ ∇_a W_ab over the
    /// partners within 2 h_ab, where [`equations::velocity_gradient::finish`]'s criteria
    /// accept it, else I (symmetric: xx, yy, zz, xy, xz, yz); for the corrected momentum
    /// equation, which needs the neighbours' C, so before the pair pass.
    fn correction_matrices(&self) -> Vec<[f64; 6]> {
        let (cfg, partners) = (self.cfg, &self.one.partners);
        (0..self.p.len())
            .into_par_iter()
            .map(|a| {
                let me = &partners[a];
                let mut m = Matrix3::zeros();
                let mut count = 0usize;
                for b in self.candidates.neighbours(a) {
                    let nb = &partners[b as usize];
                    let x = self.domain.separation(&self.p.pos[a], &self.p.pos[b as usize]);
                    let h = 0.5 * (me.h + nb.h);
                    let r2 = x.norm_squared();
                    if r2 < 4.0 * h * h {
                        count += 1;
                        let r = r2.sqrt();
                        if r > 0.0 {
                            m -= x * cfg.kernel.gradient(&x, r, h).transpose() * nb.volume;
                        }
                    }
                }
                let m = (m + m.transpose()) * 0.5;
                let accepted = (cfg.velocity_gradient_correction && count >= cfg.min_neighbours)
                    .then(|| m.try_inverse())
                    .flatten()
                    .filter(|c| m.norm() * c.norm() <= cfg.correction_max_condition);
                sym6(&accepted.unwrap_or_else(Matrix3::identity))
            })
            .collect()
    }

    /// [`PairPass::sums`] compiled with AVX2, where the four lanes are one register.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn sums_avx2<Mo: PairTerm, A: PairTerm, X: PairTerm>(
        &self,
        a: usize,
        momentum: &Mo,
        art_stress: &A,
        xsph: &X,
    ) -> Sums {
        self.sums(a, momentum, art_stress, xsph)
    }

    /// Particle a's sums over its partners within 2 h_ab: the partners that pass the pair
    /// rule are taken [`LANES`] at a time in index order, and every term adds in the fixed
    /// order of [`PairPass::lanes`].
    #[inline(always)]
    fn sums<Mo: PairTerm, A: PairTerm, X: PairTerm>(
        &self,
        a: usize,
        momentum: &Mo,
        art_stress: &A,
        xsph: &X,
    ) -> Sums {
        let me = &self.one.partners[a];
        let ha = me.h;
        let xa_vec = self.p.pos[a];
        let [xa, ya, za] = [xa_vec.x, xa_vec.y, xa_vec.z];
        let continuity = Continuity { volumes: self.continuity_by_volumes[self.p.material[a] as usize] };
        let mut sums = LaneSums::default();
        let mut count = 0;
        let mut next = Staged { a, b: [a; LANES], x: [F64s::ZERO; 3], r2: F64s::ZERO };
        let mut n = 0;
        let (pos, h) = (&self.p.pos, &self.p.h);
        for b in self.candidates.neighbours(a) {
            let b = b as usize;
            let xb = pos[b];
            let [dx, dy, dz] = if self.open {
                [xa - xb.x, ya - xb.y, za - xb.z]
            } else {
                let d = self.domain.separation(&xa_vec, &xb);
                [d.x, d.y, d.z]
            };
            let r2 = dx * dx + dy * dy + dz * dz;
            let h_ab = 0.5 * (ha + h[b]);
            // Staged in the next free lane always, kept (the lane taken) only if the pair
            // interacts: no branch on the pair rule.
            next.b[n] = b;
            next.x[0].0[n] = dx;
            next.x[1].0[n] = dy;
            next.x[2].0[n] = dz;
            next.r2.0[n] = r2;
            n += usize::from(r2 < 4.0 * h_ab * h_ab);
            if n == LANES {
                self.lanes(&next, &continuity, momentum, art_stress, xsph, &mut sums);
                count += LANES as u32;
                n = 0;
            }
        }
        if n > 0 {
            for l in n..LANES {
                next.b[l] = a;
                next.x[0].0[l] = 0.0;
                next.x[1].0[l] = 0.0;
                next.x[2].0[l] = 0.0;
                next.r2.0[l] = 0.0;
            }
            self.lanes(&next, &continuity, momentum, art_stress, xsph, &mut sums);
            count += n as u32;
        }
        sums.total(count)
    }

    /// Adds the pairs of `staged` to `sums`, every term in the fixed order: continuity, the
    /// velocity gradient and its correction matrix, momentum and energy, artificial
    /// viscosity, artificial stress, (Σ m_b × the force), XSPH.
    #[inline(always)]
    fn lanes<Mo: PairTerm, A: PairTerm, X: PairTerm>(
        &self,
        staged: &Staged,
        continuity: &Continuity,
        momentum: &Mo,
        art_stress: &A,
        xsph: &X,
        sums: &mut LaneSums,
    ) {
        let kernel: Kernel = self.cfg.kernel;
        let me = &self.one.partners[staged.a];
        let nb = Partners::gather(&self.one.partners, &staged.b);
        let x = staged.x;
        let r = staged.r2.sqrt();
        let h_ab = 0.5 * (me.h + nb.h);
        let inv_h = 1.0 / h_ab;
        // ∇_a W_ab = F x_ab, F = 0 at r = 0.
        let inv_h2 = inv_h * inv_h;
        let f = F64s::select(
            r.gt(F64s::ZERO),
            kernel.shape_derivative_lanes(r * inv_h) * inv_h2 * inv_h2 / r,
            F64s::ZERO,
        );
        let grad = [x[0] * f, x[1] * f, x[2] * f];
        let v = [me.vel[0] - nb.vel[0], me.vel[1] - nb.vel[1], me.vel[2] - nb.vel[2]];
        let v_dot_grad = v[0] * grad[0] + v[1] * grad[1] + v[2] * grad[2];
        let pair = Pair { a: staged.a, b: staged.b, me, nb: &nb, x, r, h_ab, inv_h, grad, v, v_dot_grad };
        let mut force = [F64s::ZERO; 3];
        continuity.pair(&pair, &mut force, sums);
        VelocityGradient.pair(&pair, &mut force, sums);
        momentum.pair(&pair, &mut force, sums);
        ArtificialViscosity.pair(&pair, &mut force, sums);
        art_stress.pair(&pair, &mut force, sums);
        for (acc, f) in sums.acc.iter_mut().zip(force) {
            *acc += f * nb.mass;
        }
        xsph.pair(&pair, &mut force, sums);
    }

    /// Particle a's rates from its sums: the corrected velocity gradient, the Hooke–Jaumann
    /// rate, the damage rate, the viscosity switch, variable h and XSPH.
    fn particle(&self, a: usize, sums: Sums) -> (ParticleRate, Matrix3<f64>, f64) {
        let (p, cfg, one) = (self.p, self.cfg, self.one);
        let me = &self.one.partners[a];
        let (ha, ca) = (me.h, one.local[a].signal_speed);
        let (grad_v, corrected) = equations::velocity_gradient::finish(&sums, cfg);
        let enough = sums.count as usize >= cfg.min_neighbours;
        let mu = one.local[a].shear_modulus;
        let ddamage_cbrt = if enough { one.local[a].damage_rate } else { 0.0 };
        let dstress = if mu > 0.0 {
            Symmetric::from_upper(&stress_rate(&grad_v, &p.stress[a].to_matrix(), mu))
        } else {
            Symmetric::default()
        };
        let dav_alpha = match cfg.viscosity_switch {
            Some(switch) => alpha_rate(me.av_alpha, grad_v.trace(), ca, ha, &switch, cfg.av_alpha),
            None => 0.0,
        };
        let va = Vector3::from(me.vel);
        let dpos = match cfg.xsph {
            Some(x) => va + Vector3::from(sums.xsph) * x.epsilon,
            None => va,
        };
        let rate = ParticleRate {
            dpos,
            dvel: Vector3::from(sums.acc),
            ddensity: if self.continuity_by_volumes[p.material[a] as usize] {
                me.density * sums.ddensity
            } else {
                sums.ddensity
            },
            denergy: sums.du_stress + sums.du_av,
            dstress,
            ddamage_cbrt,
            active_flaws: one.local[a].active_flaws,
            neighbours: sums.count,
            max_av_mu: sums.max_av_mu,
            signal_speed: ca,
            corrected,
        };
        (rate, grad_v, dav_alpha)
    }
}

/// What the pair pass gives: every particle's rates, and the velocity gradient (for
/// [`Detail::Full`]) and dα/dt (under the viscosity switch), empty otherwise.
struct PairRates {
    particle: Vec<ParticleRate>,
    velocity_gradient: Vec<Matrix3<f64>>,
    dav_alpha: Vec<f64>,
}

/// Evaluates every time derivative of `p`. `candidates` must hold, for every particle, at
/// least all partners with r_ab < 2 h_ab at the current positions (a Verlet list built
/// with a skin qualifies); the pair rule itself is applied here.
pub fn evaluate(p: &Particles, candidates: &NeighbourList, ctx: &Context, detail: Detail) -> Rates {
    evaluate_on(p, candidates, ctx, detail, Isa::detect())
}

/// What an evaluation returns besides what a step integrates.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Detail {
    /// Also every particle's pressure, sound speed, velocity gradient and, with
    /// self-gravity, its potential ([`Rates::pressure`], [`Rates::sound_speed`],
    /// [`Rates::velocity_gradient`], [`Rates::gravitational_potential`]): for outputs and
    /// tests.
    Full,
    /// What a step needs, no more.
    Step,
}

fn evaluate_on(p: &Particles, candidates: &NeighbourList, ctx: &Context, detail: Detail, isa: Isa) -> Rates {
    let mut one = pass_one(p, ctx);
    // The EOS's P and c are in the partner records now; a step reads neither again, so they
    // go before the pair pass (its peak is the run's) unless the caller wants them.
    let eos = (std::mem::take(&mut one.pressure), std::mem::take(&mut one.sound_speed));
    let (pressure, sound_speed) = match detail {
        Detail::Full => eos,
        Detail::Step => (Vec::new(), Vec::new()),
    };
    let cfg = ctx.config;
    let kernel = cfg.kernel;
    let art =
        cfg.artificial_stress.map(|a| (a, kernel.shape(1.0 / a.h_over_dx.unwrap_or(kernel.h_over_dx()))));
    let domain = ctx.domain;
    let open = domain.periodic.iter().all(Option::is_none);
    let continuity_by_volumes = ctx.materials.iter().map(|m| cfg.continuity.by_volumes(m)).collect();
    let pass = PairPass { p, candidates, one: &one, cfg, domain, open, continuity_by_volumes, isa };
    let art_term = art.map(|(cfg_as, w_dx)| equations::artificial_stress::ArtificialStress {
        tensors: one.art_stress.as_deref().expect("pass one computes R when artificial stress is on"),
        exponent: cfg_as.exponent,
        kernel,
        w_dx,
    });
    let xsph_term = cfg.xsph.map(|_| equations::xsph::Xsph { kernel });
    let corrected = (cfg.momentum == MomentumForm::Corrected).then(|| {
        let stress: Vec<[f64; 6]> =
            one.partners.par_iter().map(|b| stress_of(&b.sigma_over_rho2, b.density)).collect();
        (pass.correction_matrices(), stress)
    });
    let corrected_term =
        corrected.as_ref().map(|(correction, stress)| CorrectedMomentumEnergy { correction, stress });
    let PairRates { mut particle, velocity_gradient, dav_alpha } = match &corrected_term {
        Some(m) => pass.with_momentum(m, &art_term, &xsph_term, detail),
        None => pass.with_momentum(&MomentumEnergy, &art_term, &xsph_term, detail),
    };
    let dh = if cfg.variable_h {
        (particle.par_iter().zip(&p.h).zip(&p.density))
            .map(|((r, &h), &rho)| -h * r.ddensity / (3.0 * rho))
            .collect()
    } else {
        Vec::new()
    };
    let (gravitational_potential, gravity_acceleration) = match &cfg.self_gravity {
        Some(g) => {
            let src = Sources { pos: &p.pos, mass: &p.mass, h: &p.h };
            let (potential, acceleration): (Vec<f64>, Vec<Vector3<f64>>) = match detail {
                Detail::Full => {
                    gravity::field(&src, g, kernel).iter().map(|f| (f.potential, f.acceleration)).unzip()
                }
                Detail::Step => (Vec::new(), gravity::accelerations(&src, g, kernel)),
            };
            particle.par_iter_mut().zip(&acceleration).for_each(|(r, a)| r.dvel += a);
            (potential, acceleration)
        }
        None => (Vec::new(), Vec::new()),
    };
    Rates {
        particle,
        pressure,
        sound_speed,
        gravitational_potential,
        dh,
        dav_alpha,
        gravity_acceleration,
        velocity_gradient,
        damage_rate_bound: Vec::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{ArtificialStress, Xsph};
    use crate::fracture::FlawTable;
    use crate::neighbours::CellGrid;
    use crate::particles::ParticleInit;
    use crate::simulation::Simulation;
    use rand::{Rng, SeedableRng};

    /// A jittered basalt block with random velocities and stresses, so that every pair term
    /// (approaching and receding pairs, partners of other h) contributes.
    fn stirred_block(config: RunConfig) -> Simulation {
        let text = include_str!("../../../materials/basalt.toml");
        let mut table: toml::Table = text.parse().unwrap();
        table.remove("weibull_sets");
        table.remove("rheology_sets");
        let basalt: Material = table.try_into().unwrap();
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        let (dx, rho) = (0.1, 2700.0);
        let mut p = Particles::default();
        for i in 0..8 {
            for j in 0..8 {
                for k in 0..8 {
                    let jitter = Vector3::from_fn(|_, _| rng.gen_range(-0.1..0.1) * dx);
                    p.push(ParticleInit {
                        pos: Vector3::new(i as f64, j as f64, k as f64) * dx + jitter,
                        vel: Vector3::from_fn(|_, _| rng.gen_range(-50.0..50.0)),
                        mass: rho * dx * dx * dx,
                        density: rho * rng.gen_range(0.98..1.02),
                        energy: rng.gen_range(0.0..1e4),
                        h: 1.2 * dx * rng.gen_range(0.9..1.1),
                        material: 0,
                        body: 0,
                    });
                }
            }
        }
        let mut sim = Simulation::new(p, vec![basalt], config, Domain::open()).unwrap();
        for s in &mut sim.particles_mut().stress {
            let m = Matrix3::from_fn(|_, _| rng.gen_range(-1e7..1e7));
            let m = (m + m.transpose()) * 0.5;
            *s = Symmetric::from_upper(&(m - Matrix3::identity() * (m.trace() / 3.0)));
        }
        sim
    }

    #[test]
    fn every_instruction_set_gives_the_same_bits() {
        let configs = [
            RunConfig::default(),
            RunConfig {
                artificial_stress: Some(ArtificialStress::default()),
                xsph: Some(Xsph::default()),
                ..RunConfig::default()
            },
            RunConfig { momentum: MomentumForm::Corrected, ..RunConfig::default() },
        ];
        for config in configs {
            let sim = stirred_block(config);
            let p = sim.particles();
            let list = CellGrid::with_reach(&p.pos, &p.h, sim.domain(), 1.1).unwrap().neighbour_list();
            let ctx = Context {
                materials: sim.materials(),
                ranges: sim.material_ranges(),
                config: sim.config(),
                domain: sim.domain(),
                damage_step: None,
            };
            let baseline = evaluate_on(p, &list, &ctx, Detail::Full, Isa::Baseline);
            assert!(baseline.particle.iter().any(|r| r.max_av_mu > 0.0), "no approaching pair");
            for isa in Isa::available() {
                let other = evaluate_on(p, &list, &ctx, Detail::Full, isa);
                assert_eq!(format!("{baseline:?}"), format!("{other:?}"), "{isa:?}");
            }
        }
    }

    /// A step's evaluation gives the pair pass the damage the step ends with: its rates are
    /// those of the same state carrying D^(1/3) = clamp(half + dt/2 ḋ*, cap), ḋ* the growth
    /// rate at the predicted damage it was given, bit for bit (the same arithmetic on the same
    /// damage), and its growth rate is the predicted state's.
    #[test]
    fn a_steps_evaluation_sees_the_end_of_step_damage() {
        let mut sim = stirred_block(RunConfig::default());
        let mut rng = rand::rngs::StdRng::seed_from_u64(11);
        {
            let p = sim.particles_mut();
            let lists: Vec<Vec<f64>> =
                (0..p.len()).map(|_| vec![1e-5, 2e-5, 5e-5, 1e-4, 2e-4, 4e-4]).collect();
            p.flaws = FlawTable::from_lists(&lists);
            for d in &mut p.damage_cbrt {
                *d = rng.gen_range(0.0..0.6);
            }
        }
        let p = sim.particles().clone();
        let half: Vec<f64> = p.damage_cbrt.iter().map(|&d| d * rng.gen_range(0.5..1.0)).collect();
        let half_dt = 2e-6;
        let list = CellGrid::with_reach(&p.pos, &p.h, sim.domain(), 1.1).unwrap().neighbour_list();
        let ctx = |damage_step| Context {
            materials: sim.materials(),
            ranges: sim.material_ranges(),
            config: sim.config(),
            domain: sim.domain(),
            damage_step,
        };
        let predicted = evaluate(&p, &list, &ctx(None), Detail::Step);
        let sizes = StepSizes::uniform(2.0 * half_dt);
        let step = evaluate(&p, &list, &ctx(Some(DamageStep { half: &half, sizes })), Detail::Step);
        let mut at_end = p.clone();
        let mut moved = 0;
        for (a, (r, &half)) in step.particle.iter().zip(&half).enumerate() {
            assert_eq!(r.ddamage_cbrt, predicted.particle[a].ddamage_cbrt, "the rate of the predicted state");
            let cap = damage_cap(r.active_flaws, p.flaws.of(p.id[a]).len() as u32);
            at_end.damage_cbrt[a] = (half + half_dt * r.ddamage_cbrt).clamp(0.0, cap);
            at_end.active_flaws[a] = r.active_flaws;
            moved += usize::from(at_end.damage_cbrt[a] != p.damage_cbrt[a]);
        }
        assert!(moved > p.len() / 2, "the damage moved on {moved} of {} particles", p.len());
        assert!(step.particle.iter().filter(|r| r.ddamage_cbrt > 0.0).count() > p.len() / 10, "too few grow");
        let end = evaluate(&at_end, &list, &ctx(None), Detail::Step);
        for (a, (s, e)) in step.particle.iter().zip(&end.particle).enumerate() {
            assert_eq!(
                (s.dvel, s.ddensity, s.denergy, s.dstress, s.signal_speed),
                (e.dvel, e.ddensity, e.denergy, e.dstress, e.signal_speed),
                "particle {a}"
            );
        }
        assert_ne!(
            format!("{:?}", predicted.particle.iter().map(|r| r.dvel).collect::<Vec<_>>()),
            format!("{:?}", step.particle.iter().map(|r| r.dvel).collect::<Vec<_>>()),
            "the end-of-step damage changes the forces"
        );
    }
}
