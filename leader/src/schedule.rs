//! The leader's core: trajectory plus phase schedule, sampled per control tick. The leader
//! process and the in-process runner both call [`LeaderCore::sample`].

use skein_core::msg::{LeaderMsg, WIRE_VERSION};
use skein_core::scenario::Scenario;

use crate::trajectory::{ClimbForward, Path, Trajectory};

pub struct LeaderCore {
    traj: Box<dyn Trajectory>,
    dt: f64,
    yaw: f64,
    phase_times: Vec<f64>,
}

impl LeaderCore {
    pub fn new(scn: &Scenario) -> Self {
        Self {
            traj: if scn.raw.leader.trajectory == "path" {
                Box::new(Path::new(&scn.raw.leader.points))
            } else {
                Box::new(ClimbForward::new(&scn.raw.leader))
            },
            dt: scn.raw.time.control_dt,
            yaw: scn.raw.leader.heading_deg.to_radians(),
            phase_times: scn.phases.iter().map(|p| p.at).collect(),
        }
    }

    /// Leader message for control tick `k`.
    pub fn sample(&self, k: u64) -> LeaderMsg {
        let t = k as f64 * self.dt;
        let (x, v, a) = self.traj.sample(t);
        let phase = self
            .phase_times
            .iter()
            .rposition(|&at| at <= t + 1e-9)
            .unwrap_or(0);
        LeaderMsg {
            version: WIRE_VERSION,
            tick: k,
            t,
            pos: [x.x, x.y, x.z],
            vel: [v.x, v.y, v.z],
            acc: [a.x, a.y, a.z],
            yaw: self.yaw,
            phase: phase as u16,
        }
    }
}
