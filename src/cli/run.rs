//! `collide run SCENARIO --out DIR` and `collide run --resume DIR`: a scenario from a file,
//! with a progress bar, snapshots and damage pictures at the output times, a restart
//! checkpoint, and `DIR/summary.json` — with fragments, aggregates, water and outcome
//! statistics of the final state (and a brief record of them at every output time).

use crate::output::checkpoint::{self, RunState};
use crate::output::frame::{body_centre, write_frame, Frame};
use crate::output::vtu::write_collection;
use anyhow::Context as _;
use clap::Args;
use impact::crater::CraterAxis;
use impact::fragments::{AggregateSet, FragmentSet};
use impact::run::{damage_by_depth, damaged_mass_fractions, drive, DepthDamage, RunEvent};
use impact::scenario::{BodySummary, InitialConditions, Scenario};
use impact::statistics::{
    AggregateSummary, Analysis, BriefStatistics, FragmentSummary, ImpactStatistics, OutcomeReport,
    PeakEnergy, PerLinking, WaterReport,
};
use indicatif::{ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};
use sph::{Diagnostics, RunEnd, Simulation};
use std::collections::BTreeMap;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Args, Debug)]
pub struct RunArgs {
    /// The scenario file (TOML; see `scenarios/`).
    #[arg(required_unless_present = "resume", conflicts_with = "resume")]
    scenario: Option<PathBuf>,
    /// Output directory (created if missing).
    #[arg(long, required_unless_present = "resume")]
    out: Option<PathBuf>,
    /// Continue the run in this directory from its last checkpoint.
    #[arg(long)]
    resume: Option<PathBuf>,
    /// End the run at this time after first contact (s) instead of the scenario's.
    #[arg(long)]
    end_time: Option<f64>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Print the whole summary (as written to `summary.json`) instead of its short form.
    #[arg(long)]
    json: bool,
}

/// What `collide run` prints without `--json`: where the summary is, and the run's headline
/// figures (the summary itself runs to tens of kilobytes).
fn short_form(summary: &serde_json::Value, path: &Path) -> serde_json::Value {
    let mut short = serde_json::json!({ "summary": path.display().to_string() });
    for key in ["status", "error", "time", "end_time", "steps", "wall_seconds"] {
        short[key] = summary[key].clone();
    }
    short["outputs"] = summary["outputs"].as_array().map_or(0, |o| o.len()).into();
    if let Some(measured) = summary.pointer("/outcome/measured/damage_aware") {
        short["outcome_class"] = measured["class"].clone();
        short["largest_fraction"] = measured["largest_fraction"].clone();
    }
    short
}

/// One output time's record in the summary.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct OutputRecord {
    time: f64,
    snapshot: String,
    picture: String,
    /// Per body: the mass fractions with D > 0.5 and D > 0.9.
    damage: Vec<BodyDamage>,
    /// Fragment and aggregate counts, largest fractions and water bins, per fragment variant.
    #[serde(default)]
    statistics: Option<PerLinking<BriefStatistics>>,
    /// The target's transient crater depth (m) along the axis from the first-contact point
    /// to its centre, in a column of radius Δx, with the fragments' linking length
    /// ([`impact::crater`]); absent without an impact.
    #[serde(default)]
    crater_depth: Option<f64>,
}

/// How well the run kept its totals.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct RunConservation {
    /// (E − E₀) over the energy scale E_kin + |U| + |W| at the start (as `collide bench`).
    energy_change_relative: f64,
    /// |P − P₀| over Σ m |v − V| at the start.
    momentum_drift: f64,
    /// |L − L₀| about the centre of mass over Σ m |r × v| at the start
    /// ([`impact::run::angular_momentum_drift`]).
    angular_momentum_drift: f64,
}

