//! Neighbour search: a cell list whose pair set equals brute force under the pair rule of
//! PHYSICS.md — a and b (a ≠ b) interact when r_ab < 2 h_ab, h_ab = (h_a + h_b)/2.
//!
//! Cells have an edge of at least 2 h_max, so every partner lies in the 27 cells around a
//! particle. Cells are identified by integer coordinates and particles sorted by
//! (k, j, i), so the three cells of a row along x are one contiguous run of the sorted
//! order: a particle's candidates are nine runs, each found by two binary searches. No hash
//! map and no dense grid, so bodies flying far apart cost nothing extra. Candidates are
//! visited in a fixed order (by cell, then particle index), which keeps every sum
//! independent of the thread count.

use crate::domain::Domain;
use nalgebra::Vector3;
use rayon::prelude::*;
use thiserror::Error;

/// Why a neighbour grid could not be built.
#[derive(Debug, Error, PartialEq)]
pub enum NeighbourError {
    #[error("periodic box along axis {axis} is {length} m long, less than twice the kernel support 2 h_max = {support} m (minimum image would be ambiguous)")]
    PeriodicBoxTooSmall { axis: usize, length: f64, support: f64 },
    #[error("smoothing length of particle {particle} is not positive and finite: {h}")]
    BadSmoothingLength { particle: usize, h: f64 },
}

type CellCoord = [i64; 3];

/// Particles binned into cells of edge ≥ 2 h_max.
#[derive(Clone, Debug)]
pub struct CellGrid {
    domain: Domain,
    origin: Vector3<f64>,
    cell_size: [f64; 3],
    /// Number of cells along each periodic axis.
    periodic_cells: [Option<i64>; 3],
    /// Cell coordinate of each particle, by particle index.
    coord_of: Vec<CellCoord>,
    /// Sort keys (k, j, i) in sorted order, parallel to `order`.
    keys: Vec<(i64, i64, i64)>,
    /// Particle indices sorted by cell.
    order: Vec<u32>,
    /// Position and h of each particle in sorted order, so that the candidate loop streams
    /// through contiguous memory.
    sorted: Vec<[f64; 4]>,
    /// Position of each particle in the sorted order.
    rank: Vec<u32>,
    /// Whether no axis is periodic (the separation is then a plain difference).
    open: bool,
    /// Pairs are found out to 2 h_ab · reach.
    reach: f64,
}

#[inline]
fn key(c: &CellCoord) -> (i64, i64, i64) {
    (c[2], c[1], c[0])
}

impl CellGrid {
    /// Bins `pos` with smoothing lengths `h` in `domain`, for the pair rule itself.
    pub fn new(pos: &[Vector3<f64>], h: &[f64], domain: &Domain) -> Result<Self, NeighbourError> {
        Self::with_reach(pos, h, domain, 1.0)
    }

    /// Bins for pairs with r_ab < 2 h_ab · `reach` (reach ≥ 1: a Verlet skin).
    pub fn with_reach(
        pos: &[Vector3<f64>],
        h: &[f64],
        domain: &Domain,
        reach: f64,
    ) -> Result<Self, NeighbourError> {
        let mut h_max: f64 = 0.0;
        for (i, &hi) in h.iter().enumerate() {
            if !(hi > 0.0 && hi.is_finite()) {
                return Err(NeighbourError::BadSmoothingLength { particle: i, h: hi });
            }
            h_max = h_max.max(hi);
        }
        let support = 2.0 * h_max * reach;
        let mut origin = Vector3::repeat(f64::INFINITY);
        for x in pos {
            origin = origin.inf(x);
        }
        let mut cell_size = [support; 3];
        let mut periodic_cells = [None; 3];
        for k in 0..3 {
            if let Some(p) = domain.periodic[k] {
                let l = p.length();
                if l < 2.0 * support {
                    return Err(NeighbourError::PeriodicBoxTooSmall { axis: k, length: l, support });
                }
                let n = ((l / support).floor() as i64).max(1);
                cell_size[k] = l / n as f64;
                periodic_cells[k] = Some(n);
                origin[k] = p.lo;
            }
        }
        if pos.is_empty() {
            origin = Vector3::zeros();
        }
        let coord = |x: &Vector3<f64>| -> CellCoord {
            let mut c = [0i64; 3];
            for k in 0..3 {
                let v = ((x[k] - origin[k]) / cell_size[k]).floor() as i64;
                c[k] = match periodic_cells[k] {
                    Some(n) => v.clamp(0, n - 1),
                    None => v,
                };
            }
            c
        };
        let coord_of: Vec<CellCoord> = pos.par_iter().map(coord).collect();
        let mut order: Vec<u32> = (0..pos.len() as u32).collect();
        order.par_sort_unstable_by_key(|&i| (key(&coord_of[i as usize]), i));
        let keys = order.iter().map(|&i| key(&coord_of[i as usize])).collect();
        let sorted = order
            .iter()
            .map(|&i| {
                let x = &pos[i as usize];
                [x.x, x.y, x.z, h[i as usize]]
            })
            .collect();
        let mut rank = vec![0u32; order.len()];
        for (s, &i) in order.iter().enumerate() {
            rank[i as usize] = s as u32;
        }
        let open = domain.periodic.iter().all(Option::is_none);
        Ok(Self {
            domain: *domain,
            origin,
            cell_size,
            periodic_cells,
            coord_of,
            keys,
            order,
            sorted,
            rank,
            open,
            reach,
        })
    }

