//! The Sod (1978) shock tube, J. Comput. Phys. 27, 1: an ideal gas (γ = 1.4) at rest with
//! ρ = 1, P = 1 on the left of a diaphragm and ρ = 0.125, P = 0.1 on the right, compared at
//! t = 0.2 with the exact solution of the Riemann problem (Toro 2009, "Riemann Solvers and
//! Numerical Methods for Fluid Dynamics", 3rd ed., ch. 4), computed here.
//!
//! Set-up (the issue's): a 3D tube, periodic in y and z, and periodic and mirrored along x
//! so that there are two diaphragms and no wall: x ∈ [−0.15, 1.5), the left state on
//! [−0.15, 0.5), the right state on [0.5, 1.5), diaphragms at 0.5 (analysed) and at
//! 1.5 ≡ −0.15 (its mirror image). The left slab is shorter than the right, to save
//! particles: by t = 0.2 the mirror's rarefaction head has reached −0.15 + c_L t = 0.087 and
//! its shock 1.5 − 0.350 = 1.150, well clear of everything measured (x ∈ [0.2, 1.0]) and of
//! the analysed waves (rarefaction head 0.263, shock 0.850). Equal-mass particles on simple
//! cubic lattices, so the right state's spacing is 2× the left's; variable h on; Monaghan
//! (1992) viscosity with α = 1, β = 2 (the defaults). Two deviations from a bare lattice
//! set-up, each explained where it is made: the initial density is the SPH summation
//! ([`smooth_initial_density`]), and the left state has h = 1.6 Δx ([`ETA_LEFT`]).
//!
//! Two resolutions, 50 and 100 particles across the left state's x ∈ [0, 0.5): the plateaus
//! and the shock position are checked at each, and the L1 density error must fall with
//! resolution. The fine run takes ~4× the coarse one's time (2× the particles, 2× the
//! steps), beyond what a default `cargo test` may take on two cores, so it is
//! `#[ignore]`d; run it with
//! `cargo test --release -p sph --test sod_shock_tube -- --include-ignored --nocapture`.

use nalgebra::Vector3;
use sph::domain::{Domain, Periodic};
use sph::eos::IdealGas;
use sph::lattice::{cubic_points, push_uniform, Uniform};
use sph::neighbours::neighbour_list;
use sph::{Eos, Kernel, Material, Particles, Rheology, RunConfig, Simulation, ViscositySwitch};
use std::ops::ControlFlow;
use std::sync::OnceLock;
use std::time::Instant;

/// Adiabatic index of Sod's gas (diatomic ideal gas).
const GAMMA: f64 = 1.4;
/// Sod's left and right states.
const LEFT: Gas = Gas { density: 1.0, velocity: 0.0, pressure: 1.0 };
const RIGHT: Gas = Gas { density: 0.125, velocity: 0.0, pressure: 0.1 };
/// The analysed diaphragm, the tube's ends (the mirror diaphragm) and the time of
/// comparison (Sod 1978).
const DIAPHRAGM: f64 = 0.5;
const TUBE: (f64, f64) = (-0.15, 1.5);
const T_END: f64 = 0.2;

/// The reference values quoted by the issue; [`exact_solver_reproduces_the_quoted_values`]
/// checks our solver against them.
const P_STAR: f64 = 0.30313;
const U_STAR: f64 = 0.92745;
const RHO_STAR_LEFT: f64 = 0.42632;
const RHO_STAR_RIGHT: f64 = 0.26557;
const SHOCK_POSITION: f64 = 0.8504;

/// Sampling windows (the issue's). [0.72, 0.80] lies between the contact (0.5 + 0.2 u* =
/// 0.685) and the shock (0.850); [0.52, 0.66] between the rarefaction's tail (0.486) and
/// the contact.
const PLATEAU_RIGHT: (f64, f64) = (0.72, 0.80);
const PLATEAU_LEFT: (f64, f64) = (0.52, 0.66);
/// The L1 window spans the rarefaction, the contact and the shock.
const L1_WINDOW: (f64, f64) = (0.2, 0.95);

