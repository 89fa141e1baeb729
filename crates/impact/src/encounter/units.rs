//! REBOUND's units: the names its users give to lengths, times and masses, their values in
//! SI, and the gravitational constant that goes with them.
//!
//! REBOUND has no units of its own: a simulation's numbers mean whatever the user meant, tied
//! together only by the value of G (default 1). Its Python package (`rebound/units.py`) and
//! C library (`src/units.c`) keep a table of unit names in SI and compute G in a chosen unit
//! system from its own G_SI = 6.67408e-11 m³ kg⁻¹ s⁻² (CODATA 2014). We use the same
//! constants, so that a record's G agrees with the one REBOUND computed for its units to
//! rounding, and the masses it implies (REBOUND defines the solar mass as GM☉/G_SI) are
//! the ones the N-body run used.
//!
//! Names are matched without regard to case (`AU`, `Msun`), as REBOUND lower-cases them.
//! Beyond REBOUND's table we know the parsec (IAU 2015 Resolution B2: 648000/π au), since
//! users of stellar-encounter codes write it; it is marked as our addition.

use serde::{Deserialize, Serialize};
use std::fmt;

/// REBOUND's gravitational constant in SI (m³ kg⁻¹ s⁻²): CODATA 2014, as REBOUND's unit
/// tables carry it. CODATA 2018's 6.67430e-11 differs by 3.3e-5 relative; records are
/// compared with units at 1e-3 ([`G_TOLERANCE`]), well above that.
pub const REBOUND_G_SI: f64 = 6.67408e-11;

/// How far (relative) a record's own G may differ from the G its units imply. Above REBOUND's
/// G_SI against CODATA 2018 (3.3e-5) and against 4π² written for au/yr/M☉ (3.8e-5, the
/// Julian year against the Gaussian one), far below any mistaken unit (a factor of 2π or
/// more).
pub const G_TOLERANCE: f64 = 1e-3;

/// The astronomical unit (m), exact by IAU 2012 Resolution B2, as REBOUND carries it.
pub const AU: f64 = 149_597_870_700.0;

/// The heliocentric gravitational parameter GM☉ (m³ s⁻²), JPL DE430, the value from which
/// REBOUND derives its solar mass and its `yr2pi`.
pub const GM_SUN: f64 = 1.327_124_400_419_393_8e20;

/// The Julian year (s), exact: 365.25 days of 86400 s; REBOUND's `yr`.
pub const JULIAN_YEAR: f64 = 31_557_600.0;

/// The sidereal year (s), REBOUND's `sidereal_yr`.
pub const SIDEREAL_YEAR: f64 = 31_558_149.763_5;

/// A planet's mass from its GM (km³ s⁻², JPL Horizons/DE430 as in REBOUND's table; the
/// planet alone where the NAIF code ends in 99, the system with its moons otherwise), in kg
/// with REBOUND's G_SI.
fn mass_from_gm_km3(gm_km3_s2: f64) -> f64 {
    gm_km3_s2 * 1e9 / REBOUND_G_SI
}

/// A unit of length.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LengthUnit {
    M,
    Cm,
    Km,
    Au,
    /// Our addition to REBOUND's table.
    Pc,
}

/// A unit of time.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TimeUnit {
    S,
    Hr,
    Day,
    /// The Julian year.
    Yr,
    SiderealYr,
    /// The year over 2π that makes G = 1 with au and M☉: sqrt(au³/GM☉), REBOUND's default
    /// time unit.
    Yr2pi,
    Kyr,
    Myr,
    Gyr,
}

/// A unit of mass.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MassUnit {
    Kg,
    G,
    Msun,
    Mmercury,
    Mvenus,
    Mearth,
    Mmars,
    Mjupiter,
    Msaturn,
    Muranus,
    Mneptune,
    Mpluto,
}

/// Each unit's accepted names (the first is the one we write back) and its value in SI.
struct Row<U> {
    unit: U,
    names: &'static [&'static str],
}

