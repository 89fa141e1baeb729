//! Scenario files: bodies, materials, an impact, resolution, times and run-config
//! overrides, in TOML, turned into the initial conditions of a run.
//!
//! The schema (every key; `#` marks the optional ones):
//!
//! ```toml
//! name = "maindl2013_impact"
//! description = "…"                 # free text
//! end_time = 84e-3                  # s after first contact (t = 0 is first contact)
//! output_times = [0.6e-3, 84e-3]    # s after first contact, ascending, ≤ end_time; default [end_time]
//! self_gravity = false              # default: on when a body is larger than 100 m (below)
//! seed = 1                          # flaw RNG seed (default 1)
//! water_materials = ["ice"]         # materials counted as water (default: every material named "ice")
//! equilibrium = "relaxed"           # or "hydrostatic", "uncompressed"; default: relaxed when gravity is on
//!
//! [resolution]
//! spacing = 0.30                    # lattice spacing Δx (m), the same in every body …
//! particles = { body = "target", count = 10585 }   # … or the spacing that gives this count
//! lattice = "simple_cubic"          # or "hexagonal_close_packed"
//!
//! [run]                             # RunConfig overrides (sph::RunConfig field names)
//! courant = 0.3
//! # self_gravity = { opening_angle = 0.3 }   # sph::SelfGravity parameters, when gravity is on
//!
//! [[bodies]]
//! name = "target"
//! shape = { spheroid = [10.0, 5.0, 5.0] }         # or { sphere = 3.0 } (m)
//! material = "basalt"               # built-in name or material file; or `layers` below
//! weibull = "seed"                  # named Weibull set of the material ("seed", "ba94", "ba99")
//! rheology = "seed"                 # named rheology of the material ("seed"; basalt: "collins2004")
//! position = [0.0, 0.0, 0.0]        # m (default 0)
//! velocity = [0.0, 0.0, 0.0]        # m/s (default 0)
//! energy = 0.0                      # J/kg (default 0)
//! strengthless = false              # true: fluid, no fracture, no tension (large bodies)
//! density_scale = 1.0               # multiplies ρ0 of every material of the body (below)
//! lattice_phase = [0.5, 0.5, 0.5]   # lattice nodes at (i + phase) Δx from the centre
//! # layers = [{ material = "basalt", mass_fraction = 0.7 }, { material = "ice", mass_fraction = 0.3 }]
//! # single_particle = { mass = 2e-4 }   # one particle with h = its radius, no flaws
//!
//! [impact]                          # places `projectile` so that it first touches `target` at t = 0
//! target = "target"
//! projectile = "projectile"
//! speed = 1000.0                    # m/s relative to the target at first contact, or
//! # speed = { escape_speeds = 1.0 }       # in units of v_esc = sqrt(2 G (M_t + M_p)/(R_t + R_p)), or
//! # speed = { q_r_over_q_star_rd = 3.0 }  # where Q_R is this multiple of LS12's Q'*_RD
//! direction = [-1.0, 0.0, 0.0]      # flight direction of the projectile
//! impact_parameter = 3.0            # m between the centre lines …
//! # angle_deg = 30.0                # … or the angle from the surface normal (spheres): b = (R_t + R_p) sin θ
//! offset_direction = [0.0, 1.0, 0.0]   # the side the offset goes to
//! ```
//!
//! # Self-gravity
//!
//! `self_gravity = true` turns on [`sph::SelfGravity`] with its defaults (θ = 0.5, CODATA G,
//! tree summation), or with the parameters of a `[run.self_gravity]` table; `false` turns it
//! off (a `[run.self_gravity]` table is then an error, as the two contradict each other).
//! Left out, gravity is on when any body is larger than about 100 m — when its largest
//! semi-axis (or a single particle's radius) exceeds [`SELF_GRAVITY_SIZE`] — or when
//! `[run.self_gravity]` gives its parameters, and off otherwise: below ~100 m the bodies'
//! own gravity is negligible against their strength (docs/physics.md, "Self-gravity"; the seed's
//! 10 m bodies neglect it), above it gravity decides what stays bound.
//!
//! # Equilibrium
//!
//! With gravity on, lattice bodies start in equilibrium ([`crate::equilibrium`]): each
//! particle's density is that of the body's hydrostatic profile at its radius, and its mass
//! ρ Δx³; then (`"relaxed"`, the default) each body alone relaxes with damped velocities and
//! damage off for three sound-crossing times, so that the particles, not only the
//! continuum, are in balance, and starts the run at rest. `"hydrostatic"` stops after the
//! profile; `"uncompressed"` keeps ρ0 everywhere (the body then settles and rings). Either of
//! the first two without gravity is an error. Bodies above a few km are usually
//! also made `strengthless`: at those sizes gravity, not strength, holds them together
//! (docs/physics.md "Self-gravity"; LS12's gravity regime), and the fluid limit avoids resolving
//! fracture in bodies whose flaw population the scenario cannot know. A strengthless body
//! carries no tension either, as fully damaged rock does not (docs/physics.md "Fracture"): its
//! Tillotson materials get the tension floor P ≥ 0, which is docs/physics.md's floor for materials
//! that do not fracture (P ≥ −Y) with the yield stress of a fluid, zero. Without it the cold
//! expanded branch (A μ, −0.27 GPa at 1% expansion for basalt, against ~10 MPa of
//! self-gravity in a 150 km body) holds expanding material together as if it were intact.
//!
//! # Density scale
//!
//! `density_scale = k` builds the body from copies of its materials whose reference density
//! ρ0 is k times the library's, every other EOS parameter kept (the bulk modulus A, hence the
//! response to compression μ = ρ/ρ0 − 1, and the energies per unit mass). It exists for
//! bodies whose mass and radius are both given — an N-body record with a physical radius or
//! a density — so that the body has that mass at that radius with its layers' mass fractions
//! as given ([`crate::coupling`]). The copies keep the material's name, so scaled ice still
//! counts as water. k far from 1 stretches the EOS beyond its calibration; the caller says so.
//!
//! # Speeds
//!
//! A speed in escape speeds or in units of LS12's threshold uses the bodies as built: their
//! masses Σ m, radii of the spheres of their volumes, and for Q_R/Q'*_RD the same
//! [`crate::statistics::leinhardt_stewart`] prediction that the run's summary reports.

