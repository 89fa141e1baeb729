//! Local time steps for the fracturing region (ARCHITECTURE.md, "Time step"; docs/physics.md,
//! "Time integration").
//!
//! Crack growth at the current strain breaks a particle of a steep flaw distribution within
//! about two Courant steps, and the damage-change cap (`RunConfig::max_damage_change`) that
//! resolves it binds only where cracks grow: in the matched benchmark's damage-limited steps
//! ~90 of 39,000 particles on average (at most 262), in the seed's impact to 6 ms ~200 (at most
//! 865), their damage step 5 to 8 times below the step everything else allows. What the cap
//! resolves is a coupling: a particle that breaks unloads its neighbours, whose strain then
//! decides whether they break. So the particles the cap limits (the seeds) and two rings of
//! their kernel neighbours (r < 2 h_ab) take n sub-steps of dt/n, evaluated on their own, while
//! the rest take the step dt the other criteria allow: two levels of the block time steps of
//! SWIFT, Gadget and Phantom, with the neighbours of a fast particle on its level, as Saitoh &
//! Makino (2009)'s limiter asks.
//!
//! Within a step the fine particles' other candidates (the ring) are seen at their prediction
//! from the step's start, x₀ + τ ẋ₀ + τ²/2 a₀ and q₀ + τ q̇₀ (the prediction every particle
//! takes), and the coarse level does not see the fine one's sub-steps: the forces of the pairs
//! across the levels act at different times on their two sides, so momentum is conserved to
//! the coarse step's truncation error there, not to rounding. The step's last sub-step is the
//! step itself: every particle is predicted to its end, one evaluation of all serves both
//! levels' corrections, and it is the next step's start.

use crate::domain::Domain;
use crate::fracture::FlawTable;
use crate::neighbours::NeighbourList;
use crate::particles::Particles;
use std::ops::Range;

/// The step each particle takes: `fine_dt` where `fine` says so, else `dt` (`fine` may be
/// empty: every particle takes `dt`).
#[derive(Clone, Copy, Debug)]
pub struct StepSizes<'a> {
    pub dt: f64,
    pub fine: &'a [bool],
    pub fine_dt: f64,
}

impl<'a> StepSizes<'a> {
    /// Every particle takes `dt`.
    pub fn uniform(dt: f64) -> StepSizes<'a> {
        StepSizes { dt, fine: &[], fine_dt: dt }
    }

    /// Particle `a`'s dt.
    #[inline]
    pub fn of(&self, a: usize) -> f64 {
        if self.fine.get(a).copied().unwrap_or(false) {
            self.fine_dt
        } else {
            self.dt
        }
    }
}

/// The fine level of one step and what its sub-steps evaluate: the fine particles (the seeds
/// and their neighbours), and with them their neighbours of the coarse level (the ring), as a
/// set of their own.
pub(crate) struct Region {
    /// The fine particles' global indices, ascending.
    pub fine: Vec<usize>,
    /// Every particle of the set (fine and ring), by global index, ascending: the set keeps
    /// the global order, so each material is a contiguous range of it.
    pub members: Vec<usize>,
    /// Where the fine particles are in the set.
    pub fine_local: Vec<usize>,
    /// Where the ring is in the set, and its global indices.
    pub ring_local: Vec<usize>,
    pub ring: Vec<usize>,
    /// By position in the set, whether the particle is fine.
    pub is_fine: Vec<bool>,
    /// The set's neighbour list: the fine particles' rows of the global list in the set's
    /// indices; the ring's rows are empty (its rates are not evaluated).
    pub list: NeighbourList,
    /// Each material's range in the set.
    pub ranges: Vec<Range<usize>>,
    /// The set's flaws, by position in the set (the set's particles carry their position as
    /// id).
    pub flaws: FlawTable,
    /// By global index, the particle's position in the set, or `u32::MAX` outside it.
    pub local: Vec<u32>,
}

