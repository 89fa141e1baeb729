//! Shared set-up for the solver's physics tests.
#![allow(dead_code)]

use sph::Material;

/// A material from the project's `materials/` library (the single source of its values).
pub fn material(name: &str) -> Material {
    let path = format!("{}/../../materials/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    toml::from_str(&text).unwrap_or_else(|e| panic!("{path}: {e}"))
}

pub fn basalt() -> Material {
    material("basalt")
}

pub fn ice() -> Material {
    material("ice")
}