impl RunConservation {
    fn of(start: &sph::Particles, d0: &Diagnostics, end: &sph::Particles, d1: &Diagnostics) -> Self {
        let energy_scale = d0.kinetic_energy + d0.internal_energy.abs() + d0.potential_energy.abs();
        let m: f64 = start.mass.iter().sum();
        let v0 = nalgebra::Vector3::from(d0.momentum) / m;
        let scale: f64 = (0..start.len()).map(|a| start.mass[a] * (start.vel[a] - v0).norm()).sum();
        let dp = (nalgebra::Vector3::from(d1.momentum) - nalgebra::Vector3::from(d0.momentum)).norm();
        Self {
            energy_change_relative: (d1.total_energy - d0.total_energy) / energy_scale,
            momentum_drift: if scale > 0.0 { dp / scale } else { dp },
            angular_momentum_drift: impact::run::angular_momentum_drift(start, end),
        }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize)]
struct BodyDamage {
    body: String,
    mass_fraction_d_above_0_5: f64,
    mass_fraction_d_above_0_9: f64,
    /// D > 0.5 in the body's core and shell ([`impact::run::damage_by_depth`]); absent for a
    /// one-particle body.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    by_depth_d_above_0_5: Option<DepthDamage>,
}

/// `DIR/summary.json`.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct Summary {
    scenario: String,
    status: String,
    error: Option<String>,
    spacing: f64,
    bodies: Vec<BodySummary>,
    contact_point: Option<[f64; 3]>,
    start_time: f64,
    end_time: f64,
    time: f64,
    steps: u64,
    /// How many steps each time-step criterion limited (docs/physics.md "Time integration"): says
    /// where a slow run spends its steps.
    #[serde(default)]
    steps_by_limit: BTreeMap<String, u64>,
    wall_seconds: f64,
    peak_rss_bytes: Option<u64>,
    diagnostics_start: Diagnostics,
    diagnostics_end: Diagnostics,
    /// The run's conservation from its start to `time` (absent in summaries written before
    /// session 10).
    #[serde(default)]
    conservation: Option<RunConservation>,
    outputs: Vec<OutputRecord>,
    /// The statistics of the final state (absent while running, or if the run failed).
    #[serde(default)]
    fragments: Option<PerLinking<FragmentSummary>>,
    #[serde(default)]
    aggregates: Option<PerLinking<AggregateSummary>>,
    #[serde(default)]
    water: Option<PerLinking<WaterReport>>,
    #[serde(default)]
    outcome: Option<OutcomeReport>,
}

impl Summary {
    /// A run continued from its last output is running again, towards `end_time`: the status,
    /// error, final-state statistics and peak memory of its previous end no longer describe it,
    /// and the summaries written at its outputs must not say so.
    fn reopen(&mut self, end_time: f64) {
        self.status = "running".into();
        self.error = None;
        self.end_time = end_time;
        self.peak_rss_bytes = None;
        self.fragments = None;
        self.aggregates = None;
        self.water = None;
        self.outcome = None;
    }

    fn set_statistics(&mut self, s: ImpactStatistics) {
        self.fragments = Some(s.fragments);
        self.aggregates = Some(s.aggregates);
        self.water = Some(s.water);
        self.outcome = s.outcome;
    }
}

/// The scenario is kept beside the outputs, so that a resumed run rebuilds the same
/// metadata.
const SCENARIO_COPY: &str = "scenario.toml";
const CHECKPOINT: &str = "checkpoint.bin";
const SUMMARY: &str = "summary.json";

pub fn run(args: &RunArgs) -> anyhow::Result<serde_json::Value> {
    if let Some(t) = args.end_time {
        anyhow::ensure!(t.is_finite() && t > 0.0, "--end-time must be positive and finite (got {t})");
    }
    let dir = args.resume.as_deref().or(args.out.as_deref()).expect("clap requires --out or --resume");
    let summary = crate::cli::with_threads(args.threads, || match &args.resume {
        Some(dir) => resume(dir, args.end_time),
        None => fresh(args.scenario.as_deref().expect("clap requires a scenario"), dir, args.end_time),
    })?;
    Ok(if args.json { summary } else { short_form(&summary, &dir.join(SUMMARY)) })
}

