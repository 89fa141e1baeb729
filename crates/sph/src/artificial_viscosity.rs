//! Monaghan (1992) artificial viscosity, ARA&A 30, 543, eq. (4.1), in the form of
//! PHYSICS.md: for approaching pairs (v_ab · x_ab < 0)
//! Π_ab = (−α c̄ μ_ab + β μ_ab²)/ρ̄_ab, μ_ab = h_ab v_ab·x_ab/(r_ab² + 0.01 h_ab²),
//! with c̄ the mean signal speed and ρ̄ the mean density of the pair; zero otherwise.

/// Π_ab and μ_ab (the latter is zero for receding pairs).
#[inline]
pub fn pi_ab(
    v_dot_x: f64,
    r: f64,
    h_ab: f64,
    c_mean: f64,
    rho_mean: f64,
    alpha: f64,
    beta: f64,
) -> (f64, f64) {
    if v_dot_x >= 0.0 {
        return (0.0, 0.0);
    }
    let av_mu = h_ab * v_dot_x / (r * r + 0.01 * h_ab * h_ab);
    ((-alpha * c_mean * av_mu + beta * av_mu * av_mu) / rho_mean, av_mu)
}