    /// The particle indices in cell order (for cache-friendly reordering).
    pub fn cell_order(&self) -> &[u32] {
        &self.order
    }

    /// The cell edge along each axis (≥ 2 h_max).
    pub fn cell_size(&self) -> [f64; 3] {
        self.cell_size
    }

    /// The lowest corner of the grid.
    pub fn origin(&self) -> Vector3<f64> {
        self.origin
    }

    /// The domain the grid was built for.
    pub fn domain(&self) -> &Domain {
        &self.domain
    }

    /// The index range in `order` of keys in [lo, hi] (inclusive), for one row.
    #[inline]
    fn run(&self, lo: (i64, i64, i64), hi: (i64, i64, i64)) -> std::ops::Range<usize> {
        let start = self.keys.partition_point(|k| *k < lo);
        let end = start + self.keys[start..].partition_point(|k| *k <= hi);
        start..end
    }

    /// Position and h of particle `a` as binned.
    #[inline]
    fn sorted_entry(&self, a: usize) -> [f64; 4] {
        self.sorted[self.rank[a] as usize]
    }

    /// Calls `f(b, x_ab, r_ab, h_ab)` for every b ≠ a with r_ab < 2 h_ab · reach, in a fixed
    /// order, on the positions and smoothing lengths the grid was built with.
    #[inline]
    pub fn for_each_neighbour(&self, a: usize, mut f: impl FnMut(usize, Vector3<f64>, f64, f64)) {
        let c = self.coord_of[a];
        let [x, y, z, ha] = self.sorted_entry(a);
        let xa = Vector3::new(x, y, z);
        let mut visit = |range: std::ops::Range<usize>| {
            let start = range.start;
            for (s, q) in self.sorted[range].iter().enumerate() {
                let xb = Vector3::new(q[0], q[1], q[2]);
                let x_ab = if self.open { xa - xb } else { self.domain.separation(&xa, &xb) };
                let r2 = x_ab.norm_squared();
                let h_ab = 0.5 * (ha + q[3]);
                let support = 2.0 * h_ab * self.reach;
                if r2 < support * support {
                    let b = self.order[start + s] as usize;
                    if b != a {
                        f(b, x_ab, r2.sqrt(), h_ab);
                    }
                }
            }
        };
        let axis_cells = |k: usize, offsets: &mut [i64; 3]| -> usize {
            match self.periodic_cells[k] {
                Some(n) if n < 3 => {
                    for (i, o) in offsets.iter_mut().enumerate().take(n as usize) {
                        *o = i as i64;
                    }
                    n as usize
                }
                Some(n) => {
                    for (i, o) in offsets.iter_mut().enumerate() {
                        *o = (c[k] + i as i64 - 1).rem_euclid(n);
                    }
                    3
                }
                None => {
                    for (i, o) in offsets.iter_mut().enumerate() {
                        *o = c[k] + i as i64 - 1;
                    }
                    3
                }
            }
        };
        let mut zs = [0i64; 3];
        let mut ys = [0i64; 3];
        let mut xs = [0i64; 3];
        let nz = axis_cells(2, &mut zs);
        let ny = axis_cells(1, &mut ys);
        let nx = axis_cells(0, &mut xs);
        let x_contiguous = self.periodic_cells[0].is_none();
        for &z in &zs[..nz] {
            for &y in &ys[..ny] {
                if x_contiguous {
                    visit(self.run((z, y, c[0] - 1), (z, y, c[0] + 1)));
                } else {
                    let mut row = xs;
                    row[..nx].sort_unstable();
                    for &x in &row[..nx] {
                        visit(self.run((z, y, x), (z, y, x)));
                    }
                }
            }
        }
    }
}

