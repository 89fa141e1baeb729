//! The Tillotson (1962) equation of state in the form of Melosh (1989), "Impact Cratering",
//! appendix II, as the seed writes it (eqs. Pl and Ph), with the region logic of
//! docs/physics.md ("Tillotson EOS"): the compressed/cold form P_c where ρ ≥ ρ0 or u < u_iv, the
//! expanded form P_e where u > u_cv, and a linear blend in u between them, both evaluated
//! at the actual (ρ, u).
//!
//! Tension is allowed (negative P in cold expanded states): solids need it, and damage
//! limits it. The sound speed is the thermodynamic one of the pressure actually used,
//! c² = ∂P/∂ρ|_u + (P/ρ²) ∂P/∂u|_ρ, with the derivatives taken analytically; where
//! c² < c_min² the floor c_min = 0.01 sqrt(A/ρ0) applies.

use super::PressureSoundSpeed;
use serde::{Deserialize, Serialize};

/// Tillotson parameters (SI). `tillotson_mu` in the code below is η − 1 (docs/physics.md's names).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Tillotson {
    /// Uncompressed density ρ0 (kg/m³).
    pub rho0: f64,
    /// Linear coefficient A (Pa); the seed sets it to the bulk modulus.
    #[serde(rename = "a_bulk")]
    pub a_bulk: f64,
    /// Quadratic coefficient B (Pa).
    #[serde(rename = "b_quad")]
    pub b_quad: f64,
    /// E0 (J/kg).
    pub e0: f64,
    /// Specific energy of incipient vaporisation u_iv (J/kg).
    pub u_iv: f64,
    /// Specific energy of complete vaporisation u_cv (J/kg).
    pub u_cv: f64,
    /// Dimensionless a.
    pub a: f64,
    /// Dimensionless b.
    pub b: f64,
    /// Dimensionless α of the expanded branch.
    pub alpha: f64,
    /// Dimensionless β of the expanded branch.
    pub beta: f64,
    /// Optional cold-expansion cut-off: P = 0 for ρ < ρ_limit ρ0 and u < u_cv (miluphcuda
    /// uses 0.9). Off by default: tension is allowed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rho_limit: Option<f64>,
    /// Optional tension floor P ≥ −P_min (Pa), for materials that do not fracture (the
    /// lucite bullet), which would otherwise glue themselves to the target.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tension_floor: Option<f64>,
}

/// Which branch of the Tillotson EOS applies at a state.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TillotsonRegion {
    /// ρ ≥ ρ0: the compressed form P_c.
    Compressed,
    /// ρ < ρ0 and u < u_iv: still P_c, now possibly in tension.
    ExpandedCold,
    /// ρ < ρ0 and u_iv ≤ u ≤ u_cv: linear in u between P_c and P_e.
    PartialVaporisation,
    /// ρ < ρ0 and u > u_cv: the expanded form P_e.
    Vaporised,
}

/// A pressure with its partial derivatives (∂P/∂ρ at fixed u, ∂P/∂u at fixed ρ).
#[derive(Clone, Copy, Debug)]
struct Branch {
    p: f64,
    dp_drho: f64,
    dp_du: f64,
}

impl Tillotson {
    /// The region of (ρ, u).
    pub fn region(&self, rho: f64, u: f64) -> TillotsonRegion {
        if rho >= self.rho0 {
            TillotsonRegion::Compressed
        } else if u < self.u_iv {
            TillotsonRegion::ExpandedCold
        } else if u > self.u_cv {
            TillotsonRegion::Vaporised
        } else {
            TillotsonRegion::PartialVaporisation
        }
    }

    /// The floor of the sound speed, c_min = 0.01 sqrt(A/ρ0) (docs/physics.md).
    pub fn sound_speed_floor(&self) -> f64 {
        0.01 * (self.a_bulk / self.rho0).sqrt()
    }

