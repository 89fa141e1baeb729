//! Monaghan (1992) artificial viscosity, ARA&A 30, 543, eq. (4.1), in the form of
//! docs/physics.md: for approaching pairs (v_ab · x_ab < 0)
//! Π_ab = (−α c̄ μ_ab + β μ_ab²)/ρ̄_ab, μ_ab = h_ab v_ab·x_ab/(r_ab² + 0.01 h_ab²),
//! with c̄ the mean signal speed and ρ̄ the mean density of the pair; zero otherwise.
//!
//! With the Morris & Monaghan (1997) switch ([`ViscositySwitch`]) α and β are per particle,
//! and a pair uses their means.

use crate::config::{RunConfig, ViscositySwitch};
use crate::lanes::F64s;

/// Π_ab and μ_ab (the latter is zero for receding pairs).
#[inline]
pub fn pi_ab(
    v_dot_x: f64,
    r: f64,
    h_ab: f64,
    c_mean: f64,
    rho_mean: f64,
    alpha: f64,
    beta: f64,
) -> (f64, f64) {
    if v_dot_x >= 0.0 {
        return (0.0, 0.0);
    }
    let av_mu = h_ab * v_dot_x / (r * r + 0.01 * h_ab * h_ab);
    ((-alpha * c_mean * av_mu + beta * av_mu * av_mu) / rho_mean, av_mu)
}

/// [`pi_ab`] of each lane, to the bit: (0, 0) where v_ab · x_ab ≥ 0.
#[inline(always)]
pub fn pi_ab_lanes(
    v_dot_x: F64s,
    r: F64s,
    h_ab: F64s,
    c_mean: F64s,
    rho_mean: F64s,
    alpha: F64s,
    beta: F64s,
) -> (F64s, F64s) {
    let approaching = v_dot_x.lt(F64s::ZERO);
    let av_mu = h_ab * v_dot_x / (r * r + 0.01 * h_ab * h_ab);
    let pi = (-alpha * c_mean * av_mu + beta * av_mu * av_mu) / rho_mean;
    (F64s::select(approaching, pi, F64s::ZERO), F64s::select(approaching, av_mu, F64s::ZERO))
}

/// dα_a/dt of the Morris & Monaghan (1997) switch, with Rosswog et al.'s (2000) bounded
/// source: −(α_a − α_min) ℓ c_sig/h + max(−∇·v, 0)(α_max − α_a). Compression raises α
/// towards α_max at the rate of the compression; elsewhere it relaxes to α_min over the
/// time h/(ℓ c_sig).
#[inline]
pub fn alpha_rate(
    alpha: f64,
    div_v: f64,
    signal_speed: f64,
    h: f64,
    switch: &ViscositySwitch,
    alpha_max: f64,
) -> f64 {
    -(alpha - switch.alpha_min) * switch.decay * signal_speed / h + (-div_v).max(0.0) * (alpha_max - alpha)
}

/// Particle a's (α, β): the run's fixed pair, or under the switch its own α (from
/// `av_alpha`, the particles' field) with β = α β_max/α_max.
#[inline]
pub fn coefficients(av_alpha: &[f64], cfg: &RunConfig, a: usize) -> (f64, f64) {
    match av_alpha.get(a) {
        Some(&alpha) if cfg.viscosity_switch.is_some() => (alpha, alpha * cfg.av_beta / cfg.av_alpha),
        _ => (cfg.av_alpha, cfg.av_beta),
    }
}
