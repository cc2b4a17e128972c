//! One maths module: scalar and fixed-size nalgebra aliases plus SO(3)/S² helpers.
//!
//! Frames: the world frame is NED (x North, y East, z Down, gravity `+g e3`); body frames are
//! FRD. Rotations `R` map body to world.

pub use nalgebra;

/// Scalar type used everywhere.
pub type Real = f64;
pub type Vec3 = nalgebra::Vector3<Real>;
pub type Vec4 = nalgebra::Vector4<Real>;
pub type Mat3 = nalgebra::Matrix3<Real>;
pub type Mat4 = nalgebra::Matrix4<Real>;
pub type UnitQuat = nalgebra::UnitQuaternion<Real>;
pub type Quat = nalgebra::Quaternion<Real>;

/// Standard gravity, m/s².
pub const GRAVITY: Real = 9.80665;

/// Unit vector e3 (down in NED).
#[inline]
pub fn e3() -> Vec3 {
    Vec3::new(0.0, 0.0, 1.0)
}

/// Hat map: `hat(a) b = a × b`.
#[inline]
pub fn hat(v: &Vec3) -> Mat3 {
    Mat3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// Vee map, inverse of [`hat`] on skew-symmetric matrices.
#[inline]
pub fn vee(m: &Mat3) -> Vec3 {
    Vec3::new(m[(2, 1)], m[(0, 2)], m[(1, 0)])
}

/// SO(3) exponential (Rodrigues), accurate near zero angle.
#[must_use]
pub fn so3_exp(w: &Vec3) -> Mat3 {
    let th2 = w.norm_squared();
    let k = hat(w);
    let (a, b) = if th2 < 1e-8 {
        (1.0 - th2 / 6.0, 0.5 - th2 / 24.0)
    } else {
        let th = th2.sqrt();
        (th.sin() / th, (1.0 - th.cos()) / th2)
    };
    Mat3::identity() + k * a + k * k * b
}

/// Deviation of `R` from orthonormality, `‖RᵀR − I‖_F`.
pub fn orthonormality_error(r: &Mat3) -> Real {
    (r.transpose() * r - Mat3::identity()).norm()
}

/// Project `v` onto the tangent plane of S² at unit vector `q`: `(I − q qᵀ) v`.
#[inline]
pub fn s2_project(q: &Vec3, v: &Vec3) -> Vec3 {
    v - q * q.dot(v)
}

/// An angle wrapped to (−π, π].
pub fn wrap_pi(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let mut a = a % t;
    if a > std::f64::consts::PI {
        a -= t;
    } else if a <= -std::f64::consts::PI {
        a += t;
    }
    a
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hat_vee_roundtrip_and_cross() {
        let a = Vec3::new(0.3, -1.2, 2.0);
        let b = Vec3::new(-0.7, 0.1, 0.4);
        assert_eq!(vee(&hat(&a)), a);
        assert!((hat(&a) * b - a.cross(&b)).norm() < 1e-15);
    }

    #[test]
    fn exp_matches_nalgebra() {
        let w = Vec3::new(0.2, -0.5, 1.1);
        let r = so3_exp(&w);
        let n = nalgebra::Rotation3::new(w);
        assert!((r - n.matrix()).norm() < 1e-14);
        assert!(orthonormality_error(&r) < 1e-14);
        let small = so3_exp(&Vec3::new(1e-6, 0.0, 0.0));
        assert!(orthonormality_error(&small) < 1e-15);
    }
}