/// Tolerances (the issue's). SPH is first-order accurate at discontinuities and smears each
/// over ~2h, so the plateaus are sampled away from them; what is left there is the
/// pressure blip that standard SPH leaves at the contact (its wings reach into both
/// windows), the post-shock ringing that α = 1, β = 2 do not fully damp, and the
/// lattice's discreteness: 3% on p*, u* and ρ*_L. ρ*_R gets 5%: its window starts 0.035
/// (~2h at the coarse resolution) from the contact, within reach of the contact's smeared
/// density jump and blip, on 1.6× fewer particles per volume than the left plateau. The
/// shock is a ramp ~2h wide, so its position is good to 2h (h on the post-shock plateau,
/// the smaller h on either side of it). The L1 error is dominated by the discontinuities,
/// where SPH converges at first order: ~2× per halving of Δx; 1.3× leaves room for a
/// pre-asymptotic regime.
const TOL_PLATEAU: f64 = 0.03;
const TOL_RHO_STAR_RIGHT: f64 = 0.05;
const SHOCK_TOL_IN_H: f64 = 2.0;
const MIN_L1_RATIO: f64 = 1.3;

/// h/Δx of the left state, above docs/physics.md's 1.2 for the cubic spline. Variable h keeps
/// h ∝ ρ^(−1/3), which tracks the particle spacing under isotropic compression, but the
/// tube's flow is planar: the left gas expands by ρ_L/ρ*_L = 2.35 along x alone, so its
/// layers end 2.35 Δx apart while h grows only 2.35^(1/3) = 1.33×, and the spacing along x
/// reaches 2.35^(2/3)/η h = 1.47 h at η = 1.2. A cubic-spline pair sum then reaches only
/// the next layer, near the edge of the kernel: on that stretched lattice the SPH
/// gradient's normalisation Σ_b V_b (x_b − x_a) ∂_x W_ab is 0.47 instead of 1
/// ([`stretched_lattice_needs_a_larger_h`]). The pressure forces within the expanded gas
/// are then too weak (by half at ρ*_L), and the contact settled with P = 0.43 on its left
/// against 0.27 on its right: at η = 1.2 the run gave p* 12–15% low, u* 12% low and ρ*_L 28–30% high at 25
/// and at 50 particles across (it does not converge away: the ratio is resolution-free). At
/// η = 1.6 the spacing along x stays below 1.10 h, where the normalisation is 0.97.
const ETA_LEFT: f64 = 1.6;
/// The right state is only compressed along x (its spacing along x falls to 0.5 h), so it
/// keeps docs/physics.md's 1.2. That also keeps the largest h, which sets the neighbour grid's
/// cells, the cross-section and so the run time, at its value for η = 1.2 throughout.
const ETA_RIGHT: f64 = 1.2;

/// One state of an ideal gas in 1D.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Gas {
    density: f64,
    velocity: f64,
    pressure: f64,
}

impl Gas {
    fn sound_speed(&self) -> f64 {
        (GAMMA * self.pressure / self.density).sqrt()
    }

    /// The same state seen in a mirror x → −x.
    fn mirrored(&self) -> Self {
        Self { velocity: -self.velocity, ..*self }
    }
}

/// The exact solution of the Riemann problem for an ideal gas (Toro 2009, §4.2–4.5): the
/// star pressure from Newton's iteration on the pressure function, then the self-similar
/// solution sampled at x/t.
struct Riemann {
    left: Gas,
    right: Gas,
    p_star: f64,
    u_star: f64,
}

impl Riemann {
    /// Toro (2009) eq. (4.5)–(4.7) for side K: f_K(p) and its derivative. A shock where
    /// p > p_K (Rankine–Hugoniot), a rarefaction otherwise (isentropic).
    fn pressure_function(p: f64, k: &Gas) -> (f64, f64) {
        let g = GAMMA;
        if p > k.pressure {
            let a = 2.0 / ((g + 1.0) * k.density);
            let b = (g - 1.0) / (g + 1.0) * k.pressure;
            let q = (a / (p + b)).sqrt();
            ((p - k.pressure) * q, q * (1.0 - 0.5 * (p - k.pressure) / (p + b)))
        } else {
            let c = k.sound_speed();
            let ratio = p / k.pressure;
            (
                2.0 * c / (g - 1.0) * (ratio.powf((g - 1.0) / (2.0 * g)) - 1.0),
                ratio.powf(-(g + 1.0) / (2.0 * g)) / (k.density * c),
            )
        }
    }

