//! The world's simulation core: every vehicle's true state, the applied commands, wind,
//! sensing and the clock. Both the world process and the in-process runner drive it through
//! the same calls, in the same order, so their trajectories are bit-identical:
//!
//!   begin_tick(leader) → sense(i) for each agent → accept(i, cmd) … → end_tick()

use skein_core::math::{Vec3, GRAVITY};
use skein_core::msg::{Actuation, AgentSet, CmdMsg, LeaderMsg, StateMsg, WIRE_VERSION};
use skein_core::scenario::{LossPolicy, Scenario};

use crate::airship::{AsInput, AsState};
use crate::dynamics::{MrInput, MrState, Multirotor};
use crate::integrators::rk4_step;
use crate::sensing::Sensor;
use crate::wind::{Steady, Wind};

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
    pub messages_dropped: u64,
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
    pub model: Multirotor,
    wind: Box<dyn Wind>,
    pub bodies: Vec<MrState>,
    /// Rotor command in force per agent, rpm.
    pub applied: Vec<[f64; 4]>,
    /// Last flight-software report per agent (for metrics only).
    pub reports: Vec<skein_core::msg::Report>,
    /// Links the shares travel through (world route).
    pub links: crate::links::Links,
    sensors: Vec<Sensor>,
    pub tick: u64,
    pub status: Vec<AgentStatus>,
    /// Commands received for the current tick.
    pub received: AgentSet,
    /// Agents whose command for the previous tick arrived.
    pub contributed: AgentSet,
    pub leader: Option<LeaderMsg>,
    last_leader: Option<LeaderMsg>,
    pub counters: Counters,
    /// Per vehicle: its physics diverged and it is held still.
    pub frozen: Vec<bool>,
    pub events: Vec<Event>,
    /// Offsets Δ_0i per phase, NED.
    offsets: Vec<Vec<Vec3>>,
    /// Airship bodies when `vehicle.kind = "airship"` (then `bodies` mirrors their rigid state
    /// for the shared outputs and viewer).
    pub airship: Option<AirshipFleet>,
}

/// The airship model and, per agent, its state and command in force.
pub struct AirshipFleet {
    pub model: crate::airship::Airship,
    pub states: Vec<AsState>,
    pub cmds: Vec<[f64; 12]>,
    /// Guidance mode and leg each agent reported with its command.
    pub modes: Vec<(u8, u8)>,
}

/// Copy an airship's rigid state into the multi-rotor layout (rotor speeds zero).
fn mirror(x: &AsState, wind: &Vec3) -> MrState {
    let v = crate::airship::Airship::view(x);
    let vel = crate::airship::Airship::inertial_velocity(&v, wind);
    let mut m = MrState::zeros();
    m.fixed_rows_mut::<3>(0).copy_from(&v.pos);
    m.fixed_rows_mut::<3>(3).copy_from(&vel);
    m.fixed_rows_mut::<4>(6).copy_from(&x.fixed_rows::<4>(3));
    m.fixed_rows_mut::<3>(10).copy_from(&v.omega);
    m
}

impl WorldCore {
    pub fn new(scn: Scenario, seed: u64) -> Self {
        let model = Multirotor::new(scn.vehicle, scn.raw.world.ground);
        let yaw = scn.raw.initial.yaw_deg.to_radians();
        let bodies = scn
            .initial_positions()
            .iter()
            .map(|p| model.rest_state(*p, yaw))
            .collect();
        let n = scn.n_agents();
        let sensors = (0..n)
            .map(|i| Sensor::new(seed, i, scn.raw.noise.clone()))
            .collect();
        let w = scn.raw.wind.velocity;
        let offsets = (0..scn.phases.len()).map(|k| scn.offsets_ned(k)).collect();
        let wind = Vec3::new(w[0], w[1], w[2]);
        let airship =
            (scn.raw.vehicle.kind == skein_core::scenario::VehicleKind::Airship).then(|| {
                // The world's truth: the scenario's `[airship.model]` (validated to build).
                let spec = scn
                    .raw
                    .airship
                    .as_ref()
                    .map(|a| a.model)
                    .unwrap_or_default();
                let params = crate::airship::AirshipParams::from_spec(&spec);
                let model = crate::airship::Airship::new(params, scn.raw.world.ground)
                    .expect("airship parameters validated when the scenario was loaded");
                let states: Vec<AsState> = scn
                    .initial_positions()
                    .iter()
                    .map(|p| model.rest_state(*p, yaw))
                    .collect();
                AirshipFleet {
                    model,
                    states,
                    cmds: vec![[0.0; 12]; n],
                    modes: vec![(0, 0); n],
                }
            });
        let bodies = match &airship {
            Some(a) => a.states.iter().map(|x| mirror(x, &wind)).collect(),
            None => bodies,
        };
        Self {
            airship,
            model,
            wind: Box::new(Steady(Vec3::new(w[0], w[1], w[2]))),
            bodies,
            applied: vec![[0.0; 4]; n],
            reports: vec![Default::default(); n],
            links: crate::links::Links::new(&scn, seed),
            sensors,
            tick: 0,
            status: vec![AgentStatus::Pending; n],
            received: AgentSet::default(),
            contributed: AgentSet::default(),
            leader: None,
            last_leader: None,
            counters: Counters::default(),
            frozen: vec![false; n],
            events: Vec::new(),
            offsets,
            scn,
        }
    }

