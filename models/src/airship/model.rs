//! Airship 6-DOF Newton–Euler model about the nose (§2.1.4.2, eq. 2.37–2.50 with 2.51–2.58):
//!
//!   ẋ_I = R v_B/W + v_W                                   (translational kinematics)
//!   q̇ = ½ q ⊗ ω                                          (eq. 2.37 as a quaternion)
//!   (M_RB + M_A) [v̇; ω̇] = Σ[f; τ] − [m(ω×v + ω×ω×ρ_cg); ω×J ω + m ρ_cg×(ω×v)]
//!
//! with v = v_B/W the air-relative body velocity, M_RB the rigid body mass matrix about the
//! nose (m, ρ_cg, J of Table 2.2), and M_A Lamb's added mass diag(k1, k2, k2) ρV and
//! k3 ρV(a² + b²)/5 on pitch and yaw, at the COV. The velocity terms of the added mass are
//! Munk's moment, which the hull aerodynamics (eq. 2.51–2.52) already hold, so M_A enters the
//! inertia only. Forces: buoyancy ρVg at the COV (eq. 2.47–2.48), weight at the CG
//! (eq. 2.49–2.50), hull aero, fins, motors and a spring–damper ground contact at three gear
//! points. Actuators are first order with limits.
//!
//! Unsteady air (uniform, accelerating at a_W, NED; a = Rᵀa_W): the body's inertial velocity
//! is v + Rᵀv_W, and d/dt(Rᵀv_W) = a − ω × Rᵀv_W, so in ν = [v; ω] the rigid-body equation
//! gains M_RB [a; 0] (the v_W terms cancel). The pressure gradient that accelerates the air
//! pushes the body as it would the air it displaces (Froude–Krylov: ρV a at the COV,
//! M_FK [a; 0] = ρV [a; r_cov × a]); the added mass reacts to the acceleration relative to the
//! air, which is ν̇ itself, so M_A adds no a_W term:
//!
//!   (M_RB + M_A) ν̇ = Σ[f; τ] − C(ν) ν − (M_RB [a; 0] − M_FK [a; 0]).
//!
//! A neutrally buoyant body with its CG at the COV moves with the air whatever M_A; a steady
//! wind (a_W = 0) leaves the equations as they were.
//!
//! State (25): position of the nose NED 0..3, quaternion body→NED 3..7, v_B/W 7..10, ω 10..13,
//! motor thrusts 13..17 (N), tilts 17..21 (rad), fin deflections 21..25 (rad).

use nalgebra::{SMatrix, SVector};
use skein_core::math::{e3, hat, Mat3, Quat, UnitQuat, Vec3, GRAVITY};

use super::aero::HullAero;
use super::fins::Fins;
use super::geometry::{AirshipParams, HullCoefficients, RHO_AIR};
use super::motors;
use crate::integrators::OdeModel;

pub const AS_DIM: usize = 25;
pub type AsState = SVector<f64, AS_DIM>;
pub type Mat6 = SMatrix<f64, 6, 6>;
pub type Vec6 = SVector<f64, 6>;

/// Ground contact per gear point: natural frequency (rad/s) for a third of the mass, damping
/// ratio, viscous friction (N s/m).
const GEAR_OMEGA: f64 = 10.0;
const GEAR_ZETA: f64 = 0.8;
const GEAR_FRICTION: f64 = 60.0;

/// Inputs held over a physics step.
#[derive(Debug, Clone, Copy, Default)]
pub struct AsInput {
    /// Commanded [f ×4, θ ×4, ψ ×4] (N, rad, rad), eq. 3.18 order.
    pub cmd: [f64; 12],
    /// Wind, NED, m/s.
    pub wind: Vec3,
    /// The air's acceleration a_W, NED, m/s² (zero in a steady wind).
    pub wind_accel: Vec3,
}

/// Named views into the flat state.
#[derive(Debug, Clone, Copy)]
pub struct AsView {
    pub pos: Vec3,
    pub q: UnitQuat,
    pub v_rel: Vec3,
    pub omega: Vec3,
    pub thrust: [f64; 4],
    pub tilt: [f64; 4],
    pub fin: [f64; 4],
}

