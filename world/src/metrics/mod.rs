//! Metrics plug-ins per concern, fed by the outputs every tick (docking and cable teams for now; formation,
//! mission and cable metrics still live in `outputs.rs`, `airship/metrics.rs` and the cable
//! runner).

pub mod cable;
pub mod docking;