use crate::bodies::{
    lattice_body, layer_scales, spacing_for_count, Lattice, LatticePhase, Layer, Shape, CENTRED_BETWEEN_NODES,
};
use crate::equilibrium::{
    density_at_pressure, longitudinal_speed, relax, HydrostaticProfile, ProfileLayer, Relaxation,
};
use crate::materials::{load_with_sets, MaterialLoadError, Sets};
use crate::statistics::{leinhardt_stewart, Ba99Material, Collision};
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_pcg::Pcg64;
use serde::{Deserialize, Serialize};
use sph::fracture::FlawTable;
use sph::{Domain, Fracture, Material, ParticleInit, Particles, Rheology, RunConfig};
use std::path::Path;
use thiserror::Error;

/// A scenario file, as written.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    pub name: String,
    #[serde(default)]
    pub description: String,
    pub end_time: f64,
    #[serde(default)]
    pub output_times: Vec<f64>,
    /// Whether the bodies attract each other; `None` (left out) chooses by size (module
    /// docs, "Self-gravity").
    #[serde(default)]
    pub self_gravity: Option<bool>,
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// The materials whose mass counts as water, by the name the scenario gives them or
    /// their own name; by default every material named `ice`.
    #[serde(default)]
    pub water_materials: Option<Vec<String>>,
    /// How bodies start; `None` chooses by gravity (module docs, "Equilibrium").
    #[serde(default)]
    pub equilibrium: Option<Equilibrium>,
    pub resolution: Resolution,
    #[serde(default)]
    pub run: RunConfig,
    pub bodies: Vec<BodySpec>,
    #[serde(default)]
    pub impact: Option<ImpactPlacement>,
}

fn default_seed() -> u64 {
    1
}

/// The initial state of lattice bodies (module docs, "Equilibrium").
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Equilibrium {
    /// The hydrostatic profile, then a damped relaxation of the particles (the default with
    /// gravity).
    Relaxed,
    /// The hydrostatic profile of the body's own gravity alone.
    Hydrostatic,
    /// ρ0 everywhere.
    Uncompressed,
}

/// The projectile's speed relative to the target at first contact.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum ImpactSpeed {
    /// m/s.
    MetresPerSecond(f64),
    Scaled(ScaledSpeed),
}

/// A speed relative to the bodies (module docs, "Speeds").
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum ScaledSpeed {
    /// In units of the mutual escape speed sqrt(2 G (M_t + M_p)/(R_t + R_p)).
    EscapeSpeeds(f64),
    /// The speed at which Q_R is this multiple of LS12's Q'*_RD for the geometry.
    QROverQStarRd(f64),
}

/// The body size (m) above which self-gravity is on unless the scenario says otherwise: the
/// largest semi-axis of any body (docs/physics.md, "Self-gravity": bodies above ~100 m).
pub const SELF_GRAVITY_SIZE: f64 = 100.0;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Resolution {
    #[serde(default)]
    pub spacing: Option<f64>,
    #[serde(default)]
    pub particles: Option<ParticleCount>,
    #[serde(default)]
    pub lattice: Lattice,
}

