//! Airship geometry and mass properties (dissertation §2.1.4.1, Tables 2.1–2.4) and the
//! coefficients the hull formulas of §2.1.4.3.2 give: I1, I3, J1, J2 (double ellipsoid) and
//! Lamb's added-mass factors k1, k2, k3.
//!
//! Body frame: NED-style FRD with the origin at the nose, so every hull point has x ≤ 0.
//! Parameters the dissertation leaves out are chosen here to fit the geometry (see each doc).

use skein_core::math::{Mat3, Vec3};

/// Air density at sea level, kg/m³.
pub const RHO_AIR: f64 = 1.225;

/// Everything the model needs; `Default` is the dissertation's airship.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AirshipParams {
    /// Hull length L, m (Table 2.1).
    pub length: f64,
    /// Front and rear ellipsoid semi-major axes a1, a2, m.
    pub a1: f64,
    pub a2: f64,
    /// Common semi-minor axis (hull radius) b, m.
    pub b: f64,
    /// Hull volume for buoyancy, m³ (35, Table 2.1).
    pub volume: f64,
    /// Reference area S_H = V^(2/3), m² (10.7 in the table, computed here).
    pub s_h: f64,
    /// Gondola area S_G, m².
    pub s_g: f64,
    /// Nose to fin trailing edge l_h, m.
    pub lh: f64,
    /// Gondola below the aerodynamic centre l_Gz, m.
    pub lgz: f64,
    /// Total mass m_T, kg (43.125: ρ V + 0.25 kg heavy).
    pub mass: f64,
    /// Inertia about the body origin (the nose), kg m² (Table 2.2; Iyy 1400 only fits the
    /// nose: about the CG the hull alone gives ≈ 250). The matrix entry J_xz = +80 = −∫xz dm
    /// matches a CG aft of and below the nose (m x_cg z_cg ≈ −86).
    pub inertia: Mat3,
    /// Aero coefficients of Table 2.4.
    pub cdh0: f64,
    pub cdg0: f64,
    pub cdch: f64,
    pub cdcg: f64,
    pub mu_h: f64,
    /// CG position, m. Chosen: under the COV (level trim) and 0.4 m below the axis (gondola,
    /// motors), which gives a pendulum restoring moment ρVg·0.4 ≈ 168 N m/rad.
    pub r_cg: Vec3,
    /// Centre of volume, m: the double-ellipsoid centroid, 3/8 (a2 − a1) behind the joint.
    pub r_cov: Vec3,
    /// Aerodynamic centre, m: the maximum-diameter station x = −a1, where the I and J
    /// integrals are referenced.
    pub r_aero: Vec3,
    /// Motor positions FL, FR, BL, BR, m. Chosen on side supports outside the hull, 1.6 m
    /// ahead of and behind the CG, 0.3 m below the axis.
    pub r_motor: [Vec3; 4],
    /// Motor thrust limit (reversible propellers), N, and tilt limit, rad. Chosen: 25 N and
    /// ±135° (so the tilt servo can pick the nearer of the two equivalent solutions).
    pub thrust_max: f64,
    pub tilt_max: f64,
    /// Fin chords (fixed, control surface) and span, m: 0.4 × 1.0 fixed and 0.3 × 1.0
    /// actuated give the table's 0.4 m² and 0.3 m².
    pub fin_chord_fixed: f64,
    pub fin_chord_ctrl: f64,
    pub fin_span: f64,
    /// Control-surface deflection limit, rad (chosen ±30°).
    pub fin_max: f64,
    /// Fin aero (Table 2.4 bottom): CL_max, CD0, k; CM model CM0 + CMα α (chosen 0, −0.05).
    pub fin_cl_max: f64,
    pub fin_cd0: f64,
    pub fin_k: f64,
    pub fin_cm0: f64,
    pub fin_cm_alpha: f64,
    /// Lift-curve slope of the fin data before stall, 1/rad (chosen 3.5: a low aspect ratio
    /// fin, 2π AR/(AR+2) with AR ≈ 2.4).
    pub fin_cl_alpha: f64,
    /// Factor on Lamb's added-mass coefficients k1, k2, k3 (1: the potential-flow values).
    pub added_mass_scale: f64,
    /// Actuator time constants, s (Remark 3.2.5): motors (thrust and tilt) and fins.
    pub tau_motor: f64,
    pub tau_fin: f64,
    /// Landing-gear contact points, m (chosen: a tricycle under the gondola).
    pub gear: [Vec3; 3],
}

