//! The right-hand side: time derivatives of every evolved field (PHYSICS.md, "Equations").
//!
//! One evaluation is two passes:
//! 1. per particle, per material range (dispatch outside the loop): EOS → P, c; damage
//!    (P ← (1 − D)P in tension, S ← (1 − D)S), σ = −P I + S; the signal speed
//!    c_sig = sqrt(c² + 4μ(1 − D)/(3ρ)); flaw activation from σ_max and the damage growth
//!    rate; the artificial-stress tensor;
//! 2. one gather pass over neighbours (each particle sums over its own partners, in the
//!    fixed order of the cell grid), accumulating continuity, the correction matrix M, the
//!    velocity gradient, the work sum of the energy equation, momentum with artificial
//!    viscosity, and XSPH; then per particle the corrected ∇v, the Hooke–Jaumann rate and,
//!    under the viscosity switch, dα/dt from ∇·v = tr ∇v.
//!
//! All pair terms use ∇_a W_ab = ∇W(x_a − x_b, h_ab), exactly antisymmetric.
//!
//! With self-gravity on, a third pass adds each particle's gravitational acceleration
//! ([`crate::gravity`]) to dv/dt, after the pair sum, and keeps the potential.

use crate::artificial_stress;
use crate::artificial_viscosity::{alpha_rate, coefficients, pi_ab};
use crate::config::RunConfig;
use crate::domain::Domain;
use crate::fracture::{
    active_flaws, damage_growth_rate, damaged_pressure, largest_principal_value, young_modulus, Fracture,
};
use crate::gravity::{self, Sources};
use crate::material::Material;
use crate::neighbours::NeighbourList;
use crate::particles::Particles;
use crate::rheology::hooke_jaumann::stress_rate;
use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::ops::Range;

/// The time derivatives of one particle, and what the time-step criteria need.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ParticleRate {
    /// dx/dt: the velocity, plus the XSPH term where on.
    pub dpos: Vector3<f64>,
    /// dv/dt.
    pub dvel: Vector3<f64>,
    /// The part of dv/dt that self-gravity gives (zero without it).
    pub dvel_gravity: Vector3<f64>,
    /// dρ/dt.
    pub ddensity: f64,
    /// du/dt.
    pub denergy: f64,
    /// dh/dt (zero unless variable h is on).
    pub dh: f64,
    /// dS/dt.
    pub dstress: Matrix3<f64>,
    /// d(D^(1/3))/dt at the activated count (zero for particles with too few neighbours or
    /// without an active flaw); the integrator holds D at its cap.
    pub ddamage_cbrt: f64,
    /// dα/dt of the viscosity switch (zero when it is off).
    pub dav_alpha: f64,
    /// Activated flaws at this state (never fewer than the stored count).
    pub active_flaws: u32,
    /// The velocity gradient (∇v)^{αβ} = ∂v^α/∂x^β, corrected where the correction applies.
    pub grad_v: Matrix3<f64>,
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
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Rates {
    pub particle: Vec<ParticleRate>,
    /// The pressure used: the EOS value, with tension reduced by (1 − D).
    pub pressure: Vec<f64>,
    pub sound_speed: Vec<f64>,
    /// The gravitational potential Φ (J/kg) of each particle; empty when self-gravity is off.
    pub gravitational_potential: Vec<f64>,
}

impl Rates {
    /// Reorders every per-particle entry as [`Particles::permute`] does.
    pub fn permute(&mut self, order: &[usize]) {
        fn apply<T: Copy>(v: &mut Vec<T>, order: &[usize]) {
            if !v.is_empty() {
                *v = order.iter().map(|&i| v[i]).collect();
            }
        }
        apply(&mut self.particle, order);
        apply(&mut self.pressure, order);
        apply(&mut self.sound_speed, order);
        apply(&mut self.gravitational_potential, order);
    }
}

/// Everything an evaluation reads besides the particles.
pub struct Context<'a> {
    pub materials: &'a [Material],
    pub ranges: &'a [Range<usize>],
    pub config: &'a RunConfig,
    pub domain: &'a Domain,
}

/// What a particle's partners read of it in the pair pass, packed in one record so that a
/// neighbour costs two cache lines rather than one per field.
#[derive(Clone, Copy)]
struct Partner {
    pos: Vector3<f64>,
    vel: Vector3<f64>,
    mass: f64,
    /// V = m/ρ.
    volume: f64,
    density: f64,
    h: f64,
    signal_speed: f64,
    sigma_over_rho2: Matrix3<f64>,
    /// Artificial-viscosity α and β (fixed, or the particle's own under the switch).
    av_alpha: f64,
    av_beta: f64,
}

/// Per-particle quantities of pass 1.
struct PassOne {
    /// The damage-reduced pressure.
    pressure: Vec<f64>,
    sound_speed: Vec<f64>,
    local: Vec<Local>,
    /// Artificial-stress tensors R_a, when on.
    art_stress: Option<Vec<Matrix3<f64>>>,
}

