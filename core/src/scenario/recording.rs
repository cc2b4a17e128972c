//! `[recording]`: what a run writes (the rerun recording, the agents' own, `metrics.csv`) and
//! how often.

use serde::Deserialize;

use super::Ctx;
use crate::error::FileError;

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

impl RecordingSpec {
    /// Both periods are at least one tick.
    pub(super) fn check(&self, cx: &Ctx) -> Result<(), FileError> {
        if self.every == 0 {
            return Err(cx.err("recording.every", "must be >= 1".into()));
        }
        if self.csv_every == 0 {
            return Err(cx.err("recording.csv_every", "must be >= 1".into()));
        }
        Ok(())
    }
}

fn yes() -> bool {
    true
}
