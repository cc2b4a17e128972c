//! Hull aerodynamics, eq. 2.51–2.54 with the coefficients of Table 2.3: Munk's upsetting terms
//! (sin 2α, sin 2β) and the axial and cross-flow drag, at the aerodynamic centre.
//!
//! Inputs are the air-relative body velocity v_B/W and rate ω (body FRD, m/s and rad/s), so the
//! wind enters through v_B/W. Output: force and moment about the body origin (the nose), body
//! frame, N and N m.

use skein_core::math::Vec3;

use super::geometry::{AirshipParams, HullCoefficients, RHO_AIR};

/// Table 2.3 coefficients (dimensional: areas m², area × length m³).
#[derive(Debug, Clone, Copy)]
pub struct HullAero {
    cx1: f64,
    cx2: f64,
    cy1: f64,
    cy2: f64,
    cz1: f64,
    cz2: f64,
    cl1: f64,
    cm1: f64,
    cm2: f64,
    cn1: f64,
    cn2: f64,
    r_aero: Vec3,
}

impl HullAero {
    pub fn new(p: &AirshipParams, c: &HullCoefficients) -> Self {
        let (sh, sg, l) = (p.s_h, p.s_g, p.length);
        let dk = c.k1 - c.k2;
        Self {
            cx1: -(p.cdh0 * sh + p.cdg0 * sg),
            cx2: dk * p.mu_h * c.i1 * sh,
            cy1: dk * p.mu_h * c.i1 * sh,
            cy2: -p.cdch * c.j1 * sh,
            cz1: dk * p.mu_h * c.i1 * sh,
            cz2: -p.cdch * c.j1 * sh,
            cl1: p.cdcg * sg * p.lgz,
            cm1: dk * p.mu_h * c.i3 * sh * l,
            cm2: -p.cdch * c.j2 * sh * l,
            cn1: -dk * p.mu_h * c.i3 * sh * l,
            cn2: p.cdch * c.j2 * sh * l,
            r_aero: p.r_aero,
        }
    }

    /// α and β at the aerodynamic centre (eq. 2.53–2.54) and the dynamic pressure, Pa.
    #[inline]
    pub fn angles(&self, v_rel: &Vec3, omega: &Vec3) -> (f64, f64, f64) {
        let va = v_rel + omega.cross(&self.r_aero);
        let n = va.norm();
        if n < 1e-9 {
            return (0.0, 0.0, 0.0);
        }
        let alpha = va.z.atan2(va.x);
        let beta = (va.y / n).clamp(-1.0, 1.0).asin();
        (alpha, beta, 0.5 * RHO_AIR * n * n)
    }

    /// Force and moment about the nose, body frame (eq. 2.51–2.52).
    #[inline]
    pub fn wrench(&self, v_rel: &Vec3, omega: &Vec3) -> (Vec3, Vec3) {
        let (a, b, q0) = self.angles(v_rel, omega);
        if q0 == 0.0 {
            return (Vec3::zeros(), Vec3::zeros());
        }
        let (sa, sb) = (a.sin(), b.sin());
        let f = q0
            * Vec3::new(
                self.cx1 * a.cos().powi(2) * b.cos().powi(2)
                    + self.cx2 * (2.0 * a).sin() * (0.5 * a).sin(),
                self.cy1 * (0.5 * b).cos() * (2.0 * b).sin() + self.cy2 * sb * sb.abs(),
                self.cz1 * (0.5 * a).cos() * (2.0 * a).sin() + self.cz2 * sa * sa.abs(),
            );
        let m = q0
            * Vec3::new(
                self.cl1 * sb * sb.abs(),
                self.cm1 * (0.5 * a).cos() * (2.0 * a).sin() + self.cm2 * sa * sa.abs(),
                self.cn1 * (0.5 * b).cos() * (2.0 * b).sin() + self.cn2 * sb * sb.abs(),
            );
        (f, m + self.r_aero.cross(&f))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hull() -> HullAero {
        let p = AirshipParams::default();
        HullAero::new(&p, &HullCoefficients::from_geometry(&p))
    }

    #[test]
    fn axial_drag_and_signs() {
        let h = hull();
        let (f, m) = h.wrench(&Vec3::new(10.0, 0.0, 0.0), &Vec3::zeros());
        // q0 = 61.25 Pa, C_X1 = −(0.025 S_H + 0.01) ⇒ ≈ −17 N, no side force or moment.
        assert!((f.x + 61.25 * (0.025 * 35f64.powf(2.0 / 3.0) + 0.01)).abs() < 1e-9);
        assert!(f.y.abs() < 1e-12 && m.norm() < 1e-9);
        // Side-slip to the right: cross-flow pushes left.
        let (f, _) = h.wrench(&Vec3::new(10.0, 2.0, 0.0), &Vec3::zeros());
        assert!(f.y < 0.0);
    }
}