/// A finished run: the summary as written to `summary.json`, and the final state.
pub(crate) struct Finished {
    pub summary: serde_json::Value,
    pub sim: Simulation,
    pub peak: PeakEnergy,
}

fn fresh(scenario_path: &Path, out: &Path, end_time: Option<f64>) -> anyhow::Result<serde_json::Value> {
    let text =
        std::fs::read_to_string(scenario_path).with_context(|| format!("{}", scenario_path.display()))?;
    let origin = scenario_path.display().to_string();
    let scenario = Scenario::from_toml_str(&text, &origin)?;
    let ic = scenario.build(&origin)?;
    Ok(run_in(out, &text, &ic, end_time)?.summary)
}

/// Runs the initial conditions `ic` of the scenario written as `text` in `out`: snapshots,
/// pictures, checkpoints and `summary.json`, as `collide run` writes them (the scenario text
/// is kept beside them, so `collide run --resume` can continue the run).
pub(crate) fn run_in(
    out: &Path,
    text: &str,
    ic: &InitialConditions,
    end_time: Option<f64>,
) -> anyhow::Result<Finished> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    std::fs::write(out.join(SCENARIO_COPY), text)?;
    let config = ic.config.clone();
    let sim = Simulation::new(ic.particles.clone(), ic.materials.clone(), config, ic.domain)?
        .with_start_time(ic.start_time);
    let d = sim.diagnostics();
    let summary = Summary {
        scenario: ic.name.clone(),
        status: "running".into(),
        error: None,
        spacing: ic.spacing,
        bodies: ic.bodies.clone(),
        contact_point: ic.contact_point.map(Into::into),
        start_time: ic.start_time,
        end_time: end_time.unwrap_or(ic.end_time),
        time: sim.time(),
        steps: 0,
        steps_by_limit: BTreeMap::new(),
        wall_seconds: 0.0,
        peak_rss_bytes: None,
        diagnostics_start: d,
        diagnostics_end: d,
        conservation: None,
        outputs: Vec::new(),
        fragments: None,
        aggregates: None,
        water: None,
        outcome: None,
    };
    let peak = PeakEnergy::new(sim.particles());
    continue_run(out, ic, sim, 0, peak, summary, end_time)
}

fn resume(dir: &Path, end_time: Option<f64>) -> anyhow::Result<serde_json::Value> {
    let path = dir.join(SCENARIO_COPY);
    let origin = path.display().to_string();
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("{origin} (is {} a run directory?)", dir.display()))?;
    let ic = Scenario::from_toml_str(&text, &origin)?.build(&origin)?;
    let state = checkpoint::read(&dir.join(CHECKPOINT))?;
    let summary: Summary = serde_json::from_str(&std::fs::read_to_string(dir.join(SUMMARY))?)?;
    let sim = Simulation::from_checkpoint(state.checkpoint)?;
    let peak = PeakEnergy::from_by_id(state.peak_energy);
    Ok(continue_run(dir, &ic, sim, state.next_output, peak, summary, end_time)?.summary)
}

