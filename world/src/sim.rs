//! The world's simulation core: the body table, the assemblies that step it, the couplings
//! between bodies, the commands in force, wind, sensing and the clock. Both the world process
//! and the in-process runner drive it through the same calls, in the same order, so their
//! trajectories are bit-identical:
//!
//!   begin_tick(leader) → sense(i) for each agent → accept(i, cmd) … → end_tick()
//!
//! The core never branches on what a vehicle is: each body's assembly checks and takes its
//! commands, steps it and adds its observation block (`assembly/`); the body table holds every
//! row (`bodies.rs`); docks are welds (`coupling.rs`); construction is in `setup.rs`, sensing
//! in `observe.rs`.

use skein_core::math::{Vec3, Vec4, GRAVITY};
use skein_core::msg::{AgentSet, CmdMsg, LeaderMsg};
use skein_core::scenario::{LossPolicy, Scenario};

use crate::assembly::airship::AirshipBody;
use crate::assembly::cable_team::CableTeam;
use crate::assembly::free::FreeMultirotors;
use crate::assembly::{Assembly, GuestLoad, StepCtx};
use crate::bodies::{Bodies, BodyId, BodyView, Roles};
use crate::coupling::{Weld, GUEST_DRAG_AREA};
use crate::dynamics::{MrState, Multirotor};
use crate::sensing::{Sensor, SensorSuite};
use crate::wind::Wind;

pub use crate::coupling::Dock;
pub use crate::setup::initial_positions;

/// Liveness of an agent as the world sees it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AgentStatus {
    /// Not yet seen.
    Pending,
    Alive,
    Lost,
}

/// Why a command was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reject {
    NonFinite,
    OutOfRange,
    WrongTick,
    WrongAgent,
}

impl Reject {
    pub fn as_str(&self) -> &'static str {
        match self {
            Reject::NonFinite => "non_finite",
            Reject::OutOfRange => "out_of_range",
            Reject::WrongTick => "wrong_tick",
            Reject::WrongAgent => "wrong_agent",
        }
    }
}

/// Counters reported in the summary.
#[derive(Debug, Clone, Copy, Default)]
pub struct Counters {
    pub commands_rejected: u64,
    /// Commands on an agent's key that did not come from it (wrong id or key tag).
    pub commands_unauthenticated: u64,
    pub messages_dropped: u64,
    /// Ticks whose leader message had not arrived (the last one dead-reckoned).
    pub leader_silent: u64,
    pub late_commands: u64,
    /// Vehicles whose integrated state stopped being finite (frozen where they were).
    pub physics_diverged: u64,
}

/// A world event, timestamped with simulation time.
#[derive(Debug, Clone)]
pub struct Event {
    pub t: f64,
    pub text: String,
}

pub struct WorldCore {
    pub scn: Scenario,
    /// The multi-rotor model every F450 flies (aerodynamic disturbance, terrain, hover).
    pub model: Multirotor,
    pub(crate) wind: Box<dyn Wind>,
    /// Every body's row: agent `i` flies body `i`, payloads follow.
    pub(crate) bodies: Bodies,
    /// The assemblies that integrate the bodies; `assemblies[0]` holds the free multi-rotors.
    pub(crate) assemblies: Vec<Box<dyn Assembly>>,
    /// Per agent: the assembly that integrates its body.
    pub(crate) owner: Vec<usize>,
    /// Last flight-software report per agent (for metrics only).
    pub reports: Vec<skein_core::msg::Report>,
    /// Links the shares travel through (world route).
    pub links: crate::links::Links,
    pub(crate) sensors: Vec<Sensor>,
    /// On-board sensors per agent (`[sensing] model = "sensors"`, multi-rotors).
    pub(crate) suites: Vec<Option<SensorSuite>>,
    pub tick: u64,
    pub status: Vec<AgentStatus>,
    /// Commands received for the current tick.
    pub received: AgentSet,
    /// Agents whose command for the previous tick arrived.
    pub contributed: AgentSet,
    pub leader: Option<LeaderMsg>,
    pub(crate) last_leader: Option<LeaderMsg>,
    pub counters: Counters,
    /// Per vehicle: its physics diverged and it is held still.
    pub frozen: Vec<bool>,
    pub events: Vec<Event>,
    /// Sim times at which an agent that had been alive became alive again (a restart).
    pub rejoins: Vec<f64>,
    /// Per agent: it has been alive at some point of the run.
    pub(crate) joined_once: Vec<bool>,
    /// Offsets Δ_0i per phase, NED.
    pub(crate) offsets: Vec<Vec<Vec3>>,
    /// Docks: welds of a guest to a host while `active`.
    pub docks: Vec<Weld>,
    /// Per body: held by an active weld (reused every tick).
    pub(crate) held: Vec<bool>,
    /// Releases requested this tick, carried out at its end (a tick boundary).
    pub(crate) pending_release: Vec<usize>,
    /// Compute the cables' tensions after each step (for the metrics and the viewer). No
    /// vehicle senses them, so a batch, which writes neither, turns this off: a tenth of a
    /// coop4 tick, and the same trajectories.
    pub tensions: bool,
}

