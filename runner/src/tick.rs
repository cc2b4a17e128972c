//! The tick order, once. Every run — the world process over zenoh, the in-process run, the
//! batch, the bench, the Python environment — steps the world through [`Ticker`]: the leader's
//! message in, every live agent's sensed state (and, when the world relays them, the shares its
//! links deliver) out, every command in, accepted, the tick recorded, physics stepped. Only the
//! [`Link`] differs (zenoh, or pilots in memory), as copper-rs swaps a task graph's sources and
//! sinks; so the distributed lockstep run and the in-process one are the same code bit for bit.

use skein_core::msg::{CmdMsg, LeaderMsg, ShareMsg, StateMsg};
use skein_core::SkeinError;
use skein_world::outputs::Outputs;
use skein_world::sim::AgentStatus;
use skein_world::WorldCore;

/// What carries a tick's traffic between the world and the flight software.
pub trait Link {
    /// Tick `k`'s leader message (`None`: its answer did not come). This is a tick boundary:
    /// the link applies what it learnt since the last one (joins, losses, faults, refused
    /// traffic) to `world` and reports it through `sink` before answering.
    fn leader(
        &mut self,
        k: u64,
        world: &mut WorldCore,
        sink: &mut dyn Sink,
    ) -> Result<Option<LeaderMsg>, SkeinError>;

    /// Whether the world runs the links between agents (loss and delay) and hands each agent
    /// its in-neighbours' shares; otherwise the agents exchange them themselves.
    fn relays_shares(&self) -> bool;

    /// Agent `i`'s sensed state of this tick and the shares delivered to it.
    fn state(&mut self, i: usize, st: &StateMsg, shares: &[ShareMsg], world: &WorldCore);

    /// Every live agent's state is out.
    fn states_sent(&mut self, _k: u64) {}

    /// Tick `k`'s commands into `cmds` (by agent; `None`: none came on time), then, as at
    /// [`Link::leader`], what the link learnt meanwhile applied and reported.
    fn commands(
        &mut self,
        k: u64,
        inputs: &Inputs<'_>,
        world: &mut WorldCore,
        sink: &mut dyn Sink,
        cmds: &mut [Option<CmdMsg>],
    ) -> Result<(), SkeinError>;

    /// Physics has stepped (real-time pacing waits here).
    fn stepped(&mut self, _k: u64, _world: &WorldCore) {}

    /// The world is done; `sink` takes the link's last reports.
    fn finished(&mut self, _world: &WorldCore, _sink: &mut dyn Sink) {}
}

/// Where a tick's records and every event go: a run folder's [`Outputs`], or a caller's own
/// recorder ([`Record`]).
pub trait Sink {
    /// The tick's record, between the commands and physics.
    fn record(&mut self, world: &mut WorldCore);
    /// An event at simulation time `t`, seen at wall-clock `wall_ms` (ms since the epoch).
    fn event(&mut self, t: f64, wall_ms: u128, text: &str);
    /// Make the events written so far durable now (the launcher reads some as they happen).
    fn flush_events(&mut self) {}
}

impl Sink for Outputs {
    fn record(&mut self, world: &mut WorldCore) {
        Outputs::record(self, world);
    }
    fn event(&mut self, t: f64, wall_ms: u128, text: &str) {
        Outputs::event(self, t, wall_ms, text);
    }
    fn flush_events(&mut self) {
        Outputs::flush_events(self);
    }
}

/// A recorder of the caller's (the batch, the bench, the Python environment): no run folder,
/// so no events either; the world's own stay in `WorldCore::events` for the caller.
pub struct Record<F>(pub F);

impl<F: FnMut(&mut WorldCore)> Sink for Record<F> {
    fn record(&mut self, world: &mut WorldCore) {
        (self.0)(world);
    }
    fn event(&mut self, _t: f64, _wall_ms: u128, _text: &str) {}
}

/// One tick's inputs to the flight software, as the world sent them.
pub struct Inputs<'a> {
    /// By agent: its sensed state (`None`: lost, not sensed).
    pub states: &'a [Option<StateMsg>],
    /// By agent: the shares the world's links delivered (empty when the agents exchange them).
    pub shares: &'a [Vec<ShareMsg>],
    /// The leader's message for this tick.
    pub leader: Option<&'a LeaderMsg>,
}

