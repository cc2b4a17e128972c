//! The world process: owns the clock. Each tick it publishes every live agent's sensed state,
//! asks the leader for the next tick, waits for every live agent's command (bounded by the
//! scenario's `agent_timeout`), integrates, and records. Liveliness tokens tell it who is up.
//!
//! Lockstep (default) waits for every live agent; real-time mode paces ticks to the wall
//! clock and holds a late agent's previous command.

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::{Arc, Condvar, Mutex, MutexGuard};

use crate::droplog::DropLog;
use std::time::{Duration, Instant};

use skein_core::bus::{Bus, BusConfig, Pub};
use skein_core::keys::Keys;
use skein_core::msg::{
    decode, AgentSet, ClockMsg, CmdMsg, EndMsg, EndReason, EventMsg, FaultKind, FaultMsg,
    LeaderMsg, LeaderRing, LinkEvent, FAULT_TARGET_LEADER, WIRE_VERSION,
};
use skein_core::scenario::Scenario;
use skein_core::SkeinError;

use crate::outputs::{wall_ms, Outputs};
use crate::sim::{AgentStatus, WorldCore};
use crate::viz::{Viz, VizConfig};

pub struct WorldArgs {
    pub scenario: Scenario,
    pub seed: u64,
    pub run_id: String,
    pub out: PathBuf,
    pub bus: BusConfig,
    /// Real-time pacing factor; `None` = lockstep.
    pub realtime: Option<f64>,
    pub viz: VizConfig,
    /// Per-agent command keys (index order); commands whose tag fails are ignored.
    pub keys: Option<Vec<skein_core::auth::AgentKey>>,
    /// How long to hold time for a lost router of the world's own before ending the run.
    pub link_timeout: Duration,
}

/// Shared between zenoh callbacks and the world's main thread.
struct Inbox {
    tick: u64,
    cmds: Vec<Option<CmdMsg>>,
    got: AgentSet,
    /// Agents the tick waits for.
    expect: AgentSet,
    /// Leader messages: its answers (one tick ahead) and its previews.
    leader: LeaderRing,
    leader_alive: bool,
    alive: Vec<bool>,
    /// Liveliness changes not yet applied: (index, alive, wall_ms).
    changes: Vec<(usize, bool, u128)>,
    leader_changes: Vec<(bool, u128)>,
    dropped: Vec<&'static str>,
    /// Agents for which a command from someone else arrived.
    spoofed: Vec<usize>,
    /// Agents that missed a tick's deadline: not waited for until they answer on time again.
    hung: AgentSet,
    /// (index, hung, wall_ms) transitions.
    hung_changes: Vec<(usize, bool, u128)>,
    /// Observations reported by agents.
    agent_events: Vec<EventMsg>,
    faults: Vec<FaultMsg>,
}

impl Inbox {
    fn complete(&self) -> bool {
        self.expect
            .0
            .iter()
            .zip(self.got.0.iter())
            .all(|(e, g)| e & !g == 0)
    }
}