    /// Newton's iteration on f_L(p) + f_R(p) + u_R − u_L = 0 (Toro 2009, §4.3.1), started
    /// from the two-rarefaction guess (eq. 4.46), which is exact when both waves are
    /// rarefactions and close otherwise; u* from eq. (4.9).
    fn solve(left: Gas, right: Gas) -> Self {
        let g = GAMMA;
        let (cl, cr) = (left.sound_speed(), right.sound_speed());
        let z = (g - 1.0) / (2.0 * g);
        let du = right.velocity - left.velocity;
        assert!(2.0 * (cl + cr) / (g - 1.0) > du, "vacuum is generated: no star state");
        let mut p = ((cl + cr - 0.5 * (g - 1.0) * du)
            / (cl / left.pressure.powf(z) + cr / right.pressure.powf(z)))
        .powf(1.0 / z);
        for _ in 0..100 {
            let (fl, dfl) = Self::pressure_function(p, &left);
            let (fr, dfr) = Self::pressure_function(p, &right);
            let next = (p - (fl + fr + du) / (dfl + dfr)).max(1e-12 * p);
            let change = 2.0 * (next - p).abs() / (next + p);
            p = next;
            if change < 1e-14 {
                break;
            }
        }
        let (fl, _) = Self::pressure_function(p, &left);
        let (fr, _) = Self::pressure_function(p, &right);
        Self { left, right, p_star: p, u_star: 0.5 * (left.velocity + right.velocity) + 0.5 * (fr - fl) }
    }

    /// ρ behind a shock into state K at the star pressure (Toro 2009, eq. 4.50/4.57).
    fn shocked_density(&self, k: &Gas) -> f64 {
        let g6 = (GAMMA - 1.0) / (GAMMA + 1.0);
        let r = self.p_star / k.pressure;
        k.density * (r + g6) / (g6 * r + 1.0)
    }

    /// The speed of a shock into state K, moving in direction `sign` (−1 left, +1 right)
    /// relative to the gas (Toro 2009, eq. 4.52/4.59).
    fn shock_speed(&self, k: &Gas, sign: f64) -> f64 {
        let g = GAMMA;
        let r = self.p_star / k.pressure;
        k.velocity + sign * k.sound_speed() * ((g + 1.0) / (2.0 * g) * r + (g - 1.0) / (2.0 * g)).sqrt()
    }

    /// ρ*_L and ρ*_R, the densities on either side of the contact.
    fn star_densities(&self) -> (f64, f64) {
        let iso = |k: &Gas| k.density * (self.p_star / k.pressure).powf(1.0 / GAMMA);
        let side = |k: &Gas| {
            if self.p_star > k.pressure {
                self.shocked_density(k)
            } else {
                iso(k)
            }
        };
        (side(&self.left), side(&self.right))
    }

    /// The state at similarity coordinate s = (x − x₀)/t (Toro 2009, §4.5, fig. 4.14).
    fn sample(&self, s: f64) -> Gas {
        let g = GAMMA;
        let (rho_l, rho_r) = self.star_densities();
        let star = |density| Gas { density, velocity: self.u_star, pressure: self.p_star };
        // Inside a rarefaction fan of side K (sign −1 for the left, +1 for the right).
        let fan = |k: &Gas, sign: f64| {
            let c = k.sound_speed();
            let base = 2.0 / (g + 1.0) - sign * (g - 1.0) / ((g + 1.0) * c) * (k.velocity - s);
            Gas {
                density: k.density * base.powf(2.0 / (g - 1.0)),
                velocity: 2.0 / (g + 1.0) * (-sign * c + 0.5 * (g - 1.0) * k.velocity + s),
                pressure: k.pressure * base.powf(2.0 * g / (g - 1.0)),
            }
        };
        if s <= self.u_star {
            let k = &self.left;
            if self.p_star > k.pressure {
                if s <= self.shock_speed(k, -1.0) {
                    *k
                } else {
                    star(rho_l)
                }
            } else {
                let head = k.velocity - k.sound_speed();
                let tail = self.u_star - (g * self.p_star / rho_l).sqrt();
                if s <= head {
                    *k
                } else if s >= tail {
                    star(rho_l)
                } else {
                    fan(k, -1.0)
                }
            }
        } else {
            let k = &self.right;
            if self.p_star > k.pressure {
                if s >= self.shock_speed(k, 1.0) {
                    *k
                } else {
                    star(rho_r)
                }
            } else {
                let head = k.velocity + k.sound_speed();
                let tail = self.u_star + (g * self.p_star / rho_r).sqrt();
                if s >= head {
                    *k
                } else if s <= tail {
                    star(rho_r)
                } else {
                    fan(k, 1.0)
                }
            }
        }
    }
}

