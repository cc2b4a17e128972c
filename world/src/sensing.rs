//! Sensors: each agent's sensed state is the truth plus white Gaussian noise drawn from its
//! own seeded ChaCha stream (stream = agent index), so runs are reproducible per seed and an
//! agent's noise does not depend on how many others there are.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use skein_core::math::{UnitQuat, Vec3};
use skein_core::msg::{CableObs, RigidSensed};
use skein_core::scenario::NoiseSpec;

/// Three independent N(0, s²) draws.
fn gauss3(rng: &mut ChaCha8Rng, s: f64) -> Vec3 {
    let mut n = || -> f64 { StandardNormal.sample(rng) };
    Vec3::new(n(), n(), n()) * s
}

/// Noise source of one agent.
pub struct Sensor {
    rng: ChaCha8Rng,
    std: NoiseSpec,
}

impl Sensor {
    pub fn new(seed: u64, agent: usize, std: NoiseSpec) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(agent as u64 + 1);
        Self { rng, std }
    }

    fn gauss3(&mut self, s: f64) -> Vec3 {
        if s == 0.0 {
            return Vec3::zeros();
        }
        gauss3(&mut self.rng, s)
    }

    /// Sensed rigid-body state from truth.
    pub fn sense(&mut self, pos: &Vec3, vel: &Vec3, q: &UnitQuat, omega: &Vec3) -> RigidSensed {
        let p = pos + self.gauss3(self.std.position);
        let v = vel + self.gauss3(self.std.velocity);
        let dq = self.gauss3(self.std.attitude);
        let qs = if dq == Vec3::zeros() {
            *q
        } else {
            q * UnitQuat::from_scaled_axis(dq)
        };
        let w = omega + self.gauss3(self.std.rate);
        RigidSensed {
            pos: [p.x, p.y, p.z],
            vel: [v.x, v.y, v.z],
            quat: [qs.w, qs.i, qs.j, qs.k],
            omega: [w.x, w.y, w.z],
            air_vel: [0.0; 3],
        }
    }

    /// What a carrier senses of its payload: the truth plus its own white noise (Table 4.4),
    /// drawn after its own state's so a run without payload noise keeps its draws.
    pub fn sense_payload(&mut self, c: &mut CableObs) {
        let n = &self.std;
        let (sp, sv, sa, sr) = (
            n.payload_position,
            n.payload_velocity,
            n.payload_attitude,
            n.payload_rate,
        );
        c.payload_pos = (Vec3::from(c.payload_pos) + self.gauss3(sp)).into();
        c.payload_vel = (Vec3::from(c.payload_vel) + self.gauss3(sv)).into();
        let dq = self.gauss3(sa);
        if dq != Vec3::zeros() {
            let [w, x, y, z] = c.payload_quat;
            let q = UnitQuat::new_normalize(skein_core::math::Quat::new(w, x, y, z))
                * UnitQuat::from_scaled_axis(dq);
            c.payload_quat = [q.w, q.i, q.j, q.k];
        }
        c.payload_rate = (Vec3::from(c.payload_rate) + self.gauss3(sr)).into();
    }
}

pub use skein_models::sensors::SensorModel;

/// One Gauss–Markov process per axis.
#[derive(Debug, Clone, Copy)]
struct Markov3 {
    x: Vec3,
}

/// The on-board sensors of one vehicle, on their own seeded stream (separate from the white
/// noise of `truth+white`, which stays bit-identical).
pub struct SensorSuite {
    rng: ChaCha8Rng,
    pub m: SensorModel,
    dt: f64,
    accel_bias: Markov3,
    accel_b0: Vec3,
    gyro_bias: Markov3,
    gyro_b0: Vec3,
    baro: f64,
    heading: f64,
    gnss_err: Markov3,
    /// Previous tick's true velocity and attitude: the IMU reports the tick's mean specific
    /// force in the body frame at its start and its delta angle (as a strapdown IMU's
    /// delta-velocity and delta-angle outputs over the interval).
    v_prev: Option<(Vec3, UnitQuat)>,
    /// Fixes taken and waiting out their latency: (tick due, fix).
    pending: std::collections::VecDeque<(u64, skein_core::msg::GnssFix)>,
    every: u64,
    delay: u64,
}

