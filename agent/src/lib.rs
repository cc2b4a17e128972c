//! Skein agent: one vehicle's flight software (guidance, control, estimation) and the agent
//! process that runs it over zenoh.

pub mod airship;
pub mod cable;
pub mod control;
pub mod estimation;
pub mod flight;
pub mod process;
pub mod telemetry;

pub use flight::FlightSoftware;
