//! The world process's inbox: what zenoh's callbacks hand the world's main thread (commands,
//! the leader's messages, liveliness, agents' link reports, faults, refused traffic), the
//! subscriptions that fill it, and [`apply_changes`], which turns it into world status and
//! events at a tick boundary.

use std::collections::HashMap;
use std::sync::{Arc, Condvar, Mutex, MutexGuard};

use skein_core::auth::AgentKey;
use skein_core::bus::{Bus, Sub};
use skein_core::keys::Keys;
use skein_core::msg::{
    decode, AgentSet, CmdMsg, EventMsg, FaultKind, FaultMsg, LeaderMsg, LeaderRing, LinkEvent,
    WireError, FAULT_TARGET_LEADER,
};
use skein_core::scenario::Scenario;
use skein_core::SkeinError;
use skein_world::outputs::wall_ms;
use skein_world::sim::AgentStatus;
use skein_world::WorldCore;

use crate::droplog::DropLog;
use crate::tick::Sink;

/// Shared between zenoh callbacks and the world's main thread.
pub(crate) struct Inbox {
    pub tick: u64,
    pub cmds: Vec<Option<CmdMsg>>,
    pub got: AgentSet,
    /// Agents the tick waits for.
    pub expect: AgentSet,
    /// Leader messages: its answers (one tick ahead) and its previews.
    pub leader: LeaderRing,
    pub leader_alive: bool,
    pub alive: Vec<bool>,
    /// Liveliness changes not yet applied: (index, alive, wall_ms).
    pub changes: Vec<(usize, bool, u128)>,
    pub leader_changes: Vec<(bool, u128)>,
    dropped: Vec<&'static str>,
    /// Agents for which a command from someone else arrived.
    spoofed: Vec<usize>,
    /// Agents that missed a tick's deadline: not waited for until they answer on time again.
    pub hung: AgentSet,
    /// (index, hung, wall_ms) transitions.
    pub hung_changes: Vec<(usize, bool, u128)>,
    /// Observations reported by agents.
    agent_events: Vec<EventMsg>,
    faults: Vec<FaultMsg>,
}

/// The inbox and the condition its callbacks signal.
pub(crate) type Shared = Arc<(Mutex<Inbox>, Condvar)>;

impl Inbox {
    pub fn shared(n: usize) -> Shared {
        Arc::new((
            Mutex::new(Inbox {
                tick: 0,
                cmds: vec![None; n],
                got: AgentSet::default(),
                expect: AgentSet::default(),
                leader: LeaderRing::default(),
                leader_alive: false,
                alive: vec![false; n],
                changes: Vec::new(),
                leader_changes: Vec::new(),
                dropped: Vec::new(),
                spoofed: Vec::new(),
                hung: AgentSet::default(),
                hung_changes: Vec::new(),
                agent_events: Vec::new(),
                faults: Vec::new(),
            }),
            Condvar::new(),
        ))
    }

    pub fn complete(&self) -> bool {
        self.expect
            .0
            .iter()
            .zip(self.got.0.iter())
            .all(|(e, g)| e & !g == 0)
    }
}

/// Lock the inbox; a panicked callback must not stop the world.
pub(crate) fn lock(m: &Mutex<Inbox>) -> MutexGuard<'_, Inbox> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// Every subscription that fills the inbox.
pub(crate) fn subscribe(
    bus: &Bus,
    keys: &Keys,
    scn: &Scenario,
    inbox: &Shared,
    cmd_keys: Option<Vec<AgentKey>>,
) -> Result<Vec<Sub>, SkeinError> {
    let mut subs = subscribe_commands(bus, keys, scn, inbox, cmd_keys)?;
    {
        let ib = inbox.clone();
        subs.push(bus.subscribe(keys.leader(), move |_, bytes| {
            let (m, cv) = &*ib;
            let mut b = lock(m);
            match decode::<LeaderMsg>(bytes) {
                Ok(l) => {
                    b.leader.insert(l);
                    if l.tick == b.tick {
                        cv.notify_one();
                    }
                }
                Err(_) => b.dropped.push("leader_malformed"),
            }
        })?);
    }
    subs.extend(watch_liveliness(bus, keys, scn, inbox)?);
    for (i, id) in scn.topology.nodes.iter().enumerate() {
        let ib = inbox.clone();
        subs.push(bus.subscribe(keys.event(id), move |_, bytes| {
            let mut b = lock(&ib.0);
            match decode::<EventMsg>(bytes) {
                Ok(e) if e.agent as usize == i => b.agent_events.push(e),
                Ok(_) => b.spoofed.push(i),
                Err(_) => b.dropped.push("event_malformed"),
            }
        })?);
    }
    {
        let ib = inbox.clone();
        subs.push(bus.subscribe(keys.fault(), move |_, bytes| {
            let mut b = lock(&ib.0);
            match decode::<FaultMsg>(bytes) {
                Ok(f) => b.faults.push(f),
                Err(_) => b.dropped.push("fault_malformed"),
            }
        })?);
    }
    Ok(subs)
}

