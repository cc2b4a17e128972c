//! Consistency of the on-board estimators (`[sensing] model = "sensors"`): each tick, each
//! agent's reported position/velocity estimate against the truth, normalised by its own
//! variances — NEES = Σ e²/σ² over the 6 components (the covariance's diagonal) — and the
//! share of ticks inside the two-sided 95% χ²(6) bounds [1.237, 14.449]. A consistent filter
//! stays inside ~95% of the time. The first 5 s (convergence from the start) are left out.

use super::{Events, Metric, Row};
use crate::sim::{AgentStatus, WorldCore};

const LO: f64 = 1.237;
const HI: f64 = 14.449;
const SKIP: f64 = 5.0;

pub struct Estimation {
    n: u64,
    inside: u64,
    nees_sum: f64,
    pos_sq: f64,
    alt_sq: f64,
    samples: u64,
    /// Per component: Σ e²/σ².
    comp: [f64; 6],
}

impl Estimation {
    pub fn new() -> Self {
        Self {
            n: 0,
            inside: 0,
            nees_sum: 0.0,
            pos_sq: 0.0,
            alt_sq: 0.0,
            samples: 0,
            comp: [0.0; 6],
        }
    }
}

impl Metric for Estimation {
    fn record(&mut self, world: &WorldCore, _row: Option<&mut Row>, _events: &mut Events) {
        if world.t() < SKIP {
            return;
        }
        for i in 0..world.n() {
            let r = &world.reports[i];
            if r.est_var.iter().all(|v| *v == 0.0)
                || world.status[i] == AgentStatus::Lost
                || world.is_docked(i)
            {
                continue;
            }
            let v = world.body(i);
            let truth = [v.pos.x, v.pos.y, v.pos.z, v.vel.x, v.vel.y, v.vel.z];
            let mut nees = 0.0;
            for (k, t) in truth.iter().enumerate() {
                let e = r.est[k] - t;
                let c = e * e / r.est_var[k].max(1e-12);
                self.comp[k] += c;
                nees += c;
                if k < 3 {
                    self.pos_sq += e * e;
                }
                if k == 2 {
                    self.alt_sq += e * e;
                }
            }
            self.samples += 1;
            self.n += 1;
            self.nees_sum += nees;
            if (LO..=HI).contains(&nees) {
                self.inside += 1;
            }
        }
    }

    /// NaN without an estimator (a criterion on it then fails).
    fn finish(&mut self, _world: &WorldCore, _events: &mut Events) -> Vec<(String, f64)> {
        let n = self.n as f64;
        let f = |x: f64| if self.n == 0 { f64::NAN } else { x };
        vec![
            ("nees_mean".into(), f(self.nees_sum / n)),
            ("nees_inside_95_fraction".into(), f(self.inside as f64 / n)),
            ("estimate_pos_rms_m".into(), f((self.pos_sq / n).sqrt())),
            (
                "estimate_alt_rms_m".into(),
                f((self.alt_sq / self.samples as f64).sqrt()),
            ),
            // Per component (1 when consistent): north, east, down, then velocity.
            ("nees_pos_n".into(), f(self.comp[0] / n)),
            ("nees_pos_e".into(), f(self.comp[1] / n)),
            ("nees_pos_d".into(), f(self.comp[2] / n)),
            ("nees_vel_n".into(), f(self.comp[3] / n)),
            ("nees_vel_e".into(), f(self.comp[4] / n)),
            ("nees_vel_d".into(), f(self.comp[5] / n)),
        ]
    }
}

impl Default for Estimation {
    fn default() -> Self {
        Self::new()
    }
}
