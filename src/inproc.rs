//! In-process runner: world, leader and every agent's flight software in one process, with
//! no zenoh, calling the same code in the same order as the distributed lockstep run.

use std::path::Path;

use anyhow::Result;
use skein_agent::guidance::consensus::Neighbourhood;
use skein_agent::Flight;
use skein_core::msg::{CmdMsg, ShareMsg, StateMsg};
use skein_core::scenario::Scenario;
use skein_leader::LeaderCore;
use skein_world::outputs::Outputs;
use skein_world::sim::AgentStatus;
use skein_world::viz::{Viz, VizConfig};
use skein_world::WorldCore;

/// Everything one in-process run needs; reusable buffers so a tick allocates nothing.
pub struct InProc {
    pub world: WorldCore,
    leader: LeaderCore,
    /// Each agent's flight software, whatever its kind, and who it hears.
    agents: Vec<Box<dyn Flight>>,
    nbhds: Vec<Neighbourhood>,
    states: Vec<StateMsg>,
    shares: Vec<ShareMsg>,
    cmds: Vec<CmdMsg>,
}

impl InProc {
    pub fn new(scn: &Scenario, seed: u64) -> Result<Self> {
        let n = scn.n_agents();
        let mut world = WorldCore::new(scn.clone(), seed);
        for i in 0..n {
            world.set_status(i, AgentStatus::Alive);
        }
        Ok(Self {
            world,
            leader: LeaderCore::new(scn),
            agents: (0..n)
                .map(|i| skein_agent::flight::build(scn, i))
                .collect::<Result<_, _>>()?,
            nbhds: (0..n).map(|i| Neighbourhood::new(scn, i)).collect(),
            states: Vec::with_capacity(n),
            shares: Vec::with_capacity(n),
            cmds: Vec::with_capacity(n),
        })
    }

    /// One lockstep tick without outputs; `record` is called between commands and physics.
    pub fn tick(&mut self, mut record: impl FnMut(&mut WorldCore)) {
        let w = &mut self.world;
        let lm = self.leader.sample(w.tick);
        w.begin_tick(Some(lm));
        self.states.clear();
        for i in 0..w.n() {
            self.states.push(w.sense(i));
        }
        self.cmds.clear();
        for (i, a) in self.agents.iter_mut().enumerate() {
            let st = &self.states[i];
            let leader = self.nbhds[i].pinned(st.phase as usize).then_some(&lm);
            // The same links the world relays shares through (loss and delay included).
            self.shares.clear();
            w.deliver(i, &mut self.shares);
            let (cmd, _) = a.update(st, &self.shares, leader);
            self.cmds.push(cmd);
        }
        for (i, c) in self.cmds.iter().enumerate() {
            let _ = w.accept(i, c);
        }
        record(w);
        w.end_tick();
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
