//! Assemblies stepped together beyond a single free body.

pub mod cable_team;
