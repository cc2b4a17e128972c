//! `[payload_control]`: the suspended-payload controllers of §3.1.2 (one vehicle, a point
//! payload) and §4.1.2 (m vehicles, a rigid payload), flown by every node with
//! `flight = "carrier"`. It holds what every carrier knows beforehand (Remark 4.1.6): the
//! payload's desired trajectory, the method, the gains (§3.1.2.1, Table 4.3); and the
//! catch-up time after which the world judges the tracking. Its check also ties the carriers to
//! exactly one cable team.

use serde::Deserialize;

use super::{CableTeam, Ctx, FlightKind, RawScenario};
use crate::error::FileError;
use crate::math::Vec3;
use crate::topology::Topology;

/// The three ways of guiding the carriers (§4.1.3.3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PayloadMethod {
    /// Method 1: the vehicle's desired position is the catenary's far end for the desired
    /// tension at the payload (§4.1.2.3).
    #[default]
    Catenary,
    /// Method 2: the same chain, but the desired position is a straight rigid link of the
    /// cable's length along the desired tension.
    RigidLink,
    /// Method 3 (Ref. [13]): only the tension, cable-attitude and gravity terms of eq. 4.4;
    /// no vehicle position, velocity or acceleration feedback.
    ForceOnly,
}

/// Heading of the payload along its trajectory.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HeadingLaw {
    /// ψ_Pd = atan2(v_y, v_x) of the desired velocity, no roll or pitch (§4.1.3.1.3).
    Velocity,
    /// Held at zero.
    #[default]
    Fixed,
}

/// The ∞ trajectory of §3.1.2.1 and Table 4.2, in NED from `center`:
/// x = r_x sin(ω_x t), y = r_y cos(ω_y t) − r_y, altitude = r_z sin(ω_z t) (z = −altitude).
/// (§3.1.2.1 prints `cos(ω_y)`; the `t` is restored.)
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PayloadTrajectory {
    /// NED, m: where the payload is at t = 0.
    pub center: [f64; 3],
    /// r_x, r_y, r_z, m.
    pub radius: [f64; 3],
    /// ω_x, ω_y, ω_z, rad/s.
    pub omega: [f64; 3],
    #[serde(default)]
    pub heading: HeadingLaw,
}

/// The payload's desired state at one time.
#[derive(Debug, Clone, Copy, Default)]
pub struct PayloadRef {
    pub x: Vec3,
    pub v: Vec3,
    pub a: Vec3,
    /// Jerk, m/s³ (the desired tension's rate needs it).
    pub j: Vec3,
    /// Heading ψ, its rate and acceleration (rad, rad/s, rad/s²); roll and pitch are zero.
    pub yaw: f64,
    pub yaw_rate: f64,
    pub yaw_acc: f64,
}

impl PayloadTrajectory {
    pub fn sample(&self, t: f64) -> PayloadRef {
        let [rx, ry, rz] = self.radius;
        let [wx, wy, wz] = self.omega;
        let (sx, cx) = (wx * t).sin_cos();
        let (sy, cy) = (wy * t).sin_cos();
        let (sz, cz) = (wz * t).sin_cos();
        let x = Vec3::from(self.center) + Vec3::new(rx * sx, ry * cy - ry, -rz * sz);
        let v = Vec3::new(rx * wx * cx, -ry * wy * sy, -rz * wz * cz);
        let a = Vec3::new(-rx * wx * wx * sx, -ry * wy * wy * cy, rz * wz * wz * sz);
        let j = Vec3::new(
            -rx * wx.powi(3) * cx,
            ry * wy.powi(3) * sy,
            rz * wz.powi(3) * cz,
        );
        let (mut yaw, mut yaw_rate, mut yaw_acc) = (0.0, 0.0, 0.0);
        let d = v.x * v.x + v.y * v.y;
        if self.heading == HeadingLaw::Velocity && d > 1e-12 {
            // ψ = atan2(v_y, v_x): ψ̇ = N/D with N = v_x a_y − v_y a_x, D = v_x² + v_y².
            let n = v.x * a.y - v.y * a.x;
            let dn = v.x * j.y - v.y * j.x;
            let dd = 2.0 * (v.x * a.x + v.y * a.y);
            yaw = v.y.atan2(v.x);
            yaw_rate = n / d;
            yaw_acc = (dn * d - n * dd) / (d * d);
        }
        PayloadRef {
            x,
            v,
            a,
            j,
            yaw,
            yaw_rate,
            yaw_acc,
        }
    }
}