impl SensorSuite {
    pub fn new(seed: u64, agent: usize, spec: &skein_core::scenario::SensingSpec, dt: f64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(1_000_000 + agent as u64);
        let m = SensorModel::for_grade(&spec.gnss);
        let mut s = Self {
            rng,
            m,
            dt,
            accel_bias: Markov3 { x: Vec3::zeros() },
            accel_b0: Vec3::zeros(),
            gyro_bias: Markov3 { x: Vec3::zeros() },
            gyro_b0: Vec3::zeros(),
            baro: 0.0,
            heading: 0.0,
            gnss_err: Markov3 { x: Vec3::zeros() },
            v_prev: None,
            pending: Default::default(),
            every: ((1.0 / spec.gnss_rate) / dt).round().max(1.0) as u64,
            delay: (spec.gnss_latency / dt).round() as u64,
        };
        // Turn-on biases and the correlated errors start from their steady distributions.
        s.accel_b0 = s.gauss3(m.accel_turn_on);
        s.gyro_b0 = s.gauss3(m.gyro_turn_on);
        s.accel_bias.x = s.gauss3(m.accel_bias.0);
        s.gyro_bias.x = s.gauss3(m.gyro_bias.0);
        s.baro = s.gauss(m.baro_drift.0);
        s.heading = s.gauss(m.heading_drift.0);
        let (h, v) = (m.gnss_h, m.gnss_v);
        s.gnss_err.x = Vec3::new(s.gauss(h), s.gauss(h), s.gauss(v));
        s
    }

    fn gauss(&mut self, sd: f64) -> f64 {
        let n: f64 = StandardNormal.sample(&mut self.rng);
        n * sd
    }

    fn gauss3(&mut self, sd: f64) -> Vec3 {
        gauss3(&mut self.rng, sd)
    }

    /// One step of a Gauss–Markov process of steady deviation `sd` and correlation time `tau`.
    fn markov(&mut self, x: f64, sd: f64, tau: f64) -> f64 {
        let a = (-self.dt / tau).exp();
        a * x + sd * (1.0 - a * a).sqrt() * self.gauss(1.0)
    }

    /// The air-data probe's error this tick (white, per axis), m/s.
    pub fn air_noise(&mut self) -> Vec3 {
        self.gauss3(self.m.air_noise)
    }

