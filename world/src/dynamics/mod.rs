//! Vehicle and environment dynamics (continuous equations of motion).

pub mod ground;
pub mod multirotor;

pub use multirotor::{rotor_geometry, MrInput, MrState, Multirotor, MR_DIM};