/// What pass 1 finds for one particle.
#[derive(Clone, Copy)]
struct Local {
    /// c_sig = sqrt(c² + 4μ(1 − D)/(3ρ)).
    signal_speed: f64,
    /// μ at the particle's energy (Hooke's law evolves S with the intact modulus; damage
    /// acts on the stress that is used).
    shear_modulus: f64,
    /// σ/ρ² with the damage-reduced σ = −P_D I + (1 − D) S.
    sigma_over_rho2: Matrix3<f64>,
    /// Activated flaws, at least the stored count.
    active_flaws: u32,
    /// d(D^(1/3))/dt before the neighbour-count rule.
    damage_rate: f64,
}

/// The constants of a fracturing material: the Weibull model, K, the cold μ and E.
#[derive(Clone, Copy)]
struct FractureConstants {
    bulk_modulus: f64,
    shear_modulus: f64,
    young_modulus: f64,
}

impl FractureConstants {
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
    let mut pressure = vec![0.0; n];
    let mut sound_speed = vec![0.0; n];
    let mut local = Vec::with_capacity(n);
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
        local.par_extend(r.into_par_iter().map(move |a| {
            let rho = p.density[a];
            let dcbrt = p.damage_cbrt[a];
            let damage = dcbrt * dcbrt * dcbrt;
            let shear_modulus = rheology.shear_modulus(p.energy[a]);
            let sigma =
                p.stress[a] * (1.0 - damage) - Matrix3::identity() * damaged_pressure(pressure[a], damage);
            let signal_speed =
                (sound_speed[a].powi(2) + 4.0 * shear_modulus * (1.0 - damage) / (3.0 * rho)).sqrt();
            let mut active = p.active_flaws[a];
            let mut damage_rate = 0.0;
            if let Some(fc) = fracture {
                let thresholds = p.flaws.of(p.id[a]);
                let sigma_max = largest_principal_value(&sigma);
                active = active_flaws(thresholds, sigma_max, damage, fc.young_modulus, active);
                damage_rate = damage_growth_rate(active, fc.bulk_modulus, fc.shear_modulus, rho, p.h[a]);
            }
            Local {
                signal_speed,
                shear_modulus,
                sigma_over_rho2: sigma / (rho * rho),
                active_flaws: active,
                damage_rate,
            }
        }));
    }
    for (mat, range) in ctx.materials.iter().zip(ctx.ranges) {
        if mat.fracture != Fracture::None {
            pressure[range.clone()].par_iter_mut().zip(&p.damage_cbrt[range.clone()]).for_each(|(pr, &d)| {
                *pr = damaged_pressure(*pr, d * d * d);
            });
        }
    }
    let art_stress = ctx.config.artificial_stress.map(|cfg| {
        (0..n)
            .into_par_iter()
            .map(|a| {
                let rho = p.density[a];
                artificial_stress::tensor(&(local[a].sigma_over_rho2 * (rho * rho)), rho, cfg.epsilon)
            })
            .collect()
    });
    PassOne { pressure, sound_speed, local, art_stress }
}

