//! A Barnes & Hut (1986) octree with monopole and quadrupole moments.
//!
//! # Build
//!
//! The root is the bounding cube of all particles; a cell with more than `leaf_size`
//! particles is split into its eight octants, each particle going to the octant its position
//! lies in (a stable counting sort, so the tree depends on positions and indices only, never
//! on timing). Cells are stored in depth-first order, each with the index of the cell that
//! follows its subtree ("next"), so that a walk needs no stack: open a cell by stepping to the
//! next index, skip it by jumping to "next". Each cell keeps its mass M, centre of mass X, the
//! traceless quadrupole about X, Q = Σ m (3 d dᵀ − |d|² I) with d = x − X (combined from the
//! children's by the parallel-axis rule), the radius b_max about X of a sphere that holds its
//! particles (from the children's: b_max ≤ max_c |X_c − X| + b_max,c) and their largest h.
//!
//! # Walk
//!
//! For particle a at x (d = x − X, r = |d|), a cell of side s is taken as one multipole when
//! 1. r > s/θ + δ, δ = |X − cell centre|: the opening criterion of Barnes (1994), which,
//!    unlike the plain s/r < θ, does not accept a big cell whose centre of mass sits near its
//!    edge next to the particle (the failure Salmon & Warren 1994 point out); and
//! 2. r ≥ b_max + h_a + h_max, b_max the radius about X of a sphere holding the cell's
//!    particles: then every pair (a, b) with b in the cell has r_ab ≥ h_a + h_b = 2 h_ab,
//!    where the softened law is exactly Newton's, so the multipole expansion of the
//!    Newtonian field is the right one. (Within 2h only particle–particle terms are used,
//!    with h_ab; a cell term never needs a softening.)
//!
//! Otherwise a leaf's particles are summed pair by pair with the softened law (h_ab), and an
//! inner cell is opened. The multipole field, to quadrupole order (the dipole vanishes about
//! the centre of mass), is
//!
//!   Φ = −G [M/r + dᵀQd/(2r⁵)],   a = −∇Φ = −G [M d/r³ − Q d/r⁵ + (5/2) (dᵀQd) d/r⁷].
//!
//! # Groups and sums
//!
//! The particles are walked in groups (Barnes 1990): the largest cells of at most
//! [`GROUP_SIZE`] particles. A group walks the tree once, judging each cell at the point of the group's
//! bounding box closest to the cell's centre of mass with the group's largest h, so that a
//! cell taken as one multipole passes both tests above for every particle of the group; the
//! walk lists the accepted cells, the leaves whose every pair is Newtonian ("far") and the
//! other leaves ("near"). Every particle of the group then sums the same lists. Judged at
//! the box, a group opens more than each of its particles would, so it is more accurate at
//! the same θ (with groups of ≤ 32, rms force error 2.2e-4 against the per-particle walk's
//! 5.7e-4 at θ = 0.5 on the clustered set of `tests/gravity.rs`) and, sharing one walk among
//! many particles, faster (ARCHITECTURE.md, "Gravity").
//!
//! The sums run in single precision, in blocks of 8 lanes the compiler vectorises (compiled
//! for AVX2 where the machine has it, found at run time: one register per block, and the same
//! bits as the baseline build, since every lane is IEEE arithmetic; the far particles' Newton
//! sum, which the compiler leaves scalar, is written with AVX2 instructions), each in
//! the group's frame (offsets from the group's centre in units of its size, masses in units
//! of the total), which keeps every term at f32's relative resolution, 6e-8: three orders
//! below the tree's own error. The near leaves' particles are summed in the same blocks, each
//! lane computing both Newton's law and the softened one and keeping the softened law within
//! 2 h_ab, so that no loop branches per pair. The lanes are added in lane order into f64 at
//! the end, so a particle's field depends on the tree alone, never on the thread that sums
//! it.
//!
//! The quadrupole costs ~20 flops per cell and cuts the rms force error against the
//! monopole alone by a factor 4 at θ = 0.5 and 7 at θ = 0.3 (measured on the clustered set of
//! `tests/gravity.rs`); the error left is the octupole's, of relative size ~(s/r)³.

use super::{price_monaghan2007, Field, Sources};
use crate::kernel::Kernel;
use nalgebra::Vector3;
use rayon::prelude::*;

/// The deepest a cell may be split. Particles that share a position within 2⁻⁶⁰ of the root
/// cube end in one leaf (of any size) instead of an endless split.
const MAX_DEPTH: u32 = 60;

/// What the walk reads of a cell.
#[derive(Clone, Copy, Debug)]
struct Node {
    /// Centre of mass X.
    com: [f64; 3],
    /// (s/θ + δ)²: the squared distance beyond which the cell may be one multipole.
    r_crit2: f64,
    /// b_max + h_max: a cell term is Newtonian for a particle farther than this plus its h.
    reach: f64,
    /// The first cell after this one's subtree.
    next: u32,
    /// The cell's particles: `start..end` of the tree order.
    start: u32,
    end: u32,
    leaf: bool,
}

