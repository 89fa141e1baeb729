//! The Tillotson EOS against the project's reference table (`data/tillotson_reference.csv`,
//! described in `data/README.md`) and against its own defining properties.
//!
//! Rows compared, and why:
//! - `formula_raw` for P: the published branches without clamps, which is the tension-allowed
//!   form docs/physics.md ("Tillotson EOS") prescribes. Its analytic cs is compared only outside the
//!   partial-vaporisation band, where it is the thermodynamic c² of the pressure actually used;
//!   inside the band it is SWIFT's interpolated c², which docs/physics.md rejects.
//! - `formula_raw_numeric_cs` for cs: the thermodynamic c² by central differences, which is
//!   what collide computes analytically.
//! - `miluphcuda_pressure.cu` for P with the cold-expansion cut-off ρ_limit = 0.9 switched on.
//! - `SWIFT_as_coded` and `WoMa-1.5.0_run` are not compared: both clamp P (and SWIFT floors c²)
//!   in ways collide does not.
//!
//! Beyond the table: continuity of P across every region boundary, the analytic sound speed
//! against central differences at random states of all four regions, and the two options.

mod common;

use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use sph::eos::{Eos, Tillotson, TillotsonRegion};

/// Pressure tolerance against the table: P is printed with 9 significant digits (`%.8e`), so
/// the rounding is at most 5e-9 relative; 2e-8 leaves room for the last-digit rounding of the
/// reference's own float64 evaluation.
const P_REL_TOL: f64 = 2e-8;
/// Absolute pressure tolerance (Pa) for rows printed as 0: the relative bound is meaningless
/// there, and 1 Pa is fifteen orders of magnitude below the table's pressure scale (≥ 1e7 Pa).
const P_ABS_TOL: f64 = 1.0;
/// Sound-speed tolerance against the table: cs is printed with 6 significant digits (`%g`),
/// a rounding of at most 5e-6 relative; 1e-5 allows for that and for the reference's central
/// differences.
const CS_REL_TOL: f64 = 1e-5;
/// The floor is returned as computed by `sound_speed_floor`; allow only float rounding.
const FLOOR_REL_TOL: f64 = 1e-12;

/// One row of the reference table.
#[derive(Debug)]
struct Row {
    material: String,
    rho: f64,
    energy: f64,
    pressure: f64,
    /// `None` where the source gives no sound speed (empty cell); NaN where c² < 0 (`nan`).
    sound_speed: Option<f64>,
    region: String,
    /// The source's name, without its bracketed settings.
    source: String,
}

fn parse_f64(cell: &str, line: usize) -> f64 {
    cell.trim().parse().unwrap_or_else(|e| panic!("line {line}: `{cell}`: {e}"))
}

/// Parses the table by hand (no CSV dependency): the first six cells never contain commas;
/// the last one (the source) may, and is then quoted, so split into at most seven.
fn reference_rows() -> Vec<Row> {
    let text = include_str!("data/tillotson_reference.csv");
    let mut lines = text.lines().enumerate();
    let (_, header) = lines.next().expect("the table has a header");
    assert_eq!(header.trim(), "material,rho,E,P,cs,region,source");
    lines
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| {
            let line = i + 1;
            let cells: Vec<&str> = l.splitn(7, ',').collect();
            assert_eq!(cells.len(), 7, "line {line}: {l}");
            let source = cells[6].trim().trim_matches('"');
            let source = source.split('[').next().unwrap_or(source).to_string();
            let sound_speed = match cells[4].trim() {
                "" => None,
                "nan" => Some(f64::NAN),
                c => Some(parse_f64(c, line)),
            };
            Row {
                material: cells[0].trim().to_string(),
                rho: parse_f64(cells[1], line),
                energy: parse_f64(cells[2], line),
                pressure: parse_f64(cells[3], line),
                sound_speed,
                region: cells[5].trim().to_string(),
                source,
            }
        })
        .collect()
}

fn tillotson(material: &str) -> Tillotson {
    match common::material(material).eos {
        Eos::Tillotson(t) => t,
        other => panic!("{material} is not a Tillotson material: {other:?}"),
    }
}

