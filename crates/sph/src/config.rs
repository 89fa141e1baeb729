//! Every numerical knob of a run, in one typed struct with reasoned defaults
//! (docs/physics.md gives the sources). Nothing is looked up by string.

use crate::kernel::Kernel;
use crate::rheology::VonMisesReturn;
use serde::{Deserialize, Serialize};

/// Monaghan (2000) / Gray et al. (2001) artificial stress against the tensile instability.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArtificialStress {
    /// ε of A_a = −ε σ̄_a^{ii}/ρ_a² (positive principal values only); 0.3 (Gray et al. 2001).
    pub epsilon: f64,
    /// Exponent n of f_ab = W(r_ab)/W(Δx); 4 (Monaghan 2000).
    pub exponent: i32,
    /// h/Δx of the set-up, which places the reference spacing Δx of f_ab (Monaghan's initial
    /// particle spacing); None takes the kernel's lattice ratio
    /// ([`crate::Kernel::h_over_dx`]: 1.2 for the cubic spline), which every lattice body of
    /// the project starts with.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub h_over_dx: Option<f64>,
}

impl Default for ArtificialStress {
    fn default() -> Self {
        Self { epsilon: 0.3, exponent: 4, h_over_dx: None }
    }
}

/// XSPH velocity smoothing of the position update (Monaghan 1989).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Xsph {
    /// ε of dx/dt = v + ε Σ_b (m_b/ρ̄_ab)(v_b − v_a) W_ab; 0.5 (Monaghan 1989).
    pub epsilon: f64,
}

impl Default for Xsph {
    fn default() -> Self {
        Self { epsilon: 0.5 }
    }
}

/// A time-dependent artificial viscosity (Morris & Monaghan 1997, J. Comput. Phys. 136, 41):
/// each particle carries its own α, which the flow raises where it is compressed and which
/// decays towards `alpha_min` elsewhere,
///
/// dα_a/dt = −(α_a − α_min) ℓ c_sig,a / h_a + max(−∇·v_a, 0) (α_max − α_a),
///
/// with α_max = `RunConfig::av_alpha` and β_a = α_a β/α_max (docs/physics.md's ratio β = 2α). The
/// source term's factor (α_max − α_a), which bounds α, is Rosswog et al. (2000, A&A 360, 171);
/// OpenSPH carries the same scheme ("MorrisMonaghan", decay ℓ = 0.1). Off by default: the
/// seed's impacts are shocks, where α_max acts anyway. The gravity regime is different: bodies
/// of hundreds of kilometres collide at a few v_esc, at Mach ~0.2 against their bulk sound
/// speed, and a fixed α = 1 turns most of the impact energy into heat in compressions that
/// are smooth (ARCHITECTURE.md, "Deviations").
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ViscositySwitch {
    /// The floor α decays to away from compression; 0.1 (Morris & Monaghan's α*).
    pub alpha_min: f64,
    /// ℓ of the decay time τ = h/(ℓ c_sig): α relaxes over 1/ℓ smoothing lengths of sound
    /// travel; 0.1, the low end of the 0.1–0.2 Morris & Monaghan recommend and OpenSPH's value.
    pub decay: f64,
}

impl Default for ViscositySwitch {
    fn default() -> Self {
        Self { alpha_min: 0.1, decay: 0.1 }
    }
}

/// The sound speed in the artificial viscosity's c̄_ab (docs/physics.md, "Artificial
/// viscosity"). The Courant limit always takes the longitudinal speed, the speed elastic
/// waves travel at.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AvSoundSpeed {
    /// The longitudinal speed sqrt(c² + 4μ(1 − D)/(3ρ)), the signal speed of a solid.
    #[default]
    Longitudinal,
    /// The EOS's bulk sound speed c alone, as miluphcuda and OpenSPH take it.
    Bulk,
}

/// The form of the continuity equation ([`crate::equations::continuity`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ContinuityForm {
    /// Randles & Libersky's form for particles of a material with strength, Monaghan's for
    /// fluids: at a basalt–ice interface the volume form reflects and transmits closer to
    /// the impedance ratios (`tests/interface.rs`), and fluids keep the form that is the
    /// time derivative of the summation density.
    #[default]
    VolumesForSolids,
    /// dρ_a/dt = Σ_b m_b v_ab · ∇_a W_ab (Monaghan 1992) for every particle.
    Masses,
    /// dρ_a/dt = ρ_a Σ_b V_b v_ab · ∇_a W_ab (Randles & Libersky 1996) for every particle.
    Volumes,
}

impl ContinuityForm {
    /// Whether particles of `material` take the volume form.
    pub fn by_volumes(self, material: &crate::Material) -> bool {
        match self {
            ContinuityForm::VolumesForSolids => !matches!(material.rheology, crate::Rheology::Fluid),
            ContinuityForm::Masses => false,
            ContinuityForm::Volumes => true,
        }
    }
}