fn relative(value: f64, reference: f64) -> f64 {
    (value - reference).abs() / reference.abs()
}

#[test]
fn exact_solver_reproduces_the_quoted_values() {
    let r = Riemann::solve(LEFT, RIGHT);
    let (rho_l, rho_r) = r.star_densities();
    let shock = DIAPHRAGM + T_END * r.shock_speed(&RIGHT, 1.0);
    // The quoted values are rounded: agreement to half a unit of their last digit.
    for (name, got, quoted, half_unit) in [
        ("p*", r.p_star, P_STAR, 5e-6),
        ("u*", r.u_star, U_STAR, 5e-6),
        ("rho*_L", rho_l, RHO_STAR_LEFT, 5e-6),
        ("rho*_R", rho_r, RHO_STAR_RIGHT, 5e-6),
        ("shock position", shock, SHOCK_POSITION, 5e-5),
    ] {
        assert!((got - quoted).abs() <= half_unit, "{name}: solver {got}, quoted {quoted}");
    }
    // The profile is continuous across the fan's edges (1e-9 either side of an edge moves
    // the state by ~1e-9) and takes the star values on the plateaus.
    let head = -LEFT.sound_speed();
    let tail = r.u_star - (GAMMA * r.p_star / rho_l).sqrt();
    for edge in [head, tail] {
        let (a, b) = (r.sample(edge - 1e-9), r.sample(edge + 1e-9));
        assert!((a.density - b.density).abs() < 1e-6, "density at the fan edge {edge}");
        assert!((a.velocity - b.velocity).abs() < 1e-6, "velocity at the fan edge {edge}");
        assert!((a.pressure - b.pressure).abs() < 1e-6, "pressure at the fan edge {edge}");
    }
    assert_eq!(r.sample(0.5 * (r.u_star + 1.75)).density, rho_r);
    assert_eq!(r.sample(0.5 * (tail + r.u_star)).density, rho_l);
    assert_eq!(r.sample(2.0), RIGHT);
    assert_eq!(r.sample(-2.0), LEFT);
    // The mirror image (states swapped, velocities negated) has its rarefaction on the
    // right and its shock on the left: the other branches of the sampler. It must be the
    // mirror image of the solution; 1e-12 is rounding in powf.
    let m = Riemann::solve(RIGHT.mirrored(), LEFT.mirrored());
    for i in -40..=40 {
        let s = 0.05 * i as f64;
        let (a, b) = (m.sample(s), r.sample(-s).mirrored());
        assert!((a.density - b.density).abs() < 1e-12, "mirrored density at s = {s}");
        assert!((a.velocity - b.velocity).abs() < 1e-12, "mirrored velocity at s = {s}");
        assert!((a.pressure - b.pressure).abs() < 1e-12, "mirrored pressure at s = {s}");
    }
}

/// Σ_b V_b (x_b − x_a)^x ∂_x W_ab on a simple cubic lattice stretched by `stretch` along x,
/// with h = η (V)^(1/3) as variable h gives it: 1 for a consistent SPH gradient.
fn stretched_gradient_normalisation(eta: f64, stretch: f64) -> f64 {
    let kernel = Kernel::CubicSpline;
    let spacing = Vector3::new(stretch, 1.0, 1.0);
    let volume = stretch;
    let h = eta * volume.cbrt();
    let reach = |s: f64| (2.0 * h / s).ceil() as i32;
    let (nx, nt) = (reach(stretch), reach(1.0));
    let mut sum = 0.0;
    for i in -nx..=nx {
        for j in -nt..=nt {
            for k in -nt..=nt {
                let x_b = Vector3::new(i as f64, j as f64, k as f64).component_mul(&spacing);
                let r = x_b.norm();
                if r > 0.0 && r < 2.0 * h {
                    // x_ab = x_a − x_b with a at the origin.
                    sum += volume * x_b.x * kernel.gradient(&(-x_b), r, h).x;
                }
            }
        }
    }
    sum
}

