//! m multi-rotors carrying one point payload through N-link cables (dissertation §2.1.3.1,
//! eq. 2.24–2.29; eq. 2.26 reads q̂ where the text prints x̂). [`CableSystem`] with a point
//! base and one cable per vehicle; the cables couple only through the payload.

use nalgebra::DVector;
use skein_core::math::Vec3;

use super::chain::{Base, CableSystem, ChainError};
use super::slung::{spec, up_dir, CableParams, VehicleMass};

/// `m` identical vehicles on identical cables.
pub fn system(
    m: usize,
    v: &VehicleMass,
    c: &CableParams,
    payload_mass: f64,
    gravity: f64,
) -> Result<CableSystem, ChainError> {
    CableSystem::new(
        Base::Point { mass: payload_mass },
        (0..m).map(|_| spec(Vec3::zeros(), v, c)).collect(),
        gravity,
    )
}

/// Payload at `x`, at rest; cable `i` straight at `elevation` rad above the horizontal and
/// azimuth `2π i / m` (vehicles evenly spread, Fig. 2.24).
pub fn initial_state(sys: &CableSystem, x: Vec3, elevation: f64) -> DVector<f64> {
    let m = sys.cables.len();
    let dirs: Vec<Vec3> = (0..m)
        .map(|i| up_dir(elevation, std::f64::consts::TAU * i as f64 / m as f64))
        .collect();
    sys.straight_state(x, &dirs)
}
