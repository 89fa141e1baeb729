//! Neighbour search: a cell list whose pair set equals brute force under the pair rule of
//! docs/physics.md — a and b (a ≠ b) interact when r_ab < 2 h_ab, h_ab = (h_a + h_b)/2.
//!
//! Cells have an edge of at least 2 h_max, so every partner lies in the 27 cells around a
//! particle. A few particles with a much larger h (the one-particle bullet of the seed's
//! code tests has h = its radius, 3× the target's h at T1's resolution) would make every
//! cell 3× wider and every particle test 27× more candidates; they are set aside as "wide"
//! particles instead: the cells are sized by the others' h, a wide particle scans as many
//! cells as its own reach needs, and every particle checks the wide ones outside the cells
//! it scanned. Cells are identified by integer coordinates and particles sorted by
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
    /// The largest h of the particles that size the cells (all but the wide ones).
    h_cells: f64,
    /// The wide particles (h > h_cells), ascending; empty when there are none.
    wide: Vec<u32>,
}

/// A particle is wide when its h exceeds this multiple of the median h ...
const WIDE_OVER_MEDIAN: f64 = 2.0;
/// ... and wide particles are set aside only while there are at most this many (each
/// particle checks them all).
const MAX_WIDE: usize = 64;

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
        let (h_cells, wide) = wide_particles(h, h_max);
        let support = 2.0 * h_cells * reach;
        let mut origin = Vector3::repeat(f64::INFINITY);
        for x in pos {
            origin = origin.inf(x);
        }
        let mut cell_size = [support; 3];
        let mut periodic_cells = [None; 3];
        for k in 0..3 {
            if let Some(p) = domain.periodic[k] {
                let l = p.length();
                // Minimum image needs the box to hold twice the widest pair's support.
                let widest = 2.0 * h_max * reach;
                if l < 2.0 * widest {
                    return Err(NeighbourError::PeriodicBoxTooSmall { axis: k, length: l, support: widest });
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
            h_cells,
            wide,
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

    /// The cell coordinates along `axis` that a particle in cell `c` scans, into `out`: ±k
    /// around its own cell (k = 1 unless it is wide), or every cell once on a periodic axis
    /// that has no more than 2k + 1.
    #[inline]
    fn axis_cells(&self, c: &CellCoord, k: i64, axis: usize, out: &mut Vec<i64>) {
        out.clear();
        match self.periodic_cells[axis] {
            Some(n) if n <= 2 * k + 1 => out.extend(0..n),
            Some(n) => out.extend((-k..=k).map(|d| (c[axis] + d).rem_euclid(n))),
            None => out.extend((-k..=k).map(|d| c[axis] + d)),
        }
    }

    /// How many cells either side a particle of smoothing length `ha` scans along `axis`: 1, or for a wide
    /// particle enough to cover its reach (h_a + h_cells) · reach to any non-wide partner.
    #[inline]
    fn half_width(&self, ha: f64, axis: usize) -> i64 {
        if ha <= self.h_cells {
            1
        } else {
            ((ha + self.h_cells) * self.reach / self.cell_size[axis]).ceil().max(1.0) as i64
        }
    }

    /// Whether cell `cb` lies in the block of ±k[axis] cells around `c` that a scan covers.
    #[inline]
    fn in_block(&self, c: &CellCoord, k: &[i64; 3], cb: &CellCoord) -> bool {
        (0..3).all(|axis| match self.periodic_cells[axis] {
            Some(n) if n <= 2 * k[axis] + 1 => true,
            Some(n) => {
                let d = (cb[axis] - c[axis]).rem_euclid(n);
                d <= k[axis] || d >= n - k[axis]
            }
            None => (cb[axis] - c[axis]).abs() <= k[axis],
        })
    }

    /// The runs of the sorted order that the block of ±k[axis] cells around cell `c` covers,
    /// in a fixed order (z, then y, then x), into `out`.
    fn block_runs(&self, c: &CellCoord, k: &[i64; 3], out: &mut Vec<std::ops::Range<usize>>) {
        out.clear();
        let (mut zs, mut ys, mut xs) = (Vec::with_capacity(3), Vec::with_capacity(3), Vec::with_capacity(3));
        self.axis_cells(c, k[2], 2, &mut zs);
        self.axis_cells(c, k[1], 1, &mut ys);
        let x_contiguous = self.periodic_cells[0].is_none();
        if !x_contiguous {
            self.axis_cells(c, k[0], 0, &mut xs);
            xs.sort_unstable();
        }
        for &z in &zs {
            for &y in &ys {
                if x_contiguous {
                    out.push(self.run((z, y, c[0] - k[0]), (z, y, c[0] + k[0])));
                } else {
                    out.extend(xs.iter().map(|&x| self.run((z, y, x), (z, y, x))));
                }
            }
        }
    }

    /// Whether b (at `q`, as binned) is a partner of a (at `xa`, `ha`) within the grid's
    /// reach; Some(x_ab, r_ab², h_ab) if so.
    #[inline]
    fn pair(&self, xa: &Vector3<f64>, ha: f64, q: &[f64; 4]) -> Option<(Vector3<f64>, f64, f64)> {
        let xb = Vector3::new(q[0], q[1], q[2]);
        let x_ab = if self.open { xa - xb } else { self.domain.separation(xa, &xb) };
        let r2 = x_ab.norm_squared();
        let h_ab = 0.5 * (ha + q[3]);
        let support = 2.0 * h_ab * self.reach;
        (r2 < support * support).then_some((x_ab, r2, h_ab))
    }

    /// Calls `f(b, x_ab, r_ab, h_ab)` for every b ≠ a with r_ab < 2 h_ab · reach, in a fixed
    /// order, on the positions and smoothing lengths the grid was built with: the block of
    /// cells around a (by cell, then particle index), then the wide particles outside it.
    #[inline]
    pub fn for_each_neighbour(&self, a: usize, mut f: impl FnMut(usize, Vector3<f64>, f64, f64)) {
        let c = self.coord_of[a];
        let [x, y, z, ha] = self.sorted_entry(a);
        let xa = Vector3::new(x, y, z);
        let mut test = |b: usize, q: &[f64; 4]| {
            if let Some((x_ab, r2, h_ab)) = self.pair(&xa, ha, q) {
                if b != a {
                    f(b, x_ab, r2.sqrt(), h_ab);
                }
            }
        };
        let k = [self.half_width(ha, 0), self.half_width(ha, 1), self.half_width(ha, 2)];
        let mut runs = Vec::with_capacity(9);
        self.block_runs(&c, &k, &mut runs);
        for range in runs {
            let start = range.start;
            for (s, q) in self.sorted[range].iter().enumerate() {
                test(self.order[start + s] as usize, q);
            }
        }
        for &b in &self.wide {
            let b = b as usize;
            if !self.in_block(&c, &k, &self.coord_of[b]) {
                test(b, &self.sorted_entry(b));
            }
        }
    }
}

/// The h that sizes the cells and the wide particles (module docs): those with h above
/// [`WIDE_OVER_MEDIAN`] × the median h, if there are at most [`MAX_WIDE`] of them;
/// otherwise none, and the cells are sized by h_max.
fn wide_particles(h: &[f64], h_max: f64) -> (f64, Vec<u32>) {
    if h.is_empty() {
        return (h_max, Vec::new());
    }
    let mut sorted = h.to_vec();
    let mid = sorted.len() / 2;
    let (_, median, _) = sorted.select_nth_unstable_by(mid, f64::total_cmp);
    let limit = WIDE_OVER_MEDIAN * *median;
    let wide: Vec<u32> = (0..h.len() as u32).filter(|&i| h[i as usize] > limit).collect();
    if wide.is_empty() || wide.len() > MAX_WIDE {
        return (h_max, Vec::new());
    }
    let h_cells = h.iter().copied().filter(|&x| x <= limit).fold(0.0, f64::max);
    (h_cells, wide)
}

/// Neighbour indices of every particle.
///
/// Each row (its indices ascending) is stored as gaps g = b_i − b_{i−1} − 1 with
/// b_{−1} = −1, one byte each; a gap that does not fit is the marker [`ESCAPE`] followed by
/// the gap in two bytes, or where that does not fit either, by [`WIDE_GAP`] and the index
/// itself in four (all little-endian). Particles are in cell order, so a row's indices come in
/// runs of nearby values: within one of the runs of three cells a row meets, the gaps fit a
/// byte, and between the runs two bytes, so the list (the largest array of a run) takes
/// little more than a byte an entry, against two with 16-bit gaps (ARCHITECTURE.md,
/// "Memory"). The rows are kept in the blocks the parallel search wrote them, in the order it
/// found them, rather than copied into one array in particle order (the copy held the list
/// twice, the peak of a run's memory).
#[derive(Clone, Debug, Default)]
pub struct NeighbourList {
    blocks: Vec<Vec<u8>>,
    /// Particle a's row is `blocks[at[a][0]][at[a][1]..at[a][2]]`.
    at: Vec<[u32; 3]>,
}

/// A position in (or the number of) a list's blocks, which `NeighbourList` keeps in 32
/// bits: a block of 2³² entries (8 GiB) would need one cell to hold most of a run of
/// billions of neighbours, and is refused rather than wrapped.
fn block_offset(n: usize) -> u32 {
    u32::try_from(n).expect("a neighbour-list block holds fewer than 2^32 entries")
}

/// The marker of a gap of 255 or more: the next two bytes are the gap.
const ESCAPE: u8 = u8::MAX;

/// The two bytes after an [`ESCAPE`] that mark a gap of 2¹⁶ − 1 or more: the next four bytes
/// are the index.
const WIDE_GAP: u16 = u16::MAX;

/// Appends the encoding of `row` (strictly ascending) to `out`.
fn encode_row(row: &[u32], out: &mut Vec<u8>) {
    let mut previous = u32::MAX;
    for &b in row {
        let gap = b.wrapping_sub(previous).wrapping_sub(1);
        if gap < u32::from(ESCAPE) {
            out.push(gap as u8);
        } else if gap < u32::from(WIDE_GAP) {
            out.push(ESCAPE);
            out.extend_from_slice(&(gap as u16).to_le_bytes());
        } else {
            out.push(ESCAPE);
            out.extend_from_slice(&WIDE_GAP.to_le_bytes());
            out.extend_from_slice(&b.to_le_bytes());
        }
        previous = b;
    }
}

/// One particle's neighbours in ascending order, decoded as they are read.
#[derive(Clone, Debug)]
pub struct Row<'a> {
    data: std::slice::Iter<'a, u8>,
    current: u32,
}

impl Iterator for Row<'_> {
    type Item = u32;

    #[inline(always)]
    fn next(&mut self) -> Option<u32> {
        let g = *self.data.next()?;
        self.current = if g != ESCAPE { self.current.wrapping_add(u32::from(g) + 1) } else { self.escaped() };
        Some(self.current)
    }
}

