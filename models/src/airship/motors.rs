//! Four tilting motors (§2.1.4.3.3): thrust f_Mi along the motor x axis, tilted by θ_Mi about
//! the body y axis, R_BM(θ) e1 = [cos θ, 0, −sin θ] (θ = 90° thrusts up). First-order
//! actuators for thrust and tilt with the 0.2 s motor time constant (Remark 3.2.5).
//! Order FL, FR, BL, BR.

use skein_core::math::Vec3;

/// R_BM(θ) e1: unit thrust direction in the body frame.
#[inline]
pub fn thrust_dir(theta: f64) -> Vec3 {
    let (s, c) = theta.sin_cos();
    Vec3::new(c, 0.0, -s)
}

/// Force and moment about the nose of the four motors, body frame.
#[inline]
pub fn wrench(r_motor: &[Vec3; 4], thrust: &[f64], tilt: &[f64]) -> (Vec3, Vec3) {
    let (mut f, mut m) = (Vec3::zeros(), Vec3::zeros());
    for i in 0..4 {
        let fi = thrust_dir(tilt[i]) * thrust[i];
        f += fi;
        m += r_motor[i].cross(&fi);
    }
    (f, m)
}

/// First-order actuator rate toward a saturated command.
#[inline]
pub fn lag(cmd: f64, x: f64, limit: f64, tau: f64) -> f64 {
    (cmd.clamp(-limit, limit) - x) / tau
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tilt_rotates_thrust_up() {
        assert!((thrust_dir(0.0) - Vec3::x()).norm() < 1e-15);
        assert!((thrust_dir(std::f64::consts::FRAC_PI_2) + Vec3::z()).norm() < 1e-15);
    }
}
