//! Skein world: physics, wind, sensing, the clock, outputs and rerun streaming, and the world
//! process that drives them over zenoh.

pub mod airship;
pub mod cable_process;
pub mod cable_world;
pub mod dynamics;
pub mod integrators;
pub mod links;
pub mod outputs;
pub mod process;
pub mod sensing;
pub mod sim;
pub mod viz;
pub mod viz_cable;
pub mod wind;

pub use sim::WorldCore;
