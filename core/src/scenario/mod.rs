//! Scenario files (`scenarios/**/*.toml`): vehicles, initial conditions, topology, leader
//! trajectory and phase schedule, wind, sensor noise, steps, duration, mode, seed, criteria.
//!
//! This module owns the whole file (`RawScenario`), the validated `Scenario` and the order in
//! which its sections are checked; each section's spec and its `check()` live in a file of
//! its own. `Scenario::load` validates everything before any process starts; every error
//! names the file, the line and the field.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::error::FileError;
use crate::locate::line_of;
use crate::params::{MultirotorOverrides, MultirotorParams};
use crate::topology::{toml_error, Topology};

pub mod airship;
pub mod analysis;
pub mod autopilot;
mod batch;
mod cable_teams;
mod control;
mod criteria;
mod docks;
mod faults;
mod initial;
mod leader;
mod lq_game;
mod network;
mod noise;
pub mod payload;
mod phases;
mod recording;
mod sensing;
mod time;
mod vehicle;
mod wind;
mod world;

pub use batch::BatchSpec;
pub use cable_teams::{CableTeam, CableTeamSpec, DivergenceSpec, PayloadSpec, ViSpec};
pub use control::ControlSpec;
pub use criteria::{CriteriaSpec, RuleSpec};
pub use docks::DockSpec;
pub use faults::{FaultAction, FaultSpec};
pub use initial::InitialSpec;
pub use leader::LeaderSpec;
pub use lq_game::LqGameSpec;
pub use network::{LinkSpec, NetworkSpec, ShareRoute};
pub use noise::NoiseSpec;
pub use phases::{FormationSpec, PhaseSpec, PinGain, TopologySpec};
pub use recording::RecordingSpec;
pub use sensing::SensingSpec;
pub use time::{Mode, TimeSpec};
pub use vehicle::{Actuator, FlightKind, NodeSpec, VehicleKind, VehicleSpec};
pub use wind::{
    TurbulenceIntensity, TurbulenceModel, TurbulenceSpec, WindSpec, TURBULENCE_ALTITUDE,
    TURBULENCE_MAX_SAMPLES,
};
pub use world::{LossPolicy, TerrainGrid, WorldSpec};

/// The file as written (defaults filled in), before validation.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawScenario {
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// Simulated duration, s.
    pub duration: f64,
    #[serde(default = "one")]
    pub seed: u64,
    pub time: TimeSpec,
    pub topology: TopologySpec,
    pub vehicle: VehicleSpec,
    pub initial: InitialSpec,
    #[serde(default)]
    pub wind: WindSpec,
    #[serde(default)]
    pub noise: NoiseSpec,
    /// `[sensing]`: what the vehicles sense (default: the truth plus `[noise]`).
    #[serde(default)]
    pub sensing: SensingSpec,
    pub leader: LeaderSpec,
    #[serde(default)]
    pub formation: FormationSpec,
    #[serde(default)]
    pub phases: Vec<PhaseSpec>,
    pub control: ControlSpec,
    #[serde(default)]
    pub world: WorldSpec,
    #[serde(default)]
    pub recording: RecordingSpec,
    #[serde(default)]
    pub network: NetworkSpec,
    #[serde(default)]
    pub criteria: CriteriaSpec,
    /// Scheduled faults, carried out by the launcher on the real processes.
    #[serde(default)]
    pub faults: Vec<FaultSpec>,
    /// Airship mission, gains and criteria (when a node is an airship).
    pub airship: Option<airship::AirshipSpec>,
    /// Per-node vehicles that differ from `[vehicle]`: `[nodes.<id>] kind = "airship"`. One
    /// world holds any mix of kinds.
    #[serde(default)]
    pub nodes: BTreeMap<String, NodeSpec>,
    /// Vehicles that start docked on a host (a weld with an active flag; released by the
    /// host's flight software at a tick boundary).
    #[serde(default)]
    pub docks: Vec<DockSpec>,
    /// Closed-loop multi-rotors carrying a payload on an N-link cable, integrated with it.
    #[serde(default)]
    pub cable_teams: Vec<CableTeamSpec>,
    /// The multi-rotor flight software's own parameter set: `[vehicle]` with these changes
    /// (SE(3) mass and inertia, allocation). Default: the world's vehicle (it knows its
    /// vehicle). Set it to fly with a model mismatch.
    #[serde(default)]
    pub flight_vehicle: MultirotorOverrides,
    /// The carriers' suspended-payload control (nodes with `flight = "carrier"`).
    pub payload_control: Option<payload::PayloadControlSpec>,
    /// `skein batch`: the Monte Carlo over seeds and its criteria on the envelopes.
    pub batch: Option<BatchSpec>,
    /// The LQ differential game's hover stabiliser (nodes with `flight = "lq_game"`).
    pub lq_game: Option<LqGameSpec>,
}

