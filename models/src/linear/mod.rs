//! Linear-systems tools shared by model-based controllers.
//!
//! - `riccati.rs`: the finite-horizon differential Riccati equation of the LQ differential game
//!   (dissertation §3.1.1.2, eq. 3.10) integrated backwards from `P(tf) = Qf`, and the gain
//!   schedule of the control law δu = −R_Q⁻¹ B_Qᵀ P(t) s (eq. 3.11).
//!
//! The linearised plants these are solved for live with their models (e.g.
//! `dynamics/slung_linear.rs`, §3.1.1.1).

pub mod riccati;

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
}
