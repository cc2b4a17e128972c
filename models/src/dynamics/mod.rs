//! Vehicle and environment dynamics (continuous equations of motion).

pub mod cable;
pub mod catenary;
pub mod chain;
pub mod coop_point;
pub mod coop_rigid;
pub mod ground;
pub mod multirotor;
pub mod propulsion;
pub mod slung;
pub mod team;

pub use multirotor::{MrInput, MrState, Multirotor, MR_DIM};
pub use propulsion::{rotor_geometry, Propulsion};
