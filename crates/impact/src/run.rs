//! Driving a run through its output times, and the damage statistics reported at each.

use sph::{Particles, Progress, RunEnd, Simulation, SphError};
use std::ops::ControlFlow;

/// What a driven run reports.
pub enum RunEvent<'a> {
    /// After every step.
    Step(&'a Progress),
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
        if sim.run(time, |p| observer(RunEvent::Step(p)))? == RunEnd::Stopped {
            return Ok(RunEnd::Stopped);
        }
        if observer(RunEvent::Output { index, time, sim }).is_break() {
            return Ok(RunEnd::Stopped);
        }
    }
    sim.run(end_time, |p| observer(RunEvent::Step(p)))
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
