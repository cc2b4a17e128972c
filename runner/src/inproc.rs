//! The in-memory link: world, leader and every agent's flight software in one process, with no
//! zenoh, stepped by the same [`Ticker`] as the distributed lockstep run. Each agent is flown by
//! a [`Pilot`]: its own flight software, or an external policy (the Python environment).

use std::path::Path;

use skein_agent::flight::external::ExternalFlight;
use skein_agent::guidance::consensus::Neighbourhood;
use skein_agent::Flight;
use skein_core::msg::{CmdMsg, LeaderMsg, ShareMsg, StateMsg};
use skein_core::scenario::Scenario;
use skein_core::SkeinError;
use skein_leader::LeaderCore;
use skein_world::outputs::{wall_ms, Outputs};
use skein_world::sim::AgentStatus;
use skein_world::viz::{Viz, VizConfig};
use skein_world::WorldCore;

use crate::tick::{Inputs, Link, Record, Sink, Ticker};

/// Who flies agent `i`: its own flight software, or an external policy (Python) whose
/// actions go through the vehicle's own control stack.
pub enum Pilot {
    Own(Box<dyn Flight>),
    External(Box<ExternalFlight>),
}

/// The in-memory link: the leader sampled in place, each pilot handed its inputs directly.
struct Pilots {
    leader: LeaderCore,
    pilots: Vec<Pilot>,
    /// Who each agent hears (and whether it is pinned to the leader).
    nbhds: Vec<Neighbourhood>,
    /// The external pilots' commands of this tick, given before the tick's second half.
    external: Vec<Option<CmdMsg>>,
}

impl Link for Pilots {
    fn leader(
        &mut self,
        k: u64,
        _: &mut WorldCore,
        _: &mut dyn Sink,
    ) -> Result<Option<LeaderMsg>, SkeinError> {
        Ok(Some(self.leader.sample(k)))
    }

    /// The world's links carry the shares in memory (loss and delay included).
    fn relays_shares(&self) -> bool {
        true
    }

    fn state(&mut self, i: usize, st: &StateMsg, _: &[ShareMsg], _: &WorldCore) {
        if let Pilot::External(e) = &mut self.pilots[i] {
            e.observe(st);
        }
    }

    fn commands(
        &mut self,
        _: u64,
        inputs: &Inputs<'_>,
        _: &mut WorldCore,
        _: &mut dyn Sink,
        cmds: &mut [Option<CmdMsg>],
    ) -> Result<(), SkeinError> {
        for (i, (p, cmd)) in self.pilots.iter_mut().zip(cmds.iter_mut()).enumerate() {
            *cmd = match p {
                Pilot::Own(a) => inputs.states[i].as_ref().map(|st| {
                    let leader = inputs
                        .leader
                        .filter(|_| self.nbhds[i].pinned(st.phase as usize));
                    a.update(st, &inputs.shares[i], leader).0
                }),
                Pilot::External(_) => self.external[i].take(),
            };
        }
        Ok(())
    }
}

/// One in-process run: the world, its pilots and the tick's buffers.
///
/// A tick is [`InProc::observe`] (leader, sensing, the links' deliveries) then
/// [`InProc::advance`] (every agent's command, then physics); [`InProc::tick`] is both with no
/// external pilot.
pub struct InProc {
    pub world: WorldCore,
    link: Pilots,
    ticker: Ticker,
}

impl InProc {
    pub fn new(scn: &Scenario, seed: u64) -> Result<Self, SkeinError> {
        Self::with_pilots(scn, seed, |i| {
            Ok(Pilot::Own(skein_agent::flight::build(scn, i)?))
        })
    }

    /// A run whose agent `i` is flown by `pilot(i)`.
    pub fn with_pilots(
        scn: &Scenario,
        seed: u64,
        mut pilot: impl FnMut(usize) -> Result<Pilot, SkeinError>,
    ) -> Result<Self, SkeinError> {
        let n = scn.n_agents();
        let mut world = WorldCore::new(scn.clone(), seed);
        for i in 0..n {
            world.set_status(i, AgentStatus::Alive);
        }
        Ok(Self {
            world,
            link: Pilots {
                leader: LeaderCore::new(scn),
                pilots: (0..n).map(&mut pilot).collect::<Result<_, _>>()?,
                nbhds: (0..n).map(|i| Neighbourhood::new(scn, i)).collect(),
                external: vec![None; n],
            },
            ticker: Ticker::new(n),
        })
    }