const LENGTHS: [Row<LengthUnit>; 5] = [
    Row { unit: LengthUnit::M, names: &["m"] },
    Row { unit: LengthUnit::Cm, names: &["cm"] },
    Row { unit: LengthUnit::Km, names: &["km"] },
    Row { unit: LengthUnit::Au, names: &["au", "aus"] },
    Row { unit: LengthUnit::Pc, names: &["pc", "parsec"] },
];

const TIMES: [Row<TimeUnit>; 9] = [
    Row { unit: TimeUnit::S, names: &["s"] },
    Row { unit: TimeUnit::Hr, names: &["hr"] },
    Row { unit: TimeUnit::Day, names: &["day", "days", "d"] },
    Row { unit: TimeUnit::Yr, names: &["yr", "yrs", "jyr"] },
    Row { unit: TimeUnit::SiderealYr, names: &["sidereal_yr"] },
    Row { unit: TimeUnit::Yr2pi, names: &["yr2pi"] },
    Row { unit: TimeUnit::Kyr, names: &["kyr"] },
    Row { unit: TimeUnit::Myr, names: &["myr"] },
    Row { unit: TimeUnit::Gyr, names: &["gyr"] },
];

const MASSES: [Row<MassUnit>; 12] = [
    Row { unit: MassUnit::Kg, names: &["kg"] },
    Row { unit: MassUnit::G, names: &["g", "gram"] },
    Row { unit: MassUnit::Msun, names: &["msun", "msolar"] },
    Row { unit: MassUnit::Mmercury, names: &["mmercury"] },
    Row { unit: MassUnit::Mvenus, names: &["mvenus"] },
    Row { unit: MassUnit::Mearth, names: &["mearth"] },
    Row { unit: MassUnit::Mmars, names: &["mmars"] },
    Row { unit: MassUnit::Mjupiter, names: &["mjupiter"] },
    Row { unit: MassUnit::Msaturn, names: &["msaturn"] },
    Row { unit: MassUnit::Muranus, names: &["muranus"] },
    Row { unit: MassUnit::Mneptune, names: &["mneptune"] },
    Row { unit: MassUnit::Mpluto, names: &["mpluto"] },
];

fn find<U: Copy>(rows: &[Row<U>], name: &str) -> Option<U> {
    let lower = name.trim().to_ascii_lowercase();
    rows.iter().find(|row| row.names.contains(&lower.as_str())).map(|row| row.unit)
}

fn canonical<U: Copy + PartialEq>(rows: &[Row<U>], unit: U) -> &'static str {
    rows.iter().find(|row| row.unit == unit).map(|row| row.names[0]).expect("every unit has a row")
}

fn all_names<U>(rows: &[Row<U>]) -> String {
    rows.iter().map(|row| row.names[0]).collect::<Vec<_>>().join(", ")
}

impl LengthUnit {
    /// The unit of this name (any case, REBOUND's aliases included).
    pub fn from_name(name: &str) -> Option<Self> {
        find(&LENGTHS, name)
    }

    /// The canonical names, for error messages.
    pub fn known_names() -> String {
        all_names(&LENGTHS)
    }

    pub fn name(self) -> &'static str {
        canonical(&LENGTHS, self)
    }

    /// The unit in metres.
    pub fn si(self) -> f64 {
        match self {
            LengthUnit::M => 1.0,
            LengthUnit::Cm => 0.01,
            LengthUnit::Km => 1000.0,
            LengthUnit::Au => AU,
            LengthUnit::Pc => 648_000.0 / std::f64::consts::PI * AU,
        }
    }
}

impl TimeUnit {
    /// The unit of this name (any case, REBOUND's aliases included).
    pub fn from_name(name: &str) -> Option<Self> {
        find(&TIMES, name)
    }

    /// The canonical names, for error messages.
    pub fn known_names() -> String {
        all_names(&TIMES)
    }

    pub fn name(self) -> &'static str {
        canonical(&TIMES, self)
    }

    /// The unit in seconds.
    pub fn si(self) -> f64 {
        match self {
            TimeUnit::S => 1.0,
            TimeUnit::Hr => 3600.0,
            TimeUnit::Day => 86_400.0,
            TimeUnit::Yr => JULIAN_YEAR,
            TimeUnit::SiderealYr => SIDEREAL_YEAR,
            TimeUnit::Yr2pi => (AU * AU * AU / GM_SUN).sqrt(),
            TimeUnit::Kyr => JULIAN_YEAR * 1e3,
            TimeUnit::Myr => JULIAN_YEAR * 1e6,
            TimeUnit::Gyr => JULIAN_YEAR * 1e9,
        }
    }
}