/// The reason for [`ETA_LEFT`]: the left gas's lattice at ρ*_L (stretched 2.35× along x).
#[test]
fn stretched_lattice_needs_a_larger_h() {
    let stretch = LEFT.density / RHO_STAR_LEFT;
    // Unstretched, docs/physics.md's η = 1.2 is consistent to 2%.
    assert!((stretched_gradient_normalisation(1.2, 1.0) - 1.0).abs() < 0.02);
    let at_1_2 = stretched_gradient_normalisation(1.2, stretch);
    let at_1_6 = stretched_gradient_normalisation(ETA_LEFT, stretch);
    eprintln!(
        "gradient normalisation at rho*_L: {at_1_2:.3} for eta = 1.2, {at_1_6:.3} for eta = {ETA_LEFT}"
    );
    assert!(at_1_2 < 0.5, "η = 1.2: {at_1_2}");
    assert!((at_1_6 - 1.0).abs() < 0.05, "η = {ETA_LEFT}: {at_1_6}");
}

/// What one resolution measured.
#[derive(Debug)]
struct Figures {
    n_left: usize,
    particles: usize,
    steps: u64,
    wall_s: f64,
    pressure: f64,
    velocity: f64,
    rho_star_left: f64,
    rho_star_right: f64,
    shock: f64,
    /// The mean h on the post-shock plateau: the yardstick of the shock position.
    h_post_shock: f64,
    l1: f64,
    /// Under the viscosity switch: the largest α within 2h of the shock, and the largest
    /// deviation of α from its exact decay from α_max in the undisturbed gas ahead of it.
    alpha_at_shock: Option<f64>,
    alpha_decay_error: Option<f64>,
}

/// Mean of `f` over the particles whose x lies in `window`.
fn mean_over(p: &Particles, window: (f64, f64), f: impl Fn(usize) -> f64) -> f64 {
    let (sum, n) = (0..p.len())
        .filter(|&a| p.pos[a].x >= window.0 && p.pos[a].x <= window.1)
        .fold((0.0, 0usize), |(s, n), a| (s + f(a), n + 1));
    assert!(n > 0, "no particle in {window:?}");
    sum / n as f64
}

/// The shock position: where the density, averaged over bins of width `bin` along x,
/// first falls below ½(ρ*_R + ρ_R) going right from the post-shock plateau, linearly
/// interpolated between the centres of the two bins that bracket the crossing. The
/// midpoint is where a smeared but symmetric jump has its centre.
fn shock_position(p: &Particles, bin: f64, rho_star_right: f64) -> f64 {
    let (lo, hi) = (PLATEAU_RIGHT.0, 1.0);
    let n = ((hi - lo) / bin).ceil() as usize;
    let mut sum = vec![0.0; n];
    let mut count = vec![0usize; n];
    for (x, rho) in p.pos.iter().zip(&p.density) {
        if x.x >= lo && x.x < hi {
            let i = (((x.x - lo) / bin) as usize).min(n - 1);
            sum[i] += rho;
            count[i] += 1;
        }
    }
    let midpoint = 0.5 * (rho_star_right + RIGHT.density);
    let bins: Vec<(f64, f64)> = (0..n)
        .filter(|&i| count[i] > 0)
        .map(|i| (lo + (i as f64 + 0.5) * bin, sum[i] / count[i] as f64))
        .collect();
    let crossing = bins
        .windows(2)
        .find(|w| w[0].1 >= midpoint && w[1].1 < midpoint)
        .expect("the density profile crosses the shock's midpoint");
    let ((x0, r0), (x1, r1)) = (crossing[0], crossing[1]);
    x0 + (r0 - midpoint) / (r0 - r1) * (x1 - x0)
}

