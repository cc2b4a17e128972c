//! The agent process: subscribes to its own state, the leader (if pinned) and its
//! in-neighbours' shares; publishes `cmd` and `share`; holds a liveliness token.
//!
//! The control step runs inside the subscriber callback that completes a tick's inputs (as
//! zenoh's z_pong does), so a tick costs one wake-up per agent and no extra thread hop.
//!
//! With direct shares the agent follows the topology schedule at run time: it subscribes to
//! the next phase's in-neighbours [`SUB_LEAD`] ticks before the switch (share(k−1) of a new
//! neighbour is published before state(k) announces the new phase, so subscribing on the
//! switch itself would miss it) and drops the old ones as long after it.

use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use skein_core::bus::{Bus, BusConfig, Pub, WorldSignal};
use skein_core::keys::Keys;
use skein_core::msg::{
    decode, EventMsg, LeaderMsg, LeaderRing, LinkEvent, ShareMsg, StateMsg, WIRE_VERSION,
};
use skein_core::scenario::Scenario;
use skein_core::SkeinError;

use crate::flight::Flight;
use crate::guidance::consensus::Neighbourhood;
use crate::telemetry::{Telemetry, TelemetryConfig};

/// Ring depth for buffered shares and leader messages, in ticks.
const RING: usize = 8;

/// Ticks before (and after) a topology switch during which both phases' in-neighbours are
/// subscribed.
pub const SUB_LEAD: u64 = 100;

/// Which in-neighbours' shares to subscribe to, as the run goes.
///
/// At tick k in observed phase p (which changed to p at tick `since`): p's in-neighbours;
/// every later phase's from `SUB_LEAD` ticks before its scheduled start (kept even if the
/// leader stalls and the switch comes late: an extra subscription only costs messages); and
/// the previous phase's until `SUB_LEAD` ticks after the observed switch.
pub struct SubSchedule {
    starts: Vec<u64>,
    sets: Vec<Vec<usize>>,
}

impl SubSchedule {
    pub fn new(scn: &Scenario, nbhd: &Neighbourhood) -> Self {
        let dt = scn.raw.time.control_dt;
        Self {
            starts: scn
                .phases
                .iter()
                .map(|p| (p.at / dt).round() as u64)
                .collect(),
            sets: (0..scn.phases.len())
                .map(|k| nbhd.in_neighbours(k).iter().map(|&(j, _)| j).collect())
                .collect(),
        }
    }

    /// Every agent heard in any phase (a restarted agent starts here, then trims).
    pub fn all(&self) -> Vec<usize> {
        let mut v: Vec<usize> = self.sets.iter().flatten().copied().collect();
        v.sort_unstable();
        v.dedup();
        v
    }

    /// The subscriptions wanted now, and the next tick at which they change.
    pub fn want(&self, k: u64, phase: usize, since: u64) -> (Vec<usize>, u64) {
        let p = phase.min(self.sets.len() - 1);
        let mut v = self.sets[p].clone();
        let mut next = u64::MAX;
        if p > 0 {
            let drop_at = since + SUB_LEAD;
            if k < drop_at {
                v.extend(&self.sets[p - 1]);
                next = next.min(drop_at);
            }
        }
        for q in p + 1..self.sets.len() {
            let add_at = self.starts[q].saturating_sub(SUB_LEAD);
            if k >= add_at {
                v.extend(&self.sets[q]);
            } else {
                next = next.min(add_at);
            }
        }
        v.sort_unstable();
        v.dedup();
        (v, next)
    }
}

/// How an agent process ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum AgentExit {
    /// The world announced the end of the run.
    Finished,
    /// The world's liveliness token vanished.
    WorldLost,
    /// The world never appeared.
    NoWorld,
}

pub struct AgentArgs {
    pub scenario: Scenario,
    pub id: String,
    pub run_id: String,
    pub bus: BusConfig,
    /// Realtime mode: step on every state with the latest shares instead of waiting.
    pub realtime: bool,
    /// Log the flight software's own estimates into the shared recording.
    pub telemetry: TelemetryConfig,
    /// This agent's command key, when the run has keys.
    pub key: Option<skein_core::auth::AgentKey>,
    /// Fault injection: send a NaN command at this tick.
    pub nan_at: Option<u64>,
    /// How long to wait for a lost world to return before exiting (zero: exit at once).
    pub rejoin: Duration,
}

