//! Every vehicle's body in `metrics.csv`, read from the body table: position and velocity
//! (NED), attitude (roll, pitch, yaw) and, for a body with rotors, their mean speed.

use std::fmt::Write as _;

use super::{Events, Metric, Row};
use crate::bodies::Roles;
use crate::sim::WorldCore;

pub struct Bodies;

impl Metric for Bodies {
    fn header(&self, world: &WorldCore, h: &mut Row) {
        for (i, (id, b)) in world
            .scn
            .topology
            .nodes
            .iter()
            .zip(&mut h.bodies)
            .enumerate()
        {
            for c in ["x", "y", "z", "vx", "vy", "vz", "roll", "pitch", "yaw"] {
                let _ = write!(b, ",{id}.{c}");
            }
            if world.roles(i).has(Roles::ROTORS) {
                let _ = write!(b, ",{id}.rpm_mean");
            }
        }
    }

    fn record(&mut self, world: &WorldCore, row: Option<&mut Row>, _events: &mut Events) {
        let Some(row) = row else { return };
        for (i, b) in row.bodies.iter_mut().enumerate() {
            let v = world.body(i);
            let (roll, pitch, yaw) = v.q.euler_angles();
            let _ = write!(
                b,
                ",{},{},{},{},{},{},{},{},{}",
                v.pos.x, v.pos.y, v.pos.z, v.vel.x, v.vel.y, v.vel.z, roll, pitch, yaw,
            );
            if world.roles(i).has(Roles::ROTORS) {
                let rpm = world.rotor_rpm(i).unwrap_or_default();
                let _ = write!(b, ",{}", rpm.mean());
            }
        }
    }

    fn finish(&mut self, _world: &WorldCore, _events: &mut Events) -> Vec<(String, f64)> {
        Vec::new()
    }
}
