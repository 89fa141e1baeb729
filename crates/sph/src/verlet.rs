//! The Verlet list kept over steps, and whether it still holds (ARCHITECTURE.md, "Neighbour
//! list").
//!
//! The list is built out to 2 h_ab (1 + skin) and kept while it holds every pair the pair rule
//! (r_ab < 2 h_ab) takes at the current state. Which list is used changes no result (rows are
//! in index order and the pair rule is applied exactly), only how often one is built.
//!
//! Two tests, the second only where the first fails:
//!
//! - **The bound on every pair.** A pair (a, b) closes in by at most |Δ_a − Δ_b| ≤
//!   |Δ_a − u| + |Δ_b − u| ≤ 2R since the list was built, Δ the displacements, for any u and
//!   R = max |Δ − u|: with u = 0, R is the largest displacement; with u the centre of the box
//!   that holds every Δ, R is at most its half-diagonal, which is smaller where the particles
//!   move together. With h_ab grown by at most the factor g, the list holds while
//!   R ≤ h_min (1 + skin − g), h_min its smallest h.
//! - **The few fast particles, checked directly.** After an impact the list is outrun by a
//!   few fast particles while the rest stand almost still: in the seed's impact after 12 ms,
//!   at each rebuild ~120 of 38,900 particles had moved more than half the bound and the
//!   1,000th fastest 0.4 mm of its 72 mm, so the list was rebuilt every ~7 steps for them.
//!   The particles within the bound (|Δ| ≤ h_min (1 + skin − g), the slow ones) hold every
//!   pair among themselves by the first argument with u = 0; each pair with a fast particle f
//!   is then checked at the current state: every b with r_fb < 2 h_fb must be in f's row and
//!   f in b's. Blocks of consecutive particles (near each other: the particles are in cell
//!   order) are first tested by their bounding boxes, so that f meets only the particles of
//!   the blocks it can reach. This is for open domains, with at most
//!   [`FAST_PER_PARTICLES`] of the particles fast; otherwise the list is rebuilt.

use crate::domain::Domain;
use crate::neighbours::NeighbourList;
use nalgebra::Vector3;
use rayon::prelude::*;

/// A Verlet list and the positions and h it was built at.
pub(crate) struct VerletList {
    pub list: NeighbourList,
    pub pos: Vec<Vector3<f64>>,
    pub h: Vec<f64>,
}

/// The direct check takes at most one fast particle in this many (and at least
/// [`FAST_LEAST`]): each costs a pass over the block boxes and the particles of the blocks it
/// reaches, a small part of an evaluation for a few hundred, while a rebuild costs about one
/// evaluation.
pub(crate) const FAST_PER_PARTICLES: usize = 100;
const FAST_LEAST: usize = 64;

/// Particles a block of the direct check's boxes holds.
const BLOCK: usize = 64;

/// The direct check's support over the pair rule's, 2 h_fb (1 + 1e-9).
const WIDE: f64 = 1.0 + 1e-9;

/// How far particles moved since the list was built, for the bound on every pair.
#[derive(Clone, Copy)]
struct Moved {
    largest: f64,
    lo: Vector3<f64>,
    hi: Vector3<f64>,
    growth: f64,
    h_min: f64,
}

impl Moved {
    const NONE: Moved = Moved {
        largest: 0.0,
        lo: Vector3::new(f64::INFINITY, f64::INFINITY, f64::INFINITY),
        hi: Vector3::new(f64::NEG_INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY),
        growth: 0.0,
        h_min: f64::INFINITY,
    };

    fn merge(self, y: Moved) -> Moved {
        Moved {
            largest: self.largest.max(y.largest),
            lo: self.lo.inf(&y.lo),
            hi: self.hi.sup(&y.hi),
            growth: self.growth.max(y.growth),
            h_min: self.h_min.min(y.h_min),
        }
    }

    /// The largest displacement a particle may have for the list to hold its pairs with
    /// every other such particle: h_min (1 + skin − g).
    fn bound(self, skin: f64) -> f64 {
        self.h_min * (1.0 + skin - self.growth)
    }

    /// Whether the list holds every pair by the bound on every pair.
    fn within(self, skin: f64) -> bool {
        let r = self.largest.min(0.5 * (self.hi - self.lo).norm());
        r <= self.bound(skin)
    }
}

/// One block's bounding box at the current state, and its largest h.
struct BlockBox {
    lo: Vector3<f64>,
    hi: Vector3<f64>,
    h_max: f64,
}

