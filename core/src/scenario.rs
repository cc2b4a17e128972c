//! Scenario files (`scenarios/**/*.toml`): vehicles, initial conditions, topology, leader
//! trajectory and phase schedule, wind, sensor noise, steps, duration, mode, seed, criteria.
//!
//! `Scenario::load` validates everything before any process starts; every error names the
//! file, the line and the field.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::error::FileError;
use crate::locate::line_of;
use crate::params::{MultirotorOverrides, MultirotorParams};
use crate::topology::{toml_error, Topology};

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
    pub airship: Option<crate::scenario_airship::AirshipSpec>,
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
    pub flight_vehicle: crate::params::MultirotorOverrides,
    /// The carriers' suspended-payload control (nodes with `flight = "carrier"`).
    pub payload_control: Option<crate::scenario_payload::PayloadControlSpec>,
    /// `skein batch`: the Monte Carlo over seeds and its criteria on the envelopes.
    pub batch: Option<BatchSpec>,
    /// The LQ differential game's hover stabiliser (nodes with `flight = "lq_game"`).
    pub lq_game: Option<LqGameSpec>,
}

/// `[lq_game]`: the finite-horizon LQ differential game of §3.1.1, for one multi-rotor with a
/// slung point payload: what it feeds back of the cable, the game's γ, the horizon.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LqGameSpec {
    /// `none` (s ∈ R¹²), `virtual` (the payload direction as one link, R¹⁸) or `full` (every
    /// link, R¹²⁺⁶ⁿ; the world then sends the carrier its whole cable).
    pub feedback: String,
    /// The disturbance player's weight ratio γ (§3.1.1.3.1 prints 1.5).
    #[serde(default = "gamma")]
    pub gamma: f64,
    /// Horizon t_f, s (the Riccati equation is integrated back from it).
    #[serde(default = "five")]
    pub tf: f64,
}

fn gamma() -> f64 {
    1.5
}

/// `[batch]`: how `skein batch` samples each run and what it judges on the envelopes.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BatchSpec {
    /// Runs when `--runs` is not given.
    #[serde(default = "thousand")]
    pub runs: usize,
    /// Sampling period of each run's series, s.
    #[serde(default = "tenth")]
    pub sample_dt: f64,
    /// Criteria on the batch's metrics, by name (`{ metric, max | min }`).
    #[serde(default)]
    pub criteria: BTreeMap<String, RuleSpec>,
}

fn thousand() -> usize {
    1000
}
fn tenth() -> f64 {
    0.1
}

/// `[[cable_teams]]`: `vehicles` (one, or m spread 360°/m apart) carry a payload on N-link
/// cables of `links` links, total `length` m, `link_mass` kg each (dissertation §2.1.2–2.1.3),
/// integrated as one coupled system by the Lie-group VI (`integrator = "vi"`, default) or
/// RK4 (`rk4`, plain, the dissertation's baseline; `rk4p` projects onto the manifold each
/// step). `compare` lists integrators run as shadow worlds on the same commands (the VI vs
/// RK4 studies of §2.2.3). A vehicle flying the multi-rotor flight software has real rotors; one
/// flying `flight = "open_loop"` is a lumped mass under a thrust and moment.
///
/// Placement: with `payload_position` the team is laid out from it, every cable straight at
/// `elevation_deg` above the horizontal (the team places its vehicles; `[initial]` is not
/// used for them); without it (one vehicle only) the payload hangs straight below the
/// vehicle's `[initial]` position.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CableTeamSpec {
    pub vehicles: Vec<String>,
    pub links: usize,
    pub length: f64,
    pub link_mass: f64,
    pub payload: PayloadSpec,
    #[serde(default = "vi")]
    pub integrator: String,
    #[serde(default)]
    pub compare: Vec<String>,
    pub payload_position: Option<[f64; 3]>,
    #[serde(default = "straight_down")]
    pub elevation_deg: f64,
    /// A bent start (one-vehicle teams): the links' elevation varies linearly along the cable,
    /// `elevation_deg + bend_deg/2` at the vehicle's end to `elevation_deg − bend_deg/2` at the
    /// payload's (default 0: straight).
    #[serde(default)]
    pub bend_deg: f64,
    #[serde(default)]
    pub vi: ViSpec,
    #[serde(default)]
    pub divergence: DivergenceSpec,
    /// A breakaway at each carrier's end of its cable: when a carrier is lost (and its motors
    /// stop), its cable comes off it and hangs from the payload; the vehicle falls free.
    #[serde(default)]
    pub release_on_loss: bool,
    /// Viscous damping between adjacent links, N m s/rad (a real cable's internal friction;
    /// default 0: the conservative chain of the §2.2.3 studies).
    #[serde(default)]
    pub joint_damping: f64,
}

fn straight_down() -> f64 {
    90.0
}

/// A team's payload: a point mass, or with `inertia` a rigid square plate of `side` m with
/// the cables at its corners (eq. 2.30–2.36).
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PayloadSpec {
    /// m_P, kg.
    pub mass: f64,
    /// Principal inertia diag(J_P), kg m² (rigid payload).
    pub inertia: Option<[f64; 3]>,
    /// Plate side, m (rigid payload; default 1).
    pub side: Option<f64>,
}

/// The VI's Newton iteration.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ViSpec {
    /// Relative tolerance (default 1e-12).
    #[serde(default = "default_tol")]
    pub tol: f64,
    /// Iteration cap (default 25).
    #[serde(default = "default_iter")]
    pub max_iter: usize,
}

impl Default for ViSpec {
    fn default() -> Self {
        Self {
            tol: default_tol(),
            max_iter: default_iter(),
        }
    }
}
fn default_tol() -> f64 {
    1e-12
}
fn default_iter() -> usize {
    25
}

/// When an integrator copy counts as diverged (it keeps running; metrics only).
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DivergenceSpec {
    /// max |‖q‖ − 1| over the links.
    #[serde(default = "default_qdiv")]
    pub q_norm: f64,
    /// Relative energy error (conservative teams only).
    #[serde(default = "default_ediv")]
    pub energy_rel: f64,
    /// Horizontal payload drift from its start, m (for a symmetric team whose payload can
    /// only move vertically).
    pub payload_horizontal: Option<f64>,
}

impl Default for DivergenceSpec {
    fn default() -> Self {
        Self {
            q_norm: default_qdiv(),
            energy_rel: default_ediv(),
            payload_horizontal: None,
        }
    }
}
fn default_qdiv() -> f64 {
    1e-5
}
fn default_ediv() -> f64 {
    1e-2
}

/// A validated cable team: its vehicles' agent indices and its spec.
#[derive(Debug, Clone)]
pub struct CableTeam {
    pub agents: Vec<usize>,
    pub spec: CableTeamSpec,
}

fn vi() -> String {
    "vi".into()
}

/// `[[docks]]`: `guest` rides on `host`, its CG at `at` in the host's body frame (m, FRD,
/// from the host's body origin: the airship's nose).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DockSpec {
    pub guest: String,
    pub host: String,
    pub at: [f64; 3],
}

/// One topology node's vehicle, where it differs from `[vehicle]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NodeSpec {
    pub kind: VehicleKind,
    /// Its flight software (default: the kind's own).
    #[serde(default)]
    pub flight: FlightKind,
}

/// Which flight software a node runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FlightKind {
    /// The kind's own: consensus + SE(3) + allocation for a multi-rotor, the NDI autopilot
    /// for the airship.
    #[default]
    Default,
    /// A cable-team vehicle under constant vertical thrust equal to its share of the team's
    /// weight and no moment (the open-loop law of §2.2.3): a lumped mass, no rotors.
    OpenLoop,
    /// A closed-loop cable-team vehicle under the suspended-payload control of
    /// `[payload_control]` (§3.1.2, §4.1.2): payload wrench, tension distribution, catenary
    /// guidance, cable attitude and geometric control.
    Carrier,
    /// One multi-rotor with a slung point payload under the LQ differential game of
    /// `[lq_game]` (§3.1.1): a gain schedule from the Riccati equation (3.10), law (3.11).
    LqGame,
}

