//! Sensors: each agent's sensed state is the truth plus white Gaussian noise drawn from its
//! own seeded ChaCha stream (stream = agent index), so runs are reproducible per seed and an
//! agent's noise does not depend on how many others there are.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use skein_core::math::{UnitQuat, Vec3};
use skein_core::msg::RigidSensed;
use skein_core::scenario::NoiseSpec;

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
        let mut n = || -> f64 { StandardNormal.sample(&mut self.rng) };
        Vec3::new(n(), n(), n()) * s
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
}
