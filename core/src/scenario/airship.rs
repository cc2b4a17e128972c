//! The `[airship]` section of a scenario (`vehicle.kind = "airship"`): mission (take-off,
//! waypoints, landing), NDI / allocation / TECS / guidance gains and the pass criteria
//! (dissertation §3.2.2, scenario 9 of SPEC §5), and the check that every released guest is
//! docked. Units SI, angles in the units each field names.

use serde::Deserialize;

use super::{Ctx, RawScenario};
use crate::error::FileError;
use crate::topology::Topology;

/// Mission, gains and criteria of one airship.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AirshipSpec {
    /// Take-off, waypoints and landing (the NDI guidance of §3.2.2.4); unused with `autopilot`.
    #[serde(default)]
    pub mission: MissionSpec,
    /// Table 3.2's autopilot modes from trimmed forward flight (§3.2.1.4), for either law.
    #[serde(default)]
    pub autopilot: Option<super::autopilot::AutopilotSpec>,
    /// The gain-scheduled LQR (`control.law = "lqr"`, §3.2.1.2–3.2.1.3).
    #[serde(default)]
    pub lqr: super::autopilot::LqrSpec,
    #[serde(default)]
    pub control: AirshipControlSpec,
    #[serde(default)]
    pub criteria: AirshipCriteria,
    /// The world's airship: the dissertation's (Tables 2.1–2.4) with these changes.
    #[serde(default)]
    pub model: AirshipModelSpec,
    /// The flight software's own model of its airship (NDI inversion, allocation, TECS);
    /// default: the world's. Set it to fly with a model mismatch.
    #[serde(default)]
    pub flight_model: Option<AirshipModelSpec>,
}

/// Changes to the dissertation's airship parameters (each absent field keeps its value).
#[derive(Debug, Clone, Copy, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AirshipModelSpec {
    /// Total mass m_T, kg (43.125: ρV + 0.25 kg heavy).
    pub mass: Option<f64>,
    /// Hull volume for buoyancy, m³ (35); the reference area S_H = V^(2/3) follows it.
    pub volume: Option<f64>,
    /// Factor on the Table 2.2 inertia about the nose.
    pub inertia_scale: Option<f64>,
    /// Motor thrust limit, N per motor (25).
    pub thrust_max: Option<f64>,
    /// Motor (thrust and tilt) and fin time constants, s (0.2 and 1.0).
    pub tau_motor: Option<f64>,
    pub tau_fin: Option<f64>,
    /// Hull zero-lift drag coefficient CDh0 (0.025, Table 2.4).
    pub cdh0: Option<f64>,
    /// Factor on Lamb's added-mass coefficients k1, k2, k3 (1).
    pub added_mass_scale: Option<f64>,
    /// Factor on the fins' lift-curve slope (1; 3.5 /rad).
    pub fin_lift_scale: Option<f64>,
}

impl AirshipModelSpec {
    /// Every given value must be finite and positive: `Err((field, message))`.
    fn check(&self, section: &str) -> Result<(), (String, String)> {
        for (k, v) in [
            ("mass", self.mass),
            ("volume", self.volume),
            ("inertia_scale", self.inertia_scale),
            ("thrust_max", self.thrust_max),
            ("tau_motor", self.tau_motor),
            ("tau_fin", self.tau_fin),
            ("cdh0", self.cdh0),
            ("added_mass_scale", self.added_mass_scale),
            ("fin_lift_scale", self.fin_lift_scale),
        ] {
            if let Some(v) = v {
                if !(v.is_finite() && v > 0.0) {
                    return Err((
                        format!("airship.{section}.{k}"),
                        format!("must be > 0, got {v}"),
                    ));
                }
            }
        }
        Ok(())
    }
}