/// One scheduled fault: exactly one of `kill`, `restart`, `stop` (with `for`).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultSpec {
    /// Simulation time, s.
    pub at: f64,
    /// SIGKILL this process (`uavN`, `leader` or `world`).
    pub kill: Option<String>,
    /// Start this agent again with the same id.
    pub restart: Option<String>,
    /// SIGSTOP this process, then SIGCONT after `for` seconds of wall time.
    pub stop: Option<String>,
    #[serde(rename = "for")]
    pub duration: Option<f64>,
}

/// A validated fault action.
#[derive(Debug, Clone, PartialEq)]
pub enum FaultAction {
    Kill(String),
    Restart(String),
    Stop(String, f64),
}

impl FaultSpec {
    pub fn action(&self) -> Option<FaultAction> {
        match (&self.kill, &self.restart, &self.stop) {
            (Some(k), None, None) => Some(FaultAction::Kill(k.clone())),
            (None, Some(r), None) => Some(FaultAction::Restart(r.clone())),
            (None, None, Some(s)) => {
                Some(FaultAction::Stop(s.clone(), self.duration.unwrap_or(0.0)))
            }
            _ => None,
        }
    }
}

fn one() -> u64 {
    1
}

/// Stepping. Both steps in seconds; the control tick must be a whole number of physics steps.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeSpec {
    /// Control tick, s (e.g. 0.01).
    pub control_dt: f64,
    /// Physics step, s (e.g. 0.001).
    pub physics_dt: f64,
    #[serde(default)]
    pub mode: Mode,
    /// Real-time pacing factor (2.0 = twice as fast as wall clock), for `mode = "realtime"`.
    #[serde(default = "onef")]
    pub realtime_factor: f64,
    /// Wall-clock bound, s, after which a silent agent is treated as hung for that tick.
    #[serde(default = "agent_timeout")]
    pub agent_timeout: f64,
    /// Wall-clock bound, s, for every process to come up.
    #[serde(default = "startup_timeout")]
    pub startup_timeout: f64,
}

