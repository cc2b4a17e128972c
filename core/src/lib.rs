//! Skein shared crate: wire messages, key expressions, topology and scenario file schemas,
//! SO(3)/S² maths, and the one module that touches zenoh (`bus`).

pub mod auth;
pub mod bus;
pub mod error;
pub mod formation;
pub mod keys;
pub mod locate;
pub mod math;
pub mod msg;
pub mod params;
pub mod scenario;
pub mod topology;

pub use error::{FileError, SkeinError};
