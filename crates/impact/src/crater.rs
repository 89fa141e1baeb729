//! The transient crater's depth along the impact axis, for comparing runs of one impact
//! (the one-particle against a resolved bullet).
//!
//! The axis runs from the first-contact point to the target's centre: for a sphere that is
//! the surface normal at the contact point, for any impact angle. The crater floor is the
//! shallowest target particle in a column of radius `column_radius` around the axis that is
//! still joined to the target's interior: walking up the column from the particle nearest
//! the centre, each next particle lies within `link` (docs/physics.md's friends-of-friends
//! linking length, 2 h_initial) of the last. The cavity the projectile opens is a gap wider
//! than that, and ejecta beyond it do not count; density does not separate them (material
//! thrown off keeps its integrated ρ once it has no neighbours). The depth is the floor's
//! displacement along the axis from the same measure on the initial state, so that the
//! lattice's surface offset (~Δx/2 below the geometric surface) cancels.

use nalgebra::Vector3;
use sph::Particles;

/// The column along the impact axis in which the floor is sought.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CraterAxis {
    /// The first-contact point (the origin of depths).
    pub contact: Vector3<f64>,
    /// Unit vector from the contact point into the target.
    pub inward: Vector3<f64>,
    /// The depth of the target's centre below the contact point, where the walk starts.
    pub centre_depth: f64,
    /// Particles within this distance of the axis count.
    pub column_radius: f64,
    /// The largest step between successive particles of the column that still joins them.
    pub link: f64,
}

impl CraterAxis {
    /// The axis from `contact` towards `target_centre`; none if they coincide.
    pub fn new(
        contact: Vector3<f64>,
        target_centre: Vector3<f64>,
        column_radius: f64,
        link: f64,
    ) -> Option<Self> {
        let d = target_centre - contact;
        (d.norm() > 0.0).then(|| Self {
            contact,
            inward: d.normalize(),
            centre_depth: d.norm(),
            column_radius,
            link,
        })
    }

    /// The depth below the contact point of the crater floor of `body` (module docs); none
    /// if the column holds none of its particles.
    pub fn floor(&self, p: &Particles, body: u32) -> Option<f64> {
        let mut depths: Vec<f64> = (0..p.len())
            .filter(|&a| p.body[a] == body)
            .filter_map(|a| {
                let d = p.pos[a] - self.contact;
                let s = d.dot(&self.inward);
                ((d - self.inward * s).norm() < self.column_radius).then_some(s)
            })
            .collect();
        depths.sort_by(f64::total_cmp);
        let start = depths.partition_point(|&s| s < self.centre_depth);
        // The particle nearest the centre, then up the column while the links hold.
        let mut at = if start == depths.len()
            || (start > 0 && self.centre_depth - depths[start - 1] < depths[start] - self.centre_depth)
        {
            start.checked_sub(1)?
        } else {
            start
        };
        while at > 0 && depths[at] - depths[at - 1] <= self.link {
            at -= 1;
        }
        Some(depths[at])
    }

    /// How far the floor has moved in from `initial` to `current`: the crater depth.
    pub fn depth(&self, initial: &Particles, current: &Particles, body: u32) -> Option<f64> {
        Some(self.floor(current, body)? - self.floor(initial, body)?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sph::ParticleInit;

    /// A block of target material (body 0), lattice spacing 1, particles at x = 0.5, …,
    /// 19.5 across |y|, |z| ≤ 4, the axis along +x through the origin, the centre at x = 10,
    /// the link 2.4 (2 h with h = 1.2 Δx).
    fn block() -> Particles {
        let mut p = Particles::default();
        for i in 0..20 {
            for j in -4..=4 {
                for k in -4..=4 {
                    p.push(ParticleInit {
                        pos: Vector3::new(i as f64 + 0.5, j as f64, k as f64),
                        vel: Vector3::zeros(),
                        mass: 1.0,
                        density: 2.0,
                        energy: 0.0,
                        h: 1.2,
                        material: 0,
                        body: 0,
                    });
                }
            }
        }
        p
    }

    fn axis() -> CraterAxis {
        CraterAxis::new(Vector3::zeros(), Vector3::new(10.0, 0.0, 0.0), 1.0, 2.4).unwrap()
    }

    fn on_axis(x: &Vector3<f64>) -> bool {
        x.y == 0.0 && x.z == 0.0
    }

    #[test]
    fn an_untouched_surface_has_no_depth_and_its_floor_is_the_first_layer() {
        let p = block();
        assert_eq!(axis().floor(&p, 0), Some(0.5));
        assert_eq!(axis().depth(&p, &p, 0), Some(0.0));
    }

    /// Open a cavity: the first five layers on the axis are thrown out to x = −3 (ejecta
    /// beyond a gap wider than the link), and the sixth is pushed in by 0.25. The floor is
    /// that layer, 5.25 deeper than the surface. The projectile (body 1) on the axis and a
    /// far-side spall separated by a gap do not count.
    #[test]
    fn the_floor_is_the_top_of_the_material_joined_to_the_interior() {
        let initial = block();
        let mut p = initial.clone();
        for a in 0..p.len() {
            let x = p.pos[a];
            if on_axis(&x) && x.x < 5.0 {
                p.pos[a].x = -3.0 - x.x;
            } else if on_axis(&x) && x.x == 5.5 {
                p.pos[a].x += 0.25;
            } else if on_axis(&x) && x.x > 17.0 {
                p.pos[a].x += 10.0;
            }
        }
        p.push(ParticleInit {
            pos: Vector3::new(2.0, 0.0, 0.0),
            vel: Vector3::zeros(),
            mass: 1.0,
            density: 5.0,
            energy: 0.0,
            h: 1.2,
            material: 1,
            body: 1,
        });
        assert_eq!(axis().floor(&p, 0), Some(5.75));
        assert_eq!(axis().depth(&initial, &p, 0), Some(5.25));
        // A gap no wider than the link joins: the ejecta (x = −3.5 … −7.5) are 9.25 above
        // the floor, so with a link of 9.5 they count and the topmost is the floor.
        let loose = CraterAxis { link: 9.5, ..axis() };
        assert_eq!(loose.floor(&p, 0), Some(-7.5));
        // The column's radius selects: with radius 1.5 the intact neighbours at |y| = 1
        // count, and the floor is back at the surface.
        let wide = CraterAxis { column_radius: 1.5, ..axis() };
        assert_eq!(wide.depth(&initial, &p, 0), Some(0.0));
        assert_eq!(axis().floor(&p, 7), None);
    }

    #[test]
    fn the_axis_points_into_the_target() {
        let a = CraterAxis::new(Vector3::new(1.0, 1.0, 0.0), Vector3::new(1.0, 4.0, 0.0), 0.5, 1.0).unwrap();
        assert_eq!(a.inward, Vector3::new(0.0, 1.0, 0.0));
        assert_eq!(a.centre_depth, 3.0);
        assert!(CraterAxis::new(Vector3::zeros(), Vector3::zeros(), 1.0, 1.0).is_none());
    }
}
