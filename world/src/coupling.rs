//! Couplings between bodies. A dock is a weld with an active flag (MuJoCo's `eq_active`):
//! while active, the guest body rides on the host with its CG at `r` in the host's body frame,
//! with the host's attitude and rate, and its own assembly does not integrate it. The host's
//! assembly carries the guest's mass while it is welded ([`crate::assembly::Assembly::carry`]).

use skein_core::math::Vec3;

use crate::bodies::{Bodies, BodyId};

/// Frontal area a docked F450 adds to its host's gondola drag, m²: 0.45 m across the rotors
/// by about 0.2 m of frame, motors and props (chosen).
pub const GUEST_DRAG_AREA: f64 = 0.09;

/// A weld between two bodies (agents' bodies: agent `i` flies body `i`).
#[derive(Debug, Clone, Copy)]
pub struct Weld {
    pub guest: usize,
    pub host: usize,
    /// The guest's CG in the host's body frame, m.
    pub r: Vec3,
    pub active: bool,
}

/// The shipped name of a weld between an airship and its guest.
pub type Dock = Weld;

impl Weld {
    /// Put the guest where the weld holds it: the host's pose, and at the attachment point
    /// the host's velocity.
    pub fn hold(&self, bodies: &mut Bodies) {
        let h = bodies.view(BodyId(self.host));
        let pos = h.pos + h.q * self.r;
        let vel = h.vel + h.q * h.omega.cross(&self.r);
        bodies.set(BodyId(self.guest), pos, vel, *h.q.quaternion(), h.omega);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bodies::{BodyKind, Roles};
    use skein_core::math::{Quat, UnitQuat};

    /// A guest welded below a turning, translating host moves with the host's velocity at the
    /// attachment point: v + ω × r, rotated into NED.
    #[test]
    fn a_weld_carries_the_guest_rigidly() {
        let mut b = Bodies::default();
        let host = b.add(BodyKind::Airship, Roles::AIRSHIP, "ship".into(), Some(0));
        let guest = b.add(BodyKind::Multirotor, Roles::ROTORS, "uav".into(), Some(1));
        let q = UnitQuat::from_euler_angles(0.1, -0.2, 0.3);
        let (v, w) = (Vec3::new(3.0, -1.0, 0.5), Vec3::new(0.2, -0.2, 0.2));
        b.set(host, Vec3::new(10.0, 0.0, -50.0), v, *q.quaternion(), w);
        let r = Vec3::new(2.0, 0.0, 1.5);
        let weld = Weld {
            guest: guest.0,
            host: host.0,
            r,
            active: true,
        };
        weld.hold(&mut b);
        let g = b.view(guest);
        assert!((g.pos - (Vec3::new(10.0, 0.0, -50.0) + q * r)).norm() < 1e-12);
        assert!((g.vel - (v + q * w.cross(&r))).norm() < 1e-12);
        assert_eq!(*g.q.quaternion(), *q.quaternion());
        assert_eq!(g.omega, w);
        let _ = Quat::identity();
    }
}
