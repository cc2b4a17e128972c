//! Control allocation (§3.2.2.2). Hover and near hover: the motors only, by the Moore–Penrose
//! inverse of the 5×8 effectiveness of the virtual thrusts ν_H, ν_V (eq. 3.25–3.26), then
//! f_M = ‖ν‖ and θ_M = atan2(−ν_V, ν_H) (eq. 3.27–3.28). Forward flight: the daisy chain —
//! (1) the fins take the moment demand through the pseudo-inverse of their 3×4 moment
//! effectiveness, (2–3) the fin forces and drag moments they actually produce (the deflections
//! the 1 s actuators have reached) are part of h(ξ), so (4) the motors cover what remains,
//! including the fins' lag. The fin share σ rises smoothly with airspeed between the hover and
//! forward speeds, which is the hand-over between the two schemes.
//!
//! The motors are reversible and tilt within ±θ_max: of the two equivalent (f, θ) solutions
//! the one nearer the present tilt is taken, so the servo never swings through 180°.

use nalgebra::{SMatrix, SVector};
use skein_core::math::Vec3;
use skein_models::airship::model::Vec6;
use skein_models::airship::motors::thrust_dir;
use skein_models::airship::Airship;

use super::ndi::Vec5;

pub type B5x8 = SMatrix<f64, 5, 8>;

/// Virtual thrusts below this magnitude keep the present tilt, N.
const SMALL_THRUST: f64 = 0.3;
/// Deflection step for the numerical fin effectiveness, rad.
const FIN_STEP: f64 = 0.01;

