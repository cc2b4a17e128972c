//! Guidance and control laws: plain structs and functions, inputs in, commands out.

pub mod allocation;
pub mod consensus;
pub mod se3;
