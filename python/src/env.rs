//! The environment core, free of Python: one in-process world ([`skein::inproc::InProc`],
//! the runner `skein run --inproc` uses) whose chosen agents are flown by external actions
//! and observe only what their flight software would receive.
//!
//! Observation of agent i at tick k, flat, f64 (phase p is the mission phase in force):
//! - own sensed state (or on on-board sensors its own estimate): pos 3, vel 3 (NED), quat 4
//!   (w x y z, body→NED), body rates 3, rangefinder height above terrain 1;
//! - its own formation offset Δ_0i(p), 3 — a mission parameter it knows, not a measurement;
//! - per in-neighbour j of any phase (sorted by index): a_ij(p) (0 when j is not its neighbour
//!   in p), heard (1 when the links delivered share(k−1) this tick, else 0 and zeros), pos 3,
//!   vel 3, Δ_0j(p) 3;
//! - if pinned in any phase: g_i(p), heard, leader pos 3, vel 3, acc 3.

use skein::inproc::{InProc, Pilot};
use skein_agent::flight::external::{ActionKind, ExternalFlight};
use skein_agent::guidance::consensus::Neighbourhood;
use skein_core::math::Vec3;
use skein_core::msg::CmdMsg;
use skein_core::scenario::{Scenario, VehicleKind};
use skein_world::dynamics::multirotor::Multirotor;
use skein_world::metrics::safety::Safety;

/// Own block: pos, vel, quat, rates, agl, offset.
const OWN: usize = 17;
/// Per in-neighbour: a_ij, heard, pos, vel, offset.
const NBR: usize = 11;
/// Leader block: g_i, heard, pos, vel, acc.
const LEAD: usize = 11;

/// Why an agent's episode ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum End {
    /// Its physics diverged, or it flipped past 90° of tilt.
    Crash,
    /// Another multi-rotor's centre came within two arm lengths (the rotor hubs overlap).
    Collision,
    /// It touched the terrain after being airborne (the metrics' rule).
    Terrain,
}

impl End {
    pub fn as_str(self) -> &'static str {
        match self {
            End::Crash => "crash",
            End::Collision => "collision",
            End::Terrain => "terrain",
        }
    }
}

struct Layout {
    nbhd: Neighbourhood,
    /// In-neighbours of any phase, sorted.
    nbrs: Vec<usize>,
    pinned: bool,
}

pub struct Env {
    pub scn: Scenario,
    pub kind: ActionKind,
    /// Agents flown by actions, in the order actions and observations are given.
    pub controlled: Vec<usize>,
    sim: InProc,
    safety: Safety,
    layouts: Vec<Layout>,
    /// Formation offsets Δ_0i per phase.
    offsets: Vec<Vec<Vec3>>,
    pub ended: Vec<Option<End>>,
    pub seed: u64,
    collide: f64,
    events: Vec<(f64, String)>,
}

#[derive(Debug)]
pub struct EnvError(pub String);

impl std::fmt::Display for EnvError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

fn err(e: impl std::fmt::Display) -> EnvError {
    EnvError(e.to_string())
}

impl Env {
    /// `controlled`: the agents flown by actions (node ids); `None` for every agent.
    pub fn new(
        scn: Scenario,
        kind: ActionKind,
        controlled: Option<&[String]>,
        seed: u64,
    ) -> Result<Self, EnvError> {
        let controlled = match controlled {
            None => (0..scn.n_agents()).collect(),
            Some(ids) => ids
                .iter()
                .map(|id| {
                    scn.topology.index_of(id).ok_or_else(|| {
                        EnvError(format!(
                            "{id:?} is not a node of {}",
                            scn.topology.file.display()
                        ))
                    })
                })
                .collect::<Result<Vec<_>, _>>()?,
        };
        let layouts = (0..scn.n_agents())
            .map(|i| {
                let nbhd = Neighbourhood::new(&scn, i);
                Layout {
                    nbrs: nbhd.all_in_neighbours(),
                    pinned: nbhd.ever_pinned(),
                    nbhd,
                }
            })
            .collect();
        let offsets = (0..scn.phases.len()).map(|k| scn.offsets_ned(k)).collect();
        let sim = Self::build(&scn, kind, &controlled, seed)?;
        let safety = Safety::new(&sim.world);
        let collide = 2.0 * scn.vehicle.arm_length;
        let mut env = Self {
            ended: vec![None; scn.n_agents()],
            scn,
            kind,
            controlled,
            sim,
            safety,
            layouts,
            offsets,
            seed,
            collide,
            events: Vec::new(),
        };
        env.sim.observe();
        Ok(env)
    }

