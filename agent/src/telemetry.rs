//! Everything in the agent that touches rerun: the flight software logs its own estimates
//! (consensus errors, commanded acceleration, thrust) into the run's shared recording id, so
//! the viewer merges them with the world's recording (`rerun recording.rrd agents/*.rrd`).

use std::path::PathBuf;

use skein_core::SkeinError;

use crate::flight::Signals;

/// Where an agent's telemetry goes.
#[derive(Debug, Clone, Default)]
pub struct TelemetryConfig {
    pub save: Option<PathBuf>,
    pub connect: Option<String>,
    pub recording_id: String,
    /// Log every this many ticks.
    pub every: u64,
}

pub struct Telemetry {
    rec: rerun::RecordingStream,
    base: String,
    every: u64,
}

impl Telemetry {
    /// `None` when neither a file nor a viewer is configured.
    pub fn new(cfg: &TelemetryConfig, id: &str) -> Result<Option<Self>, SkeinError> {
        let err = |e: &dyn std::fmt::Display| SkeinError::Other(format!("rerun: {e}"));
        let b = rerun::RecordingStreamBuilder::new("skein").recording_id(cfg.recording_id.clone());
        let rec = match (&cfg.save, &cfg.connect) {
            (_, Some(url)) if skein_core::url_reachable(url) => {
                b.connect_grpc_opts(url.clone()).map_err(|e| err(&e))?
            }
            (None, Some(url)) => {
                tracing::warn!("no rerun viewer at {url}; not logging this agent's estimates");
                return Ok(None);
            }
            (Some(p), Some(_)) => b.save(p).map_err(|e| err(&e))?,
            (Some(p), None) => b.save(p).map_err(|e| err(&e))?,
            (None, None) => return Ok(None),
        };
        Ok(Some(Self {
            rec,
            base: format!("plots/agents/{id}"),
            every: cfg.every.max(1),
        }))
    }

    pub fn log(&self, tick: u64, t: f64, s: &Signals) {
        if !tick.is_multiple_of(self.every) {
            return;
        }
        // Rerun's time is per thread; the callback thread may differ tick to tick.
        self.rec.set_time_sequence("tick", tick as i64);
        self.rec.set_duration_secs("sim_time", t);
        let b = &self.base;
        let _ = self.rec.log(
            format!("{b}/e_x"),
            &rerun::Scalars::new([s.e_x.x, s.e_x.y, s.e_x.z]),
        );
        let _ = self.rec.log(
            format!("{b}/e_v"),
            &rerun::Scalars::new([s.e_v.x, s.e_v.y, s.e_v.z]),
        );
        let _ = self.rec.log(
            format!("{b}/acc_cmd"),
            &rerun::Scalars::new([s.acc_cmd.x, s.acc_cmd.y, s.acc_cmd.z]),
        );
        let _ = self
            .rec
            .log(format!("{b}/thrust"), &rerun::Scalars::single(s.thrust));
    }

    pub fn flush(&self) {
        let _ = self.rec.flush_blocking();
    }
}