/// The tick sequence and its buffers (reused: a tick allocates nothing).
///
/// A tick is [`Ticker::observe`] (leader in, states out) then [`Ticker::advance`] (commands
/// in, accepted, recorded, physics): every agent sees its inputs before any command is
/// accepted, so an embedder may act between the halves and change nothing.
pub struct Ticker {
    states: Vec<Option<StateMsg>>,
    shares: Vec<Vec<ShareMsg>>,
    cmds: Vec<Option<CmdMsg>>,
    leader: Option<LeaderMsg>,
}

impl Ticker {
    pub fn new(n: usize) -> Self {
        Self {
            states: vec![None; n],
            shares: (0..n).map(|_| Vec::with_capacity(n)).collect(),
            cmds: vec![None; n],
            leader: None,
        }
    }

    /// Run the world to its end.
    pub fn run<L: Link, S: Sink>(
        &mut self,
        world: &mut WorldCore,
        link: &mut L,
        sink: &mut S,
    ) -> Result<(), SkeinError> {
        while !world.done() {
            self.tick(world, link, sink)?;
        }
        link.finished(world, sink);
        Ok(())
    }

    /// One whole tick.
    pub fn tick<L: Link, S: Sink>(
        &mut self,
        world: &mut WorldCore,
        link: &mut L,
        sink: &mut S,
    ) -> Result<(), SkeinError> {
        self.observe(world, link, sink)?;
        self.advance(world, link, sink)
    }

    /// First half: the leader's message, then every live agent's state (and delivered shares)
    /// out.
    pub fn observe<L: Link, S: Sink>(
        &mut self,
        world: &mut WorldCore,
        link: &mut L,
        sink: &mut S,
    ) -> Result<(), SkeinError> {
        let k = world.tick;
        self.leader = link.leader(k, world, sink)?;
        world.begin_tick(self.leader);
        let relay = link.relays_shares();
        for i in 0..world.n() {
            let shares = &mut self.shares[i];
            shares.clear();
            if world.status[i] == AgentStatus::Lost {
                self.states[i] = None;
                continue;
            }
            let st = world.sense(i);
            if relay {
                world.deliver(i, shares);
            }
            link.state(i, &st, shares, world);
            self.states[i] = Some(st);
        }
        link.states_sent(k);
        Ok(())
    }

    /// Second half: every command in and accepted, the tick recorded, physics stepped.
    pub fn advance<L: Link, S: Sink>(
        &mut self,
        world: &mut WorldCore,
        link: &mut L,
        sink: &mut S,
    ) -> Result<(), SkeinError> {
        let k = world.tick;
        let inputs = Inputs {
            states: &self.states,
            shares: &self.shares,
            leader: self.leader.as_ref(),
        };
        self.cmds.fill(None);
        link.commands(k, &inputs, world, sink, &mut self.cmds)?;
        for (i, c) in self.cmds.iter().enumerate() {
            if let Some(c) = c {
                // A refused command is counted and logged by the world itself.
                let _ = world.accept(i, c);
            }
        }
        sink.record(world);
        world.end_tick();
        link.stepped(k, world);
        Ok(())
    }