impl Row<'_> {
    /// The index after an [`ESCAPE`] (about one entry in ten).
    #[inline(always)]
    fn escaped(&mut self) -> u32 {
        let mut bytes = [0u8; 4];
        for byte in &mut bytes[..2] {
            *byte = *self.data.next().expect("an escape is followed by two bytes");
        }
        let gap = u16::from_le_bytes([bytes[0], bytes[1]]);
        if gap != WIDE_GAP {
            return self.current.wrapping_add(u32::from(gap) + 1);
        }
        for byte in &mut bytes {
            *byte = *self.data.next().expect("a wide gap is followed by four bytes");
        }
        u32::from_le_bytes(bytes)
    }
}

impl NeighbourList {
    pub fn neighbours(&self, a: usize) -> Row<'_> {
        let [block, start, end] = self.at[a];
        Row { data: self.blocks[block as usize][start as usize..end as usize].iter(), current: u32::MAX }
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.at.len()
    }

    pub fn is_empty(&self) -> bool {
        self.at.is_empty()
    }

    /// Number of entries, Σ_a (neighbours of a).
    pub fn entries(&self) -> usize {
        (0..self.len()).map(|a| self.row_len(a)).sum()
    }

    pub(crate) fn from_rows(rows: Vec<Vec<u32>>) -> Self {
        let entries = rows.iter().map(Vec::len).sum();
        Self::from_row_fn(rows.len(), entries, |a, row| row.extend_from_slice(&rows[a]))
    }

    /// The list of `n` rows, row a (strictly ascending) written by `row(a, buffer)` into an
    /// empty buffer, encoded as it is written: no row is held beyond its own encoding. With
    /// `entries` the number of entries, the encoding is allocated once for a quarter more
    /// bytes (its escapes), and fitted to its length at the end.
    pub(crate) fn from_row_fn(n: usize, entries: usize, mut row: impl FnMut(usize, &mut Vec<u32>)) -> Self {
        let mut data = Vec::with_capacity(entries + entries / 4);
        let mut buffer = Vec::new();
        let at = (0..n)
            .map(|a| {
                buffer.clear();
                row(a, &mut buffer);
                let start = block_offset(data.len());
                encode_row(&buffer, &mut data);
                [0, start, block_offset(data.len())]
            })
            .collect();
        data.shrink_to_fit();
        Self { blocks: vec![data], at }
    }

    /// The length of particle a's row.
    pub(crate) fn row_len(&self, a: usize) -> usize {
        self.neighbours(a).count()
    }
}

