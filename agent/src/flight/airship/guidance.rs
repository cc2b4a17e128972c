//! Take-off and landing guidance (§3.2.2.4.1, eq. 3.33–3.35): reach a waypoint fixed in the
//! inertial frame and hold it, turning the nose toward it and, as the distance shrinks, into
//! the wind like a windsock.
//!
//! r_p = R_BI (x_WP − x_I) in the body frame. The dissertation uses the unit vector r̂_p;
//! here r̃_p = r_p / max(‖r_p‖, d0) so the command fades out inside the approach distance d0
//! instead of chattering around the point, and the position terms are scaled by the
//! approach speed. W = R_BI v_W is the wind in the body frame.

use skein_core::math::Vec3;

/// Slowest backing-up airspeed in take-off and landing, m/s.
pub const U_REVERSE: f64 = 0.5;

/// Commands of eq. 3.33–3.35.
#[derive(Debug, Clone, Copy, Default)]
pub struct HoverCmd {
    /// Yaw-rate command ψ̇_c, rad/s.
    pub yaw_rate: f64,
    /// Forward and vertical airspeed commands u_c, w_c, m/s.
    pub u: f64,
    pub w: f64,
}

#[derive(Debug, Clone, Copy)]
pub struct HoverLimits {
    /// u_Hmax, w_Hmax (m/s), ψ̇_Hmax (rad/s).
    pub u_max: f64,
    pub w_max: f64,
    pub yaw_rate_max: f64,
    /// Approach distance d0 (m) and speed (m/s).
    pub d0: f64,
    pub speed: f64,
}

/// `r_p`: waypoint offset in the body frame; `wind_b`: wind in the body frame.
pub fn hover(r_p: &Vec3, wind_b: &Vec3, l: &HoverLimits) -> HoverCmd {
    let n = r_p.norm();
    let r = r_p / n.max(l.d0);
    let c = |x: f64| x.clamp(-1.0, 1.0);
    // Yaw: toward the point (the unit vector's r̂_py, as printed) and against the wind's side
    // component (eq. 3.33). Within 1 m the direction is noise and only the windsock term acts.
    let r_hat_y = if n > 1.0 { r_p.y / n } else { 0.0 };
    let yaw_rate = 0.5 * l.yaw_rate_max * (c(r_hat_y) - c(wind_b.y / l.u_max));
    // u_c = clamp(r_px − W_u, 0, u_Hmax); w_c = clamp(r_pz − W_w, ±w_Hmax) (eq. 3.34–3.35).
    // The lower bound is −U_REVERSE rather than 0: the reversible motors back out of a small
    // overshoot instead of leaving the airship parked beside the point.
    let u = (l.speed * r.x - wind_b.x).clamp(-U_REVERSE, l.u_max);
    let w = (l.speed * r.z - wind_b.z).clamp(-l.w_max, l.w_max);
    HoverCmd { yaw_rate, u, w }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lim() -> HoverLimits {
        HoverLimits {
            u_max: 6.0,
            w_max: 1.0,
            yaw_rate_max: 0.2,
            d0: 10.0,
            speed: 2.0,
        }
    }

    #[test]
    fn windsock_and_station_keeping() {
        // On the point, wind from the right (air moving left, W_v < 0): turn right, into it.
        let c = hover(&Vec3::zeros(), &Vec3::new(0.0, -4.0, 0.0), &lim());
        assert!(c.yaw_rate > 0.0);
        // Head-wind of 4 m/s: fly 4 m/s through the air to stand still.
        let c = hover(&Vec3::zeros(), &Vec3::new(-4.0, 0.0, 0.0), &lim());
        assert!((c.u - 4.0).abs() < 1e-12 && c.yaw_rate.abs() < 1e-12);
        // Climb: the point is 25 m up (body −z).
        let c = hover(&Vec3::new(0.0, 0.0, -25.0), &Vec3::zeros(), &lim());
        assert!((c.w + 1.0).abs() < 1e-12);
    }
}
