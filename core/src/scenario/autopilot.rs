//! `[airship.autopilot]` and `[airship.lqr]`: the autopilot modes of dissertation Table 3.2
//! flown as a list of steps from trimmed forward flight, and the gain-scheduled LQR's weights
//! and trim grid (§3.2.1.2–3.2.1.4). Units SI; angles in the units each field names.

use serde::Deserialize;

/// While the autopilot flies step k, the airship reports mode `MODE_BASE + k` (below it: the
/// take-off/landing guidance's modes); the world's metrics read the steps from it.
pub const MODE_BASE: u8 = 32;

/// A mission of autopilot steps, started in trimmed straight-and-level flight (the
/// dissertation's missions leave out take-off and landing).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AutopilotSpec {
    /// Airspeed of the trimmed start, m/s (6: the slowest forward-flight trim of §3.2.1.3.1).
    pub initial_airspeed: f64,
    /// The steps, flown in order; the last one is held to the end of the run.
    pub steps: Vec<StepSpec>,
    #[serde(default)]
    pub gains: AutopilotGains,
}

/// One autopilot mode (Table 3.2) with its input parameters. An airspeed, heading or altitude
/// step ends when its target holds within the tolerances of [`AutopilotGains`] for `settle`
/// seconds, or after `timeout` seconds (the world's metrics count it timed out); a mission or
/// return-to-base when its last waypoint is reached; hold and loiter after their duration.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "mode", rename_all = "snake_case", deny_unknown_fields)]
pub enum StepSpec {
    /// Keep the airspeed, heading and altitude of the switch for `duration` s.
    Hold { duration: f64 },
    /// Sigmoid airspeed command to `airspeed` (m/s) with time constant `tau` (s).
    Airspeed { airspeed: f64, tau: f64 },
    /// Turn to `heading_deg` on a circle of `radius` m (`direction` +1 clockwise seen from
    /// above, −1 counter-clockwise, 0 the shorter way), then PD on the heading.
    Heading {
        heading_deg: f64,
        radius: f64,
        #[serde(default)]
        direction: i8,
    },
    /// PD on the altitude to `altitude` m above the start point's ground.
    Altitude { altitude: f64 },
    /// Circle at the current airspeed and altitude for `duration` s.
    Loiter {
        radius: f64,
        direction: i8,
        duration: f64,
    },
    /// Fly `waypoints` `[north, east, altitude]` (m) at `airspeed` with PN guidance.
    Mission {
        airspeed: f64,
        waypoints: Vec<[f64; 3]>,
    },
    /// Fly to the start point (north, east) at `airspeed`, at the current altitude.
    ReturnToBase { airspeed: f64 },
}

impl StepSpec {
    /// Short name for logs and metrics.
    pub fn name(&self) -> &'static str {
        match self {
            StepSpec::Hold { .. } => "hold",
            StepSpec::Airspeed { .. } => "airspeed",
            StepSpec::Heading { .. } => "heading",
            StepSpec::Altitude { .. } => "altitude",
            StepSpec::Loiter { .. } => "loiter",
            StepSpec::Mission { .. } => "mission",
            StepSpec::ReturnToBase { .. } => "return_to_base",
        }
    }
}

/// Guidance gains and the tolerances that end a step.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AutopilotGains {
    /// Heading PD inside 15° of the target (Table 3.2): ψ̇ per rad, and per rad/s.
    pub k_psi: f64,
    pub kd_psi: f64,
    /// Altitude PD: ż per m of error (1/s), and per m/s of climb-rate error.
    pub k_alt: f64,
    pub kd_alt: f64,
    /// Climb-rate command limit, m/s (the default trim grid's ±2 m/s: at 6 m/s and 10 °/s a 3 m/s descent needs more fin than there is).
    pub climb_max: f64,
    /// Yaw-rate command limit, deg/s (the trim grid's ±10 °/s).
    pub yaw_rate_max_deg: f64,
    /// Slew limit on the yaw-rate command, deg/s² (0: none). The mitigation for the sharp
    /// roll after large heading switches (§3.2.1.5).
    pub yaw_accel_max_deg: f64,
    /// PN navigation constant N (5, §3.2.1.4.2).
    pub pn_n: f64,
    /// A waypoint counts as reached within this horizontal distance, m.
    pub acceptance_radius: f64,
    /// Step-end tolerances: airspeed (m/s), heading (deg), altitude (m), held for `settle` s.
    pub airspeed_tol: f64,
    pub heading_tol_deg: f64,
    pub altitude_tol: f64,
    pub settle: f64,
    /// An airspeed, heading or altitude step that has not settled after this long ends anyway,
    /// s (a mission or return-to-base ends only at its waypoint).
    pub timeout: f64,
}

