//! `[criteria]`: the generic `{ metric, max | min }` criteria and the settle-time metrics'
//! parameters.

use std::collections::BTreeMap;

use serde::Deserialize;

use super::Ctx;
use crate::error::FileError;

/// `[criteria]`: every criterion in the one generic form, `name = { metric = "…", max = … }`
/// (or `min`), on any metric of `summary.toml`; a metric that produced no data fails. Beside
/// them, the parameters of the settle-time metrics.
#[derive(Debug, Clone, Default, Deserialize)]
pub struct CriteriaSpec {
    /// Band on the worst formation error that counts as settled, m (default 0.5).
    pub settle_band: Option<f64>,
    /// Settling band as a fraction of the transient's peak excursion (0.05 = 5% settling);
    /// the band is the larger of this and `settle_band`.
    pub settle_fraction: Option<f64>,
    /// Each phase after the first has a settle-time limit of this many time constants 1/σ of
    /// its graph's slowest H* mode (eq. 4.10): 4 is the 2% settling time of that mode.
    pub settle_time_constants: Option<f64>,
    /// An absolute cap on every phase's settle-time limit, s.
    pub max_settle_time: Option<f64>,
    /// The criteria, by name.
    #[serde(flatten)]
    pub rules: BTreeMap<String, RuleSpec>,
}

/// One generic criterion: `metric` must stay at most `max`, or at least `min`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RuleSpec {
    pub metric: String,
    pub max: Option<f64>,
    pub min: Option<f64>,
}

impl RuleSpec {
    /// Judge a metric's value: `(limit, pass)`. NaN (no data) fails.
    pub fn judge(&self, v: f64) -> (f64, bool) {
        match (self.max, self.min) {
            (Some(l), _) => (l, v <= l),
            (_, Some(l)) => (l, v >= l),
            _ => (f64::NAN, false),
        }
    }
}

impl CriteriaSpec {
    /// Each rule has exactly one finite limit; the settle parameters are in range.
    pub(super) fn check(&self, cx: &Ctx) -> Result<(), FileError> {
        if let Some(fr) = self.settle_fraction.filter(|f| !(0.0..1.0).contains(f)) {
            return Err(cx.err(
                "criteria.settle_fraction",
                format!("must be in [0, 1), got {fr}"),
            ));
        }
        for (name, r) in &self.rules {
            let f = format!("criteria.{name}");
            match (r.max, r.min) {
                (Some(v), None) | (None, Some(v)) if v.is_finite() => {}
                (Some(_), Some(_)) | (None, None) => {
                    return Err(cx.err(&f, "give exactly one of max or min".into()))
                }
                _ => return Err(cx.err(&f, "the limit must be finite".into())),
            }
        }
        for (f, v) in [
            ("criteria.settle_time_constants", self.settle_time_constants),
            ("criteria.max_settle_time", self.max_settle_time),
        ] {
            if let Some(v) = v.filter(|v| *v <= 0.0) {
                return Err(cx.err(f, format!("must be > 0, got {v}")));
            }
        }
        Ok(())
    }
}
