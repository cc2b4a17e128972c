//! Geometric tracking control on SE(3) (Lee, Leok & McClamroch; dissertation §3.1.2): a
//! commanded thrust-acceleration vector and heading become total thrust and body moments.
//!
//! NED world, FRD body. With v̇ = g e3 − (f/m) R e3 + d, the outer loop supplies
//! `u = (f/m) R e3` (eq. 4.5's virtual input). Then b3c = u/‖u‖, b1c from the heading,
//! f = m u·R e3 and, with inertia-normalised gains,
//!   M = J(−k_R e_R − k_Ω e_Ω) + Ω × JΩ,  e_R = ½ vee(R_cᵀR − RᵀR_c),  e_Ω = Ω.
//! (The desired rate Ω_c is taken as zero: the attitude loop is ~10× faster than the outer
//! loop, and differentiating R_c across noisy ticks would inject more error than it removes.)

use skein_core::math::{e3, vee, Mat3, UnitQuat, Vec3};

/// Gains: natural frequency² and damping of the attitude loop, per unit inertia.
#[derive(Debug, Clone, Copy)]
pub struct Se3Gains {
    /// Largest tilt of the commanded thrust vector, rad.
    pub tilt_max: f64,
    /// Smallest vertical thrust-acceleration, m/s².
    pub u_z_min: f64,
    /// k_R, 1/s².
    pub k_r: f64,
    /// k_Ω, 1/s.
    pub k_omega: f64,
    /// Yaw k_R, 1/s² (lower: yaw authority is weak).
    pub k_r_yaw: f64,
    /// Yaw k_Ω, 1/s.
    pub k_omega_yaw: f64,
}

/// Output of the attitude controller.
#[derive(Debug, Clone, Copy)]
pub struct Wrench {
    /// Total thrust, N.
    pub thrust: f64,
    /// Body moments, N m (FRD).
    pub moment: Vec3,
    /// Commanded attitude.
    pub r_c: Mat3,
    /// Attitude error e_R, body frame.
    pub e_r: Vec3,
}

/// Geometric controller for one vehicle.
#[derive(Debug, Clone)]
pub struct Se3Controller {
    pub mass: f64,
    pub j: Mat3,
    pub gains: Se3Gains,
}

impl Se3Controller {
    /// The thrust-acceleration actually commanded: vertical part at least `u_z_min` (thrust
    /// never points down and rotors keep moment authority), tilt at most `tilt_max`
    /// (altitude has priority over horizontal acceleration).
    pub fn limit(&self, u: &Vec3) -> Vec3 {
        let mut u = *u;
        u.z = u.z.max(self.gains.u_z_min);
        let h = (u.x * u.x + u.y * u.y).sqrt();
        let h_max = u.z * self.gains.tilt_max.tan();
        if h > h_max {
            u.x *= h_max / h;
            u.y *= h_max / h;
        }
        u
    }

    /// Thrust and moments to realise thrust-acceleration `u` (NED, m/s²) at heading `yaw`.
    pub fn update(&self, u: &Vec3, yaw: f64, q: &UnitQuat, omega: &Vec3) -> Wrench {
        let r = *q.to_rotation_matrix().matrix();
        let u = self.limit(u);
        let b3c = u.normalize();
        let b1d = Vec3::new(yaw.cos(), yaw.sin(), 0.0);
        let mut b2c = b3c.cross(&b1d);
        if b2c.norm() < 1e-6 {
            b2c = b3c
                .cross(&Vec3::new(-yaw.sin(), yaw.cos(), 0.0))
                .cross(&b3c);
        }
        let b2c = b2c.normalize();
        let b1c = b2c.cross(&b3c);
        let r_c = Mat3::from_columns(&[b1c, b2c, b3c]);
        let thrust = (self.mass * u.dot(&(r * e3()))).max(0.0);
        let e_r = 0.5 * vee(&(r_c.transpose() * r - r.transpose() * r_c));
        let e_w = *omega;
        let g = &self.gains;
        let kr = Vec3::new(g.k_r, g.k_r, g.k_r_yaw);
        let kw = Vec3::new(g.k_omega, g.k_omega, g.k_omega_yaw);
        let moment = self.j * (-kr.component_mul(&e_r) - kw.component_mul(&e_w))
            + omega.cross(&(self.j * omega));
        Wrench {
            thrust,
            moment,
            r_c,
            e_r,
        }
    }
}
