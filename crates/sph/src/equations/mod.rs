//! The pair terms of the right-hand side, one type per equation,
//! composed into the one fused pair loop of [`crate::rates`] at compile time.
//!
//! Every term reads the same [`Pair`] (the separation, the kernel gradient computed once,
//! the relative velocity) and adds to the particle's [`Sums`]; the momentum terms add to
//! the pair's specific force, which enters Σ m_b (…) once all of them have added to it.
//! The loop is generic over the optional terms: a term that is off is the [`Off`] type, whose
//! `pair` is empty, so each combination is its own monomorphised loop without a branch per
//! pair, and no trait object is ever called in it. A new pair term is one file here with a
//! [`PairTerm`] implementation, a field of [`Sums`] if it sums something new, and one call in
//! the loop.
//!
//! Within one accumulator the terms add in a fixed order (momentum, then artificial
//! viscosity, then artificial stress), so the sums are those of the single closure this
//! replaces, bit for bit.

pub mod artificial_stress;
pub mod artificial_viscosity;
pub mod continuity;
pub mod momentum_energy;
pub mod velocity_gradient;
pub mod xsph;

/// What a particle's partners read of it in the pair pass, packed in one record (152 bytes)
/// so that a neighbour costs a few cache lines rather than one per field; what the pair rule
/// reads comes first.
#[derive(Clone, Copy)]
pub struct Partner {
    pub pos: [f64; 3],
    pub h: f64,
    pub vel: [f64; 3],
    pub mass: f64,
    /// V = m/ρ.
    pub volume: f64,
    pub density: f64,
    pub signal_speed: f64,
    /// Artificial-viscosity α and β (fixed, or the particle's own under the switch).
    pub av_alpha: f64,
    pub av_beta: f64,
    /// σ/ρ², symmetric: xx, yy, zz, xy, xz, yz.
    pub sigma_over_rho2: [f64; 6],
}

/// One interacting pair (a, b), r_ab < 2 h_ab, as every term sees it.
pub struct Pair<'a> {
    /// The particles' indices.
    pub a: usize,
    pub b: usize,
    pub me: &'a Partner,
    pub nb: &'a Partner,
    /// x_ab = x_a − x_b (the minimum image in a periodic box), r_ab = |x_ab|.
    pub x: [f64; 3],
    pub r: f64,
    /// h_ab = (h_a + h_b)/2 and its inverse.
    pub h_ab: f64,
    pub inv_h: f64,
    /// ∇_a W_ab.
    pub grad: [f64; 3],
    /// v_ab = v_a − v_b, and v_ab · ∇_a W_ab.
    pub v: [f64; 3],
    pub v_dot_grad: f64,
}

/// A particle's sums over its pairs.
#[derive(Default)]
pub struct Sums {
    /// dρ/dt.
    pub ddensity: f64,
    /// The correction matrix M = −Σ V_b x_ab ⊗ ∇W, symmetric (∇W ∥ x_ab): xx, yy, zz, xy,
    /// xz, yz.
    pub m_corr: [f64; 6],
    /// The uncorrected velocity gradient −Σ V_b v_ab ⊗ ∇W, by rows.
    pub grad_v: [[f64; 3]; 3],
    /// du/dt from the stress (the conjugate of the momentum equation's σ_a term).
    pub du_stress: f64,
    /// dv/dt: Σ m_b times each pair's specific force.
    pub acc: [f64; 3],
    /// du/dt from the artificial viscosity.
    pub du_av: f64,
    /// max_b |μ_ab| over approaching pairs, for the Courant limit.
    pub max_av_mu: f64,
    /// The XSPH velocity correction Σ m_b/ρ̄_ab v_ba W_ab.
    pub xsph: [f64; 3],
    /// Interacting pairs.
    pub count: u32,
}

/// One equation's contribution of a pair.
pub trait PairTerm {
    /// Adds the pair's contribution: to `force`, the pair's specific force (per m_b), for
    /// momentum terms; to `sums` otherwise.
    fn pair(&self, pair: &Pair, force: &mut [f64; 3], sums: &mut Sums);
}

/// A term that is off.
pub struct Off;

impl PairTerm for Off {
    #[inline(always)]
    fn pair(&self, _: &Pair, _: &mut [f64; 3], _: &mut Sums) {}
}

/// The six components of a symmetric matrix (xx, yy, zz, xy, xz, yz).
#[inline]
pub fn sym6(m: &nalgebra::Matrix3<f64>) -> [f64; 6] {
    [m[(0, 0)], m[(1, 1)], m[(2, 2)], m[(0, 1)], m[(0, 2)], m[(1, 2)]]
}

/// S x for a symmetric S in [`sym6`] form.
#[inline]
pub fn sym_mul(s: &[f64; 6], x: &[f64; 3]) -> [f64; 3] {
    [
        s[0] * x[0] + s[3] * x[1] + s[4] * x[2],
        s[3] * x[0] + s[1] * x[1] + s[5] * x[2],
        s[4] * x[0] + s[5] * x[1] + s[2] * x[2],
    ]
}
