//! One output time as files: the VTU snapshot and the damage picture, as `collide run` and the
//! service's jobs that keep their outputs (`run.keep_outputs`) write them.

use super::picture::{material_styles, write_damage_picture, Shading, View};
use super::vtu::{write_snapshot, Labels};
use impact::fragments::{AggregateSet, FragmentSet};
use impact::scenario::InitialConditions;
use nalgebra::Vector3;
use sph::Simulation;
use std::path::Path;

/// The files one output time became, by name inside the output folder.
pub struct Frame {
    pub snapshot: String,
    pub picture: String,
}

/// The centre of mass of `body` (the origin if it has no particles).
pub fn body_centre(p: &sph::Particles, body: u32) -> Vector3<f64> {
    let (mut m, mut c) = (0.0, Vector3::zeros());
    for a in (0..p.len()).filter(|&a| p.body[a] == body) {
        m += p.mass[a];
        c += p.pos[a] * p.mass[a];
    }
    if m > 0.0 {
        c / m
    } else {
        c
    }
}

/// The time since first contact in the unit that fits the run's length `end_time` (s): µs
/// below a millisecond, ms below a second, s below an hour, h beyond.
pub fn time_label(t: f64, end_time: f64) -> String {
    let span = end_time.abs().max(t.abs());
    if span < 1e-3 {
        format!("t = {:.2} us", t * 1e6)
    } else if span < 1.0 {
        format!("t = {:.3} ms", t * 1e3)
    } else if span < 3600.0 {
        format!("t = {:.2} s", t)
    } else {
        format!("t = {:.3} h", t / 3600.0)
    }
}

/// Writes `snapshot_<index>.vtu` and `damage_<index>.png` of `sim` at output `index` (time
/// `time` of a run ending at `end`) into `out`; the damage-aware fragments of this state and
/// their aggregates label each particle in the snapshot.
pub fn write_frame(
    out: &Path,
    ic: &InitialConditions,
    sim: &Simulation,
    index: usize,
    time: f64,
    end: f64,
    (fragments, aggregates): (&FragmentSet, &AggregateSet),
) -> anyhow::Result<Frame> {
    let rates = sim.rates()?;
    let snapshot = format!("snapshot_{index:03}.vtu");
    let material_names: Vec<String> = ic.materials.iter().map(|m| m.name.clone()).collect();
    let body_names: Vec<String> = ic.bodies.iter().map(|b| b.name.clone()).collect();
    let labels = Labels {
        material_names: &material_names,
        body_names: &body_names,
        fragment: Some(fragments.fragment_of.clone()),
        aggregate: Some(
            fragments.fragment_of.iter().map(|&k| aggregates.aggregate_of_fragment[k as usize]).collect(),
        ),
    };
    write_snapshot(&out.join(&snapshot), sim, &rates.pressure, &labels)?;
    let picture = format!("damage_{index:03}.png");
    let target = ic.target.unwrap_or(0);
    let p = sim.particles();
    let is_water: Vec<bool> =
        (0..ic.materials.len()).map(|k| ic.water_materials.contains(&(k as u16))).collect();
    let strengthless = ic.materials.iter().all(|m| m.rheology == sph::Rheology::Fluid);
    let view = View {
        particles: p,
        centre: body_centre(p, target as u32),
        normal: ic.cut_plane_normal,
        spacing: ic.spacing,
        label: time_label(time, end),
        materials: material_styles(&material_names, &is_water),
        shading: if strengthless { Shading::Speed } else { Shading::Damage },
    };
    write_damage_picture(&out.join(&picture), &view)?;
    Ok(Frame { snapshot, picture })
}

#[cfg(test)]
mod tests {
    use super::time_label;

    #[test]
    fn the_time_label_takes_the_unit_that_fits_the_run() {
        assert_eq!(time_label(6e-6, 4e-5), "t = 6.00 us");
        assert_eq!(time_label(0.0123, 0.084), "t = 12.300 ms");
        assert_eq!(time_label(44.05, 609.8), "t = 44.05 s");
        assert_eq!(time_label(4405.731, 15000.0), "t = 1.224 h");
    }
}
