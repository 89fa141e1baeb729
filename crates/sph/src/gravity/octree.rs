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
//! Each particle walks the tree on its own (a gather), in two phases: the walk, all branches,
//! lists the accepted cells and the leaves to sum; the sums then run over those lists in
//! tight loops. The lists are in walk order, so the sum order is fixed by the tree alone.
//!
//! The quadrupole costs ~20 flops per cell and cuts the rms force error against the
//! monopole alone by a factor 4 at θ = 0.5 and 7 at θ = 0.3 (measured on the clustered set of
//! `tests/gravity.rs`); the error left is the octupole's, of relative size ~(s/r)³.

use super::{add_pair, Field, Sources};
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

/// A particle's interaction lists: accepted cells, and leaves summed pair by pair.
#[derive(Default)]
struct Lists {
    cells: Vec<u32>,
    leaves: Vec<u32>,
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
        Self { nodes: b.nodes, multipoles: b.multipoles, bodies, order: b.order }
    }

    /// Number of cells.
    pub fn cells(&self) -> usize {
        self.nodes.len()
    }

    /// The field at position `x` of a particle with smoothing length `h` that is itself one
    /// of the tree's particles (its own mass then adds its self term p(0)/h to Φ).
    pub fn field_at(&self, kernel: Kernel, gravitational_constant: f64, x: Vector3<f64>, h: f64) -> Field {
        self.field_with(&mut Lists::default(), kernel, gravitational_constant, x, h)
    }

    /// The field at every particle the tree was built over, by particle index, in parallel.
    /// Particles are walked in tree order, so that neighbouring walks share cells in cache;
    /// each particle's sum is its own, so the order of the walks changes no result.
    pub fn field(&self, kernel: Kernel, gravitational_constant: f64) -> Vec<Field> {
        let in_tree_order: Vec<Field> = self
            .bodies
            .par_iter()
            .map_init(Lists::default, |lists, b| {
                self.field_with(lists, kernel, gravitational_constant, Vector3::new(b[0], b[1], b[2]), b[4])
            })
            .collect();
        let mut out = vec![Field::default(); in_tree_order.len()];
        for (f, &i) in in_tree_order.into_iter().zip(&self.order) {
            out[i as usize] = f;
        }
        out
    }

    /// Walks the tree for (x, h) into `lists`, then sums the lists.
    fn field_with(
        &self,
        lists: &mut Lists,
        kernel: Kernel,
        gravitational_constant: f64,
        x: Vector3<f64>,
        h: f64,
    ) -> Field {
        lists.cells.clear();
        lists.leaves.clear();
        let n = self.nodes.len();
        let mut i = 0;
        while i < n {
            let c = &self.nodes[i];
            let (dx, dy, dz) = (x.x - c.com[0], x.y - c.com[1], x.z - c.com[2]);
            let r2 = dx * dx + dy * dy + dz * dz;
            let reach = c.reach + h;
            if r2 > c.r_crit2 && r2 >= reach * reach {
                lists.cells.push(i as u32);
                i = c.next as usize;
            } else if c.leaf {
                lists.leaves.push(i as u32);
                i = c.next as usize;
            } else {
                i += 1;
            }
        }
        let mut acc = Vector3::zeros();
        let mut pot = 0.0;
        for &c in &lists.cells {
            let m = &self.multipoles[c as usize];
            let d = Vector3::new(x.x - m.com[0], x.y - m.com[1], x.z - m.com[2]);
            let r2 = d.norm_squared();
            let inv_r = 1.0 / r2.sqrt();
            let inv_r2 = inv_r * inv_r;
            let inv_r3 = inv_r * inv_r2;
            let inv_r5 = inv_r3 * inv_r2;
            let q = &m.quad;
            let qd = Vector3::new(
                q[0] * d.x + q[3] * d.y + q[4] * d.z,
                q[3] * d.x + q[1] * d.y + q[5] * d.z,
                q[4] * d.x + q[5] * d.y + q[2] * d.z,
            );
            let dqd = d.dot(&qd);
            pot -= m.mass * inv_r + 0.5 * dqd * inv_r5;
            acc += qd * inv_r5 - d * (m.mass * inv_r3 + 2.5 * dqd * inv_r5 * inv_r2);
        }
        for &l in &lists.leaves {
            let c = &self.nodes[l as usize];
            for body in &self.bodies[c.start as usize..c.end as usize] {
                let x_ab = Vector3::new(x.x - body[0], x.y - body[1], x.z - body[2]);
                add_pair(
                    kernel,
                    &x_ab,
                    x_ab.norm_squared(),
                    body[3],
                    0.5 * (h + body[4]),
                    &mut acc,
                    &mut pot,
                );
            }
        }
        Field { acceleration: acc * gravitational_constant, potential: pot * gravitational_constant }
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
    /// relative (s/d) ≈ 0.1 correction at d = 10 s.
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
        for d in [10.0, 20.0] {
            let ratio = error(d) / error(2.0 * d);
            assert!((6.5..9.5).contains(&ratio), "d = {d}: error ratio {ratio}");
        }
    }
}
