//! The discrete algebraic Riccati equation, solved by the structure-preserving doubling
//! algorithm: the one solver behind the LQR's regulator and filter, and the oracle's gain.

use nalgebra::DMatrix;

/// Why a Riccati equation has no solution the doubling algorithm finds.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RiccatiError {
    /// A matrix to invert is singular.
    #[error("a matrix in the Riccati iteration is singular")]
    Singular,
    /// It did not converge.
    #[error("the Riccati iteration did not converge in {0} doublings")]
    NoConvergence(usize),
}

/// The most doublings: each squares the convergence factor, so 60 is far more than enough.
const DOUBLINGS: usize = 60;

/// The stabilising solution X of the discrete algebraic Riccati equation
/// X = A'XA - (A'XB + N)(R + B'XB)^-1 (B'XA + N') + Q of the cost sum x'Qx + 2x'Nu + u'Ru, and
/// the gain K = (R + B'XB)^-1 (B'XA + N') of u = -K x.
pub fn dare(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    n: &DMatrix<f64>,
) -> Result<(DMatrix<f64>, DMatrix<f64>), RiccatiError> {
    let rinv = r.clone().try_inverse().ok_or(RiccatiError::Singular)?;
    // The cross term removed: u = v - R^-1 N' x.
    let mut ak = a - b * &rinv * n.transpose();
    let mut gk = b * &rinv * b.transpose();
    let mut hk = q - n * &rinv * n.transpose();
    let id = DMatrix::<f64>::identity(a.nrows(), a.ncols());
    let mut converged = false;
    for _ in 0..DOUBLINGS {
        let w = (&id + &gk * &hk)
            .try_inverse()
            .ok_or(RiccatiError::Singular)?;
        let a_next = &ak * &w * &ak;
        let g_next = &gk + &ak * &w * &gk * ak.transpose();
        let h_next = &hk + ak.transpose() * &hk * &w * &ak;
        let change = (&h_next - &hk).norm();
        (ak, gk, hk) = (a_next, g_next, h_next);
        // Quadratic convergence ends at rounding: 1e-12 of the solution is reached in a few
        // doublings more than the last digit that moves.
        if change <= 1e-12 * hk.norm().max(1e-300) {
            converged = true;
            break;
        }
    }
    if !converged {
        return Err(RiccatiError::NoConvergence(DOUBLINGS));
    }
    let x = (&hk + hk.transpose()) * 0.5;
    let gain = (r + b.transpose() * &x * b)
        .try_inverse()
        .ok_or(RiccatiError::Singular)?
        * (b.transpose() * &x * a + n.transpose());
    Ok((x, gain))
}
