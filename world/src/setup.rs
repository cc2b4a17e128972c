//! Building the world from a scenario: the wind, the initial positions, the body table with
//! each body's roles, the assemblies that own the bodies, and the docks' welds.

use skein_core::math::Vec3;
use skein_core::msg::AgentSet;
use skein_core::scenario::{Actuator, FlightKind, Scenario, VehicleKind};

use crate::assembly::airship::AirshipBody;
use crate::assembly::cable_team::CableTeam;
use crate::assembly::free::FreeMultirotors;
use crate::assembly::Assembly;
use crate::bodies::{Bodies, BodyId, BodyKind, Roles};
use crate::coupling::Weld;
use crate::dynamics::Multirotor;
use crate::sensing::{Sensor, SensorSuite};
use crate::sim::{AgentStatus, Counters, WorldCore};
use crate::wind::{Dryden, DrydenParams, Intensity, Steady, Wind};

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

/// Agent `i`'s roles, from what its body is and what the scenario has it do.
fn agent_roles(scn: &Scenario, i: usize) -> Roles {
    let airship = scn.kinds[i] == VehicleKind::Airship;
    let lumped = scn.actuators[i] == Actuator::Thrust;
    let payload_law = matches!(scn.flights[i], FlightKind::Carrier | FlightKind::LqGame);
    let mut r = Roles::empty();
    if airship {
        r = r | Roles::AIRSHIP;
    }
    if scn.actuators[i] == Actuator::Rotors {
        r = r | Roles::ROTORS;
    }
    if scn.cable_teams.iter().any(|t| t.agents.contains(&i)) {
        r = r | Roles::CABLE;
    }
    if payload_law {
        r = r | Roles::PAYLOAD_LAW;
    }
    if scn.docks.iter().any(|d| d.0 == i) {
        r = r | Roles::GUEST;
    }
    // A lumped vehicle, a payload law and the airship fly no slot (the airship has its own
    // mission metrics).
    if !(lumped || payload_law || airship) {
        r = r | Roles::FORMATION;
    }
    r
}

/// The body table's rows for the agents, then one per cable team's payload.
fn body_table(scn: &Scenario) -> Bodies {
    let mut b = Bodies::default();
    for i in 0..scn.n_agents() {
        let kind = match scn.kinds[i] {
            VehicleKind::Airship => BodyKind::Airship,
            _ => BodyKind::Multirotor,
        };
        let name = scn.topology.nodes[i].clone();
        b.add(kind, agent_roles(scn, i), name, Some(i));
    }
    let teams = scn.cable_teams.len();
    for k in 0..teams {
        let name = if teams == 1 {
            "payload".to_string()
        } else {
            format!("payload{}", k + 1)
        };
        b.add(BodyKind::Payload, Roles::PAYLOAD, name, None);
    }
    b
}

/// The airship assembly, when an agent flies one: the scenario's `[airship.model]` (validated
/// to build), started trimmed in forward flight for an autopilot mission, on its gear
/// otherwise.
fn airship(
    scn: &Scenario,
    init: &[[f64; 3]],
    terrain: &crate::terrain::Terrain,
    bodies: &mut Bodies,
    wind: &dyn Wind,
) -> Option<AirshipBody> {
    let agents: Vec<usize> = (0..scn.n_agents())
        .filter(|&i| scn.kinds[i] == VehicleKind::Airship)
        .collect();
    if agents.is_empty() {
        return None;
    }
    let spec = scn
        .raw
        .airship
        .as_ref()
        .map(|a| a.model)
        .unwrap_or_default();
    let params = crate::airship::AirshipParams::from_spec(&spec);
    let ground = scn.raw.world.ground;
    let model = crate::airship::Airship::new(params, ground)
        .expect("airship parameters validated when the scenario was loaded")
        .with_terrain(terrain.clone());
    let start_speed = scn
        .raw
        .airship
        .as_ref()
        .and_then(|a| a.autopilot.as_ref())
        .map(|a| a.initial_airspeed);
    let yaw = scn.raw.initial.yaw_deg.to_radians();
    let start = agents
        .iter()
        .map(|&i| match start_speed {
            Some(v) => crate::airship::trimmed_state(&model, init[i], yaw, v)
                .expect("the autopilot's start trimmed when the scenario was loaded"),
            None => (model.rest_state(init[i], yaw), [0.0; 12]),
        })
        .collect();
    Some(AirshipBody::new(
        model, params, agents, start, ground, bodies, wind,
    ))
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
        let n = scn.n_agents();
        let init = initial_positions(&scn, seed);
        let wind = build_wind(&scn, seed);
        let mut bodies = body_table(&scn);

        // The free multi-rotors: every multi-rotor not on a cable, at rest.
        let yaw = scn.raw.initial.yaw_deg.to_radians();
        let on_team = |i: usize| scn.cable_teams.iter().any(|t| t.agents.contains(&i));
        let free_agents: Vec<usize> = (0..n)
            .filter(|&i| scn.kinds[i] != VehicleKind::Airship && !on_team(i))
            .collect();
        let mut free = FreeMultirotors::new(model.clone(), free_agents.clone(), n);
        for &i in &free_agents {
            free.set_state(i, &model.rest_state(init[i], yaw), &mut bodies);
        }
        let mut assemblies: Vec<Box<dyn Assembly>> = vec![Box::new(free)];
        if let Some(a) = airship(&scn, &init, &terrain, &mut bodies, &*wind) {
            assemblies.push(Box::new(a));
        }
        for (k, t) in scn.cable_teams.iter().enumerate() {
            let team = CableTeam::new(&scn, t, &init, BodyId(n + k));
            team.write_rows(&mut bodies);
            assemblies.push(Box::new(team));
        }
        let mut owner = vec![0; n];
        for (a, asm) in assemblies.iter().enumerate() {
            for &i in asm.agents() {
                owner[i] = a;
            }
        }

        let sensors = (0..n)
            .map(|i| Sensor::new(seed, i, scn.raw.noise.clone()))
            .collect();
        let suites = (0..n)
            .map(|i| {
                scn.raw
                    .sensing
                    .sensors()
                    .then(|| SensorSuite::new(seed, i, &scn.raw.sensing, scn.raw.time.control_dt))
            })
            .collect();
        let offsets = (0..scn.phases.len()).map(|k| scn.offsets_ned(k)).collect();
        let docks = scn
            .docks
            .iter()
            .map(|&(guest, host, r)| Weld {
                guest,
                host,
                r: Vec3::from(r),
                active: true,
            })
            .collect::<Vec<_>>();
        let mut w = Self {
            held: vec![false; bodies.len()],
            bodies,
            assemblies,
            owner,
            suites,
            model,
            wind,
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
            docks,
            pending_release: Vec::new(),
            scn,
        };
        if !w.docks.is_empty() {
            w.load_hosts();
            w.hold_guests();
        }
        w
    }
}
