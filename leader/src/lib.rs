//! Skein leader: the virtual leader's trajectory (x0, v0, f0) and the mission phase schedule,
//! and the leader process that publishes them tick by tick.

pub mod process;
pub mod schedule;
pub mod trajectory;

pub use schedule::LeaderCore;
