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