fn onef() -> f64 {
    1.0
}
fn agent_timeout() -> f64 {
    0.5
}
fn startup_timeout() -> f64 {
    60.0
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    #[default]
    Lockstep,
    Realtime,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TopologySpec {
    /// Graph file, relative to the scenario file.
    pub file: PathBuf,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum VehicleKind {
    Multirotor,
    /// The §2.1.4 airship; needs an `[airship]` section (`params = "airship"`).
    Airship,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleSpec {
    pub kind: VehicleKind,
    /// Named parameter set (`f450`, `slung`).
    pub params: String,
    #[serde(flatten)]
    pub overrides: MultirotorOverrides,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialSpec {
    /// `line` (from `origin` toward East, `spacing` apart, node order), `explicit`
    /// (`positions`) or `slots` (the first phase's formation slots around `origin`).
    #[serde(default = "line")]
    pub layout: String,
    /// Each vehicle starts this far (m, horizontally) from its layout position, in a direction
    /// drawn from the run's seed: the same displacements for every scenario run with that seed.
    #[serde(default)]
    pub scatter: f64,
    #[serde(default = "two")]
    pub spacing: f64,
    /// NED position of the first node, m.
    #[serde(default)]
    pub origin: [f64; 3],
    /// Explicit NED positions, one per topology node, m.
    #[serde(default)]
    pub positions: Vec<[f64; 3]>,
    /// Initial heading, deg.
    #[serde(default)]
    pub yaw_deg: f64,
}

fn line() -> String {
    "line".into()
}
fn two() -> f64 {
    2.0
}

/// Wind: the steady mean air velocity in NED, m/s (the direction the air moves toward), and
/// turbulence over it (`[wind.turbulence]`; none: steady).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WindSpec {
    #[serde(default)]
    pub velocity: [f64; 3],
    #[serde(default)]
    pub turbulence: Option<TurbulenceSpec>,
}

/// `[wind.turbulence]`: `model = "dryden"`, the MIL-F-8785C low-altitude gusts over the mean
/// wind, seeded from `seed` on their own stream, the same at every vehicle (frozen field).
/// `intensity` (`light`, `moderate`, `severe`: W20 = 15, 30, 45 kt) with `altitude` (m, 10 ft
/// to 1000 ft) sets σ and the length scales; `sigma = [σu, σv, σw]` (m/s) replaces the
/// intensity and `length = [Lu, Lv, Lw]` (m) the altitude's scales. `airspeed` (m/s) is the
/// filters' V and `heading_deg` the direction of u (v to its right, w down); they default to
/// the mean wind's horizontal speed and direction (a vehicle holding station in the wind).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TurbulenceSpec {
    pub model: TurbulenceModel,
    pub intensity: Option<TurbulenceIntensity>,
    pub sigma: Option<[f64; 3]>,
    pub length: Option<[f64; 3]>,
    pub altitude: Option<f64>,
    pub airspeed: Option<f64>,
    pub heading_deg: Option<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TurbulenceModel {
    Dryden,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TurbulenceIntensity {
    Light,
    Moderate,
    Severe,
}

/// The low-altitude model's altitudes, m (10 ft to 1000 ft).
pub const TURBULENCE_ALTITUDE: (f64, f64) = (3.048, 304.8);
/// The most gust samples a run may hold (one per physics step, 24 bytes each).
pub const TURBULENCE_MAX_SAMPLES: f64 = 2e7;

impl TurbulenceSpec {
    /// The filters' V: `airspeed`, else the mean wind's horizontal speed.
    pub fn airspeed(&self, mean: [f64; 3]) -> f64 {
        self.airspeed.unwrap_or(mean[0].hypot(mean[1]))
    }

    /// The u axis, rad from North toward East: `heading_deg`, else the mean wind's direction
    /// (North in calm air).
    pub fn heading(&self, mean: [f64; 3]) -> f64 {
        match self.heading_deg {
            Some(h) => h.to_radians(),
            None if mean[0].hypot(mean[1]) > 0.0 => mean[1].atan2(mean[0]),
            None => 0.0,
        }
    }

    /// Validation against the mean wind and the run's physics steps: `Err((field, message))`
    /// with the dotted field under `wind.turbulence.`.
    pub fn check(&self, mean: [f64; 3], steps: f64) -> Result<(), (String, String)> {
        let bad = |f: &str, m: String| Err((format!("wind.turbulence.{f}"), m));
        match (self.intensity, self.sigma) {
            (Some(_), Some(_)) => return bad("sigma", "give intensity or sigma, not both".into()),
            (None, None) => {
                return bad(
                    "intensity",
                    "give intensity (light, moderate, severe) or sigma = [σu, σv, σw]".into(),
                )
            }
            _ => {}
        }
        if let Some(s) = self.sigma.filter(|s| s.iter().any(|x| *x < 0.0)) {
            return bad("sigma", format!("must be >= 0, got {s:?}"));
        }
        if let Some(l) = self.length.filter(|l| l.iter().any(|x| *x <= 0.0)) {
            return bad("length", format!("must be > 0, got {l:?}"));
        }
        let (lo, hi) = TURBULENCE_ALTITUDE;
        match self.altitude {
            Some(h) if !(lo..=hi).contains(&h) => {
                return bad(
                    "altitude",
                    format!("must be in [{lo}, {hi}] m (10 ft to 1000 ft), got {h}"),
                )
            }
            None if self.intensity.is_some() || self.length.is_none() => {
                return bad(
                    "altitude",
                    "needed (m) for the intensity's σ and the length scales, unless sigma and \
                     length are both given"
                        .into(),
                )
            }
            _ => {}
        }
        match self.airspeed {
            Some(v) if v <= 0.0 => return bad("airspeed", format!("must be > 0, got {v}")),
            None if self.airspeed(mean) <= 0.0 => {
                return bad(
                    "airspeed",
                    "needed (> 0, m/s): there is no horizontal mean wind to take it from".into(),
                )
            }
            _ => {}
        }
        if steps > TURBULENCE_MAX_SAMPLES {
            return bad(
                "model",
                format!(
                    "duration / physics_dt = {steps:.0} gust samples; at most \
                     {TURBULENCE_MAX_SAMPLES:.0}"
                ),
            );
        }
        Ok(())
    }
}

/// Sensor noise standard deviations (Gaussian, white, seeded per agent).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoiseSpec {
    /// m.
    #[serde(default)]
    pub position: f64,
    /// m/s.
    #[serde(default)]
    pub velocity: f64,
    /// rad (small rotation about a random axis).
    #[serde(default)]
    pub attitude: f64,
    /// rad/s.
    #[serde(default)]
    pub rate: f64,
    /// What a carrier senses of its payload (Table 4.4): position m, velocity m/s,
    /// attitude rad, body rate rad/s; each carrier draws its own.
    #[serde(default)]
    pub payload_position: f64,
    #[serde(default)]
    pub payload_velocity: f64,
    #[serde(default)]
    pub payload_attitude: f64,
    #[serde(default)]
    pub payload_rate: f64,
}

/// `[sensing]`: `model = "truth+white"` (the default: the sensed state is the truth plus the
/// white `[noise]` of Table 4.4) or `"sensors"`: each multi-rotor carries an IMU, a GNSS
/// receiver of the given `gnss` grade, a barometer and a heading sensor, with correlated
/// errors (world/src/sensing.rs), and flies on its own estimate of its state
/// (agent/src/estimation/eskf.rs). Rates: the IMU, barometer and heading every tick, the GNSS
/// at `gnss_rate` with `gnss_latency`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensingSpec {
    #[serde(default = "truth_white")]
    pub model: String,
    /// `rtk` (≈2 cm), `sbas` (≈0.5 m horizontal, 1 m vertical), `standard` (≈1.5 m, 3 m).
    #[serde(default = "rtk")]
    pub gnss: String,
    /// Hz.
    #[serde(default = "five")]
    pub gnss_rate: f64,
    /// s, a whole number of control ticks.
    #[serde(default = "latency")]
    pub gnss_latency: f64,
}

impl Default for SensingSpec {
    fn default() -> Self {
        Self {
            model: truth_white(),
            gnss: rtk(),
            gnss_rate: five(),
            gnss_latency: latency(),
        }
    }
}

impl SensingSpec {
    /// The vehicles carry sensors and fly on their own estimate.
    pub fn sensors(&self) -> bool {
        self.model == "sensors"
    }
}

fn truth_white() -> String {
    "truth+white".into()
}
fn rtk() -> String {
    "rtk".into()
}
fn five() -> f64 {
    5.0
}
fn latency() -> f64 {
    0.1
}

/// Virtual leader trajectory.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LeaderSpec {
    /// `climb_forward`: climb at `climb_rate` to `altitude`, hold `hold` s, then fly at `speed`
    /// along `heading_deg`; `path`: through timed `points`.
    pub trajectory: String,
    /// `path`: `[t, north, east, altitude]` (s, m, m, m above ground), times increasing;
    /// constant velocity between two points, a hover after the last.
    #[serde(default)]
    pub points: Vec<[f64; 4]>,
    /// NED start, m.
    #[serde(default)]
    pub start: [f64; 3],
    /// m/s.
    #[serde(default = "half")]
    pub climb_rate: f64,
    /// Target altitude above ground (−z), m.
    #[serde(default = "ten")]
    pub altitude: f64,
    /// Wait before climbing, s.
    #[serde(default)]
    pub delay: f64,
    /// Hold at altitude before moving forward, s.
    #[serde(default)]
    pub hold: f64,
    /// Forward speed, m/s.
    #[serde(default)]
    pub speed: f64,
    /// Heading of the forward leg, deg from North.
    #[serde(default)]
    pub heading_deg: f64,
    /// Length of the forward leg, s; the leader then hovers. Default: forever.
    pub forward_time: Option<f64>,
}

fn half() -> f64 {
    0.5
}
fn ten() -> f64 {
    10.0
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FormationSpec {
    /// Nominal spacing between neighbouring agents, m.
    #[serde(default = "two")]
    pub spacing: f64,
    /// Assign agents to the slots of each new shape to minimise the total squared travel from
    /// the previous shape (uav1 keeps the front slot), so transitions do not cross paths. Each
    /// phase's graph is relabelled with the same assignment, which leaves its spectrum intact.
    #[serde(default)]
    pub assign: bool,
    /// Pinning gains g_i of the pinned nodes: `"file"` keeps the topology file's values;
    /// `"in_degree"` sets g_i = d_i, the node's in-degree in each phase's graph (§4.2.2 gives
    /// G = diag{d_1, …, d_N}), so the leader weighs as much as the neighbourhood.
    #[serde(default)]
    pub pin_gain: PinGain,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PinGain {
    #[default]
    File,
    InDegree,
}

impl Default for FormationSpec {
    fn default() -> Self {
        Self {
            spacing: 2.0,
            assign: false,
            pin_gain: PinGain::File,
        }
    }
}

/// One entry of the mission schedule.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhaseSpec {
    /// Start time, s.
    pub at: f64,
    /// Formation shape: `line`, `square`, `circle`, `triangle`.
    pub formation: String,
    /// Topology file for this phase (relative to the scenario); default `[topology].file`.
    pub topology: Option<PathBuf>,
}

/// Flight software gains.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControlSpec {
    /// `consensus`: second-order leader–follower consensus (eq. 4.6–4.9).
    pub law: String,
    /// Position gain k_x, 1/s² (consensus only).
    #[serde(default)]
    pub k_x: f64,
    /// Velocity gain k_v, 1/s (consensus only).
    #[serde(default)]
    pub k_v: f64,
    /// Limit on the commanded acceleration magnitude, m/s².
    #[serde(default = "a_max")]
    pub a_max: f64,
    /// Commanded heading, deg.
    #[serde(default)]
    pub yaw_deg: f64,
    /// Attitude gain k_R per unit inertia, 1/s² (geometric control, §3.1.2).
    #[serde(default = "k_r")]
    pub k_r: f64,
    /// Angular-rate gain k_Ω per unit inertia, 1/s.
    #[serde(default = "k_om")]
    pub k_omega: f64,
    /// Yaw attitude gain, 1/s². Yaw authority comes only from rotor drag torque (k_M), so a
    /// roll/pitch-sized gain would turn attitude noise into large differential thrust.
    #[serde(default = "k_r_yaw")]
    pub k_r_yaw: f64,
    /// Yaw rate gain, 1/s.
    #[serde(default = "k_om_yaw")]
    pub k_omega_yaw: f64,
    /// Run the extended state observer and cancel its disturbance estimate (§4.2.3).
    #[serde(default)]
    pub eso: bool,
    /// ESO bandwidth ω_o, rad/s (all observer poles at −ω_o).
    #[serde(default = "eso_bw")]
    pub eso_bandwidth: f64,
    /// Saturation of the horizontal part of e_x, m (Remark 4.2.4): long transitions at bounded
    /// speed.
    pub e_x_max: Option<f64>,
    /// Collision avoidance: neighbours closer than this push the agent away, m (0 = off).
    #[serde(default)]
    pub avoid_radius: f64,
    /// Gain of the avoidance barrier k_avoid (R/r − 1), m/s² (reached at r = R/2).
    #[serde(default = "k_avoid")]
    pub k_avoid: f64,
    /// Largest commanded tilt, deg: the horizontal part of the thrust vector is clipped so
    /// the vertical part is never traded away.
    #[serde(default = "tilt_max")]
    pub tilt_max_deg: f64,
    /// Smallest commanded vertical thrust, as a fraction of g: rotors never idle, so moment
    /// authority stays (an upward disturbance estimate can otherwise cancel most of g).
    #[serde(default = "thrust_min")]
    pub thrust_min_g: f64,
    /// Time constant of the first-order low-pass on the commanded acceleration before the
    /// attitude loop, s (0: none). Zero-mean sensor noise passed through the consensus sums
    /// becomes rotor-speed jitter, and through ω = √(f/k_F) and the motor lag a steady loss
    /// of thrust (E[√f] < √E[f]): hover8 sagged 14 cm on its shipped noise. 0.05 s (20 rad/s,
    /// under the 30 rad/s attitude loop, over the formation modes) removes it (0.6 cm).
    #[serde(default = "acc_filter")]
    pub acc_filter_tau: f64,
}

fn acc_filter() -> f64 {
    0.05
}

fn tilt_max() -> f64 {
    35.0
}

fn thrust_min() -> f64 {
    0.3
}

fn k_avoid() -> f64 {
    4.0
}

fn eso_bw() -> f64 {
    5.0
}

fn k_r_yaw() -> f64 {
    36.0
}
fn k_om_yaw() -> f64 {
    8.4
}

fn a_max() -> f64 {
    5.0
}
fn k_r() -> f64 {
    900.0
}
fn k_om() -> f64 {
    42.0
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LossPolicy {
    #[default]
    MotorsOff,
    HoldLast,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldSpec {
    #[serde(default)]
    pub on_agent_loss: LossPolicy,
    /// Ground contact (flat at z = 0 NED unless `terrain` is given).
    #[serde(default = "yes")]
    pub ground: bool,
    /// A height-field file (relative to the scenario): the ground's height over a grid (see
    /// [`TerrainGrid`]).
    #[serde(default)]
    pub terrain: Option<PathBuf>,
}

/// A height-field file: `origin = [x, y]` (NED m of sample (0, 0)), `spacing` (m), and
/// `heights` (rows along x, columns along y, m above z = 0); bilinear in between.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TerrainGrid {
    pub origin: [f64; 2],
    pub spacing: f64,
    pub heights: Vec<Vec<f64>>,
}

impl TerrainGrid {
    /// Lowest and highest height, m.
    pub fn height_range(&self) -> (f64, f64) {
        self.heights
            .iter()
            .flatten()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |a, &h| {
                (a.0.min(h), a.1.max(h))
            })
    }

    /// Read and validate a height-field file; errors name the file, line and field.
    pub fn load(path: &Path) -> Result<Self, FileError> {
        let src = crate::locate::read_source(path)?;
        Self::parse(&src, path)
    }

    /// [`TerrainGrid::load`] of `src` as if read from `path`.
    pub fn parse(src: &str, path: &Path) -> Result<Self, FileError> {
        let g: Self = toml::from_str(src).map_err(|e| toml_error(path, src, &e))?;
        let err = |field: &str, message: String| FileError {
            file: path.to_path_buf(),
            line: line_of(src, field),
            field: field.to_string(),
            message,
        };
        if let Some(k) = g.origin.iter().position(|v| !v.is_finite()) {
            return Err(err("origin", format!("origin[{k}] is not finite")));
        }
        if !(g.spacing.is_finite() && g.spacing > 0.0) {
            return Err(err("spacing", format!("must be > 0, got {}", g.spacing)));
        }
        let ny = g.heights.first().map_or(0, Vec::len);
        if g.heights.len() < 2 || ny < 2 {
            return Err(err("heights", "need at least 2 × 2 samples".into()));
        }
        for (i, r) in g.heights.iter().enumerate() {
            if r.len() != ny {
                return Err(err(
                    "heights",
                    format!("row {i} has {} values, row 0 has {ny}", r.len()),
                ));
            }
            if let Some(j) = r.iter().position(|v| !v.is_finite()) {
                return Err(err("heights", format!("heights[{i}][{j}] is not finite")));
            }
        }
        Ok(g)
    }
}

impl Default for WorldSpec {
    fn default() -> Self {
        Self {
            on_agent_loss: LossPolicy::MotorsOff,
            ground: true,
            terrain: None,
        }
    }
}

fn yes() -> bool {
    true
}

/// How neighbour shares travel.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ShareRoute {
    /// Shares ride on the command to the world, which delivers each agent's in-neighbour
    /// shares (and the leader, to pinned agents) inside its next state message: one message
    /// each way per agent per tick, and the world is where links can be degraded.
    #[default]
    World,
    /// Agents publish `share/<id>` and subscribe to their in-neighbours' share keys and, when
    /// pinned, to `leader/state`.
    Direct,
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NetworkSpec {
    #[serde(default)]
    pub shares: ShareRoute,
    /// Probability that a share is lost on an edge, per tick (world route only).
    #[serde(default)]
    pub loss: f64,
    /// Extra delay of every edge, ticks, on top of the one-tick lockstep delay.
    #[serde(default)]
    pub delay: u32,
    /// Per-edge overrides.
    #[serde(default)]
    pub links: Vec<LinkSpec>,
}

/// Loss and delay of the edge `from → to` (what `to` hears from `from`).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkSpec {
    pub from: String,
    pub to: String,
    pub loss: Option<f64>,
    pub delay: Option<u32>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecordingSpec {
    /// Write `recording.rrd`.
    #[serde(default = "yes")]
    pub rerun: bool,
    /// Log to rerun every this many ticks.
    #[serde(default = "onep")]
    pub every: u64,
    /// Agents also record their own estimates (`agents/<id>.rrd`, same recording id).
    #[serde(default)]
    pub agents: bool,
    /// Write a `metrics.csv` row every this many ticks (summary metrics use every tick).
    #[serde(default = "onep")]
    pub csv_every: u64,
}

fn onep() -> u64 {
    1
}

impl Default for RecordingSpec {
    fn default() -> Self {
        Self {
            rerun: true,
            every: 1,
            agents: false,
            csv_every: 1,
        }
    }
}

/// `[criteria]`: every criterion in the one generic form, `name = { metric = "…", max = … }`
/// (or `min`), on any metric of `summary.toml`; a metric that produced no data fails. Beside
/// them, the parameters of the settle-time metrics.
#[derive(Debug, Clone, Default, Deserialize)]
pub struct CriteriaSpec {
    /// Band on the worst formation error that counts as settled, m (default 0.5).
    pub settle_band: Option<f64>,
    /// Settling band as a fraction of the transient's peak excursion (0.05 = 5% settling);
    /// the band is the larger of this and `settle_band`.
    pub settle_fraction: Option<f64>,
    /// Each phase after the first has a settle-time limit of this many time constants 1/σ of
    /// its graph's slowest H* mode (eq. 4.10): 4 is the 2% settling time of that mode.
    pub settle_time_constants: Option<f64>,
    /// An absolute cap on every phase's settle-time limit, s.
    pub max_settle_time: Option<f64>,
    /// The criteria, by name.
    #[serde(flatten)]
    pub rules: BTreeMap<String, RuleSpec>,
}

/// One generic criterion: `metric` must stay at most `max`, or at least `min`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RuleSpec {
    pub metric: String,
    pub max: Option<f64>,
    pub min: Option<f64>,
}

