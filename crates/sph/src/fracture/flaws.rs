//! Explicit Weibull flaws (Benz & Asphaug 1995, sec. 3.3; docs/physics.md "Fracture").
//!
//! For a body of a fracturing material with N particles and volume V, n_f = ⌊N ln N⌋ flaws
//! get thresholds ε_j = (j/(k V))^(1/m), j = 1..n_f, each given to a particle drawn at random;
//! then every particle still without a flaw gets one more, continuing j. Thresholds grow with
//! j, so each particle's list is ascending by construction.

use rand::Rng;
use serde::{Deserialize, Serialize};

/// The flaws of every particle, by particle id (ids survive reordering), in compressed rows.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FlawTable {
    /// Particle id i's thresholds are `thresholds[offsets[i]..offsets[i + 1]]`.
    offsets: Vec<u32>,
    thresholds: Vec<f64>,
}

impl FlawTable {
    /// No particle has a flaw (`n` particles).
    pub fn without_flaws(n: usize) -> Self {
        Self { offsets: vec![0; n + 1], thresholds: Vec::new() }
    }

    /// Builds the table from per-particle ascending lists, indexed by id.
    pub fn from_lists(lists: &[Vec<f64>]) -> Self {
        let mut offsets = Vec::with_capacity(lists.len() + 1);
        let mut thresholds = Vec::with_capacity(lists.iter().map(Vec::len).sum());
        offsets.push(0);
        for l in lists {
            thresholds.extend_from_slice(l);
            offsets.push(thresholds.len() as u32);
        }
        Self { offsets, thresholds }
    }

    /// The activation strains of particle `id`, ascending.
    #[inline]
    pub fn of(&self, id: u32) -> &[f64] {
        let i = id as usize;
        &self.thresholds[self.offsets[i] as usize..self.offsets[i + 1] as usize]
    }

    /// Number of particles covered.
    pub fn len(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Total number of flaws.
    pub fn total(&self) -> usize {
        self.thresholds.len()
    }
}

/// Seeds the flaws of one body of `n` particles of volume `volume` (m³) with Weibull
/// parameters `k` (m⁻³) and `m`. Returns each particle's ascending thresholds.
pub fn seed_flaws(n: usize, volume: f64, k: f64, m: f64, rng: &mut impl Rng) -> Vec<Vec<f64>> {
    let mut lists = vec![Vec::new(); n];
    if n == 0 {
        return lists;
    }
    let threshold = |j: usize| (j as f64 / (k * volume)).powf(1.0 / m);
    let n_f = ((n as f64) * (n as f64).ln()).floor() as usize;
    for j in 1..=n_f {
        lists[rng.gen_range(0..n)].push(threshold(j));
    }
    let mut j = n_f;
    for list in lists.iter_mut() {
        if list.is_empty() {
            j += 1;
            list.push(threshold(j));
        }
    }
    lists
}
