//! Control allocation (eq. 3.12–3.13): total thrust and body moments → rotor speeds.
//! The 4×4 matrix is constant, so its LU factorisation is computed once.

use skein_core::math::{Vec3, Vec4};
use skein_core::params::MultirotorParams;

/// Inverse allocation for one vehicle.
#[derive(Debug, Clone)]
pub struct Allocator {
    lu: nalgebra::LU<f64, nalgebra::U4, nalgebra::U4>,
    k_f: f64,
    max_rpm: f64,
}

impl Allocator {
    pub fn new(p: &MultirotorParams) -> Self {
        Self {
            lu: p.allocation_matrix().lu(),
            k_f: p.k_f,
            max_rpm: p.max_rpm,
        }
    }

    /// Rotor speeds (rpm) for thrust `f` (N) and moments `m` (N m, FRD), each rotor's thrust
    /// clipped to [0, f_max] (eq. 3.13 inverted: ω = √(f_i / k_F)).
    pub fn rotor_speeds(&self, f: f64, m: &Vec3) -> [f64; 4] {
        let fi = self
            .lu
            .solve(&Vec4::new(f, m.x, m.y, m.z))
            .unwrap_or_else(|| Vec4::repeat(f / 4.0));
        let fmax = self.k_f * self.max_rpm * self.max_rpm;
        let mut w = [0.0; 4];
        for i in 0..4 {
            w[i] = (fi[i].clamp(0.0, fmax) / self.k_f).sqrt();
        }
        w
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverts_eq_3_12() {
        let p = MultirotorParams::F450;
        let a = Allocator::new(&p);
        let w = a.rotor_speeds(15.0, &Vec3::new(0.1, -0.05, 0.01));
        let f = Vec4::from_iterator(w.iter().map(|w| p.k_f * w * w));
        let wrench = p.allocation_matrix() * f;
        assert!((wrench - Vec4::new(15.0, 0.1, -0.05, 0.01)).norm() < 1e-9);
    }
}
