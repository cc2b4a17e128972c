//! The fleet's liveness: each body's `alive` flag and the lowest altitude over the bodies in
//! `metrics.csv`; at the end, how many agents are alive and how low the lowest live one is
//! (`min_final_altitude_all` counts a lost vehicle as down).

use std::fmt::Write as _;

use super::{Events, Metric, Row};
use crate::sim::{AgentStatus, WorldCore};

pub struct Fleet;

impl Metric for Fleet {
    fn header(&self, world: &WorldCore, h: &mut Row) {
        h.head.push_str(",altitude_min");
        for (id, b) in world.scn.topology.nodes.iter().zip(h.bodies.iter_mut()) {
            let _ = write!(b, ",{id}.alive");
        }
    }

    fn record(&mut self, world: &WorldCore, row: Option<&mut Row>, _events: &mut Events) {
        let Some(row) = row else { return };
        let mut alt_min = f64::INFINITY;
        for (i, b) in row.bodies.iter_mut().enumerate() {
            alt_min = alt_min.min(-world.body(i).pos.z);
            let alive = u8::from(world.status[i] != AgentStatus::Lost);
            let _ = write!(b, ",{alive}");
        }
        let _ = write!(row.head, ",{alt_min}");
    }

    fn finish(&mut self, world: &WorldCore, _events: &mut Events) -> Vec<(String, f64)> {
        let n = world.n();
        let live: Vec<usize> = (0..n)
            .filter(|&i| world.status[i] != AgentStatus::Lost)
            .collect();
        let alt_min = live
            .iter()
            .map(|&i| -world.body(i).pos.z)
            .fold(f64::INFINITY, f64::min);
        vec![
            (
                "min_final_altitude".into(),
                if live.is_empty() { 0.0 } else { alt_min },
            ),
            ("agents_alive".into(), live.len() as f64),
            (
                "min_final_altitude_all".into(),
                if live.len() == n { alt_min } else { 0.0 },
            ),
        ]
    }
}
