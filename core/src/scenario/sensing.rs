//! `[sensing]`: what the vehicles sense, the truth plus white noise or modelled sensors, and
//! the GNSS grade, rate and latency.

use serde::Deserialize;

use super::Ctx;
use crate::error::FileError;

/// `[sensing]`: `model = "truth+white"` (the default: the sensed state is the truth plus the
/// white `[noise]` of Table 4.4) or `"sensors"`: each multi-rotor carries an IMU, a GNSS
/// receiver of the given `gnss` grade, a barometer and a heading sensor, with correlated
/// errors (world/src/sensing.rs), and flies on its own estimate of its state
/// (agent/src/estimation/eskf.rs). Rates: the IMU, barometer and heading every tick, the GNSS
/// at `gnss_rate` with `gnss_latency`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensingSpec {
    #[serde(default = "truth_white")]
    pub model: String,
    /// `rtk` (≈2 cm), `sbas` (≈0.5 m horizontal, 1 m vertical), `standard` (≈1.5 m, 3 m).
    #[serde(default = "rtk")]
    pub gnss: String,
    /// Hz.
    #[serde(default = "five")]
    pub gnss_rate: f64,
    /// s, a whole number of control ticks.
    #[serde(default = "latency")]
    pub gnss_latency: f64,
}

impl Default for SensingSpec {
    fn default() -> Self {
        Self {
            model: truth_white(),
            gnss: rtk(),
            gnss_rate: five(),
            gnss_latency: latency(),
        }
    }
}

impl SensingSpec {
    /// The vehicles carry sensors and fly on their own estimate.
    pub fn sensors(&self) -> bool {
        self.model == "sensors"
    }
}

fn truth_white() -> String {
    "truth+white".into()
}
fn rtk() -> String {
    "rtk".into()
}
fn five() -> f64 {
    5.0
}
fn latency() -> f64 {
    0.1
}

impl SensingSpec {
    /// A known model and GNSS grade; a GNSS rate no faster than the control tick
    /// (`control_dt` s) and a latency under 2 s.
    pub(super) fn check(&self, control_dt: f64, cx: &Ctx) -> Result<(), FileError> {
        if self.model != "truth+white" && self.model != "sensors" {
            return Err(cx.err(
                "sensing.model",
                format!(
                    "unknown model {:?}; known: truth+white, sensors",
                    self.model
                ),
            ));
        }
        if !["rtk", "sbas", "standard"].contains(&self.gnss.as_str()) {
            return Err(cx.err(
                "sensing.gnss",
                format!("unknown grade {:?}; known: rtk, sbas, standard", self.gnss),
            ));
        }
        if !(self.gnss_rate > 0.0 && self.gnss_rate <= 1.0 / control_dt) {
            return Err(cx.err(
                "sensing.gnss_rate",
                format!(
                    "must be in (0, {}] Hz, got {}",
                    1.0 / control_dt,
                    self.gnss_rate
                ),
            ));
        }
        if !(self.gnss_latency >= 0.0 && self.gnss_latency < 2.0) {
            return Err(cx.err("sensing.gnss_latency", "must be in [0, 2) s".into()));
        }
        Ok(())
    }
}
