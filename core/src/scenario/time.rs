//! `[time]`: the control tick, the physics step and their pacing; its check turns them into
//! the run's tick count and physics substeps.

use serde::Deserialize;

use super::Ctx;
use crate::error::FileError;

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

impl TimeSpec {
    /// Every step and bound > 0, and the control tick a whole number of physics steps:
    /// `(ticks, substeps)` for a run of `duration` s.
    pub(super) fn check(&self, duration: f64, cx: &Ctx) -> Result<(u64, u32), FileError> {
        cx.pos("time.control_dt", self.control_dt)?;
        cx.pos("time.physics_dt", self.physics_dt)?;
        cx.pos("time.realtime_factor", self.realtime_factor)?;
        cx.pos("time.agent_timeout", self.agent_timeout)?;
        cx.pos("time.startup_timeout", self.startup_timeout)?;
        let ratio = self.control_dt / self.physics_dt;
        let substeps = ratio.round();
        if substeps < 1.0 || (ratio - substeps).abs() > 1e-9 * ratio.max(1.0) {
            return Err(cx.err(
                "time.physics_dt",
                format!("control_dt / physics_dt must be a whole number >= 1, got {ratio}"),
            ));
        }
        let ticks = (duration / self.control_dt).round() as u64;
        Ok((ticks, substeps as u32))
    }
}
