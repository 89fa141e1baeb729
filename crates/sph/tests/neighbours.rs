//! The cell-list neighbour search equals brute force under the pair rule of docs/physics.md
//! (r_ab < 2 h_ab, h_ab = (h_a + h_b)/2), for random particles with varied h, with and
//! without periodic boundaries. Equality is exact: both apply the same rule to the same
//! floating-point separations.

use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use sph::domain::{Domain, Periodic};
use sph::neighbours::{brute_force, neighbour_list};

fn random_set(n: usize, side: f64, h0: f64, seed: u64) -> (Vec<Vector3<f64>>, Vec<f64>) {
    let mut rng = Pcg64::seed_from_u64(seed);
    let pos =
        (0..n).map(|_| Vector3::new(rng.gen::<f64>(), rng.gen::<f64>(), rng.gen::<f64>()) * side).collect();
    let h = (0..n).map(|_| h0 * rng.gen_range(0.5..1.5)).collect();
    (pos, h)
}

fn assert_same(pos: &[Vector3<f64>], h: &[f64], domain: &Domain) -> usize {
    let fast = neighbour_list(pos, h, domain).unwrap();
    let slow = brute_force(pos, h, domain);
    for a in 0..pos.len() {
        assert_eq!(
            fast.neighbours(a).collect::<Vec<_>>(),
            slow.neighbours(a).collect::<Vec<_>>(),
            "particle {a}"
        );
    }
    fast.entries()
}

#[test]
fn open_boundaries_equal_brute_force() {
    let (pos, h) = random_set(3000, 1.0, 0.07, 1);
    let pairs = assert_same(&pos, &h, &Domain::open());
    assert!(pairs > 3000 * 10, "the test must exercise many pairs, got {pairs}");
}

#[test]
fn clustered_particles_far_apart_equal_brute_force() {
    let (mut pos, h) = random_set(1000, 0.2, 0.01, 2);
    for x in pos.iter_mut().skip(500) {
        *x += Vector3::new(1e3, -2e3, 5e2);
    }
    assert_same(&pos, &h, &Domain::open());
}

#[test]
fn periodic_boundaries_equal_brute_force() {
    let side = 1.0;
    let p = Some(Periodic { lo: 0.0, hi: side });
    for periodic in [[p, p, p], [None, p, p], [p, None, None]] {
        let (pos, h) = random_set(2500, side, 0.05, 3);
        let domain = Domain { periodic };
        let pairs = assert_same(&pos, &h, &domain);
        assert!(pairs > 2500 * 10);
    }
}

/// A periodic box only 2–3 supports long has fewer than three cells along that axis; the
/// search must then visit each cell once, not twice.
#[test]
fn narrow_periodic_box_equals_brute_force() {
    let (pos, h) = random_set(800, 0.25, 0.02, 4);
    let p = Some(Periodic { lo: 0.0, hi: 0.25 });
    let domain = Domain { periodic: [None, p, p] };
    assert_same(&pos, &h, &domain);
}

#[test]
fn too_small_periodic_box_is_refused() {
    let (pos, h) = random_set(100, 0.1, 0.05, 5);
    let p = Some(Periodic { lo: 0.0, hi: 0.1 });
    assert!(neighbour_list(&pos, &h, &Domain { periodic: [p, None, None] }).is_err());
}

/// A few particles with h far above the rest (the seed's one-particle bullet: h = its
/// radius, 3× the target's h at T1's resolution) are set aside as wide particles: the
/// cells keep the size the others need, and the pair set is still brute force's, for wide
/// partners inside and outside the scanned cells, open and periodic, and for wide pairs.
#[test]
fn a_few_wide_particles_keep_the_cells_small_and_equal_brute_force() {
    use sph::neighbours::CellGrid;
    let side = 1.0;
    let p = Some(Periodic { lo: 0.0, hi: side });
    for periodic in [[None, None, None], [p, p, p], [None, p, p]] {
        let domain = Domain { periodic };
        let (mut pos, mut h) = random_set(3000, side, 0.03, 6);
        // Five wide particles, h 3–6× the others, two of them close enough to pair.
        for (k, (x, f)) in [
            (Vector3::new(0.5, 0.5, 0.5), 3.0),
            (Vector3::new(0.55, 0.5, 0.52), 6.0),
            (Vector3::new(0.02, 0.97, 0.5), 4.0),
            (Vector3::new(0.9, 0.1, 0.05), 3.5),
            (Vector3::new(0.3, 0.7, 0.99), 5.0),
        ]
        .into_iter()
        .enumerate()
        {
            pos[100 * k] = x;
            h[100 * k] = 0.03 * f;
        }
        let h_max = h.iter().cloned().fold(0.0, f64::max);
        let grid = CellGrid::new(&pos, &h, &domain).unwrap();
        // Cells sized by the non-wide particles (h ≤ 1.5 × 0.03), not by h_max = 0.18.
        assert!(grid.cell_size().iter().all(|&c| c < 0.5 * 2.0 * h_max), "{:?}", grid.cell_size());
        let pairs = assert_same(&pos, &h, &domain);
        assert!(pairs > 3000);
        // The wide particles have partners beyond the 27 cells around them (farther than two
        // cell edges), so the wide path is exercised.
        let list = neighbour_list(&pos, &h, &domain).unwrap();
        let edge = grid.cell_size().iter().cloned().fold(0.0, f64::max);
        let far = list
            .neighbours(100)
            .filter(|&b| domain.separation(&pos[100], &pos[b as usize]).norm() > 2.0 * edge);
        assert!(far.count() > 10);
    }
}
