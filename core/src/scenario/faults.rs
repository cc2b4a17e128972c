//! `[[faults]]`: kills, restarts and stops the launcher carries out on the real processes.

use serde::Deserialize;

use super::Ctx;
use crate::error::FileError;
use crate::topology::Topology;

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

/// Each fault has one action, a time >= 0 and a process the action applies to.
pub(super) fn check(faults: &[FaultSpec], topology: &Topology, cx: &Ctx) -> Result<(), FileError> {
    for (k, f) in faults.iter().enumerate() {
        let field = |s: &str| format!("faults[{k}].{s}");
        if f.at < 0.0 {
            return Err(cx.err(&field("at"), format!("must be >= 0, got {}", f.at)));
        }
        let Some(action) = f.action() else {
            return Err(cx.err(
                &field("at"),
                "give exactly one of kill, restart, stop".into(),
            ));
        };
        let (name, target) = match &action {
            FaultAction::Kill(t) => ("kill", t),
            FaultAction::Restart(t) => ("restart", t),
            FaultAction::Stop(t, d) => {
                if *d <= 0.0 {
                    return Err(cx.err(&field("for"), "stop needs `for` > 0 (seconds)".into()));
                }
                ("stop", t)
            }
        };
        let known = topology.index_of(target).is_some()
            || (target == "leader" && !matches!(action, FaultAction::Restart(_)))
            || (target == "world" && matches!(action, FaultAction::Kill(_)));
        if !known {
            return Err(cx.err(
                &field(name),
                format!("unknown process {target:?} for {name}"),
            ));
        }
    }
    Ok(())
}
