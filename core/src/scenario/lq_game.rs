//! `[lq_game]`: the LQ differential game's hover stabiliser for one multi-rotor with a slung
//! payload (nodes with `flight = "lq_game"`).

use serde::Deserialize;

use super::{CableTeam, Ctx, FlightKind, RawScenario};
use crate::error::FileError;
use crate::topology::Topology;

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

fn five() -> f64 {
    5.0
}

/// A node flying `lq_game` needs the section, a known feedback, γ and t_f > 0, and flies
/// alone in a cable team with a point payload on at most `MAX_LINKS` links.
pub(super) fn check(
    raw: &RawScenario,
    flights: &[FlightKind],
    cable_teams: &[CableTeam],
    topology: &Topology,
    cx: &Ctx,
) -> Result<(), FileError> {
    let Some(i) = (0..flights.len()).find(|&i| flights[i] == FlightKind::LqGame) else {
        return Ok(());
    };
    let field = format!("nodes.{}.flight", topology.nodes[i]);
    let Some(lq) = &raw.lq_game else {
        return Err(cx.err(
            &field,
            "lq_game flies the [lq_game] section; there is none".into(),
        ));
    };
    if !["none", "virtual", "full"].contains(&lq.feedback.as_str()) {
        return Err(cx.err(
            "lq_game.feedback",
            format!(
                "unknown feedback {:?}; known: none, virtual, full",
                lq.feedback
            ),
        ));
    }
    if lq.gamma.is_nan() || lq.gamma <= 0.0 || lq.tf.is_nan() || lq.tf <= 0.0 {
        return Err(cx.err("lq_game.gamma", "gamma and tf must be > 0".into()));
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
        return Err(cx.err(
            &field,
            format!(
                "lq_game flies one vehicle with a point payload on at most {} links",
                crate::msg::MAX_LINKS
            ),
        ));
    }
    Ok(())
}