/// The allocation matrix named has no inverse for this motor layout.
#[derive(Debug, Clone, thiserror::Error)]
#[error("airship allocation is singular: {0}")]
pub struct SingularAllocation(pub &'static str);

#[derive(Debug, Clone)]
pub struct Allocator {
    /// b̄_hv: columns ν_H,FL..BR then ν_V,FL..BR (constant: M is constant).
    pub b_hv: B5x8,
    pinv: SMatrix<f64, 8, 5>,
    /// Tilt locked forward (TECS): the ν_H columns on the u and r rows only.
    pinv_locked: SMatrix<f64, 4, 2>,
    thrust_max: f64,
    tilt_max: f64,
    fin_max: f64,
}

impl Allocator {
    /// Errors when the motors cannot produce every ζ axis (B B̄ᵀ singular): a motor layout
    /// that leaves an axis uncontrolled must not silently allocate zero.
    pub fn new(m: &Airship) -> Result<Self, SingularAllocation> {
        let mut b = B5x8::zeros();
        for i in 0..4 {
            let r = m.p.r_motor[i];
            for (col, dir) in [(i, Vec3::x()), (4 + i, -Vec3::z())] {
                let t = r.cross(&dir);
                let a = m.m_inv * Vec6::new(dir.x, dir.y, dir.z, t.x, t.y, t.z);
                b.set_column(col, &super::ndi::select(&a));
            }
        }
        let bbt = b * b.transpose();
        let pinv = b.transpose()
            * bbt
                .try_inverse()
                .ok_or(SingularAllocation("hover (B B̄ᵀ, 5 × 5)"))?;
        let mut bl = SMatrix::<f64, 2, 4>::zeros();
        for j in 0..4 {
            bl[(0, j)] = b[(0, j)];
            bl[(1, j)] = b[(4, j)];
        }
        let pinv_locked = bl.transpose()
            * (bl * bl.transpose())
                .try_inverse()
                .ok_or(SingularAllocation("tilt locked (u and r rows, 2 × 2)"))?;
        Ok(Self {
            b_hv: b,
            pinv,
            pinv_locked,
            thrust_max: m.p.thrust_max,
            tilt_max: m.p.tilt_max,
            fin_max: m.p.fin_max,
        })
    }

    /// η̄_hv = b̄⁺ µ (eq. 3.26): [ν_H ×4, ν_V ×4], N. ν_V is positive up here (−z body).
    #[inline]
    pub fn motors(&self, mu: &Vec5) -> SVector<f64, 8> {
        self.pinv * mu
    }

    /// Tilt locked forward: ν_H for the u and r demands (minimum norm), ν_V = 0; p, q and the
    /// flight path are left to the fins and TECS.
    #[inline]
    pub fn motors_locked(&self, mu: &Vec5) -> SVector<f64, 8> {
        let h = self.pinv_locked * nalgebra::Vector2::new(mu[0], mu[4]);
        SVector::<f64, 8>::from_fn(|k, _| if k < 4 { h[k] } else { 0.0 })
    }

    /// Eq. 3.27–3.28 with the nearer of the two equivalent solutions, then the thrust
    /// projected on the direction the tilt servo has reached (`tilt_now`).
    pub fn motor_commands(
        &self,
        nu: &SVector<f64, 8>,
        tilt_prev: &[f64; 4],
        tilt_now: &[f64; 4],
        lock_tilt: bool,
    ) -> ([f64; 4], [f64; 4]) {
        let mut f = [0.0; 4];
        let mut th = [0.0; 4];
        for i in 0..4 {
            let v = Vec3::new(nu[i], 0.0, -nu[4 + i]);
            let n = v.norm();
            th[i] = if lock_tilt {
                0.0
            } else if n < SMALL_THRUST {
                tilt_prev[i]
            } else {
                let a = (-v.z).atan2(v.x);
                let b = a - std::f64::consts::PI.copysign(a);
                let ok = |x: f64| x.abs() <= self.tilt_max;
                match (ok(a), ok(b)) {
                    (true, true) => {
                        if (a - tilt_prev[i]).abs() <= (b - tilt_prev[i]).abs() {
                            a
                        } else {
                            b
                        }
                    }
                    (false, true) => b,
                    _ => a,
                }
            };
            let dir = thrust_dir(if lock_tilt { 0.0 } else { tilt_now[i] });
            f[i] = v.dot(&dir).clamp(-self.thrust_max, self.thrust_max);
        }
        (f, th)
    }

    /// Daisy-chain step 1: fin deflections for the fins' moment now plus the demand `mu_tau`
    /// (angular accelerations p, q, r), scaled by the fin share `sigma`.
    pub fn fins(
        &self,
        m: &Airship,
        fin_now: &[f64; 4],
        v: &Vec3,
        w: &Vec3,
        mu_tau: &Vec3,
        sigma: f64,
    ) -> [f64; 4] {
        if sigma <= 0.0 {
            return [0.0; 4];
        }
        let mut b = SMatrix::<f64, 3, 4>::zeros();
        for (j, &d0) in fin_now.iter().enumerate() {
            let (f0, t0) = m.fins.fin_wrench(j, d0, v, w);
            let (f1, t1) = m.fins.fin_wrench(j, d0 + FIN_STEP, v, w);
            let df = (f1 - f0) / FIN_STEP;
            let dt = (t1 - t0) / FIN_STEP;
            let a = m.m_inv * Vec6::new(df.x, df.y, df.z, dt.x, dt.y, dt.z);
            b.set_column(j, &Vec3::new(a[3], a[4], a[5]));
        }
        // Minimum-norm deflections for the fins' present moment plus the demand (damped
        // pseudo-inverse: well defined at low dynamic pressure). Re-solving for the total keeps
        // the fins out of their moment-free null space, where drag would pile up.
        let psi = nalgebra::Vector4::from(*fin_now);
        let bbt = b * b.transpose() + nalgebra::Matrix3::identity() * 1e-6;
        let d = b.transpose()
            * bbt.try_inverse().unwrap_or_else(nalgebra::Matrix3::zeros)
            * (b * psi + mu_tau);
        std::array::from_fn(|j| (sigma * d[j]).clamp(-self.fin_max, self.fin_max))
    }
}

/// Fin share of the moment demand: 0 below `hover`, 1 above `forward` airspeed, smoothstep
/// between.
#[inline]
pub fn fin_share(airspeed: f64, hover: f64, forward: f64) -> f64 {
    let s = ((airspeed - hover) / (forward - hover)).clamp(0.0, 1.0);
    s * s * (3.0 - 2.0 * s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use skein_models::airship::AirshipParams;

    #[test]
    fn pseudo_inverse_reproduces_demand() {
        let m = Airship::new(AirshipParams::default(), false).unwrap();
        let a = Allocator::new(&m).unwrap();
        let mu = Vec5::new(0.1, -0.05, 0.02, -0.01, 0.03);
        let nu = a.motors(&mu);
        assert!((a.b_hv * nu - mu).norm() < 1e-9);
        // Pure climb: every motor tilts up (θ = 90°).
        let nu = a.motors(&Vec5::new(0.0, -0.05, 0.0, 0.0, 0.0));
        let (f, th) = a.motor_commands(&nu, &[1.5; 4], &[std::f64::consts::FRAC_PI_2; 4], false);
        for i in 0..4 {
            assert!(
                (th[i] - std::f64::consts::FRAC_PI_2).abs() < 0.05 && f[i] > 0.0,
                "{th:?} {f:?}"
            );
        }
    }

    /// Daisy chain step 1 at cruise: the commanded deflections give the demanded angular
    /// acceleration (to first order), with no moment-free component.
    #[test]
    fn fins_deliver_the_moment_demand_at_cruise() {
        let m = Airship::new(AirshipParams::default(), false).unwrap();
        let a = Allocator::new(&m).unwrap();
        let (v, w) = (Vec3::new(10.0, 0.0, 0.0), Vec3::zeros());
        let demand = Vec3::new(0.0, 0.004, -0.003);
        let psi = a.fins(&m, &[0.0; 4], &v, &w, &demand, 1.0);
        let acc = |p: &[f64; 4]| {
            let (f, t) = m.fins.wrench(p, &v, &w);
            let x = m.m_inv * Vec6::new(f.x, f.y, f.z, t.x, t.y, t.z);
            Vec3::new(x[3], x[4], x[5])
        };
        let got = acc(&psi) - acc(&[0.0; 4]);
        assert!(
            (got - demand).norm() < 0.1 * demand.norm(),
            "{got} vs {demand}"
        );
        // Half the share: fins neutral-ward.
        let half = a.fins(&m, &[0.0; 4], &v, &w, &demand, 0.5);
        assert!((half[1] - 0.5 * psi[1]).abs() < 1e-12);
    }

    #[test]
    fn hand_over_is_smooth() {
        assert_eq!(fin_share(1.0, 2.0, 4.0), 0.0);
        assert_eq!(fin_share(5.0, 2.0, 4.0), 1.0);
        assert!((fin_share(3.0, 2.0, 4.0) - 0.5).abs() < 1e-12);
    }
}