fn one() -> u64 {
    1
}

/// A validated scenario with its topologies loaded.
#[derive(Debug, Clone)]
pub struct Scenario {
    pub file: PathBuf,
    pub raw: RawScenario,
    pub vehicle: MultirotorParams,
    /// Topology of `[topology].file`.
    pub topology: Topology,
    /// One topology per phase (index-aligned with `phases`); phase 0 exists always.
    pub phase_topologies: Vec<Topology>,
    /// Phases, sorted, at least one.
    pub phases: Vec<PhaseSpec>,
    /// Control tick count.
    pub ticks: u64,
    /// Physics steps per control tick.
    pub substeps: u32,
    /// Per agent: its vehicle kind (`[nodes.<id>]`, else `[vehicle]`).
    pub kinds: Vec<VehicleKind>,
    /// Docks as (guest, host, attachment point in the host's body frame).
    pub docks: Vec<(usize, usize, [f64; 3])>,
    /// Cable teams.
    pub cable_teams: Vec<CableTeam>,
    /// Per agent: its flight software.
    pub flights: Vec<FlightKind>,
    /// Per agent: what its body takes as its command (fixed here, from its kind and flight
    /// software), so the world picks physics without reading flight-software choices.
    pub actuators: Vec<Actuator>,
    /// `[world] terrain`, loaded.
    pub terrain: Option<TerrainGrid>,
    /// The multi-rotor flight software's own parameters (`[flight_vehicle]` over `[vehicle]`).
    pub flight_vehicle: MultirotorParams,
    /// Per phase: the formation slot each agent occupies.
    pub slots: Vec<Vec<usize>>,
    /// Per phase: the shape's slot offsets Δ (NED).
    slot_offsets: Vec<Vec<crate::math::Vec3>>,
}

/// Where a scenario's errors point: the file, and its text to find a field's line in. Every
/// section's `check()` reports through it, so each error names the file, the line and the
/// field.
struct Ctx<'a> {
    path: &'a Path,
    src: &'a str,
}

impl Ctx<'_> {
    /// An error on `field` (dotted, e.g. `cable_teams[0].links`).
    pub fn err(&self, field: &str, message: String) -> FileError {
        FileError {
            file: self.path.to_path_buf(),
            line: line_of(self.src, field),
            field: field.to_string(),
            message,
        }
    }

    /// The `(field, message)` a self-contained section check returns, located.
    pub fn at(&self, (field, message): (String, String)) -> FileError {
        self.err(&field, message)
    }

    /// `v` must be > 0.
    pub fn pos(&self, field: &str, v: f64) -> Result<(), FileError> {
        if v > 0.0 {
            Ok(())
        } else {
            Err(self.err(field, format!("must be > 0, got {v}")))
        }
    }

    /// The directory relative references resolve against.
    pub fn dir(&self) -> &Path {
        self.path.parent().unwrap_or(Path::new("."))
    }
}

impl Scenario {
    pub fn load(path: &Path) -> Result<Self, FileError> {
        let src = crate::locate::read_source(path)?;
        Self::parse(&src, path)
    }

