//! The world process's side of a cable run's lockstep exchange over zenoh: each control tick
//! it publishes every live vehicle's [`CableStateMsg`] (its own state plus what it senses of
//! the cable, in every integrator copy) and waits, bounded by the scenario's
//! `agent_timeout`, for every live agent's [`CableCmdMsg`]. Liveliness tokens say who is up:
//! a vehicle whose token vanishes is lost (no longer sent states nor waited for; the world
//! holds its last command), one that misses a deadline is hung until it answers on time again.
//! The physics and the metrics stay with the caller (`skein`'s cable runner), which drives
//! this endpoint and an in-process one through the same loop.

use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

use skein_core::bus::{Bus, BusConfig, Pub, Sub, Token};
use skein_core::keys::Keys;
use skein_core::msg::{
    decode, CableCmdMsg, CableStateMsg, EndMsg, EndReason, WireError, WIRE_VERSION,
};
use skein_core::SkeinError;

use crate::outputs::wall_ms;

struct Inbox {
    tick: u64,
    cmds: Vec<Option<CableCmdMsg>>,
    alive: Vec<bool>,
    /// Agents the current tick waits for.
    expect: Vec<bool>,
    hung: Vec<bool>,
    /// Events not yet handed to the caller: (wall_ms, text).
    events: Vec<(u128, String)>,
}

impl Inbox {
    fn complete(&self) -> bool {
        self.expect
            .iter()
            .zip(&self.cmds)
            .all(|(&e, c)| !e || c.is_some())
    }
}

/// The world's zenoh endpoint for one cable run.
pub struct CableBus {
    bus: Bus,
    ids: Vec<String>,
    inbox: Arc<(Mutex<Inbox>, Condvar)>,
    state_pubs: Vec<Pub>,
    end_pub: Pub,
    subs: Vec<Sub>,
    token: Token,
    timeout: Duration,
}

impl CableBus {
    /// Open the session, declare the world's token, subscribe to every vehicle's command key
    /// and liveliness.
    pub fn open(
        cfg: &BusConfig,
        run_id: &str,
        ids: &[String],
        agent_timeout: Duration,
    ) -> Result<Self, SkeinError> {
        let keys = Keys::new(run_id);
        let bus = Bus::open(cfg)?;
        let token = bus.token(keys.alive("world", "world"))?;
        let n = ids.len();
        let inbox = Arc::new((
            Mutex::new(Inbox {
                tick: 0,
                cmds: vec![None; n],
                alive: vec![false; n],
                expect: vec![false; n],
                hung: vec![false; n],
                events: Vec::new(),
            }),
            Condvar::new(),
        ));
        let mut subs = Vec::new();
        for (i, id) in ids.iter().enumerate() {
            let ib = inbox.clone();
            let name = id.clone();
            subs.push(bus.subscribe(keys.cable_cmd(id), move |_, bytes| {
                let (m, cv) = &*ib;
                let mut b = m.lock().unwrap_or_else(|p| p.into_inner());
                match decode::<CableCmdMsg>(bytes) {
                    Ok(c) if c.agent as usize != i => b
                        .events
                        .push((wall_ms(), format!("command_rejected {name} not_from_agent"))),
                    Ok(c) if c.tick == b.tick && b.cmds[i].is_none() => {
                        b.cmds[i] = Some(c);
                        if b.hung[i] && b.alive[i] {
                            b.hung[i] = false;
                            b.expect[i] = true;
                            b.events.push((wall_ms(), format!("agent_resumed {name}")));
                        }
                        if b.complete() {
                            cv.notify_one();
                        }
                    }
                    Ok(_) => {} // late or duplicate
                    Err(e) => {
                        let why = if e == WireError::WrongVersion {
                            "cmd_wrong_version"
                        } else {
                            "cmd_malformed"
                        };
                        b.events.push((wall_ms(), format!("message_dropped {why}")));
                    }
                }
            })?);
        }
        {
            let ib = inbox.clone();
            let ids = ids.to_vec();
            subs.push(bus.watch(keys.alive_all("agent"), move |key, alive| {
                let (m, cv) = &*ib;
                let mut b = m.lock().unwrap_or_else(|p| p.into_inner());
                if let Some(i) = ids.iter().position(|id| id == Keys::last(key)) {
                    b.alive[i] = alive;
                    if alive {
                        b.hung[i] = false;
                        b.events
                            .push((wall_ms(), format!("agent_joined {}", ids[i])));
                    } else {
                        // Lost: not waited for from now on; the world holds its last command.
                        b.expect[i] = false;
                        b.events.push((wall_ms(), format!("agent_lost {}", ids[i])));
                    }
                    cv.notify_one();
                }
            })?);
        }
        let state_pubs = ids
            .iter()
            .map(|id| bus.publisher(keys.cable_state(id)))
            .collect::<Result<_, _>>()?;
        let end_pub = bus.publisher(keys.end())?;
        Ok(Self {
            bus,
            ids: ids.to_vec(),
            inbox,
            state_pubs,
            end_pub,
            subs,
            token,
            timeout: agent_timeout,
        })
    }

