//! `collide eos`: one material's equation of state at one state (ρ, u), for checking a
//! material file or looking up a value without running a simulation.

use anyhow::{bail, Context};
use clap::Args;
use serde_json::json;

#[derive(Args, Debug)]
pub struct EosArgs {
    /// A built-in material (basalt, ice, lucite) or the path of a material TOML file.
    #[arg(long)]
    pub material: String,
    /// Density ρ in kg/m³ (positive).
    #[arg(long, allow_negative_numbers = true)]
    pub density: f64,
    /// Specific internal energy u in J/kg (non-negative).
    #[arg(long, allow_negative_numbers = true)]
    pub energy: f64,
}

/// Prints `{"material", "pressure" (Pa), "sound_speed" (m/s), "region"}`; the region is the
/// Tillotson branch (docs/physics.md, "Tillotson EOS") and null for the other models.
pub fn run(args: &EosArgs) -> anyhow::Result<serde_json::Value> {
    if !(args.density.is_finite() && args.density > 0.0) {
        bail!("--density: must be a positive, finite density in kg/m³ (got {})", args.density);
    }
    // u is measured from the cold reference state, so a negative u is no state of the
    // material (and Tillotson's ω = u/(E0 η²) + 1 vanishes at u = −E0 η²).
    if !(args.energy.is_finite() && args.energy >= 0.0) {
        bail!(
            "--energy: must be a non-negative, finite specific internal energy in J/kg (got {})",
            args.energy
        );
    }
    let material = impact::materials::load(&args.material).context("--material")?;
    let state = material.eos.pressure_sound_speed_from_density_energy(args.density, args.energy);
    let region = material.eos.region(args.density, args.energy);
    // JSON has no NaN or infinity (serde_json would print null): say so instead.
    if !(state.pressure.is_finite() && state.sound_speed.is_finite()) {
        bail!(
            "material `{}` gives no finite state at ρ = {} kg/m³, u = {} J/kg (P = {}, c = {})",
            material.name,
            args.density,
            args.energy,
            state.pressure,
            state.sound_speed
        );
    }
    Ok(json!({
        "material": material.name,
        "pressure": state.pressure,
        "sound_speed": state.sound_speed,
        "region": region,
    }))
}