/// Take off at the start, fly the waypoints with L1 tracking, land at the start.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MissionSpec {
    /// Take-off altitude above ground, m.
    pub takeoff_altitude: f64,
    /// Waypoints `[north, east, speed]` (m, m, m/s): `speed` is the airspeed on the leg
    /// leading to the waypoint. The last one is the landing spot.
    pub waypoints: Vec<[f64; 3]>,
    /// Altitude above the start on the leg to each waypoint, m (one per waypoint); default:
    /// `takeoff_altitude` on every leg. A change is flown as a ramp at `control.climb_max`
    /// from the waypoint switch. The last entry is the altitude the landing approach holds
    /// before the final descent.
    #[serde(default)]
    pub altitudes: Option<Vec<f64>>,
    /// Hold station after the take-off: the CG stays over the start at `takeoff_altitude` for
    /// the rest of the run, and there are no waypoints (an airship others fly around).
    #[serde(default)]
    pub hold: bool,
    /// Docked vehicles to release, each at its time: the flight software asks the world.
    #[serde(default)]
    pub release: Vec<ReleaseSpec>,
    /// Loiter over the last waypoint at the last leg's altitude instead of landing there.
    #[serde(default)]
    pub loiter: bool,
    /// Relay the leader: the airship hears the virtual leader and publishes its leader
    /// estimate (dead-reckoned while the leader is silent) as its share, so a multi-rotor
    /// whose only link to the leader goes through the airship is pinned through it (the
    /// "mobile station" of §4.2.4.5). Its formation offset must then be zero.
    #[serde(default)]
    pub relay_leader: bool,
    /// Horizontal distance at which take-off (at altitude) and a waypoint count as reached, m.
    #[serde(default = "acc_radius")]
    pub acceptance_radius: f64,
    /// Horizontal distance to the landing spot below which the descent starts, m.
    #[serde(default = "descent_radius")]
    pub descent_radius: f64,
}

impl Default for MissionSpec {
    fn default() -> Self {
        Self {
            takeoff_altitude: 25.0,
            waypoints: Vec::new(),
            altitudes: None,
            hold: false,
            release: Vec::new(),
            loiter: false,
            relay_leader: false,
            acceptance_radius: acc_radius(),
            descent_radius: descent_radius(),
        }
    }
}

/// `{ guest = "uav1", at = 20.0 }`: release `guest` at `at` s.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReleaseSpec {
    pub guest: String,
    pub at: f64,
}

impl MissionSpec {
    /// Altitude above the start on leg `k` (to waypoint `k`), m.
    pub fn leg_altitude(&self, k: usize) -> f64 {
        self.altitudes
            .as_ref()
            .and_then(|a| a.get(k.min(self.waypoints.len() - 1)).copied())
            .unwrap_or(self.takeoff_altitude)
    }
}

fn acc_radius() -> f64 {
    15.0
}
fn descent_radius() -> f64 {
    3.0
}