/// Replaces the assigned densities by the SPH summation ρ_a = Σ_b m_b W_ab (self term
/// included, pair rule of docs/physics.md), normalised by its value on the uniform lattice of
/// the particle's own state (`eta[a]` = h/Δx there), so that both states away from the
/// diaphragms keep Sod's densities exactly; then sets h_a = η_a (m_a/ρ_a)^(1/3), the
/// relation variable h keeps.
///
/// Why: the solver integrates continuity, dρ_a/dt = Σ_b m_b v_ab·∇_a W_ab, the time
/// derivative of the summation at fixed h, so the integrated density stays what the
/// particle arrangement says only if it starts so. With the bare 8:1 jump, the first layer
/// of the light gas carries ρ = 0.125 among neighbours whose summation says 0.25; the
/// momentum equation's (P_a/ρ_a²) Σ_b m_b ∇_a W_ab term then overestimates its
/// acceleration ~4-fold, the layer runs ahead of the dense gas, and its density falls
/// while its h grows: at 50 particles across, to ρ = 0.04 by t = 0.013, until h had grown
/// 2.4× and the run stopped on the periodic grid's size check. Codes that sum the density
/// start (and stay) so; it smooths the diaphragm over ~2h, within SPH's resolution. The
/// specific energy keeps each state's value, so P = (γ − 1) ρ u is smoothed with ρ.
fn smooth_initial_density(p: &mut Particles, domain: &Domain, kernel: Kernel, eta: &[f64]) {
    // Σ_n W(|n|, η) over integer offsets n: the summation density of a uniform simple cubic
    // lattice in units of m/Δx³ (1.0008 for η = 1.2, 1.0022 for η = 1.6).
    let lattice_sum = |eta: f64| {
        let reach = (2.0 * eta).ceil() as i32;
        let mut sum = 0.0;
        for i in -reach..=reach {
            for j in -reach..=reach {
                for k in -reach..=reach {
                    sum += kernel.w(Vector3::new(i as f64, j as f64, k as f64).norm(), eta);
                }
            }
        }
        sum
    };
    let list = neighbour_list(&p.pos, &p.h, domain).expect("neighbour list of the set-up");
    let density: Vec<f64> = (0..p.len())
        .map(|a| {
            let own = p.mass[a] * kernel.w(0.0, p.h[a]);
            let others: f64 = list
                .neighbours(a)
                .map(|b| {
                    let b = b as usize;
                    let r = domain.separation(&p.pos[a], &p.pos[b]).norm();
                    p.mass[b] * kernel.w(r, 0.5 * (p.h[a] + p.h[b]))
                })
                .sum();
            (own + others) / lattice_sum(eta[a])
        })
        .collect();
    for (a, &rho) in density.iter().enumerate() {
        p.h[a] = eta[a] * (p.mass[a] / rho).cbrt();
    }
    p.density = density;
}