struct Loop {
    /// The vehicle's flight software, whatever its kind.
    flight: Box<dyn Flight>,
    /// Who this agent hears, and when it is pinned.
    nbhd: Neighbourhood,
    pending: Option<StateMsg>,
    /// shares[j][tick % RING]
    shares: Vec<[Option<ShareMsg>; RING]>,
    leader: LeaderRing,
    scratch: Vec<ShareMsg>,
    /// Shares relayed in the state frame (`shares = "world"`).
    relayed: Vec<ShareMsg>,
    via_world: bool,
    key: Option<skein_core::auth::AgentKey>,
    nan_at: Option<u64>,
    cmd_pub: Pub,
    share_pub: Option<Pub>,
    realtime: bool,
    dropped: u64,
    ticks: u64,
    telemetry: Option<Telemetry>,
    /// Next tick at which the share subscriptions change (`u64::MAX`: none), and where to say so.
    resub_at: u64,
    /// Last phase seen in a state message, and the tick it was first seen.
    phase_seen: (usize, u64),
    resub_tx: Option<mpsc::Sender<Wake>>,
}

/// What wakes the agent's main thread.
enum Wake {
    /// The world's liveliness or end message.
    World(WorldSignal),
    /// The tick reached the next change of the share subscriptions.
    Resub(u64),
}

impl Loop {
    /// A state frame arrived with everything the tick needs (`shares = "world"`).
    fn step_relayed(&mut self, st: StateMsg) {
        let leader = if self.nbhd.pinned(st.phase as usize) {
            st.leader
        } else {
            None
        };
        let (cmd, _) = self.flight.update(&st, &self.relayed, leader.as_ref());
        self.publish(&st, &cmd, None);
    }

    fn publish(&mut self, st: &StateMsg, cmd: &skein_core::msg::CmdMsg, share: Option<&ShareMsg>) {
        // Share first: it reaches neighbours through the router before the world sees the
        // command, so a neighbour never waits for it after state(k+1) arrives.
        if let (Some(p), Some(s)) = (self.share_pub.as_mut(), share) {
            if let Err(e) = p.send(s) {
                tracing::warn!("share publish failed: {e}");
            }
        }
        let mut cmd = *cmd;
        if self.nan_at == Some(cmd.tick) {
            // Fault injection: a NaN command; the world must reject it and hold the last one.
            cmd.act = skein_core::msg::Actuation::Rotors([f64::NAN; 4]);
        }
        if let Some(k) = &self.key {
            cmd.tag = k.tag(&cmd);
        }
        if let Err(e) = self.cmd_pub.send(&cmd) {
            tracing::warn!("cmd publish failed: {e}");
        }
        self.ticks += 1;
        if let (Some(t), Some(s)) = (&self.telemetry, self.flight.signals()) {
            t.log(st.tick, st.t, s);
        }
    }

    /// Direct shares: step once state(k), every contributing in-neighbour's share(k−1) and,
    /// when pinned, leader(k) are in.
    fn try_step(&mut self) {
        let Some(st) = self.pending else { return };
        let phase = st.phase as usize;
        let k = st.tick;
        if phase != self.phase_seen.0 {
            self.phase_seen = (phase, k);
            self.resub_at = k;
        }
        if k >= self.resub_at {
            self.resub_at = u64::MAX;
            if let Some(tx) = &self.resub_tx {
                let _ = tx.send(Wake::Resub(k));
            }
        }
        self.scratch.clear();
        for &(j, _) in self.nbhd.in_neighbours(phase) {
            let want = k.checked_sub(1);
            let slot =
                want.and_then(|w| self.shares[j][(w as usize) % RING].filter(|m| m.tick == w));
            match slot {
                Some(m) => self.scratch.push(m),
                None if self.realtime => {
                    // Latest share we have, whatever its tick.
                    if let Some(m) = self.shares[j].iter().flatten().max_by_key(|m| m.tick) {
                        self.scratch.push(*m);
                    }
                }
                None if want.is_some() && st.contributed.contains(j) => return, // still coming
                None => {}
            }
        }
        let leader = if self.nbhd.pinned(phase) {
            match self.leader.get(k) {
                Some(l) => Some(l),
                None if st.leader_ok && !self.realtime => return,
                None => None,
            }
        } else {
            None
        };
        self.pending = None;
        let (cmd, share) = self.flight.update(&st, &self.scratch, leader.as_ref());
        // Docked on a host, it shares nothing (the world says so: it is not in `contributed`).
        self.publish(&st, &cmd, (!st.docked).then_some(&share));
    }
}

