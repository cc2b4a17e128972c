//! `[[cable_teams]]`: multi-rotors carrying a payload on N-link cables, integrated with it;
//! the payload, the integrators compared and when a copy counts as diverged.

use serde::Deserialize;

use super::{Ctx, FlightKind, VehicleKind};
use crate::error::FileError;
use crate::topology::Topology;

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

/// Every team, validated against the nodes' kinds, docks and flight software: each vehicle a
/// free multi-rotor in one team, a well-formed cable, payload and placement.
pub(super) fn check(
    specs: &[CableTeamSpec],
    topology: &Topology,
    kinds: &[VehicleKind],
    docks: &[(usize, usize, [f64; 3])],
    flights: &[FlightKind],
    cx: &Ctx,
) -> Result<Vec<CableTeam>, FileError> {
    let mut cable_teams: Vec<CableTeam> = Vec::with_capacity(specs.len());
    for (k, t) in specs.iter().enumerate() {
        let f = |x: &str| format!("cable_teams[{k}].{x}");
        if t.vehicles.is_empty() {
            return Err(cx.err(&f("vehicles"), "a team needs a vehicle".into()));
        }
        let mut agents = Vec::with_capacity(t.vehicles.len());
        for v in &t.vehicles {
            let Some(i) = topology.nodes.iter().position(|n| n == v) else {
                return Err(cx.err(&f("vehicles"), format!("no node {v:?} in the topology")));
            };
            if kinds[i] != VehicleKind::Multirotor || docks.iter().any(|d| d.0 == i) {
                return Err(cx.err(
                    &f("vehicles"),
                    format!("{v}: a cable team's vehicle is a free multi-rotor"),
                ));
            }
            if agents.contains(&i) || cable_teams.iter().any(|c| c.agents.contains(&i)) {
                return Err(cx.err(&f("vehicles"), format!("{v} is in a team twice")));
            }
            agents.push(i);
        }
        t.check(&agents, &f, cx)?;
        let lumped = agents
            .iter()
            .filter(|&&i| flights[i] == FlightKind::OpenLoop);
        if lumped.count() % agents.len() != 0 {
            return Err(cx.err(
                &f("vehicles"),
                "a team's vehicles are all open loop or all closed loop".into(),
            ));
        }
        cable_teams.push(CableTeam {
            agents,
            spec: t.clone(),
        });
    }
    Ok(cable_teams)
}

impl CableTeamSpec {
    /// The cable, payload, integrators and placement of a team of `agents`; `f` makes a
    /// field's dotted path under this team.
    fn check(
        &self,
        agents: &[usize],
        f: &dyn Fn(&str) -> String,
        cx: &Ctx,
    ) -> Result<(), FileError> {
        if self.links == 0 {
            return Err(cx.err(&f("links"), "must be at least 1".into()));
        }
        for (x, v) in [
            ("length", self.length),
            ("link_mass", self.link_mass),
            ("payload.mass", self.payload.mass),
        ] {
            if v.is_nan() || v <= 0.0 {
                return Err(cx.err(&f(x), format!("must be > 0, got {v}")));
            }
        }
        if let Some(j) = self.payload.inertia {
            if j.iter().any(|v| *v <= 0.0) {
                return Err(cx.err(&f("payload.inertia"), "must be > 0".into()));
            }
            if agents.len() < 2 {
                return Err(cx.err(
                    &f("payload.inertia"),
                    "a rigid payload hangs from two or more vehicles".into(),
                ));
            }
            if self.payload.side.is_some_and(|s| s <= 0.0) {
                return Err(cx.err(&f("payload.side"), "must be > 0".into()));
            }
        } else if self.payload.side.is_some() {
            return Err(cx.err(
                &f("payload.side"),
                "a point payload has no side (give `inertia` for a rigid plate)".into(),
            ));
        }
        self.check_integrators(f, cx)?;
        if !(self.elevation_deg > 0.0 && self.elevation_deg <= 90.0) {
            return Err(cx.err(
                &f("elevation_deg"),
                format!("must be in (0, 90], got {}", self.elevation_deg),
            ));
        }
        let (hi, lo) = (
            self.elevation_deg + 0.5 * self.bend_deg,
            self.elevation_deg - 0.5 * self.bend_deg,
        );
        if !(lo > 0.0 && hi <= 90.0) {
            return Err(cx.err(
                &f("bend_deg"),
                format!(
                    "the ends' elevations elevation_deg ± bend_deg/2 must be in (0, 90], got {lo} and {hi}"
                ),
            ));
        }
        if self.bend_deg != 0.0 && agents.len() > 1 {
            return Err(cx.err(&f("bend_deg"), "only for a one-vehicle team".into()));
        }
        if self.payload_position.is_none() && (agents.len() > 1 || self.elevation_deg != 90.0) {
            return Err(cx.err(
                &f("payload_position"),
                "needed to lay out a team of several vehicles or slanted cables".into(),
            ));
        }
        if self.joint_damping.is_nan() || self.joint_damping < 0.0 {
            return Err(cx.err(&f("joint_damping"), "must be >= 0".into()));
        }
        if self.vi.tol.is_nan() || self.vi.tol <= 0.0 || self.vi.max_iter == 0 {
            return Err(cx.err(&f("vi"), "tol must be > 0 and max_iter ≥ 1".into()));
        }
        Ok(())
    }

    /// `integrator` and `compare` name known integrators, each once.
    fn check_integrators(&self, f: &dyn Fn(&str) -> String, cx: &Ctx) -> Result<(), FileError> {
        for n in std::iter::once(&self.integrator).chain(&self.compare) {
            if !["vi", "rk4", "rk4p"].contains(&n.as_str()) {
                let field = if *n == self.integrator {
                    "integrator"
                } else {
                    "compare"
                };
                return Err(cx.err(
                    &f(field),
                    format!(
                        "unknown integrator {n:?}; known: vi, rk4 (plain, the \
                         dissertation's), rk4p (projected onto the manifold)"
                    ),
                ));
            }
        }
        let mut all: Vec<&String> = std::iter::once(&self.integrator)
            .chain(&self.compare)
            .collect();
        all.sort();
        all.dedup();
        if all.len() != 1 + self.compare.len() {
            return Err(cx.err(&f("compare"), "each integrator once".into()));
        }
        Ok(())
    }
}

/// An open-loop vehicle is a cable-team vehicle.
pub(super) fn check_open_loop(
    cable_teams: &[CableTeam],
    flights: &[FlightKind],
    topology: &Topology,
    cx: &Ctx,
) -> Result<(), FileError> {
    for (i, fk) in flights.iter().enumerate() {
        if *fk == FlightKind::OpenLoop && !cable_teams.iter().any(|c| c.agents.contains(&i)) {
            return Err(cx.err(
                &format!("nodes.{}.flight", topology.nodes[i]),
                "open_loop flies a cable-team vehicle; this node is in no team".into(),
            ));
        }
    }
    Ok(())
}