/// Neighbour indices of every particle in compressed-row form.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct NeighbourList {
    /// Particle a's neighbours are `indices[offsets[a]..offsets[a + 1]]`.
    pub offsets: Vec<usize>,
    pub indices: Vec<u32>,
}

impl NeighbourList {
    pub fn neighbours(&self, a: usize) -> &[u32] {
        &self.indices[self.offsets[a]..self.offsets[a + 1]]
    }

    fn from_rows(rows: Vec<Vec<u32>>) -> Self {
        let mut offsets = Vec::with_capacity(rows.len() + 1);
        offsets.push(0);
        let mut total = 0;
        for r in &rows {
            total += r.len();
            offsets.push(total);
        }
        let mut indices = Vec::with_capacity(total);
        for r in rows {
            indices.extend(r);
        }
        Self { offsets, indices }
    }
}

impl CellGrid {
    /// Every particle's partners within the grid's reach, in the grid's fixed order. Built
    /// in parallel chunks and joined in order, so the list is the same for any thread count.
    pub fn neighbour_list(&self) -> NeighbourList {
        const CHUNK: usize = 512;
        let n = self.coord_of.len();
        let chunks: Vec<(Vec<u32>, Vec<u32>)> = (0..n.div_ceil(CHUNK))
            .into_par_iter()
            .map(|c| {
                let mut counts = Vec::with_capacity(CHUNK);
                let mut indices = Vec::with_capacity(CHUNK * 64);
                for a in c * CHUNK..((c + 1) * CHUNK).min(n) {
                    let before = indices.len();
                    self.for_each_neighbour(a, |b, _, _, _| indices.push(b as u32));
                    counts.push((indices.len() - before) as u32);
                }
                (counts, indices)
            })
            .collect();
        let mut offsets = Vec::with_capacity(n + 1);
        offsets.push(0);
        let total: usize = chunks.iter().map(|c| c.1.len()).sum();
        let mut indices = Vec::with_capacity(total);
        for (counts, idx) in chunks {
            for k in counts {
                offsets.push(offsets.last().copied().unwrap_or(0) + k as usize);
            }
            indices.extend(idx);
        }
        NeighbourList { offsets, indices }
    }
}

/// Builds the neighbour list with the cell grid; each particle's neighbours sorted by index.
pub fn neighbour_list(
    pos: &[Vector3<f64>],
    h: &[f64],
    domain: &Domain,
) -> Result<NeighbourList, NeighbourError> {
    let grid = CellGrid::new(pos, h, domain)?;
    let rows = (0..pos.len())
        .into_par_iter()
        .map(|a| {
            let mut row = Vec::new();
            grid.for_each_neighbour(a, |b, _, _, _| row.push(b as u32));
            row.sort_unstable();
            row
        })
        .collect();
    Ok(NeighbourList::from_rows(rows))
}

/// The O(N²) reference for tests: the same pair rule, checked for every pair.
pub fn brute_force(pos: &[Vector3<f64>], h: &[f64], domain: &Domain) -> NeighbourList {
    let rows = (0..pos.len())
        .into_par_iter()
        .map(|a| {
            (0..pos.len())
                .filter(|&b| {
                    let r2 = domain.separation(&pos[a], &pos[b]).norm_squared();
                    let support = h[a] + h[b];
                    b != a && r2 < support * support
                })
                .map(|b| b as u32)
                .collect()
        })
        .collect();
    NeighbourList::from_rows(rows)
}