/// Net body wrench split by source, for the controller's model and for logging.
#[derive(Debug, Clone, Copy, Default)]
pub struct Wrenches {
    pub gravity: Vec6,
    pub hull: Vec6,
    pub fins: Vec6,
    pub motors: Vec6,
    pub ground: Vec6,
}

#[derive(Debug, Clone)]
pub struct Airship {
    pub p: AirshipParams,
    pub coeff: HullCoefficients,
    pub hull: HullAero,
    pub fins: Fins,
    /// Total mass matrix about the nose and its inverse.
    pub m: Mat6,
    pub m_inv: Mat6,
    pub ground: bool,
    gear_k: f64,
    gear_c: f64,
    /// The ground under the gear (flat at z = 0 unless set).
    pub terrain: crate::terrain::Terrain,
}

fn w6(f: Vec3, t: Vec3) -> Vec6 {
    Vec6::new(f.x, f.y, f.z, t.x, t.y, t.z)
}

impl Airship {
    pub fn new(p: AirshipParams, ground: bool) -> Result<Self, super::AirshipError> {
        let coeff = HullCoefficients::from_geometry(&p);
        let mut m = Mat6::zeros();
        let mc = p.mass * hat(&p.r_cg);
        m.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(Mat3::identity() * p.mass));
        m.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-mc));
        m.fixed_view_mut::<3, 3>(3, 0).copy_from(&mc);
        m.fixed_view_mut::<3, 3>(3, 3).copy_from(&p.inertia);
        let m_air = RHO_AIR * p.volume;
        let a = 0.5 * (p.a1 + p.a2);
        let i_air = m_air * (a * a + p.b * p.b) / 5.0;
        let ma_cov = Mat6::from_diagonal(&Vec6::new(
            coeff.k1 * m_air,
            coeff.k2 * m_air,
            coeff.k2 * m_air,
            0.0,
            coeff.k3 * i_air,
            coeff.k3 * i_air,
        ));
        // Velocity at the COV: v + ω × r = v − r̂ ω.
        let mut h = Mat6::identity();
        h.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-hat(&p.r_cov)));
        m += h.transpose() * ma_cov * h;
        let m_inv = m.try_inverse().ok_or(super::AirshipError::SingularMass)?;
        let third = p.mass / 3.0;
        Ok(Self {
            hull: HullAero::new(&p, &coeff),
            fins: Fins::new(&p)?,
            coeff,
            m,
            m_inv,
            ground,
            gear_k: third * GEAR_OMEGA * GEAR_OMEGA,
            gear_c: 2.0 * GEAR_ZETA * third * GEAR_OMEGA,
            terrain: Default::default(),
            p,
        })
    }

    /// The same airship over other ground.
    pub fn with_terrain(mut self, terrain: crate::terrain::Terrain) -> Self {
        self.terrain = terrain;
        self
    }

    /// At rest with the CG at `pos` (NED), or on the gear over it when `pos` is at or below the
    /// ground (z then ignored), heading `yaw` (rad). The state holds the nose, ρ_cg ahead of
    /// (and above) the CG.
    pub fn rest_state(&self, pos: [f64; 3], yaw: f64) -> AsState {
        let mut x = AsState::zeros();
        let gz = self.terrain.ground_z(pos[0], pos[1]);
        let q = UnitQuat::from_euler_angles(0.0, 0.0, yaw);
        let cg = q * self.p.r_cg;
        // On the ground the gear sets the height; in the air the CG is at `pos`.
        let z = if self.ground && pos[2] >= gz {
            gz - self.p.gear[0].z + 0.25 * GRAVITY / (3.0 * self.gear_k)
        } else {
            pos[2] - cg.z
        };
        x.fixed_rows_mut::<3>(0)
            .copy_from(&Vec3::new(pos[0] - cg.x, pos[1] - cg.y, z));
        x[3] = q.w;
        x[4] = q.i;
        x[5] = q.j;
        x[6] = q.k;
        x
    }

    pub fn view(x: &AsState) -> AsView {
        let f = |k: usize| [x[k], x[k + 1], x[k + 2], x[k + 3]];
        AsView {
            pos: Vec3::new(x[0], x[1], x[2]),
            q: UnitQuat::new_unchecked(Quat::new(x[3], x[4], x[5], x[6])),
            v_rel: Vec3::new(x[7], x[8], x[9]),
            omega: Vec3::new(x[10], x[11], x[12]),
            thrust: f(13),
            tilt: f(17),
            fin: f(21),
        }
    }

    /// Inertial velocity of the nose, NED.
    pub fn inertial_velocity(v: &AsView, wind: &Vec3) -> Vec3 {
        v.q * v.v_rel + wind
    }

    /// Gravity and buoyancy wrench about the nose, body frame, for attitude `q`.
    #[inline]
    pub fn gravity_wrench(&self, q: &UnitQuat) -> Vec6 {
        let g = q.inverse_transform_vector(&e3()) * GRAVITY;
        let w = g * self.p.mass;
        let b = -g * (RHO_AIR * self.p.volume);
        w6(w + b, self.p.r_cg.cross(&w) + self.p.r_cov.cross(&b))
    }

    /// Velocity-dependent inertial terms C(ν) ν (moved to the right-hand side).
    #[inline]
    pub fn coriolis(&self, v: &Vec3, w: &Vec3) -> Vec6 {
        let m = self.p.mass;
        let r = &self.p.r_cg;
        let f = m * (w.cross(v) + w.cross(&w.cross(r)));
        let t = w.cross(&(self.p.inertia * w)) + m * r.cross(&w.cross(v));
        w6(f, t)
    }

    /// Ground reaction at the gear points, body frame, about the nose.
    pub fn ground_wrench(&self, v: &AsView, wind: &Vec3) -> Vec6 {
        let mut out = Vec6::zeros();
        if !self.ground {
            return out;
        }
        let vel = Self::inertial_velocity(v, wind);
        for g in &self.p.gear {
            let p = v.pos + v.q * g;
            let pen = p.z - self.terrain.ground_z(p.x, p.y);
            if pen <= 0.0 {
                continue;
            }
            let pv = vel + v.q * v.omega.cross(g);
            let normal = (self.gear_k * pen + self.gear_c * pv.z).max(0.0);
            let fw = Vec3::new(-GEAR_FRICTION * pv.x, -GEAR_FRICTION * pv.y, -normal);
            let fb = v.q.inverse_transform_vector(&fw);
            out += w6(fb, g.cross(&fb));
        }
        out
    }

    /// Every wrench acting now, body frame, about the nose.
    pub fn wrenches(&self, x: &AsState, wind: &Vec3) -> Wrenches {
        let v = Self::view(x);
        let (fh, th) = self.hull.wrench(&v.v_rel, &v.omega);
        let (ff, tf) = self.fins.wrench(&v.fin, &v.v_rel, &v.omega);
        let (fm, tm) = motors::wrench(&self.p.r_motor, &v.thrust, &v.tilt);
        Wrenches {
            gravity: self.gravity_wrench(&v.q),
            hull: w6(fh, th),
            fins: w6(ff, tf),
            motors: w6(fm, tm),
            ground: self.ground_wrench(&v, wind),
        }
    }

    /// The air-relative equations' term for air accelerating at `a_w` (NED), body frame, about
    /// the nose: −(M_RB − M_FK) [Rᵀa_W; 0] (see the module header).
    #[inline]
    pub fn air_accel_wrench(&self, q: &UnitQuat, a_w: &Vec3) -> Vec6 {
        let a = q.inverse_transform_vector(a_w);
        let (m, m_air) = (self.p.mass, RHO_AIR * self.p.volume);
        let f = a * (m_air - m);
        let t = (self.p.r_cov * m_air - self.p.r_cg * m).cross(&a);
        w6(f, t)
    }

    /// Body acceleration [v̇; ω̇] for a total external wrench.
    #[inline]
    pub fn accel(&self, v: &Vec3, w: &Vec3, wrench: &Vec6) -> Vec6 {
        self.m_inv * (wrench - self.coriolis(v, w))
    }
}