    /// [`Scenario::load`] of `src` as if read from `path`. The sections are checked in a
    /// fixed order (the first error wins): scalars and per-section values first, then what
    /// needs the topology, then what needs every node's kind and flight software.
    pub fn parse(src: &str, path: &Path) -> Result<Self, FileError> {
        let cx = Ctx { path, src };
        if src.trim().is_empty() {
            return Err(cx.err("name", "file is empty".into()));
        }
        let value: toml::Value = toml::from_str(src).map_err(|e| toml_error(path, src, &e))?;
        if let Some(field) = crate::locate::first_non_finite(&value, String::new()) {
            return Err(cx.err(&field, "NaN or infinite number".into()));
        }
        let mut raw: RawScenario = toml::from_str(src).map_err(|e| toml_error(path, src, &e))?;

        cx.pos("duration", raw.duration)?;
        let (ticks, substeps) = raw.time.check(raw.duration, &cx)?;
        let no_consensus = vehicle::no_consensus(&raw);
        vehicle::check_airship_world(&raw, &cx)?;
        let (vehicle, flight_vehicle) = raw.vehicle.params(&raw.flight_vehicle, &cx)?;
        let topology = phases::load_topology(&cx, "topology.file", &raw.topology.file)?;
        raw.initial.check(topology.len(), &cx)?;
        raw.leader.check(&cx)?;
        raw.formation.check(&cx)?;
        raw.control.check(no_consensus, &cx)?;
        raw.criteria.check(&cx)?;
        raw.sensing.check(raw.time.control_dt, &cx)?;
        raw.noise.check(&cx)?;
        raw.wind.check(raw.duration / raw.time.physics_dt, &cx)?;
        raw.recording.check(&cx)?;
        let (phases, phase_topologies) = phases::check(&raw.phases, &topology, &cx)?;
        faults::check(&raw.faults, &topology, &cx)?;
        raw.network.check(&topology, &cx)?;

        // Whoever reads `raw` later sees the schedule with its default phase filled in.
        raw.phases = phases.clone();
        let layout = phases::Layout::new(&raw, &topology, &phases, &phase_topologies);
        let kinds = vehicle::kinds(&raw, &topology, &cx)?;
        let docks = docks::check(&raw.docks, &kinds, &topology, &cx)?;
        let flights = vehicle::flights(&raw, &topology);
        raw.control
            .check_flown(&kinds, &flights, no_consensus, &cx)?;
        let cable_teams =
            cable_teams::check(&raw.cable_teams, &topology, &kinds, &docks, &flights, &cx)?;
        cable_teams::check_open_loop(&cable_teams, &flights, &topology, &cx)?;
        payload::check_carriers(&raw, &flights, &cable_teams, &topology, &cx)?;
        lq_game::check(&raw, &flights, &cable_teams, &topology, &cx)?;
        airship::check_releases(&raw, &topology, &docks, &cx)?;
        let terrain = raw.world.load_terrain(&cx)?;
        let actuators = kinds
            .iter()
            .zip(&flights)
            .map(|(&k, &f)| Actuator::of(k, f))
            .collect();
        Ok(Scenario {
            flight_vehicle,
            terrain,
            cable_teams,
            flights,
            actuators,
            docks,
            kinds,
            slots: layout.slots,
            slot_offsets: layout.slot_offsets,
            file: path.to_path_buf(),
            raw,
            vehicle,
            topology,
            phase_topologies: layout.topologies,
            phases,
            ticks,
            substeps,
        })
    }

    pub fn n_agents(&self) -> usize {
        self.topology.len()
    }

    /// Phase index in force at time `t`.
    pub fn phase_at(&self, t: f64) -> usize {
        self.phases
            .iter()
            .rposition(|p| p.at <= t + 1e-9)
            .unwrap_or(0)
    }

