//! The §2.1.4 airship: geometry and coefficients, hull aerodynamics, fins, tilting motors and
//! the 6-DOF model; for §3.2.1 "Linear Control" the normalised-input mixers and the
//! linearisation of §3.2.1.1 (mixer, linearize), the trim solver of §3.2.1.3 (trim) and the
//! trim study's sweeps with their open- and closed-loop poles (poles).

pub mod aero;
pub mod fins;
pub mod geometry;
pub mod linearize;
pub mod mixer;
pub mod model;
pub mod motors;
pub mod poles;
pub mod trim;

pub use geometry::{AirshipParams, HullCoefficients};
pub use linearize::{
    linearize, linearize_at, rates, rates_in_wind, JacobianCheck, Linear, LAT_INPUTS, LAT_STATES,
    LON_INPUTS, LON_STATES,
};
pub use mixer::{mix, mix_matrix, within_limits, N_ETA};
pub use model::{Airship, AsInput, AsState, AsView, AS_DIM};
pub use trim::{sweep, trim, TrimDemand, TrimError, TrimPoint};

/// A parameter set the airship model cannot be built from.
#[derive(Debug, thiserror::Error)]
pub enum AirshipError {
    /// The least-squares fit of the fin lift curve (Fig. 2.19) has a singular normal matrix.
    #[error("fin lift fit is singular (fin_cl_max = {0})")]
    SingularFinFit(f64),
    /// The mass matrix (rigid body plus added mass) is not invertible.
    #[error("airship mass matrix is singular: check mass, inertia and volume")]
    SingularMass,
}
