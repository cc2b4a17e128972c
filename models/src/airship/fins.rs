//! Four X-fins with control surfaces (§2.1.4.3.4, eq. 2.55–2.58, Table 2.5, Fig. 2.18–2.20):
//! effective chord and angle from the deflection, per-fin local velocity at the effective
//! chord's quarter point, the fifth-order CL polynomial, the two-branch CD model and a linear CM.
//!
//! Fin order (eq. 3.18): TL, TR, BL, BR with roll angles φ = 315°, 45°, 225°, 135° seen from
//! the back. The fin frame is R_BF = R_x(φ) R_z(ψ_eff): the hinge lies along the span (the
//! printed R_z R_x turns X-fins about the body z axis, which is only right for φ = 0).
//! Inputs: air-relative body velocity and rate, deflections (rad). Output about the nose, body
//! frame, N and N m.

use nalgebra::{SMatrix, SVector};
use skein_core::math::{Mat3, Vec3};

use super::geometry::{hull_radius, AirshipParams, RHO_AIR};

/// Fin roll angles φ for TL, TR, BL, BR, rad.
pub const FIN_PHI_DEG: [f64; 4] = [315.0, 45.0, 225.0, 135.0];

/// |α| above which CD leaves the polar branch (eq. 2.58), rad.
const CD_BREAK: f64 = 15.0 * std::f64::consts::PI / 180.0;
/// Flat-plate drag at 90°.
const CD_90: f64 = 1.28;

#[derive(Debug, Clone, Copy)]
pub struct Fins {
    /// CL polynomial c0..c5 (eq. 2.57).
    pub cl: [f64; 6],
    phi_rot: [Mat3; 4],
    /// Leading edge of the fin root chord, on the hull axis, m.
    r_le: Vec3,
    /// Radial distance from the axis to the fin's mid-span, m.
    r_fin: f64,
    cf: f64,
    cc: f64,
    span: f64,
    cd0: f64,
    k: f64,
    cm0: f64,
    cm_a: f64,
    cd_slope: f64,
}

/// Data curve of Fig. 2.19 (before the fit): slope `slope` up to CL_max, then a cosine fall
/// to zero at 90°.
fn cl_data(a: f64, cl_max: f64, slope: f64) -> f64 {
    use std::f64::consts::FRAC_PI_2;
    let stall = cl_max / slope;
    let x = a.abs();
    let v = if x <= stall {
        slope * x
    } else {
        cl_max * (FRAC_PI_2 * (x - stall) / (FRAC_PI_2 - stall)).cos()
    };
    v.copysign(a)
}

impl Fins {
    pub fn new(p: &AirshipParams) -> Result<Self, super::AirshipError> {
        // Least-squares fit of c0..c5 on [−90°, 90°] (normal equations, fixed size).
        let mut ata = SMatrix::<f64, 6, 6>::zeros();
        let mut atb = SVector::<f64, 6>::zeros();
        let n = 361;
        for i in 0..n {
            let a = -std::f64::consts::FRAC_PI_2 + std::f64::consts::PI * i as f64 / (n - 1) as f64;
            let row = SVector::<f64, 6>::from_fn(|k, _| a.powi(k as i32));
            ata += row * row.transpose();
            atb += row * cl_data(a, p.fin_cl_max, p.fin_cl_alpha);
        }
        let c = ata
            .lu()
            .solve(&atb)
            .ok_or(super::AirshipError::SingularFinFit(p.fin_cl_max))?;
        let phi_rot = FIN_PHI_DEG.map(|d| {
            *nalgebra::Rotation3::from_axis_angle(&Vec3::x_axis(), d.to_radians()).matrix()
        });
        let chord = p.fin_chord_fixed + p.fin_chord_ctrl;
        let x_le = p.lh - chord;
        let mut f = Self {
            cl: [c[0], c[1], c[2], c[3], c[4], c[5]],
            phi_rot,
            r_le: Vec3::new(-x_le, 0.0, 0.0),
            r_fin: hull_radius(p, x_le + 0.5 * chord) + 0.5 * p.fin_span,
            cf: p.fin_chord_fixed,
            cc: p.fin_chord_ctrl,
            span: p.fin_span,
            cd0: p.fin_cd0,
            k: p.fin_k,
            cm0: p.fin_cm0,
            cm_a: p.fin_cm_alpha,
            cd_slope: 0.0,
        };
        let cl_b = f.cl_of(CD_BREAK);
        let cd_b = f.cd0 + f.k * cl_b * cl_b;
        f.cd_slope = (CD_90 - cd_b) / (std::f64::consts::FRAC_PI_2 - CD_BREAK);
        Ok(f)
    }

    /// CL(α), eq. 2.57 (α wrapped into [−90°, 90°]).
    #[inline]
    pub fn cl_of(&self, a: f64) -> f64 {
        let c = &self.cl;
        c[0] + a * (c[1] + a * (c[2] + a * (c[3] + a * (c[4] + a * c[5]))))
    }