impl Default for AirshipParams {
    fn default() -> Self {
        let (a1, a2, b) = (4.318, 6.096, 1.397);
        let volume = 35.0;
        let x_cov = -(a1 + 0.375 * (a2 - a1));
        let zg = 1.9;
        Self {
            length: 10.414,
            a1,
            a2,
            b,
            volume,
            s_h: volume.powf(2.0 / 3.0),
            s_g: 1.0,
            lh: 8.89,
            lgz: 1.0,
            mass: RHO_AIR * volume + 0.25,
            inertia: Mat3::new(50.0, 0.0, 80.0, 0.0, 1400.0, 0.0, 80.0, 0.0, 1350.0),
            cdh0: 0.025,
            cdg0: 0.01,
            cdch: 0.5,
            cdcg: 1.0,
            mu_h: 1.1,
            r_cg: Vec3::new(x_cov, 0.0, 0.4),
            r_cov: Vec3::new(x_cov, 0.0, 0.0),
            r_aero: Vec3::new(-a1, 0.0, 0.0),
            r_motor: [
                Vec3::new(x_cov + 1.6, -1.8, 0.3),
                Vec3::new(x_cov + 1.6, 1.8, 0.3),
                Vec3::new(x_cov - 1.6, -1.8, 0.3),
                Vec3::new(x_cov - 1.6, 1.8, 0.3),
            ],
            thrust_max: 25.0,
            tilt_max: 0.75 * std::f64::consts::PI,
            fin_chord_fixed: 0.4,
            fin_chord_ctrl: 0.3,
            fin_span: 1.0,
            fin_max: 30f64.to_radians(),
            fin_cl_max: 1.2,
            fin_cd0: 0.006,
            fin_k: 0.01,
            fin_cm0: 0.0,
            fin_cm_alpha: -0.05,
            fin_cl_alpha: 3.5,
            added_mass_scale: 1.0,
            tau_motor: 0.2,
            tau_fin: 1.0,
            gear: [
                Vec3::new(x_cov + 1.0, 0.0, zg),
                Vec3::new(x_cov - 1.0, -0.8, zg),
                Vec3::new(x_cov - 1.0, 0.8, zg),
            ],
        }
    }
}

impl AirshipParams {
    /// The dissertation's airship with a scenario's changes. The hull shape stays; a new
    /// volume moves the buoyancy and the reference area S_H = V^(2/3) with it.
    pub fn from_spec(spec: &skein_core::scenario_airship::AirshipModelSpec) -> Self {
        let mut p = Self::default();
        if let Some(m) = spec.mass {
            p.mass = m;
        }
        if let Some(v) = spec.volume {
            p.volume = v;
            p.s_h = v.powf(2.0 / 3.0);
        }
        if let Some(k) = spec.inertia_scale {
            p.inertia *= k;
        }
        if let Some(t) = spec.thrust_max {
            p.thrust_max = t;
        }
        if let Some(t) = spec.tau_motor {
            p.tau_motor = t;
        }
        if let Some(t) = spec.tau_fin {
            p.tau_fin = t;
        }
        if let Some(c) = spec.cdh0 {
            p.cdh0 = c;
        }
        if let Some(k) = spec.added_mass_scale {
            p.added_mass_scale = k;
        }
        if let Some(k) = spec.fin_lift_scale {
            p.fin_cl_alpha *= k;
        }
        p
    }
}