/// The moments of a cell about its centre of mass.
#[derive(Clone, Copy, Debug)]
struct Multipole {
    com: [f64; 3],
    mass: f64,
    /// Traceless quadrupole Q = Σ m (3 d dᵀ − |d|² I): xx, yy, zz, xy, xz, yz.
    quad: [f64; 6],
}

/// A Barnes–Hut octree over a set of particles.
#[derive(Clone, Debug)]
pub struct Octree {
    nodes: Vec<Node>,
    multipoles: Vec<Multipole>,
    /// x, y, z, m, h of each particle, in tree order (leaves contiguous).
    bodies: Vec<[f64; 5]>,
    /// The particle index of each position of the tree order.
    order: Vec<u32>,
    /// The mass unit of the single-precision sums: the total mass (1 where it vanishes).
    mass_unit: f64,
}

/// A child cell, or a particle of a leaf, as it enters its parent's moments.
struct Part {
    mass: f64,
    /// Its centre of mass.
    com: [f64; 3],
    /// Its quadrupole about `com` (zero for a particle).
    quad: [f64; 6],
    /// The radius about `com` that holds its particles (zero for a particle).
    b_max: f64,
    h_max: f64,
}

/// How many lanes the interaction sums keep: each lane sums every `LANES`-th term of a list,
/// and the lanes are added in lane order at the end, so that the compiler can keep the lanes
/// in vector registers (it never reorders a plain floating-point sum, which is not
/// associative) and the result still depends on the lists alone.
const LANES: usize = 8;

/// The most particles a group of [`Octree::field`] holds. Larger groups share one walk among
/// more particles but judge cells at a box farther from most of them, so open more (which
/// also makes them more accurate). On the default encounter's two lattice bodies (20.7k
/// particles, θ = 0.5, best of 15, f32 sums with AVX2) 32 took 0.034 s per build and field
/// at rms 2.9e-4, 64 0.027–0.030 s at 2.3e-4, 128 0.027 s at 2.2e-4: at 32 the walk was
/// half the time, at 64 the sums are three quarters of it.
const GROUP_SIZE: u32 = 64;

/// The frame of a group's sums: offsets from the group's centre in units of its size, masses
/// in units of the total, so that single precision holds every term at its relative
/// resolution (~6e-8), whatever the bodies' size, mass and distance from the origin.
struct Frame {
    centre: [f64; 3],
    inv_length: f64,
    mass: f64,
    inv_mass: f64,
}

impl Frame {
    fn offset(&self, x: &[f64]) -> [f32; 3] {
        std::array::from_fn(|k| ((x[k] - self.centre[k]) * self.inv_length) as f32)
    }
}

/// [`LANES`] accepted cells of a group's list, each field lane by lane, in the group's
/// [`Frame`].
#[derive(Clone, Copy, Default)]
struct CellBlock {
    x: [[f32; LANES]; 3],
    mass: [f32; LANES],
    /// Quadrupole xx, yy, zz, xy, xz, yz.
    quad: [[f32; LANES]; 6],
}

/// [`LANES`] particles of a group's list, lane by lane, in the group's [`Frame`].
#[derive(Clone, Copy, Default)]
struct BodyBlock {
    x: [[f32; LANES]; 3],
    mass: [f32; LANES],
    h: [f32; LANES],
}

/// A list in blocks of [`LANES`]. The last, partly filled block is completed with massless
/// copies of its last entry, which add exact zeros (their distance passed the list's test,
/// so nothing divides by zero).
#[derive(Default)]
struct Blocks<B> {
    blocks: Vec<B>,
    len: usize,
}

trait Block: Default {
    /// Copies lane `from` into lane `to`, without its mass.
    fn copy_massless(&mut self, from: usize, to: usize);
}

impl Block for CellBlock {
    fn copy_massless(&mut self, from: usize, to: usize) {
        for k in 0..3 {
            self.x[k][to] = self.x[k][from];
        }
    }
}

impl Block for BodyBlock {
    fn copy_massless(&mut self, from: usize, to: usize) {
        for k in 0..3 {
            self.x[k][to] = self.x[k][from];
        }
        self.h[to] = self.h[from];
    }
}

impl<B: Block> Blocks<B> {
    fn clear(&mut self) {
        self.blocks.clear();
        self.len = 0;
    }

    /// The block and lane of a new entry.
    fn push(&mut self) -> (&mut B, usize) {
        let lane = self.len % LANES;
        if lane == 0 {
            self.blocks.push(B::default());
        }
        self.len += 1;
        (self.blocks.last_mut().expect("a block was just pushed"), lane)
    }

    fn pad(&mut self) {
        let filled = self.len % LANES;
        if let (Some(b), true) = (self.blocks.last_mut(), filled != 0) {
            for lane in filled..LANES {
                b.copy_massless(filled - 1, lane);
            }
        }
    }
}

