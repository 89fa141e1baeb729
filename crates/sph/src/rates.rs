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
use crate::particles::{permute_field, Particles};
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
        permute_field(&mut self.particle, order);
        permute_field(&mut self.pressure, order);
        permute_field(&mut self.sound_speed, order);
        permute_field(&mut self.gravitational_potential, order);
    }
}

/// Everything an evaluation reads besides the particles.
pub struct Context<'a> {
    pub materials: &'a [Material],
    pub ranges: &'a [Range<usize>],
    pub config: &'a RunConfig,
    pub domain: &'a Domain,
}

/// What a particle's partners read of it in the pair pass, packed in one record (152 bytes)
/// so that a neighbour costs a few cache lines rather than one per field; what the pair rule
/// reads comes first.
#[derive(Clone, Copy)]
struct Partner {
    pos: [f64; 3],
    h: f64,
    vel: [f64; 3],
    mass: f64,
    /// V = m/ρ.
    volume: f64,
    density: f64,
    signal_speed: f64,
    /// Artificial-viscosity α and β (fixed, or the particle's own under the switch).
    av_alpha: f64,
    av_beta: f64,
    /// σ/ρ², symmetric: xx, yy, zz, xy, xz, yz.
    sigma_over_rho2: [f64; 6],
}

/// The six components of a symmetric matrix (xx, yy, zz, xy, xz, yz).
#[inline]
fn sym6(m: &Matrix3<f64>) -> [f64; 6] {
    [m[(0, 0)], m[(1, 1)], m[(2, 2)], m[(0, 1)], m[(0, 2)], m[(1, 2)]]
}

