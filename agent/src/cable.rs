//! A cable-run vehicle's flight software and the agent process that runs it.
//!
//! [`CableFlight`] is a plain struct: the vehicle's own sensed state and cable view in
//! ([`CableStateMsg`]), its actuator command out ([`CableCmdMsg`]: collective thrust and body
//! moment). The agent process calls it from its state subscription; the in-process runner
//! (`skein run --inproc`) calls the very same `update`, so both give bit-identical runs.
//!
//! The dissertation's §2.2.3 cases are open loop: every vehicle thrusts vertically with an
//! equal share of the total weight (vehicles, cables and payload) and commands no moment,
//! whatever it senses. The world steps the VI and RK4 copies side by side and sends each
//! agent its view in both; the agent answers for its vehicle in each copy with one command
//! per copy (the same one here, as the law is open loop; a closed-loop controller would
//! answer each copy from that copy's view).

use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use skein_core::bus::{Bus, BusConfig, Pub, WorldSignal};
use skein_core::keys::Keys;
use skein_core::msg::{decode, CableAct, CableCmdMsg, CableStateMsg, MAX_COPIES, WIRE_VERSION};
use skein_core::scenario_cable::CableScenario;
use skein_core::SkeinError;

use crate::process::AgentExit;

/// Open-loop cable flight software for one vehicle.
#[derive(Debug, Clone)]
pub struct CableFlight {
    pub index: usize,
    /// Collective thrust, N: the vehicle's share of the total weight.
    pub thrust: f64,
}

impl CableFlight {
    pub fn new(scn: &CableScenario, index: usize) -> Result<Self, SkeinError> {
        // The mission model of what the team carries: the same coupled system the world
        // integrates, asked only for its total mass and gravity.
        let (sys, _) = skein_models::dynamics::team::build(scn)
            .map_err(|e| SkeinError::Other(format!("cable model: {e}")))?;
        let hover = skein_models::dynamics::slung::hover_inputs(&sys);
        let e = hover.get(index).ok_or_else(|| {
            SkeinError::Other(format!(
                "vehicle {index} out of range ({} vehicles)",
                hover.len()
            ))
        })?;
        Ok(Self {
            index,
            thrust: e.thrust,
        })
    }

    /// One control tick: a command for this vehicle in each integrator copy of `st`.
    pub fn update(&mut self, st: &CableStateMsg) -> CableCmdMsg {
        let n = (st.n_copies as usize).min(MAX_COPIES);
        let mut acts = [CableAct::default(); MAX_COPIES];
        for a in acts.iter_mut().take(n) {
            *a = CableAct {
                thrust: self.thrust,
                moment: [0.0; 3],
            };
        }
        CableCmdMsg {
            version: WIRE_VERSION,
            tick: st.tick,
            agent: self.index as u16,
            n_copies: n as u8,
            acts,
        }
    }
}

pub struct CableAgentArgs {
    pub scenario: CableScenario,
    pub id: String,
    pub run_id: String,
    pub bus: BusConfig,
    pub startup_timeout: Duration,
}

struct Loop {
    fsw: CableFlight,
    cmd_pub: Pub,
    ticks: u64,
    dropped: u64,
}

/// Run one cable vehicle's agent until the world ends the run or disappears.
pub fn run(args: CableAgentArgs) -> Result<AgentExit, SkeinError> {
    let ids = args.scenario.vehicle_ids();
    let index = ids.iter().position(|i| *i == args.id).ok_or_else(|| {
        SkeinError::Other(format!(
            "agent id {:?} is not a vehicle of {} (vehicles: {})",
            args.id,
            args.scenario.path.display(),
            ids.join(", ")
        ))
    })?;
    let fsw = CableFlight::new(&args.scenario, index)?;
    let keys = Keys::new(&args.run_id);
    let bus = Bus::open(&args.bus)?;
    let state = Arc::new(Mutex::new(Loop {
        fsw,
        cmd_pub: bus.publisher(keys.cable_cmd(&args.id))?,
        ticks: 0,
        dropped: 0,
    }));
    let (tx, rx) = mpsc::channel::<AgentExit>();
    let mut subs = Vec::new();
    {
        let st = state.clone();
        subs.push(bus.subscribe(keys.cable_state(&args.id), move |_, bytes| {
            let mut l = st.lock().unwrap_or_else(|p| p.into_inner());
            match decode::<CableStateMsg>(bytes) {
                Ok(m) if m.agent as usize == l.fsw.index => {
                    let cmd = l.fsw.update(&m);
                    if let Err(e) = l.cmd_pub.send(&cmd) {
                        tracing::warn!("cable cmd publish failed: {e}");
                    }
                    l.ticks += 1;
                }
                _ => l.dropped += 1,
            }
        })?);
    }
    let (seen_tx, seen_rx) = mpsc::channel::<()>();
    subs.extend(bus.follow_world(&keys, move |s| match s {
        WorldSignal::Up => {
            let _ = seen_tx.send(());
        }
        WorldSignal::Ended => {
            let _ = tx.send(AgentExit::Finished);
        }
        WorldSignal::Lost => {
            let _ = tx.send(AgentExit::WorldLost);
        }
    })?);
    // Subscriptions first, then the token: the world starts once it sees every token.
    let token = bus.token(keys.alive("agent", &args.id))?;
    tracing::info!(id = %args.id, index, "cable agent up");
    let exit = match seen_rx.recv_timeout(args.startup_timeout) {
        Ok(()) => rx.recv().unwrap_or(AgentExit::WorldLost),
        Err(_) => AgentExit::NoWorld,
    };
    let (ticks, dropped) = {
        let l = state.lock().unwrap_or_else(|p| p.into_inner());
        (l.ticks, l.dropped)
    };
    tracing::info!(id = %args.id, ticks, dropped, ?exit, "cable agent done");
    skein_core::bus::shutdown((subs, token, state), bus, Duration::from_secs(1));
    Ok(exit)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn open_loop_answers_each_copy_with_its_weight_share() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../scenarios/cable/vi-coop3.toml");
        let scn = CableScenario::load(&path).unwrap();
        let mut f = CableFlight::new(&scn, 2).unwrap();
        let st = CableStateMsg {
            version: WIRE_VERSION,
            tick: 5,
            t: 0.05,
            agent: 2,
            n_copies: 2,
            copies: [Default::default(); MAX_COPIES],
        };
        let c = f.update(&st);
        assert_eq!((c.tick, c.agent, c.n_copies), (5, 2, 2));
        // (3 x 1.2 + 3 x 5 x 0.01 + 0.5) kg x g / 3.
        let want = (3.0 * 1.2 + 0.15 + 0.5) * skein_core::math::GRAVITY / 3.0;
        for a in &c.acts {
            assert!((a.thrust - want).abs() < 1e-9, "{} vs {want}", a.thrust);
            assert_eq!(a.moment, [0.0; 3]);
        }
        assert!(CableFlight::new(&scn, 3).is_err());
    }
}
