//! m multi-rotors carrying a rigid-body payload through N-link cables attached at body points
//! (dissertation §2.1.3.2, eq. 2.30–2.36): configuration R³ × SO(3) × (SO(3) × (S²)ⁿ)^m.
//! The payload is a square plate with the cables at its corners (SPEC §3).

use nalgebra::DVector;
use skein_core::math::{Mat3, Vec3};

use super::chain::{Base, CableSystem, ChainError};
use super::slung::{spec, up_dir, CableParams, VehicleMass};

/// Corner `i` of a square plate of side `side` m (body frame), `m` corners in azimuth order.
pub fn corners(m: usize, side: f64) -> Vec<Vec3> {
    let r = side / std::f64::consts::SQRT_2;
    (0..m)
        .map(|i| {
            let psi = std::f64::consts::FRAC_PI_4 + std::f64::consts::TAU * i as f64 / m as f64;
            Vec3::new(r * psi.cos(), r * psi.sin(), 0.0)
        })
        .collect()
}

/// `m` vehicles on a plate of side `side` m, mass `mass` kg, inertia `inertia` kg m².
pub fn system(
    m: usize,
    v: &VehicleMass,
    c: &CableParams,
    mass: f64,
    inertia: Mat3,
    side: f64,
    gravity: f64,
) -> Result<CableSystem, ChainError> {
    CableSystem::new(
        Base::Rigid { mass, inertia },
        corners(m, side)
            .into_iter()
            .map(|r| spec(r, v, c))
            .collect(),
        gravity,
    )
}

/// Plate at `x`, level and at rest; each cable straight outwards through its corner at
/// `elevation` rad above the horizontal.
pub fn initial_state(sys: &CableSystem, x: Vec3, elevation: f64) -> DVector<f64> {
    let dirs: Vec<Vec3> = sys
        .cables
        .iter()
        .map(|c| up_dir(elevation, c.attach.y.atan2(c.attach.x)))
        .collect();
    sys.straight_state(x, &dirs)
}

/// The dissertation's Table 4.1 system: 4 vehicles (m_Q 1.2 kg), 5-link cables of 2 m and
/// 0.2 kg, a 1 m × 1 m plate of 1 kg with J_P = diag(8.35, 8.35, 16.67)e-2 kg m², cables 60°
/// above the horizontal, at rest (the benchmark case of SPEC §8).
pub fn table_4_1(gravity: f64) -> (CableSystem, DVector<f64>) {
    let v = VehicleMass {
        mass: 1.2,
        inertia: Mat3::from_diagonal(&Vec3::new(1.367e-2, 1.367e-2, 2.586e-2)),
    };
    let c = CableParams {
        links: 5,
        length: 2.0,
        link_mass: 0.2 / 5.0,
    };
    let j = Mat3::from_diagonal(&Vec3::new(8.35e-2, 8.35e-2, 16.67e-2));
    let sys = system(4, &v, &c, 1.0, j, 1.0, gravity).expect("valid parameters");
    let s = initial_state(&sys, Vec3::zeros(), 60f64.to_radians());
    (sys, s)
}