    /// P_c, the compressed/cold form (Melosh 1989, eq. AII.1; the seed's eq. Pl).
    fn compressed(&self, rho: f64, u: f64) -> Branch {
        let eta = rho / self.rho0;
        let tillotson_mu = eta - 1.0;
        let omega = u / (self.e0 * eta * eta) + 1.0;
        let g = self.a + self.b / omega;
        // ∂ω/∂ρ = −2(ω − 1)/ρ, ∂ω/∂u = (ω − 1)/u = 1/(E0 η²).
        let b_term = self.b * (omega - 1.0) / (omega * omega);
        Branch {
            p: g * rho * u + self.a_bulk * tillotson_mu + self.b_quad * tillotson_mu * tillotson_mu,
            dp_drho: g * u + 2.0 * b_term * u + (self.a_bulk + 2.0 * self.b_quad * tillotson_mu) / self.rho0,
            dp_du: g * rho - b_term * rho,
        }
    }

    /// P_e, the expanded form (Melosh 1989, eq. AII.5; the seed's eq. Ph).
    fn expanded(&self, rho: f64, u: f64) -> Branch {
        let eta = rho / self.rho0;
        let tillotson_mu = eta - 1.0;
        let omega = u / (self.e0 * eta * eta) + 1.0;
        let z = self.rho0 / rho - 1.0;
        let dz_drho = -self.rho0 / (rho * rho);
        let e_alpha = (-self.alpha * z * z).exp();
        let e_beta = (-self.beta * z).exp();
        let b_term = self.b * (omega - 1.0) / (omega * omega);
        let bracket = self.b * rho * u / omega + self.a_bulk * tillotson_mu * e_beta;
        let dbracket_drho = self.b * u / omega + 2.0 * b_term * u + self.a_bulk / self.rho0 * e_beta
            - self.a_bulk * tillotson_mu * e_beta * self.beta * dz_drho;
        let dbracket_du = self.b * rho / omega - b_term * rho;
        Branch {
            p: self.a * rho * u + bracket * e_alpha,
            dp_drho: self.a * u + dbracket_drho * e_alpha
                - bracket * e_alpha * 2.0 * self.alpha * z * dz_drho,
            dp_du: self.a * rho + dbracket_du * e_alpha,
        }
    }

    /// The pressure actually used at (ρ, u), with its derivatives, before the floors.
    fn branch(&self, rho: f64, u: f64) -> Branch {
        let zero = Branch { p: 0.0, dp_drho: 0.0, dp_du: 0.0 };
        if let Some(limit) = self.rho_limit {
            if rho < limit * self.rho0 && u < self.u_cv {
                return zero;
            }
        }
        let raw = if rho >= self.rho0 || u < self.u_iv {
            self.compressed(rho, u)
        } else if u > self.u_cv {
            self.expanded(rho, u)
        } else {
            let c = self.compressed(rho, u);
            let e = self.expanded(rho, u);
            let span = self.u_cv - self.u_iv;
            let we = (u - self.u_iv) / span;
            let wc = (self.u_cv - u) / span;
            Branch {
                p: we * e.p + wc * c.p,
                dp_drho: we * e.dp_drho + wc * c.dp_drho,
                dp_du: we * e.dp_du + wc * c.dp_du + (e.p - c.p) / span,
            }
        };
        match self.tension_floor {
            Some(p_min) if raw.p < -p_min => Branch { p: -p_min, ..zero },
            _ => raw,
        }
    }

    /// The pressure at (ρ, u), with the options this material has switched on.
    pub fn pressure_from_density_energy(&self, rho: f64, u: f64) -> f64 {
        self.branch(rho, u).p
    }

    /// Pressure and thermodynamic sound speed (with its floor) at (ρ, u).
    pub fn pressure_sound_speed_from_density_energy(&self, rho: f64, u: f64) -> PressureSoundSpeed {
        let br = self.branch(rho, u);
        let c2 = br.dp_drho + br.p / (rho * rho) * br.dp_du;
        let floor = self.sound_speed_floor();
        PressureSoundSpeed { pressure: br.p, sound_speed: if c2 > floor * floor { c2.sqrt() } else { floor } }
    }
}