fn continue_run(
    out: &Path,
    ic: &InitialConditions,
    mut sim: Simulation,
    next_output: usize,
    mut peak: PeakEnergy,
    mut summary: Summary,
    end_time: Option<f64>,
) -> anyhow::Result<Finished> {
    let end = end_time.unwrap_or(ic.end_time);
    let analysis = Analysis::from_initial_conditions(ic);
    summary.reopen(end);
    let start = Instant::now();
    let wall_before = summary.wall_seconds;
    let t0 = sim.time();
    let bar = ProgressBar::new(1000);
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {percent:>3}% eta {eta} {msg}")
            .expect("the template is valid"),
    );
    let mut last_steps = (sim.steps(), Instant::now());
    let mut steps_per_second = 0.0;
    let mut write_error: Option<anyhow::Error> = None;
    let mut snapshots: Vec<(f64, String)> =
        summary.outputs.iter().map(|o| (o.time, o.snapshot.clone())).collect();
    let result = drive(&mut sim, &ic.output_times, next_output, end, |event| match event {
        RunEvent::Step { progress: p, sim } => {
            peak.update(sim.particles());
            *summary.steps_by_limit.entry(p.step.limit.name().to_owned()).or_default() += 1;
            let elapsed = last_steps.1.elapsed().as_secs_f64();
            if elapsed > 0.5 {
                steps_per_second = (p.steps - last_steps.0) as f64 / elapsed;
                last_steps = (p.steps, Instant::now());
            }
            bar.set_position((1000.0 * (p.time - t0) / (end - t0).max(f64::MIN_POSITIVE)) as u64);
            bar.set_message(format!(
                "t = {:.4e} s  dt = {:.3e} s ({})  {:.1} steps/s",
                p.time,
                p.step.dt,
                p.step.limit.name(),
                steps_per_second
            ));
            ControlFlow::Continue(())
        }
        RunEvent::Output { index, time, sim } => {
            let written = analysis
                .analyse_with_sets(sim.particles(), &peak)
                .map_err(anyhow::Error::from)
                .and_then(|state| {
                    let sets = (&state.fragments.damage_aware, &state.aggregates.damage_aware);
                    let mut record = write_output(out, ic, sim, index, time, end, sets)?;
                    record.statistics = Some(state.statistics.brief());
                    Ok(record)
                });
            match written {
                Ok(record) => {
                    snapshots.push((time, record.snapshot.clone()));
                    summary.outputs.push(record);
                    let state = RunState {
                        next_output: index + 1,
                        checkpoint: sim.checkpoint(),
                        peak_energy: peak.by_id().to_vec(),
                    };
                    summary.time = sim.time();
                    summary.steps = sim.steps();
                    summary.diagnostics_end = sim.diagnostics();
                    summary.conservation = Some(RunConservation::of(
                        &ic.particles,
                        &summary.diagnostics_start,
                        sim.particles(),
                        &summary.diagnostics_end,
                    ));
                    summary.wall_seconds = wall_before + start.elapsed().as_secs_f64();
                    let saved = checkpoint::write(&out.join(CHECKPOINT), &state)
                        .and_then(|_| {
                            write_collection(&out.join("snapshots.pvd"), &snapshots).map_err(Into::into)
                        })
                        .and_then(|_| write_summary(out, &summary));
                    match saved {
                        Ok(()) => ControlFlow::Continue(()),
                        Err(e) => {
                            write_error = Some(e);
                            ControlFlow::Break(())
                        }
                    }
                }
                Err(e) => {
                    write_error = Some(e);
                    ControlFlow::Break(())
                }
            }
        }
    });
    bar.finish_and_clear();
    summary.time = sim.time();
    summary.steps = sim.steps();
    summary.diagnostics_end = sim.diagnostics();
    summary.conservation = Some(RunConservation::of(
        &ic.particles,
        &summary.diagnostics_start,
        sim.particles(),
        &summary.diagnostics_end,
    ));
    summary.wall_seconds = wall_before + start.elapsed().as_secs_f64();
    let result = result.map_err(anyhow::Error::from).and_then(|end| {
        summary.set_statistics(analysis.analyse(sim.particles(), &peak)?);
        Ok(end)
    });
    summary.peak_rss_bytes = crate::cli::peak_rss_bytes();
    match (result, write_error) {
        (_, Some(e)) => {
            summary.status = "failed".into();
            summary.error = Some(format!("{e:#}"));
        }
        (Err(e), None) => {
            summary.status = "failed".into();
            summary.error = Some(format!("{e:#}"));
        }
        (Ok(RunEnd::Reached), None) => summary.status = "done".into(),
        (Ok(RunEnd::Stopped), None) => summary.status = "stopped".into(),
    }
    write_summary(out, &summary)?;
    if let Some(e) = &summary.error {
        anyhow::bail!("run failed at t = {:e} s: {e}", summary.time);
    }
    Ok(Finished { summary: serde_json::to_value(&summary)?, sim, peak })
}

