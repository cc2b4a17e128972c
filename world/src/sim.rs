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
use crate::wind::{Dryden, DrydenParams, Intensity, Steady, Wind};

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
    pub model: Multirotor,
    wind: Box<dyn Wind>,
    pub bodies: Vec<MrState>,
    /// Command in force per agent: rotor speeds, rpm, or for a lumped (open-loop) vehicle
    /// thrust (N) and body moment (N m).
    pub applied: Vec<[f64; 4]>,
    /// Last flight-software report per agent (for metrics only).
    pub reports: Vec<skein_core::msg::Report>,
    /// Links the shares travel through (world route).
    pub links: crate::links::Links,
    sensors: Vec<Sensor>,
    /// On-board sensors per agent (`[sensing] model = "sensors"`, multi-rotors).
    suites: Vec<Option<crate::sensing::SensorSuite>>,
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
    /// Sim times at which an agent that had been alive became alive again (a restart).
    pub rejoins: Vec<f64>,
    /// Per agent: it has been alive at some point of the run.
    joined_once: Vec<bool>,
    /// Offsets Δ_0i per phase, NED.
    offsets: Vec<Vec<Vec3>>,
    /// Docks: a guest welded to the airship host while `active`.
    pub docks: Vec<Dock>,
    /// Releases requested this tick, carried out at its end (a tick boundary).
    pending_release: Vec<usize>,
    /// Cable teams: vehicles with their cables and payload, integrated together.
    pub teams: Vec<crate::assembly::cable_team::CableTeam>,
    /// Compute the cables' tensions after each step (for the metrics and the viewer). No
    /// vehicle senses them, so a batch, which writes neither, turns this off: a tenth of a
    /// coop4 tick, and the same trajectories.
    pub tensions: bool,
    /// The airship's model and state when a node is an airship (then `bodies` mirrors its rigid state
    /// for the shared outputs and viewer).
    pub airship: Option<AirshipFleet>,
}

/// A weld with an active flag (MuJoCo's `eq_active`): `guest` rides on `host` with its CG at
/// `r` in the host's body frame, with the host's attitude, while `active`.
#[derive(Debug, Clone, Copy)]
pub struct Dock {
    pub guest: usize,
    pub host: usize,
    pub r: Vec3,
    pub active: bool,
}

/// Frontal area a docked F450 adds to its host's gondola drag, m²: 0.45 m across the rotors
/// by about 0.2 m of frame, motors and props (chosen).
pub const GUEST_DRAG_AREA: f64 = 0.09;

/// The airship model and, per agent, its state and command in force.
pub struct AirshipFleet {
    /// The world's airship as it flies now: `base` plus its active docked guests.
    pub model: crate::airship::Airship,
    /// The world's airship alone (the scenario's `[airship.model]`).
    pub base: crate::airship::AirshipParams,
    pub states: Vec<AsState>,
    pub cmds: Vec<[f64; 12]>,
    /// Guidance mode and leg each agent reported with its command.
    pub modes: Vec<(u8, u8)>,
}

