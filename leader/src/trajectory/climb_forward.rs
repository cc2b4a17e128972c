//! Climb-then-forward leader of §4.2.4.3: wait `delay`, climb at a constant rate (step
//! velocity input) to the target altitude, hold, then fly forward at constant speed, and
//! optionally stop and hover after `forward_time`.

use skein_core::math::Vec3;
use skein_core::scenario::LeaderSpec;

use super::Trajectory;

#[derive(Debug, Clone)]
pub struct ClimbForward {
    start: Vec3,
    climb_rate: f64,
    delay: f64,
    /// End of the climb, s.
    t_climb: f64,
    /// Start of the forward leg, s.
    t_fwd: f64,
    fwd: Vec3,
    /// End of the forward leg, s.
    t_stop: f64,
}

impl ClimbForward {
    pub fn new(s: &LeaderSpec) -> Self {
        let start = Vec3::from(s.start);
        let rise = (s.altitude + start.z).max(0.0); // altitude above ground minus current altitude
        let t_climb = s.delay + rise / s.climb_rate;
        let h = s.heading_deg.to_radians();
        Self {
            start,
            climb_rate: s.climb_rate,
            delay: s.delay,
            t_climb,
            t_fwd: t_climb + s.hold,
            fwd: Vec3::new(h.cos(), h.sin(), 0.0) * s.speed,
            t_stop: t_climb + s.hold + s.forward_time.unwrap_or(f64::INFINITY),
        }
    }
}

impl Trajectory for ClimbForward {
    fn sample(&self, t: f64) -> (Vec3, Vec3, Vec3) {
        let up = Vec3::new(0.0, 0.0, -self.climb_rate);
        if t < self.delay {
            (self.start, Vec3::zeros(), Vec3::zeros())
        } else if t < self.t_climb {
            (self.start + up * (t - self.delay), up, Vec3::zeros())
        } else {
            let top = self.start + up * (self.t_climb - self.delay);
            if t < self.t_fwd {
                (top, Vec3::zeros(), Vec3::zeros())
            } else if t < self.t_stop {
                (top + self.fwd * (t - self.t_fwd), self.fwd, Vec3::zeros())
            } else {
                (
                    top + self.fwd * (self.t_stop - self.t_fwd),
                    Vec3::zeros(),
                    Vec3::zeros(),
                )
            }
        }
    }
}
