//! Checks of a run's input: particle fields, materials, configuration and domain, so that a
//! bad set-up fails at the start with the field and the reason, not as a NaN mid-run; and the
//! finiteness check of the evolved state after every stage.

use crate::config::RunConfig;
use crate::domain::Domain;
use crate::error::SphError;
use crate::material::Material;
use crate::particles::Particles;
use rayon::prelude::*;

/// The first particle (lowest index) with a non-finite evolved field, as an error.
pub(crate) fn check_finite(p: &Particles, time: f64) -> Result<(), SphError> {
    let bad = (0..p.len()).into_par_iter().find_first(|&a| {
        !(p.pos[a].iter().all(|x| x.is_finite())
            && p.vel[a].iter().all(|x| x.is_finite())
            && p.density[a].is_finite()
            && p.energy[a].is_finite()
            && p.h[a].is_finite()
            && p.stress[a].0.iter().all(|x| x.is_finite())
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
        ("stress", first_bad(&p.stress[a].0)),
        ("damage", first_bad(&[p.damage_cbrt[a]])),
        ("viscosity alpha", p.av_alpha.get(a).copied().filter(|x| !x.is_finite())),
    ];
    let (field, value) =
        fields.into_iter().find_map(|(f, v)| v.map(|v| (f, v))).unwrap_or(("state", f64::NAN));
    Err(SphError::NonFinite { particle_id: p.id[a], field, value, time })
}

pub(crate) fn validate(
    p: &Particles,
    materials: &[Material],
    config: &RunConfig,
    domain: &Domain,
) -> Result<(), SphError> {
    let n = p.len();
    if let Some(f) = p.fields().iter().find(|f| !f.optional && f.values.len() != n) {
        return Err(SphError::InvalidSetup(format!(
            "particle field {} has {} entries for {n} particles",
            f.name,
            f.values.len()
        )));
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
    if let Some(cap) = config.max_damage_change {
        if !(cap > 0.0 && cap.is_finite()) {
            return Err(SphError::InvalidSetup(format!(
                "max_damage_change must be positive and finite (1 or more never binds), got {cap}"
            )));
        }
    }
    if config.damage_substeps == 0 {
        return Err(SphError::InvalidSetup("damage_substeps must be at least 1 (1: no sub-steps)".into()));
    }
    if let Some(ratio) = config.artificial_stress.and_then(|a| a.h_over_dx) {
        if !(ratio > 0.0 && ratio.is_finite()) {
            return Err(SphError::InvalidSetup(format!(
                "artificial_stress.h_over_dx must be positive and finite, got {ratio}"
            )));
        }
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
