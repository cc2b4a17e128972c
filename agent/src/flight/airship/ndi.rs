//! Nonlinear dynamic inversion of the airship's controllable subsystem (§3.2.2.1).
//!
//! ξ = [u v w p q r] (air-relative body velocity and rate). With the motor transform of
//! eq. 3.19, f_M [cos θ, 0, −sin θ] = [ν_H, 0, ν_V], the model is control affine,
//! ξ̇ = f(ξ) + ḡ(ξ) η̄. The controlled states ζ = [u w p q r] obey ζ̇ = h(ξ) + b(ξ) η̄
//! (eq. 3.21), where h is the model's ζ̇ with the motors off and the fins where they are now.
//! The law µ = ζ̇_d − h(ξ) + K_ζ e, e = ζ_d − ζ (eq. 3.24) makes ė + K_ζ e = 0, with ζ_d from
//! the command filter ζ̇_d = Ω_ζ (ζ_c − ζ_d).

use nalgebra::SVector;
use skein_core::math::{UnitQuat, Vec3};
use skein_models::airship::model::Vec6;
use skein_models::airship::Airship;

pub type Vec5 = SVector<f64, 5>;

/// ζ = S ξ: rows u, w, p, q, r of a 6-vector.
#[inline]
pub fn select(a: &Vec6) -> Vec5 {
    Vec5::new(a[0], a[2], a[3], a[4], a[5])
}

/// h(ξ) of eq. 3.21: the controlled-state derivative without motor thrust.
#[inline]
pub fn drift(m: &Airship, q: &UnitQuat, v: &Vec3, w: &Vec3, fins: &[f64; 4]) -> Vec5 {
    let (fh, th) = m.hull.wrench(v, w);
    let (ff, tf) = m.fins.wrench(fins, v, w);
    let g = m.gravity_wrench(q);
    let f = g + Vec6::new(
        fh.x + ff.x,
        fh.y + ff.y,
        fh.z + ff.z,
        th.x + tf.x,
        th.y + tf.y,
        th.z + tf.z,
    );
    select(&m.accel(v, w, &f))
}

/// Command filter and error feedback.
#[derive(Debug, Clone, Copy)]
pub struct Ndi {
    pub k: Vec5,
    pub omega: Vec5,
    zeta_d: Option<Vec5>,
    /// Integral gains on the tracking error (0: the printed law) and the integral.
    pub k_i: Vec5,
    integ: Vec5,
}

impl Ndi {
    pub fn new(k: [f64; 5], omega: [f64; 5]) -> Self {
        Self {
            k: Vec5::from(k),
            omega: Vec5::from(omega),
            zeta_d: None,
            k_i: Vec5::zeros(),
            integ: Vec5::zeros(),
        }
    }

    /// Desired state ζ_d and its rate after one filter step of `dt` toward `zeta_c`
    /// (exact first-order discretisation; starts at the measured state).
    pub fn filter(&mut self, zeta_c: &Vec5, zeta: &Vec5, dt: f64) -> (Vec5, Vec5) {
        let zd = self.zeta_d.unwrap_or(*zeta);
        let rate = self.omega.component_mul(&(zeta_c - zd));
        let gain = self.omega.map(|o| 1.0 - (-o * dt).exp());
        let next = zd + gain.component_mul(&(zeta_c - zd));
        self.zeta_d = Some(next);
        (next, rate)
    }

    /// µ = ζ̇_d − h + K_ζ (ζ_d − ζ), eq. 3.24.
    #[inline]
    pub fn law(&self, zd: &Vec5, zd_dot: &Vec5, h: &Vec5, zeta: &Vec5) -> Vec5 {
        zd_dot - h + self.k.component_mul(&(zd - zeta)) + self.k_i.component_mul(&self.integ)
    }

    /// Integrate the tracking error (with `k_i`): it absorbs a constant error in the drift h
    /// that the own model predicts (a model mismatch), as a disturbance observer would.
    /// Bounded so a saturated loop cannot wind up: 2 m/s and 0.2 rad/s of integrated error
    /// times the gain.
    pub fn integrate(&mut self, zd: &Vec5, zeta: &Vec5, dt: f64) {
        if self.k_i.iter().all(|&k| k == 0.0) {
            return;
        }
        let lim = Vec5::new(20.0, 20.0, 2.0, 2.0, 2.0);
        self.integ = (self.integ + (zd - zeta) * dt).zip_map(&lim, |x, l| x.clamp(-l, l));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn filter_converges_and_law_is_zero_on_track() {
        let mut n = Ndi::new([1.0; 5], [2.0; 5]);
        let z = Vec5::zeros();
        let c = Vec5::repeat(1.0);
        let mut last = (z, z);
        for _ in 0..1000 {
            last = n.filter(&c, &z, 0.01);
        }
        assert!((last.0 - c).norm() < 1e-6 && last.1.norm() < 1e-5);
        let h = Vec5::repeat(0.3);
        let mu = n.law(&c, &Vec5::zeros(), &h, &c);
        assert!((mu + h).norm() < 1e-12);
    }
}