/// The scenario's initial positions, each moved `[initial] scatter` m horizontally in a
/// direction drawn from the run's seed (its own ChaCha stream, so the draw is the same whatever
/// the scenario's noise or graph: a study compares graphs from the same displaced starts).
pub fn initial_positions(scn: &Scenario, seed: u64) -> Vec<[f64; 3]> {
    use rand::{Rng, SeedableRng};
    let mut p = scn.initial_positions();
    let r = scn.raw.initial.scatter;
    if r > 0.0 {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(0x5CA7_7E12);
        for x in &mut p {
            let a: f64 = rng.random_range(0.0..std::f64::consts::TAU);
            x[0] += r * a.cos();
            x[1] += r * a.sin();
        }
    }
    p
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

/// The scenario's wind: steady, or Dryden gusts over it, drawn from `seed` every physics step
/// over the run (and a margin past its end).
fn build_wind(scn: &Scenario, seed: u64) -> Box<dyn Wind> {
    let w = scn.raw.wind.velocity;
    let mean = Vec3::new(w[0], w[1], w[2]);
    let Some(t) = &scn.raw.wind.turbulence else {
        return Box::new(Steady(mean));
    };
    use skein_core::scenario::TurbulenceIntensity as I;
    // Validated: the altitude is given wherever it is used.
    let h = t.altitude.unwrap_or(0.0);
    let params = DrydenParams {
        sigma: t.sigma.unwrap_or_else(|| {
            let i = match t.intensity {
                Some(I::Light) | None => Intensity::Light,
                Some(I::Moderate) => Intensity::Moderate,
                Some(I::Severe) => Intensity::Severe,
            };
            DrydenParams::low_altitude_sigmas(h, i.w20())
        }),
        length: t
            .length
            .unwrap_or_else(|| DrydenParams::low_altitude_lengths(h)),
        airspeed: t.airspeed(w),
        heading: t.heading(w),
    };
    let time = &scn.raw.time;
    let duration = scn.raw.duration + (2.0 * time.control_dt).max(1.0);
    Box::new(
        Dryden::new(mean, params, seed, time.physics_dt, duration)
            .expect("turbulence validated when the scenario was loaded"),
    )
}

impl WorldCore {
    pub fn new(scn: Scenario, seed: u64) -> Self {
        let terrain = scn.terrain.as_ref().map_or(Default::default(), |g| {
            crate::terrain::Terrain::HeightField(
                crate::terrain::HeightField::from_grid(g)
                    .expect("terrain validated when the scenario was loaded"),
            )
        });
        let model =
            Multirotor::new(scn.vehicle, scn.raw.world.ground).with_terrain(terrain.clone());
        let yaw = scn.raw.initial.yaw_deg.to_radians();
        let init = initial_positions(&scn, seed);
        let bodies: Vec<MrState> = init.iter().map(|p| model.rest_state(*p, yaw)).collect();
        let n = scn.n_agents();
        let sensors = (0..n)
            .map(|i| Sensor::new(seed, i, scn.raw.noise.clone()))
            .collect();
        let offsets = (0..scn.phases.len()).map(|k| scn.offsets_ned(k)).collect();
        let wind = build_wind(&scn, seed);
        let is_airship = |i: usize| scn.kinds[i] == skein_core::scenario::VehicleKind::Airship;
        let airship = (0..n).any(is_airship).then(|| {
            // The world's truth: the scenario's `[airship.model]` (validated to build).
            let spec = scn
                .raw
                .airship
                .as_ref()
                .map(|a| a.model)
                .unwrap_or_default();
            let params = crate::airship::AirshipParams::from_spec(&spec);
            let model = crate::airship::Airship::new(params, scn.raw.world.ground)
                .expect("airship parameters validated when the scenario was loaded")
                .with_terrain(terrain.clone());
            // An autopilot mission starts in trimmed forward flight (checked to trim when the
            // scenario was loaded), any other on its gear.
            let start_speed = scn
                .raw
                .airship
                .as_ref()
                .and_then(|a| a.autopilot.as_ref())
                .map(|a| a.initial_airspeed);
            let mut cmds = vec![[0.0; 12]; n];
            // Indexed by agent; only the airship agents' entries are integrated.
            let states: Vec<AsState> = init
                .iter()
                .enumerate()
                .map(|(i, p)| match (is_airship(i), start_speed) {
                    (true, Some(v)) => {
                        let (x, c) = crate::airship::trimmed_state(&model, *p, yaw, v)
                            .expect("the autopilot's start trimmed when the scenario was loaded");
                        cmds[i] = c;
                        x
                    }
                    (true, None) => model.rest_state(*p, yaw),
                    _ => AsState::zeros(),
                })
                .collect();
            AirshipFleet {
                model,
                base: params,
                states,
                cmds,
                modes: vec![(0, 0); n],
            }
        });
        let bodies = match &airship {
            Some(a) => (0..n)
                .map(|i| {
                    if is_airship(i) {
                        let x = &a.states[i];
                        mirror(x, &wind.velocity(0.0, &Vec3::new(x[0], x[1], x[2])))
                    } else {
                        bodies[i]
                    }
                })
                .collect(),
            None => bodies,
        };
        let teams: Vec<crate::assembly::cable_team::CableTeam> = scn
            .cable_teams
            .iter()
            .map(|t| crate::assembly::cable_team::CableTeam::new(&scn, t, &init))
            .collect();
        let mut bodies = bodies;
        for t in &teams {
            for (c, &i) in t.agents.iter().enumerate() {
                bodies[i] = t.vehicle_state(c);
            }
        }
        let suites = (0..n)
            .map(|i| {
                scn.raw.sensing.sensors().then(|| {
                    crate::sensing::SensorSuite::new(
                        seed,
                        i,
                        &scn.raw.sensing,
                        scn.raw.time.control_dt,
                    )
                })
            })
            .collect();
        let mut w = Self {
            suites,
            teams,
            airship,
            model,
            wind,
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
            rejoins: Vec::new(),
            tensions: true,
            joined_once: vec![false; n],
            offsets,
            docks: scn
                .docks
                .iter()
                .map(|&(guest, host, r)| Dock {
                    guest,
                    host,
                    r: Vec3::from(r),
                    active: true,
                })
                .collect(),
            pending_release: Vec::new(),
            scn,
        };
        if !w.docks.is_empty() {
            w.rebuild_host();
            w.attach_guests();
        }
        w
    }

    pub fn n(&self) -> usize {
        self.bodies.len()
    }
    /// Agent `i` flies the airship (its state is in `airship`, mirrored into `bodies`).
    pub fn is_airship(&self, i: usize) -> bool {
        self.scn.kinds[i] == skein_core::scenario::VehicleKind::Airship
    }
    /// The agents that are multi-rotors.
    pub fn multirotors(&self) -> impl Iterator<Item = usize> + '_ {
        (0..self.n()).filter(|&i| !self.is_airship(i))
    }
    /// Agent `i` counts in the formation metrics: not docked, not an open-loop cable vehicle
    /// (it flies no formation), and not the airship of a world that has multi-rotors (it has its own mission metrics; a lone airship keeps them all).
    pub fn in_formation(&self, i: usize) -> bool {
        !(self.is_docked(i)
            || self.is_lumped(i)
            || self.flies_payload(i)
            || (self.is_airship(i) && self.multirotors().next().is_some()))
    }
    /// Agent `i` flies a suspended-payload law (a carrier, the LQ game): it follows the
    /// payload's trajectory, not a formation slot.
    pub fn flies_payload(&self, i: usize) -> bool {
        use skein_core::scenario::FlightKind;
        matches!(
            self.scn.flights[i],
            FlightKind::Carrier | FlightKind::LqGame
        )
    }
    /// Some multi-rotor flies a formation (and the leader and the graph mean something).
    pub fn flies_formation(&self) -> bool {
        (0..self.n()).any(|i| self.in_formation(i) && !self.is_airship(i))
    }
    /// Some multi-rotor flies on the graph: in a formation, or a carrier hearing its team.
    pub fn flies_on_graph(&self) -> bool {
        self.flies_formation() || (0..self.n()).any(|i| self.flies_payload(i))
    }
    /// The airship's agent index, if one flies.
    pub fn airship_index(&self) -> Option<usize> {
        (0..self.n()).find(|&i| self.is_airship(i))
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
                    self.applied[i] = [0.0; 4];
                    if let Some((k, c)) = self.team_of(i) {
                        let spec = &self.scn.cable_teams[k].spec;
                        if spec.release_on_loss && !self.teams[k].released[c] {
                            match self.teams[k].release(c) {
                                Ok(()) => self.event(format!("cable_released {id}")),
                                Err(e) => self.event(format!("cable_release_failed {id} {e}")),
                            }
                        }
                    }
                    let ship = self.is_airship(i);
                    if let Some(a) = self.airship.as_mut().filter(|_| ship) {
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
        let tick = self.tick;
        let sensors = self.suites[i]
            .as_mut()
            .map(|s| s.sense(tick, &v.pos, &v.vel, &v.q, &v.omega));
        // With on-board sensors the agent gets measurements, never the truth.
        let mut sensed = if sensors.is_some() {
            Default::default()
        } else {
            self.sensors[i].sense(&v.pos, &v.vel, &v.q, &v.omega)
        };
        if let Some(a) = self.airship.as_ref().filter(|_| self.is_airship(i)) {
            // Air-data probe: the true air-relative body velocity plus the velocity noise (its
            // own white noise with on-board sensors).
            let vr = crate::airship::Airship::view(&a.states[i]).v_rel;
            sensed.air_vel = match (&mut self.suites[i], &sensors) {
                (Some(s), Some(_)) => (vr + s.air_noise()).into(),
                _ => {
                    let e = Vec3::from(sensed.vel) - v.vel;
                    (vr + v.q.inverse_transform_vector(&e)).into()
                }
            };
        }
        let nearby = self.proximity(i, &v.pos, &v.vel);
        let cable = self.team_of(i).map(|(k, c)| {
            let mut o = self.teams[k].observe(c);
            self.sensors[i].sense_payload(&mut o);
            o
        });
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
            docked: self.is_docked(i),
            agl: self.model.terrain.height_above(v.pos.x, v.pos.y, v.pos.z),
            cable,
            sensors,
            chain: self.chain_obs(i),
        }
    }

    /// Agent `i`'s whole cable, for flight software that feeds it back (the LQ game's `full`).
    fn chain_obs(&self, i: usize) -> Option<skein_core::msg::ChainObs> {
        use skein_core::msg::{ChainObs, MAX_LINKS};
        let full = self.scn.flights[i] == skein_core::scenario::FlightKind::LqGame
            && self
                .scn
                .raw
                .lq_game
                .as_ref()
                .is_some_and(|l| l.feedback == "full");
        if !full {
            return None;
        }
        let (k, c) = self.team_of(i)?;
        let t = &self.teams[k];
        let s = &t.copies[0].s;
        let n = t.sys.cables[c].links.min(MAX_LINKS);
        let first = t.sys.first_link(c);
        let mut o = ChainObs {
            n: n as u8,
            q: [[0.0; 3]; MAX_LINKS],
            w: [[0.0; 3]; MAX_LINKS],
        };
        for j in 0..n {
            o.q[j] = t.sys.link_q(s, first + j).into();
            o.w[j] = t.sys.link_w(s, first + j).into();
        }
        Some(o)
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
        if share_ok
            && !self.is_docked(i)
            && !matches!(r, Err(Reject::WrongAgent) | Err(Reject::WrongTick))
        {
            self.links.offer(i, cmd.share);
        }
        match r {
            Ok(()) => {
                match (cmd.act, &mut self.airship) {
                    (Actuation::Rotors(w) | Actuation::Thrust(w), _) => self.applied[i] = w,
                    (Actuation::Airship(a), Some(f)) => {
                        f.cmds[i] = a.act;
                        f.modes[i] = (a.mode, a.leg);
                    }
                    (Actuation::Airship(_), None) => {}
                }
                self.reports[i] = cmd.report;
                self.received.insert(i);
                if let skein_core::msg::Request::Release(g) = cmd.request {
                    // Only the host may release its own guest.
                    let g = g as usize;
                    if self
                        .docks
                        .iter()
                        .any(|d| d.active && d.guest == g && d.host == i)
                    {
                        if !self.pending_release.contains(&g) {
                            self.pending_release.push(g);
                        }
                    } else {
                        let id = self.scn.topology.nodes[i].clone();
                        self.event(format!("request_rejected {id} release {g}"));
                    }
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
        let vals = cmd.act.values();
        if !vals.iter().all(|x| x.is_finite()) {
            return Err(Reject::NonFinite);
        }
        match (&cmd.act, self.is_airship(i)) {
            (Actuation::Airship(_), true) => {
                // Beyond ten times any actuator limit the command is nonsense.
                return if vals.iter().all(|x| x.abs() <= 250.0) {
                    Ok(())
                } else {
                    Err(Reject::OutOfRange)
                };
            }
            (Actuation::Airship(_), false)
            | (Actuation::Rotors(_) | Actuation::Thrust(_), true) => {
                return Err(Reject::OutOfRange)
            }
            (Actuation::Thrust(t), false) => {
                // A lumped vehicle's thrust: beyond ten times its team's weight, or a moment
                // beyond 100 N m, the command is nonsense.
                let Some(team) = self.team_of(i).map(|(k, _)| &self.teams[k]) else {
                    return Err(Reject::OutOfRange);
                };
                let w = 10.0 * team.sys.total_mass() * team.sys.gravity;
                let ok = self.is_lumped(i)
                    && (0.0..=w).contains(&t[0])
                    && t[1..].iter().all(|m| m.abs() <= 100.0);
                return if ok { Ok(()) } else { Err(Reject::OutOfRange) };
            }
            (Actuation::Rotors(_), false) if self.is_lumped(i) => return Err(Reject::OutOfRange),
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
        // A docked vehicle shares nothing: neighbours neither hear nor wait for it.
        for d in self.docks.iter().filter(|d| d.active) {
            self.contributed.remove(d.guest);
        }
        let h = self.scn.raw.time.physics_dt;
        let t0 = self.t();
        // Releases asked for with this tick's commands take effect now, at its start.
        for g in std::mem::take(&mut self.pending_release) {
            self.release(g);
        }
        let max = self.model.p.max_rpm;
        for i in 0..self.n() {
            if self.is_airship(i) {
                self.step_airship(i, t0, h);
                continue;
            }
            if self.is_docked(i) {
                continue;
            }
            if self.on_cable(i) {
                continue;
            }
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
            } else {
                self.diverged(i);
            }
            if self.frozen[i] {
                self.bodies[i].fixed_rows_mut::<3>(3).fill(0.0);
                self.bodies[i].fixed_rows_mut::<3>(10).fill(0.0);
            }
        }
        for k in 0..self.teams.len() {
            self.step_team(k, t0, h);
        }
        self.tick += 1;
        if self.docks.iter().any(|d| d.active) {
            self.attach_guests();
        }
    }

    /// NaNs never reach the next step or the outputs: the vehicle stays where it was last
    /// finite, at rest, and is reported once.
    fn diverged(&mut self, i: usize) {
        if !self.frozen[i] {
            self.frozen[i] = true;
            self.counters.physics_diverged += 1;
            let id = self.scn.topology.nodes[i].clone();
            self.event(format!("physics_diverged {id}"));
        }
    }

    /// One control tick of cable team `k` (its substeps with the commands in force).
    fn step_team(&mut self, k: usize, t0: f64, h: f64) {
        let lead = self.teams[k].agents[0];
        if self.frozen[lead] {
            return;
        }
        let max = self.model.p.max_rpm;
        let lumped = self.teams[k].lumped;
        let mut cmds = [[0.0; 4]; skein_core::msg::MAX_AGENTS];
        let m = self.teams[k].agents.len();
        for (c, &i) in self.teams[k].agents.iter().enumerate() {
            cmds[c] = if lumped {
                self.applied[i]
            } else {
                self.applied[i].map(|w| w.clamp(0.0, max))
            };
        }
        let mut ok = true;
        for s in 0..self.scn.substeps {
            let t = t0 + s as f64 * h;
            if !self.teams[k].step(t, &cmds[..m], &*self.wind) {
                ok = false;
                break;
            }
        }
        ok = ok && self.teams[k].check_blown_up();
        if ok && self.tensions {
            self.teams[k].update_tensions();
        }
        for c in 0..m {
            let i = self.teams[k].agents[c];
            if self.teams[k].released[c] {
                continue;
            }
            if ok {
                self.bodies[i] = self.teams[k].vehicle_state(c);
            } else {
                // The team is frozen where it was last finite (the failed step is not kept:
                // the vehicles keep their last state).
                self.diverged(i);
            }
        }
        if !ok {
            let why = self.teams[k].copies[0].failed.clone().unwrap_or_default();
            let id = self.scn.topology.nodes[lead].clone();
            self.event(format!("integrator_failed {id} {why}"));
        }
    }

    /// The team agent `i` flies in, and its cable index there.
    pub fn team_of(&self, i: usize) -> Option<(usize, usize)> {
        self.teams
            .iter()
            .enumerate()
            .find_map(|(k, t)| t.agents.iter().position(|&a| a == i).map(|c| (k, c)))
    }

    /// Agent `i` hangs on a cable of a team now (not released from it).
    pub fn on_cable(&self, i: usize) -> bool {
        self.team_of(i)
            .is_some_and(|(k, c)| !self.teams[k].released[c])
    }

    /// Agent `i` is a lumped open-loop vehicle (commands are thrust and moment).
    pub fn is_lumped(&self, i: usize) -> bool {
        self.scn.flights[i] == skein_core::scenario::FlightKind::OpenLoop
    }

    /// One control tick of the airship agent `i` (RK4 substeps), mirrored into `bodies`.
    fn step_airship(&mut self, i: usize, t0: f64, h: f64) {
        let Some(a) = &self.airship else { return };
        let mut x = a.states[i];
        for s in 0..self.scn.substeps {
            let t = t0 + s as f64 * h;
            let pos = Vec3::new(x[0], x[1], x[2]);
            let u = AsInput {
                cmd: a.cmds[i],
                wind: self.wind.velocity(t, &pos),
                wind_accel: self.wind.acceleration(t, &pos),
            };
            x = rk4_step(&a.model, t, &x, &u, h);
        }
        let t1 = if x.iter().all(|v| v.is_finite()) {
            t0 + h * self.scn.substeps as f64
        } else {
            self.diverged(i);
            t0
        };
        let Some(a) = &mut self.airship else { return };
        if self.frozen[i] {
            // Held where it was last finite, at rest in the air mass.
            a.states[i].fixed_rows_mut::<6>(7).fill(0.0);
        } else {
            a.states[i] = x;
        }
        let x = a.states[i];
        let w = self.wind.velocity(t1, &Vec3::new(x[0], x[1], x[2]));
        self.bodies[i] = mirror(&x, &w);
    }

    /// Agent `i` rides docked on a host.
    pub fn is_docked(&self, i: usize) -> bool {
        self.docks.iter().any(|d| d.active && d.guest == i)
    }

    /// Rebuild the host airship's mass properties and drag from its active guests.
    fn rebuild_host(&mut self) {
        let Some(a) = &mut self.airship else { return };
        let j = skein_core::math::Mat3::from_fn(|r, c| self.scn.vehicle.inertia[r][c]);
        let mut p = a.base;
        for d in self.docks.iter().filter(|d| d.active) {
            p = p.with_guest(self.scn.vehicle.mass, &j, &d.r, GUEST_DRAG_AREA);
        }
        let terrain = a.model.terrain.clone();
        a.model = crate::airship::Airship::new(p, self.scn.raw.world.ground)
            .expect("a positive guest mass keeps the mass matrix invertible")
            .with_terrain(terrain);
    }

    /// Put every docked guest where its dock holds it: the host's pose and, at the
    /// attachment point, the host's velocity; rotors stopped.
    fn attach_guests(&mut self) {
        let Some(a) = &self.airship else { return };
        for d in self.docks.iter().filter(|d| d.active) {
            let x = &a.states[d.host];
            let v = crate::airship::Airship::view(x);
            let wind = self.wind.velocity(self.t(), &v.pos);
            let vel =
                crate::airship::Airship::inertial_velocity(&v, &wind) + v.q * v.omega.cross(&d.r);
            let mut g = MrState::zeros();
            g.fixed_rows_mut::<3>(0).copy_from(&(v.pos + v.q * d.r));
            g.fixed_rows_mut::<3>(3).copy_from(&vel);
            g.fixed_rows_mut::<4>(6).copy_from(&x.fixed_rows::<4>(3));
            g.fixed_rows_mut::<3>(10).copy_from(&v.omega);
            self.bodies[d.guest] = g;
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
        self.attach_guests();
        self.docks[k].active = false;
        self.applied[guest] = [0.0; 4];
        self.rebuild_host();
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
        let mut p = Vec3::zeros();
        for i in 0..self.n() {
            if self.is_docked(i) {
                continue;
            }
            if let (true, Some(a)) = (self.is_airship(i), &self.airship) {
                let v = crate::airship::Airship::view(&a.states[i]);
                let wind = self.wind.velocity(self.t(), &v.pos);
                let v_cg = crate::airship::Airship::inertial_velocity(&v, &wind)
                    + v.q * v.omega.cross(&a.model.p.r_cg);
                p += v_cg * a.model.p.mass;
            } else {
                p += Multirotor::view(&self.bodies[i]).vel * self.scn.vehicle.mass;
            }
        }
        p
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

#[cfg(test)]
mod tests {
    use super::*;

    fn airdrop() -> WorldCore {
        let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../scenarios/demo/airdrop2.toml");
        WorldCore::new(Scenario::load(&p).expect("airdrop2 loads"), 1)
    }

    /// A release at a tick boundary conserves linear momentum: the host (rebuilt without its
    /// guest) and the freed guest carry exactly what the combined body did, with the host
    /// translating and turning (ω = 0.2 rad/s about all three axes), and the guest leaves
    /// with the host's velocity at its dock.
    #[test]
    fn release_conserves_linear_momentum() {
        let mut w = airdrop();
        let h = w.airship_index().unwrap();
        let (m0, cg0) = {
            let a = w.airship.as_mut().unwrap();
            a.states[h]
                .fixed_rows_mut::<3>(7)
                .copy_from(&Vec3::new(3.0, -1.0, 0.5));
            a.states[h]
                .fixed_rows_mut::<3>(10)
                .copy_from(&Vec3::new(0.2, -0.2, 0.2));
            (a.model.p.mass, a.model.p.r_cg)
        };
        w.attach_guests();
        let p0 = w.linear_momentum();
        let g = w.docks[0].guest;
        assert!(w.is_docked(g));
        assert!(w.release(g));
        assert!(!w.is_docked(g) && !w.release(g), "released once");
        let p1 = w.linear_momentum();
        let rel = (p1 - p0).norm() / p0.norm();
        assert!(rel < 1e-12, "momentum {p0} -> {p1} (rel {rel:e})");
        let a = w.airship.as_ref().unwrap();
        assert!(
            (m0 - a.model.p.mass - w.scn.vehicle.mass).abs() < 1e-12,
            "host mass rebuilt"
        );
        assert!((a.model.p.r_cg - cg0).norm() > 1e-3, "host CG moved back");
        // The guest's velocity is the host's at the dock.
        let v = crate::airship::Airship::view(&a.states[h]);
        let want = crate::airship::Airship::inertial_velocity(&v, &Vec3::zeros())
            + v.q * v.omega.cross(&w.docks[0].r);
        let got = Multirotor::view(&w.bodies[g]).vel;
        assert!((got - want).norm() < 1e-12, "{got} vs {want}");
    }

    /// Docked guests ride along: they are not integrated (no fall), sit at their docks, and
    /// only the host may release them.
    #[test]
    fn docked_guests_ride_and_only_the_host_releases() {
        let mut w = airdrop();
        let h = w.airship_index().unwrap();
        let g = w.docks[1].guest;
        let z0 = Multirotor::view(&w.bodies[g]).pos.z;
        w.begin_tick(None);
        w.end_tick();
        let z1 = Multirotor::view(&w.bodies[g]).pos.z;
        let zh = crate::airship::Airship::view(&w.airship.as_ref().unwrap().states[h])
            .pos
            .z;
        assert!(
            (z1 - zh - w.docks[1].r.z).abs() < 0.05,
            "guest at its dock: {z1} vs host {zh}"
        );
        assert!(
            (z1 - z0).abs() < 0.01,
            "a docked guest does not fall: {z0} -> {z1}"
        );
        let mut cmd = CmdMsg {
            version: WIRE_VERSION,
            tick: w.tick,
            agent: w.docks[0].guest as u16,
            act: Actuation::Rotors([0.0; 4]),
            share: skein_core::msg::ShareMsg::new(
                w.tick,
                w.docks[0].guest as u16,
                [0.0; 3],
                [0.0; 3],
            ),
            report: Default::default(),
            request: skein_core::msg::Request::Release(g as u16),
            tag: 0,
        };
        w.begin_tick(None);
        w.accept(w.docks[0].guest, &cmd).unwrap();
        w.end_tick();
        assert!(w.is_docked(g), "a guest cannot release another");
        assert!(w
            .events
            .iter()
            .any(|e| e.text.starts_with("request_rejected")));
        cmd.agent = h as u16;
        cmd.tick = w.tick;
        cmd.act = Actuation::Airship(skein_core::msg::AirshipAct {
            act: [0.0; 12],
            mode: 0,
            leg: 0,
        });
        w.begin_tick(None);
        w.accept(h, &cmd).unwrap();
        assert!(w.is_docked(g), "a release waits for the tick boundary");
        w.end_tick();
        assert!(!w.is_docked(g), "the host released it");
    }

    /// The observation blocks: a vehicle on a cable senses its last link (straight down at the
    /// start) and the payload 1 m below; every vehicle senses its height above the terrain.
    #[test]
    fn cable_and_height_observations() {
        let p =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/demo/mixed.toml");
        let mut w = WorldCore::new(Scenario::load(&p).expect("mixed loads"), 1);
        let agent = |w: &WorldCore, id: &str| w.scn.topology.nodes.iter().position(|n| n == id);
        let load = agent(&w, "load").unwrap();
        let st = w.sense(load);
        let c = st.cable.expect("the load vehicle senses its cable");
        assert!((Vec3::from(c.direction) - Vec3::new(0.0, 0.0, 1.0)).norm() < 1e-9);
        assert!((Vec3::from(c.attachment) - Vec3::new(0.0, 0.0, 1.0)).norm() < 1e-9);
        // At rest the last link carries the payload and the 9.5 links below its centre:
        // (0.5 + 9.5 × 0.01) kg × g.
        let t = (0.5 + 9.5 * 0.01) * skein_core::math::GRAVITY;
        let team = w.teams.iter().find(|t| t.agents.contains(&load)).unwrap();
        let ci = team.agents.iter().position(|&a| a == load).unwrap();
        let tension = team.tens[team.sys.last_link(ci)];
        assert!((tension - t).abs() < 1e-6 * t, "tension {tension} vs {t}");
        assert!(Vec3::from(c.rate).norm() < 1e-12);
        assert!((Vec3::from(c.payload_pos) - Vec3::new(0.0, 40.0, -19.0)).norm() < 1e-9);
        assert_eq!(c.payload_quat, [1.0, 0.0, 0.0, 0.0]);
        assert!((st.agl - 20.0).abs() < 1e-9, "agl {}", st.agl);
        let uav1 = agent(&w, "uav1").unwrap();
        let st = w.sense(uav1);
        assert!(st.cable.is_none());
        // On the ground: resting a hair into it (the contact spring's static compression).
        assert!(st.agl.abs() < 0.01, "agl {}", st.agl);
    }

    /// Turbulence reaches every kind (the cable team's multi-rotor, the airship), is drawn
    /// from the seed, and is the same for two worlds built alike; without it the world is
    /// the steady one.
    #[test]
    fn turbulence_wind_is_seeded_and_reaches_every_vehicle() {
        let p =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/demo/mixed.toml");
        let src = std::fs::read_to_string(&p).unwrap();
        let gusty = src.clone()
            + "\n[wind.turbulence]\nmodel = \"dryden\"\nintensity = \"severe\"\n\
               altitude = 20.0\nairspeed = 5.0\n";
        let run = |src: &str, seed| {
            let mut w = WorldCore::new(Scenario::parse(src, &p).unwrap(), seed);
            for _ in 0..50 {
                w.begin_tick(None);
                w.end_tick();
            }
            (w.bodies.clone(), w.airship.as_ref().unwrap().states.clone())
        };
        let a = run(&gusty, 1);
        assert_eq!(a, run(&gusty, 1));
        let (b, steady) = (run(&gusty, 2), run(&src, 1));
        // uav1..uav4 rest on the ground with their rotors stopped; the rest fly.
        let flying = [0, 5];
        for i in flying {
            assert_ne!(a.0[i], b.0[i], "agent {i}: the seed draws the gusts");
            assert_ne!(a.0[i], steady.0[i], "agent {i} feels the gusts");
        }
        assert_ne!(a.1, steady.1);
    }
}
