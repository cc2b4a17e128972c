//! Skein agent: one vehicle's flight software (guidance, control, estimation) behind the
//! [`Flight`] trait, and the agent process that hosts it over zenoh.

pub mod control;
pub mod estimation;
pub mod flight;
pub mod guidance;
pub mod process;
pub mod telemetry;

pub use flight::{Flight, MultirotorFlight};
