//! Explicit Weibull flaws (Benz & Asphaug 1995, sec. 3.3; docs/physics.md "Fracture").
//!
//! For a body of a fracturing material with N particles and volume V, n_f = ⌊N ln N⌋ flaws
//! get thresholds ε_j = (j/(k V))^(1/m), j = 1..n_f, each given to a particle drawn at random;
//! then every particle still without a flaw gets one more, continuing j. Thresholds grow with
//! j, so each particle's list is ascending by construction.
//!
//! The table keeps the thresholds in single precision: their relative rounding, at most
//! 6e-8, perturbs random draws from a law whose k and m are fits to fragmentation
//! experiments, good to a few significant figures at best, and the flaws, ~ln N per
//! particle, were after the particles the largest array a fracturing run holds (84 of
//! ~1,250 bytes a particle at 39,000 particles). Rounding keeps each row ascending: j < j'
//! gives ε_j ≤ ε_j' in f32 too (rounding is monotone).

use rand::Rng;
use serde::{Deserialize, Serialize};

/// The flaws of every particle, by particle id (ids survive reordering), in compressed rows.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FlawTable {
    /// Particle id i's thresholds are `thresholds[offsets[i]..offsets[i + 1]]`.
    offsets: Vec<u32>,
    thresholds: Vec<f32>,
}

impl FlawTable {
    /// No particle has a flaw (`n` particles).
    pub fn without_flaws(n: usize) -> Self {
        Self { offsets: vec![0; n + 1], thresholds: Vec::new() }
    }

    /// Builds the table from per-particle ascending lists, indexed by id (each threshold
    /// rounded to single precision).
    pub fn from_lists(lists: &[Vec<f64>]) -> Self {
        let mut offsets = Vec::with_capacity(lists.len() + 1);
        let mut thresholds = Vec::with_capacity(lists.iter().map(Vec::len).sum());
        offsets.push(0);
        for l in lists {
            thresholds.extend(l.iter().map(|&t| t as f32));
            offsets.push(thresholds.len() as u32);
        }
        Self { offsets, thresholds }
    }

    /// The activation strains of particle `id`, ascending.
    #[inline]
    pub fn of(&self, id: u32) -> &[f32] {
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

    /// The rows of `ids`, in that order, as a table of their own (ids 0, 1, …).
    pub fn rows(&self, ids: impl Iterator<Item = u32> + Clone) -> Self {
        let mut offsets = Vec::with_capacity(ids.size_hint().0 + 1);
        let mut thresholds = Vec::with_capacity(ids.clone().map(|id| self.of(id).len()).sum());
        offsets.push(0);
        for id in ids {
            thresholds.extend_from_slice(self.of(id));
            offsets.push(thresholds.len() as u32);
        }
        Self { offsets, thresholds }
    }
}

/// Seeds the flaws of one body of `n` particles of volume `volume` (m³) with Weibull
/// parameters `k` (m⁻³) and `m`. Returns each particle's ascending thresholds (the rows of
/// [`FlawTable::seeded`], which draws them).
pub fn seed_flaws(n: usize, volume: f64, k: f64, m: f64, rng: &mut impl Rng) -> Vec<Vec<f64>> {
    let table = FlawTable::seeded(n, volume, k, m, rng);
    (0..n as u32).map(|i| table.of(i).iter().map(|&t| f64::from(t)).collect()).collect()
}

impl FlawTable {
    /// The flaws of one body of `n` particles (ids 0..n) of volume `volume` (m³) with Weibull
    /// parameters `k` (m⁻³) and `m`, as the module says. The draws are recorded as owners
    /// (4 bytes a flaw) and the rows laid out once at their exact size: a list per particle,
    /// grown flaw by flaw, held ~4x the table's bytes while a body was built.
    pub fn seeded(n: usize, volume: f64, k: f64, m: f64, rng: &mut impl Rng) -> Self {
        if n == 0 {
            return Self::without_flaws(0);
        }
        let threshold = |j: usize| (j as f64 / (k * volume)).powf(1.0 / m) as f32;
        let n_f = ((n as f64) * (n as f64).ln()).floor() as usize;
        let owners: Vec<u32> = (0..n_f).map(|_| rng.gen_range(0..n) as u32).collect();
        let mut counts = vec![0u32; n];
        for &o in &owners {
            counts[o as usize] += 1;
        }
        // Every particle still without a flaw gets one more, continuing j.
        let mut offsets = Vec::with_capacity(n + 1);
        offsets.push(0u32);
        for c in &counts {
            offsets.push(offsets.last().expect("starts with 0") + (*c).max(1));
        }
        let mut thresholds = vec![0.0f32; *offsets.last().expect("n + 1 offsets") as usize];
        let mut next: Vec<u32> = offsets[..n].to_vec();
        for (j, &o) in (1..=n_f).zip(&owners) {
            thresholds[next[o as usize] as usize] = threshold(j);
            next[o as usize] += 1;
        }
        let mut j = n_f;
        for (i, c) in counts.iter().enumerate() {
            if *c == 0 {
                j += 1;
                thresholds[offsets[i] as usize] = threshold(j);
            }
        }
        Self { offsets, thresholds }
    }

    /// The tables' particles one after the other (ids continue from one to the next), at
    /// exact size.
    pub fn concat(tables: &[FlawTable]) -> Self {
        let mut offsets = Vec::with_capacity(1 + tables.iter().map(FlawTable::len).sum::<usize>());
        let mut thresholds = Vec::with_capacity(tables.iter().map(FlawTable::total).sum());
        offsets.push(0);
        for t in tables {
            let base = thresholds.len() as u32;
            offsets.extend(t.offsets.iter().skip(1).map(|o| base + o));
            thresholds.extend_from_slice(&t.thresholds);
        }
        Self { offsets, thresholds }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn seeded_rows_and_concatenation_keep_every_particles_flaws() {
        let lists = [vec![vec![1e-4, 2e-4], vec![], vec![3e-4]], vec![vec![5e-4], vec![6e-4, 7e-4, 8e-4]]];
        let tables: Vec<FlawTable> = lists.iter().map(|l| FlawTable::from_lists(l)).collect();
        let joined = FlawTable::concat(&tables);
        let all: Vec<&Vec<f64>> = lists.iter().flatten().collect();
        assert_eq!(joined.len(), all.len());
        assert_eq!(joined.total(), 7);
        for (id, l) in all.iter().enumerate() {
            let row: Vec<f64> = joined.of(id as u32).iter().map(|&t| f64::from(t)).collect();
            let single: Vec<f64> = l.iter().map(|&t| f64::from(t as f32)).collect();
            assert_eq!(row, single, "particle {id}");
        }
        // The table seeded in place is the one built from its own rows.
        let mut rng = rand_pcg::Pcg64::seed_from_u64(5);
        let seeded = FlawTable::seeded(300, 2.0, 1e30, 9.0, &mut rng);
        let rows: Vec<Vec<f64>> =
            (0..300).map(|i| seeded.of(i).iter().map(|&t| f64::from(t)).collect()).collect();
        assert_eq!(FlawTable::from_lists(&rows), seeded);
        assert!(rows.iter().all(|r| !r.is_empty()), "every particle has a flaw");
    }
}
