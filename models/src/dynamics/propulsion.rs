//! Propulsion: four rotors as a wrench source, separate from the body they sit on (after
//! Drake's `Propeller`): rotor speeds and the air-relative body velocity in, body-frame force
//! and moment out, plus the first-order motor lag. The same piece drives a free multi-rotor
//! and a vehicle at a cable end (dissertation §4.2.4.2 with Table 4.6; eq. 3.12–3.13).
//!
//! Rotor thrust f_i = k_F ω_i² − k_z v_z ω_i + k_h v_h², clamped to [0, 2 k_F ω_i²]; body drag
//! −k_d ω_s P v_rel acting h above the CG; moments per eq. 3.12:
//!   τ_x = L (f2 − f4),  τ_y = L (f3 − f1),  τ_z = k_M (f1 − f2 + f3 − f4),
//! rotor 1 aft, 2 left, 3 forward, 4 right; 1 and 3 spin clockwise seen from above.

use skein_core::math::{e3, Vec3, Vec4};
use skein_core::params::MultirotorParams;

/// Rotor positions (FRD, m) and yaw-moment signs, matching eq. 3.12.
pub fn rotor_geometry(l: f64) -> ([Vec3; 4], [f64; 4]) {
    (
        [
            Vec3::new(-l, 0.0, 0.0),
            Vec3::new(0.0, -l, 0.0),
            Vec3::new(l, 0.0, 0.0),
            Vec3::new(0.0, l, 0.0),
        ],
        [1.0, -1.0, 1.0, -1.0],
    )
}

/// Four rotors with their drag terms and motors.
#[derive(Debug, Clone)]
pub struct Propulsion {
    pub k_f: f64,
    pub k_m: f64,
    pub k_d: f64,
    pub k_z: f64,
    pub k_h: f64,
    /// Drag application point above the CG, m.
    pub drag_offset_h: f64,
    pub max_rpm: f64,
    pub motor_tau: f64,
    rotors: [Vec3; 4],
    spin: [f64; 4],
}

impl Propulsion {
    pub fn new(p: &MultirotorParams) -> Self {
        let (rotors, spin) = rotor_geometry(p.arm_length);
        Self {
            k_f: p.k_f,
            k_m: p.k_m,
            k_d: p.k_d,
            k_z: p.k_z,
            k_h: p.k_h,
            drag_offset_h: p.drag_offset_h,
            max_rpm: p.max_rpm,
            motor_tau: p.motor_tau,
            rotors,
            spin,
        }
    }

    /// Per-rotor thrusts, N, for rotor speeds `rpm` and air-relative body velocity `v_rel`:
    /// f_i = k_F ω² − k_z v_z ω + k_h v_h² (§4.2.4.2, after Ref. [101]).
    ///
    /// The identified drag terms are kept inside the model's range: they never reverse, nor
    /// more than double, the rotor's static thrust k_F ω². Unbounded, k_h v_h² makes a stopped
    /// rotor "lift" (2.9 N per rotor at 11.6 m/s, 80% of the F450's weight shared by four),
    /// and past ~30 m/s it grows faster than anything can oppose it.
    #[inline]
    pub fn rotor_thrusts(&self, rpm: &Vec4, v_rel: &Vec3) -> Vec4 {
        let v_z = -v_rel.z;
        let v_h2 = v_rel.x * v_rel.x + v_rel.y * v_rel.y;
        rpm.map(|w| {
            let f0 = self.k_f * w * w;
            (f0 - self.k_z * v_z * w + self.k_h * v_h2).clamp(0.0, 2.0 * f0)
        })
    }

    /// Body drag force (FRD, N): −k_d ω_s P v_rel.
    #[inline]
    pub fn body_drag(&self, rpm: &Vec4, v_rel: &Vec3) -> Vec3 {
        let ws = rpm.sum();
        -self.k_d * ws * Vec3::new(v_rel.x, v_rel.y, 0.0)
    }

    /// Body-frame force and moment about the CG (FRD, N and N m) from the rotors and the
    /// body drag.
    #[inline]
    pub fn wrench(&self, rpm: &Vec4, v_rel: &Vec3) -> (Vec3, Vec3) {
        let f = self.rotor_thrusts(rpm, v_rel);
        let drag = self.body_drag(rpm, v_rel);
        let mut torque = Vec3::zeros();
        for i in 0..4 {
            let fi = Vec3::new(0.0, 0.0, -f[i]);
            torque += self.rotors[i].cross(&fi) + e3() * (self.spin[i] * self.k_m * f[i]);
        }
        torque += (-self.drag_offset_h * e3()).cross(&drag);
        (Vec3::new(0.0, 0.0, -f.sum()) + drag, torque)
    }

    /// The part of the wrench's force that is not the ideal thrust Σ k_F ω² along −z: body
    /// drag plus the k_z and k_h rotor terms (FRD, N).
    pub fn drag_force(&self, rpm: &Vec4, v_rel: &Vec3) -> Vec3 {
        let f = self.rotor_thrusts(rpm, v_rel);
        let ideal: f64 = rpm.iter().map(|w| self.k_f * w * w).sum();
        self.body_drag(rpm, v_rel) + Vec3::new(0.0, 0.0, -(f.sum() - ideal))
    }

    /// Motor lag: ω̇_i = (ω_c,i − ω_i) / τ_m.
    #[inline]
    pub fn rotor_rate(&self, cmd: f64, rpm: f64) -> f64 {
        (cmd - rpm) / self.motor_tau
    }

    /// The motors over one step `h` under the (saturated) command `cmd`: RK4 on the lag, with
    /// the stages a free multi-rotor's state takes (its rotor rows depend on the rotor speeds
    /// alone), so a vehicle at a cable end spins up exactly as a free one does.
    pub fn advance_rotors(&self, rpm: &Vec4, cmd: &[f64; 4], h: f64) -> Vec4 {
        let f = |w: &Vec4| Vec4::from_fn(|i, _| self.rotor_rate(cmd[i], w[i]));
        let k1 = f(rpm);
        let k2 = f(&(rpm + k1 * (0.5 * h)));
        let k3 = f(&(rpm + k2 * (0.5 * h)));
        let k4 = f(&(rpm + k3 * h));
        rpm + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0)
    }
}