    /// This tick's measurements from the truth (position, velocity, attitude, body rate).
    pub fn sense(
        &mut self,
        tick: u64,
        pos: &Vec3,
        vel: &Vec3,
        q: &UnitQuat,
        omega: &Vec3,
    ) -> skein_core::msg::SensorObs {
        let m = self.m;
        for k in 0..3 {
            self.accel_bias.x[k] =
                self.markov(self.accel_bias.x[k], m.accel_bias.0, m.accel_bias.1);
            self.gyro_bias.x[k] = self.markov(self.gyro_bias.x[k], m.gyro_bias.0, m.gyro_bias.1);
        }
        // The IMU over the last tick: mean specific force R₀ᵀ (Δv/Δt − g e3) in the body frame
        // at its start, and the rate that turns R₀ into R over the tick.
        let (v0, q0) = self.v_prev.unwrap_or((*vel, *q));
        self.v_prev = Some((*vel, *q));
        let a = (vel - v0) / self.dt;
        let g = Vec3::new(0.0, 0.0, skein_core::math::GRAVITY);
        let f = q0.inverse_transform_vector(&(a - g));
        let rate = if self.v_prev.is_some() && q0 != *q {
            (q0.inverse() * q).scaled_axis() / self.dt
        } else {
            *omega
        };
        let accel = f + self.accel_b0 + self.accel_bias.x + self.gauss3(m.accel_noise);
        let gyro = rate + self.gyro_b0 + self.gyro_bias.x + self.gauss3(m.gyro_noise);
        self.baro = self.markov(self.baro, m.baro_drift.0, m.baro_drift.1);
        let baro_alt = -pos.z + self.baro + self.gauss(m.baro_noise);
        self.heading = self.markov(self.heading, m.heading_drift.0, m.heading_drift.1);
        let (_, _, yaw) = q.euler_angles();
        let heading = yaw + self.heading + self.gauss(m.heading_noise);
        let (h, v) = (m.gnss_h, m.gnss_v);
        self.gnss_err.x.x = self.markov(self.gnss_err.x.x, h, m.gnss_tau);
        self.gnss_err.x.y = self.markov(self.gnss_err.x.y, h, m.gnss_tau);
        self.gnss_err.x.z = self.markov(self.gnss_err.x.z, v, m.gnss_tau);
        if tick.is_multiple_of(self.every) {
            let p = pos + self.gnss_err.x + self.gauss3(m.gnss_white);
            let vv = vel + self.gauss3(m.gnss_vel);
            let fix = skein_core::msg::GnssFix {
                pos: p.into(),
                vel: vv.into(),
                age: self.delay as f64 * self.dt,
            };
            self.pending.push_back((tick + self.delay, fix));
        }
        let gnss = match self.pending.front() {
            Some(&(due, fix)) if due <= tick => {
                self.pending.pop_front();
                Some(fix)
            }
            _ => None,
        };
        skein_core::msg::SensorObs {
            accel: accel.into(),
            gyro: gyro.into(),
            baro_alt,
            heading,
            gnss,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use skein_core::scenario::SensingSpec;

    /// Long seeded sequences match their models: a still vehicle's accelerometer reads −g e3
    /// plus its bias, with the white noise's variance; the GNSS error has the grade's deviation
    /// and the Gauss–Markov autocorrelation e^{−1} at one correlation time.
    #[test]
    fn sensor_statistics_match_their_models() {
        let spec = SensingSpec {
            gnss: "sbas".into(),
            gnss_rate: 100.0,
            gnss_latency: 0.0,
            ..SensingSpec::default()
        };
        let dt = 0.01;
        let mut s = SensorSuite::new(7, 0, &spec, dt);
        let (p, v, q, w) = (
            Vec3::zeros(),
            Vec3::zeros(),
            UnitQuat::identity(),
            Vec3::zeros(),
        );
        let n = 200_000;
        let (mut az, mut az2) = (0.0, 0.0);
        let mut ex = Vec::with_capacity(n);
        let mut bias_sum = 0.0;
        for k in 0..n as u64 {
            let o = s.sense(k, &p, &v, &q, &w);
            let b = (s.accel_b0 + s.accel_bias.x).z;
            let r = o.accel[2] + skein_core::math::GRAVITY - b;
            az += r;
            az2 += r * r;
            bias_sum += b;
            ex.push(s.gnss_err.x.x);
        }
        let mean = az / n as f64;
        let var = az2 / n as f64 - mean * mean;
        let sd = s.m.accel_noise;
        assert!(
            mean.abs() < 4.0 * sd / (n as f64).sqrt(),
            "accel white noise mean {mean}"
        );
        assert!(
            (var.sqrt() / sd - 1.0).abs() < 0.02,
            "accel white sd {} vs {sd}",
            var.sqrt()
        );
        assert!(bias_sum.is_finite());
        // GNSS correlated error: deviation and autocorrelation at τ (= 6000 ticks).
        let m: f64 = ex.iter().sum::<f64>() / n as f64;
        let sdx = (ex.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n as f64).sqrt();
        // 2000 s is ~33 correlation times: the sample deviation is within ~25%.
        assert!(
            (sdx / s.m.gnss_h - 1.0).abs() < 0.3,
            "gnss sd {sdx} vs {}",
            s.m.gnss_h
        );
        let lag = (s.m.gnss_tau / dt) as usize;
        let c = |l: usize| {
            (0..n - l)
                .map(|k| (ex[k] - m) * (ex[k + l] - m))
                .sum::<f64>()
                / (n - l) as f64
        };
        let rho = c(lag) / c(0);
        assert!(
            (rho - (-1.0f64).exp()).abs() < 0.15,
            "autocorrelation at τ: {rho}"
        );
    }

    /// Fixes arrive at the rate and after the latency.
    #[test]
    fn gnss_rate_and_latency() {
        let spec = SensingSpec::default(); // 5 Hz, 0.1 s
        let mut s = SensorSuite::new(1, 0, &spec, 0.01);
        let z = Vec3::zeros();
        let got: Vec<u64> = (0..100u64)
            .filter(|&k| s.sense(k, &z, &z, &UnitQuat::identity(), &z).gnss.is_some())
            .collect();
        assert_eq!(got, vec![10, 30, 50, 70, 90]);
    }
}
