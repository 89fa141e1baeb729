//! REBOUND's units: G in the common unit systems, round trips record → SI → record, and
//! records whose G disagrees with their units.

use impact::encounter::units::{LengthUnit, MassUnit, TimeUnit, UnitNames, REBOUND_G_SI};
use impact::encounter::{parse_batch, ImpactSpec};
use serde_json::{json, Value};

fn system(length: &str, time: &str, mass: &str) -> impact::encounter::UnitSystem {
    UnitNames {
        length: LengthUnit::from_name(length).unwrap(),
        time: TimeUnit::from_name(time).unwrap(),
        mass: MassUnit::from_name(mass).unwrap(),
    }
    .system()
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

/// G in each system from REBOUND's G_SI = 6.67408e-11 and its unit table.
#[test]
fn g_in_rebound_unit_systems() {
    // SI: G_SI itself.
    assert_eq!(system("m", "s", "kg").rebound_g(), REBOUND_G_SI);
    // au, Julian yr, M☉ (M☉ = GM☉/G_SI): G = GM☉ yr²/au³ = 1.3271244004193938e20 ×
    // 31557600² / 149597870700³ = 39.47692642137301 (computed by hand in double precision);
    // 4π² = 39.4784 would be the Gaussian year's value.
    let g = system("au", "yr", "msun").rebound_g();
    assert!(rel(g, 39.476_926_421_373_01) < 1e-14, "{g}");
    // yr2pi = sqrt(au³/GM☉) is defined to make G = 1: exact to a few ulps.
    let g = system("au", "yr2pi", "msun").rebound_g();
    assert!((g - 1.0).abs() < 4.0 * f64::EPSILON, "{g}");
    // au, day, M☉: G = k², the Gaussian gravitational constant k = 0.01720209895 squared is
    // 2.9591220828559115e-4 (IAU 1976); DE430's GM☉ gives the same to 4e-16.
    let g = system("au", "day", "msun").rebound_g();
    assert!(rel(g, 0.017_202_098_95_f64.powi(2)) < 1e-12, "{g}");
}

#[test]
fn unit_values_against_their_definitions() {
    // IAU 2015 B2: 1 pc = 648000/π au = 3.0856775814913673e16 m.
    assert!(rel(LengthUnit::Pc.si(), 3.085_677_581_491_367e16) < 1e-15);
    // The Earth's mass from GM⊕ = 398600.435436 km³/s² and G_SI: 5.97237e24 kg, 2.8e-5 above
    // the IAU 2015 nominal 5.9722e24 kg, which divides by CODATA 2018's G (3.3e-5 larger).
    assert!(rel(MassUnit::Mearth.si(), 5.9722e24) < 4e-5);
    assert!(rel(MassUnit::Mjupiter.si(), 1.898e27) < 1e-3);
    // Any case, and REBOUND's aliases.
    assert_eq!(LengthUnit::from_name("AU"), Some(LengthUnit::Au));
    assert_eq!(MassUnit::from_name("MSolar"), Some(MassUnit::Msun));
    assert_eq!(TimeUnit::from_name("Days"), Some(TimeUnit::Day));
    assert_eq!(TimeUnit::from_name("fortnight"), None);
}

/// A collision record with `units` as given and body values in record units.
fn record(units: Value, g: Option<f64>, bodies: [(f64, f64, [f64; 3], [f64; 3]); 2]) -> Value {
    let mut r = json!({
        "record_type": "collision",
        "t": 12.5,
        "units": units,
        "bodies": bodies.iter().enumerate().map(|(i, (m, radius, x, v))| json!({
            "name": format!("b{i}"), "m": m, "r": radius, "x": x, "v": v
        })).collect::<Vec<_>>(),
    });
    if let Some(g) = g {
        r["G"] = json!(g);
    }
    r
}

fn one(value: Value) -> Result<ImpactSpec, Vec<String>> {
    let batch = parse_batch(&value.to_string()).unwrap();
    batch.records.into_iter().next().unwrap().map_err(|e| e.iter().map(|e| e.to_string()).collect())
}

/// Record values → SI → record values come back to within 2 ulps (one multiplication and
/// one division), for each unit system the issue names.
#[test]
fn round_trips() {
    let bodies = [
        (3.0e-6, 4.3e-5, [0.9876543210987654, -0.123456789, 1e-3], [0.01, 1.000123, -2e-4]),
        (1.1e-7, 2.1e-5, [0.98770, -0.12340, 1.1e-3], [-0.02, 0.99, 3e-4]),
    ];
    let cases = [
        (json!({"length": "m", "time": "s", "mass": "kg"}), None),
        (json!({"length": "au", "time": "yr", "mass": "msun"}), Some(39.476926)),
        (json!(["au", "yr2pi", "msun"]), Some(1.0)),
        (json!({"length": "AU", "time": "day", "mass": "Msun"}), Some(2.959122082855911e-4)),
    ];
    for (units, g) in cases {
        let spec = one(record(units.clone(), g, bodies)).unwrap_or_else(|e| panic!("{units}: {e:?}"));
        let tol = 2.0 * f64::EPSILON;
        for (body, (m, r, x, v)) in spec.bodies.iter().zip(bodies) {
            assert!(rel(spec.mass_to_record(body.m), m) <= tol, "{units}: m");
            assert!(rel(body.r / spec.units.length, r) <= tol, "{units}: r");
            let back = spec.position_to_record(body.x);
            let back_v = spec.velocity_to_record(body.v);
            for k in 0..3 {
                assert!(rel(back[k], x[k]) <= tol, "{units}: x[{k}]");
                assert!(rel(back_v[k], v[k]) <= 3.0 * f64::EPSILON, "{units}: v[{k}]");
            }
        }
        assert!(rel(spec.t.unwrap(), 12.5) <= tol);
        // The record's G is the one used: converted to SI it is G_record L³/(M T²).
        if let Some(g) = g {
            assert_eq!(spec.g_record, g);
            assert!(rel(spec.g_si, spec.units.g_to_si(g)) < 1e-15);
            assert!(rel(spec.g_si, REBOUND_G_SI) < 1e-3);
        } else {
            assert_eq!(spec.g_si, REBOUND_G_SI);
        }
    }
}

/// The same record written in SI and in au/yr/M☉ gives the same SI spec, to rounding.
#[test]
fn si_and_astronomical_units_agree() {
    let au = 149_597_870_700.0;
    let yr = 31_557_600.0;
    let msun = 1.327_124_400_419_393_8e20 / REBOUND_G_SI;
    let astro = one(record(
        json!({"length": "au", "time": "yr", "mass": "msun"}),
        None,
        [(3e-6, 4e-5, [1.0, 0.0, 0.0], [0.0, 6.3, 0.0]), (1e-7, 2e-5, [1.0001, 0.0, 0.0], [0.0, 6.2, 0.0])],
    ))
    .unwrap();
    let si = one(json!({
        "record_type": "collision", "t_SI": 12.5 * yr,
        "bodies": [
            {"name": "b0", "m_SI": 3e-6 * msun, "r_SI": 4e-5 * au, "x_SI": [au, 0.0, 0.0], "v_SI": [0.0, 6.3 * au / yr, 0.0]},
            {"name": "b1", "m_SI": 1e-7 * msun, "r_SI": 2e-5 * au, "x_SI": [1.0001 * au, 0.0, 0.0], "v_SI": [0.0, 6.2 * au / yr, 0.0]}
        ]
    }))
    .unwrap();
    assert_eq!(si.g_si, REBOUND_G_SI);
    assert_eq!(si.units, impact::encounter::UnitSystem::si());
    for (a, b) in astro.bodies.iter().zip(&si.bodies) {
        assert!(rel(a.m, b.m) < 1e-15 && rel(a.r, b.r) < 1e-15);
        assert!((a.x - b.x).norm() / b.x.norm() < 1e-15);
        assert!((a.v - b.v).norm() / b.v.norm() < 1e-15);
    }
    assert!(rel(astro.t_si.unwrap(), si.t_si.unwrap()) < 1e-15);
}

#[test]
fn mismatched_g_is_rejected_and_close_g_accepted() {
    let bodies =
        [(3e-6, 4e-5, [1.0, 0.0, 0.0], [0.0, 6.3, 0.0]), (1e-7, 2e-5, [1.0001, 0.0, 0.0], [0.0, 6.2, 0.0])];
    let yr = json!({"length": "au", "time": "yr", "mass": "msun"});
    // G = 1 with au/yr/M☉ (the yr2pi value, a factor 4π² off).
    let errors = one(record(yr.clone(), Some(1.0), bodies)).unwrap_err();
    assert_eq!(errors.len(), 1, "{errors:?}");
    assert!(
        errors[0].starts_with("records[0].G: G = 1 disagrees with the units (au, yr, msun)"),
        "{errors:?}"
    );
    // 4π² (the Gaussian year's value) is 3.8e-5 off: accepted, and used.
    let four_pi2 = 4.0 * std::f64::consts::PI.powi(2);
    let spec = one(record(yr.clone(), Some(four_pi2), bodies)).unwrap();
    assert_eq!(spec.g_record, four_pi2);
    // 2e-3 off: rejected.
    assert!(one(record(yr, Some(39.476926 * 1.002), bodies)).is_err());
    // The same check through unit_SI alone.
    let mut r = record(json!(null), Some(39.476926), bodies);
    r.as_object_mut().unwrap().remove("units");
    r["unit_SI"] = json!({"length": 149_597_870_700.0, "time": 31_557_600.0, "mass": 1.988_475e30});
    assert!(one(r.clone()).is_ok());
    r["G"] = json!(1.0);
    assert!(one(r).unwrap_err()[0].contains("disagrees with the units"));
}