impl AirshipParams {
    /// The airship carrying a rigid guest of `mass` (kg) and inertia `j_cg` (about its own CG,
    /// body axes) with its CG at `r` (body frame, from the nose), plus `drag_area` m² of
    /// gondola-like drag: mass and the CG become the combined body's, the inertia about the
    /// nose gains the guest's by the parallel-axis theorem (buoyancy is the hull's alone).
    pub fn with_guest(mut self, mass: f64, j_cg: &Mat3, r: &Vec3, drag_area: f64) -> Self {
        let m0 = self.mass;
        self.mass = m0 + mass;
        self.r_cg = (self.r_cg * m0 + r * mass) / self.mass;
        self.inertia += j_cg + (Mat3::identity() * r.norm_squared() - r * r.transpose()) * mass;
        self.s_g += drag_area;
        self
    }
}

/// Derived non-dimensional coefficients (Table 2.4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HullCoefficients {
    pub i1: f64,
    pub i3: f64,
    pub j1: f64,
    pub j2: f64,
    pub k1: f64,
    pub k2: f64,
    pub k3: f64,
}

impl HullCoefficients {
    /// The §2.1.4.3.2 formulas, with f = (l_h − a1)/a2 and the eccentricity of the
    /// equivalent ellipsoid of semi-axes ((a1 + a2)/2, b).
    pub fn from_geometry(p: &AirshipParams) -> Self {
        use std::f64::consts::PI;
        let (a1, a2, b, sh, lh) = (p.a1, p.a2, p.b, p.s_h, p.lh);
        let f = (lh - a1) / a2;
        let i1 = PI * b * b / sh * (1.0 - f * f);
        let i3 = -2.0 * PI * b * b / (3.0 * sh * lh) * (a1 + a2 * f.powi(3));
        let j1 = b / sh * (PI * a1 / 2.0 + a2 * f.asin() + a2 * (1.0 - f * f).sqrt());
        let j2 =
            2.0 * b / (3.0 * sh * lh) * (a2 * a2 - a1 * a1 - a2 * a2 * (1.0 - f * f).powf(1.5));
        let a = 0.5 * (a1 + a2);
        let e = (1.0 - b * b / (a * a)).sqrt();
        let lg = ((1.0 + e) / (1.0 - e)).ln();
        let gamma = 2.0 * (1.0 - e * e) / e.powi(3) * (0.5 * lg - e);
        let upsilon = 1.0 / (e * e) - (1.0 - e * e) / (2.0 * e.powi(3)) * lg;
        let k1 = gamma / (2.0 - gamma);
        let k2 = upsilon / (2.0 - upsilon);
        let e2 = e * e;
        let d = upsilon - gamma;
        let k3 = e2 * e2 * d / ((2.0 - e2) * (2.0 * e2 - (2.0 - e2) * d));
        let s = p.added_mass_scale;
        let (k1, k2, k3) = (k1 * s, k2 * s, k3 * s);
        Self {
            i1,
            i3,
            j1,
            j2,
            k1,
            k2,
            k3,
        }
    }

    /// `(name, value)` pairs in Table 2.4 order.
    pub fn named(&self) -> [(&'static str, f64); 7] {
        [
            ("i1", self.i1),
            ("i3", self.i3),
            ("j1", self.j1),
            ("j2", self.j2),
            ("k1", self.k1),
            ("k2", self.k2),
            ("k3", self.k3),
        ]
    }
}

/// Hull radius at distance `x_from_nose` (≥ 0) behind the nose, m.
pub fn hull_radius(p: &AirshipParams, x_from_nose: f64) -> f64 {
    let s = x_from_nose - p.a1;
    let a = if s < 0.0 { p.a1 } else { p.a2 };
    p.b * (1.0 - (s / a).powi(2)).max(0.0).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn heavy_by_quarter_kilo() {
        let p = AirshipParams::default();
        assert!((p.mass - RHO_AIR * p.volume - 0.25).abs() < 1e-12);
        assert!((p.mass - 43.125).abs() < 1e-9);
        assert!((p.s_h - 10.7).abs() < 0.01);
    }
}