/// `[payload_control]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PayloadControlSpec {
    #[serde(default)]
    pub method: PayloadMethod,
    pub trajectory: PayloadTrajectory,
    /// s: the catch-up from the hanging start; tracking is judged after it.
    pub catch_up: f64,
    /// Vehicle position and velocity gains K_xQ, K_vQ (N/m, N s/m).
    pub k_x_q: f64,
    pub k_v_q: f64,
    /// Virtual-link attitude and rate gains K_q, K_ω (1/s², 1/s: eq. 3.16 and 4.2 scale them
    /// by M_Q L).
    pub k_q: f64,
    pub k_w: f64,
    /// Payload position and velocity gains K_xP, K_vP (N/m, N s/m), per axis.
    pub k_x_p: [f64; 3],
    pub k_v_p: [f64; 3],
    /// Payload attitude and rate gains K_RP, K_ωP (N m/rad, N m s/rad), per body axis
    /// (a rigid payload; Table 4.3 gives none).
    #[serde(default)]
    pub k_r_p: [f64; 3],
    #[serde(default)]
    pub k_w_p: [f64; 3],
    /// Natural frequency of the critically damped virtual-link filters (§4.1.2.4), rad/s.
    #[serde(default = "twenty")]
    pub filter_omega: f64,
    /// Natural frequency of the filter that takes the payload's acceleration from its sensed
    /// velocity (the desired tension's rate), rad/s.
    #[serde(default = "two_hundred")]
    pub accel_filter_omega: f64,
    /// The carriers' own heading, deg (b1d of eq. 4.4).
    #[serde(default)]
    pub yaw_deg: f64,
    /// A carrier not heard for this long is out, and the tensions are re-solved without it, s.
    #[serde(default = "lost_after")]
    pub lost_after: f64,
    /// Payload error band the recovery after a carrier loss is judged against, m.
    #[serde(default = "recovery_band")]
    pub recovery_band: f64,
}

fn twenty() -> f64 {
    20.0
}
fn two_hundred() -> f64 {
    200.0
}
fn lost_after() -> f64 {
    0.05
}
fn recovery_band() -> f64 {
    0.1
}

impl PayloadControlSpec {
    /// Field and message of the first bad value.
    pub fn check(&self) -> Result<(), (String, String)> {
        let f = |x: &str| format!("payload_control.{x}");
        for (n, v) in [
            ("catch_up", self.catch_up),
            ("k_x_q", self.k_x_q),
            ("k_v_q", self.k_v_q),
            ("k_q", self.k_q),
            ("k_w", self.k_w),
            ("lost_after", self.lost_after),
            ("recovery_band", self.recovery_band),
        ] {
            if v.is_nan() || v < 0.0 {
                return Err((f(n), format!("must be >= 0, got {v}")));
            }
        }
        for (n, v) in [
            ("filter_omega", self.filter_omega),
            ("accel_filter_omega", self.accel_filter_omega),
        ] {
            if v.is_nan() || v <= 0.0 {
                return Err((f(n), "must be > 0".into()));
            }
        }
        for (n, v) in [
            ("k_x_p", self.k_x_p),
            ("k_v_p", self.k_v_p),
            ("k_r_p", self.k_r_p),
            ("k_w_p", self.k_w_p),
        ] {
            if v.iter().any(|x| x.is_nan() || *x < 0.0) {
                return Err((f(n), "every gain must be >= 0".into()));
            }
        }
        if self.trajectory.omega.iter().any(|w| w.is_nan()) {
            return Err((f("trajectory.omega"), "must be finite".into()));
        }
        Ok(())
    }
}

/// The carriers (`flight = "carrier"`) need `[payload_control]`, and they are exactly one cable
/// team: one payload, one desired trajectory, the whole team carrying.
pub(super) fn check_carriers(
    raw: &RawScenario,
    flights: &[FlightKind],
    cable_teams: &[CableTeam],
    topology: &Topology,
    cx: &Ctx,
) -> Result<(), FileError> {
    let carriers: Vec<usize> = (0..flights.len())
        .filter(|&i| flights[i] == FlightKind::Carrier)
        .collect();
    let Some(&i) = carriers.first() else {
        return Ok(());
    };
    let field = format!("nodes.{}.flight", topology.nodes[i]);
    let Some(pc) = &raw.payload_control else {
        return Err(cx.err(
            &field,
            "a carrier flies the [payload_control] section; there is none".into(),
        ));
    };
    pc.check().map_err(|e| cx.at(e))?;
    let team = cable_teams.iter().find(|c| c.agents.contains(&i));
    let ok = team.is_some_and(|t| {
        t.agents.len() == carriers.len() && carriers.iter().all(|c| t.agents.contains(c))
    });
    if !ok {
        return Err(cx.err(
            &field,
            "every carrier is in one cable team, and every vehicle of that team is a carrier"
                .into(),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The analytic derivatives agree with central differences of the samples.
    #[test]
    fn trajectory_derivatives_match_differences() {
        let tr = PayloadTrajectory {
            center: [0.0, 0.0, -5.0],
            radius: [1.0, 2.0, 0.5],
            omega: [
                0.1 * std::f64::consts::PI,
                0.05 * std::f64::consts::PI,
                0.1 * std::f64::consts::PI,
            ],
            heading: HeadingLaw::Velocity,
        };
        let h = 1e-5;
        for &t in &[0.3, 4.0, 11.7, 26.1] {
            let (a, b, c) = (tr.sample(t - h), tr.sample(t), tr.sample(t + h));
            assert!(((c.x - a.x) / (2.0 * h) - b.v).norm() < 1e-8);
            assert!(((c.v - a.v) / (2.0 * h) - b.a).norm() < 1e-8);
            assert!(((c.a - a.a) / (2.0 * h) - b.j).norm() < 1e-8);
            assert!(((c.yaw - a.yaw) / (2.0 * h) - b.yaw_rate).abs() < 1e-6);
            assert!(((c.yaw_rate - a.yaw_rate) / (2.0 * h) - b.yaw_acc).abs() < 1e-5);
        }
        let s = tr.sample(0.0);
        assert!((s.x - Vec3::new(0.0, 0.0, -5.0)).norm() < 1e-15);
        assert!(s.yaw.abs() < 1e-15, "heading along +x at the start");
    }
}
