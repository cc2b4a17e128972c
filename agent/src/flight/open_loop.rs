//! The open-loop flight software of the §2.2.3 cable studies: every vehicle of its team
//! thrusts vertically with an equal share of the team's total weight (vehicles, cables,
//! payload) and commands no moment, whatever it senses. The share comes from the agent's own
//! model of its team, built from its own parameter set (`[flight_vehicle]` over `[vehicle]`),
//! so a mass mismatch with the world shows up as drift.

use skein_core::math::{Mat3, Vec3, GRAVITY};
use skein_core::msg::{Actuation, CmdMsg, ShareMsg, StateMsg, WIRE_VERSION};
use skein_core::scenario::Scenario;
use skein_core::SkeinError;
use skein_models::dynamics::{slung, team};

#[derive(Debug, Clone)]
pub struct OpenLoopFlight {
    pub index: usize,
    /// Collective thrust, N.
    pub thrust: f64,
}

impl OpenLoopFlight {
    pub fn new(scn: &Scenario, index: usize) -> Result<Self, SkeinError> {
        let t = super::cable_team(scn, index, "open_loop")?;
        let p = &scn.flight_vehicle;
        let vm = slung::VehicleMass {
            mass: p.mass,
            inertia: Mat3::from_fn(|r, c| p.inertia[r][c]),
        };
        let (sys, _) = team::build(&t.spec, &vm, Vec3::zeros(), GRAVITY)
            .map_err(|e| SkeinError::Other(format!("cable team model: {e}")))?;
        let c = t
            .agents
            .iter()
            .position(|&a| a == index)
            .expect("found above");
        Ok(Self {
            index,
            thrust: slung::hover_inputs(&sys)[c].thrust,
        })
    }

    pub fn update(&mut self, st: &StateMsg) -> (CmdMsg, ShareMsg) {
        let s = &st.sensed;
        let share = ShareMsg::new(st.tick, self.index as u16, s.pos, s.vel);
        let cmd = CmdMsg {
            version: WIRE_VERSION,
            tick: st.tick,
            agent: self.index as u16,
            act: Actuation::Thrust([self.thrust, 0.0, 0.0, 0.0]),
            share,
            report: Default::default(),
            request: skein_core::msg::Request::None,
            tag: 0,
        };
        (cmd, share)
    }
}

super::state_only_flight!(OpenLoopFlight);
