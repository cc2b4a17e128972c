//! One multi-rotor carrying a point payload on an N-link flexible cable (dissertation §2.1.2,
//! eq. 2.12–2.23). Configuration R³ × SO(3) × (S²)ⁿ: payload position `x_P`, vehicle attitude
//! `R_Q`, links from the payload (link 1) to the vehicle (link n). The coupled equations
//! (eq. 2.19–2.20) are [`CableSystem`] with a point base and one cable; the vehicle attitude
//! (eq. 2.21) is decoupled.

use nalgebra::DVector;
use skein_core::math::{Mat3, Vec3};

use super::chain::{put3, Base, CableSpec, CableSystem, ChainError, EndInput, BASE_SLOTS};

/// Vehicle mass properties.
#[derive(Debug, Clone, Copy)]
pub struct VehicleMass {
    /// Mass m_Q, kg.
    pub mass: f64,
    /// Inertia J_Q, body frame, kg m².
    pub inertia: Mat3,
}

/// Cable discretisation.
#[derive(Debug, Clone, Copy)]
pub struct CableParams {
    /// Number of links n.
    pub links: usize,
    /// Total length, m.
    pub length: f64,
    /// Mass per link m_i, kg.
    pub link_mass: f64,
}

pub(crate) fn spec(attach: Vec3, v: &VehicleMass, c: &CableParams) -> CableSpec {
    CableSpec {
        attach,
        links: c.links,
        link_length: c.length / c.links as f64,
        link_mass: c.link_mass,
        end_mass: v.mass,
        end_inertia: Some(v.inertia),
        joint_damping: 0.0,
    }
}

/// The single-vehicle system.
pub fn system(
    v: &VehicleMass,
    c: &CableParams,
    payload_mass: f64,
    gravity: f64,
) -> Result<CableSystem, ChainError> {
    CableSystem::new(
        Base::Point { mass: payload_mass },
        vec![spec(Vec3::zeros(), v, c)],
        gravity,
    )
}

/// Unit vector at `elevation` rad above the horizontal (NED: up is −z), azimuth `psi` rad.
pub fn up_dir(elevation: f64, psi: f64) -> Vec3 {
    Vec3::new(
        elevation.cos() * psi.cos(),
        elevation.cos() * psi.sin(),
        -elevation.sin(),
    )
}

/// Payload at `x`, at rest, the cable straight at `elevation` rad above the horizontal.
pub fn initial_state(sys: &CableSystem, x: Vec3, elevation: f64) -> DVector<f64> {
    sys.straight_state(x, &[up_dir(elevation, 0.0)])
}

/// Payload at `x`, at rest, the cable bent in its vertical plane: link j's elevation (j = 0 at
/// the payload) varies linearly along the cable, `elevation − bend/2` at the payload's end to
/// `elevation + bend/2` at the vehicle's (rad).
pub fn bent_state(sys: &CableSystem, x: Vec3, elevation: f64, bend: f64) -> DVector<f64> {
    let mut s = initial_state(sys, x, elevation);
    let n = sys.cables[0].links;
    for j in 0..n {
        let e = elevation - 0.5 * bend + bend * (j as f64 + 0.5) / n as f64;
        put3(&mut s, BASE_SLOTS + 6 * j, &up_dir(e, 0.0));
    }
    s
}

/// Open-loop inputs: every vehicle thrusts vertically, together carrying the total weight.
pub fn hover_inputs(sys: &CableSystem) -> Vec<EndInput> {
    let m = sys.cables.len() as f64;
    vec![
        EndInput {
            thrust: sys.total_mass() * sys.gravity / m,
            ..EndInput::default()
        };
        sys.cables.len()
    ]
}

/// The §2.2.3.1 system with `n` links of a 1 m, 0.05 kg cable (n = 10 is the dissertation's
/// 10 × 0.005 kg), cable 30° above the horizontal, at rest.
pub fn dissertation_single(n: usize, gravity: f64) -> (CableSystem, DVector<f64>) {
    let v = VehicleMass {
        mass: 1.2,
        inertia: Mat3::from_diagonal(&Vec3::new(1.367e-2, 1.367e-2, 2.586e-2)),
    };
    let c = CableParams {
        links: n,
        length: 1.0,
        link_mass: 0.05 / n as f64,
    };
    let sys = system(&v, &c, 0.5, gravity).expect("valid parameters");
    let s = initial_state(&sys, Vec3::zeros(), 30f64.to_radians());
    (sys, s)
}
