//! A cable team as one coupled [`CableSystem`] with its initial state, built from its
//! scenario section: m vehicles on N-link cables carrying a point or rigid payload, or one
//! vehicle with a slung load (dissertation §2.1.2–2.1.3). The world integrates it; a
//! vehicle's flight software builds its own copy from its own parameters.

use nalgebra::DVector;
use skein_core::math::{Mat3, Vec3};
use skein_core::scenario::CableTeamSpec;

use super::chain::{CableSystem, ChainError};
use super::slung::{self, CableParams, VehicleMass};
use super::{coop_point, coop_rigid};

/// The team of `spec` with vehicles of mass properties `vm`, under gravity `g`; `anchor` is
/// the first vehicle's position, used when the spec gives no payload position (the payload
/// then hangs straight below it).
pub fn build(
    spec: &CableTeamSpec,
    vm: &VehicleMass,
    anchor: Vec3,
    g: f64,
) -> Result<(CableSystem, DVector<f64>), ChainError> {
    let cp = CableParams {
        links: spec.links,
        length: spec.length,
        link_mass: spec.link_mass,
    };
    let m = spec.vehicles.len();
    let x0 = spec
        .payload_position
        .map_or(anchor + Vec3::new(0.0, 0.0, spec.length), Vec3::from);
    let el = spec.elevation_deg.to_radians();
    let p = &spec.payload;
    let (mut sys, s0) = match p.inertia {
        Some(j) => {
            let j = Mat3::from_diagonal(&Vec3::from(j));
            let sys = coop_rigid::system(m, vm, &cp, p.mass, j, p.side.unwrap_or(1.0), g)?;
            let s = coop_rigid::initial_state(&sys, x0, el);
            (sys, s)
        }
        None if m == 1 => {
            let sys = slung::system(vm, &cp, p.mass, g)?;
            let s = slung::bent_state(&sys, x0, el, spec.bend_deg.to_radians());
            (sys, s)
        }
        None => {
            let sys = coop_point::system(m, vm, &cp, p.mass, g)?;
            let s = coop_point::initial_state(&sys, x0, el);
            (sys, s)
        }
    };
    // Damping is no mass term: it needs no recomputation.
    for c in &mut sys.cables {
        c.joint_damping = spec.joint_damping;
    }
    Ok((sys, s0))
}