    /// Initial NED positions, one per node.
    pub fn initial_positions(&self) -> Vec<[f64; 3]> {
        let i = &self.raw.initial;
        match i.layout.as_str() {
            "explicit" => i.positions.clone(),
            "slots" => self
                .offsets_ned(0)
                .iter()
                .map(|d| [i.origin[0] + d.x, i.origin[1] + d.y, i.origin[2] + d.z])
                .collect(),
            _ => {
                let n = self.n_agents();
                (0..n)
                    .map(|k| [i.origin[0], i.origin[1] + k as f64 * i.spacing, i.origin[2]])
                    .collect()
            }
        }
    }

    /// Formation offsets Δ_0i (NED, rotated by the leader's forward heading) for `phase`.
    pub fn offsets_ned(&self, phase: usize) -> Vec<crate::math::Vec3> {
        let k = phase.min(self.phases.len() - 1);
        self.slots[k]
            .iter()
            .map(|&s| self.slot_offsets[k][s])
            .collect()
    }

    /// Union of the topologies of every phase, for viewers.
    pub fn topologies(&self) -> BTreeMap<String, &Topology> {
        self.phase_topologies
            .iter()
            .map(|t| (t.name.clone(), t))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::analysis::ScenarioFile;
    use super::*;

    /// Every `*.toml` under `dir`, sorted, recursively.
    fn toml_files(dir: &Path, out: &mut Vec<PathBuf>) {
        let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        v.sort();
        for p in v {
            if p.is_dir() {
                toml_files(&p, out);
            } else if p.extension().is_some_and(|e| e == "toml") {
                out.push(p);
            }
        }
    }

    /// Every shipped scenario and analysis loads, and every run's per-agent tables agree: an
    /// airship node takes airship commands, an open-loop one a lumped thrust, every other
    /// multi-rotor its rotors. (The split of this module kept the `{:?}` of every parsed
    /// scenario byte for byte; that was compared outside the tests.)
    #[test]
    fn every_shipped_scenario_loads_with_its_actuators() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
        let mut files = Vec::new();
        toml_files(&root, &mut files);
        let (mut runs, mut thrust, mut ships) = (0, 0, 0);
        for p in &files {
            let src = std::fs::read_to_string(p).unwrap();
            // Terrain height fields live beside the scenarios that use them.
            if src.parse::<toml::Table>().unwrap().contains_key("heights") {
                continue;
            }
            let f = ScenarioFile::load(p).unwrap_or_else(|e| panic!("{e}"));
            let ScenarioFile::Run(s) = f else { continue };
            runs += 1;
            let n = s.n_agents();
            assert_eq!(s.actuators.len(), n, "{}", p.display());
            assert_eq!(s.kinds.len(), n, "{}", p.display());
            assert_eq!(s.flights.len(), n, "{}", p.display());
            for i in 0..n {
                let want = match (s.kinds[i], s.flights[i]) {
                    (VehicleKind::Airship, _) => Actuator::Airship,
                    (_, FlightKind::OpenLoop) => Actuator::Thrust,
                    _ => Actuator::Rotors,
                };
                assert_eq!(s.actuators[i], want, "{} node {i}", p.display());
            }
            thrust += s
                .actuators
                .iter()
                .filter(|a| **a == Actuator::Thrust)
                .count();
            ships += s
                .actuators
                .iter()
                .filter(|a| **a == Actuator::Airship)
                .count();
        }
        assert!(runs >= 30, "shipped runs: {runs}");
        assert!(thrust > 0 && ships > 0, "thrust {thrust}, airships {ships}");
        let s = Scenario::load(&root.join("cable/vi-rigid4.toml")).unwrap();
        assert!(s.actuators.iter().all(|a| *a == Actuator::Thrust));
        let s = Scenario::load(&root.join("mission/search-and-rescue.toml")).unwrap();
        let ship = s.kinds.iter().position(|k| *k == VehicleKind::Airship);
        assert_eq!(
            s.actuators.iter().position(|a| *a == Actuator::Airship),
            ship
        );
        assert!(s.actuators.contains(&Actuator::Rotors));
    }
}