/// A group's interaction lists, gathered into blocks so that every particle of the group sums
/// them in tight loops the compiler vectorises: the accepted cells' multipoles, the particles
/// of leaves far enough that every pair is Newtonian, and the particles of the near leaves,
/// among which the pairs within 2 h_ab take the softened law.
#[derive(Default)]
struct Lists {
    cells: Blocks<CellBlock>,
    far: Blocks<BodyBlock>,
    near: Blocks<BodyBlock>,
}

impl Lists {
    fn clear(&mut self) {
        self.cells.clear();
        self.far.clear();
        self.near.clear();
    }

    /// Adds cell `m`, whose particles lie within `reach` of its centre of mass. A quadrupole
    /// component below 1e-7 M reach² changes the field by less than single precision resolves
    /// against the monopole and is dropped: the residue of a symmetric cell (~1e-16 of its
    /// scale) would otherwise be a subnormal number, which costs the processor ~100× a
    /// normal one.
    fn push_cell(&mut self, frame: &Frame, m: &Multipole, reach: f64) {
        let negligible = 1e-7 * m.mass * reach * reach;
        let quad_unit = frame.inv_mass * frame.inv_length * frame.inv_length;
        let x = frame.offset(&m.com);
        let (b, l) = self.cells.push();
        for (lanes, xk) in b.x.iter_mut().zip(x) {
            lanes[l] = xk;
        }
        b.mass[l] = (m.mass * frame.inv_mass) as f32;
        for (lanes, q) in b.quad.iter_mut().zip(m.quad) {
            lanes[l] = if q.abs() < negligible { 0.0 } else { (q * quad_unit) as f32 };
        }
    }

    fn push_body(list: &mut Blocks<BodyBlock>, frame: &Frame, body: &[f64; 5]) {
        let x = frame.offset(body);
        let (b, l) = list.push();
        for (lanes, xk) in b.x.iter_mut().zip(x) {
            lanes[l] = xk;
        }
        b.mass[l] = (body[3] * frame.inv_mass) as f32;
        b.h[l] = (body[4] * frame.inv_length) as f32;
    }

    fn pad(&mut self) {
        self.cells.pad();
        self.far.pad();
        self.near.pad();
    }
}

struct Builder<'a> {
    src: &'a Sources<'a>,
    order: Vec<u32>,
    scratch: Vec<u32>,
    nodes: Vec<Node>,
    multipoles: Vec<Multipole>,
    /// b_max and h_max of each cell, to combine into the parent's.
    b_max: Vec<f64>,
    h_max: Vec<f64>,
    inv_theta: f64,
    leaf_size: usize,
}

impl Octree {
    /// Builds the tree over `src` for opening angle `opening_angle` (θ ≥ 0; 0 opens every
    /// cell) and at most `leaf_size` particles per leaf (at least 1).
    pub fn build(src: &Sources, opening_angle: f64, leaf_size: usize) -> Self {
        let n = src.len();
        let mut b = Builder {
            src,
            order: (0..n as u32).collect(),
            scratch: vec![0; n],
            nodes: Vec::new(),
            multipoles: Vec::new(),
            b_max: Vec::new(),
            h_max: Vec::new(),
            inv_theta: if opening_angle > 0.0 { 1.0 / opening_angle } else { f64::INFINITY },
            leaf_size: leaf_size.max(1),
        };
        if n > 0 {
            let mut lo = src.pos[0];
            let mut hi = src.pos[0];
            for x in src.pos {
                lo = lo.inf(x);
                hi = hi.sup(x);
            }
            let centre = (lo + hi) * 0.5;
            let half = 0.5 * (hi - lo).max();
            b.cell(0, n, centre.into(), half, 0);
        }
        let bodies = b
            .order
            .iter()
            .map(|&i| {
                let i = i as usize;
                let x = src.pos[i];
                [x.x, x.y, x.z, src.mass[i], src.h[i]]
            })
            .collect();
        let total = b.multipoles.first().map_or(0.0, |m| m.mass);
        let mass_unit = if total > 0.0 && total.is_finite() { total } else { 1.0 };
        Self { nodes: b.nodes, multipoles: b.multipoles, bodies, order: b.order, mass_unit }
    }

    /// Number of cells.
    pub fn cells(&self) -> usize {
        self.nodes.len()
    }

    /// The field at position `x` of a particle with smoothing length `h` that is itself one
    /// of the tree's particles (its own mass then adds its self term p(0)/h to Φ): a group of
    /// one.
    pub fn field_at(&self, kernel: Kernel, gravitational_constant: f64, x: Vector3<f64>, h: f64) -> Field {
        let target = [x.x, x.y, x.z, 0.0, h];
        let mut out = [Field::default()];
        self.group_field::<true>(&mut Lists::default(), kernel, gravitational_constant, &[target], &mut out);
        out[0]
    }

    /// The field at every particle the tree was built over, by particle index, in parallel
    /// over groups: the largest cells of at most [`GROUP_SIZE`] particles, each walked once
    /// for all its particles (Barnes 1990). Each particle's sum is over its group's lists in
    /// their fixed order, so the order of the groups' work changes no result.
    pub fn field(&self, kernel: Kernel, gravitational_constant: f64) -> Vec<Field> {
        self.fields::<true>(kernel, gravitational_constant)
    }

