//! Guidance: what a vehicle should fly, from its own state, its neighbours and the leader.

pub mod consensus;