impl MassUnit {
    /// The unit of this name (any case, REBOUND's aliases included).
    pub fn from_name(name: &str) -> Option<Self> {
        find(&MASSES, name)
    }

    /// The canonical names, for error messages.
    pub fn known_names() -> String {
        all_names(&MASSES)
    }

    pub fn name(self) -> &'static str {
        canonical(&MASSES, self)
    }

    /// The unit in kilograms. Solar-system masses are REBOUND's: GM (JPL DE430) over G_SI.
    pub fn si(self) -> f64 {
        match self {
            MassUnit::Kg => 1.0,
            MassUnit::G => 1e-3,
            MassUnit::Msun => GM_SUN / REBOUND_G_SI,
            MassUnit::Mmercury => mass_from_gm_km3(2.203_178_000_000_002e4),
            MassUnit::Mvenus => mass_from_gm_km3(3.248_585_920_000_000_6e5),
            MassUnit::Mearth => mass_from_gm_km3(3.986_004_354_360_96e5),
            MassUnit::Mmars => mass_from_gm_km3(4.282_837_362_069_909e4),
            MassUnit::Mjupiter => mass_from_gm_km3(1.266_865_349_218_008e8),
            MassUnit::Msaturn => mass_from_gm_km3(3.793_120_749_865_224e7),
            MassUnit::Muranus => mass_from_gm_km3(5.793_951_322_279_009e6),
            MassUnit::Mneptune => mass_from_gm_km3(6.835_099_502_439_672e6),
            MassUnit::Mpluto => mass_from_gm_km3(8.696_138_177_608_748e2),
        }
    }
}

/// Units named as REBOUND names them.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct UnitNames {
    pub length: LengthUnit,
    pub time: TimeUnit,
    pub mass: MassUnit,
}

impl fmt::Display for UnitNames {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}, {}, {}", self.length.name(), self.time.name(), self.mass.name())
    }
}

impl UnitNames {
    /// The scale factors of these units.
    pub fn system(self) -> UnitSystem {
        UnitSystem { length: self.length.si(), time: self.time.si(), mass: self.mass.si(), names: Some(self) }
    }
}

/// A record's unit system: its units of length (m), time (s) and mass (kg), and their names
/// where the record named them. Every conversion between the record and SI goes through
/// these three numbers, so a value converted in and back comes back to rounding.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct UnitSystem {
    pub length: f64,
    pub time: f64,
    pub mass: f64,
    pub names: Option<UnitNames>,
}

impl UnitSystem {
    /// SI itself (m, s, kg).
    pub fn si() -> Self {
        UnitNames { length: LengthUnit::M, time: TimeUnit::S, mass: MassUnit::Kg }.system()
    }

    /// The unit of velocity (m/s).
    pub fn velocity(&self) -> f64 {
        self.length / self.time
    }

    /// G in these units, from G in SI: G [L³ M⁻¹ T⁻²] = G_SI M T²/L³.
    pub fn g_from_si(&self, g_si: f64) -> f64 {
        g_si * self.mass * self.time * self.time / (self.length * self.length * self.length)
    }

    /// G in SI, from G in these units.
    pub fn g_to_si(&self, g: f64) -> f64 {
        g * self.length * self.length * self.length / (self.mass * self.time * self.time)
    }

    /// REBOUND's G (from its G_SI) in these units: 1 for au, yr2pi, M☉; 39.4769… for au, yr,
    /// M☉.
    pub fn rebound_g(&self) -> f64 {
        self.g_from_si(REBOUND_G_SI)
    }

    /// A description for messages: the names, or the scale factors.
    pub fn describe(&self) -> String {
        match self.names {
            Some(names) => names.to_string(),
            None => format!("{} m, {} s, {} kg", self.length, self.time, self.mass),
        }
    }
}