/// Lists are equal when every particle's row is.
impl PartialEq for NeighbourList {
    fn eq(&self, o: &Self) -> bool {
        self.len() == o.len() && (0..self.len()).all(|a| self.neighbours(a).eq(o.neighbours(a)))
    }
}

/// How many candidates [`Lanes::within`] tests at once.
const LANES: usize = 8;

/// A cell block's candidates as a structure of arrays in blocks of [`LANES`], so that the
/// distance test of an open domain runs in vector registers; the last block is padded with
/// candidates at infinity, which never pass.
#[derive(Default)]
struct Lanes {
    x: Vec<[f64; LANES]>,
    y: Vec<[f64; LANES]>,
    z: Vec<[f64; LANES]>,
    h: Vec<[f64; LANES]>,
}

impl Lanes {
    fn fill(&mut self, block: &[[f64; 4]]) {
        let blocks = block.len().div_ceil(LANES);
        for v in [&mut self.x, &mut self.y, &mut self.z, &mut self.h] {
            v.clear();
            v.resize(blocks, [f64::INFINITY; LANES]);
        }
        for (i, q) in block.iter().enumerate() {
            let (j, l) = (i / LANES, i % LANES);
            self.x[j][l] = q[0];
            self.y[j][l] = q[1];
            self.z[j][l] = q[2];
            self.h[j][l] = q[3];
        }
    }

