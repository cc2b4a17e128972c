//! Error-state Kalman filter (ESKF) of a multi-rotor's navigation state, fusing the IMU
//! (prediction) with GNSS position and velocity, barometric altitude and heading (updates).
//! Nominal state: position p and velocity v (NED), attitude q (body→NED), accelerometer and
//! gyro biases. The error state also carries the sensors' slow errors, so that correlated
//! errors are not mistaken for white ones and the covariance stays honest (NEES):
//!
//!   δx = [δp δv δθ δb_a δb_g δb_gnss δb_baro δb_head] ∈ R²⁰,  q_true = q ⊗ Exp(δθ)
//!
//! Continuous error dynamics: δṗ = δv; δv̇ = −R [f − b_a]× δθ − R δb_a; δθ̇ = −[ω − b_g]× δθ −
//! δb_g; every bias and slow error first-order Gauss–Markov (−δb/τ). Measurements:
//! GNSS z = p + b_gnss + n, z = v + n, each against the estimate of the fix's time (its
//! latency); baro z = −p_z + b_baro + n;
//! heading z = ψ + b_head + n (ψ's error is the world-frame z-component of R δθ). Injection
//! after each update, with the reset Jacobian taken as identity (small δθ).
//!
//! It assumes the sensors' data sheet ([`SensorModel`], the same values the world draws from).

use nalgebra::{SMatrix, SVector};
use skein_core::math::{UnitQuat, Vec3, GRAVITY};
use skein_core::msg::{RigidSensed, SensorObs};
use skein_models::sensors::SensorModel;

const N: usize = 20;
type Mat = SMatrix<f64, N, N>;
type Vecn = SVector<f64, N>;
const P: usize = 0;
const V: usize = 3;
const TH: usize = 6;
const BA: usize = 9;
const BG: usize = 12;
const BN: usize = 15;
const BB: usize = 18;
const BH: usize = 19;