    /// The acceleration at every particle, as [`Octree::field`] gives it (the same bits),
    /// without summing the potential: what a step needs (the potential is only read for the
    /// energy, by [`Octree::field`]).
    pub fn accelerations(&self, kernel: Kernel, gravitational_constant: f64) -> Vec<Vector3<f64>> {
        self.fields::<false>(kernel, gravitational_constant).into_iter().map(|f| f.acceleration).collect()
    }

    /// [`Octree::field`], with the potential summed only if `POTENTIAL` (zero otherwise).
    fn fields<const POTENTIAL: bool>(&self, kernel: Kernel, gravitational_constant: f64) -> Vec<Field> {
        let mut groups = Vec::new();
        let mut i = 0;
        while i < self.nodes.len() {
            let c = &self.nodes[i];
            if c.end - c.start <= GROUP_SIZE || c.leaf {
                groups.push((c.start as usize, c.end as usize));
                i = c.next as usize;
            } else {
                i += 1;
            }
        }
        let per_group: Vec<Vec<Field>> = groups
            .par_iter()
            .map_init(Lists::default, |lists, &(start, end)| {
                let mut out = vec![Field::default(); end - start];
                self.group_field::<POTENTIAL>(
                    lists,
                    kernel,
                    gravitational_constant,
                    &self.bodies[start..end],
                    &mut out,
                );
                out
            })
            .collect();
        let mut out = vec![Field::default(); self.bodies.len()];
        for (f, &i) in per_group.into_iter().flatten().zip(&self.order) {
            out[i as usize] = f;
        }
        out
    }

    /// Walks the tree once for the group `targets` (x, y, z, -, h each), into `lists`, and
    /// sums the lists for each target into `out`.
    ///
    /// A cell is judged at the point of the group's bounding box closest to its centre of
    /// mass: it is one multipole for the whole group when that distance passes both tests of
    /// the module doc (with the group's largest h), and then it passes them for every
    /// particle of the group. A leaf that is not taken whole is Newtonian pair by pair when
    /// that distance is at least its reach plus the group's largest h, and near otherwise.
    fn group_field<const POTENTIAL: bool>(
        &self,
        lists: &mut Lists,
        kernel: Kernel,
        gravitational_constant: f64,
        targets: &[[f64; 5]],
        out: &mut [Field],
    ) {
        let (mut lo, mut hi, mut h_max) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3], 0.0f64);
        for t in targets {
            for k in 0..3 {
                lo[k] = lo[k].min(t[k]);
                hi[k] = hi[k].max(t[k]);
            }
            h_max = h_max.max(t[4]);
        }
        let centre: [f64; 3] = std::array::from_fn(|k| 0.5 * (lo[k] + hi[k]));
        let half_diagonal = (0..3).map(|k| (hi[k] - centre[k]).powi(2)).sum::<f64>().sqrt();
        let length = if half_diagonal + h_max > 0.0 { half_diagonal + h_max } else { 1.0 };
        let frame =
            Frame { centre, inv_length: 1.0 / length, mass: self.mass_unit, inv_mass: 1.0 / self.mass_unit };
        lists.clear();
        let n = self.nodes.len();
        let mut i = 0;
        while i < n {
            let c = &self.nodes[i];
            let mut r2 = 0.0;
            for k in 0..3 {
                let d = (lo[k] - c.com[k]).max(c.com[k] - hi[k]).max(0.0);
                r2 += d * d;
            }
            let reach = c.reach + h_max;
            let newtonian = r2 >= reach * reach;
            if newtonian && r2 > c.r_crit2 {
                lists.push_cell(&frame, &self.multipoles[i], c.reach);
                i = c.next as usize;
            } else if c.leaf {
                let list = if newtonian { &mut lists.far } else { &mut lists.near };
                for b in &self.bodies[c.start as usize..c.end as usize] {
                    Lists::push_body(list, &frame, b);
                }
                i = c.next as usize;
            } else {
                i += 1;
            }
        }
        lists.pad();
        #[cfg(target_arch = "x86_64")]
        let avx2 = std::is_x86_feature_detected!("avx2");
        #[cfg(not(target_arch = "x86_64"))]
        let avx2 = false;
        let acc_unit = gravitational_constant * frame.mass * frame.inv_length * frame.inv_length;
        let pot_unit = gravitational_constant * frame.mass * frame.inv_length;
        for (t, f) in targets.iter().zip(out.iter_mut()) {
            let x = frame.offset(t);
            let h = (t[4] * frame.inv_length) as f32;
            let (acc, pot) = match avx2 {
                #[cfg(target_arch = "x86_64")]
                // SAFETY: `avx2` is true only where the machine has AVX2.
                true => unsafe { list_sums_avx2::<POTENTIAL>(kernel, lists, &x, h) },
                _ => list_sums::<POTENTIAL>(kernel, lists, &x, h),
            };
            *f = Field { acceleration: acc * acc_unit, potential: pot * pot_unit };
        }
    }
}

