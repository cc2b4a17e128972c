//! A cable team built from a cable scenario: m vehicles on N-link cables carrying a point or
//! rigid payload, or one vehicle with a slung load (dissertation §2.1.2–2.1.3), as one coupled
//! [`CableSystem`] with its initial state. The world integrates it; a vehicle's flight
//! software may build its own copy from its own parameters.

use nalgebra::DVector;
use skein_core::math::{Mat3, Vec3, GRAVITY};
use skein_core::scenario_cable::{CableModel, CableScenario};

use super::chain::{CableSystem, ChainError};
use super::slung::{self, CableParams, VehicleMass};
use super::{coop_point, coop_rigid};

fn arr(a: [f64; 3]) -> Vec3 {
    Vec3::new(a[0], a[1], a[2])
}

/// Build a dynamic cable scenario's coupled system and its initial state (panics on the
/// catenary, which has no dynamics).
pub fn build(scn: &CableScenario) -> Result<(CableSystem, DVector<f64>), ChainError> {
    let r = &scn.raw;
    let g = r.gravity.unwrap_or(GRAVITY);
    let v = r.vehicles.as_ref().expect("validated");
    let c = r.cable.as_ref().expect("validated");
    let p = r.payload.as_ref().expect("validated");
    let init = r.initial.as_ref().expect("validated");
    let vm = VehicleMass {
        mass: v.mass,
        inertia: Mat3::from_diagonal(&arr(v.inertia)),
    };
    let cp = CableParams {
        links: c.links,
        length: c.length,
        link_mass: c.link_mass,
    };
    let x0 = arr(init.payload_position);
    let el = init.elevation_deg.to_radians();
    Ok(match scn.model {
        CableModel::Slung => {
            let sys = slung::system(&vm, &cp, p.mass, g)?;
            let s = slung::initial_state(&sys, x0, el);
            (sys, s)
        }
        CableModel::CoopPoint => {
            let sys = coop_point::system(v.count, &vm, &cp, p.mass, g)?;
            let s = coop_point::initial_state(&sys, x0, el);
            (sys, s)
        }
        CableModel::CoopRigid => {
            let j = Mat3::from_diagonal(&arr(p.inertia.expect("validated")));
            let sys = coop_rigid::system(v.count, &vm, &cp, p.mass, j, p.side.unwrap_or(1.0), g)?;
            let s = coop_rigid::initial_state(&sys, x0, el);
            (sys, s)
        }
        CableModel::Catenary => unreachable!(),
    })
}
