//! Multi-rotor rigid body with first-order rotors, rotor and body drag (dissertation
//! §4.2.4.2 with Table 4.6; allocation eq. 3.12–3.13). The rotors are the separate
//! [`Propulsion`] wrench source; this module is the body they push.
//!
//! World frame NED, body frame FRD, `R` body→world. Equations:
//!   ẋ = v
//!   m v̇ = m g e3 + R (−f e3 + f_drag) + f_ground,   f_drag = −k_d ω_s P v_rel
//!   Ṙ = R Ω̂
//!   J Ω̇ = −Ω × JΩ + τ + (−h e3) × f_drag − c Ω (ground only)
//!   ω̇_i = (ω_c,i − ω_i) / τ_m,   ω_c,i saturated to [0, ω_max]
//! with rotor thrust f_i = k_F ω_i² − k_z v_z ω_i + k_h v_h², clamped to [0, 2 k_F ω_i²];
//! v_rel = Rᵀ(v − w) is the air-relative body velocity, v_z its climb component along the thrust axis (−z_body),
//! v_h its horizontal norm, P = diag(1, 1, 0), and ω_s = Σ ω_i (rpm). The drag acts at h
//! above the CG (the rotor plane). Rotor order and moments follow eq. 3.12:
//!   τ_x = L (f2 − f4),  τ_y = L (f3 − f1),  τ_z = k_M (f1 − f2 + f3 − f4),
//! i.e. rotor 1 aft, 2 left, 3 forward, 4 right; 1 and 3 spin clockwise seen from above.

use nalgebra::SVector;
use skein_core::math::{e3, Mat3, Quat, UnitQuat, Vec3, Vec4, GRAVITY};
use skein_core::params::MultirotorParams;

use super::ground;
use super::propulsion::Propulsion;
use crate::integrators::OdeModel;

/// State dimension: position 3, velocity 3, quaternion 4, body rate 3, rotor speeds 4.
pub const MR_DIM: usize = 17;

/// Flat multi-rotor state.
pub type MrState = SVector<f64, MR_DIM>;

/// Inputs held over a physics step.
#[derive(Debug, Clone, Copy)]
pub struct MrInput {
    /// Commanded rotor speeds, rpm, already saturated to [0, ω_max].
    pub rpm_cmd: [f64; 4],
    /// Wind (air velocity), NED, m/s, at the vehicle.
    pub wind: Vec3,
}

/// The model with its cached inertia inverse.
#[derive(Debug, Clone)]
pub struct Multirotor {
    pub p: MultirotorParams,
    pub j: Mat3,
    pub j_inv: Mat3,
    /// The four rotors: the wrench source on this body.
    pub prop: Propulsion,
    /// Ground contact enabled.
    pub ground: bool,
    /// The ground under the vehicle (flat at z = 0 unless set).
    pub terrain: crate::terrain::Terrain,
}

/// Named views into the flat state.
pub struct MrView {
    pub pos: Vec3,
    pub vel: Vec3,
    pub q: UnitQuat,
    pub omega: Vec3,
    pub rpm: Vec4,
}

impl Multirotor {
    pub fn new(p: MultirotorParams, ground: bool) -> Self {
        let j = Mat3::from_fn(|r, c| p.inertia[r][c]);
        let j_inv = j
            .try_inverse()
            .expect("inertia validated positive definite");
        Self {
            prop: Propulsion::new(&p),
            p,
            j,
            j_inv,
            ground,
            terrain: Default::default(),
        }
    }

    /// The same vehicle over other ground.
    pub fn with_terrain(mut self, terrain: crate::terrain::Terrain) -> Self {
        self.terrain = terrain;
        self
    }

    /// A state at rest at `pos` with heading `yaw`, resting on the ground when at or below it.
    pub fn rest_state(&self, pos: [f64; 3], yaw: f64) -> MrState {
        let mut x = MrState::zeros();
        let gz = self.terrain.ground_z(pos[0], pos[1]);
        let z = if self.ground && pos[2] >= gz {
            gz + ground::rest_penetration()
        } else {
            pos[2]
        };
        x.fixed_rows_mut::<3>(0)
            .copy_from(&Vec3::new(pos[0], pos[1], z));
        let q = UnitQuat::from_euler_angles(0.0, 0.0, yaw);
        x.fixed_rows_mut::<4>(6)
            .copy_from(&Vec4::new(q.w, q.i, q.j, q.k));
        x
    }

    pub fn view(x: &MrState) -> MrView {
        let q = Quat::new(x[6], x[7], x[8], x[9]);
        MrView {
            pos: x.fixed_rows::<3>(0).into_owned(),
            vel: x.fixed_rows::<3>(3).into_owned(),
            q: UnitQuat::new_unchecked(q),
            omega: x.fixed_rows::<3>(10).into_owned(),
            rpm: x.fixed_rows::<4>(13).into_owned(),
        }
    }

    /// Per-rotor thrusts, N (see [`Propulsion::rotor_thrusts`]).
    #[inline]
    pub fn rotor_thrusts(&self, rpm: &Vec4, v_rel: &Vec3) -> Vec4 {
        self.prop.rotor_thrusts(rpm, v_rel)
    }

