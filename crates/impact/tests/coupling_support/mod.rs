//! Encounter records written as a REBOUND user writes them, built from known states, and the
//! conservation sums the coupling tests make themselves from a result's bodies and debris.

#![allow(dead_code)]

use impact::coupling::EncounterResult;
use impact::encounter::{parse_batch, ImpactSpec};
use impact::statistics::CompensatedSum;
use nalgebra::Vector3;
use serde_json::{json, Value};

/// REBOUND's G_SI, au and GM☉ (`rebound/units.py`), from which its msun = GM☉/G_SI and
/// yr2pi = sqrt(au³/GM☉) (the time unit in which G = 1 with au and msun).
pub const G_SI: f64 = 6.674_08e-11;
pub const AU: f64 = 149_597_870_700.0;
pub const GM_SUN: f64 = 1.327_124_400_419_393_8e20;
pub const MSUN: f64 = GM_SUN / G_SI;
pub fn yr2pi() -> f64 {
    (AU.powi(3) / GM_SUN).sqrt()
}

/// A planetesimal of radius `radius` (m), basalt core and ice mantle of `water` by mass.
pub fn mass_of(radius: f64, water: f64) -> f64 {
    let specific_volume = (1.0 - water) / 2700.0 + water / 917.0;
    4.0 / 3.0 * std::f64::consts::PI * radius.powi(3) / specific_volume
}

/// One pair as a REBOUND collision record in au, yr2pi and msun with G = 1: the target on a
/// circular orbit at 1 au, the projectile at `separation` (m) from it, closing at `speed`
/// (m/s) at `angle_deg` from the line of centres, in the orbital plane. Radii are recorded
/// inflated by `inflation`; the target gives its physical radius as `r_physical`, the
/// projectile as a `density` (kg/m³) that gives back the same radius.
pub struct Pair {
    pub target_radius: f64,
    pub projectile_radius: f64,
    pub target_water: f64,
    pub projectile_water: f64,
    pub inflation: f64,
    pub separation: f64,
    pub speed: f64,
    pub angle_deg: f64,
    pub t: f64,
}

impl Pair {
    pub fn masses(&self) -> (f64, f64) {
        (
            mass_of(self.target_radius, self.target_water),
            mass_of(self.projectile_radius, self.projectile_water),
        )
    }

    /// The record as REBOUND's Python writes particle attributes (`m`, `r`, `x`, `v` lists).
    pub fn record(&self) -> Value {
        let (mt, mp) = self.masses();
        let t_unit = yr2pi();
        let v_unit = AU / t_unit;
        let x_t = Vector3::new(AU, 0.0, 0.0);
        let v_t = Vector3::new(0.0, v_unit, 0.0);
        // Approaching from +y, offset in x by the angle.
        let a = self.angle_deg.to_radians();
        let dir = Vector3::new(a.sin(), a.cos(), 0.0);
        let x_p = x_t + self.separation * dir;
        let v_p = v_t - self.speed * Vector3::new(0.0, 1.0, 0.0);
        let density = mp / (4.0 / 3.0 * std::f64::consts::PI * self.projectile_radius.powi(3));
        let au = |x: Vector3<f64>| json!([x.x / AU, x.y / AU, x.z / AU]);
        let vu = |v: Vector3<f64>| json!([v.x / v_unit, v.y / v_unit, v.z / v_unit]);
        json!({
            "record_type": "collision",
            "t": self.t,
            "units": ["au", "yr2pi", "msun"],
            "G": 1.0,
            "bodies": [
                {"name": "planetesimal-7", "m": mt / MSUN, "r": self.inflation * self.target_radius / AU,
                 "x": au(x_t), "v": vu(v_t), "r_physical": self.target_radius / AU,
                 "water_mass_fraction": self.target_water},
                {"name": "planetesimal-12", "m": mp / MSUN, "r": self.inflation * self.projectile_radius / AU,
                 "x": au(x_p), "v": vu(v_p), "density": density,
                 "water_mass_fraction": self.projectile_water}
            ]
        })
    }

    pub fn spec(&self) -> ImpactSpec {
        spec_of(&self.record())
    }
}

