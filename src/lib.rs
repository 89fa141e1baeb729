//! collide: SPH solid-mechanics impact simulations for N-body collision records.
//!
//! This package is the glue: the command-line interface (and, later, the HTTP service).
//! The physics lives in the pure crates `sph` and `impact`.

pub mod cli;
pub mod output;