/// A resolution given as the particle count of one body.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParticleCount {
    pub body: String,
    pub count: usize,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BodySpec {
    pub name: String,
    #[serde(default)]
    pub shape: Option<Shape>,
    #[serde(default)]
    pub material: Option<String>,
    #[serde(default)]
    pub weibull: Option<String>,
    /// A named rheology of the material (`[rheology_sets.<name>]`); None or "seed" is the
    /// file's own.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rheology: Option<String>,
    #[serde(default)]
    pub layers: Option<Vec<LayerSpec>>,
    #[serde(default)]
    pub single_particle: Option<SingleParticle>,
    #[serde(default)]
    pub position: Option<[f64; 3]>,
    #[serde(default)]
    pub velocity: Option<[f64; 3]>,
    #[serde(default)]
    pub energy: f64,
    /// Fluid rheology, no fracture and no tension for every material of the body (module docs).
    #[serde(default)]
    pub strengthless: bool,
    /// Multiplies the ρ0 of every material of the body (module docs, "Density scale").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub density_scale: Option<f64>,
    #[serde(default)]
    pub lattice_phase: Option<LatticePhase>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LayerSpec {
    pub material: String,
    pub mass_fraction: f64,
    #[serde(default)]
    pub weibull: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rheology: Option<String>,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SingleParticle {
    /// Mass (kg); the radius follows from the material's ρ0.
    pub mass: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImpactPlacement {
    pub target: String,
    pub projectile: String,
    pub speed: ImpactSpeed,
    #[serde(default = "minus_x")]
    pub direction: [f64; 3],
    #[serde(default)]
    pub impact_parameter: Option<f64>,
    #[serde(default)]
    pub angle_deg: Option<f64>,
    #[serde(default = "plus_y")]
    pub offset_direction: [f64; 3],
}

fn minus_x() -> [f64; 3] {
    [-1.0, 0.0, 0.0]
}

fn plus_y() -> [f64; 3] {
    [0.0, 1.0, 0.0]
}

/// Why a scenario cannot be run: the field (its path in the file) and the reason.
#[derive(Debug, Error)]
pub enum ScenarioError {
    #[error("{origin}: {}", .error.to_string().trim_end())]
    Toml { origin: String, error: Box<toml::de::Error> },
    #[error("{origin}: {field}: {reason}")]
    Invalid { origin: String, field: String, reason: String },
    #[error("{origin}: {field}: {error}")]
    Material { origin: String, field: String, error: Box<MaterialLoadError> },
    #[error("{path}: {error}")]
    Io { path: String, error: std::io::Error },
    #[error("{origin}: stopped while relaxing the bodies")]
    Stopped { origin: String },
}

/// A body as built: where its particles are and what it holds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BodySummary {
    pub name: String,
    pub particles: usize,
    /// Σ m (kg).
    pub mass: f64,
    /// The names of its materials, centre outwards.
    pub materials: Vec<String>,
    /// Total number of flaws seeded in it.
    pub flaws: usize,
    /// Its shape's semi-axes along x, y, z (m) and its centre at the start (m), for the
    /// statistics by depth ([`crate::run::damage_by_depth`]); absent for a one-particle body.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub semi_axes: Option<[f64; 3]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub centre: Option<[f64; 3]>,
}

/// Everything a run starts from.
#[derive(Clone, Debug)]
pub struct InitialConditions {
    pub name: String,
    pub particles: Particles,
    pub materials: Vec<Material>,
    pub config: RunConfig,
    pub domain: Domain,
    /// The time of the initial state (≤ 0: t = 0 is first contact).
    pub start_time: f64,
    pub end_time: f64,
    pub output_times: Vec<f64>,
    pub bodies: Vec<BodySummary>,
    /// The lattice spacing Δx (m).
    pub spacing: f64,
    /// Whether self-gravity is on (as `config.self_gravity` says), after the size default.
    pub self_gravity: bool,
    /// Where the first interacting pair meets at t = 0 (the midpoint), if there is an impact.
    pub contact_point: Option<Vector3<f64>>,
    /// Unit normal of the picture plane: the plane that contains ẑ, the target's centre and
    /// the contact point (docs/physics.md, "The seed's scenarios").
    pub cut_plane_normal: Vector3<f64>,
    /// The target body's index, where an impact names one.
    pub target: Option<usize>,
    /// The impact as placed, where there is one.
    pub impact: Option<ImpactSummary>,
    /// The indices of the materials counted as water.
    pub water_materials: Vec<u16>,
}

/// An impact as placed: which bodies, how fast and how far off-centre.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ImpactSummary {
    pub target: usize,
    pub projectile: usize,
    /// The projectile's speed relative to the target at first contact (m/s).
    pub speed: f64,
    /// The distance between the centre lines (m).
    pub impact_parameter: f64,
}

impl Scenario {
    /// Parses a scenario from TOML text; `origin` prefixes every error.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, ScenarioError> {
        toml::from_str(text)
            .map_err(|error| ScenarioError::Toml { origin: origin.to_string(), error: Box::new(error) })
    }

    /// Reads and parses a scenario file.
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        let text = std::fs::read_to_string(path)
            .map_err(|error| ScenarioError::Io { path: path.display().to_string(), error })?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// Validates the scenario and builds its initial conditions. `origin` prefixes errors.
    pub fn build(&self, origin: &str) -> Result<InitialConditions, ScenarioError> {
        self.build_until(origin, &|| false)
    }

    /// [`Scenario::build`], asking `stop` before every step of the bodies' relaxation (the
    /// one long part of a build): when it answers true the build ends with
    /// [`ScenarioError::Stopped`].
    pub fn build_until(
        &self,
        origin: &str,
        stop: &dyn Fn() -> bool,
    ) -> Result<InitialConditions, ScenarioError> {
        Builder { s: self, origin, stop }.build()
    }
}

/// A material of the run, by how the scenario named it.
/// What a relaxation settled besides positions and densities, per point.
struct Settled {
    energy: Vec<f64>,
    h: Vec<f64>,
    stress: Vec<sph::symmetric::Symmetric>,
}

struct RunMaterial {
    /// The built-in name or file the scenario gave.
    name: String,
    weibull: Option<String>,
    rheology: Option<String>,
    strengthless: bool,
    /// The factor on ρ0 (module docs, "Density scale"); 1 for the library's material.
    density_scale: f64,
    material: Material,
}

/// How a body's materials are varied from the library's.
#[derive(Clone, Copy)]
struct Variant {
    strengthless: bool,
    density_scale: f64,
}

struct Builder<'a> {
    s: &'a Scenario,
    origin: &'a str,
    stop: &'a dyn Fn() -> bool,
}

/// One body's particles before they join the run, in the body's frame.
struct BuiltBody {
    points: Vec<(Vector3<f64>, usize)>,
    /// Each point's initial density: the layer's ρ0, or the hydrostatic profile's.
    density: Vec<f64>,
    /// After a relaxation, each point's settled state.
    settled: Option<Settled>,
    /// Per layer: material index in the run, ρ0, h.
    layers: Vec<(u16, f64, f64)>,
    /// Per layer: the scale factor of its outer surface (the last is 1).
    scales: Vec<f64>,
    /// For a single-particle body, its radius.
    single_radius: Option<f64>,
}