/// The form of the momentum equation and its conjugate energy equation.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MomentumForm {
    /// dv_a/dt = Σ_b m_b (σ_a/ρ_a² + σ_b/ρ_b²) ∇_a W_ab ([`crate::equations::momentum_energy`]).
    #[default]
    Symmetric,
    /// Bonet & Lok (1999): dv_a/dt = (1/ρ_a) Σ_b V_b (σ_a C_a + σ_b C_b) ∇_a W_ab with the
    /// kernel-gradient correction C ([`crate::equations::corrected_momentum`]), which
    /// conserves angular momentum where no particle falls back on C = I.
    Corrected,
}

/// How the gravitational field is summed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Summation {
    /// A Barnes & Hut (1986) octree with monopole and quadrupole moments: O(N log N), with
    /// errors set by the opening angle.
    #[default]
    Tree,
    /// Direct summation over all pairs: O(N²), exact to rounding. The reference for tests,
    /// and the cheaper choice for a few hundred particles.
    Direct,
}

/// Self-gravity (docs/physics.md, "Self-gravity"): Newtonian gravity between all particles,
/// softened inside 2 h_ab with the SPH kernel itself (Price & Monaghan 2007), so that each
/// particle's mass is spread exactly as the density estimate spreads it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SelfGravity {
    /// Opening angle θ of the tree: a cell of side s whose centre of mass lies farther than
    /// s/θ + δ (δ the offset of the centre of mass from the cell's centre; Barnes 1994) is
    /// taken as one multipole (and only beyond the softening range of all its particles);
    /// 0.5 (docs/physics.md), where the rms force error with quadrupoles is ~2e-4 and its 99th
    /// percentile ~7e-4 (`tests/gravity.rs`). Smaller is more accurate and slower; 0 opens
    /// every cell (direct summation through the tree).
    pub opening_angle: f64,
    /// The Newtonian constant of gravitation G (m³ kg⁻¹ s⁻²); 6.674 30 × 10⁻¹¹, the CODATA
    /// 2018 value (Tiesinga et al. 2021). Tests of scaled problems may set another value.
    pub gravitational_constant: f64,
    /// Tree or direct summation.
    pub summation: Summation,
    /// The most particles a tree leaf holds; 16. Leaves are summed particle by particle;
    /// smaller leaves mean deeper trees and longer walks, larger ones more pair terms (with
    /// the group walk 8 and 16 were within noise of each other, 4 and 32 slower, on a
    /// 16k-particle encounter). The result depends on it only within the tree's error.
    pub leaf_size: usize,
}

impl Default for SelfGravity {
    fn default() -> Self {
        Self {
            opening_angle: 0.5,
            gravitational_constant: 6.674_30e-11,
            summation: Summation::Tree,
            leaf_size: 16,
        }
    }
}