/// One subscription per agent key (not cmd/*): the key names the vehicle, and access control
/// in --secure mode grants exactly these keys. Commands whose tag fails are refused.
fn subscribe_commands(
    bus: &Bus,
    keys: &Keys,
    scn: &Scenario,
    inbox: &Shared,
    cmd_keys: Option<Vec<AgentKey>>,
) -> Result<Vec<Sub>, SkeinError> {
    let cmd_keys = Arc::new(cmd_keys);
    let mut subs = Vec::new();
    for (i, id) in scn.topology.nodes.iter().enumerate() {
        let ib = inbox.clone();
        let cmd_keys = cmd_keys.clone();
        subs.push(bus.subscribe(keys.cmd(id), move |_, bytes| {
            let (m, cv) = &*ib;
            let mut b = lock(m);
            match decode::<CmdMsg>(bytes) {
                Ok(c) if c.agent as usize != i => b.spoofed.push(i),
                Ok(c) if cmd_keys.as_ref().as_ref().is_some_and(|k| !k[i].verify(&c)) => {
                    b.spoofed.push(i)
                }
                Ok(c) if c.tick == b.tick && b.cmds[i].is_none() => {
                    b.cmds[i] = Some(c);
                    b.got.insert(i);
                    if b.hung.contains(i) {
                        // Back on time: wait for it again from now on.
                        b.hung.remove(i);
                        if b.alive[i] {
                            b.expect.insert(i);
                        }
                        b.hung_changes.push((i, false, wall_ms()));
                    }
                    if b.complete() {
                        cv.notify_one();
                    }
                }
                Ok(_) => {} // late or duplicate: counted by the core as late
                Err(e) => b.dropped.push(if e == WireError::WrongVersion {
                    "cmd_wrong_version"
                } else {
                    "cmd_malformed"
                }),
            }
        })?);
    }
    Ok(subs)
}

/// Liveliness tokens: who is up.
fn watch_liveliness(
    bus: &Bus,
    keys: &Keys,
    scn: &Scenario,
    inbox: &Shared,
) -> Result<Vec<Sub>, SkeinError> {
    let index: HashMap<String, usize> = scn
        .topology
        .nodes
        .iter()
        .enumerate()
        .map(|(i, id)| (id.clone(), i))
        .collect();
    let ib = inbox.clone();
    let agents = bus.watch(keys.alive_all("agent"), move |key, alive| {
        let (m, cv) = &*ib;
        let mut b = lock(m);
        if let Some(&i) = index.get(Keys::last(key)) {
            b.alive[i] = alive;
            b.changes.push((i, alive, wall_ms()));
            // A joiner is waited for from the next tick on, once it has been sent a state
            // (apply_changes); a dead agent is not waited for from now on.
            if !alive {
                b.expect.remove(i);
            }
            cv.notify_one();
        }
    })?;
    let ib = inbox.clone();
    let leader = bus.watch(keys.alive_all("leader"), move |_, alive| {
        let (m, cv) = &*ib;
        let mut b = lock(m);
        b.leader_alive = alive;
        b.leader_changes.push((alive, wall_ms()));
        cv.notify_one();
    })?;
    Ok(vec![agents, leader])
}