    /// Total external force on the body (world frame, N) excluding gravity and ground, and
    /// body torque (FRD, N m) from rotors and drag.
    #[inline]
    pub fn aero_wrench(&self, x: &MrState, wind: &Vec3) -> (Vec3, Vec3) {
        let v = Self::view(x);
        let r = v.q.to_rotation_matrix();
        let v_rel = r.inverse_transform_vector(&(v.vel - wind));
        let (force_body, torque) = self.prop.wrench(&v.rpm, &v_rel);
        (r * force_body, torque)
    }
}

impl Multirotor {
    /// The aerodynamic disturbance the ESO should see, as an acceleration (NED, m/s²): body
    /// drag plus the rotor-thrust deviation from k_F ω² (the k_z and k_h terms), rotated to
    /// the world. This is the "true wind drag" the world logs for comparison with d̂.
    pub fn aero_disturbance(&self, x: &MrState, wind: &Vec3) -> Vec3 {
        let v = Self::view(x);
        let r = v.q.to_rotation_matrix();
        let v_rel = r.inverse_transform_vector(&(v.vel - wind));
        (r * self.prop.drag_force(&v.rpm, &v_rel)) / self.p.mass
    }
}

impl OdeModel<MR_DIM> for Multirotor {
    type Input = MrInput;

    fn deriv(&self, _t: f64, x: &MrState, u: &MrInput) -> MrState {
        let v = Self::view(x);
        let (f_aero, mut torque) = self.aero_wrench(x, &u.wind);
        let mut force = f_aero + self.p.mass * GRAVITY * e3();
        if self.ground {
            let gz = self.terrain.ground_z(v.pos.x, v.pos.y);
            let (fg, contact) = ground::contact(self.p.mass, &v.pos, &v.vel, gz);
            if contact {
                force += fg;
                torque -= 0.5 * self.p.mass * v.omega;
            }
        }
        let acc = force / self.p.mass;
        let omega_dot = self.j_inv * (torque - v.omega.cross(&(self.j * v.omega)));
        let qd = v.q.quaternion() * Quat::new(0.0, v.omega.x, v.omega.y, v.omega.z) * 0.5;
        let mut d = MrState::zeros();
        d.fixed_rows_mut::<3>(0).copy_from(&v.vel);
        d.fixed_rows_mut::<3>(3).copy_from(&acc);
        d.fixed_rows_mut::<4>(6)
            .copy_from(&Vec4::new(qd.w, qd.i, qd.j, qd.k));
        d.fixed_rows_mut::<3>(10).copy_from(&omega_dot);
        for i in 0..4 {
            d[13 + i] = self.prop.rotor_rate(u.rpm_cmd[i], x[13 + i]);
        }
        d
    }