    /// Wait until every vehicle's agent is up.
    pub fn wait_agents(&mut self, startup: Duration) -> Result<(), SkeinError> {
        let t0 = Instant::now();
        let (m, cv) = &*self.inbox;
        let mut b = m.lock().unwrap_or_else(|p| p.into_inner());
        while !b.alive.iter().all(|&a| a) {
            let left = startup.saturating_sub(t0.elapsed());
            if left.is_zero() {
                let missing: Vec<&str> = (0..self.ids.len())
                    .filter(|&i| !b.alive[i])
                    .map(|i| self.ids[i].as_str())
                    .collect();
                drop(b);
                let _ = self.end_pub.send(&EndMsg {
                    version: WIRE_VERSION,
                    tick: 0,
                    reason: EndReason::Aborted,
                });
                return Err(SkeinError::Other(format!(
                    "startup timeout: missing agents {missing:?}"
                )));
            }
            b = cv
                .wait_timeout(b, left)
                .unwrap_or_else(|p| p.into_inner())
                .0;
        }
        Ok(())
    }

    /// One lockstep exchange: send `states[i]` to every live agent, wait for their commands
    /// of this tick (`cmds[i]`, `None` for a lost or hung agent) and hand over what happened
    /// (`events`: wall time of detection, text).
    pub fn exchange(
        &mut self,
        tick: u64,
        states: &[CableStateMsg],
        cmds: &mut [Option<CableCmdMsg>],
        events: &mut Vec<(u128, String)>,
    ) {
        let (m, cv) = &*self.inbox;
        {
            let mut b = m.lock().unwrap_or_else(|p| p.into_inner());
            b.tick = tick;
            for c in b.cmds.iter_mut() {
                *c = None;
            }
            for i in 0..self.ids.len() {
                b.expect[i] = b.alive[i] && !b.hung[i];
            }
        }
        for (i, p) in self.state_pubs.iter_mut().enumerate() {
            let live = {
                let b = m.lock().unwrap_or_else(|p| p.into_inner());
                b.alive[i]
            };
            if live {
                if let Err(e) = p.send(&states[i]) {
                    tracing::warn!("cable state publish failed: {e}");
                }
            }
        }
        let deadline = Instant::now() + self.timeout;
        let mut b = m.lock().unwrap_or_else(|p| p.into_inner());
        while !b.complete() {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                let now = wall_ms();
                for i in 0..self.ids.len() {
                    if b.expect[i] && b.cmds[i].is_none() {
                        b.expect[i] = false;
                        b.hung[i] = true;
                        b.events.push((now, format!("agent_hung {}", self.ids[i])));
                    }
                }
                break;
            }
            b = cv
                .wait_timeout(b, left)
                .unwrap_or_else(|p| p.into_inner())
                .0;
        }
        for (slot, c) in cmds.iter_mut().zip(b.cmds.iter_mut()) {
            *slot = c.take();
        }
        // Past this tick: anything still arriving for it is late.
        b.tick = u64::MAX;
        events.append(&mut b.events);
    }

    /// Tell everyone the run is over and close the session.
    pub fn finish(mut self, tick: u64, reason: EndReason) {
        let _ = self.end_pub.send(&EndMsg {
            version: WIRE_VERSION,
            tick,
            reason,
        });
        let parts = (self.subs, self.state_pubs, self.end_pub, self.token);
        skein_core::bus::shutdown(parts, self.bus, Duration::from_secs(2));
    }
}
