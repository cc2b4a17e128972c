//! Skein runner: the tick order, written once ([`tick`]), and the two links it runs over —
//! zenoh for the world process ([`process`]) and memory for the in-process run, with every
//! agent's flight software in the same process ([`inproc`]) — plus the scenario loading every
//! entry point shares ([`load`]). The CLI, the Python extension and the tests build on it; it
//! has no clap, plotters or indicatif.

pub mod droplog;
pub mod inproc;
pub mod load;
pub mod process;
mod process_inbox;
pub mod tick;

pub use inproc::{InProc, Pilot};
pub use tick::{Inputs, Link, Sink, Ticker};