fn skew(v: &Vec3) -> nalgebra::Matrix3<f64> {
    nalgebra::Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

fn wrap(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}

#[derive(Debug, Clone)]
pub struct Eskf {
    m: SensorModel,
    dt: f64,
    pub p: Vec3,
    pub v: Vec3,
    pub q: UnitQuat,
    ba: Vec3,
    bg: Vec3,
    b_gnss: Vec3,
    b_baro: f64,
    b_head: f64,
    pub cov: Mat,
    started: bool,
    omega: Vec3,
    /// The last ticks' position and velocity estimates, newest last: a GNSS fix `age` old is
    /// compared with the estimate of its time (its innovation corrects the current state).
    past: std::collections::VecDeque<(Vec3, Vec3)>,
}

impl Eskf {
    pub fn new(m: SensorModel, dt: f64) -> Self {
        Self {
            m,
            dt,
            p: Vec3::zeros(),
            v: Vec3::zeros(),
            q: UnitQuat::identity(),
            ba: Vec3::zeros(),
            bg: Vec3::zeros(),
            b_gnss: Vec3::zeros(),
            b_baro: 0.0,
            b_head: 0.0,
            cov: Mat::zeros(),
            started: false,
            omega: Vec3::zeros(),
            past: std::collections::VecDeque::with_capacity(256),
        }
    }

    /// Start from the first measurements: level from the accelerometer, heading from the
    /// magnetometer, altitude from the barometer, the horizontal position unknown (10 m) until
    /// the first fix.
    fn start(&mut self, o: &SensorObs) {
        let f = Vec3::from(o.accel);
        let roll = (-f.y).atan2(-f.z);
        let pitch = f.x.atan2((f.y * f.y + f.z * f.z).sqrt());
        self.q = UnitQuat::from_euler_angles(roll, pitch, o.heading);
        self.p = Vec3::new(0.0, 0.0, -o.baro_alt);
        let m = &self.m;
        let mut d = [0.0; N];
        for k in 0..2 {
            d[P + k] = 100.0;
        }
        d[P + 2] = m.baro_noise.powi(2) + m.baro_drift.0.powi(2);
        for k in 0..3 {
            d[V + k] = 0.25;
            d[TH + k] = 0.05f64.powi(2);
            d[BA + k] = m.accel_turn_on.powi(2) + m.accel_bias.0.powi(2);
            d[BG + k] = m.gyro_turn_on.powi(2) + m.gyro_bias.0.powi(2);
        }
        d[BN] = m.gnss_h.powi(2);
        d[BN + 1] = m.gnss_h.powi(2);
        d[BN + 2] = m.gnss_v.powi(2);
        d[BB] = m.baro_drift.0.powi(2);
        d[BH] = m.heading_drift.0.powi(2);
        self.cov = Mat::from_diagonal(&Vecn::from_row_slice(&d));
        // The altitude came from the barometer: its error is the baro drift's (plus noise).
        self.cov[(P + 2, BB)] = m.baro_drift.0.powi(2);
        self.cov[(BB, P + 2)] = m.baro_drift.0.powi(2);
        self.started = true;
    }

    fn predict(&mut self, o: &SensorObs) {
        let dt = self.dt;
        let m = self.m;
        let r = self.q.to_rotation_matrix().into_inner();
        let f = Vec3::from(o.accel) - self.ba;
        let w = Vec3::from(o.gyro) - self.bg;
        self.omega = w;
        let a = r * f + Vec3::new(0.0, 0.0, GRAVITY);
        self.p += self.v * dt + a * (0.5 * dt * dt);
        self.v += a * dt;
        self.q *= UnitQuat::from_scaled_axis(w * dt);
        let decay = |tau: f64| (-dt / tau).exp();
        let (ka, kg) = (decay(m.accel_bias.1), decay(m.gyro_bias.1));
        let (kn, kb, kh) = (
            decay(m.gnss_tau),
            decay(m.baro_drift.1),
            decay(m.heading_drift.1),
        );
        self.ba *= ka;
        self.bg *= kg;
        self.b_gnss *= kn;
        self.b_baro *= kb;
        self.b_head *= kh;
        let mut fm = Mat::identity();
        fm.fixed_view_mut::<3, 3>(P, V).fill_with_identity();
        fm.fixed_view_mut::<3, 3>(P, V).scale_mut(dt);
        fm.fixed_view_mut::<3, 3>(V, TH)
            .copy_from(&(-r * skew(&f) * dt));
        fm.fixed_view_mut::<3, 3>(V, BA).copy_from(&(-r * dt));
        fm.fixed_view_mut::<3, 3>(TH, TH)
            .copy_from(&(nalgebra::Matrix3::identity() - skew(&w) * dt));
        fm.fixed_view_mut::<3, 3>(TH, BG).fill_with_identity();
        fm.fixed_view_mut::<3, 3>(TH, BG).scale_mut(-dt);
        for k in 0..3 {
            fm[(BA + k, BA + k)] = ka;
            fm[(BG + k, BG + k)] = kg;
            fm[(BN + k, BN + k)] = kn;
        }
        fm[(BB, BB)] = kb;
        fm[(BH, BH)] = kh;
        let gm = |sd: f64, k: f64| sd * sd * (1.0 - k * k);
        let mut qd = [0.0; N];
        for k in 0..3 {
            qd[V + k] = (m.accel_noise * dt).powi(2);
            qd[TH + k] = (m.gyro_noise * dt).powi(2);
            qd[BA + k] = gm(m.accel_bias.0, ka);
            qd[BG + k] = gm(m.gyro_bias.0, kg);
        }
        qd[BN] = gm(m.gnss_h, kn);
        qd[BN + 1] = gm(m.gnss_h, kn);
        qd[BN + 2] = gm(m.gnss_v, kn);
        qd[BB] = gm(m.baro_drift.0, kb);
        qd[BH] = gm(m.heading_drift.0, kh);
        self.cov = fm * self.cov * fm.transpose() + Mat::from_diagonal(&Vecn::from_row_slice(&qd));
    }

    /// A scalar update `z − h = y` with row `hrow` and variance `r`.
    fn update(&mut self, hrow: &SVector<f64, N>, y: f64, r: f64) {
        let ph = self.cov * hrow;
        let s = hrow.dot(&ph) + r;
        let k = ph / s;
        let dx = k * y;
        // Joseph form.
        let ikh = Mat::identity() - k * hrow.transpose();
        self.cov = ikh * self.cov * ikh.transpose() + k * k.transpose() * r;
        self.inject(&dx);
    }

    fn inject(&mut self, dx: &Vecn) {
        self.p += dx.fixed_rows::<3>(P);
        self.v += dx.fixed_rows::<3>(V);
        self.q *= UnitQuat::from_scaled_axis(dx.fixed_rows::<3>(TH).into_owned());
        self.ba += dx.fixed_rows::<3>(BA);
        self.bg += dx.fixed_rows::<3>(BG);
        self.b_gnss += dx.fixed_rows::<3>(BN);
        self.b_baro += dx[BB];
        self.b_head += dx[BH];
    }

    /// One tick: predict with the IMU, update with whatever arrived; the estimate as the
    /// flight software's sensed state.
    pub fn step(&mut self, o: &SensorObs) -> RigidSensed {
        if !self.started {
            self.start(o);
        } else {
            self.predict(o);
        }
        let m = self.m;
        let e = |i: usize| {
            let mut h = SVector::<f64, N>::zeros();
            h[i] = 1.0;
            h
        };
        if self.past.len() == self.past.capacity() {
            self.past.pop_front();
        }
        self.past.push_back((self.p, self.v));
        if let Some(fix) = o.gnss {
            // The fix is `age` old: its innovation is against the estimate of its time, moved
            // by what the state has done since (the correction then applies to now).
            let lag = ((fix.age / self.dt).round() as usize).min(self.past.len() - 1);
            let (p_then, v_then) = self.past[self.past.len() - 1 - lag];
            let (dp, dv) = (self.p - p_then, self.v - v_then);
            let z = Vec3::from(fix.pos) + dp;
            for k in 0..3 {
                let mut h = e(P + k);
                h[BN + k] = 1.0;
                let y = z[k] - (self.p[k] + self.b_gnss[k]);
                self.update(&h, y, m.gnss_white.powi(2));
            }
            let zv = Vec3::from(fix.vel) + dv;
            for k in 0..3 {
                let y = zv[k] - self.v[k];
                self.update(&e(V + k), y, m.gnss_vel.powi(2));
            }
        }
        let mut h = -e(P + 2);
        h[BB] = 1.0;
        let y = o.baro_alt - (-self.p.z + self.b_baro);
        self.update(&h, y, m.baro_noise.powi(2));
        let r = self.q.to_rotation_matrix().into_inner();
        let mut h = SVector::<f64, N>::zeros();
        for k in 0..3 {
            h[TH + k] = r[(2, k)];
        }
        h[BH] = 1.0;
        let (_, _, yaw) = self.q.euler_angles();
        let y = wrap(o.heading - (yaw + self.b_head));
        self.update(&h, y, m.heading_noise.powi(2));
        RigidSensed {
            pos: self.p.into(),
            vel: self.v.into(),
            quat: [self.q.w, self.q.i, self.q.j, self.q.k],
            omega: self.omega.into(),
            air_vel: [0.0; 3],
        }
    }

    /// Position and velocity variances (the covariance's diagonal).
    pub fn pv_var(&self) -> [f64; 6] {
        let mut v = [0.0; 6];
        for (k, x) in v.iter_mut().enumerate() {
            *x = self.cov[(k, k)];
        }
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use skein_core::msg::GnssFix;

    /// From a wrong start (first baro 5 m off, 20 m horizontal offset seen at the first fix)
    /// the filter converges on a still vehicle fed noiseless data: position, velocity and
    /// attitude within centimetres after 60 s, and its covariance shrinks.
    #[test]
    fn converges_from_a_wrong_initial_state() {
        let m = SensorModel::for_grade("rtk");
        let dt = 0.01;
        let mut f = Eskf::new(m, dt);
        let truth = Vec3::new(20.0, -10.0, -5.0);
        let mut o = SensorObs {
            accel: [0.0, 0.0, -GRAVITY],
            gyro: [0.0; 3],
            baro_alt: 10.0, // 5 m off
            heading: 0.3,
            gnss: None,
        };
        let _ = f.step(&o);
        let p0 = f.cov[(0, 0)];
        o.baro_alt = 5.0;
        for k in 1..6000 {
            o.gnss = (k % 20 == 0).then_some(GnssFix {
                pos: truth.into(),
                vel: [0.0; 3],
                age: 0.0,
            });
            let _ = f.step(&o);
        }
        assert!((f.p - truth).norm() < 0.05, "position {:?}", f.p);
        assert!(f.v.norm() < 0.01, "velocity {:?}", f.v);
        let (r, p, y) = f.q.euler_angles();
        assert!(
            r.abs() < 1e-3 && p.abs() < 1e-3 && (y - 0.3).abs() < 0.02,
            "{r} {p} {y}"
        );
        assert!(f.cov[(0, 0)] < 0.01 * p0);
    }
}
