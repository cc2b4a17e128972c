//! Cable-team metrics in the one world: the payload's swing (the last link's angle from the
//! vertical) per team, every tick.

use crate::sim::WorldCore;

#[derive(Debug, Default)]
pub struct CableMetrics {
    /// Per team: largest swing, rad, and the sum and count for its RMS.
    max: Vec<f64>,
    sq: Vec<f64>,
    n: u64,
}

impl CableMetrics {
    pub fn new(world: &WorldCore) -> Self {
        Self {
            max: vec![0.0; world.teams.len()],
            sq: vec![0.0; world.teams.len()],
            n: 0,
        }
    }

    pub fn record(&mut self, world: &WorldCore) {
        for (k, t) in world.teams.iter().enumerate() {
            let a = t.swing();
            self.max[k] = self.max[k].max(a);
            self.sq[k] += a * a;
        }
        self.n += 1;
    }

    /// Per team and worst over teams (NaN with no team, so a criterion on it fails).
    pub fn finish(&self, world: &WorldCore) -> Vec<(String, f64)> {
        let mut m = Vec::new();
        let mut worst = f64::NAN;
        for (k, t) in world.teams.iter().enumerate() {
            let id = &world.scn.topology.nodes[t.agent];
            let max = self.max[k].to_degrees();
            let rms = (self.sq[k] / self.n.max(1) as f64).sqrt().to_degrees();
            m.push((format!("{id}_payload_swing_max_deg"), max));
            m.push((format!("{id}_payload_swing_rms_deg"), rms));
            worst = if worst.is_nan() { max } else { worst.max(max) };
        }
        m.push(("payload_swing_max_deg".into(), worst));
        m
    }
}
