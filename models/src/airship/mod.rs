//! The §2.1.4 airship: geometry and coefficients, hull aerodynamics, fins, tilting motors and
//! the 6-DOF model.

pub mod aero;
pub mod fins;
pub mod geometry;
pub mod model;
pub mod motors;

pub use geometry::{AirshipParams, HullCoefficients};
pub use model::{Airship, AsInput, AsState, AsView, AS_DIM};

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