/// The seed's materials as the table has them: the library values, options off.
fn table_material(name: &str) -> Tillotson {
    let t = tillotson(name);
    assert_eq!(t.rho_limit, None, "{name}: the table's formula rows have no cut-off");
    assert_eq!(t.tension_floor, None, "{name}: the table's formula rows have no floor");
    t
}

fn rows_of<'a>(rows: &'a [Row], source: &'a str) -> impl Iterator<Item = &'a Row> + 'a {
    rows.iter().filter(move |r| r.source == source)
}

fn assert_pressure(row: &Row, p: f64) {
    let tol = (P_REL_TOL * row.pressure.abs()).max(P_ABS_TOL);
    assert!(
        (p - row.pressure).abs() <= tol,
        "{} ρ = {} u = {} ({}): P = {p:e}, table {:e} ({})",
        row.material,
        row.rho,
        row.energy,
        row.region,
        row.pressure,
        row.source
    );
}

/// Compares a sound speed with a table row: the row's value, or the floor where the table has
/// `nan` (c² < 0) or a value below the floor.
fn assert_sound_speed(t: &Tillotson, row: &Row, c: f64) {
    let reference = row.sound_speed.expect("row has a sound speed");
    let floor = t.sound_speed_floor();
    let (expected, tol) = if reference.is_nan() || reference < floor {
        (floor, FLOOR_REL_TOL)
    } else {
        (reference, CS_REL_TOL)
    };
    assert!(
        (c - expected).abs() <= tol * expected,
        "{} ρ = {} u = {} ({}): c = {c}, expected {expected} ({})",
        row.material,
        row.rho,
        row.energy,
        row.region,
        row.source
    );
}

#[test]
fn table_covers_both_materials_and_every_region() {
    let rows = reference_rows();
    for material in ["basalt", "ice"] {
        let raw: Vec<_> = rows_of(&rows, "formula_raw").filter(|r| r.material == material).collect();
        assert_eq!(raw.len(), 40, "{material}: 40 points per material");
        for region in
            ["reference_eta1", "compressed", "expanded_cold", "partial_vaporisation", "full_vaporisation"]
        {
            assert!(raw.iter().any(|r| r.region == region), "{material}: no {region}");
        }
    }
}

#[test]
fn pressure_matches_every_formula_raw_row() {
    let rows = reference_rows();
    let mut n = 0;
    for row in rows_of(&rows, "formula_raw") {
        let t = table_material(&row.material);
        assert_pressure(row, t.pressure_from_density_energy(row.rho, row.energy));
        assert_pressure(row, t.pressure_sound_speed_from_density_energy(row.rho, row.energy).pressure);
        n += 1;
    }
    assert_eq!(n, 80);
}

#[test]
fn sound_speed_matches_every_formula_raw_numeric_cs_row() {
    let rows = reference_rows();
    let mut n = 0;
    let mut floored = 0;
    for row in rows_of(&rows, "formula_raw_numeric_cs") {
        let t = table_material(&row.material);
        let s = t.pressure_sound_speed_from_density_energy(row.rho, row.energy);
        assert_pressure(row, s.pressure);
        assert_sound_speed(&t, row, s.sound_speed);
        n += 1;
        floored += usize::from(row.sound_speed.is_some_and(f64::is_nan));
    }
    assert_eq!(n, 80);
    // The table's c² < 0 states (deep tension): the floor must have been exercised.
    assert!(floored >= 5, "only {floored} floored rows");
}

#[test]
fn sound_speed_matches_formula_raw_outside_the_partial_vaporisation_band() {
    let rows = reference_rows();
    for row in rows_of(&rows, "formula_raw").filter(|r| r.region != "partial_vaporisation") {
        let t = table_material(&row.material);
        let c = t.pressure_sound_speed_from_density_energy(row.rho, row.energy).sound_speed;
        assert_sound_speed(&t, row, c);
    }
}