impl OdeModel<AS_DIM> for Airship {
    type Input = AsInput;

    fn deriv(&self, _t: f64, x: &AsState, u: &AsInput) -> AsState {
        let v = Self::view(x);
        let w = self.wrenches(x, &u.wind);
        let mut total = w.gravity + w.hull + w.fins + w.motors + w.ground;
        if u.wind_accel != Vec3::zeros() {
            total += self.air_accel_wrench(&v.q, &u.wind_accel);
        }
        let acc = self.accel(&v.v_rel, &v.omega, &total);
        let qd = v.q.quaternion() * Quat::new(0.0, v.omega.x, v.omega.y, v.omega.z) * 0.5;
        let mut d = AsState::zeros();
        d.fixed_rows_mut::<3>(0)
            .copy_from(&Self::inertial_velocity(&v, &u.wind));
        d[3] = qd.w;
        d[4] = qd.i;
        d[5] = qd.j;
        d[6] = qd.k;
        d.fixed_rows_mut::<6>(7).copy_from(&acc);
        let p = &self.p;
        for i in 0..4 {
            d[13 + i] = motors::lag(u.cmd[i], x[13 + i], p.thrust_max, p.tau_motor);
            d[17 + i] = motors::lag(u.cmd[4 + i], x[17 + i], p.tilt_max, p.tau_motor);
            d[21 + i] = motors::lag(u.cmd[8 + i], x[21 + i], p.fin_max, p.tau_fin);
        }
        d
    }