/// The numerical configuration of a run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RunConfig {
    /// Smoothing kernel (cubic spline by default).
    pub kernel: Kernel,
    /// Courant number C of every time-step criterion; 0.3 (docs/physics.md).
    pub courant: f64,
    /// Artificial viscosity α (Monaghan 1992); 1. With a viscosity switch, the largest α.
    pub av_alpha: f64,
    /// Artificial viscosity β (Monaghan 1992); 2.
    pub av_beta: f64,
    /// The form of the momentum and energy equations ([`MomentumForm`]); the symmetric one.
    pub momentum: MomentumForm,
    /// The form of the continuity equation ([`ContinuityForm`]); the volume form for solids.
    pub continuity: ContinuityForm,
    /// The sound speed in the artificial viscosity ([`AvSoundSpeed`]); the longitudinal speed.
    pub av_sound_speed: AvSoundSpeed,
    /// The time-dependent viscosity switch (off by default: α and β fixed, docs/physics.md).
    pub viscosity_switch: Option<ViscositySwitch>,
    /// Linear-consistency correction of the velocity gradient (Randles & Libersky 1996,
    /// Schäfer et al. 2007); on, so that rotations and linear fields are exact.
    pub velocity_gradient_correction: bool,
    /// The correction falls back to C = I where M is ill-conditioned: where its Frobenius
    /// condition number ‖M‖ ‖M⁻¹‖ exceeds this bound (≥ the 2-norm condition number, at most
    /// 3× it); 100. docs/physics.md's example criterion |det M| ∈ [0.2, 5] is not used: on the
    /// free surface of a lattice sphere det M is 0.06–0.1 while M is well conditioned
    /// (κ ≈ 1.6), and the correction is exactly what such particles need.
    pub correction_max_condition: f64,
    /// Particles with fewer neighbours get no correction and no rate limits; 5.
    pub min_neighbours: usize,
    /// Artificial stress (off by default; on for the rubber-rings test).
    pub artificial_stress: Option<ArtificialStress>,
    /// XSPH (off by default).
    pub xsph: Option<Xsph>,
    /// Variable smoothing length, dh/dt = (h/3) div v (off by default: solids barely
    /// change density; on where densities differ, e.g. a shock tube).
    pub variable_h: bool,
    /// Which von Mises return to apply.
    pub von_mises_return: VonMisesReturn,
    /// Rate-limit floors as fractions of the material's scales ([`crate::time_step`]): density
    /// 0.01 ρ0, energy 1e-3 u_iv (docs/physics.md), stress 1 Y on the von Mises norm (the stress
    /// increment of a step is bounded by C (‖S‖ + Y); ARCHITECTURE.md, "Time step").
    /// `density_floor` ρ0 is also the lowest density a material with a ρ0 is integrated to
    /// (after every stage): continuity can otherwise drive ρ through zero in freely
    /// expanding material without tension.
    pub density_floor: f64,
    pub energy_floor: f64,
    pub stress_floor: f64,
    /// The largest change of D^(1/3) in one step, on the larger of the last step's predictor
    /// and corrector rates; 0.05 (1 or more never binds: D^(1/3) ≤ 1). Crack growth at the
    /// current strain runs n_now c_g/R_s, which with a steep flaw distribution (Maindl et al.'s
    /// basalt, m = 16, ~8 flaws within a factor 2 in strain) takes a particle from intact to
    /// broken in about two Courant steps. On the seed's impact at its resolution (Δx = 0.3 m)
    /// the target mass with D > 0.5 at 6 ms is 40.0 % at 0.05 and 40.1 % at 0.025, but 36.9 %
    /// at 0.1; at 84 ms 49.4 % at 0.05 and 47.4 % at 0.1 (ARCHITECTURE.md, "Time step").
    pub max_damage_change: Option<f64>,
    /// The most sub-steps the fracturing region takes inside one step; 16 (1: the cap above
    /// is the step of every particle, as before local time steps). The cap binds only where
    /// cracks grow, a fraction of a percent of the particles at a time, 5 to 8 times below the
    /// step the other criteria allow (at most 13 measured); those particles and their
    /// neighbours take sub-steps of dt/n, the rest dt ([`crate::local_time_steps`]). Beyond
    /// this many the step shrinks. Runs with self-gravity or the corrected momentum equation,
    /// whose right-hand side is not local to a particle's neighbours, take the cap globally.
    /// On the seed's quick impact the damaged mass stays within a point of the global cap's
    /// (ARCHITECTURE.md, "Time step"); momentum is kept to the coarse step's truncation error
    /// (1e-5 to 5e-5 of Σ m|v| measured) instead of rounding.
    pub damage_substeps: u32,
    /// How many rings of kernel neighbours (r < 2 h_ab) around the particles the damage cap
    /// limits take their sub-steps with them; 2. One ring left the seed's quick impact's
    /// damaged mass 0.9 points above the global cap's on average over four flaw seeds (1.5 at
    /// worst), two 0.5 (1.0 at worst), as the step limits must.
    pub damage_substep_rings: u32,
    /// A step below this fraction of the first step's Courant dt ends the run; 1e-6.
    pub dt_collapse_fraction: f64,
    /// An upper bound on dt in seconds, if any.
    pub max_dt: Option<f64>,
    /// Verlet skin: neighbour candidates are found out to 2 h_ab (1 + skin) and the list is
    /// kept over stages and steps until particles have moved too far; 0.2. Results do not
    /// depend on it, bit for bit (the pair rule is applied exactly in every evaluation, and
    /// rows are in index order), only the speed does: with the pair loop's branch-free
    /// staging a candidate outside 2 h_ab costs little, and on the matched benchmark 0.15–0.3
    /// took 5.1–5.3 s against 5.6–5.9 s at 0.1, on the seed's impact to 6 ms 0.15–0.25
    /// 21.7–24.9 s against 26.0–26.4 s (ARCHITECTURE.md, "Neighbour list").
    pub neighbour_skin: f64,
    /// Re-sort particles by cell every this many steps, for cache locality; 0 = only at
    /// start.
    pub reorder_interval: u64,
    /// Self-gravity, when on (off by default: below ~100 m the bodies' own gravity is
    /// negligible against their strength, and the seed's 10 m runs neglect it).
    pub self_gravity: Option<SelfGravity>,
}

impl Default for RunConfig {
    fn default() -> Self {
        Self {
            kernel: Kernel::CubicSpline,
            courant: 0.3,
            av_alpha: 1.0,
            av_beta: 2.0,
            av_sound_speed: AvSoundSpeed::Longitudinal,
            continuity: ContinuityForm::VolumesForSolids,
            momentum: MomentumForm::Symmetric,
            viscosity_switch: None,
            velocity_gradient_correction: true,
            correction_max_condition: 100.0,
            min_neighbours: 5,
            artificial_stress: None,
            xsph: None,
            variable_h: false,
            von_mises_return: VonMisesReturn::Radial,
            density_floor: 0.01,
            energy_floor: 1e-3,
            stress_floor: 1.0,
            max_damage_change: Some(0.05),
            damage_substeps: 16,
            damage_substep_rings: 2,
            dt_collapse_fraction: 1e-6,
            max_dt: None,
            neighbour_skin: 0.2,
            reorder_interval: 50,
            self_gravity: None,
        }
    }
}
