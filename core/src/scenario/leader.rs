//! `[leader]`: the virtual leader's trajectory (a climb then a forward leg, or timed points).

use serde::Deserialize;

use super::Ctx;
use crate::error::FileError;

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

impl LeaderSpec {
    /// A known trajectory, increasing path times, positive rates and non-negative waits.
    pub(super) fn check(&self, cx: &Ctx) -> Result<(), FileError> {
        match self.trajectory.as_str() {
            "climb_forward" => {}
            "path" => {
                let p = &self.points;
                if p.is_empty() || p.windows(2).any(|w| w[1][0] <= w[0][0]) {
                    return Err(cx.err(
                        "leader.points",
                        "a path needs points with strictly increasing times".into(),
                    ));
                }
            }
            other => {
                return Err(cx.err(
                    "leader.trajectory",
                    format!("unknown trajectory {other:?}; known: climb_forward, path"),
                ))
            }
        }
        cx.pos("leader.climb_rate", self.climb_rate)?;
        if let Some(f) = self.forward_time {
            cx.pos("leader.forward_time", f)?;
        }
        if self.speed < 0.0 || self.delay < 0.0 || self.hold < 0.0 {
            return Err(cx.err("leader.speed", "speed, delay and hold must be >= 0".into()));
        }
        Ok(())
    }
}