    /// Calls `f(i)`, in order, for every candidate i with r_ab < 2 h_ab · reach of a particle
    /// at `x` with smoothing length `h`: the test of [`CellGrid::pair`] ((h_a + h_b) · reach is
    /// 2 h_ab · reach exactly), computed for eight candidates at a time.
    #[inline]
    fn within(&self, x: &[f64; 3], h: f64, reach: f64, mut f: impl FnMut(usize)) {
        for (j, (((bx, by), bz), bh)) in self.x.iter().zip(&self.y).zip(&self.z).zip(&self.h).enumerate() {
            let mut mask = 0u32;
            for l in 0..LANES {
                let (dx, dy, dz) = (x[0] - bx[l], x[1] - by[l], x[2] - bz[l]);
                let support = 2.0 * (0.5 * (h + bh[l])) * reach;
                mask |= u32::from(dx * dx + dy * dy + dz * dz < support * support) << l;
            }
            while mask != 0 {
                let l = mask.trailing_zeros() as usize;
                mask &= mask - 1;
                f(j * LANES + l);
            }
        }
    }
}

impl CellGrid {
    /// Every particle's partners within the grid's reach, each row in ascending index order.
    ///
    /// Built cell by cell: the candidates of a cell's block (the 27 cells around it, and the
    /// wide particles outside them) are gathered once into a contiguous buffer, and every
    /// particle of the cell tests that buffer; a wide particle, whose block is larger, is
    /// searched alone. Cells are taken in parallel chunks and the rows placed by particle
    /// index, so the list is the same for any thread count. Index order, rather than the
    /// grid's, makes the order in which a pair sum meets the partners that pass the pair rule
    /// independent of when the list was built, so that a Verlet list kept over several steps
    /// gives the results of one built every step.
    pub fn neighbour_list(&self) -> NeighbourList {
        const CELLS_PER_CHUNK: usize = 64;
        let n = self.order.len();
        let mut cell_starts: Vec<usize> =
            (0..n).filter(|&s| s == 0 || self.keys[s] != self.keys[s - 1]).collect();
        cell_starts.push(n);
        let cells = cell_starts.len() - 1;
        struct Chunk {
            /// Particle indices, in the order their rows were found.
            particles: Vec<u32>,
            /// The length of each row's encoding.
            lengths: Vec<u32>,
            encoded: Vec<u8>,
        }
        // Each piece encodes its rows in its thread's scratch space and keeps an exact-size
        // copy, so that no block holds spare capacity.
        let chunks: Vec<Chunk> = (0..cells.div_ceil(CELLS_PER_CHUNK))
            .into_par_iter()
            .map_init(
                || (Vec::new(), Vec::new()),
                |(scratch, row): &mut (Vec<u8>, Vec<u32>), chunk| {
                    let first = chunk * CELLS_PER_CHUNK;
                    let last = (first + CELLS_PER_CHUNK).min(cells);
                    let members = cell_starts[last] - cell_starts[first];
                    scratch.clear();
                    let mut out = Chunk {
                        particles: Vec::with_capacity(members),
                        lengths: Vec::with_capacity(members),
                        encoded: Vec::new(),
                    };
                    let mut runs = Vec::with_capacity(9);
                    let mut block: Vec<[f64; 4]> = Vec::new();
                    let mut block_ids: Vec<u32> = Vec::new();
                    let mut lanes = Lanes::default();
                    for cell in first..last {
                        let (lo, hi) = (cell_starts[cell], cell_starts[cell + 1]);
                        let c = self.coord_of[self.order[lo] as usize];
                        let k = [1, 1, 1];
                        self.block_runs(&c, &k, &mut runs);
                        block.clear();
                        block_ids.clear();
                        for range in runs.iter().cloned() {
                            block.extend_from_slice(&self.sorted[range.clone()]);
                            block_ids.extend_from_slice(&self.order[range]);
                        }
                        for &b in &self.wide {
                            if !self.in_block(&c, &k, &self.coord_of[b as usize]) {
                                block.push(self.sorted_entry(b as usize));
                                block_ids.push(b);
                            }
                        }
                        if self.open {
                            lanes.fill(&block);
                        }
                        for s in lo..hi {
                            let a = self.order[s] as usize;
                            row.clear();
                            let [x, y, z, ha] = self.sorted[s];
                            if ha > self.h_cells {
                                self.for_each_neighbour(a, |b, _, _, _| row.push(b as u32));
                            } else if self.open {
                                lanes.within(&[x, y, z], ha, self.reach, |i| {
                                    let b = block_ids[i];
                                    if b as usize != a {
                                        row.push(b);
                                    }
                                });
                            } else {
                                let xa = Vector3::new(x, y, z);
                                for (q, &b) in block.iter().zip(&block_ids) {
                                    if b as usize != a && self.pair(&xa, ha, q).is_some() {
                                        row.push(b);
                                    }
                                }
                            }
                            row.sort_unstable();
                            let before = scratch.len();
                            encode_row(row, scratch);
                            out.particles.push(a as u32);
                            out.lengths.push(block_offset(scratch.len() - before));
                        }
                    }
                    out.encoded = scratch.clone();
                    out
                },
            )
            .collect();
        let mut at = vec![[0u32; 3]; n];
        for (block, c) in chunks.iter().enumerate() {
            let mut start = 0;
            for (&a, &k) in c.particles.iter().zip(&c.lengths) {
                at[a as usize] = [block_offset(block), start, block_offset(start as usize + k as usize)];
                start += k;
            }
        }
        NeighbourList { blocks: chunks.into_iter().map(|c| c.encoded).collect(), at }
    }
}