/// The table's region labels as `Tillotson::region` names them: `reference_eta1` marks the
/// points at ρ = ρ0 exactly, which belong to the compressed form (docs/physics.md: "ρ ≥ ρ0");
/// `full_vaporisation` is our `Vaporised`; the other labels are our names. An unknown label
/// fails the test, so that a new table is read on purpose.
fn region_of_label(label: &str) -> TillotsonRegion {
    match label {
        "reference_eta1" | "compressed" => TillotsonRegion::Compressed,
        "expanded_cold" => TillotsonRegion::ExpandedCold,
        "partial_vaporisation" => TillotsonRegion::PartialVaporisation,
        "full_vaporisation" => TillotsonRegion::Vaporised,
        other => panic!("unknown region label `{other}` in the reference table"),
    }
}

#[test]
fn region_matches_the_table() {
    let rows = reference_rows();
    for row in rows_of(&rows, "formula_raw") {
        let t = table_material(&row.material);
        assert_eq!(
            t.region(row.rho, row.energy),
            region_of_label(&row.region),
            "{} ρ = {} u = {}",
            row.material,
            row.rho,
            row.energy
        );
    }
}

#[test]
fn rho_limit_matches_the_miluphcuda_rows() {
    let rows = reference_rows();
    let mut compared = 0;
    let mut cut = 0;
    for row in rows_of(&rows, "miluphcuda_pressure.cu") {
        let mut t = table_material(&row.material);
        t.rho_limit = Some(0.9);
        // Rows at ρ = 0.9 ρ0 exactly sit on the cut-off's own discontinuity, where the
        // decimal table (not cut, since ρ is not below 0.9 ρ0) and float64 rounding of
        // 0.9 ρ0 may disagree (ice: 825.3 < 0.9 × 917 in float64): not comparable.
        if ((row.rho / (0.9 * t.rho0)) - 1.0).abs() < 1e-12 {
            continue;
        }
        let s = t.pressure_sound_speed_from_density_energy(row.rho, row.energy);
        assert_pressure(row, s.pressure);
        if row.rho < 0.9 * t.rho0 && row.energy < t.u_cv {
            assert_eq!(row.pressure, 0.0, "table row should be cut: {row:?}");
            assert_eq!(s.sound_speed, t.sound_speed_floor(), "{row:?}");
            cut += 1;
        }
        compared += 1;
    }
    assert!(compared >= 70, "only {compared} miluphcuda rows compared");
    assert!(cut >= 10, "only {cut} rows inside the cut-off");
}

/// Asserts that `f` is continuous at `xb`: P(xb − δ) and P(xb + δ) may differ by what the
/// one-sided slopes allow over the gap 2δ (with a factor 2 for curvature and for the
/// slopes being measured one step further out), plus float rounding of P itself (1e-13 of
/// its magnitude, some hundred ulps, for the cancellation between the terms of P). With
/// δ = 1e-9 xb this resolves any jump above ~1 kPa in states where |P| ~ 1e10 Pa.
fn assert_continuous(f: impl Fn(f64) -> f64, xb: f64, what: &str) {
    let d = 1e-9 * xb.abs();
    let (l2, l1, r1, r2) = (f(xb - 2.0 * d), f(xb - d), f(xb + d), f(xb + 2.0 * d));
    let slope_left = (l1 - l2) / d;
    let slope_right = (r2 - r1) / d;
    let tol = 2.0 * d * (slope_left.abs() + slope_right.abs()) + 1e-13 * (l1.abs() + r1.abs());
    assert!(
        (r1 - l1).abs() <= tol,
        "{what}: P jumps by {:e} Pa (from {l1:e} to {r1:e}; tolerance {tol:e})",
        r1 - l1
    );
}

