//! The world process: the world over zenoh. It owns the clock: each tick it publishes every
//! live agent's sensed state, asks the leader for the next tick, waits for every live agent's
//! command (bounded by the scenario's `agent_timeout`), integrates, and records — the
//! [`Ticker`]'s order, over the zenoh [`Link`] here. Liveliness tokens tell it who is up.
//!
//! Lockstep (default) waits for every live agent; real-time mode paces ticks to the wall
//! clock and holds a late agent's previous command.

use std::path::PathBuf;
use std::sync::{Condvar, MutexGuard};
use std::time::{Duration, Instant};

use skein_core::bus::{Bus, BusConfig, Pub};
use skein_core::keys::Keys;
use skein_core::msg::{
    ClockMsg, CmdMsg, EndMsg, EndReason, LeaderMsg, ShareMsg, StateMsg, WIRE_VERSION,
};
use skein_core::scenario::{Scenario, ShareRoute};
use skein_core::SkeinError;
use skein_world::outputs::{wall_ms, Outputs};
use skein_world::sim::AgentStatus;
use skein_world::viz::{Viz, VizConfig};
use skein_world::WorldCore;

use crate::droplog::DropLog;
use crate::process_inbox::{apply_changes, lock, subscribe, Inbox, Shared};
use crate::tick::{Inputs, Link, Sink, Ticker};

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

/// Run the world until the scenario ends. Returns whether every criterion passed.
pub fn run(args: WorldArgs) -> Result<bool, SkeinError> {
    let scn = args.scenario.clone();
    let n = scn.n_agents();
    let keys = Keys::new(&args.run_id);
    std::fs::create_dir_all(&args.out)
        .map_err(|e| SkeinError::Other(format!("{}: {e}", args.out.display())))?;
    let bus = Bus::open(&args.bus)?;
    let token = bus.token(keys.alive("world", "world"))?;
    let inbox = Inbox::shared(n);
    let subs = subscribe(&bus, &keys, &scn, &inbox, args.keys.clone())?;
    let mut link = ZenohLink::new(&bus, &keys, &scn, inbox, &args)?;

    let mut world = WorldCore::new(scn.clone(), args.seed);
    let viz = if args.viz.enabled {
        Some(Viz::new(&args.viz, &world)?)
    } else {
        None
    };
    let mut out = Outputs::create(&args.out, &world, viz)?;
    let started = format!("world_started run={} agents={n}", args.run_id);
    out.event(0.0, wall_ms(), &started);
    link.wait_for_everyone(&scn, &mut out)?;
    // Flushed at once: the launcher reads it to tell a failed start from a fault in flight.
    out.event(0.0, wall_ms(), "run_started");
    out.flush_events();
    link.start();

    if let Err(e) = Ticker::new(n).run(&mut world, &mut link, &mut out) {
        // The outputs of a run that could not go on are still whole.
        let _ = out.finish(&mut world, &[]);
        out.flush();
        return Err(e);
    }
    let pass = out.finish(&mut world, &[])?;
    out.event(world.t(), wall_ms(), "world_finished");
    out.flush();
    let ZenohLink {
        state_pubs,
        clock_pub,
        end_pub,
        ..
    } = link;
    let parts = (subs, state_pubs, clock_pub, end_pub, token);
    skein_core::bus::shutdown(parts, bus, Duration::from_secs(2));
    Ok(pass)
}

/// The zenoh link: states and the clock out, the leader's messages and commands in through
/// the [`Inbox`], with waits, hung agents, joins and losses, router loss and pacing.
struct ZenohLink {
    bus: Bus,
    inbox: Shared,
    state_pubs: Vec<Pub>,
    clock_pub: Pub,
    end_pub: Pub,
    /// The world relays the shares (`[network] shares = "world"`).
    via_world: bool,
    agent_timeout: Duration,
    /// Real time: one tick per this much wall time; `None`: lockstep.
    pace: Option<Duration>,
    /// Wall time of tick 0 for pacing (shifted by time held for a lost router).
    run_start: Instant,
    last_wall: Instant,
    /// How long to wait for a lost router to come back.
    link_timeout: Duration,
    /// Then, how long to wait for the processes that vanished with it to rejoin.
    rejoin: Duration,
    drops: DropLog,
}