/// Evaluates every time derivative of `p`. `candidates` must hold, for every particle, at
/// least all partners with r_ab < 2 h_ab at the current positions (a Verlet list built
/// with a skin qualifies); the pair rule itself is applied here.
pub fn evaluate(p: &Particles, candidates: &NeighbourList, ctx: &Context) -> Rates {
    let one = pass_one(p, ctx);
    let cfg = ctx.config;
    let kernel = cfg.kernel;
    let art = cfg.artificial_stress.map(|a| (a, kernel.shape(1.0 / kernel.h_over_dx())));
    let xsph_eps = cfg.xsph.map(|x| x.epsilon);
    let domain = ctx.domain;
    let open = domain.periodic.iter().all(Option::is_none);
    let partners: Vec<Partner> = (0..p.len())
        .into_par_iter()
        .map(|b| {
            let (av_alpha, av_beta) = coefficients(&p.av_alpha, cfg, b);
            Partner {
                pos: p.pos[b],
                vel: p.vel[b],
                mass: p.mass[b],
                volume: p.mass[b] / p.density[b],
                density: p.density[b],
                h: p.h[b],
                signal_speed: one.local[b].signal_speed,
                sigma_over_rho2: one.local[b].sigma_over_rho2,
                av_alpha,
                av_beta,
            }
        })
        .collect();
    let mut particle = (0..p.len())
        .into_par_iter()
        .map(|a| {
            let me = &partners[a];
            let (xa, ha, va, rho_a, sa, ca) =
                (me.pos, me.h, me.vel, me.density, me.sigma_over_rho2, me.signal_speed);
            let mut ddensity = 0.0;
            let mut m_corr = Matrix3::zeros();
            let mut g = Matrix3::zeros();
            let mut du_stress = 0.0;
            let mut acc = Vector3::zeros();
            let mut du_av = 0.0;
            let mut xsph = Vector3::zeros();
            let mut count = 0u32;
            let mut max_av_mu: f64 = 0.0;
            for &b in candidates.neighbours(a) {
                let b = b as usize;
                let nb = &partners[b];
                let x_ab = if open { xa - nb.pos } else { domain.separation(&xa, &nb.pos) };
                let r2 = x_ab.norm_squared();
                let h_ab = 0.5 * (ha + nb.h);
                if r2 >= 4.0 * h_ab * h_ab {
                    continue;
                }
                let r = r2.sqrt();
                let inv_h = 1.0 / h_ab;
                let grad = if r > 0.0 {
                    let inv_h2 = inv_h * inv_h;
                    x_ab * (kernel.shape_derivative(r * inv_h) * inv_h2 * inv_h2 / r)
                } else {
                    Vector3::zeros()
                };
                let mb = nb.mass;
                let v_ab = va - nb.vel;
                let v_dot_grad = v_ab.dot(&grad);
                ddensity += mb * v_dot_grad;
                let vgrad = grad * nb.volume;
                m_corr -= x_ab * vgrad.transpose();
                g -= v_ab * vgrad.transpose();
                // (σ_a/ρ_a²)·∇W serves both momentum and, conjugately, energy:
                // (1/ρ_a²) σ_a : Σ m_b (v_b − v_a) ⊗ ∇W = −Σ m_b v_ab · (σ_a/ρ_a²)∇W.
                let sa_grad = sa * grad;
                du_stress -= mb * v_ab.dot(&sa_grad);
                let mut force = sa_grad + nb.sigma_over_rho2 * grad;
                let v_dot_x = v_ab.dot(&x_ab);
                if v_dot_x < 0.0 {
                    let rho_mean = 0.5 * (rho_a + nb.density);
                    let alpha = 0.5 * (me.av_alpha + nb.av_alpha);
                    let beta = 0.5 * (me.av_beta + nb.av_beta);
                    let (pi, av_mu) =
                        pi_ab(v_dot_x, r, h_ab, 0.5 * (ca + nb.signal_speed), rho_mean, alpha, beta);
                    max_av_mu = max_av_mu.max(av_mu.abs());
                    force -= grad * pi;
                    du_av += 0.5 * mb * pi * v_dot_grad;
                }
                if let (Some((cfg_as, w_dx)), Some(rs)) = (art, one.art_stress.as_ref()) {
                    let f = kernel.shape(r * inv_h) / w_dx;
                    force += (rs[a] + rs[b]) * grad * f.powi(cfg_as.exponent);
                }
                acc += force * mb;
                if xsph_eps.is_some() {
                    let rho_mean = 0.5 * (rho_a + nb.density);
                    xsph -= v_ab * (mb / rho_mean * kernel.w(r, h_ab));
                }
                count += 1;
            }
            let mut corrected = false;
            let mut grad_v = g;
            if cfg.velocity_gradient_correction && count as usize >= cfg.min_neighbours {
                if let Some(c) = m_corr.try_inverse() {
                    if m_corr.norm() * c.norm() <= cfg.correction_max_condition {
                        grad_v = g * c;
                        corrected = true;
                    }
                }
            }
            let mu = one.local[a].shear_modulus;
            let ddamage_cbrt =
                if count as usize >= cfg.min_neighbours { one.local[a].damage_rate } else { 0.0 };
            let dstress = if mu > 0.0 { stress_rate(&grad_v, &p.stress[a], mu) } else { Matrix3::zeros() };
            let denergy = du_stress + du_av;
            let dav_alpha = match cfg.viscosity_switch {
                Some(switch) => alpha_rate(me.av_alpha, grad_v.trace(), ca, ha, &switch, cfg.av_alpha),
                None => 0.0,
            };
            let dh = if cfg.variable_h { -p.h[a] * ddensity / (3.0 * rho_a) } else { 0.0 };
            let dpos = match xsph_eps {
                Some(eps) => va + xsph * eps,
                None => va,
            };
            ParticleRate {
                dpos,
                dvel: acc,
                dvel_gravity: Vector3::zeros(),
                ddensity,
                denergy,
                dh,
                dstress,
                ddamage_cbrt,
                dav_alpha,
                active_flaws: one.local[a].active_flaws,
                grad_v,
                neighbours: count,
                max_av_mu,
                signal_speed: ca,
                corrected,
            }
        })
        .collect::<Vec<_>>();
    let gravitational_potential = match &cfg.self_gravity {
        Some(g) => {
            let fields = gravity::field(&Sources { pos: &p.pos, mass: &p.mass, h: &p.h }, g, kernel);
            particle.par_iter_mut().zip(&fields).for_each(|(r, f)| {
                r.dvel += f.acceleration;
                r.dvel_gravity = f.acceleration;
            });
            fields.iter().map(|f| f.potential).collect()
        }
        None => Vec::new(),
    };
    Rates { particle, pressure: one.pressure, sound_speed: one.sound_speed, gravitational_potential }
}