    pub fn n(&self) -> usize {
        self.bodies.len()
    }
    pub fn t(&self) -> f64 {
        self.tick as f64 * self.scn.raw.time.control_dt
    }
    pub fn done(&self) -> bool {
        self.tick >= self.scn.ticks
    }

    fn event(&mut self, text: String) {
        let t = self.t();
        self.events.push(Event { t, text });
    }

    pub fn set_status(&mut self, i: usize, s: AgentStatus) {
        if self.status[i] == s {
            return;
        }
        let id = self.scn.topology.nodes[i].clone();
        match s {
            AgentStatus::Alive => self.event(format!("agent_joined {id}")),
            AgentStatus::Lost => {
                self.event(format!("agent_lost {id}"));
                if self.scn.raw.world.on_agent_loss == LossPolicy::MotorsOff {
                    self.applied[i] = [0.0; 4];
                    if let Some(a) = &mut self.airship {
                        a.cmds[i] = [0.0; 12];
                    }
                }
            }
            AgentStatus::Pending => {}
        }
        self.status[i] = s;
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

    /// Sensed state message for agent `i` at the current tick.
    pub fn sense(&mut self, i: usize) -> StateMsg {
        let v = Multirotor::view(&self.bodies[i]);
        let mut sensed = self.sensors[i].sense(&v.pos, &v.vel, &v.q, &v.omega);
        if let Some(a) = &self.airship {
            // Air-data probe: the true air-relative body velocity plus the velocity noise.
            let vr = crate::airship::Airship::view(&a.states[i]).v_rel;
            let e = Vec3::from(sensed.vel) - v.vel;
            sensed.air_vel = (vr + v.q.inverse_transform_vector(&e)).into();
        }
        let nearby = self.proximity(i, &v.pos, &v.vel);
        StateMsg {
            version: WIRE_VERSION,
            tick: self.tick,
            t: self.t(),
            phase: self.phase() as u16,
            leader_ok: self.leader.is_some(),
            contributed: self.contributed,
            sensed,
            leader: None,
            n_shares: 0,
            nearby,
        }
    }

    /// The proximity sensor: the nearest vehicles within twice the avoidance radius, nearest
    /// first.
    fn proximity(&self, i: usize, pos: &Vec3, vel: &Vec3) -> skein_core::msg::Nearby {
        use skein_core::msg::{Nearby, MAX_NEARBY};
        let range = 2.0 * self.scn.raw.control.avoid_radius;
        let mut out = Nearby::default();
        if range <= 0.0 {
            return out;
        }
        let mut best = [(f64::INFINITY, [0.0; 3], [0.0; 3]); MAX_NEARBY];
        for (j, b) in self.bodies.iter().enumerate() {
            if j == i {
                continue;
            }
            let o = Multirotor::view(b);
            let rel = o.pos - pos;
            let r = rel.norm();
            if r < range && r < best[MAX_NEARBY - 1].0 {
                let mut k = MAX_NEARBY - 1;
                while k > 0 && best[k - 1].0 > r {
                    best[k] = best[k - 1];
                    k -= 1;
                }
                best[k] = (r, rel.into(), (o.vel - vel).into());
            }
        }
        for (r, rel, rv) in best {
            if r.is_finite() {
                out.rel[out.n as usize] = rel;
                out.rel_vel[out.n as usize] = rv;
                out.n += 1;
            }
        }
        out
    }

    /// Validate and apply agent `i`'s command for the current tick. A rejected command
    /// leaves the previous one in force and is counted and logged.
    pub fn accept(&mut self, i: usize, cmd: &CmdMsg) -> Result<(), Reject> {
        let r = self.check(i, cmd);
        // A contributing agent's share goes on its links, unless it is not finite.
        let s = &cmd.share;
        let share_ok = s.agent as usize == i
            && s.tick == self.tick
            && s.pos.iter().chain(&s.vel).all(|x| x.is_finite());
        if share_ok && !matches!(r, Err(Reject::WrongAgent) | Err(Reject::WrongTick)) {
            self.links.offer(i, cmd.share);
        }
        match r {
            Ok(()) => {
                match (cmd.act, &mut self.airship) {
                    (Actuation::Rotors(w), _) => self.applied[i] = w,
                    (Actuation::Airship(a), Some(f)) => {
                        f.cmds[i] = a.act;
                        f.modes[i] = (a.mode, a.leg);
                    }
                    (Actuation::Airship(_), None) => {}
                }
                self.reports[i] = cmd.report;
                self.received.insert(i);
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
        let vals = cmd.act.values();
        if !vals.iter().all(|x| x.is_finite()) {
            return Err(Reject::NonFinite);
        }
        match (&cmd.act, &self.airship) {
            (Actuation::Airship(_), Some(_)) => {
                // Beyond ten times any actuator limit the command is nonsense.
                return if vals.iter().all(|x| x.abs() <= 250.0) {
                    Ok(())
                } else {
                    Err(Reject::OutOfRange)
                };
            }
            (Actuation::Airship(_), None) | (Actuation::Rotors(_), Some(_)) => {
                return Err(Reject::OutOfRange)
            }
            _ => {}
        }
        // Above ω_max the motor saturates; beyond twice that the command is nonsense.
        let max = 2.0 * self.model.p.max_rpm;
        if vals.iter().any(|&x| !(0.0..=max).contains(&x)) {
            return Err(Reject::OutOfRange);
        }
        Ok(())
    }

    /// Close the tick: agents that sent nothing keep their previous command (a lost agent
    /// follows `on_agent_loss`), then integrate one control tick of physics.
    pub fn end_tick(&mut self) {
        self.contributed = self.received;
        let h = self.scn.raw.time.physics_dt;
        let t0 = self.t();
        if let Some(a) = &mut self.airship {
            for i in 0..a.states.len() {
                let mut x = a.states[i];
                for s in 0..self.scn.substeps {
                    let t = t0 + s as f64 * h;
                    let u = AsInput {
                        cmd: a.cmds[i],
                        wind: self.wind.velocity(t, &Vec3::new(x[0], x[1], x[2])),
                    };
                    x = rk4_step(&a.model, t, &x, &u, h);
                }
                a.states[i] = x;
                let w = self.wind.velocity(
                    t0 + h * self.scn.substeps as f64,
                    &Vec3::new(x[0], x[1], x[2]),
                );
                self.bodies[i] = mirror(&x, &w);
            }
            self.tick += 1;
            return;
        }
        let max = self.model.p.max_rpm;
        for i in 0..self.n() {
            let cmd = self.applied[i].map(|w| w.clamp(0.0, max));
            let mut x = self.bodies[i];
            for s in 0..self.scn.substeps {
                let t = t0 + s as f64 * h;
                let pos = Vec3::new(x[0], x[1], x[2]);
                let u = MrInput {
                    rpm_cmd: cmd,
                    wind: self.wind.velocity(t, &pos),
                };
                x = rk4_step(&self.model, t, &x, &u, h);
            }
            if x.iter().all(|v| v.is_finite()) {
                self.bodies[i] = x;
            } else if !self.frozen[i] {
                // NaNs never reach the next step or the outputs: the vehicle stays where it
                // was last finite, at rest, and is reported.
                self.frozen[i] = true;
                self.counters.physics_diverged += 1;
                let id = self.scn.topology.nodes[i].clone();
                self.event(format!("physics_diverged {id}"));
            }
            if self.frozen[i] {
                self.bodies[i].fixed_rows_mut::<3>(3).fill(0.0);
                self.bodies[i].fixed_rows_mut::<3>(10).fill(0.0);
            }
        }
        self.tick += 1;
    }

    /// Shares agent `i` receives this tick over the current phase's graph (appended to `out`).
    pub fn deliver(&mut self, i: usize, out: &mut Vec<skein_core::msg::ShareMsg>) {
        let p = self.phase().min(self.scn.phase_topologies.len() - 1);
        let topo = &self.scn.phase_topologies[p];
        self.links.deliver(self.tick, i, topo, out);
    }

    /// True aerodynamic disturbance acceleration of agent `i` (NED, m/s²).
    pub fn aero_disturbance(&self, i: usize) -> Vec3 {
        self.model
            .aero_disturbance(&self.bodies[i], &self.wind_at(i))
    }

    /// Wind at agent `i`.
    pub fn wind_at(&self, i: usize) -> Vec3 {
        let x = &self.bodies[i];
        self.wind.velocity(self.t(), &Vec3::new(x[0], x[1], x[2]))
    }

    /// Hover rotor speed, rpm.
    pub fn hover_rpm(&self) -> f64 {
        (self.model.p.mass * GRAVITY / 4.0 / self.model.p.k_f).sqrt()
    }
}
