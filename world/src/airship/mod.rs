//! The airship in the world: its model lives in `skein_models::airship` (re-exported here);
//! the world adds the mission metrics.

pub mod metrics;

pub use skein_models::airship::*;
