//! The impact geometry against hand calculations, and its invariance under swapping the
//! bodies, Galilean boosts and rotations.
//!
//! Most cases use G = 1, a target of mass 3 and radius 0.75 at rest at the origin and a
//! projectile of mass 1 and radius 0.25 (SI otherwise), so that μ = G M_tot = 4 and
//! R = R_t + R_p = 1; v_esc = sqrt(2μ/R) = sqrt(8). The hand calculations use the
//! classical forms of Kepler's equation for each conic (Murray & Dermott 1999, ch. 2;
//! Barker's equation for the parabola), independent of the universal variables the code
//! uses, and, where they would only repeat the code's algebra, a Runge–Kutta integration of
//! r̈ = −μ r/r³. Closed form against closed form agrees to rounding (a few 1e-15 relative;
//! we allow 1e-12); RK4 with 20,000 steps over a few time units has a truncation error near
//! 1e-13 of the state, and we allow 1e-9.

use impact::encounter::{parse_batch, BodyId, BodySpec, ImpactSpec, RecordType, UnitSystem};
use impact::geometry::{GeometryError, ImpactGeometry};
use nalgebra::{Rotation3, Unit, Vector3};

const MU: f64 = 4.0;
const T0: f64 = 10.0;

fn body(name: &str, m: f64, r: f64, x: Vector3<f64>, v: Vector3<f64>) -> BodySpec {
    BodySpec {
        id: BodyId { name: Some(name.to_string()), hash: None },
        m,
        r,
        r_physical: None,
        r_physical_from: None,
        x,
        v,
        water_mass_fraction: 0.0,
        layers: None,
    }
}

/// The target at rest at the origin, the projectile at `r0` with `v0`, at t = 10 s, G = 1.
fn spec(r0: [f64; 3], v0: [f64; 3]) -> ImpactSpec {
    ImpactSpec {
        index: 0,
        id: None,
        record_type: RecordType::Collision,
        t: Some(T0),
        t_si: Some(T0),
        units: UnitSystem::si(),
        g_si: 1.0,
        g_record: 1.0,
        bodies: [
            body("target", 3.0, 0.75, Vector3::zeros(), Vector3::zeros()),
            body("projectile", 1.0, 0.25, Vector3::from(r0), Vector3::from(v0)),
        ],
    }
}

fn geometry(r0: [f64; 3], v0: [f64; 3]) -> ImpactGeometry {
    ImpactGeometry::from_spec(&spec(r0, v0)).unwrap()
}

fn close(a: f64, b: f64, tol: f64, what: &str) {
    assert!(
        (a - b).abs() <= tol * b.abs().max(1e-300),
        "{what}: {a} against {b} (rel {:.2e})",
        (a - b).abs() / b.abs()
    );
}

fn close_v(a: &Vector3<f64>, b: &Vector3<f64>, tol: f64, what: &str) {
    assert!((a - b).norm() <= tol * b.norm().max(1.0), "{what}: {a:?} against {b:?}");
}

/// Time from pericentre to distance r (s) on a hyperbola or a radial hyperbola: with
/// a = 1/α < 0, r = a(1 − e cosh H), τ = sqrt(−a³/μ)(e sinh H − H).
fn hyperbolic_tau(r: f64, alpha: f64, e: f64) -> f64 {
    let a = 1.0 / alpha;
    let h = ((1.0 - r / a) / e).acosh();
    (-a.powi(3) / MU).sqrt() * (e * h.sinh() - h)
}

/// The same on an ellipse, α > 0: r = a(1 − e cos E), τ = sqrt(a³/μ)(E − e sin E), E in [0, π].
fn elliptic_tau(r: f64, alpha: f64, e: f64) -> f64 {
    let a = 1.0 / alpha;
    let big_e = ((1.0 - r / a) / e).acos();
    (a.powi(3) / MU).sqrt() * (big_e - e * big_e.sin())
}

/// α = 2/r − v²/μ and e = sqrt(1 − α h²/μ) of a planar state.
fn alpha_e(r0: [f64; 3], v0: [f64; 3]) -> (f64, f64) {
    let (r, v) = (Vector3::from(r0), Vector3::from(v0));
    let alpha = 2.0 / r.norm() - v.norm_squared() / MU;
    (alpha, (1.0 - alpha * r.cross(&v).norm_squared() / MU).sqrt())
}

