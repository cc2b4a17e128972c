//! `[network]`: how neighbour shares travel and how the world degrades the links.

use serde::Deserialize;

use super::Ctx;
use crate::error::FileError;
use crate::topology::Topology;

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

impl NetworkSpec {
    /// Loss and delay only on the world route; probabilities in [0, 1]; links between nodes.
    pub(super) fn check(&self, topology: &Topology, cx: &Ctx) -> Result<(), FileError> {
        let degraded = self.loss > 0.0 || self.delay > 0 || !self.links.is_empty();
        if degraded && self.shares == ShareRoute::Direct {
            return Err(cx.err(
                "network.shares",
                "link loss and delay need shares = \"world\"".into(),
            ));
        }
        if !(0.0..=1.0).contains(&self.loss) {
            return Err(cx.err(
                "network.loss",
                format!("must be in [0, 1], got {}", self.loss),
            ));
        }
        for (k, l) in self.links.iter().enumerate() {
            for (f, id) in [("from", &l.from), ("to", &l.to)] {
                if topology.index_of(id).is_none() {
                    return Err(cx.err(
                        &format!("network.links[{k}].{f}"),
                        format!("unknown node {id:?}"),
                    ));
                }
            }
            if let Some(p) = l.loss.filter(|p| !(0.0..=1.0).contains(p)) {
                return Err(cx.err(
                    &format!("network.links[{k}].loss"),
                    format!("must be in [0, 1], got {p}"),
                ));
            }
        }
        Ok(())
    }
}
