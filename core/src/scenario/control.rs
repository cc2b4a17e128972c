//! `[control]`: the multi-rotor flight software's law and gains (consensus, geometric
//! attitude control, ESO, avoidance, limits).

use serde::Deserialize;

use super::{Ctx, FlightKind, VehicleKind};
use crate::error::FileError;

/// Flight software gains.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControlSpec {
    /// `consensus`: second-order leader–follower consensus (eq. 4.6–4.9).
    pub law: String,
    /// Position gain k_x, 1/s² (consensus only).
    #[serde(default)]
    pub k_x: f64,
    /// Velocity gain k_v, 1/s (consensus only).
    #[serde(default)]
    pub k_v: f64,
    /// Limit on the commanded acceleration magnitude, m/s².
    #[serde(default = "a_max")]
    pub a_max: f64,
    /// Commanded heading, deg.
    #[serde(default)]
    pub yaw_deg: f64,
    /// Attitude gain k_R per unit inertia, 1/s² (geometric control, §3.1.2).
    #[serde(default = "k_r")]
    pub k_r: f64,
    /// Angular-rate gain k_Ω per unit inertia, 1/s.
    #[serde(default = "k_om")]
    pub k_omega: f64,
    /// Yaw attitude gain, 1/s². Yaw authority comes only from rotor drag torque (k_M), so a
    /// roll/pitch-sized gain would turn attitude noise into large differential thrust.
    #[serde(default = "k_r_yaw")]
    pub k_r_yaw: f64,
    /// Yaw rate gain, 1/s.
    #[serde(default = "k_om_yaw")]
    pub k_omega_yaw: f64,
    /// Run the extended state observer and cancel its disturbance estimate (§4.2.3).
    #[serde(default)]
    pub eso: bool,
    /// ESO bandwidth ω_o, rad/s (all observer poles at −ω_o).
    #[serde(default = "eso_bw")]
    pub eso_bandwidth: f64,
    /// Saturation of the horizontal part of e_x, m (Remark 4.2.4): long transitions at bounded
    /// speed.
    pub e_x_max: Option<f64>,
    /// Collision avoidance: neighbours closer than this push the agent away, m (0 = off).
    #[serde(default)]
    pub avoid_radius: f64,
    /// Gain of the avoidance barrier k_avoid (R/r − 1), m/s² (reached at r = R/2).
    #[serde(default = "k_avoid")]
    pub k_avoid: f64,
    /// Largest commanded tilt, deg: the horizontal part of the thrust vector is clipped so
    /// the vertical part is never traded away.
    #[serde(default = "tilt_max")]
    pub tilt_max_deg: f64,
    /// Smallest commanded vertical thrust, as a fraction of g: rotors never idle, so moment
    /// authority stays (an upward disturbance estimate can otherwise cancel most of g).
    #[serde(default = "thrust_min")]
    pub thrust_min_g: f64,
    /// Time constant of the first-order low-pass on the commanded acceleration before the
    /// attitude loop, s (0: none). Zero-mean sensor noise passed through the consensus sums
    /// becomes rotor-speed jitter, and through ω = √(f/k_F) and the motor lag a steady loss
    /// of thrust (E[√f] < √E[f]): hover8 sagged 14 cm on its shipped noise. 0.05 s (20 rad/s,
    /// under the 30 rad/s attitude loop, over the formation modes) removes it (0.6 cm).
    #[serde(default = "acc_filter")]
    pub acc_filter_tau: f64,
}

fn acc_filter() -> f64 {
    0.05
}

fn tilt_max() -> f64 {
    35.0
}

fn thrust_min() -> f64 {
    0.3
}

fn k_avoid() -> f64 {
    4.0
}

fn eso_bw() -> f64 {
    5.0
}

fn k_r_yaw() -> f64 {
    36.0
}
fn k_om_yaw() -> f64 {
    8.4
}

fn a_max() -> f64 {
    5.0
}
fn k_r() -> f64 {
    900.0
}
fn k_om() -> f64 {
    42.0
}

impl ControlSpec {
    /// The law and every gain and limit. With `no_consensus` (no node named under `[nodes]`
    /// flies consensus) the law and consensus gains are not asked for here;
    /// [`ControlSpec::check_flown`] asks again once every node's flight software is known.
    pub(super) fn check(&self, no_consensus: bool, cx: &Ctx) -> Result<(), FileError> {
        if !no_consensus && self.law != "consensus" {
            return Err(cx.err(
                "control.law",
                format!("unknown law {:?}; known: consensus", self.law),
            ));
        }
        for (f, v) in [
            ("control.k_x", if no_consensus { 1.0 } else { self.k_x }),
            ("control.k_v", if no_consensus { 1.0 } else { self.k_v }),
            ("control.a_max", self.a_max),
            ("control.k_r", self.k_r),
            ("control.k_omega", self.k_omega),
            ("control.k_r_yaw", self.k_r_yaw),
            ("control.k_omega_yaw", self.k_omega_yaw),
            ("control.eso_bandwidth", self.eso_bandwidth),
            ("control.e_x_max", self.e_x_max.unwrap_or(1.0)),
            ("control.thrust_min_g", self.thrust_min_g),
        ] {
            cx.pos(f, v)?;
        }
        if !(self.tilt_max_deg > 0.0 && self.tilt_max_deg < 90.0) {
            return Err(cx.err(
                "control.tilt_max_deg",
                format!("must be in (0, 90), got {}", self.tilt_max_deg),
            ));
        }
        if self.thrust_min_g > 1.0 {
            return Err(cx.err(
                "control.thrust_min_g",
                format!(
                    "must be <= 1 (a floor above hover), got {}",
                    self.thrust_min_g
                ),
            ));
        }
        if self.avoid_radius < 0.0 || self.k_avoid < 0.0 {
            let f = if self.avoid_radius < 0.0 {
                "control.avoid_radius"
            } else {
                "control.k_avoid"
            };
            return Err(cx.err(f, "must be >= 0".into()));
        }
        Ok(())
    }

    /// Some node left out of `[nodes]` flies consensus after all: its law and gains.
    pub(super) fn check_flown(
        &self,
        kinds: &[VehicleKind],
        flights: &[FlightKind],
        no_consensus: bool,
        cx: &Ctx,
    ) -> Result<(), FileError> {
        let flown = (0..kinds.len())
            .any(|i| kinds[i] == VehicleKind::Multirotor && flights[i] == FlightKind::Default);
        if flown && no_consensus {
            if self.law != "consensus" {
                return Err(cx.err(
                    "control.law",
                    format!("unknown law {:?}; known: consensus", self.law),
                ));
            }
            cx.pos("control.k_x", self.k_x)?;
            cx.pos("control.k_v", self.k_v)?;
        }
        Ok(())
    }
}