impl VerletList {
    /// Whether the list holds every pair of the state `state(a)` = (x_a, h_a) of its `n`
    /// particles in `domain` with Verlet skin `skin` (the module's two tests).
    pub(crate) fn holds(
        &self,
        domain: &Domain,
        skin: f64,
        state: impl Fn(usize) -> (Vector3<f64>, f64) + Sync,
    ) -> bool {
        let n = self.pos.len();
        let moved = (0..n)
            .into_par_iter()
            .map(|a| {
                let (x, h) = state(a);
                let d = domain.separation(&x, &self.pos[a]);
                Moved { largest: d.norm(), lo: d, hi: d, growth: h / self.h[a], h_min: self.h[a] }
            })
            .reduce(|| Moved::NONE, Moved::merge);
        if moved.within(skin) {
            return true;
        }
        let bound = moved.bound(skin);
        if !domain.periodic.iter().all(Option::is_none) || bound <= 0.0 {
            return false;
        }
        let fast: Vec<usize> =
            (0..n).into_par_iter().filter(|&a| (state(a).0 - self.pos[a]).norm() > bound).collect();
        if fast.len() > (n / FAST_PER_PARTICLES).max(FAST_LEAST) {
            return false;
        }
        let boxes: Vec<BlockBox> = (0..n.div_ceil(BLOCK))
            .into_par_iter()
            .map(|k| {
                let mut b = BlockBox { lo: Moved::NONE.lo, hi: Moved::NONE.hi, h_max: 0.0 };
                for a in k * BLOCK..((k + 1) * BLOCK).min(n) {
                    let (x, h) = state(a);
                    b.lo = b.lo.inf(&x);
                    b.hi = b.hi.sup(&x);
                    b.h_max = b.h_max.max(h);
                }
                b
            })
            .collect();
        fast.par_iter().all(|&f| {
            let (xf, hf) = state(f);
            let mut partners = Vec::new();
            for (k, b) in boxes.iter().enumerate() {
                // The distance from x_f to the box against the largest 2 h_fb in it. Both tests
                // take the support a little wide (`WIDE`): a pair the rounding of the pair rule
                // might take is found, and one missing from the rows only costs a rebuild.
                let gap = (b.lo - xf).sup(&(xf - b.hi)).sup(&Vector3::zeros()).norm();
                if gap >= (hf + b.h_max) * WIDE {
                    continue;
                }
                for b in k * BLOCK..((k + 1) * BLOCK).min(n) {
                    let (xb, hb) = state(b);
                    let support = (hf + hb) * WIDE;
                    if b != f && (xf - xb).norm_squared() < support * support {
                        partners.push(b as u32);
                    }
                }
            }
            let f32_ = f as u32;
            let mut row = self.list.neighbours(f).peekable();
            partners.iter().all(|&b| {
                while row.next_if(|&c| c < b).is_some() {}
                row.next_if_eq(&b).is_some() && self.list.neighbours(b as usize).any(|c| c == f32_)
            })
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::neighbours::{brute_force, CellGrid};
    use rand::{Rng, SeedableRng};

    const SKIN: f64 = 0.2;

    /// A 10 × 10 × 10 simple cubic lattice of spacing 1 with h = 1.2 (≈ 52 partners each),
    /// and its Verlet list.
    fn lattice() -> VerletList {
        let mut pos = Vec::new();
        for i in 0..10 {
            for j in 0..10 {
                for k in 0..10 {
                    pos.push(Vector3::new(i as f64, j as f64, k as f64));
                }
            }
        }
        let h = vec![1.2; pos.len()];
        let grid = CellGrid::with_reach(&pos, &h, &Domain::open(), 1.0 + SKIN).unwrap();
        VerletList { list: grid.neighbour_list(), pos, h }
    }

    /// Whether `list` has every pair the pair rule takes at (`pos`, `h`).
    fn complete(list: &NeighbourList, pos: &[Vector3<f64>], h: &[f64]) -> bool {
        let exact = brute_force(pos, h, &Domain::open());
        (0..pos.len()).all(|a| {
            let row: Vec<u32> = list.neighbours(a).collect();
            exact.neighbours(a).all(|b| row.binary_search(&b).is_ok())
        })
    }

    /// A particle flown far out of the lattice (40 times the bound on every pair) leaves the
    /// list holding; the same particle flown into the lattice's far corner, among particles
    /// its row lacks, does not.
    #[test]
    fn a_fast_particle_far_from_all_others_keeps_the_list_and_one_among_strangers_does_not() {
        let v = lattice();
        let h = v.h.clone();
        let mut pos = v.pos.clone();
        pos[0] = Vector3::new(-10.0, 0.0, 0.0);
        assert!(v.holds(&Domain::open(), SKIN, |a| (pos[a], h[a])));
        assert!(complete(&v.list, &pos, &h));
        pos[0] = Vector3::new(9.0, 9.0, 9.5);
        assert!(!v.holds(&Domain::open(), SKIN, |a| (pos[a], h[a])));
        assert!(!complete(&v.list, &pos, &h));
    }

    /// The property the list's keeping rests on, over random states: whenever `holds` says
    /// so, the list has every pair of the brute-force search at that state. The states mix a
    /// jitter of every particle within the bound (about 0.23 here) with a few particles moved up to
    /// three spacings, in or out of the lattice; both answers must occur, and the direct check
    /// must keep the list in some states the bound on every pair alone would not.
    #[test]
    fn whenever_the_list_is_kept_it_has_every_pair_at_the_current_state() {
        let v = lattice();
        let mut rng = rand_pcg::Pcg64::seed_from_u64(11);
        let (mut kept, mut refused, mut kept_with_fast) = (0, 0, 0);
        for _ in 0..300 {
            let mut pos = v.pos.clone();
            let h: Vec<f64> = v.h.iter().map(|&h| h * (1.0 + 0.01 * rng.gen::<f64>())).collect();
            for x in pos.iter_mut() {
                *x += Vector3::new(rng.gen(), rng.gen(), rng.gen()).map(|c: f64| 0.1 * (c - 0.5));
            }
            let fast = rng.gen_range(1..6);
            for _ in 0..fast {
                let a = rng.gen_range(0..pos.len());
                let d = Vector3::new(rng.gen(), rng.gen(), rng.gen()).map(|c: f64| 6.0 * (c - 0.5));
                pos[a] += d;
            }
            if v.holds(&Domain::open(), SKIN, |a| (pos[a], h[a])) {
                kept += 1;
                assert!(complete(&v.list, &pos, &h), "kept a list that lacks a pair");
                let largest = (0..pos.len()).map(|a| (pos[a] - v.pos[a]).norm()).fold(0.0, f64::max);
                kept_with_fast += usize::from(largest > 0.24);
            } else {
                refused += 1;
            }
        }
        assert!(kept > 0 && refused > 0, "kept {kept}, refused {refused}");
        assert!(kept_with_fast > 0, "the direct check never kept a list");
    }
}