/// Classical RK4 on r̈ = −μ r/|r|³ over `t` (negative: backwards) in `n` steps.
fn rk4(mut r: Vector3<f64>, mut v: Vector3<f64>, t: f64, n: usize) -> (Vector3<f64>, Vector3<f64>) {
    let acc = |r: &Vector3<f64>| -MU * r / r.norm().powi(3);
    let h = t / n as f64;
    for _ in 0..n {
        let (k1r, k1v) = (v, acc(&r));
        let (k2r, k2v) = (v + 0.5 * h * k1v, acc(&(r + 0.5 * h * k1r)));
        let (k3r, k3v) = (v + 0.5 * h * k2v, acc(&(r + 0.5 * h * k2r)));
        let (k4r, k4v) = (v + h * k3v, acc(&(r + h * k3r)));
        r += h / 6.0 * (k1r + 2.0 * k2r + 2.0 * k3r + k4r);
        v += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
    }
    (r, v)
}

fn dt_contact(g: &ImpactGeometry) -> f64 {
    g.recorded.contact_time_si.unwrap() - T0
}

/// The recorded contact state (SPH frame) back in record axes.
fn contact_in_record(g: &ImpactGeometry) -> (Vector3<f64>, Vector3<f64>) {
    let f = g.frame.as_ref().unwrap();
    let rt = f.rotation.transpose();
    (rt * f.recorded_contact.position, rt * f.recorded_contact.velocity)
}

/// Head-on from r = 10 at 3 toward the target: ε = 9/2 − 4/10 = 4.1, v_imp = sqrt(2(ε + μ/R))
/// = sqrt(16.2) = 4.02492; θ = 0, b = 0; v_imp/v_esc = sqrt(16.2/8) = 1.42302;
/// Q_R = ½ (3/4)(16.2)/4 = 1.51875. Radial hyperbola (e = 1, α = −2.05): the time from
/// r = 10 to r = 1 is τ(10) − τ(1) = 0.170349 × (17.7161 − 1.10114) = 2.83033 s.
#[test]
fn head_on() {
    let (r0, v0) = ([10.0, 0.0, 0.0], [-3.0, 0.0, 0.0]);
    let g = geometry(r0, v0);
    let (alpha, e) = alpha_e(r0, v0);
    assert_eq!(e, 1.0);
    assert!(g.contact && g.recorded.contact && g.physical.contact);
    close(g.recorded.impact_speed.unwrap(), 16.2_f64.sqrt(), 1e-14, "v_imp");
    assert_eq!(g.recorded.impact_angle_deg.unwrap(), 0.0);
    assert_eq!(g.recorded.b_over_rsum.unwrap(), 0.0);
    close(g.recorded.v_imp_over_v_esc.unwrap(), (16.2_f64 / 8.0).sqrt(), 1e-14, "v/v_esc");
    close(g.recorded.q_r.unwrap(), 1.51875, 1e-14, "Q_R");
    close(g.mass_ratio, 1.0 / 3.0, 1e-15, "γ");
    let expected = hyperbolic_tau(10.0, alpha, 1.0) - hyperbolic_tau(1.0, alpha, 1.0);
    close(expected, 2.83033, 1e-5, "hand value");
    close(dt_contact(&g), expected, 1e-12, "contact time");
    // The start state at separation 5: (5, 0, 0) moving at sqrt(2(ε + μ/5)) = sqrt(9.8) along −x,
    // τ(5) − τ(1) before contact; the target holds 1/4 of the offset, the projectile 3/4.
    let s = g.start_state(5.0).unwrap();
    close_v(&s.relative.position, &Vector3::new(5.0, 0.0, 0.0), 1e-14, "start position");
    close_v(&s.relative.velocity, &Vector3::new(-9.8_f64.sqrt(), 0.0, 0.0), 1e-14, "start velocity");
    close(
        s.time_before_contact,
        hyperbolic_tau(5.0, alpha, 1.0) - hyperbolic_tau(1.0, alpha, 1.0),
        1e-12,
        "start time",
    );
    close_v(&s.positions[0], &Vector3::new(-1.25, 0.0, 0.0), 1e-14, "target");
    close_v(&s.positions[1], &Vector3::new(3.75, 0.0, 0.0), 1e-14, "projectile");
}

