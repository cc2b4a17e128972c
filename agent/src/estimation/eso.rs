//! Linear extended state observer, one per axis (dissertation §4.2.3, eq. 4.11–4.14).
//!
//! Per axis the agent is ẋ1 = x2, ẋ2 = b0·u + d with d the total disturbance (drag, wind,
//! model error). The extended state z = [x1, x2, d] is estimated by
//!   ξ̇ = A ξ + [0, b0 u, 0]ᵀ + l (y − ξ1),   l = [3ω_o, 3ω_o², ω_o³]
//! which places every eigenvalue of H = A − l cᵀ (eq. 4.11) at −ω_o (bandwidth
//! parameterisation): H is Hurwitz for any ω_o > 0, and the error is ultimately bounded by
//! eq. 4.14 for a bounded ḋ and measurement noise. The observer is discretised exactly for
//! a zero-order-held innovation over one control tick (matrix exponential of H).

use nalgebra::{Matrix3, SMatrix, Vector3};
use skein_core::math::Vec3;

/// Three decoupled per-axis observers (x, y, z in NED).
#[derive(Debug, Clone)]
pub struct Eso {
    /// ξ per axis: [position, velocity, disturbance].
    xi: [Vector3<f64>; 3],
    /// Discrete transition Φ = e^{H h} and input maps.
    phi: Matrix3<f64>,
    gamma_y: Vector3<f64>,
    gamma_u: Vector3<f64>,
    started: bool,
    /// Bandwidth ω_o, rad/s.
    pub bandwidth: f64,
}

impl Eso {
    /// Observer with bandwidth `w` (rad/s) stepped every `h` seconds.
    pub fn new(w: f64, h: f64) -> Self {
        let l = Vector3::new(3.0 * w, 3.0 * w * w, w * w * w);
        let hm = Matrix3::new(-l.x, 1.0, 0.0, -l.y, 0.0, 1.0, -l.z, 0.0, 0.0);
        // Φ = e^{H h} by scaling and squaring of a Taylor series (3×3, once at start-up).
        let phi = expm(&(hm * h));
        // Γ = ∫0^h e^{H s} ds · [l, b] via the same series on the augmented matrix.
        let mut aug = nalgebra::Matrix5::<f64>::zeros();
        aug.fixed_view_mut::<3, 3>(0, 0).copy_from(&hm);
        aug.fixed_view_mut::<3, 1>(0, 3).copy_from(&l);
        aug[(1, 4)] = 1.0;
        let e = expm(&(aug * h));
        Self {
            xi: [Vector3::zeros(); 3],
            phi,
            gamma_y: e.fixed_view::<3, 1>(0, 3).into_owned(),
            gamma_u: e.fixed_view::<3, 1>(0, 4).into_owned(),
            started: false,
            bandwidth: w,
        }
    }

    /// Update with measured position `y` and the acceleration the controller applied over
    /// the last tick, `u` (NED, m/s², gravity and thrust included). Returns d̂.
    pub fn update(&mut self, y: &Vec3, vel: &Vec3, u: &Vec3) -> Vec3 {
        if !self.started {
            for k in 0..3 {
                self.xi[k] = Vector3::new(y[k], vel[k], 0.0);
            }
            self.started = true;
        }
        for k in 0..3 {
            self.xi[k] = self.phi * self.xi[k] + self.gamma_y * y[k] + self.gamma_u * u[k];
        }
        self.disturbance()
    }

    pub fn disturbance(&self) -> Vec3 {
        Vec3::new(self.xi[0].z, self.xi[1].z, self.xi[2].z)
    }

    pub fn velocity(&self) -> Vec3 {
        Vec3::new(self.xi[0].y, self.xi[1].y, self.xi[2].y)
    }
}

/// Matrix exponential by scaling and squaring of a 14-term Taylor series (start-up only).
fn expm<const N: usize>(a: &SMatrix<f64, N, N>) -> SMatrix<f64, N, N> {
    let s = (a.norm().log2().ceil().max(0.0) as i32) + 1;
    let b = a / 2f64.powi(s);
    let mut term = SMatrix::<f64, N, N>::identity();
    let mut sum = SMatrix::<f64, N, N>::identity();
    for k in 1..=14 {
        term = term * b / k as f64;
        sum += term;
    }
    for _ in 0..s {
        sum = sum * sum;
    }
    sum
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Double integrator with a constant disturbance under PD control that cancels d̂: the
    /// estimate converges to d and the position error to zero (without the ESO it would settle
    /// at d / k_x).
    #[test]
    fn rejects_a_constant_disturbance_in_closed_loop() {
        let h = 0.01;
        let mut eso = Eso::new(6.0, h);
        let d = Vec3::new(0.8, -0.3, 0.15);
        let (kx, kv) = (1.0, 2.0);
        let (mut x, mut v) = (Vec3::new(1.0, 0.0, -0.5), Vec3::zeros());
        let mut u = Vec3::zeros();
        let mut err_at_1s = 0.0;
        for k in 0..2000 {
            let est = eso.update(&x, &v, &u);
            if k == 100 {
                err_at_1s = (est - d).norm();
            }
            u = -kx * x - kv * v - est;
            // Exact double-integrator step, input held over the tick.
            let a = u + d;
            x += v * h + a * (0.5 * h * h);
            v += a * h;
        }
        let err = (eso.disturbance() - d).norm();
        assert!(err < 1e-6, "final estimate error {err}");
        assert!(err_at_1s < 0.25 * d.norm(), "slow: {err_at_1s}");
        assert!(x.norm() < 1e-5, "position error {}", x.norm());
    }

    #[test]
    fn discrete_transition_is_stable() {
        let eso = Eso::new(6.0, 0.01);
        let ev = eso.phi.complex_eigenvalues();
        for e in ev.iter() {
            assert!(e.norm() < 1.0, "{e}");
            // All continuous poles at −ω_o: |λ| = e^{−ω_o h}.
            assert!((e.norm() - (-0.06f64).exp()).abs() < 1e-3, "{e}");
        }
    }
}
