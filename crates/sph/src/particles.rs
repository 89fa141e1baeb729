//! Particle storage: one array per field (structure of arrays), SI units.
//!
//! Each material is a contiguous range once a [`crate::Simulation`] owns the particles;
//! inside a range, particles are in cell order. `id` keeps each particle's identity across
//! that reordering.
//!
//! The per-particle fields are declared once, in [`particle_fields!`]'s invocation below,
//! which generates the struct, [`Particles::push`]'s defaults, [`Particles::permute`],
//! [`Particles::gather`], [`Particles::copy_from`] and [`Particles::fields`] (what checks,
//! snapshots and tests iterate over); the checkpoint is the struct's serde form. A new field
//! is one line there.

use crate::fracture::FlawTable;
use crate::symmetric::Symmetric;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Reorders one per-particle vector by `order` (new index i takes old index order[i]) in
/// place, following each cycle of the permutation, so that no field is ever held twice (a
/// copy of the largest would be the peak of a run's memory); `done` is scratch space for the
/// cycles' marks, reused across fields. An empty vector (a field the run does not carry)
/// stays empty. Panics if `order` is not a permutation of the indices.
pub(crate) fn permute_field<T: Copy>(v: &mut [T], order: &[usize], done: &mut Vec<bool>) {
    if v.is_empty() {
        return;
    }
    assert_eq!(v.len(), order.len(), "a permutation of every particle");
    done.clear();
    done.resize(v.len(), false);
    for start in 0..v.len() {
        if done[start] {
            continue;
        }
        let first = v[start];
        let mut i = start;
        loop {
            done[i] = true;
            let j = order[i];
            if j == start {
                v[i] = first;
                break;
            }
            assert!(!done[j], "`order` takes index {j} twice: not a permutation");
            v[i] = v[j];
            i = j;
        }
    }
}

/// A read-only view of one per-particle field.
#[derive(Clone, Copy, Debug)]
pub enum FieldValues<'a> {
    Scalar(&'a [f64]),
    Vector(&'a [Vector3<f64>]),
    /// Symmetric tensors, six components each.
    Tensor(&'a [Symmetric]),
    Count(&'a [u32]),
    Index(&'a [u16]),
}

impl FieldValues<'_> {
    pub fn len(&self) -> usize {
        match self {
            FieldValues::Scalar(v) => v.len(),
            FieldValues::Vector(v) => v.len(),
            FieldValues::Tensor(v) => v.len(),
            FieldValues::Count(v) => v.len(),
            FieldValues::Index(v) => v.len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// One per-particle field: its name (as in the struct), whether it may be empty (a field that
/// only some runs carry), and its values.
#[derive(Clone, Copy, Debug)]
pub struct Field<'a> {
    pub name: &'static str,
    pub optional: bool,
    pub values: FieldValues<'a>,
}

/// The per-field element types, as [`FieldValues`] views.
trait AsFieldValues {
    fn field_values(v: &[Self]) -> FieldValues<'_>
    where
        Self: Sized;
}

impl AsFieldValues for f64 {
    fn field_values(v: &[f64]) -> FieldValues<'_> {
        FieldValues::Scalar(v)
    }
}

impl AsFieldValues for Vector3<f64> {
    fn field_values(v: &[Self]) -> FieldValues<'_> {
        FieldValues::Vector(v)
    }
}

impl AsFieldValues for Symmetric {
    fn field_values(v: &[Self]) -> FieldValues<'_> {
        FieldValues::Tensor(v)
    }
}

impl AsFieldValues for u32 {
    fn field_values(v: &[u32]) -> FieldValues<'_> {
        FieldValues::Count(v)
    }
}

impl AsFieldValues for u16 {
    fn field_values(v: &[u16]) -> FieldValues<'_> {
        FieldValues::Index(v)
    }
}

