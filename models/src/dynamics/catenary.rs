//! Analytical catenary (dissertation §2.1.1.1, eq. 2.6–2.11): the shape, end tensions and the
//! tension along an inelastic cable of weight `w0` N/m hanging in a vertical plane.
//!
//! Plane coordinates: `h` horizontal from end 1 along `dir`, `y` up (= −z in NED). The curve is
//! `y = y0 + a cosh((h − x0)/a)` (eq. 2.6) with length eq. 2.7 and tension
//! `T = w0 a cosh((h − x0)/a)`, horizontal tension `H = w0 a`.
//!
//! Between two points, the guess-x̂0 / update-â iteration of the dissertation is carried out
//! on the equivalent single monotone equation `sinh ξ / ξ = √(s² − Δy²)/Δh`, `ξ = Δh/(2a)`,
//! solved by safeguarded Newton; x0 then follows in closed form. From end slopes or an end
//! force, eq. 2.8–2.11 give `a` directly.

use skein_core::math::{e3, Vec3};

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CatenaryError {
    #[error("cable length {length} m cannot span the {chord} m between the end points")]
    TooShort { length: f64, chord: f64 },
    #[error("near-vertical catenary ({0}): the horizontal span or tension is ~0, so the curve degenerates to a vertical line")]
    NearVertical(&'static str),
    #[error("invalid input: {0}")]
    Invalid(&'static str),
    #[error("catenary solve did not converge")]
    NoConvergence,
}

/// A solved catenary.
#[derive(Debug, Clone)]
pub struct Catenary {
    /// Curvature parameter `a`, m.
    pub a: f64,
    /// Lowest-point abscissa `x0` (plane coordinates), m.
    pub x0: f64,
    /// Offset `y0` such that `y = y0 + a cosh((h − x0)/a)`, m.
    pub y0: f64,
    /// Weight per unit length, N/m.
    pub w0: f64,
    /// Total length `s`, m.
    pub length: f64,
    /// Horizontal span Δh to end 2, m.
    pub span: f64,
    /// End 1, world.
    pub p1: Vec3,
    /// Horizontal unit vector of the plane, world.
    pub dir: Vec3,
}

fn asinh(x: f64) -> f64 {
    x.asinh()
}

impl Catenary {
    /// Solves between two end points `p1`, `p2` (world NED, m) for length `length` m and
    /// weight `w0` N/m.
    pub fn between(p1: Vec3, p2: Vec3, length: f64, w0: f64) -> Result<Self, CatenaryError> {
        if !(length > 0.0 && w0 > 0.0 && p1.iter().chain(p2.iter()).all(|v| v.is_finite())) {
            return Err(CatenaryError::Invalid(
                "length and w0 must be > 0, points finite",
            ));
        }
        let d = p2 - p1;
        let hvec = Vec3::new(d.x, d.y, 0.0);
        let span = hvec.norm();
        let dy = -d.z;
        let chord = d.norm();
        if length <= chord * (1.0 + 1e-12) {
            return Err(CatenaryError::TooShort { length, chord });
        }
        if span < 1e-9 * length {
            return Err(CatenaryError::NearVertical("end points on one vertical"));
        }
        let dir = hvec / span;
        let rho = (length * length - dy * dy).sqrt() / span;
        // ln(sinh ξ / ξ) = ln ρ; monotone increasing in ξ > 0.
        let target = rho.ln();
        let f = |xi: f64| -> f64 {
            if xi < 1e-4 {
                xi * xi / 6.0
            } else if xi > 30.0 {
                xi - (2.0 * xi).ln()
            } else {
                (xi.sinh() / xi).ln()
            }
        };
        let df = |xi: f64| -> f64 {
            if xi < 1e-4 {
                xi / 3.0
            } else {
                1.0 / xi.tanh() - 1.0 / xi
            }
        };
        let (mut lo, mut hi) = (0.0f64, 1.0f64);
        while f(hi) < target {
            hi *= 2.0;
            if hi > 700.0 {
                return Err(CatenaryError::NearVertical("slack too large for the span"));
            }
        }
        let mut xi = if rho < 3.0 {
            (6.0 * (rho - 1.0)).sqrt().clamp(lo, hi)
        } else {
            0.5 * (lo + hi)
        };
        let mut ok = false;
        for _ in 0..200 {
            let r = f(xi) - target;
            if r.abs() <= 1e-15 * target.max(1e-300) {
                ok = true;
                break;
            }
            if r > 0.0 {
                hi = xi;
            } else {
                lo = xi;
            }
            let step = xi - r / df(xi).max(1e-300);
            xi = if step > lo && step < hi {
                step
            } else {
                0.5 * (lo + hi)
            };
            if hi - lo < 1e-15 * hi {
                ok = true;
                break;
            }
        }
        if !ok || !xi.is_finite() || xi <= 0.0 {
            return Err(CatenaryError::NoConvergence);
        }
        let a = span / (2.0 * xi);
        let x0 = 0.5 * span - a * asinh(dy / (2.0 * a * xi.sinh()));
        let y0 = -a * (x0 / a).cosh();
        Ok(Self {
            a,
            x0,
            y0,
            w0,
            length,
            span,
            p1,
            dir,
        })
    }

    /// From the end-point slopes `theta1`, `theta2` (rad, from the horizontal, up positive,
    /// measured along `dir`) and the length (eq. 2.8–2.11).
    pub fn from_end_slopes(
        p1: Vec3,
        dir: Vec3,
        theta1: f64,
        theta2: f64,
        length: f64,
        w0: f64,
    ) -> Result<Self, CatenaryError> {
        let lim = std::f64::consts::FRAC_PI_2 - 1e-9;
        if theta1.abs() >= lim || theta2.abs() >= lim {
            return Err(CatenaryError::NearVertical("end slope is vertical"));
        }
        if !(length > 0.0 && w0 > 0.0) {
            return Err(CatenaryError::Invalid("length and w0 must be > 0"));
        }
        let hdir = Vec3::new(dir.x, dir.y, 0.0);
        if hdir.norm() < 1e-12 {
            return Err(CatenaryError::Invalid("dir must have a horizontal part"));
        }
        let (t1, t2) = (theta1.tan(), theta2.tan());
        if t2 <= t1 {
            return Err(CatenaryError::Invalid(
                "need theta2 > theta1 for a hanging cable",
            ));
        }
        // eq. 2.11 with Δx_i/a = asinh(tan θ_i) (eq. 2.10): s = a (tan θ2 − tan θ1).
        let a = length / (t2 - t1);
        let x0 = -a * asinh(t1);
        let y0 = -a * (x0 / a).cosh();
        let span = x0 + a * asinh(t2);
        Ok(Self {
            a,
            x0,
            y0,
            w0,
            length,
            span,
            p1,
            dir: hdir.normalize(),
        })
    }

    /// From the force `f` (world, N) the cable exerts on its support at end 1, the length and
    /// the weight per length.
    pub fn from_end_force(p1: Vec3, f: Vec3, length: f64, w0: f64) -> Result<Self, CatenaryError> {
        let hf = Vec3::new(f.x, f.y, 0.0);
        let big_h = hf.norm();
        if big_h < 1e-9 * f.norm().max(1e-300) || big_h == 0.0 {
            return Err(CatenaryError::NearVertical(
                "end force has no horizontal part",
            ));
        }
        if w0.is_nan() || w0 <= 0.0 {
            return Err(CatenaryError::Invalid("w0 must be > 0"));
        }
        let a = big_h / w0;
        let t1 = -f.z / big_h;
        let t2 = t1 + length / a;
        Self::from_end_slopes(p1, hf, t1.atan(), t2.atan(), length, w0)
    }

    /// Where the far end of a cable of `length` m and `w0` N/m sits relative to end 1 when
    /// it pulls end 1 with force `f` (world, N): the catenary end condition of §4.1.2.3 (the
    /// carrier's place for a desired tension at the payload). A force with no horizontal part
    /// leaves the cable straight along it.
    ///
    /// In closed form (eq. 2.8–2.11 at the far end): with `H = |f_h|`, the cable's weight
    /// `W = w0 L`, `t1 = −f_z/H` and `t2 = (W − f_z)/H` the end slopes, the horizontal offset
    /// is `f_h/w0 (asinh t2 − asinh t1)` and the rise `(‖f − W e3‖ − ‖f‖)/w0`: the tensions at
    /// the two ends differ by the weight per length times the height between them.
    pub fn far_end_offset(f: Vec3, length: f64, w0: f64) -> Vec3 {
        match Self::closed_form(f, length, w0) {
            Some(off) => off,
            None if f.norm() > 0.0 => f.normalize() * length,
            None => -e3() * length,
        }
    }

    /// The derivative of [`Self::far_end_offset`] along `df` (the rate of the offset for a
    /// force changing at `df`), analytic; near a vertical force, a central difference.
    pub fn far_end_offset_rate(f: Vec3, df: Vec3, length: f64, w0: f64) -> Vec3 {
        if let Some(d) = Self::closed_form_rate(f, df, length, w0) {
            return d;
        }
        let m = df.norm();
        if m == 0.0 {
            return Vec3::zeros();
        }
        let h = 1e-6 * f.norm().max(1e-300);
        let e = df * (h / m);
        (Self::far_end_offset(f + e, length, w0) - Self::far_end_offset(f - e, length, w0))
            * (m / (2.0 * h))
    }

    /// `H` and the end slopes, when the force has a horizontal part and the weight is valid.
    fn slopes(f: &Vec3, length: f64, w0: f64) -> Option<(f64, f64, f64)> {
        let big_h = f.x.hypot(f.y);
        if big_h < 1e-9 * f.norm() || big_h == 0.0 || w0.is_nan() || w0 <= 0.0 || length <= 0.0 {
            return None;
        }
        Some((big_h, -f.z / big_h, (w0 * length - f.z) / big_h))
    }

    fn closed_form(f: Vec3, length: f64, w0: f64) -> Option<Vec3> {
        let (_, t1, t2) = Self::slopes(&f, length, w0)?;
        let span = asinh(t2) - asinh(t1);
        let rise = ((f - e3() * (w0 * length)).norm() - f.norm()) / w0;
        Some(Vec3::new(f.x * span / w0, f.y * span / w0, -rise))
    }

    fn closed_form_rate(f: Vec3, df: Vec3, length: f64, w0: f64) -> Option<Vec3> {
        let (big_h, t1, t2) = Self::slopes(&f, length, w0)?;
        let fw = f - e3() * (w0 * length);
        let span = asinh(t2) - asinh(t1);
        let dh = (f.x * df.x + f.y * df.y) / big_h;
        let h2 = big_h * big_h;
        let dt1 = (-df.z * big_h + f.z * dh) / h2;
        let dt2 = (-df.z * big_h - (w0 * length - f.z) * dh) / h2;
        let dspan = dt2 / (1.0 + t2 * t2).sqrt() - dt1 / (1.0 + t1 * t1).sqrt();
        let drise = (fw.dot(&df) / fw.norm() - f.dot(&df) / f.norm()) / w0;
        Some(Vec3::new(
            (df.x * span + f.x * dspan) / w0,
            (df.y * span + f.y * dspan) / w0,
            -drise,
        ))
    }

    /// Height `y` at horizontal coordinate `h`.
    pub fn height(&self, h: f64) -> f64 {
        self.y0 + self.a * ((h - self.x0) / self.a).cosh()
    }

    /// Horizontal coordinate at arc length `s` from end 1.
    pub fn h_at_arc(&self, s: f64) -> f64 {
        self.x0 + self.a * asinh(s / self.a + (-self.x0 / self.a).sinh())
    }

    /// World point at arc length `s` from end 1.
    pub fn point_at_arc(&self, s: f64) -> Vec3 {
        let h = self.h_at_arc(s);
        self.p1 + self.dir * h - e3() * self.height(h)
    }

    /// Tension magnitude at arc length `s`, N.
    pub fn tension_at_arc(&self, s: f64) -> f64 {
        let h = self.h_at_arc(s);
        self.w0 * self.a * ((h - self.x0) / self.a).cosh()
    }

    /// Horizontal tension `H = w0 a`, N.
    pub fn horizontal_tension(&self) -> f64 {
        self.w0 * self.a
    }

    /// Tension magnitudes at end 1 and end 2, N.
    pub fn end_tensions(&self) -> (f64, f64) {
        (self.tension_at_arc(0.0), self.tension_at_arc(self.length))
    }

    /// Force the cable exerts on the support at end 1 (world, N).
    pub fn end1_force(&self) -> Vec3 {
        let slope = (-self.x0 / self.a).sinh();
        (self.dir - e3() * slope) * self.horizontal_tension()
    }

    /// `samples` points along the cable with their tension: (point, tension N).
    pub fn shape(&self, samples: usize) -> Vec<(Vec3, f64)> {
        let n = samples.max(2);
        (0..n)
            .map(|i| {
                let s = self.length * i as f64 / (n - 1) as f64;
                (self.point_at_arc(s), self.tension_at_arc(s))
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn symmetric_case_matches_closed_form() {
        let c = Catenary::between(Vec3::zeros(), Vec3::new(1.0, 0.0, 0.0), 1.5, 1.0).unwrap();
        // s = 2a sinh(d/2a)
        assert!((2.0 * c.a * (0.5 / c.a).sinh() - 1.5).abs() < 1e-12);
        assert!((c.x0 - 0.5).abs() < 1e-12);
        let end = c.point_at_arc(1.5);
        assert!((end - Vec3::new(1.0, 0.0, 0.0)).norm() < 1e-9, "{end}");
        let (t1, t2) = c.end_tensions();
        assert!((t1 - t2).abs() < 1e-9);
        // Vertical force balance: the two end forces carry the weight.
        let v = c.end1_force().z;
        assert!((2.0 * v - 1.5).abs() < 1e-9, "{v}");
    }

    #[test]
    fn uneven_ends_and_slope_roundtrip() {
        let p2 = Vec3::new(1.2, 0.5, -0.7);
        let c = Catenary::between(Vec3::zeros(), p2, 2.0, 0.3).unwrap();
        assert!((c.point_at_arc(2.0) - p2).norm() < 1e-9);
        let c2 = Catenary::from_end_force(Vec3::zeros(), c.end1_force(), 2.0, 0.3).unwrap();
        assert!((c2.a - c.a).abs() < 1e-9 * c.a);
        assert!((c2.point_at_arc(2.0) - p2).norm() < 1e-8);
    }

    /// The closed-form far end equals the catenary's own point at the far end, and its
    /// analytic rate a central difference of it.
    #[test]
    fn far_end_closed_form_and_rate() {
        let (l, w0) = (2.0, 0.04 * 9.81 / 0.4);
        for f in [
            Vec3::new(1.5, -0.7, -9.0),
            Vec3::new(-0.2, 0.1, -3.0),
            Vec3::new(4.0, 3.0, -1.0),
            Vec3::new(2.0, 0.0, 0.5),
        ] {
            let c = Catenary::from_end_force(Vec3::zeros(), f, l, w0).unwrap();
            let off = Catenary::far_end_offset(f, l, w0);
            assert!((off - c.point_at_arc(l)).norm() < 1e-12 * l, "{f}: {off}");
            let df = Vec3::new(0.3, -0.5, 0.8);
            let d = Catenary::far_end_offset_rate(f, df, l, w0);
            let h = 1e-5;
            let fd = (Catenary::far_end_offset(f + df * h, l, w0)
                - Catenary::far_end_offset(f - df * h, l, w0))
                / (2.0 * h);
            assert!(
                (d - fd).norm() < 1e-7 * (1.0 + fd.norm()),
                "{f}: {d} vs {fd}"
            );
        }
        // A vertical force: the straight cable, and a finite rate.
        let up = Vec3::new(0.0, 0.0, -5.0);
        let o = Catenary::far_end_offset(up, l, w0);
        let d = Catenary::far_end_offset_rate(up, Vec3::x(), l, w0);
        assert!((o - Vec3::new(0.0, 0.0, -l)).norm() < 1e-12);
        assert!(d.iter().all(|x| x.is_finite()));
    }

    #[test]
    fn errors_not_nans() {
        let p2 = Vec3::new(1.0, 0.0, 0.0);
        assert!(matches!(
            Catenary::between(Vec3::zeros(), p2, 0.9, 1.0),
            Err(CatenaryError::TooShort { .. })
        ));
        assert!(matches!(
            Catenary::between(Vec3::zeros(), Vec3::new(0.0, 0.0, -1.0), 2.0, 1.0),
            Err(CatenaryError::NearVertical(_))
        ));
        assert!(matches!(
            Catenary::between(Vec3::zeros(), Vec3::new(1e-6, 0.0, 0.0), 5000.0, 1.0),
            Err(CatenaryError::NearVertical(_))
        ));
        assert!(
            Catenary::from_end_force(Vec3::zeros(), Vec3::new(0.0, 0.0, -1.0), 1.0, 1.0).is_err()
        );
        assert!(Catenary::from_end_slopes(
            Vec3::zeros(),
            Vec3::x(),
            0.0,
            std::f64::consts::FRAC_PI_2,
            1.0,
            1.0
        )
        .is_err());
    }
}
