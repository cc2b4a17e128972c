//! Metrics plug-ins per concern, fed by the outputs every tick: cable teams, docking, the
//! live connectivity of the graph in force, terrain safety, suspended-payload tracking, the on-board estimators' consistency. (The formation metrics live in `outputs.rs`,
//! the airship's mission metrics in `airship/metrics.rs`.)

pub mod cable;
pub mod connectivity;
pub mod docking;
pub mod estimation;
pub mod payload;
pub mod safety;
pub mod swing;
pub mod tracking;
