//! Skein models: the continuous equations of every body Skein simulates and the integrators
//! that step them. No zenoh and no rerun: the world builds its truth from these, and a
//! model-based controller builds its own instance from its own parameter set, so the two can
//! differ (model mismatch).
//!
//! - `dynamics/`: multi-rotor rigid body (`multirotor.rs`), its rotors as a separate wrench
//!   source (`propulsion.rs`), ground contact, N-link cables with point or rigid payloads
//!   (`chain/`, `cable.rs`, `slung.rs`, `coop_point.rs`, `coop_rigid.rs`), the catenary and
//!   the §2.1.1.1 study of the N-link cable against it (`catenary_study.rs`), cable teams
//!   built from a scenario (`team.rs`), and the hover linearisations of the §3.1.1 LQ game
//!   (`slung_linear.rs`);
//! - `airship/`: the §2.1.4 airship (geometry, hull aerodynamics, fins, motors, 6-DOF model)
//!   and the §3.2.1 trim study with its open- and closed-loop poles (`poles.rs`);
//! - `linear/`: linear-systems tools for model-based controllers (finite-horizon game Riccati
//!   equation, eq. 3.10, and its gain schedule);
//! - `integrators/`: RK4 and the Lie-group variational integrator (Algorithm 1);
//! - `wind/` (steady and Dryden turbulence), `terrain.rs`: the environment;
//! - `sensors.rs`: the on-board sensors' error model.

pub mod airship;
pub mod dynamics;
pub mod integrators;
pub mod linear;
pub mod sensors;
pub mod terrain;
pub mod wind;
