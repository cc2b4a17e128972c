//! `[initial]`: where the vehicles start (a line, explicit positions or the first phase's
//! slots) and the seeded scatter around it.

use serde::Deserialize;

use super::Ctx;
use crate::error::FileError;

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

impl InitialSpec {
    /// The layout is known and fits `n` topology nodes; the scatter is a distance.
    pub(super) fn check(&self, n: usize, cx: &Ctx) -> Result<(), FileError> {
        match self.layout.as_str() {
            "line" => cx.pos("initial.spacing", self.spacing)?,
            "slots" => {}
            "explicit" => {
                if self.positions.len() != n {
                    return Err(cx.err(
                        "initial.positions",
                        format!("{} positions for {n} topology nodes", self.positions.len()),
                    ));
                }
            }
            other => {
                return Err(cx.err(
                    "initial.layout",
                    format!("unknown layout {other:?}; use line, slots or explicit"),
                ))
            }
        }
        if !(self.scatter.is_finite() && self.scatter >= 0.0) {
            return Err(cx.err(
                "initial.scatter",
                format!("must be a distance >= 0 m, got {}", self.scatter),
            ));
        }
        Ok(())
    }
}