#[test]
fn pressure_is_continuous_across_every_region_boundary() {
    for name in ["basalt", "ice"] {
        let t = table_material(name);
        let p = |rho: f64, u: f64| t.pressure_from_density_energy(rho, u);
        // ρ = ρ0, in every energy band: cold, partial vaporisation, vaporised.
        for u in [0.0, 0.5 * t.u_iv, t.u_iv, 0.5 * (t.u_iv + t.u_cv), t.u_cv, 2.0 * t.u_cv, 10.0 * t.u_cv] {
            assert_continuous(|rho| p(rho, u), t.rho0, &format!("{name} ρ = ρ0, u = {u}"));
        }
        // u = u_iv and u = u_cv at densities below ρ0, from deep expansion to just below ρ0.
        for eta in [0.01, 0.1, 0.3, 0.5, 0.8, 0.9, 0.99, 0.999] {
            let rho = eta * t.rho0;
            assert_continuous(|u| p(rho, u), t.u_iv, &format!("{name} u = u_iv, η = {eta}"));
            assert_continuous(|u| p(rho, u), t.u_cv, &format!("{name} u = u_cv, η = {eta}"));
        }
    }
}

/// The regions' interiors as (ρ/ρ0, u) boxes, kept 1e-3 away from the boundaries so that the
/// central differences below (steps 1e-6) never straddle one.
fn region_box(t: &Tillotson, region: TillotsonRegion) -> ((f64, f64), (f64, f64)) {
    let m = 1e-3;
    match region {
        TillotsonRegion::Compressed => ((1.0 + m, 3.0), (0.0, 5.0 * t.u_cv)),
        TillotsonRegion::ExpandedCold => ((0.3, 1.0 - m), (m * t.u_iv, (1.0 - m) * t.u_iv)),
        TillotsonRegion::PartialVaporisation => ((0.3, 1.0 - m), ((1.0 + m) * t.u_iv, (1.0 - m) * t.u_cv)),
        TillotsonRegion::Vaporised => ((0.01, 1.0 - m), ((1.0 + m) * t.u_cv, 10.0 * t.u_cv)),
    }
}

/// c² = ∂P/∂ρ|_u + P/ρ² ∂P/∂u|_ρ by central differences, with the magnitude of its two terms
/// (the scale against which its error is measured, since they may cancel).
fn numeric_c2(p: impl Fn(f64, f64) -> f64, rho: f64, u: f64, u_scale: f64) -> (f64, f64) {
    let h_rho = 1e-6 * rho;
    let h_u = 1e-6 * u.abs().max(u_scale);
    let dp_drho = (p(rho + h_rho, u) - p(rho - h_rho, u)) / (2.0 * h_rho);
    let dp_du = (p(rho, u + h_u) - p(rho, u - h_u)) / (2.0 * h_u);
    let thermal = p(rho, u) / (rho * rho) * dp_du;
    (dp_drho + thermal, dp_drho.abs() + thermal.abs())
}

#[test]
fn analytic_sound_speed_matches_central_differences_in_all_regions() {
    // Central differences with relative step 1e-6: truncation ~1e-12 relative, rounding
    // ~eps/1e-6 ≈ 2e-10 of the terms; 1e-7 of the terms' magnitude is safely above both and
    // far below any error in a derivative formula (a wrong term is O(1) of the terms).
    let tol = 1e-7;
    let mut rng = Pcg64::seed_from_u64(0x7111_0750);
    for name in ["basalt", "ice"] {
        let t = table_material(name);
        let floor2 = t.sound_speed_floor().powi(2);
        let p = |rho: f64, u: f64| t.pressure_from_density_energy(rho, u);
        for region in [
            TillotsonRegion::Compressed,
            TillotsonRegion::ExpandedCold,
            TillotsonRegion::PartialVaporisation,
            TillotsonRegion::Vaporised,
        ] {
            let ((eta_lo, eta_hi), (u_lo, u_hi)) = region_box(&t, region);
            let (mut compared, mut floored) = (0, 0);
            for _ in 0..300 {
                let rho = rng.gen_range(eta_lo..eta_hi) * t.rho0;
                let u = rng.gen_range(u_lo..u_hi);
                assert_eq!(t.region(rho, u), region, "{name} ρ = {rho} u = {u}");
                let (c2, scale) = numeric_c2(p, rho, u, t.u_iv);
                let c = t.pressure_sound_speed_from_density_energy(rho, u).sound_speed;
                let what = format!("{name} {region:?} ρ = {rho} u = {u}");
                if c2 - tol * scale > floor2 {
                    assert!(
                        (c * c - c2).abs() <= tol * scale,
                        "{what}: c² = {:e}, central differences {c2:e}",
                        c * c
                    );
                    compared += 1;
                } else if c2 + tol * scale < floor2 {
                    assert_eq!(c, t.sound_speed_floor(), "{what}: c² = {c2:e} < floor²");
                    floored += 1;
                }
            }
            // The boxes are mostly in c² > floor² states; make sure the check was not vacuous.
            assert!(compared >= 100, "{name} {region:?}: only {compared} compared ({floored} floored)");
        }
    }
}