impl Region {
    /// The region of the seeds `seeds` on the Verlet list `list` of the particles `p` with
    /// `materials` materials in `domain`: the seeds and `rings` rings of kernel neighbours
    /// around them are fine, their other candidates the set's ring. `scratch` is space for
    /// one mark a particle (the caller's, for its allocation), which becomes
    /// [`Region::local`].
    pub fn new(
        seeds: &[usize],
        rings: usize,
        p: &Particles,
        list: &NeighbourList,
        materials: usize,
        domain: &Domain,
        scratch: Vec<u32>,
    ) -> Self {
        const NONE: u32 = u32::MAX;
        const FINE: u32 = u32::MAX - 1;
        const RING: u32 = u32::MAX - 2;
        let mut mark = scratch;
        mark.clear();
        mark.resize(p.len(), NONE);
        let mut fine = seeds.to_vec();
        for &a in seeds {
            mark[a] = FINE;
        }
        // Each ring: the partners within the kernel support (r < 2 h_ab) of the last.
        let mut frontier = 0..fine.len();
        for _ in 0..rings {
            let start = fine.len();
            for k in frontier {
                let a = fine[k];
                for b in list.neighbours(a).map(|b| b as usize) {
                    if mark[b] == NONE && domain.separation(&p.pos[a], &p.pos[b]).norm() < p.h[a] + p.h[b] {
                        mark[b] = FINE;
                        fine.push(b);
                    }
                }
            }
            frontier = start..fine.len();
        }
        // The ring: every candidate of a fine particle that is not fine itself.
        for &a in &fine {
            for b in list.neighbours(a).map(|b| b as usize) {
                if mark[b] == NONE {
                    mark[b] = RING;
                }
            }
        }
        let members: Vec<usize> = (0..p.len()).filter(|&g| mark[g] != NONE).collect();
        let is_fine: Vec<bool> = members.iter().map(|&g| mark[g] == FINE).collect();
        for (i, &g) in members.iter().enumerate() {
            mark[g] = i as u32;
        }
        drop(fine);
        let (fine_local, fine): (Vec<usize>, Vec<usize>) =
            members.iter().enumerate().filter(|&(i, _)| is_fine[i]).map(|(i, &g)| (i, g)).unzip();
        let (ring_local, ring): (Vec<usize>, Vec<usize>) =
            members.iter().enumerate().filter(|&(i, _)| !is_fine[i]).map(|(i, &g)| (i, g)).unzip();
        let entries = fine.iter().map(|&g| list.row_len(g)).sum();
        let set_list = NeighbourList::from_row_fn(members.len(), entries, |i, row| {
            if is_fine[i] {
                row.extend(list.neighbours(members[i]).map(|b| mark[b as usize]));
            }
        });
        let mut ranges = vec![0..0; materials];
        for (m, range) in ranges.iter_mut().enumerate() {
            let start = members.partition_point(|&g| (p.material[g] as usize) < m);
            let end = members.partition_point(|&g| (p.material[g] as usize) <= m);
            *range = start..end;
        }
        let flaws = if p.flaws.is_empty() {
            FlawTable::without_flaws(members.len())
        } else {
            p.flaws.rows(members.iter().map(|&g| p.id[g]))
        };
        Self {
            fine,
            members,
            fine_local,
            ring_local,
            ring,
            is_fine,
            list: set_list,
            ranges,
            flaws,
            local: mark,
        }
    }

    /// The set's particles, at the global state of `p`, with their positions in the set as ids.
    pub fn gather(&self, p: &Particles) -> Particles {
        let mut set = p.gather(&self.members);
        set.flaws = self.flaws.clone();
        renumber(&mut set);
        set
    }
}

/// Gives every particle of a set its position as id (the set's flaw table is by position).
pub(crate) fn renumber(set: &mut Particles) {
    for (i, id) in set.id.iter_mut().enumerate() {
        *id = i as u32;
    }
}
