//! In-process runner: world, leader and every agent's flight software in one process, with
//! no zenoh, calling the same code in the same order as the distributed lockstep run.

use std::path::Path;

use anyhow::Result;
use skein_agent::flight::external::ExternalFlight;
use skein_agent::guidance::consensus::Neighbourhood;
use skein_agent::Flight;
use skein_core::msg::{CmdMsg, ShareMsg, StateMsg};
use skein_core::scenario::Scenario;
use skein_leader::LeaderCore;
use skein_world::outputs::Outputs;
use skein_world::sim::AgentStatus;
use skein_world::viz::{Viz, VizConfig};
use skein_world::WorldCore;

/// Who flies agent `i`: its own flight software, or an external policy (Python) whose
/// actions go through the vehicle's own control stack.
pub enum Pilot {
    Own(Box<dyn Flight>),
    External(Box<ExternalFlight>),
}

/// Everything one in-process run needs; reusable buffers so a tick allocates nothing.
///
/// A tick is [`InProc::observe`] (leader, sensing, the links' deliveries) then
/// [`InProc::advance`] (every agent's command, then physics); [`InProc::tick`] is both with no
/// external pilot. Every agent sees its inputs before any command is accepted, as in the
/// distributed lockstep run, so the split changes nothing.
pub struct InProc {
    pub world: WorldCore,
    leader: LeaderCore,
    /// Each agent's pilot, whatever its kind, and who it hears.
    pilots: Vec<Pilot>,
    nbhds: Vec<Neighbourhood>,
    states: Vec<StateMsg>,
    /// The shares each agent's links delivered this tick.
    delivered: Vec<Vec<ShareMsg>>,
    cmds: Vec<CmdMsg>,
    lm: Option<skein_core::msg::LeaderMsg>,
}

impl InProc {
    pub fn new(scn: &Scenario, seed: u64) -> Result<Self> {
        Self::with_pilots(scn, seed, |i| {
            Ok(Pilot::Own(skein_agent::flight::build(scn, i)?))
        })
    }

    /// A run whose agent `i` is flown by `pilot(i)`.
    pub fn with_pilots(
        scn: &Scenario,
        seed: u64,
        mut pilot: impl FnMut(usize) -> Result<Pilot>,
    ) -> Result<Self> {
        let n = scn.n_agents();
        let mut world = WorldCore::new(scn.clone(), seed);
        for i in 0..n {
            world.set_status(i, AgentStatus::Alive);
        }
        Ok(Self {
            world,
            leader: LeaderCore::new(scn),
            pilots: (0..n).map(&mut pilot).collect::<Result<_>>()?,
            nbhds: (0..n).map(|i| Neighbourhood::new(scn, i)).collect(),
            states: Vec::with_capacity(n),
            delivered: (0..n).map(|_| Vec::with_capacity(n)).collect(),
            cmds: Vec::with_capacity(n),
            lm: None,
        })
    }

    /// Start a tick: the leader's sample, every agent's sensed state and the shares its
    /// links deliver. External pilots observe their state here.
    pub fn observe(&mut self) {
        let w = &mut self.world;
        let lm = self.leader.sample(w.tick);
        self.lm = Some(lm);
        w.begin_tick(Some(lm));
        self.states.clear();
        for i in 0..w.n() {
            self.states.push(w.sense(i));
        }
        // The same links the world relays shares through (loss and delay included).
        for (i, d) in self.delivered.iter_mut().enumerate() {
            d.clear();
            w.deliver(i, d);
        }
        for (p, st) in self.pilots.iter_mut().zip(&self.states) {
            if let Pilot::External(e) = p {
                e.observe(st);
            }
        }
    }

    /// Agent `i`'s inputs this tick: its sensed state, the shares delivered to it and the
    /// leader when it is pinned.
    pub fn inputs(
        &self,
        i: usize,
    ) -> (&StateMsg, &[ShareMsg], Option<&skein_core::msg::LeaderMsg>) {
        let st = &self.states[i];
        let leader = self
            .lm
            .as_ref()
            .filter(|_| self.nbhds[i].pinned(st.phase as usize));
        (st, &self.delivered[i], leader)
    }

    /// Finish the tick: own pilots run their flight software, external pilot `i` gives
    /// `action(i, pilot)` (`None`: no command this tick, as from a lost agent); the world accepts every command, `record` runs between commands and
    /// physics, then physics steps.
    pub fn advance(
        &mut self,
        mut action: impl FnMut(usize, &mut ExternalFlight) -> Option<CmdMsg>,
        mut record: impl FnMut(&mut WorldCore),
    ) {
        let w = &mut self.world;
        self.cmds.clear();
        for (i, p) in self.pilots.iter_mut().enumerate() {
            let cmd = match p {
                Pilot::Own(a) => {
                    let st = &self.states[i];
                    let leader = self
                        .lm
                        .as_ref()
                        .filter(|_| self.nbhds[i].pinned(st.phase as usize));
                    Some(a.update(st, &self.delivered[i], leader).0)
                }
                Pilot::External(e) => action(i, e),
            };
            if let Some(c) = cmd {
                self.cmds.push(c);
            }
        }
        for c in &self.cmds {
            let _ = w.accept(c.agent as usize, c);
        }
        record(w);
        w.end_tick();
    }

    /// Agent `i`'s pilot.
    pub fn pilot(&self, i: usize) -> &Pilot {
        &self.pilots[i]
    }

    /// External pilot `i`, if agent `i` has one.
    pub fn external(&mut self, i: usize) -> Option<&mut ExternalFlight> {
        match self.pilots.get_mut(i) {
            Some(Pilot::External(e)) => Some(e),
            _ => None,
        }
    }

    /// One lockstep tick without outputs; `record` is called between commands and physics.
    pub fn tick(&mut self, record: impl FnMut(&mut WorldCore)) {
        self.observe();
        self.advance(|_, _| None, record);
    }
}

/// Run a scenario in-process, writing the same run folder as the distributed run.
pub fn run(scn: &Scenario, seed: u64, out: &Path, viz: &VizConfig) -> Result<bool> {
    let mut sim = InProc::new(scn, seed)?;
    let v = if viz.enabled {
        Some(Viz::new(viz, &sim.world)?)
    } else {
        None
    };
    let mut outputs = Outputs::create(out, &sim.world, v)?;
    outputs
        .events
        .write(0.0, &format!("inproc_started agents={}", scn.n_agents()));
    while !sim.world.done() {
        sim.tick(|w| outputs.record(w));
    }
    let pass = outputs.finish(&mut sim.world, &[])?;
    outputs.events.write(sim.world.t(), "world_finished");
    outputs.flush();
    Ok(pass)
}