/// 45°: from r = 5 with v = (−sqrt(5.85), 0.5): h = 2.5, ε = (5.85 + 0.25)/2 − 4/5 = 2.25, so
/// v_imp = sqrt(2(2.25 + 4)) = sqrt(12.5) and sin θ = h/(R v_imp) = 2.5/sqrt(12.5) = 1/√2.
/// α = −2ε/μ = −1.125, p = h²/μ = 1.5625, e = sqrt(1 + 1.125 × 1.5625) = 1.66067.
#[test]
fn forty_five_degrees() {
    let (r0, v0) = ([5.0, 0.0, 0.0], [-5.85_f64.sqrt(), 0.5, 0.0]);
    let g = geometry(r0, v0);
    let (alpha, e) = alpha_e(r0, v0);
    close(g.recorded.impact_angle_deg.unwrap(), 45.0, 1e-13, "θ");
    close(g.recorded.b_over_rsum.unwrap(), 0.5_f64.sqrt(), 1e-14, "b/R");
    close(g.recorded.impact_parameter.unwrap(), 0.5_f64.sqrt(), 1e-14, "b");
    close(g.recorded.impact_speed.unwrap(), 12.5_f64.sqrt(), 1e-14, "v_imp");
    close(g.orbit.specific_energy, 2.25, 1e-14, "ε");
    let dt = hyperbolic_tau(5.0, alpha, e) - hyperbolic_tau(1.0, alpha, e);
    close(dt_contact(&g), dt, 1e-12, "contact time");
    // RK4 from the record for that time lands on the contact state.
    let (r, v) = rk4(Vector3::from(r0), Vector3::from(v0), dt, 20_000);
    close(r.norm(), 1.0, 1e-9, "|r| at contact (RK4)");
    let (rc, vc) = contact_in_record(&g);
    close_v(&rc, &r, 1e-9, "contact position");
    close_v(&vc, &v, 1e-9, "contact velocity");
    // In the SPH frame: (R cos θ, R sin θ, 0), (−v_imp, 0, 0).
    let f = g.frame.as_ref().unwrap();
    let s = 0.5_f64.sqrt();
    close_v(&f.recorded_contact.position, &Vector3::new(s, s, 0.0), 1e-12, "SPH contact position");
    close_v(&f.recorded_contact.velocity, &Vector3::new(-12.5_f64.sqrt(), 0.0, 0.0), 1e-12, "SPH velocity");
    assert!((f.rotation * f.rotation.transpose() - nalgebra::Matrix3::identity()).norm() < 1e-15);
    assert!((f.rotation.determinant() - 1.0).abs() < 1e-15);
}

/// Grazing: from r = 5 with v = (−v_r, 0.8): h = 4; for sin θ = h/(R v_imp) = 0.99 we need
/// v_imp² = (4/0.99)² = 16.324864 = 2(ε + 4), so ε = 4.162432 and v_r² = 2ε + 2μ/5 − 0.8² =
/// 9.284864; θ = asin 0.99 = 81.8903°.
/// And the edge itself: a record at pericentre q = R(1 ∓ 1e-9) touches, or misses.
#[test]
fn grazing() {
    let vr2 = (4.0 / 0.99_f64).powi(2) - 8.0 + 1.6 - 0.64;
    let (r0, v0) = ([5.0, 0.0, 0.0], [-vr2.sqrt(), 0.8, 0.0]);
    let g = geometry(r0, v0);
    close(g.recorded.b_over_rsum.unwrap(), 0.99, 1e-13, "b/R");
    close(g.recorded.impact_angle_deg.unwrap(), 0.99_f64.asin().to_degrees(), 1e-12, "θ");
    close(g.recorded.impact_speed.unwrap(), 4.0 / 0.99, 1e-14, "v_imp");
    let (alpha, e) = alpha_e(r0, v0);
    close(
        dt_contact(&g),
        hyperbolic_tau(5.0, alpha, e) - hyperbolic_tau(1.0, alpha, e),
        1e-12,
        "contact time",
    );

    let touching = geometry([1.0 - 1e-9, 0.0, 0.0], [0.0, 3.0, 0.0]);
    assert!(touching.contact);
    // The record is at pericentre inside R: contact was just before, at θ near 90°:
    // cos θ = |v_r|/v at R, v_r² = v² − (h/R)² with h = 3(1 − 1e-9): about 1e-4.
    let theta = touching.recorded.impact_angle_deg.unwrap();
    assert!(theta > 89.99 && theta < 90.0, "{theta}");
    let dt = dt_contact(&touching);
    assert!(dt < 0.0 && dt > -1e-4, "{dt}");
    let missing = geometry([1.0 + 1e-9, 0.0, 0.0], [0.0, 3.0, 0.0]);
    assert!(!missing.contact);
    close(missing.orbit.conic.q, 1.0 + 1e-9, 1e-15, "q");
}