/// Declares the per-particle fields: `name: type = value pushed` for fields every particle
/// carries (the value may read the [`ParticleInit`] and the new index, named in `push`), and
/// `name: type, optional` for fields a run carries for all particles or none.
macro_rules! particle_fields {
    (
        push($p:ident, $index:ident);
        required { $( $(#[doc = $rdoc:literal])* $rname:ident : $rty:ty = $rinit:expr ; )* }
        optional { $( $(#[doc = $odoc:literal])* $oname:ident : $oty:ty ; )* }
    ) => {
        /// The evolved and identifying fields of every particle.
        #[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
        pub struct Particles {
            $( $(#[doc = $rdoc])* pub $rname: Vec<$rty>, )*
            $( $(#[doc = $odoc])* pub $oname: Vec<$oty>, )*
            /// Every particle's flaws, by id (so reordering leaves the table alone). Empty means
            /// no particle has flaws.
            pub flaws: FlawTable,
        }

        impl Particles {
            /// Appends one unstressed particle; its id is its index at insertion. Optional
            /// fields are left alone (a set that carries one fills it itself).
            pub fn push(&mut self, $p: ParticleInit) {
                let $index = self.pos.len();
                $( {
                    let value: $rty = $rinit;
                    self.$rname.push(value);
                } )*
            }

            /// Reorders every per-particle field by `order` (new index i takes old index
            /// order[i]); an empty optional field stays empty.
            pub fn permute(&mut self, order: &[usize]) {
                let mut done = Vec::new();
                $( permute_field(&mut self.$rname, order, &mut done); )*
                $( permute_field(&mut self.$oname, order, &mut done); )*
            }

            /// Room for `additional` more particles in every required field, so that a set
            /// whose size is known grows to it without the spare capacity of doubling (up to
            /// 1.7x each field's bytes: capacity it never touches costs nothing, but freed
            /// when the set is copied or shrunk it leaves holes the run's larger arrays
            /// cannot reuse).
            pub fn reserve_exact(&mut self, additional: usize) {
                $( self.$rname.reserve_exact(additional); )*
            }

            /// The particles `indices` (in that order) as a set of their own; optional fields
            /// come along where the set carries them, the flaw table does not (it is by id).
            pub fn gather(&self, indices: &[usize]) -> Particles {
                Particles {
                    $( $rname: indices.iter().map(|&i| self.$rname[i]).collect(), )*
                    $( $oname: if self.$oname.is_empty() {
                        Vec::new()
                    } else {
                        indices.iter().map(|&i| self.$oname[i]).collect()
                    }, )*
                    flaws: FlawTable::default(),
                }
            }

            /// Particle `targets[k]` takes every field of `from`'s particle `sources[k]`.
            pub fn copy_from(&mut self, targets: &[usize], from: &Particles, sources: &[usize]) {
                assert_eq!(targets.len(), sources.len(), "one source for each target");
                $( for (&t, &s) in targets.iter().zip(sources) {
                    self.$rname[t] = from.$rname[s];
                } )*
                $( if !self.$oname.is_empty() {
                    for (&t, &s) in targets.iter().zip(sources) {
                        self.$oname[t] = from.$oname[s];
                    }
                } )*
            }

            /// Every per-particle field, in declaration order.
            pub fn fields(&self) -> Vec<Field<'_>> {
                vec![
                    $( Field { name: stringify!($rname), optional: false, values: <$rty as AsFieldValues>::field_values(&self.$rname) }, )*
                    $( Field { name: stringify!($oname), optional: true, values: <$oty as AsFieldValues>::field_values(&self.$oname) }, )*
                ]
            }
        }
    };
}

particle_fields! {
    push(p, index);
    required {
        /// Position x (m).
        pos: Vector3<f64> = p.pos;
        /// Velocity v (m/s).
        vel: Vector3<f64> = p.vel;
        /// Mass m (kg).
        mass: f64 = p.mass;
        /// Density ρ (kg/m³), integrated by the continuity equation.
        density: f64 = p.density;
        /// Specific internal energy u (J/kg); includes the shear elastic energy.
        energy: f64 = p.energy;
        /// Smoothing length h (m), half the kernel support.
        h: f64 = p.h;
        /// Deviatoric stress S (Pa), symmetric and traceless: six components (48 bytes
        /// instead of a matrix's 72), so that it is symmetric by construction.
        stress: Symmetric = Symmetric::default();
        /// D^(1/3), the cube root of the scalar damage D ∈ [0, 1] (integrated in this form, as
        /// Benz & Asphaug 1995 do, so that growth is linear in time).
        damage_cbrt: f64 = 0.0;
        /// Number of activated flaws (never decreases).
        active_flaws: u32 = 0;
        /// Index into the run's material list.
        material: u16 = p.material;
        /// Which body the particle belongs to (target, projectile, …).
        body: u32 = p.body;
        /// Stable identity, unchanged by reordering.
        id: u32 = index as u32;
    }
    optional {
        /// Each particle's artificial-viscosity α under the viscosity switch
        /// ([`crate::config::ViscositySwitch`]); empty when the switch is off (α is then the
        /// run's fixed value). A run with the switch fills it with α_max where it is empty.
        av_alpha: f64;
    }
}

/// One particle's values, for building particle sets.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParticleInit {
    pub pos: Vector3<f64>,
    pub vel: Vector3<f64>,
    pub mass: f64,
    pub density: f64,
    pub energy: f64,
    pub h: f64,
    pub material: u16,
    pub body: u32,
}

impl Particles {
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::seq::SliceRandom;
    use rand::SeedableRng;

    #[test]
    fn permuting_in_place_gives_the_reordered_copy() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
        let mut done = Vec::new();
        for n in [1usize, 2, 7, 1000] {
            let mut order: Vec<usize> = (0..n).collect();
            order.shuffle(&mut rng);
            let old: Vec<u64> = (0..n as u64).map(|i| i * 31 + 7).collect();
            let mut v = old.clone();
            permute_field(&mut v, &order, &mut done);
            let copy: Vec<u64> = order.iter().map(|&i| old[i]).collect();
            assert_eq!(v, copy, "n = {n}");
        }
    }

    #[test]
    #[should_panic(expected = "not a permutation")]
    fn an_order_that_repeats_an_index_is_refused() {
        let mut v = vec![1.0, 2.0, 3.0];
        permute_field(&mut v, &[1, 2, 1], &mut Vec::new());
    }
}
