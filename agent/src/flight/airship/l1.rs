//! L1 straight-line waypoint tracking (§3.2.2.4.2, eq. 3.36–3.38): cross and along-track
//! velocity, cross-track error d, γ = γ1 + γ2 with γ2 limited to ±45°, and the yaw-rate
//! command ψ̇_c = k_L ‖v_xy‖ / L1 · sin γ. Horizontal NED (north, east), m and m/s.

use nalgebra::Vector2;

/// 2-D cross product a × b (NED: positive when b is clockwise of a).
#[inline]
pub fn cross(a: &Vector2<f64>, b: &Vector2<f64>) -> f64 {
    a.x * b.y - a.y * b.x
}

/// Result of one L1 evaluation.
#[derive(Debug, Clone, Copy, Default)]
pub struct L1Out {
    /// Yaw-rate command, rad/s.
    pub yaw_rate: f64,
    /// Cross-track error d, m (eq. 3.38; negative right of the path).
    pub d: f64,
    /// Along-track distance from A, m.
    pub along: f64,
    /// Leg length |AB|, m.
    pub length: f64,
}

/// Guidance along A→B for position `p`, ground velocity `v` and heading `psi` (used when
/// the airship is too slow for its velocity direction to mean much).
pub fn track(
    a: &Vector2<f64>,
    b: &Vector2<f64>,
    p: &Vector2<f64>,
    v: &Vector2<f64>,
    psi: f64,
    l1: f64,
    k_l: f64,
) -> L1Out {
    let ab = b - a;
    let length = ab.norm().max(1e-9);
    let e = ab / length;
    let ap = p - a;
    let d = cross(&ap, &e);
    let speed = v.norm();
    // Below 1 m/s the velocity direction is noise: use the heading at 1 m/s.
    let vv = if speed < 1.0 {
        Vector2::new(psi.cos(), psi.sin())
    } else {
        *v
    };
    let v_perp = cross(&vv, &e);
    let v_par = vv.dot(&e);
    let g1 = v_perp.atan2(v_par);
    let lim = std::f64::consts::FRAC_PI_4;
    let g2 = (d / l1).clamp(-lim.sin(), lim.sin()).asin();
    let gamma = g1 + g2;
    let vn = speed.max(1.0);
    L1Out {
        yaw_rate: k_l * vn / l1 * gamma.sin(),
        d,
        along: ap.dot(&e),
        length,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn turns_back_toward_the_line() {
        let a = Vector2::new(0.0, 0.0);
        let b = Vector2::new(100.0, 0.0);
        // East of a northward line, flying north: turn left (negative yaw rate).
        let o = track(
            &a,
            &b,
            &Vector2::new(10.0, 5.0),
            &Vector2::new(10.0, 0.0),
            0.0,
            40.0,
            2.0,
        );
        assert!(o.d < 0.0 && o.yaw_rate < 0.0);
        // On the line, heading along it: no turn.
        let o = track(
            &a,
            &b,
            &Vector2::new(10.0, 0.0),
            &Vector2::new(10.0, 0.0),
            0.0,
            40.0,
            2.0,
        );
        assert!(o.yaw_rate.abs() < 1e-12 && (o.along - 10.0).abs() < 1e-12);
        // Velocity veering east: turn left.
        let o = track(
            &a,
            &b,
            &Vector2::new(10.0, 0.0),
            &Vector2::new(10.0, 2.0),
            0.0,
            40.0,
            2.0,
        );
        assert!(o.yaw_rate < 0.0);
    }
}
