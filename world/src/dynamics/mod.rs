//! Vehicle and environment dynamics (continuous equations of motion).

pub mod cable;
pub mod catenary;
pub mod chain;
pub mod coop_point;
pub mod coop_rigid;
pub mod ground;
pub mod multirotor;
pub mod slung;

pub use multirotor::{rotor_geometry, MrInput, MrState, Multirotor, MR_DIM};