/// Apply liveliness changes and report what the inbox holds, at a tick boundary: joins and
/// losses with the wall time of their detection, hung agents, faults, agents' link reports,
/// and (aggregated) refused traffic.
pub(crate) fn apply_changes(
    b: &mut Inbox,
    world: &mut WorldCore,
    sink: &mut dyn Sink,
    drops: &mut DropLog,
) {
    let changes: Vec<(usize, bool, u128)> = b.changes.drain(..).collect();
    for (i, alive, wall) in changes {
        if alive && b.alive[i] {
            b.expect.insert(i);
            b.hung.remove(i);
        }
        world.set_status(
            i,
            if alive {
                AgentStatus::Alive
            } else {
                AgentStatus::Lost
            },
        );
        // Write lost/joined with the wall time of detection, not of this tick.
        for e in world.events.drain(..) {
            sink.event(e.t, wall, &e.text);
        }
    }
    let now = b.tick;
    for (alive, wall) in std::mem::take(&mut b.leader_changes) {
        if !alive {
            // A dead leader's preview is not used: from here the agents hold its last state.
            b.leader.discard_after(now);
        }
        let what = if alive {
            "leader_joined"
        } else {
            "leader_lost"
        };
        sink.event(world.t(), wall, what);
    }
    let name = |i: usize| {
        world
            .scn
            .topology
            .nodes
            .get(i)
            .cloned()
            .unwrap_or_else(|| format!("#{i}"))
    };
    let t = world.t();
    for (i, hung, wall) in b.hung_changes.drain(..) {
        let what = if hung { "agent_hung" } else { "agent_resumed" };
        sink.event(t, wall, &format!("{what} {}", name(i)));
    }
    for f in b.faults.drain(..) {
        let target = if f.target == FAULT_TARGET_LEADER {
            "leader".to_string()
        } else {
            name(f.target as usize)
        };
        let what = match f.kind {
            FaultKind::Kill => "kill",
            FaultKind::Restart => "restart",
            FaultKind::Stop => "stop",
            FaultKind::Continue => "continue",
        };
        let text = format!("fault_injected {what} {target}");
        sink.event(t, f.wall_ms as u128, &text);
    }
    for e in b.agent_events.drain(..) {
        let (i, j) = (name(e.agent as usize), name(e.other as usize));
        let text = match e.kind {
            LinkEvent::EdgeDropped => format!("edge_dropped {i} {j}"),
            LinkEvent::EdgeRestored => format!("edge_restored {i} {j}"),
            LinkEvent::LeaderLost => format!("leader_lost_by {i}"),
        };
        sink.event(t, e.wall_ms as u128, &text);
    }
    count_refused(b, world, sink, drops);
}

/// Refused traffic, aggregated: a flood of it costs a line a second, not a line a message.
fn count_refused(b: &mut Inbox, world: &mut WorldCore, sink: &mut dyn Sink, drops: &mut DropLog) {
    let t = world.t();
    let mut by_why: [(&'static str, u64); 8] = [("", 0); 8];
    for why in b.dropped.drain(..) {
        world.counters.messages_dropped += 1;
        if let Some(slot) = by_why.iter_mut().find(|(w, n)| *n > 0 && *w == why) {
            slot.1 += 1;
        } else if let Some(slot) = by_why.iter_mut().find(|(_, n)| *n == 0) {
            *slot = (why, 1);
        } else {
            drops.add(sink, t, &format!("message_dropped {why}"), 1);
        }
    }
    for (why, n) in by_why.iter().filter(|(_, n)| *n > 0) {
        drops.add(sink, t, &format!("message_dropped {why}"), *n);
    }
    // Commands on an agent's key that it did not send: counted apart from the agent's own
    // rejected commands (a NaN), which a scenario's criterion judges.
    let spoofed = std::mem::take(&mut b.spoofed);
    for i in 0..b.alive.len() {
        let n = spoofed.iter().filter(|&&j| j == i).count() as u64;
        if n > 0 {
            world.counters.commands_unauthenticated += n;
            let name = &world.scn.topology.nodes[i];
            let text = format!("command_rejected {name} not_from_agent");
            drops.add(sink, t, &text, n);
        }
    }
}