/// Gains; the defaults are the ones the shipped scenarios justify in their comments.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AirshipControlSpec {
    /// NDI error gains K_ζ for [u w p q r], 1/s (eq. 3.24).
    pub k_zeta: [f64; 5],
    /// Command-filter bandwidths Ω_ζ for [u w p q r], rad/s.
    pub omega_zeta: [f64; 5],
    /// Integral gains on the NDI's tracking error for [u w p q r], 1/s² (default 0: the
    /// printed law). Absorbs the constant drift error of a model mismatch.
    #[serde(default)]
    pub k_i_zeta: [f64; 5],
    /// Attitude gains turning roll and pitch errors into p and q commands, 1/s.
    pub k_att: f64,
    /// Altitude gain: climb-rate command per metre of altitude error, 1/s (PD, Remark 3.2.8).
    pub k_alt: f64,
    /// Max climb/descent rate in waypoint mode, m/s.
    pub climb_max: f64,
    /// Airspeed below which only the motors are allocated (pseudo-inverse), m/s.
    pub hover_speed: f64,
    /// Airspeed above which the fins take the full moment share (daisy chain), m/s.
    pub forward_speed: f64,
    /// Take-off/landing limits u_Hmax (m/s), w_Hmax (m/s), ψ̇_Hmax (rad/s) of eq. 3.33–3.35.
    pub u_hmax: f64,
    pub w_hmax: f64,
    pub yaw_rate_hmax: f64,
    /// Distance inside which the take-off/landing position command is proportional, m.
    pub approach_distance: f64,
    /// Ground speed toward the take-off/landing point when farther than that, m/s.
    pub approach_speed: f64,
    /// Least ground speed along a leg, m/s: the airspeed command is raised above the leg's
    /// airspeed when the wind would otherwise stop (or push back) the airship.
    pub min_ground_speed: f64,
    /// L1 look-ahead distance, m, and gain k_L (eq. 3.36–3.38).
    pub l1: f64,
    pub k_l: f64,
    /// Yaw-rate limit in waypoint mode, rad/s.
    pub yaw_rate_max: f64,
    /// Lock the motor tilt forward on the cruise legs (every leg but the last, the landing
    /// approach) and control airspeed and altitude with TECS (§3.2.2.3); default false.
    pub tecs: bool,
    /// TECS gains K_T and K_D (K_D > K_T), 1/s.
    pub k_t: f64,
    pub k_d: f64,
    /// Fin actuator compensation bandwidth λ, rad/s (0: off). The fins are commanded
    /// ψ + τ_fin λ (ψ_d − ψ), so the 1 s first-order servo reaches the allocated ψ_d with the
    /// time constant 1/λ (within the ±fin_max limit). Needed with the tilt locked, where the fins
    /// alone hold the Munk-unstable pitch.
    #[serde(default)]
    pub fin_bandwidth: f64,
    /// Schedule on the attached mass: at each release the flight software rebuilds its model
    /// (mass, inertia, CG, added mass) without the guest. `false` keeps the loaded model, as
    /// gains tuned for the loaded airship would (the dissertation's case); default true.
    #[serde(default = "yes")]
    pub mass_schedule: bool,
}

fn yes() -> bool {
    true
}

impl Default for AirshipControlSpec {
    fn default() -> Self {
        Self {
            k_zeta: [0.8, 1.0, 2.0, 1.5, 1.5],
            omega_zeta: [1.0, 1.5, 4.0, 3.0, 3.0],
            k_i_zeta: [0.0; 5],
            k_att: 1.0,
            k_alt: 0.3,
            climb_max: 2.0,
            hover_speed: 2.0,
            forward_speed: 4.0,
            u_hmax: 3.0,
            w_hmax: 1.0,
            yaw_rate_hmax: 0.2,
            approach_distance: 10.0,
            approach_speed: 2.0,
            min_ground_speed: 2.0,
            l1: 40.0,
            k_l: 2.0,
            yaw_rate_max: 0.15,
            tecs: false,
            k_t: 0.5,
            k_d: 1.0,
            fin_bandwidth: 0.0,
            mass_schedule: true,
        }
    }
}

/// Parameters of the airship mission metrics (the criteria on them are in `[criteria]`).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AirshipCriteria {
    /// Seconds after a waypoint switch excluded from the cross-track RMS (turn transient).
    pub turn_transient: Option<f64>,
    /// `mission.hold`: seconds after the CG first came within 1 m of the hold point left out
    /// of the station error (20).
    pub station_settle: Option<f64>,
}