/// A target's field from its group's lists (the group's [`Frame`] and units, G = 1), in the
/// fixed order cells, far particles, near particles; the potential is summed only if
/// `POTENTIAL` (it is zero otherwise, and the acceleration the same bits either way).
#[inline(always)]
fn list_sums<const POTENTIAL: bool>(
    kernel: Kernel,
    lists: &Lists,
    x: &[f32; 3],
    h: f32,
) -> (Vector3<f64>, f64) {
    list_sums_with::<POTENTIAL>(kernel, lists, x, h, newton_sum::<POTENTIAL>)
}

/// [`list_sums`] with the far particles summed by `newton`.
#[inline(always)]
fn list_sums_with<const POTENTIAL: bool>(
    kernel: Kernel,
    lists: &Lists,
    x: &[f32; 3],
    h: f32,
    newton: impl Fn(&[BodyBlock], &[f32; 3]) -> (Vector3<f64>, f64),
) -> (Vector3<f64>, f64) {
    let (acc_c, pot_c) = cell_sum::<POTENTIAL>(&lists.cells.blocks, x);
    let (acc_f, pot_f) = newton(&lists.far.blocks, x);
    let (acc_n, pot_n) = near_sum_for::<POTENTIAL>(kernel, &lists.near.blocks, x, h);
    (acc_c + acc_f + acc_n, pot_c + pot_f + pot_n)
}

/// [`list_sums`] compiled with AVX2, where a block's eight lanes are one register; the lane
/// arithmetic is IEEE-754 per lane, so the bits are those of [`list_sums`].
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn list_sums_avx2<const POTENTIAL: bool>(
    kernel: Kernel,
    lists: &Lists,
    x: &[f32; 3],
    h: f32,
) -> (Vector3<f64>, f64) {
    // SAFETY: this function only runs where the machine has AVX2.
    list_sums_with::<POTENTIAL>(kernel, lists, x, h, |b, t| unsafe { newton_sum_avx2::<POTENTIAL>(b, t) })
}

// The AVX2 Newton sum takes a block as one 256-bit register of f32.
const _: () = assert!(LANES == 8);

/// [`newton_sum`] written with AVX2 instructions, one block per register: the compiler keeps
/// that loop scalar (its cost model prices the vector square root and division above eight
/// scalar ones), at a quarter of the speed. Each instruction is the IEEE-754 operation of
/// [`newton_sum`]'s expression in the same order, so the bits are its bits.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn newton_sum_avx2<const POTENTIAL: bool>(bodies: &[BodyBlock], t: &[f32; 3]) -> (Vector3<f64>, f64) {
    use std::arch::x86_64::*;
    let [tx, ty, tz] = t.map(|v| _mm256_set1_ps(v));
    let one = _mm256_set1_ps(1.0);
    let (mut ax, mut ay, mut az, mut p) =
        (_mm256_setzero_ps(), _mm256_setzero_ps(), _mm256_setzero_ps(), _mm256_setzero_ps());
    for b in bodies {
        // SAFETY: each lane array is eight f32, what an unaligned 256-bit load reads.
        let (bx, by, bz, m) = unsafe {
            (
                _mm256_loadu_ps(b.x[0].as_ptr()),
                _mm256_loadu_ps(b.x[1].as_ptr()),
                _mm256_loadu_ps(b.x[2].as_ptr()),
                _mm256_loadu_ps(b.mass.as_ptr()),
            )
        };
        let (dx, dy, dz) = (_mm256_sub_ps(tx, bx), _mm256_sub_ps(ty, by), _mm256_sub_ps(tz, bz));
        let r2 =
            _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(dx, dx), _mm256_mul_ps(dy, dy)), _mm256_mul_ps(dz, dz));
        let inv_r = _mm256_div_ps(one, _mm256_sqrt_ps(r2));
        let m_inv_r = _mm256_mul_ps(m, inv_r);
        let m_inv_r3 = _mm256_mul_ps(_mm256_mul_ps(m_inv_r, inv_r), inv_r);
        if POTENTIAL {
            p = _mm256_sub_ps(p, m_inv_r);
        }
        ax = _mm256_sub_ps(ax, _mm256_mul_ps(dx, m_inv_r3));
        ay = _mm256_sub_ps(ay, _mm256_mul_ps(dy, m_inv_r3));
        az = _mm256_sub_ps(az, _mm256_mul_ps(dz, m_inv_r3));
    }
    let lanes = |v: __m256| {
        let mut out = [0.0f32; LANES];
        // SAFETY: `out` is eight f32, what an unaligned 256-bit store writes.
        unsafe { _mm256_storeu_ps(out.as_mut_ptr(), v) };
        out
    };
    (
        Vector3::new(lane_total(&lanes(ax)), lane_total(&lanes(ay)), lane_total(&lanes(az))),
        lane_total(&lanes(p)),
    )
}