/// Builds the neighbour list with the cell grid; each particle's neighbours sorted by index.
pub fn neighbour_list(
    pos: &[Vector3<f64>],
    h: &[f64],
    domain: &Domain,
) -> Result<NeighbourList, NeighbourError> {
    Ok(CellGrid::new(pos, h, domain)?.neighbour_list())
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Rows with gaps that fit a byte, two bytes (the escape) and neither (the wide gap), on
    /// both sides of each boundary, index 0 and the largest indices, and empty rows decode to
    /// themselves.
    #[test]
    fn rows_decode_to_the_indices_encoded() {
        let rows = vec![
            vec![0, 1, 2, 65_534, 65_535, 65_536, 131_072, 131_073],
            vec![253, 508, 764, 1_019, 1_020, 66_555, 132_091, 132_092],
            vec![],
            vec![70_000],
            vec![5, 65_540, 65_541, u32::MAX - 1, u32::MAX],
            vec![65_535],
            vec![65_534, 131_069, 131_070],
        ];
        let list = NeighbourList::from_rows(rows.clone());
        for (a, r) in rows.iter().enumerate() {
            assert_eq!(&list.neighbours(a).collect::<Vec<_>>(), r, "row {a}");
        }
        assert_eq!(list.entries(), rows.iter().map(Vec::len).sum::<usize>());
    }
}