fn now_ms() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_millis() as u64)
}

/// The topology index of agent `id`.
pub fn index_of(scn: &Scenario, id: &str) -> Result<usize, SkeinError> {
    scn.topology.index_of(id).ok_or_else(|| {
        SkeinError::Other(format!(
            "agent id {id:?} is not a node of {}",
            scn.topology.file.display()
        ))
    })
}

/// Run one agent until the world ends the run or disappears.
pub fn run(args: AgentArgs) -> Result<AgentExit, SkeinError> {
    let index = index_of(&args.scenario, &args.id)?;
    let flight = crate::flight::build(&args.scenario, index)?;
    run_with(args, flight)
}

/// [`run`] with flight software of the caller's (a Python controller through the extension):
/// the same subscriptions, lockstep, keys and liveliness as every agent.
pub fn run_with(args: AgentArgs, flight: Box<dyn Flight>) -> Result<AgentExit, SkeinError> {
    let scn = &args.scenario;
    let index = index_of(scn, &args.id)?;
    let keys = Keys::new(&args.run_id);
    let bus = Bus::open(&args.bus)?;
    let nbhd = Neighbourhood::new(scn, index);
    let nbrs = nbhd.all_in_neighbours();
    let plan = SubSchedule::new(scn, &nbhd);
    let pinned = nbhd.ever_pinned();
    let n = scn.n_agents();
    let via_world = scn.raw.network.shares == skein_core::scenario::ShareRoute::World;
    let state = Arc::new(Mutex::new(Loop {
        flight,
        nbhd,
        pending: None,
        shares: vec![[None; RING]; n],
        leader: LeaderRing::default(),
        scratch: Vec::with_capacity(n),
        relayed: Vec::with_capacity(n),
        via_world,
        key: args.key,
        nan_at: args.nan_at,
        cmd_pub: bus.publisher(keys.cmd(&args.id))?,
        share_pub: if via_world {
            None
        } else {
            Some(bus.publisher(keys.share(&args.id))?)
        },
        realtime: args.realtime,
        dropped: 0,
        ticks: 0,
        telemetry: Telemetry::new(&args.telemetry, &args.id)?,
        // The first state settles the subscriptions (from "everyone", so that an agent
        // restarted mid-run hears its current neighbours at once).
        resub_at: 0,
        phase_seen: (0, 0),
        resub_tx: None,
    }));
    let (tx, rx) = mpsc::channel::<Wake>();
    state.lock().unwrap_or_else(|p| p.into_inner()).resub_tx = Some(tx.clone());

    let mut subs = Vec::new();
    {
        let st = state.clone();
        subs.push(bus.subscribe(keys.state(&args.id), move |_, bytes| {
            let mut l = st.lock().unwrap_or_else(|p| p.into_inner());
            let l = &mut *l;
            match skein_core::msg::decode_frame(bytes, &mut l.relayed) {
                Ok(m) if l.via_world => l.step_relayed(m),
                Ok(m) => {
                    l.pending = Some(m);
                    l.try_step();
                }
                Err(_) => l.dropped += 1,
            }
        })?);
    }
    let share_sub = |j: usize| {
        let st = state.clone();
        let key = keys.share(&scn.topology.nodes[j]);
        bus.subscribe(key, move |_, bytes| {
            let mut l = st.lock().unwrap_or_else(|p| p.into_inner());
            match decode::<ShareMsg>(bytes) {
                Ok(m) if m.agent as usize == j => {
                    l.shares[j][(m.tick as usize) % RING] = Some(m);
                    l.try_step();
                }
                _ => l.dropped += 1,
            }
        })
    };
    // Share subscriptions by neighbour index, changed at run time by the plan.
    let mut share_subs: Vec<Option<skein_core::bus::Sub>> = (0..n).map(|_| None).collect();
    let apply_plan = |want: &[usize],
                      share_subs: &mut Vec<Option<skein_core::bus::Sub>>|
     -> Result<bool, SkeinError> {
        let mut changed = false;
        for (j, s) in share_subs.iter_mut().enumerate() {
            let wanted = want.contains(&j);
            if wanted && s.is_none() {
                *s = Some(share_sub(j)?);
                changed = true;
            } else if !wanted && s.is_some() {
                *s = None;
                changed = true;
            }
        }
        Ok(changed)
    };
    if !via_world {
        apply_plan(&plan.all(), &mut share_subs)?;
    }
    if pinned && !via_world {
        let st = state.clone();
        subs.push(bus.subscribe(keys.leader(), move |_, bytes| {
            let mut l = st.lock().unwrap_or_else(|p| p.into_inner());
            match decode::<LeaderMsg>(bytes) {
                Ok(m) => {
                    l.leader.insert(m);
                    l.try_step();
                }
                Err(_) => l.dropped += 1,
            }
        })?);
    }
    {
        let tx = tx.clone();
        subs.extend(bus.follow_world(&keys, move |s| {
            let _ = tx.send(Wake::World(s));
        })?);
    }
    // Link watch: report dropped and restored in-neighbour edges (and a lost leader) to the
    // world, stamped with this process's detection time.
    let event_pub = Arc::new(Mutex::new(bus.publisher(keys.event(&args.id))?));
    {
        let ev = event_pub.clone();
        let index_of: std::collections::HashMap<String, usize> = nbrs
            .iter()
            .map(|&j| (scn.topology.nodes[j].clone(), j))
            .collect();
        let me = index as u16;
        let seen = Mutex::new(vec![false; n]);
        subs.push(bus.watch(keys.alive_all("agent"), move |key, alive| {
            let Some(&j) = index_of.get(Keys::last(key)) else {
                return;
            };
            let mut seen = seen.lock().unwrap_or_else(|p| p.into_inner());
            let kind = match (alive, seen[j]) {
                (true, false) => {
                    seen[j] = true;
                    return;
                }
                (true, true) => LinkEvent::EdgeRestored,
                (false, _) => LinkEvent::EdgeDropped,
            };
            let msg = EventMsg {
                version: WIRE_VERSION,
                agent: me,
                other: j as u16,
                wall_ms: now_ms(),
                kind,
            };
            let _ = ev.lock().unwrap_or_else(|p| p.into_inner()).send(&msg);
        })?);
    }
    if pinned {
        let ev = event_pub.clone();
        let me = index as u16;
        subs.push(bus.watch(keys.alive_all("leader"), move |_, alive| {
            if !alive {
                let msg = EventMsg {
                    version: WIRE_VERSION,
                    agent: me,
                    other: 0,
                    wall_ms: now_ms(),
                    kind: LinkEvent::LeaderLost,
                };
                let _ = ev.lock().unwrap_or_else(|p| p.into_inner()).send(&msg);
            }
        })?);
    }
    // Subscriptions first, then the token: the world starts once it sees every token.
    let _token = bus.token(keys.alive("agent", &args.id))?;
    tracing::info!(id = %args.id, index, neighbours = ?nbrs, pinned, "agent up");

    let startup = Instant::now() + Duration::from_secs_f64(scn.raw.time.startup_timeout);
    // Across hosts the world's token also vanishes when a router between us dies: with a
    // rejoin window the agent waits for it to come back instead of exiting.
    let (mut up, mut lost_since) = (false, None::<Instant>);
    let exit = loop {
        let deadline = if up {
            lost_since.map(|t| t + args.rejoin)
        } else {
            Some(startup)
        };
        let wake = match deadline {
            Some(d) => match rx.recv_timeout(d.saturating_duration_since(Instant::now())) {
                Ok(w) => w,
                Err(mpsc::RecvTimeoutError::Timeout) if !up => break AgentExit::NoWorld,
                Err(_) => break AgentExit::WorldLost,
            },
            None => match rx.recv() {
                Ok(w) => w,
                Err(_) => break AgentExit::WorldLost,
            },
        };
        match wake {
            Wake::World(WorldSignal::Up) => {
                up = true;
                if let Some(t) = lost_since.take() {
                    tracing::info!(id = %args.id, after_ms = t.elapsed().as_millis() as u64, "world back; rejoining");
                }
            }
            Wake::World(WorldSignal::Ended) => break AgentExit::Finished,
            Wake::World(WorldSignal::Lost) if args.rejoin.is_zero() => break AgentExit::WorldLost,
            Wake::World(WorldSignal::Lost) => {
                tracing::warn!(id = %args.id, rejoin_s = args.rejoin.as_secs_f64(), "world lost; waiting for it to return");
                lost_since.get_or_insert_with(Instant::now);
            }
            Wake::Resub(k) => {
                up = true;
                let (phase, since) = state.lock().unwrap_or_else(|p| p.into_inner()).phase_seen;
                let (want, next) = plan.want(k, phase, since);
                if !via_world {
                    // Outside the lock: declaring a subscriber may run callbacks.
                    match apply_plan(&want, &mut share_subs) {
                        Ok(true) => {
                            tracing::info!(id = %args.id, tick = k, phase, subs = ?want, "share subscriptions changed")
                        }
                        Ok(false) => {}
                        Err(e) => tracing::error!(id = %args.id, "re-subscribing failed: {e}"),
                    }
                }
                let mut l = state.lock().unwrap_or_else(|p| p.into_inner());
                // Already past `next` (or the phase changed meanwhile): redo on the next tick.
                l.resub_at = if l.phase_seen != (phase, since) {
                    k
                } else {
                    next.max(k + 1)
                };
            }
        }
    };
    let (ticks, dropped) = {
        let mut l = state.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(t) = l.telemetry.take() {
            t.flush();
        }
        (l.ticks, l.dropped)
    };
    tracing::info!(id = %args.id, ticks, dropped, ?exit, "agent done");
    skein_core::bus::shutdown(
        (subs, share_subs, _token, event_pub, state),
        bus,
        Duration::from_secs(1),
    );
    Ok(exit)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sched() -> SubSchedule {
        // Phases at ticks 0, 150 and 250 (closer than 2·SUB_LEAD), neighbours {0}, {1}, {2}.
        SubSchedule {
            starts: vec![0, 150, 250],
            sets: vec![vec![0], vec![1], vec![2]],
        }
    }

    /// Overlapping switch windows keep every set that may be needed.
    #[test]
    fn overlapping_windows_keep_the_union() {
        let s = sched();
        assert_eq!(s.want(10, 0, 0), (vec![0], 50));
        // From 50 phase 1 is coming; from 150 phase 2 is too.
        assert_eq!(s.want(60, 0, 0), (vec![0, 1], 150));
        assert_eq!(s.want(150, 0, 0), (vec![0, 1, 2], u64::MAX));
        // Switch to 1 observed at 150: 0 is kept until 250, 2 is already wanted.
        assert_eq!(s.want(150, 1, 150), (vec![0, 1, 2], 250));
        // Switch to 2 observed at 250: 1 is kept until 350, 0 is gone.
        assert_eq!(s.want(250, 2, 250), (vec![1, 2], 350));
        assert_eq!(s.want(350, 2, 250), (vec![2], u64::MAX));
    }

    /// A stalled leader keeps the world in the old phase: nothing it still needs is dropped.
    #[test]
    fn late_switch_drops_nothing_still_needed() {
        let s = sched();
        // Still in phase 0 at tick 1000 (the schedule said 1 at 150 and 2 at 250).
        assert_eq!(s.want(1000, 0, 0), (vec![0, 1, 2], u64::MAX));
        // The switch to 1 finally seen at 1000: 0 stays until 1100.
        assert_eq!(s.want(1000, 1, 1000), (vec![0, 1, 2], 1100));
        assert_eq!(s.all(), vec![0, 1, 2]);
    }
}
