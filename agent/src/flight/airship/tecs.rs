//! Total energy control (§3.2.2.3, eq. 3.29–3.32) for flight with the motor tilt locked
//! forward: the total-energy error sets the body-x force (eq. 3.31) and the energy
//! distribution error sets the flight-path angle, hence the pitch command θ_c = γ_c (α ≈ 0).
//!
//! E_T = m g h + ½ m V², E_D = m g h − ½ m V²; V is the true airspeed, h the altitude.

use skein_core::math::GRAVITY;

#[derive(Debug, Clone, Copy)]
pub struct Tecs {
    /// Mass, kg (the airship's inertial mass; gravity acts on the 0.25 kg excess only through
    /// the climb term, which the NDI inner loop handles).
    pub mass: f64,
    /// K_T, K_D (K_D > K_T), 1/s.
    pub k_t: f64,
    pub k_d: f64,
    /// Flight-path angle limit, rad.
    pub gamma_max: f64,
}

#[derive(Debug, Clone, Copy, Default)]
pub struct TecsOut {
    /// Commanded net body-x force F_x^c, N (eq. 3.31).
    pub fx: f64,
    /// Commanded flight-path angle γ_c = pitch command, rad (eq. 3.32).
    pub gamma: f64,
}

impl Tecs {
    /// `h`, `h_dot`: altitude (m) and climb rate (m/s); `v`: airspeed (m/s); `alpha`, `beta`
    /// (rad); `fy`, `fz`: body side and normal forces (N); the `_d` values are the demands.
    #[allow(clippy::too_many_arguments)]
    pub fn update(
        &self,
        h: f64,
        h_dot: f64,
        v: f64,
        h_d: f64,
        h_dot_d: f64,
        v_d: f64,
        v_dot_d: f64,
        alpha: f64,
        beta: f64,
        fy: f64,
        fz: f64,
    ) -> TecsOut {
        let m = self.mass;
        let g = GRAVITY;
        let v = v.max(1.0);
        let e_t = m * g * h + 0.5 * m * v * v;
        let e_d = m * g * h - 0.5 * m * v * v;
        let e_td = m * g * h_d + 0.5 * m * v_d * v_d;
        let e_dd = m * g * h_d - 0.5 * m * v_d * v_d;
        let (et, ed) = (e_td - e_t, e_dd - e_d);
        let et_dot_d = m * g * h_dot_d + m * v_d * v_dot_d;
        let ed_dot_d = m * g * h_dot_d - m * v_d * v_dot_d;
        let (ca, cb) = (alpha.cos(), beta.cos());
        let fx = -(fy * beta.sin() + fz * alpha.sin() * cb) / (ca * cb)
            + (et_dot_d - m * g * h_dot + self.k_t * et) / (v * ca * cb);
        let s = (ed_dot_d + et_dot_d + self.k_t * et + self.k_d * ed) / (2.0 * m * g * v);
        let gamma = s.clamp(-self.gamma_max.sin(), self.gamma_max.sin()).asin();
        TecsOut { fx, gamma }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn low_and_slow_adds_thrust_and_climbs() {
        let t = Tecs {
            mass: 43.125,
            k_t: 0.5,
            k_d: 1.0,
            gamma_max: 0.2,
        };
        let o = t.update(20.0, 0.0, 8.0, 25.0, 0.0, 10.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        assert!(o.fx > 0.0 && o.gamma > 0.0);
        // On target: no force demand beyond drag balance, level.
        let o = t.update(25.0, 0.0, 10.0, 25.0, 0.0, 10.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        assert!(o.fx.abs() < 1e-9 && o.gamma.abs() < 1e-12);
    }
}