/// Adds the lanes of a sum in lane order, in double precision.
#[inline(always)]
fn lane_total(lanes: &[f32; LANES]) -> f64 {
    lanes.iter().fold(0.0, |s, &v| s + f64::from(v))
}

/// The multipole field of `cells` at offset `t` (the group's [`Frame`] and units, G = 1):
///   Φ = −[M/r + dᵀQd/(2r⁵)],   a = −[M d/r³ − Q d/r⁵ + (5/2) (dᵀQd) d/r⁷].
#[inline(always)]
fn cell_sum<const POTENTIAL: bool>(cells: &[CellBlock], t: &[f32; 3]) -> (Vector3<f64>, f64) {
    let (mut ax, mut ay, mut az, mut p) =
        ([0.0f32; LANES], [0.0f32; LANES], [0.0f32; LANES], [0.0f32; LANES]);
    for b in cells {
        let q = &b.quad;
        for l in 0..LANES {
            let (dx, dy, dz) = (t[0] - b.x[0][l], t[1] - b.x[1][l], t[2] - b.x[2][l]);
            let r2 = dx * dx + dy * dy + dz * dz;
            let inv_r = 1.0 / r2.sqrt();
            let inv_r2 = inv_r * inv_r;
            let inv_r3 = inv_r * inv_r2;
            let inv_r5 = inv_r3 * inv_r2;
            let qx = q[0][l] * dx + q[3][l] * dy + q[4][l] * dz;
            let qy = q[3][l] * dx + q[1][l] * dy + q[5][l] * dz;
            let qz = q[4][l] * dx + q[5][l] * dy + q[2][l] * dz;
            let dqd = dx * qx + dy * qy + dz * qz;
            let m = b.mass[l];
            if POTENTIAL {
                p[l] -= m * inv_r + 0.5 * dqd * inv_r5;
            }
            let radial = m * inv_r3 + 2.5 * dqd * inv_r5 * inv_r2;
            ax[l] += qx * inv_r5 - dx * radial;
            ay[l] += qy * inv_r5 - dy * radial;
            az[l] += qz * inv_r5 - dz * radial;
        }
    }
    (Vector3::new(lane_total(&ax), lane_total(&ay), lane_total(&az)), lane_total(&p))
}

/// Newton's field of the particles `bodies` at offset `t` (the group's [`Frame`] and
/// units, G = 1).
#[inline(always)]
fn newton_sum<const POTENTIAL: bool>(bodies: &[BodyBlock], t: &[f32; 3]) -> (Vector3<f64>, f64) {
    let (mut ax, mut ay, mut az, mut p) =
        ([0.0f32; LANES], [0.0f32; LANES], [0.0f32; LANES], [0.0f32; LANES]);
    for b in bodies {
        for l in 0..LANES {
            let (dx, dy, dz) = (t[0] - b.x[0][l], t[1] - b.x[1][l], t[2] - b.x[2][l]);
            let inv_r = 1.0 / (dx * dx + dy * dy + dz * dz).sqrt();
            let m_inv_r = b.mass[l] * inv_r;
            let m_inv_r3 = m_inv_r * inv_r * inv_r;
            if POTENTIAL {
                p[l] -= m_inv_r;
            }
            ax[l] -= dx * m_inv_r3;
            ay[l] -= dy * m_inv_r3;
            az[l] -= dz * m_inv_r3;
        }
    }
    (Vector3::new(lane_total(&ax), lane_total(&ay), lane_total(&az)), lane_total(&p))
}

/// The field of the particles `near` at offset `t` of a target with smoothing length `h` (the
/// group's [`Frame`] and units, G = 1): Newton's beyond 2 h_ab = h + h_b, the softened law of
/// `kernel` within it (the target itself included, for its self term). Every lane computes
/// both and keeps one, so the loop has no branch and vectorises.
#[inline(always)]
fn near_sum<const POTENTIAL: bool>(
    kernel: Kernel,
    near: &[BodyBlock],
    t: &[f32; 3],
    h: f32,
) -> (Vector3<f64>, f64) {
    let (mut ax, mut ay, mut az, mut p) =
        ([0.0f32; LANES], [0.0f32; LANES], [0.0f32; LANES], [0.0f32; LANES]);
    for b in near {
        for l in 0..LANES {
            let (dx, dy, dz) = (t[0] - b.x[0][l], t[1] - b.x[1][l], t[2] - b.x[2][l]);
            let r2 = dx * dx + dy * dy + dz * dz;
            let r = r2.sqrt();
            let inv_r = 1.0 / r;
            let m = b.mass[l];
            let support = h + b.h[l];
            let inv_h = 2.0 / support;
            let q = r * inv_h;
            let softened_force = m * price_monaghan2007::force_shape_f32(kernel, q) * inv_h * inv_h;
            let (radial, potential) = if r2 < support * support {
                let radial = if r > 0.0 { softened_force * inv_r } else { 0.0 };
                (radial, m * price_monaghan2007::potential_shape_f32(kernel, q) * inv_h)
            } else {
                let m_inv_r = m * inv_r;
                (m_inv_r * inv_r * inv_r, -m_inv_r)
            };
            if POTENTIAL {
                p[l] += potential;
            }
            ax[l] -= dx * radial;
            ay[l] -= dy * radial;
            az[l] -= dz * radial;
        }
    }
    (Vector3::new(lane_total(&ax), lane_total(&ay), lane_total(&az)), lane_total(&p))
}