/// Sets up the tube with `n_left` particles across x ∈ [0, 0.5), runs it to t = 0.2 and
/// measures it.
fn run(n_left: usize, viscosity_switch: Option<ViscositySwitch>) -> Figures {
    let dx_left = DIAPHRAGM / n_left as f64;
    // Equal masses: ρ_L Δx_L³ = ρ_R Δx_R³, so Δx_R = 2 Δx_L for ρ_L/ρ_R = 8.
    let dx_right = 2.0 * dx_left;
    let kernel = Kernel::CubicSpline;
    // The Verlet skin changes no bit of the result (`tests/determinism.rs`), only how wide a
    // periodic box the neighbour grid accepts: this tube keeps 0.1 rather than the default
    // so that its cross-section stays at 6 Δx_R.
    let config =
        RunConfig { kernel, variable_h: true, viscosity_switch, neighbour_skin: 0.1, ..RunConfig::default() };
    // The cross-section is a whole number of both spacings. The periodic neighbour grid
    // needs each periodic length ≥ 2 × the largest candidate reach 2 h_max (1 + skin),
    // with h_max = 1.2 Δx_R = 2.4 Δx_L (the right state; the left gas's h stays below
    // 1.6 × 1.33 Δx_L = 2.1 Δx_L): 10.6 Δx_L. 6 Δx_R = 12 Δx_L leaves 14% for h to grow.
    let width = 6.0 * dx_right;
    assert!(width >= 4.0 * ETA_RIGHT * dx_right * (1.0 + config.neighbour_skin) * 1.1);
    let domain = Domain {
        periodic: [
            Some(Periodic { lo: TUBE.0, hi: TUBE.1 }),
            Some(Periodic { lo: 0.0, hi: width }),
            Some(Periodic { lo: 0.0, hi: width }),
        ],
    };
    let energy = |g: &Gas| g.pressure / ((GAMMA - 1.0) * g.density);
    let block = |dx: f64, eta: f64, g: &Gas| Uniform {
        dx,
        h_over_dx: eta,
        density: g.density,
        energy: energy(g),
        velocity: Vector3::zeros(),
        material: 0,
        body: 0,
    };
    let mut particles = Particles::default();
    let left_points =
        cubic_points(Vector3::new(TUBE.0, 0.0, 0.0), Vector3::new(DIAPHRAGM, width, width), dx_left, |_| {
            true
        });
    push_uniform(&mut particles, &left_points, &block(dx_left, ETA_LEFT, &LEFT));
    let right_points =
        cubic_points(Vector3::new(DIAPHRAGM, 0.0, 0.0), Vector3::new(TUBE.1, width, width), dx_right, |_| {
            true
        });
    push_uniform(&mut particles, &right_points, &block(dx_right, ETA_RIGHT, &RIGHT));
    assert_eq!(particles.mass[0], *particles.mass.last().unwrap(), "equal masses");
    let mut eta = vec![ETA_LEFT; left_points.len()];
    eta.resize(particles.len(), ETA_RIGHT);
    smooth_initial_density(&mut particles, &domain, kernel, &eta);
    let gas = Material {
        name: "Sod gas".into(),
        eos: Eos::IdealGas(IdealGas { gamma: GAMMA }),
        rheology: Rheology::Fluid,
        fracture: sph::Fracture::None,
    };
    let count = particles.len();
    let mut sim = Simulation::new(particles, vec![gas], config, domain).expect("valid set-up");
    let start = Instant::now();
    sim.run(T_END, |_| ControlFlow::Continue(())).expect("the run reaches t_end");
    let wall_s = start.elapsed().as_secs_f64();

    let p = sim.particles();
    let exact = Riemann::solve(LEFT, RIGHT);
    let (_, rho_exact_right) = exact.star_densities();
    // L1 = (1/L) ∫ |ρ − ρ_exact| dx over the window, each particle standing for its volume
    // m/ρ spread over the cross-section (a plain mean over particles would weight the
    // dense left gas 8× more than the right).
    let l1 = (0..p.len())
        .filter(|&a| p.pos[a].x >= L1_WINDOW.0 && p.pos[a].x <= L1_WINDOW.1)
        .map(|a| {
            let rho_exact = exact.sample((p.pos[a].x - DIAPHRAGM) / T_END).density;
            p.mass[a] / p.density[a] * (p.density[a] - rho_exact).abs()
        })
        .sum::<f64>()
        / (width * width * (L1_WINDOW.1 - L1_WINDOW.0));
    Figures {
        n_left,
        particles: count,
        steps: sim.steps(),
        wall_s,
        pressure: mean_over(p, PLATEAU_RIGHT, |a| (GAMMA - 1.0) * p.density[a] * p.energy[a]),
        velocity: mean_over(p, PLATEAU_RIGHT, |a| p.vel[a].x),
        rho_star_left: mean_over(p, PLATEAU_LEFT, |a| p.density[a]),
        rho_star_right: mean_over(p, PLATEAU_RIGHT, |a| p.density[a]),
        shock: shock_position(p, dx_right, rho_exact_right),
        h_post_shock: mean_over(p, PLATEAU_RIGHT, |a| p.h[a]),
        l1,
        alpha_at_shock: viscosity_switch.map(|_| {
            let h = mean_over(p, PLATEAU_RIGHT, |a| p.h[a]);
            (0..p.len())
                .filter(|&a| (p.pos[a].x - SHOCK_POSITION).abs() < 2.0 * h)
                .map(|a| p.av_alpha[a])
                .fold(0.0, f64::max)
        }),
        alpha_decay_error: viscosity_switch.map(|switch| {
            // Ahead of the shock's 2h ramp (0.85 + 0.04) and short of the mirror shock's
            // precursor (its ramp reaches 1.09, where the gas moves at 1e-3), the gas is still
            // Sod's right state at rest: c and h constant, no compression.
            let c = RIGHT.sound_speed();
            (0..p.len())
                .filter(|&a| p.pos[a].x > 0.95 && p.pos[a].x < 1.05)
                .map(|a| {
                    let tau = p.h[a] / (switch.decay * c);
                    let exact =
                        switch.alpha_min + (config_alpha_max() - switch.alpha_min) * (-T_END / tau).exp();
                    (p.av_alpha[a] - exact).abs()
                })
                .fold(0.0, f64::max)
        }),
    }
}

