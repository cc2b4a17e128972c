//! `[noise]`: the white sensor noise of the truth-plus-noise sensing model (Table 4.4).

use serde::Deserialize;

use super::Ctx;
use crate::error::FileError;

/// Sensor noise standard deviations (Gaussian, white, seeded per agent).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoiseSpec {
    /// m.
    #[serde(default)]
    pub position: f64,
    /// m/s.
    #[serde(default)]
    pub velocity: f64,
    /// rad (small rotation about a random axis).
    #[serde(default)]
    pub attitude: f64,
    /// rad/s.
    #[serde(default)]
    pub rate: f64,
    /// What a carrier senses of its payload (Table 4.4): position m, velocity m/s,
    /// attitude rad, body rate rad/s; each carrier draws its own.
    #[serde(default)]
    pub payload_position: f64,
    #[serde(default)]
    pub payload_velocity: f64,
    #[serde(default)]
    pub payload_attitude: f64,
    #[serde(default)]
    pub payload_rate: f64,
}

impl NoiseSpec {
    /// The vehicle's own standard deviations are >= 0.
    pub(super) fn check(&self, cx: &Ctx) -> Result<(), FileError> {
        for (f, v) in [
            ("noise.position", self.position),
            ("noise.velocity", self.velocity),
            ("noise.attitude", self.attitude),
            ("noise.rate", self.rate),
        ] {
            if v < 0.0 {
                return Err(cx.err(f, format!("must be >= 0, got {v}")));
            }
        }
        Ok(())
    }
}
