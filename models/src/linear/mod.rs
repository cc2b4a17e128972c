//! Linear-systems tools shared by model-based controllers.
//!
//! - `riccati.rs`: the finite-horizon differential Riccati equation of the LQ differential game
//!   (dissertation §3.1.1.2, eq. 3.10) integrated backwards from `P(tf) = Qf`, and the gain
//!   schedule of the control law δu = −R_Q⁻¹ B_Qᵀ P(t) s (eq. 3.11).
//! - `care.rs`: the algebraic Riccati equation of the infinite-horizon LQ regulator (§3.2.1.2,
//!   K = R⁻¹BᵀP) by the Hamiltonian's matrix sign function and Newton–Kleinman refinement, with
//!   residual and closed-loop checks; and the Lyapunov solver it uses.
//!
//! The linearised plants these are solved for live with their models (e.g.
//! `dynamics/slung_linear.rs`, §3.1.1.1).

pub mod care;
pub mod riccati;

pub use care::{solve_care, solve_lyapunov, Care, CARE_RESIDUAL_TOL};
pub use riccati::{solve_dre, solve_dre_gains, DreSchedule, GainSchedule};

/// Why a linear-systems computation failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LinearError {
    /// Matrix shapes do not agree.
    #[error("dimension mismatch: {0}")]
    Dimension(String),
    /// A weight that must be positive definite is not (its Cholesky factorisation failed).
    #[error("{0} is not positive definite")]
    NotPositiveDefinite(&'static str),
    /// The Riccati solution left the finite, positive-semidefinite branch at time `t`: for the
    /// game this is a conjugate point (γ too small for the horizon).
    #[error("Riccati solution diverged at t = {t} s ({what}); for the game, γ = {gamma} is too small (conjugate point)")]
    Diverged {
        t: f64,
        gamma: f64,
        what: &'static str,
    },
    /// A time grid or scalar parameter is unusable.
    #[error("invalid parameter: {0}")]
    Invalid(String),
    /// A state needed to form the error state was not supplied.
    #[error("missing state: {0}")]
    MissingState(&'static str),
    /// An input matrix has a NaN or infinite entry.
    #[error("{0} has a non-finite entry")]
    NonFinite(&'static str),
    /// A weight that must be symmetric is not.
    #[error("{0} is not symmetric")]
    NotSymmetric(&'static str),
    /// A weight that must be positive semidefinite has a negative eigenvalue.
    #[error("{name} is not positive semidefinite (smallest eigenvalue {min_eig:e})")]
    NotPositiveSemidefinite { name: &'static str, min_eig: f64 },
    /// The algebraic Riccati equation has no stabilising solution.
    #[error("no stabilising Riccati solution: {0}")]
    NotStabilizable(String),
    /// The closed loop A − BK has an eigenvalue with nonnegative real part.
    #[error("closed loop A − BK is not Hurwitz (max Re λ = {max_real:e})")]
    NotHurwitz { max_real: f64 },
    /// A computed solution does not satisfy its equation to the required accuracy.
    #[error("relative residual {residual:e} exceeds the tolerance {tol:e}")]
    Residual { residual: f64, tol: f64 },
    /// A linear operator that must be invertible is (numerically) singular.
    #[error("singular: {0}")]
    Singular(String),
}