impl ZenohLink {
    fn new(
        bus: &Bus,
        keys: &Keys,
        scn: &Scenario,
        inbox: Shared,
        args: &WorldArgs,
    ) -> Result<Self, SkeinError> {
        let state_pubs = scn
            .topology
            .nodes
            .iter()
            .map(|id| bus.publisher(keys.state(id)))
            .collect::<Result<_, _>>()?;
        let dt = scn.raw.time.control_dt;
        Ok(Self {
            bus: bus.clone(),
            inbox,
            state_pubs,
            clock_pub: bus.publisher(keys.clock())?,
            end_pub: bus.publisher(keys.end())?,
            via_world: scn.raw.network.shares == ShareRoute::World,
            agent_timeout: Duration::from_secs_f64(scn.raw.time.agent_timeout),
            pace: args.realtime.map(|f| Duration::from_secs_f64(dt / f)),
            run_start: Instant::now(),
            last_wall: Instant::now(),
            link_timeout: args.link_timeout,
            rejoin: Duration::from_secs_f64(scn.raw.time.startup_timeout),
            drops: DropLog::default(),
        })
    }

    /// Wait for every agent and the leader (at most the scenario's `startup_timeout`).
    fn wait_for_everyone(&mut self, scn: &Scenario, out: &mut Outputs) -> Result<(), SkeinError> {
        let startup = self.rejoin;
        let t0 = Instant::now();
        let inbox = self.inbox.clone();
        let (m, cv) = &*inbox;
        let mut b = lock(m);
        while !(b.leader_alive && b.alive.iter().all(|&a| a)) {
            let left = startup.saturating_sub(t0.elapsed());
            if left.is_zero() {
                let missing: Vec<&str> = (0..b.alive.len())
                    .filter(|&i| !b.alive[i])
                    .map(|i| scn.topology.nodes[i].as_str())
                    .collect();
                let msg = format!(
                    "startup timeout: missing agents {missing:?}, leader up: {}",
                    b.leader_alive
                );
                drop(b);
                out.event(0.0, wall_ms(), &format!("aborted {msg}"));
                out.flush();
                let _ = self.end_pub.send(&EndMsg {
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
        tracing::info!(
            agents = b.alive.len(),
            startup_ms = t0.elapsed().as_millis() as u64,
            "all processes up; running"
        );
        Ok(())
    }

    /// Start the clock: ask the leader for tick 0.
    fn start(&mut self) {
        let _ = self.clock_pub.send(&ClockMsg {
            version: WIRE_VERSION,
            want: 0,
        });
        self.run_start = Instant::now();
        self.last_wall = Instant::now();
    }

    /// A tick boundary under the inbox's lock: hold time for a lost router, then apply and
    /// report what came in.
    fn boundary<'a>(
        &mut self,
        b: MutexGuard<'a, Inbox>,
        cv: &Condvar,
        world: &mut WorldCore,
        sink: &mut dyn Sink,
    ) -> Result<MutexGuard<'a, Inbox>, SkeinError> {
        let (mut b, held) = hold_for_link(b, cv, self, world, sink)?;
        self.run_start += held;
        apply_changes(&mut b, world, sink, &mut self.drops);
        Ok(b)
    }
}

impl Link for ZenohLink {
    fn leader(
        &mut self,
        k: u64,
        world: &mut WorldCore,
        sink: &mut dyn Sink,
    ) -> Result<Option<LeaderMsg>, SkeinError> {
        // Published one tick ahead, so normally already here.
        let inbox = self.inbox.clone();
        let (m, cv) = &*inbox;
        let mut b = lock(m);
        // Lockstep waits for the leader; real time does not (a wait would come out of the
        // agents' time to answer): the leader's preview is normally already here.
        let deadline = Instant::now() + self.agent_timeout;
        while self.pace.is_none() && b.leader.get(k).is_none() && b.leader_alive {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                break;
            }
            b = cv
                .wait_timeout(b, left)
                .unwrap_or_else(|p| p.into_inner())
                .0;
        }
        let mut b = self.boundary(b, cv, world, sink)?;
        let leader = b.leader.take(k);
        drop(b);
        if leader.is_none() && k > 0 && world.leader_state().is_some_and(|l| l.tick + 1 == k) {
            // In aggregate, like refused traffic: a starved leader must not fill the log.
            world.counters.leader_silent += 1;
            self.drops.add(sink, world.t(), "leader_silent", 1);
        }
        Ok(leader)
    }

    fn relays_shares(&self) -> bool {
        self.via_world
    }

    /// With the in-neighbours' shares of k−1 and, for pinned agents, the leader, when shares
    /// ride through the world.
    fn state(&mut self, i: usize, st: &StateMsg, shares: &[ShareMsg], world: &WorldCore) {
        let mut msg = *st;
        if self.via_world {
            msg.n_shares = shares.len() as u16;
            let topos = &world.scn.phase_topologies;
            if topos[world.phase().min(topos.len() - 1)].pin[i] > 0.0 {
                msg.leader = world.leader;
            }
        }
        if let Err(e) = self.state_pubs[i].send_frame(&msg, shares) {
            tracing::warn!("state publish failed: {e}");
        }
    }

    /// Ask the leader for the next tick.
    fn states_sent(&mut self, k: u64) {
        let _ = self.clock_pub.send(&ClockMsg {
            version: WIRE_VERSION,
            want: k + 1,
        });
    }

    fn commands(
        &mut self,
        k: u64,
        _: &Inputs<'_>,
        world: &mut WorldCore,
        sink: &mut dyn Sink,
        cmds: &mut [Option<CmdMsg>],
    ) -> Result<(), SkeinError> {
        let deadline = match self.pace {
            Some(p) => self.run_start + p * (k as u32 + 1),
            None => Instant::now() + self.agent_timeout,
        };
        let inbox = self.inbox.clone();
        let (m, cv) = &*inbox;
        let mut b = lock(m);
        while !b.complete() {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                if self.pace.is_none() {
                    // Lockstep: whoever is still silent is hung; stop waiting for it.
                    let now = wall_ms();
                    for i in 0..b.alive.len() {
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
        b.got = Default::default();
        b.tick = k + 1;
        drop(self.boundary(b, cv, world, sink)?);
        Ok(())
    }

    fn stepped(&mut self, k: u64, world: &WorldCore) {
        if let Some(p) = self.pace {
            let target = self.run_start + p * (k as u32 + 1);
            if let Some(d) = target.checked_duration_since(Instant::now()) {
                std::thread::sleep(d);
            }
        }
        if self.last_wall.elapsed() > Duration::from_secs(5) {
            tracing::info!(tick = world.tick, t = world.t(), "running");
            self.last_wall = Instant::now();
        }
    }

    fn finished(&mut self, world: &WorldCore, sink: &mut dyn Sink) {
        let _ = self.end_pub.send(&EndMsg {
            version: WIRE_VERSION,
            tick: world.tick,
            reason: EndReason::Finished,
        });
        self.drops.flush(sink, world.t());
    }
}

/// When processes vanish because the world's own router did (a client with no router left),
/// hold time: log `link_lost`, wait for the router, then for everyone who was up to rejoin,
/// and log `link_restored`. Their vanishing is then not an `agent_lost`. After
/// `link.link_timeout` without a router the run ends with an error. Returns the guard and how
/// long time was held (real-time pacing shifts by it).
fn hold_for_link<'a>(
    mut b: MutexGuard<'a, Inbox>,
    cv: &Condvar,
    link: &mut ZenohLink,
    world: &WorldCore,
    sink: &mut dyn Sink,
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
    sink.event(world.t(), first, "link_lost");
    sink.flush_events();
    tracing::warn!(
        timeout_s = link.link_timeout.as_secs_f64(),
        "the world lost its zenoh router; holding time"
    );
    while !link.bus.linked() {
        if t0.elapsed() >= link.link_timeout {
            drop(b);
            let msg = format!(
                "the world's zenoh router was gone for {:.1} s (rejoin timeout)",
                link.link_timeout.as_secs_f64()
            );
            sink.event(world.t(), wall_ms(), &format!("aborted {msg}"));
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
    let text = format!(
        "link_restored after_ms={ms} rejoined_ms={}",
        back.elapsed().as_millis()
    );
    sink.event(world.t(), wall_ms(), &text);
    tracing::info!(held_ms = ms as u64, "zenoh router back; resuming");
    // The leader's answer to the clock may have been lost with the link.
    let _ = link.clock_pub.send(&ClockMsg {
        version: WIRE_VERSION,
        want: b_.tick,
    });
    Ok((b, t0.elapsed()))
}
