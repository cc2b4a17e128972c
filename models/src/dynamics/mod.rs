//! Vehicle and environment dynamics (continuous equations of motion), plus their hover
//! linearisations for model-based control (`slung_linear.rs`, §3.1.1).

pub mod cable;
pub mod catenary;
pub mod catenary_study;
pub mod chain;
pub mod coop_point;
pub mod coop_rigid;
pub mod ground;
pub mod multirotor;
pub mod propulsion;
pub mod slung;
pub mod slung_linear;
pub mod team;

pub use multirotor::{MrInput, MrState, Multirotor, MR_DIM};
pub use propulsion::{rotor_geometry, Propulsion};