impl WorldCore {
    pub fn n(&self) -> usize {
        self.status.len()
    }
    pub fn t(&self) -> f64 {
        self.tick as f64 * self.scn.raw.time.control_dt
    }
    pub fn done(&self) -> bool {
        self.tick >= self.scn.ticks
    }

    // --- The body table and typed accessors --------------------------------------------

    /// Every body's row.
    pub fn bodies(&self) -> &Bodies {
        &self.bodies
    }
    /// Agent `i`'s body.
    pub fn body_of(&self, i: usize) -> BodyId {
        BodyId(i)
    }
    /// Agent `i`'s body's row.
    pub fn body(&self, i: usize) -> BodyView {
        self.bodies.view(BodyId(i))
    }
    /// Agent `i`'s body's roles.
    pub fn roles(&self, i: usize) -> Roles {
        self.bodies.roles(BodyId(i))
    }
    /// Agent `i`'s rotor speeds, rpm, if its body has rotors.
    pub fn rotor_rpm(&self, i: usize) -> Option<Vec4> {
        self.assemblies[self.owner[i]].rotor_rpm(i)
    }
    /// Agent `i`'s body in the multi-rotor model's state layout (rotor speeds zero when it
    /// has none).
    pub fn mr_state(&self, i: usize) -> MrState {
        let v = self.body(i);
        let mut x = MrState::zeros();
        x.fixed_rows_mut::<3>(0).copy_from(&v.pos);
        x.fixed_rows_mut::<3>(3).copy_from(&v.vel);
        let q = v.q.quaternion();
        x.fixed_rows_mut::<4>(6)
            .copy_from(&Vec4::new(q.w, q.i, q.j, q.k));
        x.fixed_rows_mut::<3>(10).copy_from(&v.omega);
        x.fixed_rows_mut::<4>(13)
            .copy_from(&self.rotor_rpm(i).unwrap_or_else(Vec4::zeros));
        x
    }
    /// The assemblies of type `A`.
    pub fn assemblies<A: Assembly>(&self) -> impl Iterator<Item = &A> {
        self.assemblies
            .iter()
            .filter_map(|a| a.as_any().downcast_ref::<A>())
    }
    fn assembly_mut<A: Assembly>(&mut self) -> Option<&mut A> {
        self.assemblies
            .iter_mut()
            .find_map(|a| a.as_any_mut().downcast_mut::<A>())
    }
    /// The airship, when one flies.
    pub fn airship(&self) -> Option<&AirshipBody> {
        self.assemblies::<AirshipBody>().next()
    }
    pub fn airship_mut(&mut self) -> Option<&mut AirshipBody> {
        self.assembly_mut::<AirshipBody>()
    }
    /// The cable teams, in the scenario's order.
    pub fn cable_teams(&self) -> impl Iterator<Item = &CableTeam> {
        self.assemblies::<CableTeam>()
    }
    /// Cable team `k`.
    pub fn cable_team(&self, k: usize) -> &CableTeam {
        self.cable_teams().nth(k).expect("a cable team")
    }
    pub fn n_cable_teams(&self) -> usize {
        self.cable_teams().count()
    }
    /// The team agent `i` flies in, and its cable index there.
    pub fn team_of(&self, i: usize) -> Option<(usize, usize)> {
        self.cable_teams()
            .enumerate()
            .find_map(|(k, t)| t.agents.iter().position(|&a| a == i).map(|c| (k, c)))
    }