fn write_summary(out: &Path, summary: &Summary) -> anyhow::Result<()> {
    let path = out.join(SUMMARY);
    std::fs::write(&path, serde_json::to_string_pretty(summary)?)
        .with_context(|| format!("{}", path.display()))
}

fn write_output(
    out: &Path,
    ic: &InitialConditions,
    sim: &Simulation,
    index: usize,
    time: f64,
    end: f64,
    sets: (&FragmentSet, &AggregateSet),
) -> anyhow::Result<OutputRecord> {
    let Frame { snapshot, picture } = write_frame(out, ic, sim, index, time, end, sets)?;
    let target = ic.target.unwrap_or(0);
    let p = sim.particles();
    let half = damaged_mass_fractions(p, ic.bodies.len(), 0.5);
    let most = damaged_mass_fractions(p, ic.bodies.len(), 0.9);
    let damage =
        ic.bodies
            .iter()
            .enumerate()
            .map(|(i, b)| BodyDamage {
                body: b.name.clone(),
                mass_fraction_d_above_0_5: half[i],
                mass_fraction_d_above_0_9: most[i],
                by_depth_d_above_0_5: b.semi_axes.zip(b.centre).and_then(|(axes, centre)| {
                    damage_by_depth(&ic.particles, p, i as u32, centre, axes, 0.5)
                }),
            })
            .collect();
    let crater_depth = ic
        .contact_point
        .and_then(|contact| {
            // docs/physics.md's friends-of-friends linking length, 2 h_initial.
            let q = &ic.particles;
            let h = (0..q.len()).filter(|&a| q.body[a] == target as u32).map(|a| q.h[a]).fold(0.0, f64::max);
            let link = 2.0 * h;
            CraterAxis::new(contact, body_centre(&ic.particles, target as u32), ic.spacing, link)
        })
        .and_then(|axis| axis.depth(&ic.particles, p, target as u32));
    Ok(OutputRecord { time, snapshot, picture, damage, statistics: None, crater_depth })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The summary of a run that ended (here: failed) and is resumed towards a later end time
    /// reads "running" again, without the old end's error and peak memory, and keeps what the
    /// run did so far (its steps, wall time, start diagnostics and outputs).
    #[test]
    fn a_resumed_summary_is_running_again_and_keeps_its_history() {
        let d = serde_json::json!({
            "mass": 1.0, "momentum": [0.0, 0.0, 0.0], "angular_momentum": [0.0, 0.0, 0.0],
            "momentum_scale": 1.0, "kinetic_energy": 1.0, "internal_energy": 0.0,
            "potential_energy": 0.0, "total_energy": 1.0
        });
        let mut summary: Summary = serde_json::from_value(serde_json::json!({
            "scenario": "s", "status": "failed", "error": "dt collapsed", "spacing": 0.1,
            "bodies": [], "contact_point": null, "start_time": -1e-6, "end_time": 1e-5,
            "time": 1e-5, "steps": 40, "steps_by_limit": {"courant": 40}, "wall_seconds": 3.0,
            "peak_rss_bytes": 1000, "diagnostics_start": d, "diagnostics_end": d,
            "outputs": [{"time": 1e-5, "snapshot": "snapshot_000.vtu", "picture": "damage_000.png",
                         "damage": [], "statistics": null, "crater_depth": null}]
        }))
        .unwrap();
        summary.reopen(4e-5);
        let v = serde_json::to_value(&summary).unwrap();
        assert_eq!(v["status"], "running");
        assert!(v["error"].is_null() && v["peak_rss_bytes"].is_null());
        for key in ["fragments", "aggregates", "water", "outcome"] {
            assert!(v[key].is_null(), "{key}");
        }
        assert_eq!(v["end_time"], 4e-5);
        assert_eq!((v["steps"].as_u64(), v["wall_seconds"].as_f64()), (Some(40), Some(3.0)));
        assert_eq!(v["steps_by_limit"]["courant"], 40);
        assert_eq!(v["outputs"].as_array().map(Vec::len), Some(1));
        assert_eq!(v["diagnostics_start"], d);
    }
}
