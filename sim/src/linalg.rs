//! Dense linear algebra the simulator needs at set-up time (never per sample): the matrix
//! exponential, exact zero-order-hold and noise discretisation of a linear system (Van Loan), the
//! discrete algebraic Riccati equation (structure-preserving doubling) and a stability check.
//!
//! Everything returns an error instead of panicking: a singular matrix or a Riccati iteration
//! that does not converge is a design failure the caller reports.

use nalgebra::{DMatrix, linalg::Schur};

/// A set-up computation that failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LinalgError {
    /// A matrix that had to be inverted is singular (or the result is not finite).
    #[error("{0}: singular or non-finite matrix")]
    Singular(&'static str),
    /// An iteration did not converge.
    #[error("{0}: did not converge")]
    NoConvergence(&'static str),
    /// Matrix dimensions do not fit together.
    #[error("{0}: dimension mismatch")]
    Dimension(&'static str),
}

fn all_finite(m: &DMatrix<f64>) -> bool {
    m.iter().all(|v| v.is_finite())
}

fn norm1(m: &DMatrix<f64>) -> f64 {
    (0..m.ncols())
        .map(|j| m.column(j).iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// `e^A` by scaling and squaring with a Taylor series: the scaled matrix has a 1-norm below 1/2,
/// where 20 terms are exact to machine precision.
pub fn expm(a: &DMatrix<f64>) -> Result<DMatrix<f64>, LinalgError> {
    if a.nrows() != a.ncols() {
        return Err(LinalgError::Dimension("expm"));
    }
    if !all_finite(a) {
        return Err(LinalgError::Singular("expm"));
    }
    let n = a.nrows();
    let norm = norm1(a);
    let squarings = if norm > 0.5 {
        (norm / 0.5).log2().ceil() as i32
    } else {
        0
    };
    let scaled = a / 2f64.powi(squarings);
    let mut term = DMatrix::<f64>::identity(n, n);
    let mut sum = DMatrix::<f64>::identity(n, n);
    for k in 1..=20 {
        term = &term * &scaled / k as f64;
        sum += &term;
    }
    for _ in 0..squarings {
        sum = &sum * &sum;
    }
    if all_finite(&sum) {
        Ok(sum)
    } else {
        Err(LinalgError::Singular("expm"))
    }
}

/// Exact zero-order-hold discretisation of `ẋ = A x + B u` over `dt`: `(Φ, Γ)` with
/// `x⁺ = Φ x + Γ u` (Van Loan's block exponential).
pub fn discretize_zoh(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    dt: f64,
) -> Result<(DMatrix<f64>, DMatrix<f64>), LinalgError> {
    let n = a.nrows();
    let m = b.ncols();
    if a.ncols() != n || b.nrows() != n {
        return Err(LinalgError::Dimension("discretize_zoh"));
    }
    let mut block = DMatrix::<f64>::zeros(n + m, n + m);
    block.view_mut((0, 0), (n, n)).copy_from(&(a * dt));
    block.view_mut((0, n), (n, m)).copy_from(&(b * dt));
    let e = expm(&block)?;
    Ok((
        e.view((0, 0), (n, n)).into_owned(),
        e.view((0, n), (n, m)).into_owned(),
    ))
}

/// Exact discretisation of `ẋ = A x + G η` driven by white noise of unit intensity
/// (`E[η(t) η(τ)ᵀ] = I δ(t − τ)`) over `dt`: `(Φ, Qd)` with `x⁺ = Φ x + w`, `Cov(w) = Qd`
/// (Van Loan, 1978).
pub fn discretize_noise(
    a: &DMatrix<f64>,
    g: &DMatrix<f64>,
    dt: f64,
) -> Result<(DMatrix<f64>, DMatrix<f64>), LinalgError> {
    let n = a.nrows();
    if a.ncols() != n || g.nrows() != n {
        return Err(LinalgError::Dimension("discretize_noise"));
    }
    let mut block = DMatrix::<f64>::zeros(2 * n, 2 * n);
    block.view_mut((0, 0), (n, n)).copy_from(&(-a * dt));
    block
        .view_mut((0, n), (n, n))
        .copy_from(&(g * g.transpose() * dt));
    block
        .view_mut((n, n), (n, n))
        .copy_from(&(a.transpose() * dt));
    let e = expm(&block)?;
    let phi = e.view((n, n), (n, n)).transpose();
    let qd = &phi * e.view((0, n), (n, n));
    // Symmetrise: the product is symmetric only up to rounding.
    let qd = (&qd + qd.transpose()) * 0.5;
    Ok((phi, qd))
}

fn inverse(m: DMatrix<f64>, what: &'static str) -> Result<DMatrix<f64>, LinalgError> {
    let inv = m.try_inverse().ok_or(LinalgError::Singular(what))?;
    if all_finite(&inv) {
        Ok(inv)
    } else {
        Err(LinalgError::Singular(what))
    }
}

/// The stabilising solution X of the discrete algebraic Riccati equation
/// `X = AᵀXA − AᵀXB (R + BᵀXB)⁻¹ BᵀXA + Q`, by the structure-preserving doubling algorithm
/// (Chu, Fan & Lin 2005), which converges quadratically also for an open-loop unstable `A`
/// (the R-50's hover phugoid).
pub fn dare(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<DMatrix<f64>, LinalgError> {
    let n = a.nrows();
    if a.ncols() != n
        || b.nrows() != n
        || q.shape() != (n, n)
        || r.shape() != (b.ncols(), b.ncols())
    {
        return Err(LinalgError::Dimension("dare"));
    }
    let r_inv = inverse(r.clone(), "dare: R")?;
    let mut ak = a.clone();
    let mut gk = b * r_inv * b.transpose();
    let mut hk = q.clone();
    let eye = DMatrix::<f64>::identity(n, n);
    for _ in 0..100 {
        let w = inverse(&eye + &gk * &hk, "dare: I + G H")?;
        let a_next = &ak * &w * &ak;
        let g_next = &gk + &ak * &w * &gk * ak.transpose();
        let h_next = &hk + ak.transpose() * &hk * &w * &ak;
        let change = (&h_next - &hk).norm();
        let scale = h_next.norm().max(1.0);
        ak = a_next;
        gk = (&g_next + g_next.transpose()) * 0.5;
        hk = (&h_next + h_next.transpose()) * 0.5;
        if !all_finite(&hk) {
            return Err(LinalgError::Singular("dare"));
        }
        if change <= 1e-12 * scale {
            return Ok(hk);
        }
    }
    Err(LinalgError::NoConvergence("dare"))
}

/// Spectral radius of a square matrix (largest eigenvalue modulus).
pub fn spectral_radius(m: &DMatrix<f64>) -> Result<f64, LinalgError> {
    if m.nrows() != m.ncols() {
        return Err(LinalgError::Dimension("spectral_radius"));
    }
    let schur = Schur::try_new(m.clone(), 1e-13, 10_000)
        .ok_or(LinalgError::NoConvergence("spectral_radius"))?;
    Ok(schur
        .complex_eigenvalues()
        .iter()
        .map(|c| c.norm())
        .fold(0.0, f64::max))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn expm_of_a_rotation_generator_is_a_rotation() {
        let w = 3.0;
        let a = DMatrix::from_row_slice(2, 2, &[0.0, -w, w, 0.0]);
        let e = expm(&a).unwrap();
        assert!((e[(0, 0)] - w.cos()).abs() < 1e-12);
        assert!((e[(1, 0)] - w.sin()).abs() < 1e-12);
    }

    #[test]
    fn noise_discretisation_of_a_gauss_markov_process_is_exact() {
        let (tau, dt) = (2.0, 0.3);
        let a = DMatrix::from_element(1, 1, -1.0 / tau);
        let g = DMatrix::from_element(1, 1, 1.0);
        let (phi, qd) = discretize_noise(&a, &g, dt).unwrap();
        assert!((phi[(0, 0)] - (-dt / tau).exp()).abs() < 1e-12);
        let exact = tau / 2.0 * (1.0 - (-2.0 * dt / tau).exp());
        assert!((qd[(0, 0)] - exact).abs() < 1e-12);
    }

    #[test]
    fn riccati_solution_of_a_scalar_unstable_plant_matches_the_closed_form() {
        // x+ = 1.1 x + u, Q = 1, R = 1: X² − (a² + q r − r) X ... solve the scalar DARE directly.
        let (a, q) = (1.1f64, 1.0f64);
        let x = dare(
            &DMatrix::from_element(1, 1, a),
            &DMatrix::from_element(1, 1, 1.0),
            &DMatrix::from_element(1, 1, q),
            &DMatrix::from_element(1, 1, 1.0),
        )
        .unwrap()[(0, 0)];
        // Scalar DARE with b = r = 1: X = a²X − a²X²/(1 + X) + q.
        let residual = a * a * x - a * a * x * x / (1.0 + x) + q - x;
        assert!(residual.abs() < 1e-10, "{residual}");
        let k = a * x / (1.0 + x);
        assert!((a - k).abs() < 1.0);
    }
}