fn report(f: &Figures) {
    eprintln!(
        "Sod, {} particles across the left state: N = {}, {} steps, {:.1} s wall (run only)",
        f.n_left, f.particles, f.steps, f.wall_s
    );
    for (name, got, exact) in [
        ("p* on [0.72, 0.80]", f.pressure, P_STAR),
        ("u* on [0.72, 0.80]", f.velocity, U_STAR),
        ("rho*_L on [0.52, 0.66]", f.rho_star_left, RHO_STAR_LEFT),
        ("rho*_R on [0.72, 0.80]", f.rho_star_right, RHO_STAR_RIGHT),
    ] {
        eprintln!("  {name:<24} {got:.5} (exact {exact:.5}, error {:.2}%)", 100.0 * relative(got, exact));
    }
    eprintln!(
        "  shock position           {:.4} (exact {SHOCK_POSITION:.4}, off by {:+.4} = {:.2} h, h = {:.4})",
        f.shock,
        f.shock - SHOCK_POSITION,
        (f.shock - SHOCK_POSITION).abs() / f.h_post_shock,
        f.h_post_shock
    );
    eprintln!("  L1 density error on [0.2, 0.95]: {:.5}", f.l1);
}

fn check(f: &Figures) {
    let n = f.n_left;
    for (name, got, exact, tol) in [
        ("p*", f.pressure, P_STAR, TOL_PLATEAU),
        ("u*", f.velocity, U_STAR, TOL_PLATEAU),
        ("rho*_L", f.rho_star_left, RHO_STAR_LEFT, TOL_PLATEAU),
        ("rho*_R", f.rho_star_right, RHO_STAR_RIGHT, TOL_RHO_STAR_RIGHT),
    ] {
        assert!(relative(got, exact) <= tol, "n = {n}: {name} = {got}, exact {exact}, tolerance {tol}");
    }
    let tol = SHOCK_TOL_IN_H * f.h_post_shock;
    assert!(
        (f.shock - SHOCK_POSITION).abs() <= tol,
        "n = {n}: shock at {}, exact {SHOCK_POSITION}, tolerance {SHOCK_TOL_IN_H} h = {tol}",
        f.shock
    );
}

/// α_max of the switch: the run's α (docs/physics.md's 1).
fn config_alpha_max() -> f64 {
    RunConfig::default().av_alpha
}

/// The coarse run, shared by both tests when they run in one process.
fn coarse() -> &'static Figures {
    static COARSE: OnceLock<Figures> = OnceLock::new();
    COARSE.get_or_init(|| {
        let f = run(50, None);
        report(&f);
        f
    })
}

#[test]
fn sod_shock_tube_coarse_matches_the_exact_solution() {
    check(coarse());
}

#[test]
#[ignore = "slow: the fine run took 8.5 min on two shared cores (the coarse one 2 min)"]
fn sod_shock_tube_fine_matches_and_converges() {
    let fine = run(100, None);
    report(&fine);
    let coarse = coarse();
    let ratio = coarse.l1 / fine.l1;
    eprintln!("  L1 ratio coarse/fine: {ratio:.3} (required ≥ {MIN_L1_RATIO})");
    check(&fine);
    assert!(
        ratio >= MIN_L1_RATIO,
        "L1 density error fell only {ratio:.3}× (coarse {}, fine {})",
        coarse.l1,
        fine.l1
    );
}

/// The same coarse tube under the Morris & Monaghan (1997) switch, which the gravity-regime
/// scenarios use: the switch must still capture the shock, so the plateaus and the shock
/// position meet the same tolerances as with fixed α = 1, β = 2. At the shock α must have
/// risen to most of α_max (its source, −∇·v ~ Δu/(2h) = 0.93/(2·0.024) ≈ 20 /s against a
/// decay rate ℓ c/h ≈ 4 /s, holds α ≥ 20/(20 + 4) α_max there; 0.5 α_max leaves room for
/// the smeared front), and ahead of the shock, where the gas is at rest, α must follow its
/// exact decay from α_max to rounding and Heun's error (1e-4 of α_max − α_min).
#[test]
fn sod_shock_tube_coarse_with_the_viscosity_switch_matches() {
    let switch = ViscositySwitch::default();
    let f = run(50, Some(switch));
    report(&f);
    let (at_shock, decay_error) = (f.alpha_at_shock.unwrap(), f.alpha_decay_error.unwrap());
    eprintln!(
        "  switch: max α within 2h of the shock {at_shock:.3}; α decay ahead of it off by {decay_error:.2e}"
    );
    check(&f);
    assert!(at_shock > 0.5 * config_alpha_max(), "α at the shock only {at_shock}");
    assert!(decay_error < 1e-4 * (config_alpha_max() - switch.alpha_min), "α decay off by {decay_error}");
}
