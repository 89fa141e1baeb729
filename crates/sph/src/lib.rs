//! `sph`: a pure 3D smoothed-particle-hydrodynamics solver for elastic-plastic solids and
//! fluids, after Maindl et al. (2013), with the choices of the project's docs/physics.md.
//!
//! Particles in, particles out: no I/O, no async. f64 and SI units throughout. Loops run
//! in parallel with rayon in gather form, every reduction in a fixed order, so results are
//! bit-identical for any thread count.

pub mod artificial_stress;
pub mod artificial_viscosity;
pub mod config;
pub mod diagnostics;
pub mod domain;
pub mod eos;
pub mod equations;
pub mod error;
pub mod fracture;
pub mod gravity;
pub mod kernel;
pub mod lanes;
pub mod lattice;
pub mod local_time_steps;
pub mod material;
pub mod neighbours;
pub mod particles;
pub mod rates;
pub mod rheology;
pub mod simulation;
pub mod symmetric;
pub mod time_step;
mod validation;
mod verlet;

pub use config::{
    ArtificialStress, AvSoundSpeed, ContinuityForm, MomentumForm, RunConfig, SelfGravity, Summation,
    ViscositySwitch, Xsph,
};
pub use diagnostics::Diagnostics;
pub use domain::{Domain, Periodic};
pub use eos::Eos;
pub use error::SphError;
pub use fracture::Fracture;
pub use kernel::Kernel;
pub use material::Material;
pub use particles::{ParticleInit, Particles};
pub use rheology::Rheology;
pub use simulation::{Checkpoint, Progress, RunEnd, Simulation, StepInfo, StepLimit};