/// A hyperbolic flyby: from r = 5 with v = (−2.4, 1.2): h = 6, ε = 7.2/2 − 0.8 = 2.8,
/// α = −1.4, p = 36/4 = 9, e = sqrt(1 + 1.4 × 9) = 3.68782, q = 9/4.68782 = 1.91987 > 1:
/// no contact; closest approach at t + τ(5) at speed h/q = 3.12521.
#[test]
fn hyperbolic_flyby_misses() {
    let (r0, v0) = ([5.0, 0.0, 0.0], [-2.4, 1.2, 0.0]);
    let g = geometry(r0, v0);
    assert!(!g.contact && !g.recorded.contact && !g.physical.contact);
    assert!(g.frame.is_none() && g.recorded.impact_speed.is_none() && g.recorded.contact_time.is_none());
    let e = 13.6_f64.sqrt();
    close(g.orbit.conic.e, e, 1e-14, "e");
    close(g.orbit.conic.q, 9.0 / (1.0 + e), 1e-14, "q");
    close(g.orbit.pericentre_speed.unwrap(), 6.0 * (1.0 + e) / 9.0, 1e-14, "v_q");
    close(g.orbit.pericentre_time_si - T0, hyperbolic_tau(5.0, -1.4, e), 1e-12, "pericentre time");
    assert!(matches!(g.start_state(3.0), Err(GeometryError::NoContact { .. })));
}

/// Near-parabolic: from r = 8 with |v| = 1 = sqrt(2μ/8), the escape speed: α = 0 to rounding.
/// h = 8 × 0.1 = 0.8, p = 0.16. Barker's equation: with D = tan(f/2), r = (p/2)(1 + D²),
/// τ = ½ sqrt(p³/μ)(D + D³/3); inbound D < 0: D(8) = −sqrt(99), D(1) = −sqrt(11.5).
/// v_imp = v_esc: v_imp/v_esc = 1; sin θ = h/(R sqrt(8)) = 0.282843.
#[test]
fn near_parabolic() {
    let barker = |r: f64| {
        let p = 0.16_f64;
        let d = -(2.0 * r / p - 1.0).sqrt();
        0.5 * (p.powi(3) / MU).sqrt() * (d + d.powi(3) / 3.0)
    };
    let expected = barker(1.0) - barker(8.0);
    let v = |scale: f64| [-0.99_f64.sqrt() * scale, 0.1 * scale, 0.0];
    let g = geometry([8.0, 0.0, 0.0], v(1.0));
    assert!(g.orbit.conic.alpha.abs() < 1e-16, "{}", g.orbit.conic.alpha);
    close(dt_contact(&g), expected, 1e-12, "Barker");
    close(g.recorded.v_imp_over_v_esc.unwrap(), 1.0, 1e-14, "v/v_esc");
    close(g.recorded.b_over_rsum.unwrap(), 0.8 / 8.0_f64.sqrt(), 1e-13, "b/R");
    // Just bound and just unbound (α = ∓5e-8): the time moves by O(αr) ~ 4e-7 relative, and
    // smoothly: the two sides average to Barker's value to second order (below 1e-10).
    let bound = geometry([8.0, 0.0, 0.0], v(1.0 - 1e-7));
    let unbound = geometry([8.0, 0.0, 0.0], v(1.0 + 1e-7));
    assert!(bound.orbit.bound && !unbound.orbit.bound);
    close(dt_contact(&bound), expected, 1e-5, "just bound");
    close(dt_contact(&unbound), expected, 1e-5, "just unbound");
    close(0.5 * (dt_contact(&bound) + dt_contact(&unbound)), expected, 1e-10, "mean of both sides");
    // RK4 agrees at the parabola.
    let (r, _) = rk4(Vector3::new(8.0, 0.0, 0.0), Vector3::from(v(1.0)), expected, 20_000);
    close(r.norm(), 1.0, 1e-9, "RK4 |r|");
}

