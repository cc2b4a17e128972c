//! The body table: one pose/twist row per rigid body of the world (every vehicle, every
//! payload), addressed by a [`BodyId`]. Assemblies write the rows of the bodies they own after
//! each step; sensing, metrics and the viewer read them. Rows are columns (structure of
//! arrays), so a later vectorised stepper can run over a column at a time.
//!
//! A row is the body's reference point in NED (the CG of a multi-rotor or payload, the nose of
//! the airship), its inertial velocity, its attitude (body FRD to NED) and its body rate. The
//! integration coordinates behind a row (a cable's links, the airship's air-relative velocity,
//! rotor speeds) belong to the assembly that owns the body, as MuJoCo keeps `qpos` apart from
//! the bodies' `xpos`/`xquat`.

use skein_core::math::{Quat, UnitQuat, Vec3};

/// A body's handle: its row. Agent `i` flies body `i`; payloads follow the agents.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct BodyId(pub usize);

/// What a body is, physically.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BodyKind {
    Multirotor,
    Airship,
    Payload,
}

/// What a body does in the run: which streams, columns and plots it has. A set of flags.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Roles(u8);

impl Roles {
    /// Flies a formation slot: judged by the formation metrics, drawn with its slot.
    pub const FORMATION: Roles = Roles(1);
    /// Has rotors (rotor speeds to record).
    pub const ROTORS: Roles = Roles(1 << 1);
    /// Is the airship (its mission metrics, hull, fins and thrusters).
    pub const AIRSHIP: Roles = Roles(1 << 2);
    /// Hangs a cable of a team (its cable, swing and tension streams).
    pub const CABLE: Roles = Roles(1 << 3);
    /// Is a suspended payload.
    pub const PAYLOAD: Roles = Roles(1 << 4);
    /// Starts docked on a host.
    pub const GUEST: Roles = Roles(1 << 5);
    /// Flies a suspended-payload law (a carrier, the LQ game): follows the payload's path.
    pub const PAYLOAD_LAW: Roles = Roles(1 << 6);

    pub const fn empty() -> Self {
        Roles(0)
    }
    /// Every flag of `r` is set.
    pub const fn has(self, r: Roles) -> bool {
        self.0 & r.0 == r.0
    }
    pub const fn with(self, r: Roles) -> Self {
        Roles(self.0 | r.0)
    }
}

impl std::ops::BitOr for Roles {
    type Output = Roles;
    fn bitor(self, r: Roles) -> Roles {
        self.with(r)
    }
}

/// One body's row, by value.
#[derive(Debug, Clone, Copy)]
pub struct BodyView {
    pub pos: Vec3,
    pub vel: Vec3,
    pub q: UnitQuat,
    pub omega: Vec3,
}

/// The table: every row's columns, and each body's kind, roles, name and agent.
#[derive(Debug, Clone, Default)]
pub struct Bodies {
    pub pos: Vec<Vec3>,
    pub vel: Vec<Vec3>,
    /// Attitude as (w, i, j, k), kept unit by the assembly that writes it.
    pub quat: Vec<Quat>,
    pub omega: Vec<Vec3>,
    kind: Vec<BodyKind>,
    roles: Vec<Roles>,
    names: Vec<String>,
    agent: Vec<Option<usize>>,
}

impl Bodies {
    /// Add a body at rest at `pos`, level; returns its handle.
    pub fn add(
        &mut self,
        kind: BodyKind,
        roles: Roles,
        name: String,
        agent: Option<usize>,
    ) -> BodyId {
        let id = BodyId(self.pos.len());
        self.pos.push(Vec3::zeros());
        self.vel.push(Vec3::zeros());
        self.quat.push(Quat::identity());
        self.omega.push(Vec3::zeros());
        self.kind.push(kind);
        self.roles.push(roles);
        self.names.push(name);
        self.agent.push(agent);
        id
    }

    pub fn len(&self) -> usize {
        self.pos.len()
    }
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }
    pub fn ids(&self) -> impl Iterator<Item = BodyId> {
        (0..self.len()).map(BodyId)
    }

    /// Body `b`'s row.
    #[inline]
    pub fn view(&self, b: BodyId) -> BodyView {
        BodyView {
            pos: self.pos[b.0],
            vel: self.vel[b.0],
            q: UnitQuat::new_unchecked(self.quat[b.0]),
            omega: self.omega[b.0],
        }
    }

    /// Write body `b`'s row.
    #[inline]
    pub fn set(&mut self, b: BodyId, pos: Vec3, vel: Vec3, quat: Quat, omega: Vec3) {
        self.pos[b.0] = pos;
        self.vel[b.0] = vel;
        self.quat[b.0] = quat;
        self.omega[b.0] = omega;
    }

    /// Hold body `b` still where it is (its physics diverged).
    pub fn stop(&mut self, b: BodyId) {
        self.vel[b.0] = Vec3::zeros();
        self.omega[b.0] = Vec3::zeros();
    }

    pub fn kind(&self, b: BodyId) -> BodyKind {
        self.kind[b.0]
    }
    pub fn roles(&self, b: BodyId) -> Roles {
        self.roles[b.0]
    }
    pub fn name(&self, b: BodyId) -> &str {
        &self.names[b.0]
    }
    /// The agent that flies body `b` (none for a payload).
    pub fn agent(&self, b: BodyId) -> Option<usize> {
        self.agent[b.0]
    }
    /// The bodies with every role of `r`.
    pub fn with_role(&self, r: Roles) -> impl Iterator<Item = BodyId> + '_ {
        self.ids().filter(move |&b| self.roles(b).has(r))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_roles_and_handles() {
        let mut t = Bodies::default();
        let a = t.add(
            BodyKind::Multirotor,
            Roles::FORMATION | Roles::ROTORS,
            "uav1".into(),
            Some(0),
        );
        let p = t.add(BodyKind::Payload, Roles::PAYLOAD, "payload".into(), None);
        assert_eq!((a, p), (BodyId(0), BodyId(1)));
        t.set(
            p,
            Vec3::new(1.0, 2.0, 3.0),
            Vec3::x(),
            Quat::identity(),
            Vec3::z(),
        );
        let v = t.view(p);
        assert_eq!(v.pos, Vec3::new(1.0, 2.0, 3.0));
        t.stop(p);
        assert_eq!(t.view(p).vel, Vec3::zeros());
        assert_eq!(t.view(p).omega, Vec3::zeros());
        assert!(t.roles(a).has(Roles::ROTORS) && !t.roles(a).has(Roles::PAYLOAD));
        assert_eq!(t.with_role(Roles::PAYLOAD).collect::<Vec<_>>(), vec![p]);
        assert_eq!((t.agent(a), t.agent(p)), (Some(0), None));
        assert_eq!(t.name(p), "payload");
    }
}
