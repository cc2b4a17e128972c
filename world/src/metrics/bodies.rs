//! Every body's state in `metrics.csv`: position and velocity (NED), attitude (roll, pitch,
//! yaw) and its rotors' mean speed.

use std::fmt::Write as _;

use super::{Events, Metric, Row};
use crate::dynamics::Multirotor;
use crate::sim::WorldCore;

pub struct Bodies;

impl Metric for Bodies {
    fn header(&self, world: &WorldCore, h: &mut Row) {
        for (id, b) in world.scn.topology.nodes.iter().zip(h.bodies.iter_mut()) {
            for c in [
                "x", "y", "z", "vx", "vy", "vz", "roll", "pitch", "yaw", "rpm_mean",
            ] {
                let _ = write!(b, ",{id}.{c}");
            }
        }
    }

    fn record(&mut self, world: &WorldCore, row: Option<&mut Row>, _events: &mut Events) {
        let Some(row) = row else { return };
        for (i, b) in row.bodies.iter_mut().enumerate() {
            let v = Multirotor::view(&world.bodies[i]);
            let (roll, pitch, yaw) = v.q.euler_angles();
            let _ = write!(
                b,
                ",{},{},{},{},{},{},{},{},{},{}",
                v.pos.x,
                v.pos.y,
                v.pos.z,
                v.vel.x,
                v.vel.y,
                v.vel.z,
                roll,
                pitch,
                yaw,
                v.rpm.mean(),
            );
        }
    }

    fn finish(&mut self, _world: &WorldCore, _events: &mut Events) -> Vec<(String, f64)> {
        Vec::new()
    }
}
