//! What each vehicle's flight software reports, in `metrics.csv`: its acceleration command,
//! its disturbance estimate d̂ beside the true aerodynamic disturbance the world applied, and
//! the norms of its position and velocity errors.

use std::fmt::Write as _;

use super::{Events, Metric, Row};
use crate::sim::WorldCore;

pub struct Reports;

impl Metric for Reports {
    fn header(&self, world: &WorldCore, h: &mut Row) {
        for (id, b) in world.scn.topology.nodes.iter().zip(h.bodies.iter_mut()) {
            for c in [
                "acc_x", "acc_y", "acc_z", "dhat_x", "dhat_y", "dhat_z", "dtrue_x", "dtrue_y",
                "dtrue_z", "ex_norm", "ev_norm",
            ] {
                let _ = write!(b, ",{id}.{c}");
            }
        }
    }

    fn record(&mut self, world: &WorldCore, row: Option<&mut Row>, _events: &mut Events) {
        let Some(row) = row else { return };
        let norm = |a: &[f64; 3]| (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
        for (i, b) in row.bodies.iter_mut().enumerate() {
            let r = &world.reports[i];
            let d = world.aero_disturbance(i);
            let _ = write!(
                b,
                ",{},{},{},{},{},{},{},{},{},{},{}",
                r.acc_cmd[0],
                r.acc_cmd[1],
                r.acc_cmd[2],
                r.d_hat[0],
                r.d_hat[1],
                r.d_hat[2],
                d.x,
                d.y,
                d.z,
                norm(&r.e_x),
                norm(&r.e_v)
            );
        }
    }

    fn finish(&mut self, _world: &WorldCore, _events: &mut Events) -> Vec<(String, f64)> {
        Vec::new()
    }
}