impl AirshipSpec {
    /// Validation: `Err((field, message))` with the dotted field under `airship.`.
    pub fn check(&self) -> Result<(), (String, String)> {
        self.model.check("model")?;
        if let Some(f) = &self.flight_model {
            f.check("flight_model")?;
        }
        let m = &self.mission;
        let bad = |f: &str, msg: String| Err((format!("airship.{f}"), msg));
        self.lqr.check()?;
        if let Some(a) = &self.autopilot {
            if !m.waypoints.is_empty() || m.hold || m.loiter {
                return bad(
                    "autopilot",
                    "the autopilot replaces [airship.mission]: give one or the other".into(),
                );
            }
            return a.check();
        }
        if m.takeoff_altitude <= 0.0 {
            return bad("mission.takeoff_altitude", "must be > 0".into());
        }
        if m.hold && !m.waypoints.is_empty() {
            return bad(
                "mission.waypoints",
                "hold = true holds station: no waypoints".into(),
            );
        }
        if !m.hold && m.waypoints.len() < 2 {
            return bad(
                "mission.waypoints",
                "need at least two waypoints (the last is the landing or loiter spot)".into(),
            );
        }
        if m.hold && m.loiter {
            return bad(
                "mission.loiter",
                "hold and loiter exclude each other".into(),
            );
        }
        if let Some(k) = m.waypoints.iter().position(|w| w[2] <= 0.0) {
            return bad(
                "mission.waypoints",
                format!("waypoint {k}: speed must be > 0"),
            );
        }
        if let Some(a) = &m.altitudes {
            if a.len() != m.waypoints.len() {
                return bad(
                    "mission.altitudes",
                    format!("need one per waypoint ({})", m.waypoints.len()),
                );
            }
            if a.iter().any(|&h| h <= 0.0) {
                return bad("mission.altitudes", "every altitude must be > 0".into());
            }
        }
        let c = &self.control;
        if !(c.fin_bandwidth >= 0.0 && c.fin_bandwidth.is_finite()) {
            return bad("control.fin_bandwidth", "must be >= 0".into());
        }
        let positive = c
            .k_zeta
            .iter()
            .chain(&c.omega_zeta)
            .chain(&[
                c.k_att,
                c.k_alt,
                c.climb_max,
                c.u_hmax,
                c.w_hmax,
                c.yaw_rate_hmax,
                c.approach_distance,
                c.approach_speed,
                c.l1,
                c.min_ground_speed,
                c.k_l,
                c.yaw_rate_max,
                c.k_t,
                c.k_d,
                m.acceptance_radius,
                m.descent_radius,
            ])
            .all(|&v| v > 0.0);
        if !positive {
            return bad("control", "every gain and limit must be > 0".into());
        }
        if c.forward_speed <= c.hover_speed {
            return bad("control.forward_speed", "must be > hover_speed".into());
        }
        if c.k_d <= c.k_t {
            return bad("control.k_d", "TECS needs k_d > k_t".into());
        }
        Ok(())
    }
}

/// Every guest the mission releases is docked (on the airship, the only host).
pub(super) fn check_releases(
    raw: &RawScenario,
    topology: &Topology,
    docks: &[(usize, usize, [f64; 3])],
    cx: &Ctx,
) -> Result<(), FileError> {
    let Some(a) = &raw.airship else {
        return Ok(());
    };
    for (k, r) in a.mission.release.iter().enumerate() {
        let ok = topology
            .nodes
            .iter()
            .position(|n| *n == r.guest)
            .is_some_and(|g| docks.iter().any(|&(gg, _, _)| gg == g));
        if !ok {
            return Err(cx.err(
                &format!("airship.mission.release[{k}].guest"),
                format!("{:?} is not docked on the airship", r.guest),
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mission(altitudes: Option<Vec<f64>>) -> MissionSpec {
        MissionSpec {
            waypoints: vec![[100.0, 0.0, 10.0], [0.0, 0.0, 4.0]],
            altitudes,
            ..MissionSpec::default()
        }
    }

    #[test]
    fn leg_altitudes_default_to_the_take_off_altitude() {
        let m = mission(None);
        assert_eq!(m.leg_altitude(0), 25.0);
        assert_eq!(m.leg_altitude(5), 25.0);
        let m = mission(Some(vec![40.0, 30.0]));
        assert_eq!(m.leg_altitude(0), 40.0);
        // Past the last leg (landing): the last leg's altitude.
        assert_eq!(m.leg_altitude(2), 30.0);
        let spec = |m| AirshipSpec {
            mission: m,
            control: AirshipControlSpec::default(),
            criteria: AirshipCriteria::default(),
            model: AirshipModelSpec::default(),
            flight_model: None,
            autopilot: None,
            lqr: Default::default(),
        };
        assert!(spec(mission(Some(vec![40.0, 30.0]))).check().is_ok());
        let e = spec(mission(Some(vec![40.0]))).check().unwrap_err();
        assert_eq!(e.0, "airship.mission.altitudes");
    }
}