    fn project(&self, x: &mut MrState) {
        let n = (x[6] * x[6] + x[7] * x[7] + x[8] * x[8] + x[9] * x[9]).sqrt();
        for k in 6..10 {
            x[k] /= n;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::integrators::rk4_step;

    fn hover_rpm(p: &MultirotorParams) -> f64 {
        (p.mass * GRAVITY / 4.0 / p.k_f).sqrt()
    }

    /// One motor model: the rotor speeds a free F450's RK4 state reaches under a step command
    /// are, bit for bit, what `Propulsion::advance_rotors` gives a vehicle at a cable end.
    #[test]
    fn free_and_cable_end_motors_are_one_model() {
        let p = MultirotorParams::F450;
        let m = Multirotor::new(p, false);
        let prop = Propulsion::new(&p);
        let mut x = m.rest_state([0.0, 0.0, -10.0], 0.0);
        let mut w = Vec4::zeros();
        let u = MrInput {
            rpm_cmd: [6000.0, 6100.0, 5900.0, 6050.0],
            wind: Vec3::new(2.0, -1.0, 0.0),
        };
        for k in 0..200 {
            x = rk4_step(&m, k as f64 * 1e-3, &x, &u, 1e-3);
            w = prop.advance_rotors(&w, &u.rpm_cmd, 1e-3);
            assert_eq!(Multirotor::view(&x).rpm, w, "step {k}");
        }
        // And they follow the lag: 200 ms is several time constants.
        assert!((w[0] - 6000.0).abs() < 0.2 * 6000.0, "{w}");
    }

    #[test]
    fn geometry_reproduces_eq_3_12() {
        let p = MultirotorParams::F450;
        let m = Multirotor::new(p, false);
        let a = p.allocation_matrix();
        // Unit thrust on each rotor in turn: the wrench column must equal A's column.
        for i in 0..4 {
            let mut x = m.rest_state([0.0, 0.0, -10.0], 0.0);
            let w = (1.0 / p.k_f).sqrt();
            x[13 + i] = w;
            let (f, tau) = m.aero_wrench(&x, &Vec3::zeros());
            assert!((-f.z - a[(0, i)]).abs() < 1e-9);
            for r in 0..3 {
                assert!((tau[r] - a[(r + 1, i)]).abs() < 1e-9, "rotor {i} axis {r}");
            }
        }
    }

    #[test]
    fn hover_is_an_equilibrium_and_free_fall_is_exact() {
        let p = MultirotorParams {
            k_z: 0.0,
            k_h: 0.0,
            k_d: 0.0,
            ..MultirotorParams::F450
        };
        let m = Multirotor::new(p, false);
        let mut x = m.rest_state([0.0, 0.0, -10.0], 0.3);
        let w = hover_rpm(&p);
        for i in 0..4 {
            x[13 + i] = w;
        }
        let u = MrInput {
            rpm_cmd: [w; 4],
            wind: Vec3::zeros(),
        };
        let mut y = x;
        for k in 0..1000 {
            y = rk4_step(&m, k as f64 * 1e-3, &y, &u, 1e-3);
        }
        assert!((y - x).norm() < 1e-9, "hover drifted {}", (y - x).norm());
        // Motors off: z(t) = z0 + g t²/2 exactly (RK4 is exact on polynomials of degree ≤ 4).
        let u0 = MrInput {
            rpm_cmd: [0.0; 4],
            wind: Vec3::zeros(),
        };
        let mut y = m.rest_state([0.0, 0.0, -100.0], 0.0);
        for k in 0..1000 {
            y = rk4_step(&m, k as f64 * 1e-3, &y, &u0, 1e-3);
        }
        assert!((y[2] - (-100.0 + 0.5 * GRAVITY)).abs() < 1e-9);
    }

    #[test]
    fn motor_lag_is_first_order() {
        let p = MultirotorParams::F450;
        let m = Multirotor::new(p, false);
        let x0 = m.rest_state([0.0, 0.0, -10.0], 0.0);
        let u = MrInput {
            rpm_cmd: [5000.0; 4],
            wind: Vec3::zeros(),
        };
        let mut y = x0;
        let h = 1e-4;
        let n = (p.motor_tau / h).round() as usize;
        for k in 0..n {
            y = rk4_step(&m, k as f64 * h, &y, &u, h);
        }
        let expect = 5000.0 * (1.0 - (-1.0f64).exp());
        assert!((y[13] - expect).abs() < 1e-3, "{} vs {expect}", y[13]);
    }

    #[test]
    fn drag_opposes_relative_wind_and_matches_coefficients() {
        let p = MultirotorParams::F450;
        let m = Multirotor::new(p, false);
        let mut x = m.rest_state([0.0, 0.0, -10.0], 0.0);
        let w = hover_rpm(&p);
        for i in 0..4 {
            x[13 + i] = w;
        }
        let wind = Vec3::new(0.0, 8.0, 0.0);
        let (f, tau) = m.aero_wrench(&x, &wind);
        // Drag pushes toward +y (with the wind), magnitude k_d ω_s |v|.
        assert!((f.y - p.k_d * 4.0 * w * 8.0).abs() < 1e-9);
        // Translational lift: each rotor gains k_h v_h².
        assert!((-f.z - (4.0 * p.k_f * w * w + 4.0 * p.k_h * 64.0)).abs() < 1e-9);
        // Drag above the CG pushing +y tips the top toward +y: positive roll in FRD.
        assert!((tau.x - p.drag_offset_h * f.y).abs() < 1e-12 && tau.x > 0.0);
    }

    /// The drag-related rotor terms stay inside the model's range: a stopped rotor gives no
    /// force in any wind, and translational lift at most doubles a turning rotor's thrust.
    #[test]
    fn rotor_lift_is_bounded_by_static_thrust() {
        let p = MultirotorParams::F450;
        let m = Multirotor::new(p, false);
        let still = m.rotor_thrusts(&Vec4::zeros(), &Vec3::new(11.6, 0.0, 0.0));
        assert_eq!(still, Vec4::zeros());
        let w = hover_rpm(&p);
        let f = m.rotor_thrusts(&Vec4::repeat(w), &Vec3::new(30.0, 0.0, 0.0));
        assert!((f[0] - 2.0 * p.k_f * w * w).abs() < 1e-9, "{f}");
        // Inside the range the formula is untouched.
        let f = m.rotor_thrusts(&Vec4::repeat(w), &Vec3::new(3.0, 0.0, 0.5));
        let expect = p.k_f * w * w + p.k_z * 0.5 * w + p.k_h * 9.0;
        assert!((f[0] - expect).abs() < 1e-12);
    }

    #[test]
    fn rests_on_the_ground() {
        let p = MultirotorParams::F450;
        let m = Multirotor::new(p, true);
        let mut y = m.rest_state([0.0, 0.0, 0.0], 0.0);
        let u = MrInput {
            rpm_cmd: [0.0; 4],
            wind: Vec3::zeros(),
        };
        for k in 0..3000 {
            y = rk4_step(&m, k as f64 * 1e-3, &y, &u, 1e-3);
        }
        assert!((y[2] - ground::rest_penetration()).abs() < 1e-6);
        assert!(y.fixed_rows::<3>(3).norm() < 1e-6);
    }
}
