//! The §2.1.4 airship: geometry and coefficients, hull aerodynamics, fins, tilting motors and
//! the 6-DOF model.

pub mod aero;
pub mod fins;
pub mod geometry;
pub mod metrics;
pub mod model;
pub mod motors;

pub use geometry::{AirshipParams, HullCoefficients};
pub use model::{Airship, AsInput, AsState, AsView, AS_DIM};