impl Builder<'_> {
    fn bad(&self, field: impl Into<String>, reason: impl Into<String>) -> ScenarioError {
        ScenarioError::Invalid { origin: self.origin.to_string(), field: field.into(), reason: reason.into() }
    }

    fn build(&self) -> Result<InitialConditions, ScenarioError> {
        let s = self.s;
        if s.name.trim().is_empty() {
            return Err(self.bad("name", "must not be empty"));
        }
        if !(s.end_time.is_finite() && s.end_time > 0.0) {
            return Err(self.bad("end_time", format!("must be positive and finite (got {})", s.end_time)));
        }
        let output_times = if s.output_times.is_empty() { vec![s.end_time] } else { s.output_times.clone() };
        for (i, &t) in output_times.iter().enumerate() {
            if !(t.is_finite() && t > 0.0 && t <= s.end_time) {
                return Err(self.bad(
                    format!("output_times[{i}]"),
                    format!("must lie in (0, end_time = {}] (got {t})", s.end_time),
                ));
            }
            if i > 0 && t <= output_times[i - 1] {
                return Err(self.bad(format!("output_times[{i}]"), "must be ascending"));
            }
        }
        if s.bodies.is_empty() {
            return Err(self.bad("bodies", "at least one body is needed"));
        }
        for (i, b) in s.bodies.iter().enumerate() {
            if b.name.trim().is_empty() {
                return Err(self.bad(format!("bodies[{i}].name"), "must not be empty"));
            }
            if s.bodies[..i].iter().any(|o| o.name == b.name) {
                return Err(self.bad(format!("bodies[{i}].name"), format!("`{}` is used twice", b.name)));
            }
        }
        let kernel = s.run.kernel;
        let spacing = self.spacing()?;
        let mut materials: Vec<RunMaterial> = Vec::new();
        let mut built = Vec::new();
        for (i, b) in s.bodies.iter().enumerate() {
            built.push(self.body(i, b, spacing, kernel.h_over_dx(), &mut materials)?);
        }
        let mut config = s.run.clone();
        let self_gravity = self.self_gravity(&built)?;
        config.self_gravity = self_gravity.then(|| s.run.self_gravity.unwrap_or_default());
        let gravitational_constant = config.self_gravity.unwrap_or_default().gravitational_constant;
        match (s.equilibrium, self_gravity) {
            (Some(e @ (Equilibrium::Hydrostatic | Equilibrium::Relaxed)), false) => {
                return Err(self.bad("equilibrium", format!("`{e:?}` needs self-gravity on").to_lowercase()))
            }
            (Some(e @ (Equilibrium::Hydrostatic | Equilibrium::Relaxed)), true) => {
                self.equilibrate(&mut built, e, &materials, &config, spacing, gravitational_constant)?
            }
            (None, true) => self.equilibrate(
                &mut built,
                Equilibrium::Relaxed,
                &materials,
                &config,
                spacing,
                gravitational_constant,
            )?,
            (Some(Equilibrium::Uncompressed) | None, _) => {}
        }
        let mut positions: Vec<Vector3<f64>> =
            s.bodies.iter().map(|b| Vector3::from(b.position.unwrap_or([0.0; 3]))).collect();
        let mut velocities: Vec<Vector3<f64>> =
            s.bodies.iter().map(|b| Vector3::from(b.velocity.unwrap_or([0.0; 3]))).collect();
        let mut start_time = 0.0;
        let mut contact_point = None;
        let mut target = None;
        let mut impact = None;
        if let Some(imp) = &s.impact {
            let placed = self.place(
                imp,
                &built,
                &positions,
                &velocities,
                spacing,
                &materials,
                gravitational_constant,
            )?;
            positions[placed.projectile] = placed.position;
            velocities[placed.projectile] = placed.velocity;
            start_time = placed.start_time;
            contact_point = Some(placed.contact_point);
            target = Some(placed.target);
            impact = Some(ImpactSummary {
                target: placed.target,
                projectile: placed.projectile,
                speed: placed.speed,
                impact_parameter: placed.impact_parameter,
            });
        }
        let water_materials = self.water_materials(&materials)?;
        let mut particles = Particles::default();
        particles.reserve_exact(built.iter().map(|b| b.points.len()).sum());
        let mut flaw_tables = Vec::new();
        let mut summaries = Vec::new();
        for (i, (b, body)) in s.bodies.iter().zip(&built).enumerate() {
            let first = particles.len();
            let mut flaws = 0;
            for (layer_index, &(material, _, h)) in body.layers.iter().enumerate() {
                let members: Vec<(usize, Vector3<f64>, f64)> = body
                    .points
                    .iter()
                    .zip(&body.density)
                    .enumerate()
                    .filter(|(_, ((_, l), _))| *l == layer_index)
                    .map(|(k, ((x, _), &rho))| (k, *x, rho))
                    .collect();
                let mass = |rho: f64| match body.single_radius {
                    Some(_) => b.single_particle.map(|sp| sp.mass).unwrap_or(0.0),
                    None => rho * spacing.powi(3),
                };
                let layer_flaws = match (&materials[material as usize].material.fracture, body.single_radius)
                {
                    (Fracture::GradyKipp(g), None) => {
                        let volume = members.len() as f64 * spacing.powi(3);
                        let mut rng = Pcg64::seed_from_u64(
                            s.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15)
                                ^ ((i as u64) << 32 | layer_index as u64),
                        );
                        FlawTable::seeded(members.len(), volume, g.weibull_k, g.weibull_m, &mut rng)
                    }
                    _ => FlawTable::without_flaws(members.len()),
                };
                flaws += layer_flaws.total();
                flaw_tables.push(layer_flaws);
                for (k, x, rho) in members {
                    let settled = body.settled.as_ref();
                    particles.push(ParticleInit {
                        pos: x + positions[i],
                        vel: velocities[i],
                        mass: mass(rho),
                        density: rho,
                        energy: settled.map_or(b.energy, |s| s.energy[k]),
                        h: settled.map_or(h, |s| s.h[k]),
                        material,
                        body: i as u32,
                    });
                    if let Some(s) = settled {
                        *particles.stress.last_mut().expect("just pushed") = s.stress[k];
                    }
                }
            }
            let range = first..particles.len();
            summaries.push(BodySummary {
                name: b.name.clone(),
                particles: range.len(),
                mass: particles.mass[range].iter().sum(),
                materials: body
                    .layers
                    .iter()
                    .map(|&(m, _, _)| materials[m as usize].material.name.clone())
                    .collect(),
                flaws,
                semi_axes: b.shape.filter(|_| body.single_radius.is_none()).map(|shape| shape.semi_axes()),
                centre: body.single_radius.is_none().then(|| positions[i].into()),
            });
        }
        particles.flaws = FlawTable::concat(&flaw_tables);
        drop(flaw_tables);
        let centre = target.map(|t| positions[t]).unwrap_or_else(Vector3::zeros);
        let cut_plane_normal = contact_point
            .map(|c| Vector3::z().cross(&(c - centre)))
            .filter(|n| n.norm() > 0.0)
            .map(|n| n.normalize())
            .unwrap_or_else(Vector3::y);
        Ok(InitialConditions {
            name: s.name.clone(),
            particles,
            materials: materials.into_iter().map(|m| m.material).collect(),
            config,
            domain: Domain::open(),
            start_time,
            end_time: s.end_time,
            output_times,
            bodies: summaries,
            spacing,
            self_gravity,
            contact_point,
            cut_plane_normal,
            target,
            impact,
            water_materials,
        })
    }

    /// The run's material indices named by `water_materials` (by the scenario's name for
    /// them or their own), or every material named `ice` by default.
    fn water_materials(&self, materials: &[RunMaterial]) -> Result<Vec<u16>, ScenarioError> {
        let Some(names) = &self.s.water_materials else {
            return Ok((0..materials.len() as u16)
                .filter(|&i| materials[i as usize].material.name == "ice")
                .collect());
        };
        let mut out = Vec::new();
        for (k, name) in names.iter().enumerate() {
            let matching: Vec<u16> = (0..materials.len() as u16)
                .filter(|&i| {
                    let m = &materials[i as usize];
                    &m.name == name || &m.material.name == name
                })
                .collect();
            if matching.is_empty() {
                return Err(self.bad(
                    format!("water_materials[{k}]"),
                    format!("no material of the run is called `{name}`"),
                ));
            }
            out.extend(matching);
        }
        out.sort_unstable();
        out.dedup();
        Ok(out)
    }

    /// Whether self-gravity is on: as the scenario says, or by size when it leaves it out
    /// (module docs, "Self-gravity").
    fn self_gravity(&self, built: &[BuiltBody]) -> Result<bool, ScenarioError> {
        let s = self.s;
        let parameters = s.run.self_gravity.is_some();
        match s.self_gravity {
            Some(false) if parameters => Err(self.bad(
                "run.self_gravity",
                "sets gravity parameters, but `self_gravity = false` turns gravity off",
            )),
            Some(on) => Ok(on),
            None => {
                let largest = s
                    .bodies
                    .iter()
                    .zip(built)
                    .map(|(b, body)| match (body.single_radius, b.shape) {
                        (Some(r), _) => r,
                        (None, Some(shape)) => shape.semi_axes().into_iter().fold(0.0, f64::max),
                        (None, None) => 0.0,
                    })
                    .fold(0.0, f64::max);
                Ok(parameters || largest > SELF_GRAVITY_SIZE)
            }
        }
    }

    fn spacing(&self) -> Result<f64, ScenarioError> {
        let r = &self.s.resolution;
        match (r.spacing, &r.particles) {
            (Some(dx), None) if dx.is_finite() && dx > 0.0 => Ok(dx),
            (Some(dx), None) => {
                Err(self.bad("resolution.spacing", format!("must be positive and finite (got {dx})")))
            }
            (None, Some(pc)) => {
                let Some(b) = self.s.bodies.iter().find(|b| b.name == pc.body) else {
                    return Err(
                        self.bad("resolution.particles.body", format!("no body is called `{}`", pc.body))
                    );
                };
                let Some(shape) = b.shape.filter(|_| b.single_particle.is_none()) else {
                    return Err(
                        self.bad("resolution.particles.body", format!("`{}` is not a lattice body", pc.body))
                    );
                };
                if pc.count < 8 {
                    return Err(self.bad(
                        "resolution.particles.count",
                        format!("must be at least 8 (got {})", pc.count),
                    ));
                }
                self.check_shape(&shape, &format!("bodies[`{}`].shape", b.name))?;
                Ok(spacing_for_count(&shape, r.lattice, pc.count))
            }
            (Some(_), Some(_)) => {
                Err(self.bad("resolution", "give either `spacing` or `particles`, not both"))
            }
            (None, None) => {
                Err(self.bad("resolution", "give `spacing` (m) or `particles = { body, count }`"))
            }
        }
    }

    fn check_shape(&self, shape: &Shape, field: &str) -> Result<(), ScenarioError> {
        if shape.semi_axes().iter().all(|a| a.is_finite() && *a > 0.0) {
            Ok(())
        } else {
            Err(self.bad(
                field,
                format!("radii and semi-axes must be positive and finite (got {:?})", shape.semi_axes()),
            ))
        }
    }

    fn material(
        &self,
        field: String,
        name: &str,
        sets: Sets,
        variant: Variant,
        materials: &mut Vec<RunMaterial>,
    ) -> Result<u16, ScenarioError> {
        let Variant { strengthless, density_scale } = variant;
        let weibull = sets.weibull.map(str::to_string);
        let rheology = sets.rheology.map(str::to_string);
        if strengthless && rheology.is_some() {
            return Err(
                self.bad(field, "rheology: a strengthless body is a fluid, it has no rheology to choose")
            );
        }
        if let Some(i) = materials.iter().position(|m| {
            m.name == name
                && m.weibull == weibull
                && m.rheology == rheology
                && m.strengthless == strengthless
                && m.density_scale == density_scale
        }) {
            return Ok(i as u16);
        }
        let mut material = load_with_sets(name, sets).map_err(|error| ScenarioError::Material {
            origin: self.origin.to_string(),
            field: field.clone(),
            error: Box::new(error),
        })?;
        if strengthless {
            material.rheology = Rheology::Fluid;
            material.fracture = Fracture::None;
            // No tension: a fluid's yield stress, zero, is its tension floor (module docs).
            material.eos =
                material.eos.without_tension().map_err(|e| self.bad(field, format!("strengthless: {e}")))?;
        }
        material.eos.scale_density(density_scale);
        materials.push(RunMaterial {
            name: name.to_string(),
            weibull,
            rheology,
            strengthless,
            density_scale,
            material,
        });
        Ok((materials.len() - 1) as u16)
    }

    fn body(
        &self,
        i: usize,
        b: &BodySpec,
        spacing: f64,
        h_over_dx: f64,
        materials: &mut Vec<RunMaterial>,
    ) -> Result<BuiltBody, ScenarioError> {
        let at = |k: &str| format!("bodies[{i}].{k}");
        if !b.energy.is_finite() || b.energy < 0.0 {
            return Err(self.bad(at("energy"), format!("must be non-negative and finite (got {})", b.energy)));
        }
        let density_scale = b.density_scale.unwrap_or(1.0);
        if !(density_scale.is_finite() && density_scale > 0.0) {
            return Err(
                self.bad(at("density_scale"), format!("must be positive and finite (got {density_scale})"))
            );
        }
        let variant = Variant { strengthless: b.strengthless, density_scale };
        for (k, v) in [("position", b.position), ("velocity", b.velocity)] {
            if let Some(v) = v {
                if !v.iter().all(|x| x.is_finite()) {
                    return Err(self.bad(at(k), "must be finite"));
                }
            }
        }
        if let Some(sp) = b.single_particle {
            if b.shape.is_some() || b.layers.is_some() {
                return Err(
                    self.bad(at("single_particle"), "a single-particle body has no `shape` or `layers`")
                );
            }
            let Some(name) = &b.material else {
                return Err(self.bad(at("material"), "a single-particle body needs a material"));
            };
            if !(sp.mass.is_finite() && sp.mass > 0.0) {
                return Err(self.bad(
                    at("single_particle.mass"),
                    format!("must be positive and finite (got {})", sp.mass),
                ));
            }
            let sets = Sets { weibull: b.weibull.as_deref(), rheology: b.rheology.as_deref() };
            let m = self.material(at("material"), name, sets, variant, materials)?;
            let rho0 = materials[m as usize]
                .material
                .eos
                .reference_density()
                .ok_or_else(|| self.bad(at("material"), "needs a solid with ρ0"))?;
            let radius = (3.0 * sp.mass / (4.0 * std::f64::consts::PI * rho0)).cbrt();
            return Ok(BuiltBody {
                points: vec![(Vector3::zeros(), 0)],
                density: vec![rho0],
                settled: None,
                scales: vec![1.0],
                layers: vec![(m, rho0, radius)],
                single_radius: Some(radius),
            });
        }
        let Some(shape) = b.shape else {
            return Err(self.bad(
                at("shape"),
                "needs `shape = { sphere = R }` or `{ spheroid = [a, b, c] }` (or `single_particle`)",
            ));
        };
        self.check_shape(&shape, &at("shape"))?;
        let specs: Vec<LayerSpec> = match (&b.material, &b.layers) {
            (Some(m), None) => {
                vec![LayerSpec {
                    material: m.clone(),
                    mass_fraction: 1.0,
                    weibull: b.weibull.clone(),
                    rheology: b.rheology.clone(),
                }]
            }
            (None, Some(layers)) if !layers.is_empty() => {
                if b.weibull.is_some() {
                    return Err(
                        self.bad(at("weibull"), "give the Weibull set per layer (`layers[k].weibull`)")
                    );
                }
                if b.rheology.is_some() {
                    return Err(
                        self.bad(at("rheology"), "give the rheology per layer (`layers[k].rheology`)")
                    );
                }
                layers.clone()
            }
            (None, Some(_)) => return Err(self.bad(at("layers"), "must not be empty")),
            (Some(_), Some(_)) => {
                return Err(self.bad(at("material"), "give either `material` or `layers`, not both"))
            }
            (None, None) => return Err(self.bad(at("material"), "needs `material` or `layers`")),
        };
        let mut layers = Vec::new();
        let mut run_layers = Vec::new();
        let mut total = 0.0;
        for (k, l) in specs.iter().enumerate() {
            let field = if b.layers.is_some() { format!("bodies[{i}].layers[{k}]") } else { at("material") };
            if !(l.mass_fraction.is_finite() && l.mass_fraction > 0.0 && l.mass_fraction <= 1.0) {
                return Err(self.bad(
                    format!("{field}.mass_fraction"),
                    format!("must lie in (0, 1] (got {})", l.mass_fraction),
                ));
            }
            total += l.mass_fraction;
            let sets = Sets { weibull: l.weibull.as_deref(), rheology: l.rheology.as_deref() };
            let m = self.material(field.clone(), &l.material, sets, variant, materials)?;
            let rho0 = materials[m as usize]
                .material
                .eos
                .reference_density()
                .ok_or_else(|| self.bad(field, "a lattice body needs a material with ρ0"))?;
            layers.push(Layer { material: m, density: rho0, mass_fraction: l.mass_fraction });
            run_layers.push((m, rho0, h_over_dx * spacing));
        }
        if (total - 1.0).abs() > 1e-9 {
            return Err(self.bad(at("layers"), format!("mass fractions must sum to 1 (got {total})")));
        }
        let phase = b.lattice_phase.unwrap_or(CENTRED_BETWEEN_NODES);
        let points = lattice_body(&shape, &layers, self.s.resolution.lattice, spacing, phase);
        if points.is_empty() {
            return Err(self.bad(at("shape"), format!("holds no lattice node at spacing {spacing} m")));
        }
        Ok(BuiltBody {
            density: points.iter().map(|p| layers[p.layer].density).collect(),
            settled: None,
            points: points.into_iter().map(|p| (p.pos, p.layer)).collect(),
            scales: layer_scales(&layers),
            layers: run_layers,
            single_radius: None,
        })
    }

    /// Puts a lattice body into hydrostatic equilibrium (module docs, "Equilibrium"): the
    /// profile of the sphere of equal volume along the normalised radius |x/a|.
    fn hydrostatic(
        &self,
        i: usize,
        body: &mut BuiltBody,
        materials: &[RunMaterial],
        gravitational_constant: f64,
    ) -> Result<(), ScenarioError> {
        let b = &self.s.bodies[i];
        let Some(shape) = b.shape.filter(|_| body.single_radius.is_none()) else {
            return Ok(());
        };
        let axes = shape.semi_axes();
        let radius = (axes[0] * axes[1] * axes[2]).cbrt();
        let layers: Vec<ProfileLayer> = body
            .layers
            .iter()
            .zip(&body.scales)
            .map(|(&(m, _, _), &scale)| ProfileLayer {
                outer_radius: scale * radius,
                eos: &materials[m as usize].material.eos,
                energy: b.energy,
            })
            .collect();
        let profile = HydrostaticProfile::solve(&layers, gravitational_constant)
            .map_err(|e| self.bad(format!("bodies[{i}]"), format!("no hydrostatic equilibrium: {e}")))?;
        for ((x, layer), rho) in body.points.iter().zip(body.density.iter_mut()) {
            let s = (0..3).map(|k| (x[k] / axes[k]).powi(2)).sum::<f64>().sqrt();
            let pressure = profile.pressure_at(s * radius);
            *rho = density_at_pressure(layers[*layer].eos, pressure, b.energy).ok_or_else(|| {
                self.bad(
                    format!("bodies[{i}]"),
                    format!("the EOS of layer {layer} gives no density at the hydrostatic {pressure:.4e} Pa"),
                )
            })?;
        }
        Ok(())
    }

    /// Puts every lattice body into equilibrium `e` (module docs, "Equilibrium").
    fn equilibrate(
        &self,
        built: &mut [BuiltBody],
        e: Equilibrium,
        materials: &[RunMaterial],
        config: &RunConfig,
        spacing: f64,
        gravitational_constant: f64,
    ) -> Result<(), ScenarioError> {
        for (i, body) in built.iter_mut().enumerate() {
            self.hydrostatic(i, body, materials, gravitational_constant)?;
            if e == Equilibrium::Relaxed {
                self.relax(i, body, materials, config, spacing)?;
            }
        }
        Ok(())
    }

    /// Relaxes a lattice body alone (module docs, "Equilibrium"), from its current points
    /// and densities, and keeps what it settled to.
    fn relax(
        &self,
        i: usize,
        body: &mut BuiltBody,
        materials: &[RunMaterial],
        config: &RunConfig,
        spacing: f64,
    ) -> Result<(), ScenarioError> {
        let b = &self.s.bodies[i];
        let Some(shape) = b.shape.filter(|_| body.single_radius.is_none()) else {
            return Ok(());
        };
        let mut p = Particles::default();
        for ((x, l), &rho) in body.points.iter().zip(&body.density) {
            let (material, _, h) = body.layers[*l];
            p.push(ParticleInit {
                pos: *x,
                vel: Vector3::zeros(),
                mass: rho * spacing.powi(3),
                density: rho,
                energy: b.energy,
                h,
                material,
                body: 0,
            });
        }
        let run_materials: Vec<Material> = materials.iter().map(|m| m.material.clone()).collect();
        let own: Vec<&Material> = body.layers.iter().map(|&(m, _, _)| &run_materials[m as usize]).collect();
        let speed = longitudinal_speed(&own).ok_or_else(|| {
            self.bad(format!("bodies[{i}]"), "relaxation needs solids with ρ0 and a bulk modulus")
        })?;
        let radius = shape.semi_axes().into_iter().fold(0.0, f64::max);
        let relaxed =
            relax(p, &run_materials, config, 2.0 * radius / speed, Relaxation::default(), self.stop)
                .map_err(|e| {
                    self.bad(format!("bodies[{i}]"), format!("the equilibrium relaxation failed: {e}"))
                })?
                .ok_or_else(|| ScenarioError::Stopped { origin: self.origin.to_owned() })?;
        for (k, point) in body.points.iter_mut().enumerate() {
            point.0 = relaxed.pos[k];
        }
        body.density = relaxed.density;
        body.settled = Some(Settled { energy: relaxed.energy, h: relaxed.h, stress: relaxed.stress });
        Ok(())
    }

    /// The impact speed in m/s (module docs, "Speeds"), for target `t`, projectile `p` and
    /// impact parameter `b` (m).
    #[allow(clippy::too_many_arguments)]
    fn speed(
        &self,
        imp: &ImpactPlacement,
        built: &[BuiltBody],
        (t, p): (usize, usize),
        b: f64,
        spacing: f64,
        materials: &[RunMaterial],
        gravitational_constant: f64,
    ) -> Result<f64, ScenarioError> {
        let scaled = match imp.speed {
            ImpactSpeed::MetresPerSecond(v) if v.is_finite() && v > 0.0 => return Ok(v),
            ImpactSpeed::MetresPerSecond(v) => {
                return Err(self.bad("impact.speed", format!("must be positive and finite (got {v})")))
            }
            ImpactSpeed::Scaled(scaled) => scaled,
        };
        let factor = match scaled {
            ScaledSpeed::EscapeSpeeds(f) | ScaledSpeed::QROverQStarRd(f) => f,
        };
        if !(factor.is_finite() && factor > 0.0) {
            return Err(
                self.bad("impact.speed", format!("the factor must be positive and finite (got {factor})"))
            );
        }
        let dv = spacing.powi(3);
        let body = |i: usize| -> (f64, f64) {
            let bb = &built[i];
            match (bb.single_radius, self.s.bodies[i].single_particle) {
                (Some(r), Some(sp)) => (sp.mass, r),
                _ => {
                    let mass = bb.density.iter().sum::<f64>() * dv;
                    (mass, (3.0 * bb.points.len() as f64 * dv / (4.0 * std::f64::consts::PI)).cbrt())
                }
            }
        };
        let ((mt, rt), (mp, rp)) = (body(t), body(p));
        match scaled {
            ScaledSpeed::EscapeSpeeds(f) => {
                Ok(f * (2.0 * gravitational_constant * (mt + mp) / (rt + rp)).sqrt())
            }
            ScaledSpeed::QROverQStarRd(f) => {
                // The target's most massive layer names its BA99 material.
                let target = &built[t];
                let mut layer_mass = vec![0.0; target.layers.len()];
                for ((_, l), rho) in target.points.iter().zip(&target.density) {
                    layer_mass[*l] += rho;
                }
                let main = (0..layer_mass.len())
                    .max_by(|&x, &y| layer_mass[x].total_cmp(&layer_mass[y]))
                    .map(|l| &materials[target.layers[l].0 as usize].material);
                let mut collision = Collision {
                    target_mass: mt,
                    projectile_mass: mp,
                    target_radius: rt,
                    projectile_radius: rp,
                    impact_speed: (2.0 * gravitational_constant * (mt + mp) / (rt + rp)).sqrt(),
                    impact_parameter: b,
                    target_density: mt / (4.0 / 3.0 * std::f64::consts::PI * rt.powi(3)),
                    target_material: main.and_then(|m| Ba99Material::for_material_name(&m.name)),
                    target_strength: main.is_some_and(|m| m.rheology != sph::Rheology::Fluid),
                    gravitational_constant,
                };
                // BA99's threshold depends on the speed (the fit nearest to it), so iterate;
                // LS12's gravity regime does not, and the first round is final.
                for _ in 0..8 {
                    let ls = leinhardt_stewart(&collision)
                        .map_err(|e| self.bad("impact.speed", format!("no LS12 threshold: {e}")))?;
                    let mu = mt * mp / (mt + mp);
                    collision.impact_speed = (2.0 * (mt + mp) * f * ls.q_star_rd_oblique / mu).sqrt();
                }
                Ok(collision.impact_speed)
            }
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn place(
        &self,
        imp: &ImpactPlacement,
        built: &[BuiltBody],
        positions: &[Vector3<f64>],
        velocities: &[Vector3<f64>],
        spacing: f64,
        materials: &[RunMaterial],
        gravitational_constant: f64,
    ) -> Result<Placement, ScenarioError> {
        let find = |name: &str, field: &str| {
            self.s
                .bodies
                .iter()
                .position(|b| b.name == name)
                .ok_or_else(|| self.bad(field, format!("no body is called `{name}`")))
        };
        let t = find(&imp.target, "impact.target")?;
        let p = find(&imp.projectile, "impact.projectile")?;
        if t == p {
            return Err(self.bad("impact.projectile", "must differ from the target"));
        }
        let pb = &self.s.bodies[p];
        if pb.position.is_some() || pb.velocity.is_some() {
            return Err(self.bad(
                format!("bodies[{p}].position"),
                "the projectile is placed by [impact]; leave out its position and velocity",
            ));
        }
        let d = Vector3::from(imp.direction);
        if !(d.iter().all(|x| x.is_finite()) && d.norm() > 0.0) {
            return Err(self.bad("impact.direction", "must be a finite, non-zero vector"));
        }
        let d = d.normalize();
        let o = Vector3::from(imp.offset_direction);
        let o = o - d * o.dot(&d);
        if !(o.iter().all(|x| x.is_finite()) && o.norm() > 1e-9) {
            return Err(self.bad("impact.offset_direction", "must be finite and not parallel to `direction`"));
        }
        let o = o.normalize();
        let radius = |i: usize| -> Option<f64> {
            match (built[i].single_radius, self.s.bodies[i].shape) {
                (Some(r), _) => Some(r),
                (None, Some(Shape::Sphere(r))) => Some(r),
                _ => None,
            }
        };
        let b = match (imp.impact_parameter, imp.angle_deg) {
            (Some(b), None) if b.is_finite() && b >= 0.0 => b,
            (Some(b), None) => {
                return Err(
                    self.bad("impact.impact_parameter", format!("must be non-negative and finite (got {b})"))
                )
            }
            (None, Some(a)) if a.is_finite() && (0.0..90.0).contains(&a) => {
                let (Some(rt), Some(rp)) = (radius(t), radius(p)) else {
                    return Err(self.bad(
                        "impact.angle_deg",
                        "needs spherical bodies (or a single particle); give `impact_parameter`",
                    ));
                };
                (rt + rp) * a.to_radians().sin()
            }
            (None, Some(a)) => {
                return Err(self.bad("impact.angle_deg", format!("must lie in [0, 90) (got {a})")))
            }
            (Some(_), Some(_)) => {
                return Err(self.bad("impact", "give either `impact_parameter` or `angle_deg`, not both"))
            }
            (None, None) => return Err(self.bad("impact", "needs `impact_parameter` (m) or `angle_deg`")),
        };
        let speed = self.speed(imp, built, (t, p), b, spacing, materials, gravitational_constant)?;
        let world = |i: usize, pos: Vector3<f64>| -> Vec<(Vector3<f64>, f64)> {
            built[i].points.iter().map(|(x, l)| (x + pos, built[i].layers[*l].2)).collect()
        };
        let target = world(t, positions[t]);
        let extent = |i: usize| {
            built[i].points.iter().map(|(x, l)| x.norm() + 2.0 * built[i].layers[*l].2).fold(0.0, f64::max)
        };
        let far = extent(t) + extent(p) + 4.0 * spacing;
        let start = positions[t] + o * b - d * far;
        let projectile = world(p, start);
        let v_rel = d * speed;
        // First interaction: the smallest t ≥ 0 with |x_pq + v t| = h_p + h_q over all pairs.
        let mut first: Option<(f64, Vector3<f64>, Vector3<f64>)> = None;
        for (xp, hp) in &projectile {
            for (xq, hq) in &target {
                let x = xp - xq;
                let s = hp + hq;
                let (a2, b2, c2) = (v_rel.norm_squared(), 2.0 * x.dot(&v_rel), x.norm_squared() - s * s);
                let disc = b2 * b2 - 4.0 * a2 * c2;
                if disc < 0.0 || b2 >= 0.0 {
                    continue;
                }
                let time = (-b2 - disc.sqrt()) / (2.0 * a2);
                if first.is_none_or(|(t0, _, _)| time < t0) {
                    first = Some((time, *xp, *xq));
                }
            }
        }
        let Some((t_hit, xp, xq)) = first else {
            return Err(
                self.bad("impact", format!("the projectile misses the target (impact parameter {b} m)"))
            );
        };
        // Start a tenth of a lattice spacing before first interaction.
        let gap_time = 0.1 * spacing / speed;
        let shift = v_rel * (t_hit - gap_time);
        let contact_point = 0.5 * ((xp + v_rel * t_hit) + xq);
        Ok(Placement {
            target: t,
            projectile: p,
            impact_parameter: b,
            speed,
            position: start + shift,
            velocity: velocities[t] + v_rel,
            start_time: -gap_time,
            contact_point,
        })
    }
}

struct Placement {
    target: usize,
    projectile: usize,
    impact_parameter: f64,
    speed: f64,
    position: Vector3<f64>,
    velocity: Vector3<f64>,
    start_time: f64,
    contact_point: Vector3<f64>,
}
