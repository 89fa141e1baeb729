//! A material: an equation of state composed with a rheology (the OpenSPH habit). Fracture
//! joins as a third component when the damage model lands.

use crate::eos::Eos;
use crate::rheology::Rheology;
use serde::{Deserialize, Serialize};

/// One material of a run. Particles of a material are one contiguous range.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Material {
    /// A short name ("basalt", "ice"), reported in outputs.
    pub name: String,
    pub eos: Eos,
    pub rheology: Rheology,
}
