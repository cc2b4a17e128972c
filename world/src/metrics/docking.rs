//! Docking metrics: per release, the released vehicle's recovery time and the altitude it
//! loses in the drop, and the host's attitude excursion and oscillation (the RMS of its body
//! rate over the 10 s after the release: the high-frequency oscillation the dissertation saw
//! after its releases, §4.2.4.5). A release is seen as a dock turning inactive between two
//! recorded ticks.

use super::{Events, Metric, Row};
use crate::sim::WorldCore;

/// Recovered: speed under this, m/s …
const HOVER_SPEED: f64 = 0.5;
/// … climb rate under this, m/s …
const HOVER_CLIMB: f64 = 0.2;
/// … for this long, s.
const HOVER_HOLD: f64 = 2.0;
/// The host's attitude is watched this long after a release, s.
const HOST_WINDOW: f64 = 10.0;

#[derive(Debug, Clone)]
struct Drop {
    guest: usize,
    t: f64,
    alt0: f64,
    alt_min: f64,
    /// Start of the current run of hover ticks, and the recovery time once it lasted.
    hover_since: Option<f64>,
    recovered: Option<f64>,
    host_att0: (f64, f64),
    host_excursion: f64,
    /// Σ‖ω_host‖² and the tick count over the window.
    host_rate_sq: f64,
    host_n: u64,
}

#[derive(Debug, Default)]
pub struct DockMetrics {
    active: Vec<bool>,
    drops: Vec<Drop>,
}

impl DockMetrics {
    pub fn new(world: &WorldCore) -> Self {
        Self {
            active: world.docks.iter().map(|d| d.active).collect(),
            drops: Vec::new(),
        }
    }

    fn host_attitude(world: &WorldCore, host: usize) -> (f64, f64) {
        let (r, p, _) = world.body(host).q.euler_angles();
        (r, p)
    }
}

impl Metric for DockMetrics {
    /// Every tick, after the commands and before the physics.
    fn record(&mut self, world: &WorldCore, _row: Option<&mut Row>, _events: &mut Events) {
        let t = world.t();
        for (k, d) in world.docks.iter().enumerate() {
            if self.active[k] && !d.active {
                let v = world.body(d.guest);
                self.drops.push(Drop {
                    guest: d.guest,
                    t,
                    alt0: -v.pos.z,
                    alt_min: -v.pos.z,
                    hover_since: None,
                    recovered: None,
                    host_att0: Self::host_attitude(world, d.host),
                    host_excursion: 0.0,
                    host_rate_sq: 0.0,
                    host_n: 0,
                });
            }
            self.active[k] = d.active;
        }
        for dr in self.drops.iter_mut() {
            let v = world.body(dr.guest);
            if dr.recovered.is_none() {
                // The drop's loss, until it recovered (a planned descent later is not one).
                dr.alt_min = dr.alt_min.min(-v.pos.z);
                let hover = v.vel.norm() < HOVER_SPEED && v.vel.z.abs() < HOVER_CLIMB;
                match (hover, dr.hover_since) {
                    (true, None) => dr.hover_since = Some(t),
                    (true, Some(s)) if t - s >= HOVER_HOLD => dr.recovered = Some(s - dr.t),
                    (false, _) => dr.hover_since = None,
                    _ => {}
                }
            }
            if t - dr.t <= HOST_WINDOW {
                let host = world
                    .docks
                    .iter()
                    .find(|d| d.guest == dr.guest)
                    .map(|d| d.host);
                if let Some(h) = host {
                    let (r, p) = Self::host_attitude(world, h);
                    let e = (r - dr.host_att0.0).abs().max((p - dr.host_att0.1).abs());
                    dr.host_excursion = dr.host_excursion.max(e.to_degrees());
                    dr.host_rate_sq += world.body(h).omega.norm_squared();
                    dr.host_n += 1;
                }
            }
        }
    }

    /// Metrics per release, and the worst over releases (NaN when nothing was released:
    /// a criterion on it then fails).
    fn finish(&mut self, world: &WorldCore, _events: &mut Events) -> Vec<(String, f64)> {
        let mut m = Vec::new();
        let rms = |d: &Drop| {
            (d.host_rate_sq / d.host_n.max(1) as f64)
                .sqrt()
                .to_degrees()
        };
        let worst = |f: &dyn Fn(&Drop) -> f64| {
            if self.drops.is_empty() {
                f64::NAN
            } else {
                self.drops.iter().map(f).fold(f64::NEG_INFINITY, |a, b| {
                    if a.is_nan() || b.is_nan() {
                        f64::NAN
                    } else {
                        a.max(b)
                    }
                })
            }
        };
        for d in &self.drops {
            let id = &world.scn.topology.nodes[d.guest];
            m.push((format!("release_{id}_t"), d.t));
            m.push((
                format!("release_{id}_recovery_s"),
                d.recovered.unwrap_or(f64::NAN),
            ));
            m.push((format!("release_{id}_altitude_loss_m"), d.alt0 - d.alt_min));
            m.push((format!("release_{id}_host_attitude_deg"), d.host_excursion));
            m.push((format!("release_{id}_host_rate_rms_deg_s"), rms(d)));
        }
        m.push(("host_rate_rms_max_deg_s".into(), worst(&rms)));
        m.push((
            "recovery_time_max_s".into(),
            worst(&|d| d.recovered.unwrap_or(f64::NAN)),
        ));
        m.push((
            "drop_altitude_loss_max_m".into(),
            worst(&|d| d.alt0 - d.alt_min),
        ));
        m.push((
            "host_attitude_excursion_max_deg".into(),
            worst(&|d| d.host_excursion),
        ));
        m
    }
}