/// [`near_sum`] with the kernel fixed at compile time, so that its shapes' `match` folds away
/// inside the lane loop.
#[inline(always)]
fn near_sum_for<const POTENTIAL: bool>(
    kernel: Kernel,
    near: &[BodyBlock],
    t: &[f32; 3],
    h: f32,
) -> (Vector3<f64>, f64) {
    match kernel {
        Kernel::CubicSpline => near_sum::<POTENTIAL>(Kernel::CubicSpline, near, t, h),
        Kernel::WendlandC2 => near_sum::<POTENTIAL>(Kernel::WendlandC2, near, t, h),
    }
}

/// The traceless quadrupole m (3 d dᵀ − |d|² I) of a mass m at offset d.
#[inline]
fn point_quadrupole(m: f64, d: &[f64; 3]) -> [f64; 6] {
    let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    [
        m * (3.0 * d[0] * d[0] - r2),
        m * (3.0 * d[1] * d[1] - r2),
        m * (3.0 * d[2] * d[2] - r2),
        m * 3.0 * d[0] * d[1],
        m * 3.0 * d[0] * d[2],
        m * 3.0 * d[1] * d[2],
    ]
}

impl Builder<'_> {
    /// Appends the cell over `order[start..end]` (inside the cube `centre` ± `half`) and its
    /// subtree; returns its index.
    fn cell(&mut self, start: usize, end: usize, centre: [f64; 3], half: f64, depth: u32) -> usize {
        let index = self.nodes.len();
        self.nodes.push(Node {
            com: [0.0; 3],
            r_crit2: 0.0,
            reach: 0.0,
            next: 0,
            start: start as u32,
            end: end as u32,
            leaf: true,
        });
        self.multipoles.push(Multipole { com: [0.0; 3], mass: 0.0, quad: [0.0; 6] });
        self.b_max.push(0.0);
        self.h_max.push(0.0);
        let split = end - start > self.leaf_size && depth < MAX_DEPTH && half > 0.0;
        let mut parts: Vec<Part> = Vec::new();
        if split {
            let octant = |i: u32| -> usize {
                let x = &self.src.pos[i as usize];
                (0..3).map(|k| ((x[k] >= centre[k]) as usize) << k).sum()
            };
            let mut count = [0usize; 8];
            for &i in &self.order[start..end] {
                count[octant(i)] += 1;
            }
            let mut offset = [0usize; 8];
            let mut at = start;
            for o in 0..8 {
                offset[o] = at;
                at += count[o];
            }
            let mut fill = offset;
            for k in start..end {
                let i = self.order[k];
                let o = octant(i);
                self.scratch[fill[o]] = i;
                fill[o] += 1;
            }
            self.order[start..end].copy_from_slice(&self.scratch[start..end]);
            for o in 0..8 {
                if count[o] == 0 {
                    continue;
                }
                let q = 0.5 * half;
                let child_centre: [f64; 3] =
                    std::array::from_fn(|k| centre[k] + if (o >> k) & 1 == 1 { q } else { -q });
                let c = self.cell(offset[o], offset[o] + count[o], child_centre, q, depth + 1);
                let m = &self.multipoles[c];
                parts.push(Part {
                    mass: m.mass,
                    com: m.com,
                    quad: m.quad,
                    b_max: self.b_max[c],
                    h_max: self.h_max[c],
                });
            }
        } else {
            for &i in &self.order[start..end] {
                let i = i as usize;
                let (mass, com, h_max) = (self.src.mass[i], self.src.pos[i].into(), self.src.h[i]);
                parts.push(Part { mass, com, quad: [0.0; 6], b_max: 0.0, h_max });
            }
        }
        let mass: f64 = parts.iter().map(|p| p.mass).sum();
        let mut com = [0.0; 3];
        for p in &parts {
            for (c, x) in com.iter_mut().zip(p.com) {
                *c += p.mass * x;
            }
        }
        for c in com.iter_mut() {
            *c /= mass;
        }
        let (mut quad, mut b_max, mut h_max) = ([0.0; 6], 0.0f64, 0.0f64);
        for p in &parts {
            let d = [p.com[0] - com[0], p.com[1] - com[1], p.com[2] - com[2]];
            let shift = point_quadrupole(p.mass, &d);
            for k in 0..6 {
                quad[k] += p.quad[k] + shift[k];
            }
            b_max = b_max.max((d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt() + p.b_max);
            h_max = h_max.max(p.h_max);
        }
        let delta =
            ((com[0] - centre[0]).powi(2) + (com[1] - centre[1]).powi(2) + (com[2] - centre[2]).powi(2))
                .sqrt();
        let r_crit = 2.0 * half * self.inv_theta + delta;
        self.multipoles[index] = Multipole { com, mass, quad };
        self.b_max[index] = b_max;
        self.h_max[index] = h_max;
        let next = self.nodes.len() as u32;
        let node = &mut self.nodes[index];
        node.com = com;
        node.r_crit2 = if r_crit.is_finite() { r_crit * r_crit } else { f64::INFINITY };
        node.reach = b_max + h_max;
        node.next = next;
        node.leaf = !split;
        index
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// Seen from a distance d, a cluster of size s taken as one cell is in error by the first
    /// term the expansion leaves out: with the quadrupole kept, the octupole, of relative size
    /// (s/d)³, so doubling d divides the error by 8 (by 4 with a monopole only, and not at all
    /// with a wrong quadrupole). The bounds [6.5, 9.5] leave room for the next order, a
    /// relative (s/d) ≈ 0.1 correction at d = 10 s. Compared at d = 10 s and 20 s, where the
    /// error (~5e-4, ~6e-5) is far above the rounding of the single-precision sums (~1e-7);
    /// at 40 s (~1e-6) that rounding would be a tenth of it.
    #[test]
    fn one_cell_error_falls_as_the_cube_of_the_distance() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
        let pos: Vec<Vector3<f64>> =
            (0..50).map(|_| Vector3::from_fn(|_, _| rng.gen_range(0.0..1.0))).collect();
        let mass: Vec<f64> = (0..50).map(|_| rng.gen_range(0.5..2.0)).collect();
        let h = vec![1e-3; 50];
        let src = Sources { pos: &pos, mass: &mass, h: &h };
        // One leaf holds all 50 particles: the walk takes the root as one multipole.
        let tree = Octree::build(&src, 1.0, 64);
        assert_eq!(tree.cells(), 1);
        let direction = Vector3::new(0.48, -0.6, 0.64);
        let error = |d: f64| {
            let x = Vector3::repeat(0.5) + direction * d;
            let t = tree.field_at(Kernel::CubicSpline, 1.0, x, 1e-3);
            let mut exact = Vector3::zeros();
            for b in 0..50 {
                let x_ab = x - pos[b];
                exact -= x_ab * (mass[b] / x_ab.norm().powi(3));
            }
            (t.acceleration - exact).norm() / exact.norm()
        };
        let ratio = error(10.0) / error(20.0);
        assert!((6.5..9.5).contains(&ratio), "error ratio {ratio}");
    }

    /// The AVX2 build of the list sums gives the bits of the baseline build: every cell,
    /// far particle and near particle of a random set, for targets inside and around it.
    #[test]
    fn list_sums_are_the_same_bits_on_every_instruction_set() {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") {
            let mut rng = rand_pcg::Pcg64::seed_from_u64(9);
            let n = 300;
            let pos: Vec<Vector3<f64>> =
                (0..n).map(|_| Vector3::from_fn(|_, _| rng.gen_range(-1.0..1.0))).collect();
            let mass: Vec<f64> = (0..n).map(|_| rng.gen_range(0.5..2.0)).collect();
            let h: Vec<f64> = (0..n).map(|_| rng.gen_range(0.05..0.3)).collect();
            let tree = Octree::build(&Sources { pos: &pos, mass: &mass, h: &h }, 0.5, 8);
            let frame =
                Frame { centre: [0.1, -0.2, 0.3], inv_length: 0.7, mass: 300.0, inv_mass: 1.0 / 300.0 };
            let mut lists = Lists::default();
            for (node, m) in tree.nodes.iter().zip(&tree.multipoles) {
                lists.push_cell(&frame, m, node.reach);
            }
            for b in &tree.bodies {
                Lists::push_body(&mut lists.far, &frame, b);
                Lists::push_body(&mut lists.near, &frame, b);
            }
            lists.pad();
            for kernel in [Kernel::CubicSpline, Kernel::WendlandC2] {
                for t in tree.bodies.iter().step_by(7) {
                    let x = frame.offset(t);
                    let h = (t[4] * frame.inv_length) as f32;
                    let base = list_sums::<true>(kernel, &lists, &x, h);
                    // SAFETY: the machine has AVX2 (checked above).
                    let avx2 = unsafe { list_sums_avx2::<true>(kernel, &lists, &x, h) };
                    // SAFETY: as above.
                    let without = unsafe { list_sums_avx2::<false>(kernel, &lists, &x, h) };
                    let base_without = list_sums::<false>(kernel, &lists, &x, h);
                    assert_eq!(base.1.to_bits(), avx2.1.to_bits());
                    assert_eq!((without.1, base_without.1), (0.0, 0.0));
                    for k in 0..3 {
                        assert_eq!(base.0[k].to_bits(), avx2.0[k].to_bits());
                        assert_eq!(base.0[k].to_bits(), without.0[k].to_bits());
                        assert_eq!(base.0[k].to_bits(), base_without.0[k].to_bits());
                    }
                }
            }
        }
    }
}