    fn project(&self, x: &mut AsState) {
        let n = (x[3] * x[3] + x[4] * x[4] + x[5] * x[5] + x[6] * x[6]).sqrt();
        for k in 3..7 {
            x[k] /= n;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::integrators::rk4_step;

    #[test]
    fn mass_matrix_is_spd() {
        let a = Airship::new(AirshipParams::default(), true).unwrap();
        assert!((a.m - a.m.transpose()).amax() < 1e-9);
        assert!(a.m.symmetric_eigenvalues().min() > 0.0);
    }

    /// Free flight, no thrust: the airship is 0.25 kg heavy, so it sinks from rest at
    /// 0.25 g / (m + k2 ρV) at first, and stays level (CG under the COV).
    #[test]
    fn heavy_by_a_quarter_kilo_sinks_level() {
        let a = Airship::new(AirshipParams::default(), false).unwrap();
        let mut x = a.rest_state([0.0, 0.0, -50.0], 0.0);
        let d = a.deriv(
            0.0,
            &x,
            &AsInput {
                cmd: [0.0; 12],
                wind: Vec3::zeros(),
                wind_accel: Vec3::zeros(),
            },
        );
        let g = a.gravity_wrench(&Airship::view(&x).q);
        // Net 0.25 g down, acting at the CG's station.
        assert!((g[2] - 0.25 * GRAVITY).abs() < 1e-9);
        assert!((g[4] + a.p.r_cg.x * 0.25 * GRAVITY).abs() < 1e-9);
        // Closed form, independent of the model's mass matrix: the net 0.25 g accelerates the
        // body plus the air it carries along z (Lamb's k2 ρV).
        let m_eff = a.p.mass + a.coeff.k2 * super::super::geometry::RHO_AIR * a.p.volume;
        let a_closed = 0.25 * GRAVITY / m_eff;
        let rel = (d[9] - a_closed).abs() / a_closed;
        assert!(
            rel < 1e-3,
            "initial sink {} vs closed form {a_closed} (rel {rel})",
            d[9]
        );
        let z0 = x[2];
        let u = AsInput {
            cmd: [0.0; 12],
            wind: Vec3::zeros(),
            wind_accel: Vec3::zeros(),
        };
        let h = 0.01;
        for k in 0..1000 {
            x = rk4_step(&a, k as f64 * h, &x, &u, h);
            let t = (k + 1) as f64 * h;
            let sink = x[2] - z0;
            let free = 0.5 * a_closed * t * t;
            // Drag only slows the sink: never more than the drag-free ½ a t², and in the first
            // second (at most 0.06 m/s) within 1% of it.
            assert!(
                sink > 0.0 && sink <= free * (1.0 + 1e-6),
                "t={t}: {sink} vs {free}"
            );
            if t <= 1.0 {
                assert!(sink >= 0.99 * free, "t={t}: {sink} vs {free}");
            }
        }
        let v = Airship::view(&x);
        assert!(v.pos.z > -50.0);
        let (r, p, _) = v.q.euler_angles();
        assert!(r.abs() < 1e-3 && p.abs() < 1e-2, "{r} {p}");
    }

    /// On the ground with no thrust it rests; 4 × 0.7 N up lifts it off.
    #[test]
    fn rests_on_gear_and_lifts_off() {
        let a = Airship::new(AirshipParams::default(), true).unwrap();
        let mut x = a.rest_state([0.0, 0.0, 0.0], 0.0);
        let z0 = x[2];
        let up = std::f64::consts::FRAC_PI_2;
        let mut cmd = [0.0; 12];
        for k in 0..2000 {
            if k == 1000 {
                cmd = [1.0, 1.0, 1.0, 1.0, up, up, up, up, 0.0, 0.0, 0.0, 0.0];
            }
            if k == 1000 {
                assert!((x[2] - z0).abs() < 5e-3, "rest drift {}", x[2] - z0);
            }
            x = rk4_step(
                &a,
                0.0,
                &x,
                &AsInput {
                    cmd,
                    wind: Vec3::zeros(),
                    wind_accel: Vec3::zeros(),
                },
                0.002,
            );
        }
        assert!(x[2] < z0 - 0.01, "lifted {}", z0 - x[2]);
    }

    /// A uniform gust acceleration a_W on a body at rest in the air (yawed, so Rᵀ matters), with
    /// its CG at the COV. Neutrally buoyant, it moves with the air, ν̇ = 0 whatever its added
    /// mass (counting M_A a_W as a force besides the relative acceleration would make it lag);
    /// lighter or heavier, it translates with v̇_i = −(m − ρV) a_i/(m + k_i ρV) along body
    /// axis i (k = k1, k2, k2), i.e. its inertial acceleration is (1 + k_i) ρV a_i/(m + k_i ρV).
    #[test]
    fn gust_wind_acceleration_moves_a_neutral_body_with_the_air() {
        let rho_v = RHO_AIR * AirshipParams::default().volume;
        let a_w = Vec3::new(0.8, -0.3, 0.5);
        for mass in [rho_v, 0.5 * rho_v, 2.0 * rho_v] {
            let mut p = AirshipParams::default();
            p.mass = mass;
            p.r_cg = p.r_cov;
            let a = Airship::new(p, false).unwrap();
            let x = a.rest_state([0.0, 0.0, -50.0], 0.7);
            let u = |acc| AsInput {
                wind: Vec3::new(3.0, 1.0, 0.0),
                wind_accel: acc,
                ..Default::default()
            };
            // The gust's part (the rest is the net weight, linear superposition).
            let d = a.deriv(0.0, &x, &u(a_w)).fixed_rows::<6>(7)
                - a.deriv(0.0, &x, &u(Vec3::zeros())).fixed_rows::<6>(7);
            let ab = Airship::view(&x).q.inverse_transform_vector(&a_w);
            let k = [a.coeff.k1, a.coeff.k2, a.coeff.k2];
            for i in 0..3 {
                let want = -(mass - rho_v) * ab[i] / (mass + k[i] * rho_v);
                assert!((d[i] - want).abs() < 1e-9, "m/ρV {}: v̇ {d}", mass / rho_v);
                assert!(d[3 + i].abs() < 1e-9, "m/ρV {}: ω̇ {d}", mass / rho_v);
            }
            if mass == rho_v {
                assert!(d.amax() < 1e-12, "neutral: {d}");
            }
        }
    }

    /// A steady wind (a_W = 0) gives the equations as they were, bit for bit.
    #[test]
    fn steady_wind_leaves_the_airship_equations_unchanged() {
        let a = Airship::new(AirshipParams::default(), true).unwrap();
        let mut x = a.rest_state([0.0, 0.0, -20.0], 0.3);
        for (k, v) in [
            (7, 4.0),
            (8, -0.5),
            (9, 0.3),
            (10, 0.02),
            (11, -0.05),
            (12, 0.1),
        ] {
            x[k] = v;
        }
        for k in 13..25 {
            x[k] = 0.1 * (k as f64 - 18.0);
        }
        let u = AsInput {
            cmd: [0.5; 12],
            wind: Vec3::new(2.0, -1.0, 0.2),
            wind_accel: Vec3::zeros(),
        };
        let d = a.deriv(0.0, &x, &u);
        let w = a.wrenches(&x, &u.wind);
        let v = Airship::view(&x);
        let old = a.accel(
            &v.v_rel,
            &v.omega,
            &(w.gravity + w.hull + w.fins + w.motors + w.ground),
        );
        for i in 0..6 {
            assert_eq!(d[7 + i].to_bits(), old[i].to_bits());
        }
    }
}