pub fn spec_of(record: &Value) -> ImpactSpec {
    let batch = parse_batch(&record.to_string()).unwrap();
    let errors: Vec<_> = batch.errors().collect();
    assert!(errors.is_empty(), "{errors:?}");
    let spec = batch.specs().next().unwrap().clone();
    spec
}

/// Input and output sums, made here from the record and from the result's bodies and
/// debris (not from its `conservation` block), in SI.
pub struct Sums {
    pub mass_in: f64,
    pub mass_out: f64,
    pub water_in: f64,
    pub water_out: f64,
    pub momentum_in: Vector3<f64>,
    pub momentum_out: Vector3<f64>,
    /// Σ m |v − V_com| of the input: the momentum scale of the impact.
    pub momentum_scale: f64,
    /// Centre of mass in the record's units, in and out.
    pub com_in: Vector3<f64>,
    pub com_out: Vector3<f64>,
}

fn sum(terms: impl Iterator<Item = f64>) -> f64 {
    let mut s = CompensatedSum::default();
    terms.for_each(|t| s.add(t));
    s.value()
}

fn vsum(terms: impl Iterator<Item = Vector3<f64>> + Clone) -> Vector3<f64> {
    Vector3::new(sum(terms.clone().map(|t| t.x)), sum(terms.clone().map(|t| t.y)), sum(terms.map(|t| t.z)))
}

pub fn sums(spec: &ImpactSpec, r: &EncounterResult) -> Sums {
    let b = &spec.bodies;
    let mass_in = sum(b.iter().map(|b| b.m));
    let momentum_in = vsum(b.iter().map(|b| b.v * b.m));
    let v_com = momentum_in / mass_in;
    let d = &r.debris;
    let debris_v = d.v_si.map(Vector3::from).unwrap_or_default();
    let out_m: Vec<f64> = r.bodies.iter().map(|b| b.m).chain([d.m]).collect();
    let out_x: Vec<Vector3<f64>> = r
        .bodies
        .iter()
        .map(|b| Vector3::from(b.x))
        .chain([d.x.map(Vector3::from).unwrap_or_default()])
        .collect();
    let m_out_record = sum(out_m.iter().copied());
    Sums {
        mass_in,
        mass_out: sum(r.bodies.iter().map(|b| b.m_si).chain([d.m_si])),
        water_in: sum(b.iter().map(|b| b.m * b.water_mass_fraction)),
        water_out: sum(r.bodies.iter().map(|b| b.water_m_si).chain([d.water_m_si])),
        momentum_in,
        momentum_out: vsum(
            r.bodies.iter().map(|b| Vector3::from(b.v_si) * b.m_si).chain([debris_v * d.m_si]),
        ),
        momentum_scale: sum(b.iter().map(|b| b.m * (b.v - v_com).norm())),
        com_in: vsum(b.iter().map(|b| spec.position_to_record(b.x) * spec.mass_to_record(b.m)))
            / sum(b.iter().map(|b| spec.mass_to_record(b.m))),
        com_out: vsum(out_x.iter().zip(&out_m).map(|(x, m)| x * *m)) / m_out_record,
    }
}

/// The radii (m) of the standard test pair.
pub const R_T: f64 = 150e3;
pub const R_P: f64 = 100e3;

/// A pair of planetesimals 150 km and 100 km in radius (30% and 10% water), recorded at 5×
/// their radii and just overlapping there, closing at the speed that gives v_imp = `f` v_esc
/// at physical contact (energy: v² = f² v_esc² − 2μ (1/(R_t + R_p) − 1/d)), at `angle_deg`
/// from the line of centres.
pub fn pair(f: f64, angle_deg: f64) -> Pair {
    let mut p = Pair {
        target_radius: R_T,
        projectile_radius: R_P,
        target_water: 0.3,
        projectile_water: 0.1,
        inflation: 5.0,
        separation: 0.999 * 5.0 * (R_T + R_P),
        speed: 0.0,
        angle_deg,
        t: 12.5,
    };
    let (mt, mp) = p.masses();
    let mu = G_SI * (mt + mp);
    let v_esc2 = 2.0 * mu / (R_T + R_P);
    p.speed = (f * f * v_esc2 - 2.0 * mu * (1.0 / (R_T + R_P) - 1.0 / p.separation)).sqrt();
    p
}