/// Bound: from r = 3 with v = (−0.8, 0.3): ε = 0.73/2 − 4/3 = −0.968333, α = 2/3 − 0.73/4 =
/// 0.484167, a = 2.06540, h = 0.9, p = 0.2025, e = sqrt(1 − αp) = 0.949714, q = 0.103861 < 1,
/// apocentre a(1 + e) = 4.02694. Kepler's equation on the inbound leg: τ(3) − τ(1).
#[test]
fn bound_orbit() {
    let (r0, v0) = ([3.0, 0.0, 0.0], [-0.8, 0.3, 0.0]);
    let g = geometry(r0, v0);
    let (alpha, e) = alpha_e(r0, v0);
    assert!(g.orbit.bound && g.contact);
    close(alpha, 0.484_166_666_666_666_7, 1e-15, "α");
    close(g.orbit.apocentre.unwrap(), (1.0 + e) / alpha, 1e-14, "apocentre");
    close(g.orbit.apocentre.unwrap(), 4.02694, 1e-5, "hand apocentre");
    close(dt_contact(&g), elliptic_tau(3.0, alpha, e) - elliptic_tau(1.0, alpha, e), 1e-12, "contact time");
    close(g.recorded.v_imp_over_v_esc.unwrap(), (1.0 - alpha / 2.0).sqrt(), 1e-14, "v/v_esc");
    // The start must lie below the apocentre.
    let apo = g.max_start_separation().unwrap();
    assert!(matches!(g.start_state(apo * 1.001), Err(GeometryError::BeyondApocentre { .. })));
    let s = g.start_state(apo * 0.999).unwrap();
    close(
        s.time_before_contact,
        elliptic_tau(apo * 0.999, alpha, e) - elliptic_tau(1.0, alpha, e),
        1e-9,
        "start time",
    );
    let s = g.start_state(apo).unwrap();
    close(s.relative.position.norm(), apo, 1e-12, "at the apocentre");

    // Radial free fall from rest at r = 3 (zero angular momentum): a = 1.5, e = 1,
    // r = a(1 − cos E) from E = −π; at r = 1, cos E = 1/3: Δt = sqrt(a³/μ)(E − sin E + π).
    let g = geometry([3.0, 0.0, 0.0], [0.0; 3]);
    let big_e = -(1.0_f64 / 3.0).acos();
    let expected = (1.5_f64.powi(3) / MU).sqrt() * (big_e - big_e.sin() + std::f64::consts::PI);
    close(dt_contact(&g), expected, 1e-12, "free fall");
    close(g.recorded.impact_speed.unwrap(), (MU * (2.0 - 2.0 / 3.0)).sqrt(), 1e-14, "free-fall speed");
    assert_eq!(g.recorded.impact_angle_deg.unwrap(), 0.0);
}

/// The 45° orbit recorded after the pass, outbound at r = 5 (REBOUND's `line` search): the
/// contact was τ(5) + τ(1) before the record, at the same 45° and sqrt(12.5).
#[test]
fn record_taken_after_the_pass() {
    let (r0, v0) = ([5.0, 0.0, 0.0], [5.85_f64.sqrt(), 0.5, 0.0]);
    let g = geometry(r0, v0);
    let (alpha, e) = alpha_e(r0, v0);
    close(g.recorded.impact_angle_deg.unwrap(), 45.0, 1e-13, "θ");
    close(g.recorded.impact_speed.unwrap(), 12.5_f64.sqrt(), 1e-14, "v_imp");
    let expected = -(hyperbolic_tau(5.0, alpha, e) + hyperbolic_tau(1.0, alpha, e));
    close(dt_contact(&g), expected, 1e-12, "contact time");
    // RK4 backwards reaches the inbound contact.
    let (r, v) = rk4(Vector3::from(r0), Vector3::from(v0), expected, 20_000);
    close(r.norm(), 1.0, 1e-9, "RK4 |r|");
    assert!(r.dot(&v) < 0.0, "inbound");
    let (rc, vc) = contact_in_record(&g);
    close_v(&rc, &r, 1e-9, "contact position");
    close_v(&vc, &v, 1e-9, "contact velocity");
}

/// The 45° orbit recorded inside contact (REBOUND's `direct`): at r = 0.8, v² = 2(2.25 + 5) =
/// 14.5, v_t = h/r = 3.125, |v_r| = sqrt(14.5 − 9.765625) = sqrt(4.734375). Receding, the
/// contact was τ(0.8) + τ(1) before; still approaching, τ(1) − τ(0.8) before.
#[test]
fn overlapping_record() {
    let vr = 4.734375_f64.sqrt();
    for (sign, name) in [(1.0, "receding"), (-1.0, "approaching")] {
        let (r0, v0) = ([0.8, 0.0, 0.0], [sign * vr, 3.125, 0.0]);
        let g = geometry(r0, v0);
        let (alpha, e) = alpha_e(r0, v0);
        close(g.recorded.impact_angle_deg.unwrap(), 45.0, 1e-12, name);
        close(g.recorded.impact_speed.unwrap(), 12.5_f64.sqrt(), 1e-14, name);
        let expected = -(hyperbolic_tau(1.0, alpha, e) + sign * hyperbolic_tau(0.8, alpha, e));
        close(dt_contact(&g), expected, 1e-12, name);
        let (rc, _) = contact_in_record(&g);
        close(rc.norm(), 1.0, 1e-12, name);
    }
}

