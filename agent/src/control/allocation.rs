//! Control allocation (eq. 3.12–3.13): total thrust and body moments → rotor speeds.
//! The 4×4 matrix is constant, so its LU factorisation is computed once.
//!
//! Saturation is prioritised: collective thrust first, then roll/pitch, then yaw. Clipping
//! each rotor on its own raises the collective whenever a large moment meets a low thrust
//! (some rotors stop at 0, the others keep pushing), and the vehicle climbs. (Raising the
//! collective on purpose for attitude authority, PX4's "airmode", was tried: in 30 km/h wind,
//! where rotor lift k_h v_h² already carries much of the weight, it made the formation climb
//! away.) The caller keeps moment authority through its thrust floor (`thrust_min_g`).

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

    /// Rotor speeds (rpm) for thrust `f` (N) and moments `m` (N m, FRD) (eq. 3.13 inverted:
    /// ω = √(f_i / k_F)), and the total thrust those speeds produce, N. With `upset` (the
    /// vehicle tilted far from its command) each rotor is clipped on its own, so the moment
    /// side keeps turning even at zero collective: a vehicle with idle rotors cannot right
    /// itself. (Raising all four rotors instead drove an inverted vehicle along the ground at
    /// full throttle.)
    pub fn rotor_speeds(&self, f: f64, m: &Vec3, upset: bool) -> ([f64; 4], f64) {
        let fmax = self.k_f * self.max_rpm * self.max_rpm;
        let solve = |v: Vec4| self.lu.solve(&v).unwrap_or_else(Vec4::zeros);
        let base = solve(Vec4::new(f.clamp(0.0, 4.0 * fmax), 0.0, 0.0, 0.0));
        let rp = solve(Vec4::new(0.0, m.x, m.y, 0.0));
        let yaw = solve(Vec4::new(0.0, 0.0, 0.0, m.z));
        // Largest s in [0, 1] keeping every rotor of `from + s·d` inside [0, fmax].
        let scale = |from: &Vec4, d: &Vec4| {
            let mut s: f64 = 1.0;
            for i in 0..4 {
                if d[i] > 1e-12 {
                    s = s.min((fmax - from[i]).max(0.0) / d[i]);
                } else if d[i] < -1e-12 {
                    s = s.min(from[i].max(0.0) / -d[i]);
                }
            }
            s
        };
        let fi = if upset {
            // Every rotor clipped on its own: whatever the moment needs, and no more
            // collective than the rotors on the moment's side give.
            base + rp + yaw
        } else {
            let fi = base + rp * scale(&base, &rp);
            fi + yaw * scale(&fi, &yaw)
        };
        let mut w = [0.0; 4];
        let mut total = 0.0;
        for i in 0..4 {
            let fc = fi[i].clamp(0.0, fmax);
            total += fc;
            w[i] = (fc / self.k_f).sqrt();
        }
        (w, total)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverts_eq_3_12() {
        let p = MultirotorParams::F450;
        let a = Allocator::new(&p);
        let (w, total) = a.rotor_speeds(15.0, &Vec3::new(0.1, -0.05, 0.01), false);
        assert!((total - 15.0).abs() < 1e-9);
        let f = Vec4::from_iterator(w.iter().map(|w| p.k_f * w * w));
        let wrench = p.allocation_matrix() * f;
        assert!((wrench - Vec4::new(15.0, 0.1, -0.05, 0.01)).norm() < 1e-9);
    }

    /// A moment too large for a low collective is scaled down; the collective is kept (per-
    /// rotor clipping would have raised it), roll/pitch win over yaw, no rotor leaves its range.
    #[test]
    fn saturation_keeps_collective() {
        let p = MultirotorParams::F450;
        let a = Allocator::new(&p);
        let (w, total) = a.rotor_speeds(4.0, &Vec3::new(3.0, 0.0, 0.5), false);
        let f = Vec4::from_iterator(w.iter().map(|w| p.k_f * w * w));
        let wrench = p.allocation_matrix() * f;
        assert!((total - 4.0).abs() < 1e-9, "{total}");
        assert!((wrench[0] - 4.0).abs() < 1e-9);
        assert!(wrench[1] > 0.1 && wrench[1] < 3.0, "roll {}", wrench[1]);
        assert!(
            wrench[3].abs() < 1e-9,
            "yaw should yield first: {}",
            wrench[3]
        );
        assert!(f.iter().all(|&fi| fi >= -1e-12));
        let fmax = p.k_f * p.max_rpm * p.max_rpm;
        let (w, _) = a.rotor_speeds(4.0 * fmax - 0.1, &Vec3::new(2.0, 0.0, 0.0), false);
        assert!(w.iter().all(|&w| w <= p.max_rpm + 1e-9));
    }

    /// In an upset, a roll moment gets the rotors on its side turning even at zero
    /// collective (each rotor clipped on its own), and the total reported is what they give.
    #[test]
    fn upset_keeps_attitude_authority() {
        let p = MultirotorParams::F450;
        let a = Allocator::new(&p);
        let (w, total) = a.rotor_speeds(0.0, &Vec3::new(1.0, 0.0, 0.0), true);
        let f = Vec4::from_iterator(w.iter().map(|w| p.k_f * w * w));
        let wrench = p.allocation_matrix() * f;
        assert!(wrench[1] > 0.3, "roll {}", wrench[1]);
        assert!(total > 0.0 && (wrench[0] - total).abs() < 1e-9);
        assert!(f.iter().filter(|&&fi| fi > 0.0).count() <= 2, "{f}");
        // Not in an upset, the same request keeps the zero collective and gets no moment.
        let (_, total) = a.rotor_speeds(0.0, &Vec3::new(1.0, 0.0, 0.0), false);
        assert_eq!(total, 0.0);
    }
}
