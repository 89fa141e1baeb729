//! Driving a run through its output times, and the damage statistics reported at each.

use sph::{Particles, Progress, RunEnd, Simulation, SphError};
use std::ops::ControlFlow;

/// What a driven run reports.
pub enum RunEvent<'a> {
    /// After every step, with the state the step reached (e.g. to track peak energies).
    Step { progress: &'a Progress, sim: &'a Simulation },
    /// The state has reached output time `index` (exactly).
    Output { index: usize, time: f64, sim: &'a Simulation },
}

/// Runs `sim` through `output_times[next_output..]` (those ≤ `end_time`) and on to
/// `end_time`, stopping at each output time exactly. The observer may stop the run.
pub fn drive(
    sim: &mut Simulation,
    output_times: &[f64],
    next_output: usize,
    end_time: f64,
    mut observer: impl FnMut(RunEvent) -> ControlFlow<()>,
) -> Result<RunEnd, SphError> {
    for (index, &time) in output_times.iter().enumerate().skip(next_output) {
        if time > end_time {
            break;
        }
        if run_to(sim, time, &mut observer)? == RunEnd::Stopped {
            return Ok(RunEnd::Stopped);
        }
        if observer(RunEvent::Output { index, time, sim }).is_break() {
            return Ok(RunEnd::Stopped);
        }
    }
    run_to(sim, end_time, &mut observer)
}

/// [`Simulation::run`] to `t_end` one step per call, so that the observer sees the state
/// after every step (the simulation's own observer cannot: the run holds the simulation).
/// Stepping is the same as in one call, so results are identical.
fn run_to(
    sim: &mut Simulation,
    t_end: f64,
    observer: &mut impl FnMut(RunEvent) -> ControlFlow<()>,
) -> Result<RunEnd, SphError> {
    loop {
        let mut stepped = None;
        let end = sim.run(t_end, |p| {
            stepped = Some(*p);
            ControlFlow::Break(())
        })?;
        let Some(progress) = stepped else { return Ok(end) };
        if observer(RunEvent::Step { progress: &progress, sim }).is_break() {
            return Ok(RunEnd::Stopped);
        }
    }
}

/// Per body, the fraction of its mass with damage D above `threshold`.
pub fn damaged_mass_fractions(p: &Particles, bodies: usize, threshold: f64) -> Vec<f64> {
    let mut damaged = vec![0.0; bodies];
    let mut total = vec![0.0; bodies];
    for a in 0..p.len() {
        let b = p.body[a] as usize;
        if b < bodies {
            total[b] += p.mass[a];
            if p.damage_cbrt[a].powi(3) > threshold {
                damaged[b] += p.mass[a];
            }
        }
    }
    damaged.iter().zip(&total).map(|(d, t)| if *t > 0.0 { d / t } else { 0.0 }).collect()
}
