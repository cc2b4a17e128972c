//! Skein world: physics, wind, sensing, the clock, outputs and rerun streaming, and the world
//! process that drives them over zenoh.

pub mod airship;
pub mod assembly;
pub mod bodies;
pub mod coupling;
pub mod droplog;
pub mod links;
pub mod metrics;
pub mod observe;
pub mod outputs;
pub mod process;
pub mod sensing;
pub mod setup;
pub mod sim;
pub mod viz;
pub mod viz_cable;

// The models the world integrates, under the paths the world has always used.
pub use skein_models::{dynamics, integrators, terrain, wind};

pub use sim::WorldCore;