/// Run the world until the scenario ends. Returns whether every criterion passed.
pub fn run(args: WorldArgs) -> Result<bool, SkeinError> {
    let scn = args.scenario.clone();
    let n = scn.n_agents();
    let keys = Keys::new(&args.run_id);
    std::fs::create_dir_all(&args.out)
        .map_err(|e| SkeinError::Other(format!("{}: {e}", args.out.display())))?;
    let bus = Bus::open(&args.bus)?;
    let _token = bus.token(keys.alive("world", "world"))?;

    let inbox = Arc::new((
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
    ));
    let cmd_keys = args.keys.clone();
    let index: Arc<HashMap<String, usize>> = Arc::new(
        scn.topology
            .nodes
            .iter()
            .enumerate()
            .map(|(i, id)| (id.clone(), i))
            .collect(),
    );

    let mut subs = Vec::new();
    // One subscription per agent key (not cmd/*): the key names the vehicle, and access
    // control in --secure mode grants exactly these keys.
    for (i, id) in scn.topology.nodes.iter().enumerate() {
        let ib = inbox.clone();
        let cmd_keys = cmd_keys.clone();
        subs.push(bus.subscribe(keys.cmd(id), move |_, bytes| {
            let (m, cv) = &*ib;
            let mut b = m.lock().unwrap_or_else(|p| p.into_inner());
            match decode::<CmdMsg>(bytes) {
                Ok(c) if c.agent as usize != i => b.spoofed.push(i),
                Ok(c) if cmd_keys.as_ref().is_some_and(|k| !k[i].verify(&c)) => b.spoofed.push(i),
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
                Err(e) => b
                    .dropped
                    .push(if e == skein_core::msg::WireError::WrongVersion {
                        "cmd_wrong_version"
                    } else {
                        "cmd_malformed"
                    }),
            }
        })?);
    }
    {
        let ib = inbox.clone();
        subs.push(bus.subscribe(keys.leader(), move |_, bytes| {
            let (m, cv) = &*ib;
            let mut b = m.lock().unwrap_or_else(|p| p.into_inner());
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
    {
        let (ib, index) = (inbox.clone(), index.clone());
        subs.push(bus.watch(keys.alive_all("agent"), move |key, alive| {
            let (m, cv) = &*ib;
            let mut b = m.lock().unwrap_or_else(|p| p.into_inner());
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
        })?);
    }
    {
        let ib = inbox.clone();
        subs.push(bus.watch(keys.alive_all("leader"), move |_, alive| {
            let (m, cv) = &*ib;
            let mut b = m.lock().unwrap_or_else(|p| p.into_inner());
            b.leader_alive = alive;
            b.leader_changes.push((alive, wall_ms()));
            cv.notify_one();
        })?);
    }
    for (i, id) in scn.topology.nodes.iter().enumerate() {
        let ib = inbox.clone();
        subs.push(bus.subscribe(keys.event(id), move |_, bytes| {
            let (m, _) = &*ib;
            let mut b = m.lock().unwrap_or_else(|p| p.into_inner());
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
            let (m, _) = &*ib;
            let mut b = m.lock().unwrap_or_else(|p| p.into_inner());
            match decode::<FaultMsg>(bytes) {
                Ok(f) => b.faults.push(f),
                Err(_) => b.dropped.push("fault_malformed"),
            }
        })?);
    }
    let mut state_pubs: Vec<Pub> = scn
        .topology
        .nodes
        .iter()
        .map(|id| bus.publisher(keys.state(id)))
        .collect::<Result<_, _>>()?;
    let mut clock_pub = bus.publisher(keys.clock())?;
    let mut end_pub = bus.publisher(keys.end())?;

    let mut world = WorldCore::new(scn.clone(), args.seed);
    let via_world = scn.raw.network.shares == skein_core::scenario::ShareRoute::World;
    let mut relay: Vec<skein_core::msg::ShareMsg> = Vec::with_capacity(n);
    let mut cmds: Vec<Option<CmdMsg>> = vec![None; n];
    let viz = if args.viz.enabled {
        Some(Viz::new(&args.viz, &world)?)
    } else {
        None
    };
    let mut out = Outputs::create(&args.out, &world, viz)?;
    let mut drops = DropLog::default();
    out.events.write(
        0.0,
        &format!("world_started run={} agents={n}", args.run_id),
    );

    // Wait for every agent and the leader.
    let startup = Duration::from_secs_f64(scn.raw.time.startup_timeout);
    let t0 = Instant::now();
    {
        let (m, cv) = &*inbox;
        let mut b = m.lock().unwrap_or_else(|p| p.into_inner());
        while !(b.leader_alive && b.alive.iter().all(|&a| a)) {
            let left = startup.saturating_sub(t0.elapsed());
            if left.is_zero() {
                let missing: Vec<&str> = (0..n)
                    .filter(|&i| !b.alive[i])
                    .map(|i| scn.topology.nodes[i].as_str())
                    .collect();
                let msg = format!(
                    "startup timeout: missing agents {missing:?}, leader up: {}",
                    b.leader_alive
                );
                drop(b);
                out.events.write(0.0, &format!("aborted {msg}"));
                out.flush();
                let _ = end_pub.send(&EndMsg {
                    version: WIRE_VERSION,
                    tick: 0,
                    reason: EndReason::Aborted,
                });
                return Err(SkeinError::Other(msg));
            }
            b = cv
                .wait_timeout(b, left)
                .unwrap_or_else(|p| p.into_inner())
                .0;
        }
    }
    tracing::info!(
        agents = n,
        startup_ms = t0.elapsed().as_millis() as u64,
        "all processes up; running"
    );
    // Flushed at once: the launcher reads it to tell a failed start from a fault in flight.
    out.events.write(0.0, "run_started");
    out.events.flush();
    let _ = clock_pub.send(&ClockMsg {
        version: WIRE_VERSION,
        want: 0,
    });

    let agent_timeout = Duration::from_secs_f64(scn.raw.time.agent_timeout);
    let dt = scn.raw.time.control_dt;
    let pace = args.realtime.map(|f| Duration::from_secs_f64(dt / f));
    let mut run_start = Instant::now();
    let mut last_wall = Instant::now();
    let link = Link {
        bus: bus.clone(),
        timeout: args.link_timeout,
        rejoin: startup,
    };

    while !world.done() {
        let k = world.tick;
        // 1. Leader for this tick (published one tick ahead, so normally already here).
        let leader = {
            let (m, cv) = &*inbox;
            let mut b = m.lock().unwrap_or_else(|p| p.into_inner());
            // Lockstep waits for the leader; real time does not (a wait would come out of the
            // agents' time to answer): the leader's preview is normally already here.
            let deadline = Instant::now() + agent_timeout;
            let have = |b: &Inbox| b.leader.get(k).is_some();
            while pace.is_none() && !have(&b) && b.leader_alive {
                let left = deadline.saturating_duration_since(Instant::now());
                if left.is_zero() {
                    break;
                }
                b = cv
                    .wait_timeout(b, left)
                    .unwrap_or_else(|p| p.into_inner())
                    .0;
            }
            let (g, held) = hold_for_link(b, cv, &link, &mut world, &mut out, &mut clock_pub)?;
            b = g;
            run_start += held;
            apply_changes(&mut b, &mut world, &mut out, &mut drops);
            b.leader.take(k)
        };
        if leader.is_none() && k > 0 && world.leader_state().is_some_and(|l| l.tick + 1 == k) {
            // In aggregate, like refused traffic: a starved leader must not fill the log.
            world.counters.leader_silent += 1;
            drops.add(&mut out.events, world.t(), "leader_silent", 1);
        }
        world.begin_tick(leader);

        // 2. States out (with the in-neighbours' shares of k−1 and, for pinned agents, the
        // leader, when shares ride through the world), then ask the leader for the next tick.
        let topo = &scn.phase_topologies[world.phase().min(scn.phase_topologies.len() - 1)];
        for (i, p) in state_pubs.iter_mut().enumerate() {
            if world.status[i] != AgentStatus::Lost {
                let mut msg = world.sense(i);
                relay.clear();
                if via_world {
                    world.deliver(i, &mut relay);
                    msg.n_shares = relay.len() as u16;
                    if topo.pin[i] > 0.0 {
                        msg.leader = world.leader;
                    }
                }
                if let Err(e) = p.send_frame(&msg, &relay) {
                    tracing::warn!("state publish failed: {e}");
                }
            }
        }
        let _ = clock_pub.send(&ClockMsg {
            version: WIRE_VERSION,
            want: k + 1,
        });

        // 3. Commands in.
        let deadline = match pace {
            Some(p) => run_start + p * (k as u32 + 1),
            None => Instant::now() + agent_timeout,
        };
        {
            let (m, cv) = &*inbox;
            let mut b = m.lock().unwrap_or_else(|p| p.into_inner());
            while !b.complete() {
                let left = deadline.saturating_duration_since(Instant::now());
                if left.is_zero() {
                    if pace.is_none() {
                        // Lockstep: whoever is still silent is hung; stop waiting for it.
                        let now = wall_ms();
                        for i in 0..n {
                            if b.expect.contains(i) && !b.got.contains(i) {
                                b.expect.remove(i);
                                b.hung.insert(i);
                                b.hung_changes.push((i, true, now));
                            }
                        }
                    }
                    break;
                }
                b = cv
                    .wait_timeout(b, left)
                    .unwrap_or_else(|p| p.into_inner())
                    .0;
            }
            // Swap the tick's commands out (no allocation per tick).
            for (slot, c) in cmds.iter_mut().zip(b.cmds.iter_mut()) {
                *slot = c.take();
            }
            b.got = AgentSet::default();
            b.tick = k + 1;
            let (g, held) = hold_for_link(b, cv, &link, &mut world, &mut out, &mut clock_pub)?;
            b = g;
            run_start += held;
            apply_changes(&mut b, &mut world, &mut out, &mut drops);
        }
        for (i, c) in cmds.iter().enumerate() {
            if let Some(c) = c {
                let _ = world.accept(i, c);
            }
        }
        out.record(&mut world);
        world.end_tick();
        if let Some(p) = pace {
            let target = run_start + p * (k as u32 + 1);
            if let Some(d) = target.checked_duration_since(Instant::now()) {
                std::thread::sleep(d);
            }
        }
        if last_wall.elapsed() > Duration::from_secs(5) {
            tracing::info!(tick = world.tick, t = world.t(), "running");
            last_wall = Instant::now();
        }
    }
    let _ = end_pub.send(&EndMsg {
        version: WIRE_VERSION,
        tick: world.tick,
        reason: EndReason::Finished,
    });
    drops.flush(&mut out.events, world.t());
    let pass = out.finish(&mut world, &[])?;
    out.events.write(world.t(), "world_finished");
    out.flush();
    let parts = (subs, state_pubs, clock_pub, end_pub, _token);
    skein_core::bus::shutdown(parts, bus, Duration::from_secs(2));
    Ok(pass)
}

/// The world's own zenoh link, for [`hold_for_link`].
struct Link {
    bus: Bus,
    /// How long to wait for the router to come back.
    timeout: Duration,
    /// Then, how long to wait for the processes that vanished with it to rejoin.
    rejoin: Duration,
}

/// When processes vanish because the world's own router did (a client with no router left),
/// hold time: log `link_lost`, wait for the router, then for everyone who was up to rejoin,
/// and log `link_restored`. Their vanishing is then not an `agent_lost`. After
/// `link.timeout` without a router the run ends with an error, its outputs written. Returns
/// the guard and how long time was held (real-time pacing shifts by it).
fn hold_for_link<'a>(
    mut b: MutexGuard<'a, Inbox>,
    cv: &Condvar,
    link: &Link,
    world: &mut WorldCore,
    out: &mut Outputs,
    clock_pub: &mut Pub,
) -> Result<(MutexGuard<'a, Inbox>, Duration), SkeinError> {
    let lost = b.changes.iter().any(|c| !c.1) || b.leader_changes.iter().any(|c| !c.0);
    if !lost || !link.bus.is_client() {
        return Ok((b, Duration::ZERO));
    }
    // Everyone gone at once may be our own router going: zenoh drops the tokens behind a
    // closing link before it forgets the link, so look again for a moment. The tokens go one
    // by one, so a first few gone may be the start of it: give them 100 ms to be everyone
    // (the losses keep their detection time, so nothing is reported later than it was seen).
    let t_check = Instant::now();
    while link.bus.linked() {
        let everyone_gone = !b.leader_alive && b.alive.iter().all(|a| !a);
        let grace = Duration::from_millis(if everyone_gone { 300 } else { 100 });
        if t_check.elapsed() >= grace {
            return Ok((b, Duration::ZERO));
        }
        b = cv
            .wait_timeout(b, Duration::from_millis(10))
            .unwrap_or_else(|p| p.into_inner())
            .0;
    }
    let t0 = Instant::now();
    let was_up: Vec<bool> = (0..b.alive.len())
        .map(|i| world.status[i] == AgentStatus::Alive)
        .collect();
    let leader_was_up = b.leader_changes.first().is_some_and(|c| !c.0) || b.leader_alive;
    let first = b.changes.iter().map(|c| c.2).min().unwrap_or_else(wall_ms);
    out.events.write_at(world.t(), first, "link_lost");
    out.events.flush();
    tracing::warn!(
        timeout_s = link.timeout.as_secs_f64(),
        "the world lost its zenoh router; holding time"
    );
    while !link.bus.linked() {
        if t0.elapsed() >= link.timeout {
            drop(b);
            let msg = format!(
                "the world's zenoh router was gone for {:.1} s (rejoin timeout)",
                link.timeout.as_secs_f64()
            );
            out.events.write(world.t(), &format!("aborted {msg}"));
            let _ = out.finish(world, &[]);
            out.flush();
            return Err(SkeinError::Other(msg));
        }
        b = cv
            .wait_timeout(b, Duration::from_millis(20))
            .unwrap_or_else(|p| p.into_inner())
            .0;
    }
    let back = Instant::now();
    let everyone = |b: &Inbox| {
        (!leader_was_up || b.leader_alive) && (0..b.alive.len()).all(|i| !was_up[i] || b.alive[i])
    };
    while !everyone(&b) && back.elapsed() < link.rejoin {
        b = cv
            .wait_timeout(b, Duration::from_millis(20))
            .unwrap_or_else(|p| p.into_inner())
            .0;
    }
    // Whoever is back lost nothing: drop its down-and-up; the rest are lost as usual.
    let b_ = &mut *b;
    let alive = &b_.alive;
    b_.changes.retain(|&(i, _, _)| !(was_up[i] && alive[i]));
    for (i, &up) in was_up.iter().enumerate() {
        if up && b_.alive[i] {
            b_.expect.insert(i);
            b_.hung.remove(i);
        }
    }
    if leader_was_up && b_.leader_alive {
        b_.leader_changes.clear();
    }
    let ms = t0.elapsed().as_millis();
    out.events.write(
        world.t(),
        &format!(
            "link_restored after_ms={ms} rejoined_ms={}",
            back.elapsed().as_millis()
        ),
    );
    tracing::info!(held_ms = ms as u64, "zenoh router back; resuming");
    // The leader's answer to the clock may have been lost with the link.
    let _ = clock_pub.send(&ClockMsg {
        version: WIRE_VERSION,
        want: b_.tick,
    });
    Ok((b, t0.elapsed()))
}

/// Apply liveliness changes and dropped-message counts at a tick boundary.
fn apply_changes(b: &mut Inbox, world: &mut WorldCore, out: &mut Outputs, drops: &mut DropLog) {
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
            out.events.write_at(e.t, wall, &e.text);
        }
    }
    let now = b.tick;
    for (alive, wall) in std::mem::take(&mut b.leader_changes) {
        if !alive {
            // A dead leader's preview is not used: from here the agents hold its last state.
            b.leader.discard_after(now);
        }
        out.events.write_at(
            world.t(),
            wall,
            if alive {
                "leader_joined"
            } else {
                "leader_lost"
            },
        );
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
    for (i, hung, wall) in b.hung_changes.drain(..) {
        let what = if hung { "agent_hung" } else { "agent_resumed" };
        out.events
            .write_at(world.t(), wall, &format!("{what} {}", name(i)));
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
        out.events.write_at(
            world.t(),
            f.wall_ms as u128,
            &format!("fault_injected {what} {target}"),
        );
    }
    for e in b.agent_events.drain(..) {
        let (i, j) = (name(e.agent as usize), name(e.other as usize));
        let text = match e.kind {
            LinkEvent::EdgeDropped => format!("edge_dropped {i} {j}"),
            LinkEvent::EdgeRestored => format!("edge_restored {i} {j}"),
            LinkEvent::LeaderLost => format!("leader_lost_by {i}"),
        };
        out.events.write_at(world.t(), e.wall_ms as u128, &text);
    }
    // Aggregated: a flood of refused traffic costs a line a second, not a line a message.
    let t = world.t();
    let mut by_why: [(&'static str, u64); 8] = [("", 0); 8];
    for why in b.dropped.drain(..) {
        world.counters.messages_dropped += 1;
        if let Some(slot) = by_why.iter_mut().find(|(w, n)| *n > 0 && *w == why) {
            slot.1 += 1;
        } else if let Some(slot) = by_why.iter_mut().find(|(_, n)| *n == 0) {
            *slot = (why, 1);
        } else {
            drops.add(&mut out.events, t, &format!("message_dropped {why}"), 1);
        }
    }
    for (why, n) in by_why.iter().filter(|(_, n)| *n > 0) {
        drops.add(&mut out.events, t, &format!("message_dropped {why}"), *n);
    }
    // Commands on an agent's key that it did not send: counted apart from the agent's own
    // rejected commands (a NaN), which a scenario's criterion judges.
    let spoofed = std::mem::take(&mut b.spoofed);
    for i in 0..b.alive.len() {
        let n = spoofed.iter().filter(|&&j| j == i).count() as u64;
        if n > 0 {
            world.counters.commands_unauthenticated += n;
            let text = format!("command_rejected {} not_from_agent", name(i));
            drops.add(&mut out.events, t, &text, n);
        }
    }
}