/// Inflated radii: the 45° record with physical radii 1/3 of the recorded ones (R_phys = 1/3).
/// Same energy: v_imp = sqrt(2(2.25 + 12)) = sqrt(28.5); same b/R, so 45°; same contact time.
#[test]
fn physical_geometry_of_inflated_bodies() {
    let (r0, v0) = ([5.0, 0.0, 0.0], [-5.85_f64.sqrt(), 0.5, 0.0]);
    let mut s = spec(r0, v0);
    s.bodies[0].r_physical = Some(0.25);
    s.bodies[1].r_physical = Some(0.25 / 3.0);
    let g = ImpactGeometry::from_spec(&s).unwrap();
    let (rec, phys) = (&g.recorded, &g.physical);
    close(rec.impact_speed.unwrap(), 12.5_f64.sqrt(), 1e-14, "recorded v");
    close(phys.radius_sum, 1.0 / 3.0, 1e-15, "R_phys");
    close(phys.impact_speed.unwrap(), 28.5_f64.sqrt(), 1e-14, "physical v");
    close(phys.impact_angle_deg.unwrap(), 45.0, 1e-13, "physical θ");
    close(phys.v_imp_over_v_esc.unwrap(), (28.5_f64 / 24.0).sqrt(), 1e-14, "physical v/v_esc");
    close(phys.impact_parameter.unwrap(), 0.5_f64.sqrt() / 3.0, 1e-14, "physical b");
    assert_eq!(phys.contact_time_si, rec.contact_time_si);
    assert!(phys.q_r.unwrap() > rec.q_r.unwrap());

    // A start state at twice the contact separation keeps ε = 2.25 and the physical h =
    // R v sin θ = (1/3) sqrt(28.5)/√2; RK4 carries it onto the physical contact state.
    let st = g.start_state(2.0 / 3.0).unwrap();
    let (r, v) = (st.relative.position, st.relative.velocity);
    close(r.norm(), 2.0 / 3.0, 1e-14, "separation");
    close(0.5 * v.norm_squared() - MU / r.norm(), 2.25, 1e-13, "ε");
    close(r.cross(&v).z, 28.5_f64.sqrt() / 3.0 * 0.5_f64.sqrt(), 1e-13, "h_phys");
    assert!(r.dot(&v) < 0.0 && st.time_before_contact > 0.0);
    let (rc, vc) = rk4(r, v, st.time_before_contact, 20_000);
    let f = g.frame.as_ref().unwrap();
    close_v(&rc, &f.physical_contact.position, 1e-9, "reaches physical contact");
    close_v(&vc, &f.physical_contact.velocity, 1e-9, "physical contact velocity");
    // Centre-of-mass frame: Σ m x = Σ m v = 0.
    close_v(&(3.0 * st.positions[0] + st.positions[1]), &Vector3::zeros(), 1e-15, "COM");
    close_v(&(3.0 * st.velocities[0] + st.velocities[1]), &Vector3::zeros(), 1e-15, "momentum");
    close_v(&(st.positions[1] - st.positions[0]), &r, 1e-15, "relative");
    assert!(matches!(g.start_state(0.3), Err(GeometryError::InsideContact { .. })));

    // Contact is decided on the recorded radii: a flyby at q = 1.92 stays a flyby even when
    // the physical bodies (R_phys = 3) would touch.
    let mut s = spec([5.0, 0.0, 0.0], [-2.4, 1.2, 0.0]);
    s.bodies[0].r_physical = Some(2.0);
    s.bodies[1].r_physical = Some(1.0);
    let g = ImpactGeometry::from_spec(&s).unwrap();
    assert!(!g.contact && !g.physical.contact);
}

/// A general 3-D record with both bodies moving.
fn general() -> ImpactSpec {
    let xt = Vector3::new(0.3, -0.2, 0.1);
    let vt = Vector3::new(0.05, 0.02, -0.01);
    let mut s = spec([0.0; 3], [0.0; 3]);
    s.bodies[0].x = xt;
    s.bodies[0].v = vt;
    s.bodies[1].x = xt + Vector3::new(4.0, 1.2, -0.7);
    s.bodies[1].v = vt + Vector3::new(-2.0, -0.3, 0.4);
    s.bodies[0].r_physical = Some(0.5);
    s
}

