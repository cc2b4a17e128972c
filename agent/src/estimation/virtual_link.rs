//! The virtual rigid link's state estimate (dissertation §4.1.2.4, eq. 3.15): a second-order
//! critically damped filter per axis, ÿ = ω²(u − y) − 2ω ẏ, gives a smoothed signal and its
//! rate from a measured one (the link direction, the carrier's desired place). It is
//! discretised exactly for an input held over the tick, so it is stable at any ω dt.

use skein_core::math::Vec3;

/// Three independent critically damped second-order filters of natural frequency `w`.
#[derive(Debug, Clone)]
pub struct CriticalFilter3 {
    w: f64,
    y: Vec3,
    dy: Vec3,
    started: bool,
}

impl CriticalFilter3 {
    pub fn new(w: f64) -> Self {
        Self {
            w,
            y: Vec3::zeros(),
            dy: Vec3::zeros(),
            started: false,
        }
    }

    /// Filter `u` held over `dt`; returns the estimate and its rate. The first sample starts
    /// the filter at rest on it.
    pub fn update(&mut self, u: &Vec3, dt: f64) -> (Vec3, Vec3) {
        if !self.started {
            self.started = true;
            self.y = *u;
            self.dy = Vec3::zeros();
            return (self.y, self.dy);
        }
        // e^{A dt} for A = [[0, 1], [−ω², −2ω]]: e^{−ω dt} [[1 + ω dt, dt], [−ω² dt, 1 − ω dt]].
        let (w, t) = (self.w, dt);
        let e = (-w * t).exp();
        let x = self.y - u;
        let nx = e * ((1.0 + w * t) * x + t * self.dy);
        let ndy = e * (-w * w * t * x + (1.0 - w * t) * self.dy);
        self.y = u + nx;
        self.dy = ndy;
        (self.y, self.dy)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// On a ramp the filter settles to the ramp's slope with the critically damped lag 2/ω,
    /// and its step response never overshoots.
    #[test]
    fn ramp_rate_and_no_overshoot() {
        let (w, dt) = (20.0, 1e-3);
        let mut f = CriticalFilter3::new(w);
        let mut y = Vec3::zeros();
        let mut dy = Vec3::zeros();
        for k in 0..2000 {
            let t = k as f64 * dt;
            (y, dy) = f.update(&Vec3::new(0.5 * t, 0.0, 0.0), dt);
        }
        let t = 1999.0 * dt;
        // The input is a staircase (held over each tick): the rate settles within 1e-4 of the slope.
        assert!((dy.x - 0.5).abs() < 1e-4, "rate {}", dy.x);
        // Lag of a critically damped filter on a ramp: 2/ω of the slope (plus the held sample).
        assert!(
            (0.5 * t - y.x - 0.5 * 2.0 / w).abs() < 1e-3,
            "{}",
            0.5 * t - y.x
        );
        let mut g = CriticalFilter3::new(w);
        g.update(&Vec3::zeros(), dt);
        for _ in 0..3000 {
            let (s, _) = g.update(&Vec3::new(1.0, 0.0, 0.0), dt);
            assert!(s.x <= 1.0 + 1e-12);
        }
    }
}