impl Default for AutopilotGains {
    fn default() -> Self {
        Self {
            k_psi: 0.4,
            kd_psi: 0.5,
            k_alt: 0.15,
            kd_alt: 0.3,
            climb_max: 2.0,
            yaw_rate_max_deg: 10.0,
            yaw_accel_max_deg: 0.0,
            pn_n: 5.0,
            acceptance_radius: 30.0,
            airspeed_tol: 0.3,
            heading_tol_deg: 2.0,
            altitude_tol: 1.0,
            settle: 5.0,
            timeout: 240.0,
        }
    }
}

/// Weights and the trim grid of the gain-scheduled LQR (`control.law = "lqr"`).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LqrSpec {
    /// Diagonal Q on (u, w, θ, q) and R on (τM, τDFB, µM, µDFB, δe), in the normalised inputs
    /// of §3.2.1.1.
    pub q_lon: [f64; 4],
    pub r_lon: [f64; 5],
    /// Diagonal Q on (v, φ, p, r) and R on (τDLR, µDLR, δa, δr).
    pub q_lat: [f64; 4],
    pub r_lat: [f64; 4],
    /// The scheduling grid: airspeeds (m/s), yaw rates (deg/s) and climb rates (m/s, NED ż:
    /// negative climbs). Every node must trim; the commands are clamped into the grid.
    pub airspeeds: Vec<f64>,
    pub yaw_rates_deg: Vec<f64>,
    pub climb_rates: Vec<f64>,
    /// LQI: the weight in Q on the integrals of the climb-rate, airspeed and yaw-rate errors
    /// (1/m², 1/m², 1/rad²), which become design states (0: none, the dissertation's design).
    /// Removes the steady errors a model mismatch leaves.
    pub k_i: f64,
}

impl Default for LqrSpec {
    fn default() -> Self {
        Self {
            q_lon: [1.0, 1.0, 10.0, 10.0],
            r_lon: [1.0, 1.0, 1.0, 1.0, 1.0],
            q_lat: [1.0, 10.0, 10.0, 10.0],
            r_lat: [1.0, 1.0, 1.0, 1.0],
            airspeeds: vec![6.0, 8.0, 10.0, 12.0, 15.0],
            yaw_rates_deg: vec![-10.0, -5.0, 0.0, 5.0, 10.0],
            climb_rates: vec![-2.0, -1.0, 0.0, 1.0, 2.0],
            k_i: 0.0,
        }
    }
}

fn increasing(v: &[f64]) -> bool {
    !v.is_empty() && v.iter().all(|x| x.is_finite()) && v.windows(2).all(|w| w[1] > w[0])
}

impl LqrSpec {
    /// `Err((field, message))` under `airship.lqr.`.
    pub fn check(&self) -> Result<(), (String, String)> {
        let bad = |f: &str, m: &str| Err((format!("airship.lqr.{f}"), m.to_string()));
        for (f, w, strict) in [
            ("q_lon", &self.q_lon[..], false),
            ("r_lon", &self.r_lon[..], true),
            ("q_lat", &self.q_lat[..], false),
            ("r_lat", &self.r_lat[..], true),
        ] {
            let ok = w
                .iter()
                .all(|&x| x.is_finite() && if strict { x > 0.0 } else { x >= 0.0 });
            if !ok {
                return bad(
                    f,
                    if strict {
                        "every weight must be > 0 (R is positive definite)"
                    } else {
                        "every weight must be >= 0"
                    },
                );
            }
        }
        for (f, v) in [
            ("airspeeds", &self.airspeeds),
            ("yaw_rates_deg", &self.yaw_rates_deg),
            ("climb_rates", &self.climb_rates),
        ] {
            if !increasing(v) {
                return bad(f, "must be a non-empty, strictly increasing list");
            }
        }
        if self.airspeeds[0] <= 0.0 {
            return bad("airspeeds", "airspeeds must be > 0");
        }
        if !(self.k_i >= 0.0 && self.k_i.is_finite()) {
            return bad("k_i", "must be >= 0");
        }
        Ok(())
    }
}