#[test]
fn rho_limit_cuts_cold_expanded_states_and_nothing_else() {
    let mut rng = Pcg64::seed_from_u64(0x0009_11a1);
    for name in ["basalt", "ice"] {
        let plain = table_material(name);
        let limit = 0.9;
        let cut = Tillotson { rho_limit: Some(limit), ..plain };
        for _ in 0..2000 {
            let rho = rng.gen_range(0.01..2.0) * plain.rho0;
            let u = rng.gen_range(0.0..2.0) * plain.u_cv;
            let s = cut.pressure_sound_speed_from_density_energy(rho, u);
            if rho < limit * plain.rho0 && u < plain.u_cv {
                assert_eq!(s.pressure, 0.0, "{name} ρ = {rho} u = {u}");
                assert_eq!(s.sound_speed, plain.sound_speed_floor(), "{name} ρ = {rho} u = {u}");
            } else {
                // Outside the cut the option changes nothing (bit for bit).
                assert_eq!(
                    s,
                    plain.pressure_sound_speed_from_density_energy(rho, u),
                    "{name} ρ = {rho} u = {u}"
                );
            }
        }
    }
}

#[test]
fn tension_floor_bounds_the_pressure_from_below() {
    let mut rng = Pcg64::seed_from_u64(0x7e45_1011);
    let lucite = tillotson("lucite");
    let p_min = lucite.tension_floor.expect("lucite has a tension floor");
    let plain = Tillotson { tension_floor: None, ..lucite };
    let (mut clamped, mut untouched) = (0, 0);
    for i in 0..5000 {
        // Half the states near ρ0, where |P| is of the order of the floor (|A μ| ~ 1e8 Pa at
        // |μ| = 1e-2), so that states just past the floor are sampled densely too.
        let (eta, u) = if i % 2 == 0 {
            (rng.gen_range(0.3..1.5), rng.gen_range(0.0..1.5) * lucite.u_cv)
        } else {
            (rng.gen_range(0.99..1.01), rng.gen_range(0.0..0.01) * lucite.u_iv)
        };
        let rho = eta * lucite.rho0;
        let s = lucite.pressure_sound_speed_from_density_energy(rho, u);
        let raw = plain.pressure_sound_speed_from_density_energy(rho, u);
        assert!(s.pressure >= -p_min, "ρ = {rho} u = {u}: P = {:e}", s.pressure);
        if raw.pressure < -p_min {
            // Clamped: P is constant there, so its c² is 0 and the floor applies.
            assert_eq!(s.pressure, -p_min);
            assert_eq!(s.sound_speed, lucite.sound_speed_floor());
            clamped += 1;
        } else {
            assert_eq!(s, raw, "ρ = {rho} u = {u}");
            untouched += 1;
        }
    }
    // Lucite's floor (1e7 Pa) is small against A = 1e10 Pa: both cases must occur.
    assert!(clamped > 100 && untouched > 100, "{clamped} clamped, {untouched} untouched");
    // Just past the floor, cold: A μ + B μ² = −1.5 P_min at μ ≈ −1.5 P_min/A.
    let rho = lucite.rho0 * (1.0 - 1.5 * p_min / lucite.a_bulk);
    assert!(plain.pressure_from_density_energy(rho, 0.0) < -p_min);
    assert_eq!(lucite.pressure_from_density_energy(rho, 0.0), -p_min);
}