/// Everything that does not depend on the record's frame, relative to its scale.
fn assert_same_geometry(a: &ImpactGeometry, b: &ImpactGeometry, tol: f64, what: &str) {
    assert!(a.contact && b.contact, "{what}");
    for (pa, pb, part) in [(&a.recorded, &b.recorded, "recorded"), (&a.physical, &b.physical, "physical")] {
        let w = format!("{what}, {part}");
        close(pa.impact_speed.unwrap(), pb.impact_speed.unwrap(), tol, &w);
        close(pa.impact_angle_deg.unwrap(), pb.impact_angle_deg.unwrap(), tol, &w);
        close(pa.b_over_rsum.unwrap(), pb.b_over_rsum.unwrap(), tol, &w);
        close(pa.v_imp_over_v_esc.unwrap(), pb.v_imp_over_v_esc.unwrap(), tol, &w);
        close(pa.q_r.unwrap(), pb.q_r.unwrap(), tol, &w);
        close(pa.contact_time_si.unwrap(), pb.contact_time_si.unwrap(), tol, &w);
    }
    close(a.mass_ratio, b.mass_ratio, tol, what);
    close(a.orbit.conic.q, b.orbit.conic.q, tol, what);
    close(a.orbit.specific_energy, b.orbit.specific_energy, tol, what);
    let (fa, fb) = (a.frame.as_ref().unwrap(), b.frame.as_ref().unwrap());
    close_v(&fa.recorded_contact.position, &fb.recorded_contact.position, tol, what);
    close_v(&fa.recorded_contact.velocity, &fb.recorded_contact.velocity, tol, what);
    let (sa, sb) = (a.start_state(3.0).unwrap(), b.start_state(3.0).unwrap());
    close_v(&sa.relative.position, &sb.relative.position, tol, what);
    close(sa.time_before_contact, sb.time_before_contact, tol, what);
}

#[test]
fn invariance() {
    let s = general();
    let g = ImpactGeometry::from_spec(&s).unwrap();
    assert!(g.contact && g.orbit.conic.q < 1.0);

    // Swapping the bodies: the target (the heavier) is the same body, so even the frame is.
    let mut swapped = s.clone();
    swapped.bodies.swap(0, 1);
    let gs = ImpactGeometry::from_spec(&swapped).unwrap();
    assert_eq!((gs.target, gs.projectile), (1, 0));
    assert_same_geometry(&g, &gs, 1e-14, "swapped");
    assert!((g.frame.as_ref().unwrap().rotation - gs.frame.as_ref().unwrap().rotation).norm() < 1e-14);

    // A Galilean boost: x → x + X0 + V t, v → v + V. The relative state rounds at the
    // positions' scale (|X0| = 100 against |r| = 4: 1e-14 relative).
    let (x0, vb) = (Vector3::new(100.0, -50.0, 20.0), Vector3::new(7.0, -3.0, 2.0));
    let mut boosted = s.clone();
    for b in &mut boosted.bodies {
        b.x += x0 + vb * T0;
        b.v += vb;
    }
    let gb = ImpactGeometry::from_spec(&boosted).unwrap();
    assert_same_geometry(&g, &gb, 1e-12, "boosted");
    close_v(&gb.centre_of_mass.position, &(g.centre_of_mass.position + x0 + vb * T0), 1e-15, "COM x");
    close_v(&gb.centre_of_mass.velocity, &(g.centre_of_mass.velocity + vb), 1e-15, "COM v");

    // A rotation Q of the record: the SPH frame is the same, so R' = R Qᵀ.
    let q = Rotation3::from_axis_angle(&Unit::new_normalize(Vector3::new(1.0, 2.0, 3.0)), 0.7);
    let mut rotated = s.clone();
    for b in &mut rotated.bodies {
        b.x = q * b.x;
        b.v = q * b.v;
    }
    let gr = ImpactGeometry::from_spec(&rotated).unwrap();
    assert_same_geometry(&g, &gr, 1e-12, "rotated");
    let r_expected = g.frame.as_ref().unwrap().rotation * q.matrix().transpose();
    assert!((gr.frame.as_ref().unwrap().rotation - r_expected).norm() < 1e-13);

    // Mapping back: the start state's bodies, put in the record frame at the record time,
    // have the pair's centre of mass there.
    let st = g.start_state(3.0).unwrap();
    let (x_t, v_t) = g.to_record(&st.positions[0], &st.velocities[0]);
    let (x_p, v_p) = g.to_record(&st.positions[1], &st.velocities[1]);
    close_v(&((3.0 * x_t + x_p) / 4.0), &g.centre_of_mass.position, 1e-15, "COM back");
    close_v(&((3.0 * v_t + v_p) / 4.0), &g.centre_of_mass.velocity, 1e-15, "COM velocity back");
}