    /// CD(α), eq. 2.58: the polar CD0 + k CL² up to 15°, then linear in |α| to flat-plate drag
    /// at 90° (Fig. 2.20).
    #[inline]
    pub fn cd_of(&self, a: f64) -> f64 {
        if a.abs() <= CD_BREAK {
            let cl = self.cl_of(a);
            self.cd0 + self.k * cl * cl
        } else {
            let cl = self.cl_of(CD_BREAK);
            self.cd0 + self.k * cl * cl + self.cd_slope * (a.abs() - CD_BREAK)
        }
    }

    /// Effective chord (m) and its angle ψ_eff (rad) for deflection ψ (cosine rule).
    #[inline]
    pub fn effective(&self, psi: f64) -> (f64, f64) {
        let c =
            (self.cf * self.cf + self.cc * self.cc + 2.0 * self.cf * self.cc * psi.cos()).sqrt();
        let a = (self.cc * psi.sin()).atan2(self.cf + self.cc * psi.cos());
        (c, a)
    }

    /// Force and moment of fin `i` about the nose, body frame (eq. 2.55–2.56).
    #[inline]
    pub fn fin_wrench(&self, i: usize, psi: f64, v_rel: &Vec3, omega: &Vec3) -> (Vec3, Vec3) {
        let (c_eff, psi_eff) = self.effective(psi);
        let (s, co) = psi_eff.sin_cos();
        let rz = Mat3::new(co, -s, 0.0, s, co, 0.0, 0.0, 0.0, 1.0);
        let r_bf = self.phi_rot[i] * rz;
        let r_ac = self.r_le + r_bf * Vec3::new(-0.25 * c_eff, 0.0, -self.r_fin);
        let v = r_bf.transpose() * (v_rel + omega.cross(&r_ac));
        let n2 = v.x * v.x + v.y * v.y;
        if n2 < 1e-12 {
            return (Vec3::zeros(), Vec3::zeros());
        }
        let n = n2.sqrt();
        let mut a = v.y.atan2(v.x);
        // Reversed flow: the plate sees the supplementary angle.
        if a > std::f64::consts::FRAC_PI_2 {
            a -= std::f64::consts::PI;
        } else if a < -std::f64::consts::FRAC_PI_2 {
            a += std::f64::consts::PI;
        }
        let q0 = 0.5 * RHO_AIR * n2;
        let area = c_eff * self.span;
        let u_d = Vec3::new(-v.x, -v.y, 0.0) / n;
        let u_l = Vec3::new(v.y, -v.x, 0.0) / n;
        let f_f = q0 * area * (self.cl_of(a) * u_l + self.cd_of(a) * u_d);
        let f = r_bf * f_f;
        let cm = self.cm0 + self.cm_a * a;
        let m = r_bf * Vec3::new(0.0, 0.0, q0 * cm * area * c_eff) + r_ac.cross(&f);
        (f, m)
    }

    /// Sum over the four fins.
    #[inline]
    pub fn wrench(&self, psi: &[f64; 4], v_rel: &Vec3, omega: &Vec3) -> (Vec3, Vec3) {
        let (mut f, mut m) = (Vec3::zeros(), Vec3::zeros());
        for (i, &d) in psi.iter().enumerate() {
            let (fi, mi) = self.fin_wrench(i, d, v_rel, omega);
            f += fi;
            m += mi;
        }
        (f, m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polynomial_fits_the_lift_curve() {
        let f = Fins::new(&AirshipParams::default()).unwrap();
        assert!(f.cl_of(0.0).abs() < 1e-6);
        // Rising through the linear range, peak near CL_max, back toward 0 at 90°.
        assert!(
            f.cl_of(0.1) > 0.25 && f.cl_of(0.1) < 0.45,
            "{}",
            f.cl_of(0.1)
        );
        let peak = (0..90)
            .map(|d| f.cl_of((d as f64).to_radians()))
            .fold(0.0, f64::max);
        assert!((peak - 1.2).abs() < 0.25, "peak {peak}");
        assert!(f.cl_of(-0.2) < 0.0);
        assert!(f.cd_of(0.0) > 0.005 && f.cd_of(1.5) > 1.0);
    }

    #[test]
    fn neutral_fins_are_symmetric_and_deflection_yaws() {
        let f = Fins::new(&AirshipParams::default()).unwrap();
        let v = Vec3::new(10.0, 0.0, 0.0);
        let (force, m) = f.wrench(&[0.0; 4], &v, &Vec3::zeros());
        assert!(force.x < 0.0 && force.y.abs() < 1e-9 && force.z.abs() < 1e-9);
        assert!(m.norm() < 1e-6, "{m}");
        // Stabilising: side-slip to the right gives a nose-right (positive) yaw moment.
        let (_, m) = f.wrench(&[0.0; 4], &Vec3::new(10.0, 1.0, 0.0), &Vec3::zeros());
        assert!(m.z > 0.0, "{m}");
    }
}