    fn build(
        scn: &Scenario,
        kind: ActionKind,
        controlled: &[usize],
        seed: u64,
    ) -> Result<InProc, EnvError> {
        InProc::with_pilots(scn, seed, |i| {
            Ok(if controlled.contains(&i) {
                Pilot::External(Box::new(ExternalFlight::new(scn, i, kind)?))
            } else {
                Pilot::Own(skein_agent::flight::build(scn, i)?)
            })
        })
        .map_err(err)
    }

    /// Start over with `seed`: the same seed gives the same episode, bit for bit.
    pub fn reset(&mut self, seed: u64) -> Result<(), EnvError> {
        self.sim = Self::build(&self.scn, self.kind, &self.controlled, seed)?;
        self.safety = Safety::new(&self.sim.world);
        self.ended.iter_mut().for_each(|e| *e = None);
        self.seed = seed;
        self.sim.observe();
        Ok(())
    }

    pub fn n(&self) -> usize {
        self.scn.n_agents()
    }

    pub fn t(&self) -> f64 {
        self.sim.world.t()
    }

    /// The scenario's duration is reached.
    pub fn truncated(&self) -> bool {
        self.sim.world.done()
    }

    pub fn obs_dim(&self, i: usize) -> usize {
        let l = &self.layouts[i];
        OWN + NBR * l.nbrs.len() + if l.pinned { LEAD } else { 0 }
    }

    pub fn act_bounds(&mut self, i: usize) -> (Vec<f64>, Vec<f64>) {
        let e = self.sim.external(i).expect("a controlled agent");
        let (l, h) = e.bounds();
        (l.to_vec(), h.to_vec())
    }

    /// Agent `i`'s observation this tick into `out` (length [`Self::obs_dim`]).
    pub fn observe(&mut self, i: usize, out: &mut [f64]) {
        out.fill(0.0);
        let (st, shares, leader) = self.sim.inputs(i);
        let phase = (st.phase as usize).min(self.offsets.len() - 1);
        // An externally flown agent observes its own navigation state (its estimate on
        // on-board sensors); the shares and leader are as delivered.
        let nav = match self.sim.pilot(i) {
            Pilot::External(e) => e.nav().unwrap_or(st),
            Pilot::Own(_) => st,
        };
        let s = &nav.sensed;
        out[0..3].copy_from_slice(&s.pos);
        out[3..6].copy_from_slice(&s.vel);
        out[6..10].copy_from_slice(&s.quat);
        out[10..13].copy_from_slice(&s.omega);
        out[13] = nav.agl;
        let offs = &self.offsets[phase];
        out[14..17].copy_from_slice(offs[i].as_slice());
        let l = &self.layouts[i];
        let mut k = OWN;
        for &j in &l.nbrs {
            let a = l
                .nbhd
                .in_neighbours(phase)
                .iter()
                .find(|(m, _)| *m == j)
                .map_or(0.0, |(_, a)| *a);
            out[k] = a;
            if let Some(sh) = shares.iter().find(|m| m.agent as usize == j) {
                out[k + 1] = 1.0;
                out[k + 2..k + 5].copy_from_slice(&sh.pos);
                out[k + 5..k + 8].copy_from_slice(&sh.vel);
            }
            out[k + 8..k + 11].copy_from_slice(offs[j].as_slice());
            k += NBR;
        }
        if l.pinned {
            out[k] = l.nbhd.pin(phase);
            if let Some(lm) = leader {
                out[k + 1] = 1.0;
                out[k + 2..k + 5].copy_from_slice(&lm.pos);
                out[k + 5..k + 8].copy_from_slice(&lm.vel);
                out[k + 8..k + 11].copy_from_slice(&lm.acc);
            }
        }
    }