/// Through the whole record path: two embryos in au/day/M☉ (REBOUND units) against the same
/// record in SI give one geometry, and its contact time in the record's units.
#[test]
fn geometry_of_a_parsed_record() {
    let au = 149_597_870_700.0;
    let day = 86_400.0;
    let msun = 1.327_124_400_419_393_8e20 / impact::encounter::REBOUND_G_SI;
    let (r1, r2) = (4e-5, 2e-5);
    let astro = format!(
        r#"{{"record_type": "collision", "t": 2000.0, "units": ["au", "day", "msun"], "G": 2.959122082855911e-4,
            "bodies": [{{"name": "a", "m": 3e-6, "r": {r1}, "x": [1.0, 0.0, 0.0], "v": [0.0, 0.0172, 0.0]}},
                       {{"name": "b", "m": 1e-7, "r": {r2}, "x": [1.0002, 0.00003, 0.0], "v": [-0.0001, 0.0172, 0.0]}}]}}"#
    );
    let si = serde_json::json!({"record_type": "collision", "t_SI": 2000.0 * day, "bodies": [
        {"name": "a", "m_SI": 3e-6 * msun, "r_SI": r1 * au, "x_SI": [au, 0.0, 0.0], "v_SI": [0.0, 0.0172 * au / day, 0.0]},
        {"name": "b", "m_SI": 1e-7 * msun, "r_SI": r2 * au, "x_SI": [1.0002 * au, 0.00003 * au, 0.0], "v_SI": [-0.0001 * au / day, 0.0172 * au / day, 0.0]}
    ]})
    .to_string();
    let ga = ImpactGeometry::from_spec(parse_batch(&astro).unwrap().specs().next().unwrap()).unwrap();
    let gs = ImpactGeometry::from_spec(parse_batch(&si).unwrap().specs().next().unwrap()).unwrap();
    assert!(ga.contact);
    // The record's G (given to 16 digits) against REBOUND's G_SI: the same to ~1e-15, and the
    // relative positions lose 4 digits to the 1 au offset.
    let (a, b) = (&ga.recorded, &gs.recorded);
    close(a.impact_speed.unwrap(), b.impact_speed.unwrap(), 1e-10, "v_imp");
    close(a.impact_angle_deg.unwrap(), b.impact_angle_deg.unwrap(), 1e-10, "θ");
    close(a.contact_time_si.unwrap(), b.contact_time_si.unwrap(), 1e-12, "contact time");
    close(a.contact_time.unwrap(), a.contact_time_si.unwrap() / day, 1e-15, "contact time in days");
    assert!(a.contact_time.unwrap() > 2000.0 && a.contact_time.unwrap() < 2001.0, "{:?}", a.contact_time);
    // Serialisable, with both parts.
    let json = serde_json::to_value(&ga).unwrap();
    for part in ["recorded", "physical"] {
        for key in
            ["impact_speed", "impact_angle_deg", "b_over_rsum", "v_imp_over_v_esc", "contact_time", "contact"]
        {
            assert!(json[part].get(key).is_some(), "{part}.{key}");
        }
    }
}

/// The SPH axes map back onto the orbit: for an oblique record off every record axis, z goes
/// to the orbital angular momentum's direction r × v (conserved along the orbit, so the
/// contact's) and x and y into the orbital plane, for positions and velocities alike. The
/// rotation's rows are orthonormal to rounding, so the tolerance is a few ulps.
#[test]
fn sph_axes_map_onto_the_orbital_plane_and_its_normal() {
    let (r0, v0) = ([10.0, 0.3, 0.2], [-3.0, 0.05, 0.1]);
    let g = geometry(r0, v0);
    assert!(g.contact && g.frame.is_some(), "the record must reach contact for an SPH frame");
    assert!(g.recorded.impact_angle_deg.unwrap() > 10.0, "oblique");
    let normal = Vector3::from(r0).cross(&Vector3::from(v0)).normalize();
    let (x_com, v_com) = (g.centre_of_mass.position, g.centre_of_mass.velocity);
    let zero = Vector3::zeros();
    for (k, axis) in [Vector3::x(), Vector3::y(), Vector3::z()].iter().enumerate() {
        let (x, _) = g.to_record(axis, &zero);
        let (_, v) = g.to_record(&zero, axis);
        let (dx, dv) = (x - x_com, v - v_com);
        if k == 2 {
            close_v(&dx, &normal, 1e-14, "SPH z → the orbital normal (position)");
            close_v(&dv, &normal, 1e-14, "SPH z → the orbital normal (velocity)");
        } else {
            assert!(dx.dot(&normal).abs() < 1e-14 && dv.dot(&normal).abs() < 1e-14, "axis {k} in the plane");
        }
    }
}
