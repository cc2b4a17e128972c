//! Control laws: plain structs and functions, inputs in, commands out.

pub mod allocation;
pub mod payload;
pub mod se3;