/// S x for a symmetric S in [`sym6`] form.
#[inline]
fn sym_mul(s: &[f64; 6], x: f64, y: f64, z: f64) -> [f64; 3] {
    [s[0] * x + s[3] * y + s[4] * z, s[3] * x + s[1] * y + s[5] * z, s[4] * x + s[5] * y + s[2] * z]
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
            let x = p.pos[b];
            let v = p.vel[b];
            Partner {
                pos: [x.x, x.y, x.z],
                h: p.h[b],
                vel: [v.x, v.y, v.z],
                mass: p.mass[b],
                volume: p.mass[b] / p.density[b],
                density: p.density[b],
                signal_speed: one.local[b].signal_speed,
                av_alpha,
                av_beta,
                sigma_over_rho2: sym6(&one.local[b].sigma_over_rho2),
            }
        })
        .collect();
    let mut particle = (0..p.len())
        .into_par_iter()
        .map(|a| {
            let me = &partners[a];
            let (ha, rho_a, ca) = (me.h, me.density, me.signal_speed);
            let [xa, ya, za] = me.pos;
            let [vxa, vya, vza] = me.vel;
            let sa = me.sigma_over_rho2;
            let inv_ha = 1.0 / ha;
            let mut ddensity = 0.0;
            // The correction matrix M = −Σ V_b x_ab ⊗ ∇W is symmetric (∇W ∥ x_ab).
            let mut m_corr = [0.0f64; 6];
            let mut g = [[0.0f64; 3]; 3];
            let mut du_stress = 0.0;
            let mut acc = [0.0f64; 3];
            let mut du_av = 0.0;
            let mut xsph = Vector3::zeros();
            let mut count = 0u32;
            let mut max_av_mu: f64 = 0.0;
            for &b in candidates.neighbours(a) {
                let b = b as usize;
                let nb = &partners[b];
                let [dx, dy, dz] = if open {
                    [xa - nb.pos[0], ya - nb.pos[1], za - nb.pos[2]]
                } else {
                    let d = domain.separation(&Vector3::from(me.pos), &Vector3::from(nb.pos));
                    [d.x, d.y, d.z]
                };
                let r2 = dx * dx + dy * dy + dz * dz;
                let h_ab = 0.5 * (ha + nb.h);
                if r2 >= 4.0 * h_ab * h_ab {
                    continue;
                }
                let r = r2.sqrt();
                // h_ab = h_a exactly when the two are equal (the common case of one spacing).
                let inv_h = if nb.h == ha { inv_ha } else { 1.0 / h_ab };
                // ∇_a W_ab = F x_ab.
                let f = if r > 0.0 {
                    let inv_h2 = inv_h * inv_h;
                    kernel.shape_derivative(r * inv_h) * inv_h2 * inv_h2 / r
                } else {
                    0.0
                };
                let (gx, gy, gz) = (dx * f, dy * f, dz * f);
                let mb = nb.mass;
                let (vx, vy, vz) = (vxa - nb.vel[0], vya - nb.vel[1], vza - nb.vel[2]);
                let v_dot_grad = vx * gx + vy * gy + vz * gz;
                ddensity += mb * v_dot_grad;
                let (wx, wy, wz) = (gx * nb.volume, gy * nb.volume, gz * nb.volume);
                m_corr[0] -= dx * wx;
                m_corr[1] -= dy * wy;
                m_corr[2] -= dz * wz;
                m_corr[3] -= dx * wy;
                m_corr[4] -= dx * wz;
                m_corr[5] -= dy * wz;
                for (row, v) in g.iter_mut().zip([vx, vy, vz]) {
                    row[0] -= v * wx;
                    row[1] -= v * wy;
                    row[2] -= v * wz;
                }
                // (σ_a/ρ_a²)·∇W serves both momentum and, conjugately, energy:
                // (1/ρ_a²) σ_a : Σ m_b (v_b − v_a) ⊗ ∇W = −Σ m_b v_ab · (σ_a/ρ_a²)∇W.
                let sa_grad = sym_mul(&sa, gx, gy, gz);
                du_stress -= mb * (vx * sa_grad[0] + vy * sa_grad[1] + vz * sa_grad[2]);
                let sb_grad = sym_mul(&nb.sigma_over_rho2, gx, gy, gz);
                let mut force = [sa_grad[0] + sb_grad[0], sa_grad[1] + sb_grad[1], sa_grad[2] + sb_grad[2]];
                let v_dot_x = vx * dx + vy * dy + vz * dz;
                if v_dot_x < 0.0 {
                    let rho_mean = 0.5 * (rho_a + nb.density);
                    let alpha = 0.5 * (me.av_alpha + nb.av_alpha);
                    let beta = 0.5 * (me.av_beta + nb.av_beta);
                    let (pi, av_mu) =
                        pi_ab(v_dot_x, r, h_ab, 0.5 * (ca + nb.signal_speed), rho_mean, alpha, beta);
                    max_av_mu = max_av_mu.max(av_mu.abs());
                    force[0] -= gx * pi;
                    force[1] -= gy * pi;
                    force[2] -= gz * pi;
                    du_av += 0.5 * mb * pi * v_dot_grad;
                }
                if let (Some((cfg_as, w_dx)), Some(rs)) = (art, one.art_stress.as_ref()) {
                    let fw = kernel.shape(r * inv_h) / w_dx;
                    let extra = (rs[a] + rs[b]) * Vector3::new(gx, gy, gz) * fw.powi(cfg_as.exponent);
                    force[0] += extra.x;
                    force[1] += extra.y;
                    force[2] += extra.z;
                }
                acc[0] += force[0] * mb;
                acc[1] += force[1] * mb;
                acc[2] += force[2] * mb;
                if xsph_eps.is_some() {
                    let rho_mean = 0.5 * (rho_a + nb.density);
                    xsph -= Vector3::new(vx, vy, vz) * (mb / rho_mean * kernel.w(r, h_ab));
                }
                count += 1;
            }
            let m_corr = Matrix3::new(
                m_corr[0], m_corr[3], m_corr[4], m_corr[3], m_corr[1], m_corr[5], m_corr[4], m_corr[5],
                m_corr[2],
            );
            let g = Matrix3::from_fn(|i, j| g[i][j]);
            let acc = Vector3::from(acc);
            let va = Vector3::from(me.vel);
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
