//! `[topology]`, `[formation]` and `[[phases]]`: the graph files, the formation shapes and the
//! mission schedule; its checks load every phase's graph, and [`Layout`] assigns the agents to
//! each phase's slots.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::{Ctx, RawScenario, VehicleKind};
use crate::error::FileError;
use crate::math::Vec3;
use crate::topology::Topology;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TopologySpec {
    /// Graph file, relative to the scenario file.
    pub file: PathBuf,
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

fn two() -> f64 {
    2.0
}

impl FormationSpec {
    pub(super) fn check(&self, cx: &Ctx) -> Result<(), FileError> {
        cx.pos("formation.spacing", self.spacing)
    }
}

/// Load the graph file `rel` (relative to the scenario) that `field` names.
pub(super) fn load_topology(cx: &Ctx, field: &str, rel: &Path) -> Result<Topology, FileError> {
    let p = cx.dir().join(rel);
    if !p.is_file() {
        return Err(cx.err(
            field,
            format!("topology file {} not found (or not a file)", p.display()),
        ));
    }
    Topology::load(&p)
}

/// The schedule, sorted and starting at 0 (one `line` phase when none is given), with each
/// phase's topology (`[topology]`'s unless the phase names its own, over the same nodes).
pub(super) fn check(
    given: &[PhaseSpec],
    topology: &Topology,
    cx: &Ctx,
) -> Result<(Vec<PhaseSpec>, Vec<Topology>), FileError> {
    let mut phases = given.to_vec();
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
            return Err(cx.err(
                &format!("phases[{k}].at"),
                "phase times must be >= 0 and increasing".into(),
            ));
        }
        last = ph.at;
        if !crate::formation::SHAPES.contains(&ph.formation.as_str()) {
            return Err(cx.err(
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
                let t = load_topology(cx, &format!("phases[{k}].topology"), f)?;
                if t.nodes != topology.nodes {
                    return Err(cx.err(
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
        return Err(cx.err("phases[0].at", "the first phase must start at 0".into()));
    }
    Ok((phases, phase_topologies))
}

/// Per phase: the shape's slot offsets, the slot each agent flies, and the phase's graph
/// relabelled to that assignment (with `pin_gain` applied).
pub(super) struct Layout {
    pub slot_offsets: Vec<Vec<Vec3>>,
    pub slots: Vec<Vec<usize>>,
    pub topologies: Vec<Topology>,
}

impl Layout {
    pub(super) fn new(
        raw: &RawScenario,
        topology: &Topology,
        phases: &[PhaseSpec],
        phase_topologies: &[Topology],
    ) -> Self {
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
        let slot_offsets: Vec<Vec<Vec3>> = phases
            .iter()
            .map(|p| {
                let m = n - usize::from(relay.is_some());
                let mut o: Vec<Vec3> =
                    crate::formation::offsets(&p.formation, m, raw.formation.spacing)
                        .iter()
                        .map(|o| crate::formation::to_ned(o, yaw))
                        .collect();
                if let Some(k) = relay {
                    o.insert(k, Vec3::zeros());
                }
                o
            })
            .collect();
        let mut slots: Vec<Vec<usize>> = vec![(0..n).collect()];
        for k in 1..phases.len() {
            let prev: Vec<Vec3> = (0..n)
                .map(|i| slot_offsets[k - 1][slots[k - 1][i]])
                .collect();
            let s = if raw.formation.assign {
                crate::formation::assign(&prev, &slot_offsets[k])
            } else {
                (0..n).collect()
            };
            slots.push(s);
        }
        let topologies = phase_topologies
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
        Self {
            slot_offsets,
            slots,
            topologies,
        }
    }
}