    // --- Roles -------------------------------------------------------------------------

    /// Agent `i` flies the airship.
    pub fn is_airship(&self, i: usize) -> bool {
        self.roles(i).has(Roles::AIRSHIP)
    }
    /// The agents that are multi-rotors.
    pub fn multirotors(&self) -> impl Iterator<Item = usize> + '_ {
        (0..self.n()).filter(|&i| !self.is_airship(i))
    }
    /// The airship's agent index, if one flies.
    pub fn airship_index(&self) -> Option<usize> {
        (0..self.n()).find(|&i| self.is_airship(i))
    }
    /// Agent `i` counts in the formation metrics: its body has the formation role and is not
    /// docked now.
    pub fn in_formation(&self, i: usize) -> bool {
        self.roles(i).has(Roles::FORMATION) && !self.is_docked(i)
    }
    /// Agent `i` flies a suspended-payload law (a carrier, the LQ game): it follows the
    /// payload's trajectory, not a formation slot.
    pub fn flies_payload(&self, i: usize) -> bool {
        self.roles(i).has(Roles::PAYLOAD_LAW)
    }
    /// Some multi-rotor flies a formation (and the leader and the graph mean something).
    pub fn flies_formation(&self) -> bool {
        (0..self.n()).any(|i| self.in_formation(i) && !self.is_airship(i))
    }
    /// Some multi-rotor flies on the graph: in a formation, or a carrier hearing its team.
    pub fn flies_on_graph(&self) -> bool {
        self.flies_formation() || (0..self.n()).any(|i| self.flies_payload(i))
    }
    /// Agent `i` hangs on a cable of a team now (not released from it).
    pub fn on_cable(&self, i: usize) -> bool {
        self.cable_teams().any(|t| t.holds(i))
    }
    /// Agent `i` is a lumped open-loop vehicle (commands are thrust and moment).
    pub fn is_lumped(&self, i: usize) -> bool {
        self.scn.actuators[i] == skein_core::scenario::Actuator::Thrust
    }
    /// Agent `i` rides docked on a host.
    pub fn is_docked(&self, i: usize) -> bool {
        self.docks.iter().any(|d| d.active && d.guest == i)
    }

    // --- Events and liveness -----------------------------------------------------------

    pub(crate) fn event(&mut self, text: String) {
        let t = self.t();
        self.events.push(Event { t, text });
    }

    pub fn set_status(&mut self, i: usize, s: AgentStatus) {
        if self.status[i] == s {
            return;
        }
        let id = self.scn.topology.nodes[i].clone();
        match s {
            AgentStatus::Alive => {
                if std::mem::replace(&mut self.joined_once[i], true) {
                    let t = self.t();
                    self.rejoins.push(t);
                }
                self.event(format!("agent_joined {id}"))
            }
            AgentStatus::Lost => {
                self.event(format!("agent_lost {id}"));
                if self.scn.raw.world.on_agent_loss == LossPolicy::MotorsOff {
                    self.motors_off(i);
                }
            }
            AgentStatus::Pending => {}
        }
        self.status[i] = s;
    }

    /// Agent `i`'s actuators stop. A body its assembly lets go of (a carrier whose cable came
    /// off) becomes a free body, with the rotor speeds it had.
    fn motors_off(&mut self, i: usize) {
        let a = self.owner[i];
        let rpm = self.assemblies[a].rotor_rpm(i);
        for e in self.assemblies[a].motors_off(i) {
            self.event(e);
        }
        if a != 0 && !self.assemblies[a].integrates(i) {
            self.owner[i] = 0;
            if let Some(f) = self.assembly_mut::<FreeMultirotors>() {
                f.adopt(i, rpm.unwrap_or_else(Vec4::zeros));
            }
        }
    }

    /// Start tick `self.tick` with the leader's state for it (None if the leader is silent).
    pub fn begin_tick(&mut self, leader: Option<LeaderMsg>) {
        if leader.is_some() {
            self.last_leader = leader;
        }
        self.leader = leader;
        self.received = AgentSet::default();
    }

    /// Leader state in force (the last one heard).
    pub fn leader_state(&self) -> Option<&LeaderMsg> {
        self.last_leader.as_ref()
    }

    /// Current phase index.
    pub fn phase(&self) -> usize {
        self.last_leader
            .map_or(0, |l| l.phase as usize)
            .min(self.offsets.len() - 1)
    }

    /// Desired NED position of agent `i` now: x0 + Δ_0i.
    /// While the leader is silent its last state is dead-reckoned, as the pinned agents do.
    pub fn reference(&self, i: usize) -> Option<Vec3> {
        let l = self.last_leader?;
        let x0 = Vec3::from(l.pos) + Vec3::from(l.vel) * (self.t() - l.t);
        Some(x0 + self.offsets[self.phase()][i])
    }

    // --- Commands ----------------------------------------------------------------------

    /// Validate and apply agent `i`'s command for the current tick. A rejected command
    /// leaves the previous one in force and is counted and logged.
    pub fn accept(&mut self, i: usize, cmd: &CmdMsg) -> Result<(), Reject> {
        let r = self.check(i, cmd);
        // A contributing agent's share goes on its links, unless it is not finite.
        let s = &cmd.share;
        let share_ok = s.agent as usize == i
            && s.tick == self.tick
            && s.pos.iter().chain(&s.vel).all(|x| x.is_finite());
        if share_ok
            && !self.is_docked(i)
            && !matches!(r, Err(Reject::WrongAgent) | Err(Reject::WrongTick))
        {
            self.links.offer(i, cmd.share);
        }
        match r {
            Ok(()) => {
                self.assemblies[self.owner[i]].command(i, &cmd.act);
                self.reports[i] = cmd.report;
                self.received.insert(i);
                if let skein_core::msg::Request::Release(g) = cmd.request {
                    self.request_release(i, g as usize);
                }
            }
            Err(Reject::WrongTick) => self.counters.late_commands += 1,
            Err(why) => {
                // The agent did run this tick; its share is out even though the command is bad.
                if why != Reject::WrongAgent {
                    self.received.insert(i);
                }
                self.counters.commands_rejected += 1;
                let id = self.scn.topology.nodes.get(i).cloned().unwrap_or_default();
                self.event(format!("command_rejected {id} {}", why.as_str()));
            }
        }
        r
    }

    fn check(&self, i: usize, cmd: &CmdMsg) -> Result<(), Reject> {
        if i >= self.n() || cmd.agent as usize != i {
            return Err(Reject::WrongAgent);
        }
        if cmd.tick != self.tick {
            return Err(Reject::WrongTick);
        }
        if !cmd.act.values().iter().all(|x| x.is_finite()) {
            return Err(Reject::NonFinite);
        }
        self.assemblies[self.owner[i]].check(i, &cmd.act)
    }

    /// Only the host may release its own guest; the release waits for the tick's end.
    fn request_release(&mut self, host: usize, g: usize) {
        if self
            .docks
            .iter()
            .any(|d| d.active && d.guest == g && d.host == host)
        {
            if !self.pending_release.contains(&g) {
                self.pending_release.push(g);
            }
        } else {
            let id = self.scn.topology.nodes[host].clone();
            self.event(format!("request_rejected {id} release {g}"));
        }
    }

    // --- The step ----------------------------------------------------------------------

    /// Close the tick: agents that sent nothing keep their previous command (a lost agent
    /// follows `on_agent_loss`), then every assembly integrates one control tick of physics,
    /// and the welds put their guests back on their hosts.
    pub fn end_tick(&mut self) {
        self.contributed = self.received;
        // A docked vehicle shares nothing: neighbours neither hear nor wait for it.
        for d in self.docks.iter().filter(|d| d.active) {
            self.contributed.remove(d.guest);
        }
        // Releases asked for with this tick's commands take effect now, at its start.
        for g in std::mem::take(&mut self.pending_release) {
            self.release(g);
        }
        self.held.iter_mut().for_each(|h| *h = false);
        for d in self.docks.iter().filter(|d| d.active) {
            self.held[d.guest] = true;
        }
        let mut ctx = StepCtx {
            t0: self.t(),
            h: self.scn.raw.time.physics_dt,
            substeps: self.scn.substeps,
            wind: &*self.wind,
            held: &self.held,
            frozen: &mut self.frozen,
            diverged: Vec::new(),
            events: Vec::new(),
            outputs: self.tensions,
        };
        for a in &mut self.assemblies {
            a.step(&mut ctx, &mut self.bodies);
        }
        let (diverged, events) = (ctx.diverged, ctx.events);
        for i in diverged {
            // NaNs never reach the next step or the outputs: the vehicle stays where it was
            // last finite, at rest, and is reported once.
            self.counters.physics_diverged += 1;
            let id = self.scn.topology.nodes[i].clone();
            self.event(format!("physics_diverged {id}"));
        }
        for e in events {
            self.event(e);
        }
        self.tick += 1;
        self.hold_guests();
    }

    // --- Welds -------------------------------------------------------------------------

    /// The hosts carry their active guests' mass.
    pub(crate) fn load_hosts(&mut self) {
        let j = skein_core::math::Mat3::from_fn(|r, c| self.scn.vehicle.inertia[r][c]);
        let hosts: Vec<usize> = self.docks.iter().map(|d| d.host).collect();
        for h in hosts {
            let guests: Vec<GuestLoad> = self
                .docks
                .iter()
                .filter(|d| d.active && d.host == h)
                .map(|d| GuestLoad {
                    mass: self.scn.vehicle.mass,
                    inertia: j,
                    r: d.r,
                    drag_area: GUEST_DRAG_AREA,
                })
                .collect();
            let a = self.owner[h];
            let carried = self.assemblies[a].carry(BodyId(h), &guests);
            debug_assert!(carried, "the scenario's checks allow only hosts that carry");
        }
    }

    /// Put every docked guest where its weld holds it.
    pub(crate) fn hold_guests(&mut self) {
        for d in self.docks.iter().filter(|d| d.active) {
            d.hold(&mut self.bodies);
        }
    }

    /// Release `guest` from its dock now: it becomes a free body with the host's velocity at
    /// the attachment point (it already has it: guests are re-attached every tick), and the
    /// host's mass properties are rebuilt. Linear momentum is conserved. `false` when it is
    /// not docked.
    pub fn release(&mut self, guest: usize) -> bool {
        let Some(k) = self.docks.iter().position(|d| d.active && d.guest == guest) else {
            return false;
        };
        self.hold_guests();
        self.docks[k].active = false;
        let _ = self.assemblies[self.owner[guest]].motors_off(guest);
        self.load_hosts();
        let (g, h) = (
            self.scn.topology.nodes[guest].clone(),
            self.scn.topology.nodes[self.docks[k].host].clone(),
        );
        self.event(format!("released {g} from {h}"));
        true
    }

    /// Total linear momentum of the free bodies, kg m/s (a docked guest is part of its host's
    /// mass; the air the airship carries along is not counted).
    pub fn linear_momentum(&self) -> Vec3 {
        let t = self.t();
        (0..self.n())
            .filter(|&i| !self.is_docked(i))
            .map(|i| self.assemblies[self.owner[i]].momentum(i, &self.bodies, t, &*self.wind))
            .sum()
    }

    // --- Wind and the model ------------------------------------------------------------

    /// True aerodynamic disturbance acceleration of agent `i` (NED, m/s²).
    pub fn aero_disturbance(&self, i: usize) -> Vec3 {
        self.model
            .aero_disturbance(&self.mr_state(i), &self.wind_at(i))
    }

    /// Wind at agent `i`.
    pub fn wind_at(&self, i: usize) -> Vec3 {
        self.wind.velocity(self.t(), &self.bodies.pos[i])
    }

    /// Hover rotor speed, rpm.
    pub fn hover_rpm(&self) -> f64 {
        (self.model.p.mass * GRAVITY / 4.0 / self.model.p.k_f).sqrt()
    }
}

#[cfg(test)]
#[path = "sim_tests.rs"]
mod tests;
