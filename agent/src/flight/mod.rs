//! Flight software behind one trait. Whatever the vehicle, the host hands its flight software
//! the same inputs each tick — its sensed state, the shares of its in-neighbours heard this
//! tick and, when pinned, the leader — and gets back its command (actuation, report) and the
//! share it publishes to its out-neighbours. The agent process and the in-process runner both
//! go through [`Flight::update`], so a lockstep run is bit-identical either way.
//!
//! - `multirotor.rs`: guidance (consensus) → SE(3) attitude control → rotor allocation;
//! - `airship/`: take-off/landing guidance and L1 → NDI → allocation, with TECS;
//! - `open_loop.rs`: the constant-thrust law of the §2.2.3 cable studies;
//! - `carrier.rs`: suspended-payload control of a cable-team vehicle (§3.1.2, §4.1.2);
//! - `lq_game.rs`: the LQ differential game's hover stabiliser of a slung load (§3.1.1).
//! - `external.rs`: actions from outside Rust (Python) flown through the vehicle's own stack.

#[macro_use]
mod macros {}
pub mod airship;
pub mod carrier;
pub mod external;
pub mod lq_game;
pub mod multirotor;
pub mod open_loop;

use skein_core::msg::{CmdMsg, LeaderMsg, ShareMsg, StateMsg};
use skein_core::scenario::{FlightKind, Scenario, VehicleKind};
use skein_core::SkeinError;

pub use airship::AirshipFlight;
pub use multirotor::{MultirotorFlight, Signals};

/// One vehicle's flight software.
pub trait Flight: Send {
    /// One control tick: `shares` holds the share(k−1) of in-neighbours that contributed (any
    /// order); `leader` is leader(k) when this agent is pinned and heard it.
    fn update(
        &mut self,
        st: &StateMsg,
        shares: &[ShareMsg],
        leader: Option<&LeaderMsg>,
    ) -> (CmdMsg, ShareMsg);

    /// The multi-rotor signals the agent logs to the recording, when this flight has them.
    fn signals(&self) -> Option<&Signals> {
        None
    }
}

impl Flight for MultirotorFlight {
    fn update(
        &mut self,
        st: &StateMsg,
        shares: &[ShareMsg],
        leader: Option<&LeaderMsg>,
    ) -> (CmdMsg, ShareMsg) {
        MultirotorFlight::update(self, st, shares, leader)
    }
    fn signals(&self) -> Option<&Signals> {
        Some(&self.signals)
    }
}

impl Flight for AirshipFlight {
    /// The airship flies its own mission: it publishes its share, so it can be a node that
    /// others follow, and hears its in-neighbours and the leader without steering by them
    /// (as a relay, it passes the leader on).
    fn update(
        &mut self,
        st: &StateMsg,
        _shares: &[ShareMsg],
        leader: Option<&LeaderMsg>,
    ) -> (CmdMsg, ShareMsg) {
        AirshipFlight::update(self, st, leader)
    }
}

/// The cable team vehicle `index` flies in (for flight software that only flies on a cable).
pub(crate) fn cable_team<'a>(
    scn: &'a Scenario,
    index: usize,
    who: &str,
) -> Result<&'a skein_core::scenario::CableTeam, SkeinError> {
    scn.cable_teams
        .iter()
        .find(|t| t.agents.contains(&index))
        .ok_or_else(|| {
            SkeinError::Other(format!(
                "{who} flies a cable-team vehicle; this one is in none"
            ))
        })
}

/// `Flight` for flight software that needs only its own sensed state (no shares, no leader).
macro_rules! state_only_flight {
    ($t:ty) => {
        impl $crate::flight::Flight for $t {
            fn update(
                &mut self,
                st: &skein_core::msg::StateMsg,
                _shares: &[skein_core::msg::ShareMsg],
                _leader: Option<&skein_core::msg::LeaderMsg>,
            ) -> (skein_core::msg::CmdMsg, skein_core::msg::ShareMsg) {
                <$t>::update(self, st)
            }
        }
    };
}
pub(crate) use state_only_flight;

/// The flight software agent `index` runs, chosen by its node's `flight` and else by its
/// vehicle kind: consensus-guided SE(3) control for a multi-rotor, the NDI autopilot for the
/// airship.
pub fn build(scn: &Scenario, index: usize) -> Result<Box<dyn Flight>, SkeinError> {
    match scn.flights[index] {
        FlightKind::OpenLoop => return Ok(Box::new(open_loop::OpenLoopFlight::new(scn, index)?)),
        FlightKind::Carrier => return Ok(Box::new(carrier::CarrierFlight::new(scn, index)?)),
        FlightKind::LqGame => return Ok(Box::new(lq_game::LqGameFlight::new(scn, index)?)),
        FlightKind::Default => {}
    }
    Ok(match scn.kinds[index] {
        VehicleKind::Airship => match AirshipFlight::new(scn, index)? {
            Some(a) => Box::new(a),
            None => {
                return Err(SkeinError::Other(
                    "an airship node needs an [airship] section".into(),
                ))
            }
        },
        _ => Box::new(MultirotorFlight::new(scn, index)),
    })
}
