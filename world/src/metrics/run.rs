//! The run itself: the clock columns that start every `metrics.csv` line (tick, time, phase)
//! and the run's counters in `summary.toml`: ticks, simulated and wall time, the real-time
//! factor, and what the world rejected, dropped or missed.

use std::fmt::Write as _;
use std::time::Instant;

use super::{Events, Metric, Row};
use crate::sim::WorldCore;

pub struct Run {
    /// The tick loop's wall clock starts when the outputs are created.
    started: Instant,
}

impl Run {
    pub fn new() -> Self {
        Self {
            started: Instant::now(),
        }
    }
}

impl Default for Run {
    fn default() -> Self {
        Self::new()
    }
}

impl Metric for Run {
    fn header(&self, _world: &WorldCore, h: &mut Row) {
        h.head.push_str("tick,t,phase");
    }

    fn record(&mut self, world: &WorldCore, row: Option<&mut Row>, _events: &mut Events) {
        if let Some(r) = row {
            let _ = write!(r.head, "{},{},{}", world.tick, world.t(), world.phase());
        }
    }

    fn finish(&mut self, world: &WorldCore, _events: &mut Events) -> Vec<(String, f64)> {
        let c = world.counters;
        let wall = self.started.elapsed().as_secs_f64();
        let sim = world.t();
        vec![
            ("ticks".into(), world.tick as f64),
            ("sim_time_s".into(), sim),
            ("commands_rejected".into(), c.commands_rejected as f64),
            (
                "commands_unauthenticated".into(),
                c.commands_unauthenticated as f64,
            ),
            ("messages_dropped".into(), c.messages_dropped as f64),
            ("leader_silent_ticks".into(), c.leader_silent as f64),
            ("late_commands".into(), c.late_commands as f64),
            ("physics_diverged".into(), c.physics_diverged as f64),
            ("shares_lost".into(), world.links.lost as f64),
            ("wall_time_s".into(), wall),
            (
                "realtime_factor".into(),
                if wall > 0.0 { sim / wall } else { 0.0 },
            ),
        ]
    }
}