    /// Agent `i`'s inputs this tick: its sensed state (`None`: lost), the shares delivered to
    /// it, and the tick's leader message.
    pub fn inputs(&self, i: usize) -> (Option<&StateMsg>, &[ShareMsg], Option<&LeaderMsg>) {
        (
            self.states[i].as_ref(),
            &self.shares[i],
            self.leader.as_ref(),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hover8(seconds: f64) -> skein_core::scenario::Scenario {
        let p =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/demo/hover8.toml");
        crate::load::load(&p, Some(seconds)).unwrap()
    }

    /// A link that writes down what the ticker asks of it, and answers with no leader and no
    /// commands (a silent network).
    #[derive(Default)]
    struct Spy {
        calls: Vec<String>,
        relay: bool,
    }

    impl Link for Spy {
        fn leader(
            &mut self,
            k: u64,
            _: &mut WorldCore,
            sink: &mut dyn Sink,
        ) -> Result<Option<LeaderMsg>, SkeinError> {
            self.calls.push(format!("leader {k}"));
            sink.event(0.5, 7, "spy_boundary");
            Ok(None)
        }
        fn relays_shares(&self) -> bool {
            self.relay
        }
        fn state(&mut self, i: usize, st: &StateMsg, _: &[ShareMsg], _: &WorldCore) {
            self.calls.push(format!("state {i} tick {}", st.tick));
        }
        fn states_sent(&mut self, k: u64) {
            self.calls.push(format!("states_sent {k}"));
        }
        fn commands(
            &mut self,
            k: u64,
            inputs: &Inputs<'_>,
            _: &mut WorldCore,
            _: &mut dyn Sink,
            cmds: &mut [Option<CmdMsg>],
        ) -> Result<(), SkeinError> {
            let sensed = inputs.states.iter().filter(|s| s.is_some()).count();
            self.calls
                .push(format!("commands {k} of {} sensed {sensed}", cmds.len()));
            Ok(())
        }
        fn stepped(&mut self, k: u64, world: &WorldCore) {
            self.calls.push(format!("stepped {k} now {}", world.tick));
        }
        fn finished(&mut self, world: &WorldCore, _: &mut dyn Sink) {
            self.calls.push(format!("finished {}", world.tick));
        }
    }

    /// Records and events, in order.
    #[derive(Default)]
    struct Log(Vec<String>);

    impl Sink for Log {
        fn record(&mut self, world: &mut WorldCore) {
            self.0.push(format!("record {}", world.tick));
        }
        fn event(&mut self, t: f64, wall_ms: u128, text: &str) {
            self.0.push(format!("event {t} {wall_ms} {text}"));
        }
    }

    /// The order of a tick: leader (a boundary), every live agent's state, the clock, the
    /// commands, the record, physics; a lost agent is neither sensed nor sent a state.
    #[test]
    fn one_tick_in_order_and_lost_agents_skipped() {
        let scn = hover8(0.02);
        let mut world = WorldCore::new(scn.clone(), 1);
        for i in 0..world.n() {
            world.set_status(i, AgentStatus::Alive);
        }
        world.set_status(3, AgentStatus::Lost);
        let (mut link, mut sink) = (Spy::default(), Log::default());
        let mut t = Ticker::new(world.n());
        t.tick(&mut world, &mut link, &mut sink).unwrap();
        let mut want = vec!["leader 0".to_string()];
        want.extend(
            (0..8)
                .filter(|&i| i != 3)
                .map(|i| format!("state {i} tick 0")),
        );
        want.push("states_sent 0".into());
        want.push("commands 0 of 8 sensed 7".into());
        want.push("stepped 0 now 1".into());
        assert_eq!(link.calls, want);
        assert_eq!(sink.0, ["event 0.5 7 spy_boundary", "record 0"]);
        assert!(t.inputs(3).0.is_none(), "the lost agent was sensed");
        assert!(t.inputs(2).0.is_some(), "a live agent was not sensed");
    }

    /// `run` ticks to the scenario's end, then tells the link; with the world not relaying
    /// shares, nothing is delivered.
    #[test]
    fn run_ends_with_the_scenario() {
        let scn = hover8(0.1);
        let ticks = scn.ticks;
        let mut world = WorldCore::new(scn, 1);
        let (mut link, mut sink) = (Spy::default(), Log::default());
        let mut t = Ticker::new(world.n());
        t.run(&mut world, &mut link, &mut sink).unwrap();
        assert_eq!(world.tick, ticks);
        assert_eq!(link.calls.last().unwrap(), &format!("finished {ticks}"));
        let records = sink.0.iter().filter(|l| l.starts_with("record")).count();
        assert_eq!(records as u64, ticks);
        assert!((0..world.n()).all(|i| t.inputs(i).1.is_empty()));
    }

    /// An in-process run writes its events through the run folder's one event path:
    /// `events.log` has every agent's join, stamped `t=… wall_ms=…`.
    #[test]
    fn inproc_events_reach_events_log() {
        let scn = hover8(0.1);
        let dir = std::env::temp_dir().join(format!("skein-runner-ev-{}", std::process::id()));
        let mut sim = crate::InProc::new(&scn, 1).unwrap();
        let mut out = Outputs::create(&dir, &sim.world, None).unwrap();
        out.event(0.0, 42, "test_started");
        while !sim.world.done() {
            sim.step(&mut out);
        }
        out.finish(&mut sim.world, &[]).unwrap();
        drop(out);
        let log = std::fs::read_to_string(dir.join("events.log")).unwrap();
        let _ = std::fs::remove_dir_all(&dir);
        let lines: Vec<&str> = log.lines().collect();
        assert_eq!(lines[0], "t=0.000 wall_ms=42 test_started");
        for id in &scn.topology.nodes {
            let joined = format!(" agent_joined {id}");
            assert!(
                lines
                    .iter()
                    .any(|l| l.starts_with("t=0.000 wall_ms=") && l.ends_with(&joined)),
                "no {joined} in:\n{log}"
            );
        }
    }
}