    /// One tick: `actions[c]` for controlled agent `controlled[c]` (an ended agent's is
    /// ignored: its actuators are off), the rest fly their own flight software; then the next
    /// tick's inputs. Every action is checked before anything moves.
    pub fn step(&mut self, actions: &[&[f64]]) -> Result<(), EnvError> {
        if actions.len() != self.controlled.len() {
            return Err(EnvError(format!(
                "{} actions for {} controlled agents",
                actions.len(),
                self.controlled.len()
            )));
        }
        for (c, a) in actions.iter().enumerate() {
            let i = self.controlled[c];
            let dim = self.sim.external(i).map_or(0, |e| e.action_dim());
            if self.ended[i].is_none() {
                if a.len() != dim {
                    return Err(EnvError(format!(
                        "{}: action has {} values, expected {dim}",
                        self.scn.topology.nodes[i],
                        a.len()
                    )));
                }
                if let Some(k) = a.iter().position(|v| !v.is_finite()) {
                    return Err(EnvError(format!(
                        "{}: action[{k}] is {} (non-finite actions never reach the world)",
                        self.scn.topology.nodes[i], a[k]
                    )));
                }
            }
        }
        let mut failure = None;
        let controlled = &self.controlled;
        let ended = &self.ended;
        let safety = &mut self.safety;
        let events = &mut self.events;
        self.sim.advance(
            |i, e| {
                let c = controlled.iter().position(|&m| m == i)?;
                let r: Result<(CmdMsg, _), _> = if ended[i].is_some() {
                    e.cut()
                } else {
                    e.act(actions[c])
                };
                match r {
                    Ok((cmd, _)) => Some(cmd),
                    Err(x) => {
                        failure = Some(x.to_string());
                        None
                    }
                }
            },
            |w| safety.record(w, None, events),
        );
        events.clear();
        if let Some(f) = failure {
            return Err(EnvError(f));
        }
        self.judge();
        self.sim.observe();
        Ok(())
    }

    /// Mark the agents whose episode ended this tick.
    fn judge(&mut self) {
        let w = &self.sim.world;
        let n = w.n();
        let pos = |j: usize| w.body(j).pos;
        for i in 0..n {
            if self.ended[i].is_some() {
                continue;
            }
            let v = Multirotor::view(&w.mr_state(i));
            let b3 = v.q * Vec3::z();
            let end = if w.frozen[i] || !v.pos.iter().all(|x| x.is_finite()) || b3.z < 0.0 {
                Some(End::Crash)
            } else if self.safety.struck(i) {
                Some(End::Terrain)
            } else if w.scn.kinds[i] != VehicleKind::Airship
                && !w.is_docked(i)
                && (0..n).any(|j| {
                    j != i
                        && w.scn.kinds[j] != VehicleKind::Airship
                        && !w.is_docked(j)
                        && (pos(j) - v.pos).norm_squared() < self.collide * self.collide
                })
            {
                Some(End::Collision)
            } else {
                None
            };
            self.ended[i] = end;
        }
    }

    /// The default formation-tracking reward of agent `i` for the tick just flown: minus its
    /// distance (m) from its slot x0 + Δ_0i, from the world's truth; 0 before the leader is
    /// heard or for a vehicle not in the formation.
    pub fn reward(&self, i: usize) -> f64 {
        let w = &self.sim.world;
        if !w.in_formation(i) {
            return 0.0;
        }
        match w.reference(i) {
            Some(r) => -(Multirotor::view(&w.mr_state(i)).pos - r).norm(),
            None => 0.0,
        }
    }

    /// Length of [`Self::state`].
    pub fn state_dim(&self) -> usize {
        13 * self.n() + 10
    }

    /// The global truth, for centralised training: per vehicle pos, vel, quat, rates (13),
    /// then the leader's pos, vel, acc (9) and the time.
    pub fn state(&self, out: &mut [f64]) {
        let w = &self.sim.world;
        for i in 0..w.n() {
            let v = Multirotor::view(&w.mr_state(i));
            let o = &mut out[13 * i..13 * i + 13];
            o[0..3].copy_from_slice(v.pos.as_slice());
            o[3..6].copy_from_slice(v.vel.as_slice());
            let q = v.q.quaternion();
            o[6..10].copy_from_slice(&[q.w, q.i, q.j, q.k]);
            o[10..13].copy_from_slice(v.omega.as_slice());
        }
        let k = 13 * w.n();
        match w.leader_state() {
            Some(l) => {
                out[k..k + 3].copy_from_slice(&l.pos);
                out[k + 3..k + 6].copy_from_slice(&l.vel);
                out[k + 6..k + 9].copy_from_slice(&l.acc);
            }
            None => out[k..k + 9].fill(0.0),
        }
        out[k + 9] = w.t();
    }
}