    /// Start a tick: the leader's sample, every agent's sensed state and the shares its
    /// links deliver. External pilots observe their state here.
    pub fn observe(&mut self) {
        let r = self.ticker.observe(
            &mut self.world,
            &mut self.link,
            &mut Record(|_: &mut WorldCore| {}),
        );
        r.expect("the in-memory link cannot fail");
    }

    /// Agent `i`'s inputs this tick: its sensed state, the shares delivered to it and the
    /// leader when it is pinned.
    pub fn inputs(&self, i: usize) -> (&StateMsg, &[ShareMsg], Option<&LeaderMsg>) {
        let (st, shares, leader) = self.ticker.inputs(i);
        // In memory nobody is lost: every agent is sensed every tick.
        let st = st.expect("every agent is sensed in-process");
        let leader = leader.filter(|_| self.link.nbhds[i].pinned(st.phase as usize));
        (st, shares, leader)
    }

    /// Finish the tick: own pilots run their flight software, external pilot `i` gives
    /// `action(i, pilot)` (`None`: no command this tick, as from a lost agent); the world
    /// accepts every command, `record` runs between commands and physics, then physics steps.
    pub fn advance(
        &mut self,
        mut action: impl FnMut(usize, &mut ExternalFlight) -> Option<CmdMsg>,
        record: impl FnMut(&mut WorldCore),
    ) {
        self.advance_into(&mut action, &mut Record(record));
    }

    fn advance_into(
        &mut self,
        action: &mut impl FnMut(usize, &mut ExternalFlight) -> Option<CmdMsg>,
        sink: &mut impl Sink,
    ) {
        // The external pilots act first: they and the own flight software share nothing, so
        // the order between them changes no command.
        for (i, p) in self.link.pilots.iter_mut().enumerate() {
            if let Pilot::External(e) = p {
                self.link.external[i] = action(i, e);
            }
        }
        let r = self.ticker.advance(&mut self.world, &mut self.link, sink);
        r.expect("the in-memory link cannot fail");
    }

    /// Agent `i`'s pilot.
    pub fn pilot(&self, i: usize) -> &Pilot {
        &self.link.pilots[i]
    }

    /// External pilot `i`, if agent `i` has one.
    pub fn external(&mut self, i: usize) -> Option<&mut ExternalFlight> {
        match self.link.pilots.get_mut(i) {
            Some(Pilot::External(e)) => Some(e),
            _ => None,
        }
    }

    /// One lockstep tick without outputs; `record` is called between commands and physics.
    pub fn tick(&mut self, record: impl FnMut(&mut WorldCore)) {
        self.step(&mut Record(record));
    }

    /// One lockstep tick into `sink` (a run folder's outputs, say).
    pub fn step(&mut self, sink: &mut impl Sink) {
        let r = self.ticker.observe(&mut self.world, &mut self.link, sink);
        r.expect("the in-memory link cannot fail");
        self.advance_into(&mut |_, _| None, sink);
    }
}

/// Run a scenario in-process, writing the same run folder as the distributed run.
pub fn run(scn: &Scenario, seed: u64, out: &Path, viz: &VizConfig) -> Result<bool, SkeinError> {
    let mut sim = InProc::new(scn, seed)?;
    let v = if viz.enabled {
        Some(Viz::new(viz, &sim.world)?)
    } else {
        None
    };
    let mut outputs = Outputs::create(out, &sim.world, v)?;
    let started = format!("inproc_started agents={}", scn.n_agents());
    outputs.event(0.0, wall_ms(), &started);
    while !sim.world.done() {
        sim.step(&mut outputs);
    }
    let pass = outputs.finish(&mut sim.world, &[])?;
    outputs.event(sim.world.t(), wall_ms(), "world_finished");
    outputs.flush();
    Ok(pass)
}