impl RuleSpec {
    /// Judge a metric's value: `(limit, pass)`. NaN (no data) fails.
    pub fn judge(&self, v: f64) -> (f64, bool) {
        match (self.max, self.min) {
            (Some(l), _) => (l, v <= l),
            (_, Some(l)) => (l, v >= l),
            _ => (f64::NAN, false),
        }
    }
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
    /// `[world] terrain`, loaded.
    pub terrain: Option<TerrainGrid>,
    /// The multi-rotor flight software's own parameters (`[flight_vehicle]` over `[vehicle]`).
    pub flight_vehicle: MultirotorParams,
    /// Per phase: the formation slot each agent occupies.
    pub slots: Vec<Vec<usize>>,
    /// Per phase: the shape's slot offsets Δ (NED).
    slot_offsets: Vec<Vec<crate::math::Vec3>>,
}

impl Scenario {
    pub fn load(path: &Path) -> Result<Self, FileError> {
        let src = crate::locate::read_source(path)?;
        Self::parse(&src, path)
    }

    pub fn parse(src: &str, path: &Path) -> Result<Self, FileError> {
        let err = |field: &str, message: String| FileError {
            file: path.to_path_buf(),
            line: line_of(src, field),
            field: field.to_string(),
            message,
        };
        if src.trim().is_empty() {
            return Err(err("name", "file is empty".into()));
        }
        let value: toml::Value = toml::from_str(src).map_err(|e| toml_error(path, src, &e))?;
        if let Some(field) = crate::locate::first_non_finite(&value, String::new()) {
            return Err(err(&field, "NaN or infinite number".into()));
        }
        let raw: RawScenario = toml::from_str(src).map_err(|e| toml_error(path, src, &e))?;

        let pos = |field: &str, v: f64| -> Result<(), FileError> {
            if v > 0.0 {
                Ok(())
            } else {
                Err(err(field, format!("must be > 0, got {v}")))
            }
        };
        pos("duration", raw.duration)?;
        pos("time.control_dt", raw.time.control_dt)?;
        pos("time.physics_dt", raw.time.physics_dt)?;
        pos("time.realtime_factor", raw.time.realtime_factor)?;
        pos("time.agent_timeout", raw.time.agent_timeout)?;
        pos("time.startup_timeout", raw.time.startup_timeout)?;
        let ratio = raw.time.control_dt / raw.time.physics_dt;
        let substeps = ratio.round();
        if substeps < 1.0 || (ratio - substeps).abs() > 1e-9 * ratio.max(1.0) {
            return Err(err(
                "time.physics_dt",
                format!("control_dt / physics_dt must be a whole number >= 1, got {ratio}"),
            ));
        }
        let ticks = (raw.duration / raw.time.control_dt).round() as u64;

        let airship = raw.vehicle.kind == VehicleKind::Airship;
        // No node flies consensus (an airship world, or a study of open-loop cable vehicles):
        // `[control]` needs no consensus gains.
        let no_consensus = airship
            || (!raw.nodes.is_empty()
                && raw.nodes.values().all(|n| {
                    n.kind == VehicleKind::Airship
                        || matches!(
                            n.flight,
                            FlightKind::OpenLoop | FlightKind::Carrier | FlightKind::LqGame
                        )
                }));
        if airship {
            let Some(a) = &raw.airship else {
                return Err(err(
                    "vehicle.kind",
                    "kind = \"airship\" needs an [airship] section".into(),
                ));
            };
            if raw.vehicle.params != "airship" {
                return Err(err(
                    "vehicle.params",
                    format!(
                        "unknown airship parameter set {:?}; known: [\"airship\"]",
                        raw.vehicle.params
                    ),
                ));
            }
            match raw.control.law.as_str() {
                "ndi" => {}
                "lqr" if a.autopilot.is_some() => {}
                "lqr" => return Err(err(
                    "control.law",
                    "the LQR flies forward flight only: it needs [airship.autopilot] (take-off \
                         and landing are the NDI's)"
                        .into(),
                )),
                other => {
                    return Err(err(
                        "control.law",
                        format!("unknown airship law {other:?}; known: ndi, lqr"),
                    ))
                }
            }
            a.check().map_err(|(f, m)| err(&f, m))?;
        } else if let Some(a) = &raw.airship {
            // A mixed world: the airship node is named under [nodes] (checked below).
            a.check().map_err(|(f, m)| err(&f, m))?;
        }
        let params = if airship {
            "f450"
        } else {
            raw.vehicle.params.as_str()
        };
        let Some(base) = MultirotorParams::named(params) else {
            return Err(err(
                "vehicle.params",
                format!(
                    "unknown parameter set {:?}; known: {:?}",
                    raw.vehicle.params,
                    MultirotorParams::NAMES
                ),
            ));
        };
        // The world's vehicle and the flight software's own view of it pass the same checks.
        let check_vehicle = |sec: &str, v: &MultirotorParams| -> Result<(), FileError> {
            for (f, x) in [
                ("mass", v.mass),
                ("arm_length", v.arm_length),
                ("k_f", v.k_f),
                ("k_m", v.k_m),
                ("max_rpm", v.max_rpm),
                ("motor_tau", v.motor_tau),
            ] {
                pos(&format!("{sec}.{f}"), x)?;
            }
            for (f, x) in [("k_d", v.k_d), ("k_z", v.k_z), ("k_h", v.k_h)] {
                if x < 0.0 {
                    return Err(err(&format!("{sec}.{f}"), format!("must be >= 0, got {x}")));
                }
            }
            let j = crate::math::Mat3::from_fn(|r, c| v.inertia[r][c]);
            if (j - j.transpose()).amax() > 1e-12 || j.symmetric_eigenvalues().min() <= 0.0 {
                return Err(err(
                    &format!("{sec}.inertia"),
                    "inertia must be symmetric positive definite".into(),
                ));
            }
            Ok(())
        };
        let vehicle = raw.vehicle.overrides.apply(base);
        check_vehicle("vehicle", &vehicle)?;
        let flight_vehicle = raw.flight_vehicle.apply(vehicle);
        check_vehicle("flight_vehicle", &flight_vehicle)?;

        let dir = path.parent().unwrap_or(Path::new("."));
        let load_topo = |field: &str, rel: &Path| -> Result<Topology, FileError> {
            let p = dir.join(rel);
            if !p.is_file() {
                return Err(err(
                    field,
                    format!("topology file {} not found (or not a file)", p.display()),
                ));
            }
            Topology::load(&p)
        };
        let topology = load_topo("topology.file", &raw.topology.file)?;

        let n = topology.len();
        match raw.initial.layout.as_str() {
            "line" => pos("initial.spacing", raw.initial.spacing)?,
            "slots" => {}
            "explicit" => {
                if raw.initial.positions.len() != n {
                    return Err(err(
                        "initial.positions",
                        format!(
                            "{} positions for {n} topology nodes",
                            raw.initial.positions.len()
                        ),
                    ));
                }
            }
            other => {
                return Err(err(
                    "initial.layout",
                    format!("unknown layout {other:?}; use line, slots or explicit"),
                ))
            }
        }
        if !(raw.initial.scatter.is_finite() && raw.initial.scatter >= 0.0) {
            return Err(err(
                "initial.scatter",
                format!("must be a distance >= 0 m, got {}", raw.initial.scatter),
            ));
        }
        match raw.leader.trajectory.as_str() {
            "climb_forward" => {}
            "path" => {
                let p = &raw.leader.points;
                if p.is_empty() || p.windows(2).any(|w| w[1][0] <= w[0][0]) {
                    return Err(err(
                        "leader.points",
                        "a path needs points with strictly increasing times".into(),
                    ));
                }
            }
            other => {
                return Err(err(
                    "leader.trajectory",
                    format!("unknown trajectory {other:?}; known: climb_forward, path"),
                ))
            }
        }
        pos("leader.climb_rate", raw.leader.climb_rate)?;
        if let Some(f) = raw.leader.forward_time {
            pos("leader.forward_time", f)?;
        }
        if raw.leader.speed < 0.0 || raw.leader.delay < 0.0 || raw.leader.hold < 0.0 {
            return Err(err(
                "leader.speed",
                "speed, delay and hold must be >= 0".into(),
            ));
        }
        pos("formation.spacing", raw.formation.spacing)?;
        if !no_consensus && raw.control.law != "consensus" {
            return Err(err(
                "control.law",
                format!("unknown law {:?}; known: consensus", raw.control.law),
            ));
        }
        for (f, v) in [
            (
                "control.k_x",
                if no_consensus { 1.0 } else { raw.control.k_x },
            ),
            (
                "control.k_v",
                if no_consensus { 1.0 } else { raw.control.k_v },
            ),
            ("control.a_max", raw.control.a_max),
            ("control.k_r", raw.control.k_r),
            ("control.k_omega", raw.control.k_omega),
            ("control.k_r_yaw", raw.control.k_r_yaw),
            ("control.k_omega_yaw", raw.control.k_omega_yaw),
            ("control.eso_bandwidth", raw.control.eso_bandwidth),
            ("control.e_x_max", raw.control.e_x_max.unwrap_or(1.0)),
            ("control.thrust_min_g", raw.control.thrust_min_g),
        ] {
            pos(f, v)?;
        }
        let c = &raw.control;
        if !(c.tilt_max_deg > 0.0 && c.tilt_max_deg < 90.0) {
            return Err(err(
                "control.tilt_max_deg",
                format!("must be in (0, 90), got {}", c.tilt_max_deg),
            ));
        }
        if c.thrust_min_g > 1.0 {
            return Err(err(
                "control.thrust_min_g",
                format!("must be <= 1 (a floor above hover), got {}", c.thrust_min_g),
            ));
        }
        if c.avoid_radius < 0.0 || c.k_avoid < 0.0 {
            let f = if c.avoid_radius < 0.0 {
                "control.avoid_radius"
            } else {
                "control.k_avoid"
            };
            return Err(err(f, "must be >= 0".into()));
        }
        if let Some(fr) = raw
            .criteria
            .settle_fraction
            .filter(|f| !(0.0..1.0).contains(f))
        {
            return Err(err(
                "criteria.settle_fraction",
                format!("must be in [0, 1), got {fr}"),
            ));
        }
        for (name, r) in &raw.criteria.rules {
            let f = format!("criteria.{name}");
            match (r.max, r.min) {
                (Some(v), None) | (None, Some(v)) if v.is_finite() => {}
                (Some(_), Some(_)) | (None, None) => {
                    return Err(err(&f, "give exactly one of max or min".into()))
                }
                _ => return Err(err(&f, "the limit must be finite".into())),
            }
        }
        for (f, v) in [
            (
                "criteria.settle_time_constants",
                raw.criteria.settle_time_constants,
            ),
            ("criteria.max_settle_time", raw.criteria.max_settle_time),
        ] {
            if let Some(v) = v.filter(|v| *v <= 0.0) {
                return Err(err(f, format!("must be > 0, got {v}")));
            }
        }
        let sn = &raw.sensing;
        if sn.model != "truth+white" && sn.model != "sensors" {
            return Err(err(
                "sensing.model",
                format!("unknown model {:?}; known: truth+white, sensors", sn.model),
            ));
        }
        if !["rtk", "sbas", "standard"].contains(&sn.gnss.as_str()) {
            return Err(err(
                "sensing.gnss",
                format!("unknown grade {:?}; known: rtk, sbas, standard", sn.gnss),
            ));
        }
        if !(sn.gnss_rate > 0.0 && sn.gnss_rate <= 1.0 / raw.time.control_dt) {
            return Err(err(
                "sensing.gnss_rate",
                format!(
                    "must be in (0, {}] Hz, got {}",
                    1.0 / raw.time.control_dt,
                    sn.gnss_rate
                ),
            ));
        }
        if !(sn.gnss_latency >= 0.0 && sn.gnss_latency < 2.0) {
            return Err(err("sensing.gnss_latency", "must be in [0, 2) s".into()));
        }
        for (f, v) in [
            ("noise.position", raw.noise.position),
            ("noise.velocity", raw.noise.velocity),
            ("noise.attitude", raw.noise.attitude),
            ("noise.rate", raw.noise.rate),
        ] {
            if v < 0.0 {
                return Err(err(f, format!("must be >= 0, got {v}")));
            }
        }
        if let Some(t) = &raw.wind.turbulence {
            t.check(raw.wind.velocity, raw.duration / raw.time.physics_dt)
                .map_err(|(f, m)| err(&f, m))?;
        }
        if raw.recording.every == 0 {
            return Err(err("recording.every", "must be >= 1".into()));
        }
        if raw.recording.csv_every == 0 {
            return Err(err("recording.csv_every", "must be >= 1".into()));
        }

        let mut phases = raw.phases.clone();
        if phases.is_empty() {
            phases.push(PhaseSpec {
                at: 0.0,
                formation: "line".into(),
                topology: None,
            });
        }
        let mut phase_topologies = Vec::new();
        let mut last = f64::NEG_INFINITY;
        for (k, ph) in phases.iter().enumerate() {
            if ph.at < 0.0 || ph.at <= last {
                return Err(err(
                    &format!("phases[{k}].at"),
                    "phase times must be >= 0 and increasing".into(),
                ));
            }
            last = ph.at;
            if !crate::formation::SHAPES.contains(&ph.formation.as_str()) {
                return Err(err(
                    &format!("phases[{k}].formation"),
                    format!(
                        "unknown formation {:?}; known: {:?}",
                        ph.formation,
                        crate::formation::SHAPES
                    ),
                ));
            }
            let t = match &ph.topology {
                Some(f) => {
                    let t = load_topo(&format!("phases[{k}].topology"), f)?;
                    if t.nodes != topology.nodes {
                        return Err(err(
                            &format!("phases[{k}].topology"),
                            format!(
                                "{} has other nodes than {}",
                                t.file.display(),
                                topology.file.display()
                            ),
                        ));
                    }
                    t
                }
                None => topology.clone(),
            };
            phase_topologies.push(t);
        }
        if phases[0].at > 0.0 {
            return Err(err(
                "phases[0].at",
                "the first phase must start at 0".into(),
            ));
        }

        for (k, f) in raw.faults.iter().enumerate() {
            let field = |s: &str| format!("faults[{k}].{s}");
            if f.at < 0.0 {
                return Err(err(&field("at"), format!("must be >= 0, got {}", f.at)));
            }
            let Some(action) = f.action() else {
                return Err(err(
                    &field("at"),
                    "give exactly one of kill, restart, stop".into(),
                ));
            };
            let (name, target) = match &action {
                FaultAction::Kill(t) => ("kill", t),
                FaultAction::Restart(t) => ("restart", t),
                FaultAction::Stop(t, d) => {
                    if *d <= 0.0 {
                        return Err(err(&field("for"), "stop needs `for` > 0 (seconds)".into()));
                    }
                    ("stop", t)
                }
            };
            let known = topology.index_of(target).is_some()
                || (target == "leader" && !matches!(action, FaultAction::Restart(_)))
                || (target == "world" && matches!(action, FaultAction::Kill(_)));
            if !known {
                return Err(err(
                    &field(name),
                    format!("unknown process {target:?} for {name}"),
                ));
            }
        }

        let net = &raw.network;
        let degraded = net.loss > 0.0 || net.delay > 0 || !net.links.is_empty();
        if degraded && net.shares == ShareRoute::Direct {
            return Err(err(
                "network.shares",
                "link loss and delay need shares = \"world\"".into(),
            ));
        }
        if !(0.0..=1.0).contains(&net.loss) {
            return Err(err(
                "network.loss",
                format!("must be in [0, 1], got {}", net.loss),
            ));
        }
        for (k, l) in net.links.iter().enumerate() {
            for (f, id) in [("from", &l.from), ("to", &l.to)] {
                if topology.index_of(id).is_none() {
                    return Err(err(
                        &format!("network.links[{k}].{f}"),
                        format!("unknown node {id:?}"),
                    ));
                }
            }
            if let Some(p) = l.loss.filter(|p| !(0.0..=1.0).contains(p)) {
                return Err(err(
                    &format!("network.links[{k}].loss"),
                    format!("must be in [0, 1], got {p}"),
                ));
            }
        }

        let mut raw = raw;
        raw.phases = phases.clone();
        let n = topology.len();
        let yaw = raw.leader.heading_deg.to_radians();
        // A relaying airship's slot is the leader's point (its share is its leader estimate);
        // the shape is laid out over the other nodes.
        let relay = raw
            .airship
            .as_ref()
            .filter(|a| a.mission.relay_leader)
            .and_then(|_| {
                topology.nodes.iter().position(|id| {
                    raw.nodes.get(id).map_or(raw.vehicle.kind, |n| n.kind) == VehicleKind::Airship
                })
            });
        let slot_offsets: Vec<Vec<crate::math::Vec3>> = phases
            .iter()
            .map(|p| {
                let m = n - usize::from(relay.is_some());
                let mut o: Vec<crate::math::Vec3> =
                    crate::formation::offsets(&p.formation, m, raw.formation.spacing)
                        .iter()
                        .map(|o| crate::formation::to_ned(o, yaw))
                        .collect();
                if let Some(k) = relay {
                    o.insert(k, crate::math::Vec3::zeros());
                }
                o
            })
            .collect();
        let mut slots: Vec<Vec<usize>> = vec![(0..n).collect()];
        for k in 1..phases.len() {
            let prev: Vec<crate::math::Vec3> = (0..n)
                .map(|i| slot_offsets[k - 1][slots[k - 1][i]])
                .collect();
            let s = if raw.formation.assign {
                crate::formation::assign(&prev, &slot_offsets[k])
            } else {
                (0..n).collect()
            };
            slots.push(s);
        }
        let phase_topologies = phase_topologies
            .iter()
            .zip(&slots)
            .map(|(t, s)| {
                let mut t = t.relabelled(s);
                if raw.formation.pin_gain == PinGain::InDegree {
                    for i in 0..t.len() {
                        if t.pin[i] > 0.0 {
                            t.pin[i] = t.in_nbrs[i].iter().map(|&(_, a)| a).sum::<f64>().max(1.0);
                        }
                    }
                }
                t
            })
            .collect();
        // Per-node kinds: every [nodes] entry names a node, and one [airship] section flies
        // exactly one airship.
        for id in raw.nodes.keys() {
            if !topology.nodes.contains(id) {
                return Err(err(
                    &format!("nodes.{id}"),
                    format!("no node {id:?} in {}", topology.file.display()),
                ));
            }
        }
        let kinds: Vec<VehicleKind> = topology
            .nodes
            .iter()
            .map(|id| raw.nodes.get(id).map_or(raw.vehicle.kind, |n| n.kind))
            .collect();
        let ships: Vec<&String> = topology
            .nodes
            .iter()
            .zip(&kinds)
            .filter(|(_, k)| **k == VehicleKind::Airship)
            .map(|(id, _)| id)
            .collect();
        if ships.len() > 1 {
            return Err(err(
                "nodes",
                format!("one [airship] section flies one airship, but {ships:?} are airships"),
            ));
        }
        match (ships.first(), raw.airship.is_some()) {
            (Some(id), false) => {
                return Err(err(
                    &format!("nodes.{id}.kind"),
                    "an airship node needs an [airship] section".into(),
                ))
            }
            (None, true) => {
                return Err(err(
                    "airship",
                    "[airship] needs an airship: vehicle.kind or [nodes.<id>] kind = \"airship\""
                        .into(),
                ))
            }
            _ => {}
        }
        // Docks: an F450 guest on the airship host, each guest once.
        let mut docks = Vec::with_capacity(raw.docks.len());
        for (k, d) in raw.docks.iter().enumerate() {
            let f = |x: &str| format!("docks[{k}].{x}");
            let idx = |id: &str, field: &str| {
                topology
                    .nodes
                    .iter()
                    .position(|n| n == id)
                    .ok_or_else(|| err(&f(field), format!("no node {id:?} in the topology")))
            };
            let (g, h) = (idx(&d.guest, "guest")?, idx(&d.host, "host")?);
            if kinds[h] != VehicleKind::Airship {
                return Err(err(&f("host"), "a dock's host must be the airship".into()));
            }
            if kinds[g] != VehicleKind::Multirotor {
                return Err(err(
                    &f("guest"),
                    "a dock's guest must be a multi-rotor".into(),
                ));
            }
            if docks.iter().any(|&(gg, _, _)| gg == g) {
                return Err(err(&f("guest"), format!("{} is docked twice", d.guest)));
            }
            docks.push((g, h, d.at));
        }
        let flights: Vec<FlightKind> = topology
            .nodes
            .iter()
            .map(|id| raw.nodes.get(id).map_or(FlightKind::Default, |n| n.flight))
            .collect();
        let flown = (0..kinds.len())
            .any(|i| kinds[i] == VehicleKind::Multirotor && flights[i] == FlightKind::Default);
        if flown && no_consensus {
            // Some node left out of [nodes] flies consensus after all.
            if raw.control.law != "consensus" {
                return Err(err(
                    "control.law",
                    format!("unknown law {:?}; known: consensus", raw.control.law),
                ));
            }
            pos("control.k_x", raw.control.k_x)?;
            pos("control.k_v", raw.control.k_v)?;
        }
        let mut cable_teams: Vec<CableTeam> = Vec::with_capacity(raw.cable_teams.len());
        for (k, t) in raw.cable_teams.iter().enumerate() {
            let f = |x: &str| format!("cable_teams[{k}].{x}");
            if t.vehicles.is_empty() {
                return Err(err(&f("vehicles"), "a team needs a vehicle".into()));
            }
            let mut agents = Vec::with_capacity(t.vehicles.len());
            for v in &t.vehicles {
                let Some(i) = topology.nodes.iter().position(|n| n == v) else {
                    return Err(err(
                        &f("vehicles"),
                        format!("no node {v:?} in the topology"),
                    ));
                };
                if kinds[i] != VehicleKind::Multirotor || docks.iter().any(|d| d.0 == i) {
                    return Err(err(
                        &f("vehicles"),
                        format!("{v}: a cable team's vehicle is a free multi-rotor"),
                    ));
                }
                if agents.contains(&i) || cable_teams.iter().any(|c| c.agents.contains(&i)) {
                    return Err(err(&f("vehicles"), format!("{v} is in a team twice")));
                }
                agents.push(i);
            }
            if t.links == 0 {
                return Err(err(&f("links"), "must be at least 1".into()));
            }
            for (x, v) in [
                ("length", t.length),
                ("link_mass", t.link_mass),
                ("payload.mass", t.payload.mass),
            ] {
                if v.is_nan() || v <= 0.0 {
                    return Err(err(&f(x), format!("must be > 0, got {v}")));
                }
            }
            if let Some(j) = t.payload.inertia {
                if j.iter().any(|v| *v <= 0.0) {
                    return Err(err(&f("payload.inertia"), "must be > 0".into()));
                }
                if agents.len() < 2 {
                    return Err(err(
                        &f("payload.inertia"),
                        "a rigid payload hangs from two or more vehicles".into(),
                    ));
                }
                if t.payload.side.is_some_and(|s| s <= 0.0) {
                    return Err(err(&f("payload.side"), "must be > 0".into()));
                }
            } else if t.payload.side.is_some() {
                return Err(err(
                    &f("payload.side"),
                    "a point payload has no side (give `inertia` for a rigid plate)".into(),
                ));
            }
            for n in std::iter::once(&t.integrator).chain(&t.compare) {
                if !["vi", "rk4", "rk4p"].contains(&n.as_str()) {
                    let field = if *n == t.integrator {
                        "integrator"
                    } else {
                        "compare"
                    };
                    return Err(err(
                        &f(field),
                        format!(
                            "unknown integrator {n:?}; known: vi, rk4 (plain, the \
                             dissertation's), rk4p (projected onto the manifold)"
                        ),
                    ));
                }
            }
            let mut all: Vec<&String> = std::iter::once(&t.integrator).chain(&t.compare).collect();
            all.sort();
            all.dedup();
            if all.len() != 1 + t.compare.len() {
                return Err(err(&f("compare"), "each integrator once".into()));
            }
            if !(t.elevation_deg > 0.0 && t.elevation_deg <= 90.0) {
                return Err(err(
                    &f("elevation_deg"),
                    format!("must be in (0, 90], got {}", t.elevation_deg),
                ));
            }
            let (hi, lo) = (
                t.elevation_deg + 0.5 * t.bend_deg,
                t.elevation_deg - 0.5 * t.bend_deg,
            );
            if !(lo > 0.0 && hi <= 90.0) {
                return Err(err(
                    &f("bend_deg"),
                    format!(
                        "the ends' elevations elevation_deg ± bend_deg/2 must be in (0, 90], got {lo} and {hi}"
                    ),
                ));
            }
            if t.bend_deg != 0.0 && agents.len() > 1 {
                return Err(err(&f("bend_deg"), "only for a one-vehicle team".into()));
            }
            if t.payload_position.is_none() && (agents.len() > 1 || t.elevation_deg != 90.0) {
                return Err(err(
                    &f("payload_position"),
                    "needed to lay out a team of several vehicles or slanted cables".into(),
                ));
            }
            if t.joint_damping.is_nan() || t.joint_damping < 0.0 {
                return Err(err(&f("joint_damping"), "must be >= 0".into()));
            }
            if t.vi.tol.is_nan() || t.vi.tol <= 0.0 || t.vi.max_iter == 0 {
                return Err(err(&f("vi"), "tol must be > 0 and max_iter ≥ 1".into()));
            }
            let lumped = agents
                .iter()
                .filter(|&&i| flights[i] == FlightKind::OpenLoop);
            if lumped.count() % agents.len() != 0 {
                return Err(err(
                    &f("vehicles"),
                    "a team's vehicles are all open loop or all closed loop".into(),
                ));
            }
            cable_teams.push(CableTeam {
                agents,
                spec: t.clone(),
            });
        }
        for (i, fk) in flights.iter().enumerate() {
            if *fk == FlightKind::OpenLoop && !cable_teams.iter().any(|c| c.agents.contains(&i)) {
                return Err(err(
                    &format!("nodes.{}.flight", topology.nodes[i]),
                    "open_loop flies a cable-team vehicle; this node is in no team".into(),
                ));
            }
        }
        let carriers: Vec<usize> = (0..flights.len())
            .filter(|&i| flights[i] == FlightKind::Carrier)
            .collect();
        if let Some(&i) = carriers.first() {
            let field = format!("nodes.{}.flight", topology.nodes[i]);
            let Some(pc) = &raw.payload_control else {
                return Err(err(
                    &field,
                    "a carrier flies the [payload_control] section; there is none".into(),
                ));
            };
            pc.check().map_err(|(f, m)| err(&f, m))?;
            // One payload, one desired trajectory: every carrier is in the same team, and
            // the whole team carries.
            let team = cable_teams.iter().find(|c| c.agents.contains(&i));
            let ok = team.is_some_and(|t| {
                t.agents.len() == carriers.len() && carriers.iter().all(|c| t.agents.contains(c))
            });
            if !ok {
                return Err(err(
                    &field,
                    "every carrier is in one cable team, and every vehicle of that team is a carrier"
                        .into(),
                ));
            }
        }
        if let Some(i) = (0..flights.len()).find(|&i| flights[i] == FlightKind::LqGame) {
            let field = format!("nodes.{}.flight", topology.nodes[i]);
            let Some(lq) = &raw.lq_game else {
                return Err(err(
                    &field,
                    "lq_game flies the [lq_game] section; there is none".into(),
                ));
            };
            if !["none", "virtual", "full"].contains(&lq.feedback.as_str()) {
                return Err(err(
                    "lq_game.feedback",
                    format!(
                        "unknown feedback {:?}; known: none, virtual, full",
                        lq.feedback
                    ),
                ));
            }
            if lq.gamma.is_nan() || lq.gamma <= 0.0 || lq.tf.is_nan() || lq.tf <= 0.0 {
                return Err(err("lq_game.gamma", "gamma and tf must be > 0".into()));
            }
            let single = cable_teams
                .iter()
                .find(|c| c.agents.contains(&i))
                .is_some_and(|t| {
                    t.agents.len() == 1
                        && t.spec.payload.inertia.is_none()
                        && t.spec.links <= crate::msg::MAX_LINKS
                });
            if !single {
                return Err(err(
                    &field,
                    format!(
                        "lq_game flies one vehicle with a point payload on at most {} links",
                        crate::msg::MAX_LINKS
                    ),
                ));
            }
        }
        if let Some(a) = &raw.airship {
            for (k, r) in a.mission.release.iter().enumerate() {
                let ok = topology
                    .nodes
                    .iter()
                    .position(|n| *n == r.guest)
                    .is_some_and(|g| docks.iter().any(|&(gg, _, _)| gg == g));
                if !ok {
                    return Err(err(
                        &format!("airship.mission.release[{k}].guest"),
                        format!("{:?} is not docked on the airship", r.guest),
                    ));
                }
            }
        }
        let terrain = match &raw.world.terrain {
            Some(rel) => {
                let p = dir.join(rel);
                if !p.is_file() {
                    return Err(err(
                        "world.terrain",
                        format!("terrain file {} not found (or not a file)", p.display()),
                    ));
                }
                Some(TerrainGrid::load(&p)?)
            }
            None => None,
        };
        Ok(Scenario {
            flight_vehicle,
            terrain,
            cable_teams,
            flights,
            docks,
            kinds,
            slots,
            slot_offsets,
            file: path.to_path_buf(),
            raw,
            vehicle,
            topology,
            phase_topologies,
            phases,
            ticks,
            substeps: substeps as u32,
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
    use super::*;

    fn hover8(extra: &str) -> Result<Scenario, FileError> {
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/demo/hover8.toml");
        let src = std::fs::read_to_string(&p).unwrap() + extra;
        Scenario::parse(&src, &p)
    }

    #[test]
    fn turbulence_defaults_to_none_and_parses() {
        assert!(hover8("").unwrap().raw.wind.turbulence.is_none());
        let s = hover8(
            "\n[wind.turbulence]\nmodel = \"dryden\"\nintensity = \"moderate\"\n\
             altitude = 50.0\nairspeed = 8.0\nheading_deg = 90.0\n",
        )
        .unwrap();
        let t = s.raw.wind.turbulence.unwrap();
        assert_eq!(t.intensity, Some(TurbulenceIntensity::Moderate));
        assert_eq!(t.airspeed([0.0; 3]), 8.0);
        assert!((t.heading([0.0; 3]) - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
        // V and the u axis default to the mean wind's.
        let t = TurbulenceSpec {
            airspeed: None,
            heading_deg: None,
            ..t
        };
        assert_eq!(t.airspeed([-3.0, 4.0, 1.0]), 5.0);
        assert!((t.heading([0.0, -2.0, 0.0]) + std::f64::consts::FRAC_PI_2).abs() < 1e-15);
    }

    #[test]
    fn turbulence_errors_name_the_field_and_line() {
        let base = std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/demo/hover8.toml"),
        )
        .unwrap();
        let line0 = base.lines().count();
        for (body, field, line) in [
            (
                "intensity = \"light\"\naltitude = 2000.0\nairspeed = 5.0",
                "altitude",
                5,
            ),
            (
                "intensity = \"light\"\naltitude = 50.0\nairspeed = -1.0",
                "airspeed",
                6,
            ),
            ("intensity = \"light\"\naltitude = 50.0", "airspeed", 2),
            ("sigma = [1.0, 1.0, 1.0]\nairspeed = 5.0", "altitude", 2),
            ("intensity = \"light\"\nsigma = [1.0, 1.0, 1.0]", "sigma", 5),
            ("airspeed = 5.0\naltitude = 50.0", "intensity", 2),
            (
                "sigma = [1.0, -1.0, 1.0]\nlength = [1.0, 1.0, 1.0]",
                "sigma",
                4,
            ),
            (
                "sigma = [1.0, 1.0, 1.0]\nlength = [1.0, 0.0, 1.0]\nairspeed = 2.0",
                "length",
                5,
            ),
        ] {
            let extra = format!("\n[wind.turbulence]\nmodel = \"dryden\"\n{body}\n");
            let e = hover8(&extra).unwrap_err();
            assert_eq!(e.field, format!("wind.turbulence.{field}"), "{body}: {e}");
            assert_eq!(e.line, Some(line0 + line), "{body}: {e}");
        }
        let e = hover8("\n[wind.turbulence]\nmodel = \"karman\"\n").unwrap_err();
        assert!(e.to_string().contains("karman"), "{e}");
        let e = hover8("\n[wind.turbulence]\nmodel = \"dryden\"\ngust = 1\n").unwrap_err();
        assert!(e.to_string().contains("gust"), "{e}");
    }
}
