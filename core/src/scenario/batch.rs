//! `[batch]`: the Monte Carlo of `skein batch` over seeds and its criteria on the envelopes.

use std::collections::BTreeMap;

use serde::Deserialize;

use super::RuleSpec;

/// `[batch]`: how `skein batch` samples each run and what it judges on the envelopes.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BatchSpec {
    /// Runs when `--runs` is not given.
    #[serde(default = "thousand")]
    pub runs: usize,
    /// Sampling period of each run's series, s.
    #[serde(default = "tenth")]
    pub sample_dt: f64,
    /// Criteria on the batch's metrics, by name (`{ metric, max | min }`).
    #[serde(default)]
    pub criteria: BTreeMap<String, RuleSpec>,
}

fn thousand() -> usize {
    1000
}
fn tenth() -> f64 {
    0.1
}
