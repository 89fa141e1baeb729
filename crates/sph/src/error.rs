//! What ends a run early.

use crate::neighbours::NeighbourError;
use thiserror::Error;

/// A run-ending failure, naming the particle (by its stable id) and the field.
#[derive(Debug, Error, PartialEq)]
pub enum SphError {
    #[error("non-finite {field} = {value} at particle {particle_id} (t = {time} s)")]
    NonFinite { particle_id: u32, field: &'static str, value: f64, time: f64 },
    #[error("time step collapsed to {dt} s (< {fraction} of the first step's Courant dt {first_dt} s), limited by {criterion} of particle {particle_id} (t = {time} s)")]
    TimeStepCollapse {
        dt: f64,
        first_dt: f64,
        fraction: f64,
        particle_id: u32,
        criterion: &'static str,
        time: f64,
    },
    #[error("neighbour search: {0}")]
    Neighbours(#[from] NeighbourError),
    #[error("invalid set-up: {0}")]
    InvalidSetup(String),
}
