//! `[wind]`: the steady mean wind and the Dryden turbulence over it, with the checks that tie
//! the turbulence to the mean wind and the run's length.

use serde::Deserialize;

use super::Ctx;
use crate::error::FileError;

/// Wind: the steady mean air velocity in NED, m/s (the direction the air moves toward), and
/// turbulence over it (`[wind.turbulence]`; none: steady).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WindSpec {
    #[serde(default)]
    pub velocity: [f64; 3],
    #[serde(default)]
    pub turbulence: Option<TurbulenceSpec>,
}

/// `[wind.turbulence]`: `model = "dryden"`, the MIL-F-8785C low-altitude gusts over the mean
/// wind, seeded from `seed` on their own stream, the same at every vehicle (frozen field).
/// `intensity` (`light`, `moderate`, `severe`: W20 = 15, 30, 45 kt) with `altitude` (m, 10 ft
/// to 1000 ft) sets σ and the length scales; `sigma = [σu, σv, σw]` (m/s) replaces the
/// intensity and `length = [Lu, Lv, Lw]` (m) the altitude's scales. `airspeed` (m/s) is the
/// filters' V and `heading_deg` the direction of u (v to its right, w down); they default to
/// the mean wind's horizontal speed and direction (a vehicle holding station in the wind).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TurbulenceSpec {
    pub model: TurbulenceModel,
    pub intensity: Option<TurbulenceIntensity>,
    pub sigma: Option<[f64; 3]>,
    pub length: Option<[f64; 3]>,
    pub altitude: Option<f64>,
    pub airspeed: Option<f64>,
    pub heading_deg: Option<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TurbulenceModel {
    Dryden,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TurbulenceIntensity {
    Light,
    Moderate,
    Severe,
}

/// The low-altitude model's altitudes, m (10 ft to 1000 ft).
pub const TURBULENCE_ALTITUDE: (f64, f64) = (3.048, 304.8);
/// The most gust samples a run may hold (one per physics step, 24 bytes each).
pub const TURBULENCE_MAX_SAMPLES: f64 = 2e7;

impl TurbulenceSpec {
    /// The filters' V: `airspeed`, else the mean wind's horizontal speed.
    pub fn airspeed(&self, mean: [f64; 3]) -> f64 {
        self.airspeed.unwrap_or(mean[0].hypot(mean[1]))
    }

    /// The u axis, rad from North toward East: `heading_deg`, else the mean wind's direction
    /// (North in calm air).
    pub fn heading(&self, mean: [f64; 3]) -> f64 {
        match self.heading_deg {
            Some(h) => h.to_radians(),
            None if mean[0].hypot(mean[1]) > 0.0 => mean[1].atan2(mean[0]),
            None => 0.0,
        }
    }

    /// Validation against the mean wind and the run's physics steps: `Err((field, message))`
    /// with the dotted field under `wind.turbulence.`.
    pub fn check(&self, mean: [f64; 3], steps: f64) -> Result<(), (String, String)> {
        let bad = |f: &str, m: String| Err((format!("wind.turbulence.{f}"), m));
        match (self.intensity, self.sigma) {
            (Some(_), Some(_)) => return bad("sigma", "give intensity or sigma, not both".into()),
            (None, None) => {
                return bad(
                    "intensity",
                    "give intensity (light, moderate, severe) or sigma = [σu, σv, σw]".into(),
                )
            }
            _ => {}
        }
        if let Some(s) = self.sigma.filter(|s| s.iter().any(|x| *x < 0.0)) {
            return bad("sigma", format!("must be >= 0, got {s:?}"));
        }
        if let Some(l) = self.length.filter(|l| l.iter().any(|x| *x <= 0.0)) {
            return bad("length", format!("must be > 0, got {l:?}"));
        }
        let (lo, hi) = TURBULENCE_ALTITUDE;
        match self.altitude {
            Some(h) if !(lo..=hi).contains(&h) => {
                return bad(
                    "altitude",
                    format!("must be in [{lo}, {hi}] m (10 ft to 1000 ft), got {h}"),
                )
            }
            None if self.intensity.is_some() || self.length.is_none() => {
                return bad(
                    "altitude",
                    "needed (m) for the intensity's σ and the length scales, unless sigma and \
                     length are both given"
                        .into(),
                )
            }
            _ => {}
        }
        match self.airspeed {
            Some(v) if v <= 0.0 => return bad("airspeed", format!("must be > 0, got {v}")),
            None if self.airspeed(mean) <= 0.0 => {
                return bad(
                    "airspeed",
                    "needed (> 0, m/s): there is no horizontal mean wind to take it from".into(),
                )
            }
            _ => {}
        }
        if steps > TURBULENCE_MAX_SAMPLES {
            return bad(
                "model",
                format!(
                    "duration / physics_dt = {steps:.0} gust samples; at most \
                     {TURBULENCE_MAX_SAMPLES:.0}"
                ),
            );
        }
        Ok(())
    }
}

impl WindSpec {
    /// The turbulence, if any, against the mean wind and the run's `steps` physics steps.
    pub(super) fn check(&self, steps: f64, cx: &Ctx) -> Result<(), FileError> {
        if let Some(t) = &self.turbulence {
            t.check(self.velocity, steps).map_err(|e| cx.at(e))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;
    use crate::error::FileError;
    use crate::scenario::Scenario;

    fn hover8(extra: &str) -> Result<Scenario, FileError> {
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/demo/hover8.toml");
        let src = std::fs::read_to_string(&p).unwrap() + extra;
        Scenario::parse(&src, &p)
    }

    #[test]
    fn turbulence_defaults_to_none_and_parses() {
        assert!(hover8("").unwrap().raw.wind.turbulence.is_none());
        let s = hover8(
            "\n[wind.turbulence]\nmodel = \"dryden\"\nintensity = \"moderate\"\n\
             altitude = 50.0\nairspeed = 8.0\nheading_deg = 90.0\n",
        )
        .unwrap();
        let t = s.raw.wind.turbulence.unwrap();
        assert_eq!(t.intensity, Some(TurbulenceIntensity::Moderate));
        assert_eq!(t.airspeed([0.0; 3]), 8.0);
        assert!((t.heading([0.0; 3]) - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
        // V and the u axis default to the mean wind's.
        let t = TurbulenceSpec {
            airspeed: None,
            heading_deg: None,
            ..t
        };
        assert_eq!(t.airspeed([-3.0, 4.0, 1.0]), 5.0);
        assert!((t.heading([0.0, -2.0, 0.0]) + std::f64::consts::FRAC_PI_2).abs() < 1e-15);
    }

    #[test]
    fn turbulence_errors_name_the_field_and_line() {
        let base = std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/demo/hover8.toml"),
        )
        .unwrap();
        let line0 = base.lines().count();
        for (body, field, line) in [
            (
                "intensity = \"light\"\naltitude = 2000.0\nairspeed = 5.0",
                "altitude",
                5,
            ),
            (
                "intensity = \"light\"\naltitude = 50.0\nairspeed = -1.0",
                "airspeed",
                6,
            ),
            ("intensity = \"light\"\naltitude = 50.0", "airspeed", 2),
            ("sigma = [1.0, 1.0, 1.0]\nairspeed = 5.0", "altitude", 2),
            ("intensity = \"light\"\nsigma = [1.0, 1.0, 1.0]", "sigma", 5),
            ("airspeed = 5.0\naltitude = 50.0", "intensity", 2),
            (
                "sigma = [1.0, -1.0, 1.0]\nlength = [1.0, 1.0, 1.0]",
                "sigma",
                4,
            ),
            (
                "sigma = [1.0, 1.0, 1.0]\nlength = [1.0, 0.0, 1.0]\nairspeed = 2.0",
                "length",
                5,
            ),
        ] {
            let extra = format!("\n[wind.turbulence]\nmodel = \"dryden\"\n{body}\n");
            let e = hover8(&extra).unwrap_err();
            assert_eq!(e.field, format!("wind.turbulence.{field}"), "{body}: {e}");
            assert_eq!(e.line, Some(line0 + line), "{body}: {e}");
        }
        let e = hover8("\n[wind.turbulence]\nmodel = \"karman\"\n").unwrap_err();
        assert!(e.to_string().contains("karman"), "{e}");
        let e = hover8("\n[wind.turbulence]\nmodel = \"dryden\"\ngust = 1\n").unwrap_err();
        assert!(e.to_string().contains("gust"), "{e}");
    }
}