impl AutopilotSpec {
    /// `Err((field, message))` under `airship.autopilot.`.
    pub fn check(&self) -> Result<(), (String, String)> {
        let bad = |f: String, m: String| Err((format!("airship.autopilot.{f}"), m));
        if !(self.initial_airspeed > 0.0 && self.initial_airspeed.is_finite()) {
            return bad("initial_airspeed".into(), "must be > 0".into());
        }
        if self.steps.is_empty() {
            return bad("steps".into(), "need at least one step".into());
        }
        let pos = |x: f64| x > 0.0 && x.is_finite();
        for (k, s) in self.steps.iter().enumerate() {
            let f = |name: &str| format!("steps[{k}].{name}");
            match s {
                StepSpec::Hold { duration } if !pos(*duration) => {
                    return bad(f("duration"), "must be > 0".into())
                }
                StepSpec::Airspeed { airspeed, tau } => {
                    if !pos(*airspeed) {
                        return bad(f("airspeed"), "must be > 0".into());
                    }
                    if !pos(*tau) {
                        return bad(f("tau"), "must be > 0".into());
                    }
                }
                StepSpec::Heading {
                    heading_deg,
                    radius,
                    direction,
                } => {
                    if !heading_deg.is_finite() {
                        return bad(f("heading_deg"), "must be finite".into());
                    }
                    if !pos(*radius) {
                        return bad(f("radius"), "must be > 0".into());
                    }
                    if !(-1..=1).contains(direction) {
                        return bad(f("direction"), "must be -1, 0 or 1".into());
                    }
                }
                StepSpec::Altitude { altitude } if !pos(*altitude) => {
                    return bad(f("altitude"), "must be > 0".into())
                }
                StepSpec::Loiter {
                    radius,
                    direction,
                    duration,
                } => {
                    if !pos(*radius) {
                        return bad(f("radius"), "must be > 0".into());
                    }
                    if !matches!(direction, -1 | 1) {
                        return bad(f("direction"), "must be -1 or 1".into());
                    }
                    if !pos(*duration) {
                        return bad(f("duration"), "must be > 0".into());
                    }
                }
                StepSpec::Mission {
                    airspeed,
                    waypoints,
                } => {
                    if !pos(*airspeed) {
                        return bad(f("airspeed"), "must be > 0".into());
                    }
                    if waypoints.is_empty() {
                        return bad(f("waypoints"), "need at least one waypoint".into());
                    }
                    if let Some(j) = waypoints
                        .iter()
                        .position(|w| !(w.iter().all(|x| x.is_finite()) && w[2] > 0.0))
                    {
                        return bad(
                            f("waypoints"),
                            format!("waypoint {j}: finite north/east and altitude > 0"),
                        );
                    }
                }
                StepSpec::ReturnToBase { airspeed } if !pos(*airspeed) => {
                    return bad(f("airspeed"), "must be > 0".into())
                }
                _ => {}
            }
        }
        let g = &self.gains;
        let all_pos = [
            g.k_psi,
            g.k_alt,
            g.climb_max,
            g.yaw_rate_max_deg,
            g.pn_n,
            g.acceptance_radius,
            g.airspeed_tol,
            g.heading_tol_deg,
            g.altitude_tol,
            g.settle,
            g.timeout,
        ]
        .iter()
        .all(|&x| pos(x));
        let nonneg = [g.kd_psi, g.kd_alt, g.yaw_accel_max_deg]
            .iter()
            .all(|&x| x >= 0.0 && x.is_finite());
        if !(all_pos && nonneg) {
            return bad(
                "gains".into(),
                "every gain, limit and tolerance must be > 0 (kd_psi, kd_alt, yaw_accel_max_deg >= 0)"
                    .into(),
            );
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Deserialize)]
    struct Wrap {
        autopilot: AutopilotSpec,
    }

    #[test]
    fn steps_parse_by_mode_and_reject_unknown_fields() {
        let w: Wrap = toml::from_str(
            r#"
            [autopilot]
            initial_airspeed = 6.0
            steps = [
              { mode = "airspeed", airspeed = 10.0, tau = 2.0 },
              { mode = "altitude", altitude = 100.0 },
              { mode = "mission", airspeed = 10.0, waypoints = [[500.0, 0.0, 100.0]] },
              { mode = "loiter", radius = 80.0, direction = 1, duration = 60.0 },
              { mode = "return_to_base", airspeed = 8.0 },
            ]
            "#,
        )
        .unwrap();
        assert_eq!(w.autopilot.steps.len(), 5);
        assert_eq!(w.autopilot.steps[3].name(), "loiter");
        assert!(w.autopilot.check().is_ok());
        let e = toml::from_str::<Wrap>(
            r#"
            [autopilot]
            initial_airspeed = 6.0
            steps = [{ mode = "altitude", altitude = 100.0, speed = 3.0 }]
            "#,
        );
        assert!(e.is_err(), "an unknown field must not pass");
        let w: Wrap = toml::from_str(
            r#"
            [autopilot]
            initial_airspeed = 6.0
            steps = [{ mode = "loiter", radius = 80.0, direction = 0, duration = 60.0 }]
            "#,
        )
        .unwrap();
        assert_eq!(
            w.autopilot.check().unwrap_err().0,
            "airship.autopilot.steps[0].direction"
        );
    }

    #[test]
    fn lqr_grid_must_increase() {
        let mut l = LqrSpec::default();
        assert!(l.check().is_ok());
        l.airspeeds = vec![6.0, 6.0];
        assert_eq!(l.check().unwrap_err().0, "airship.lqr.airspeeds");
        let mut l = LqrSpec::default();
        l.r_lat[2] = 0.0;
        assert_eq!(l.check().unwrap_err().0, "airship.lqr.r_lat");
    }
}
