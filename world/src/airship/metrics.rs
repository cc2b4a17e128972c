//! Airship mission metrics for `metrics.csv` and `summary.toml` (scenario 9): per-leg
//! cross-track RMS after the turn transient, altitude hold, landing distance from the start,
//! touch-down speed and the heading error from into-the-wind during take-off and landing.
//!
//! Legs and modes follow what the flight software reports with each command (mode 0 take-off,
//! 1 waypoints, 2 landing, 3 landed; leg k flies to waypoint k from waypoint k − 1, leg 0 from
//! the start). The errors themselves come from the true state of the CG, the point the
//! guidance flies (it sits over the landing gear).

use std::fmt::Write as _;

use skein_core::math::Vec3;
use skein_core::scenario_airship::AirshipSpec;

use super::model::Airship;
use crate::metrics::{Events, Metric, Row as CsvRow};
use crate::sim::WorldCore;

/// A leg starting with a turn sharper than this has its first `turn_transient` seconds left
/// out of the cross-track RMS, rad.
const TURN: f64 = 0.35;

/// One recorded tick.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Row {
    pub t: f64,
    pub mode: u8,
    pub leg: u8,
    /// The CG, NED, and its inertial velocity.
    pub pos: Vec3,
    pub vel: Vec3,
    pub roll: f64,
    /// Body roll rate p, rad/s.
    pub roll_rate: f64,
    pub yaw: f64,
    pub airspeed: f64,
    pub gear_contact: bool,
    /// The commands applied this tick and the actuators' states: [f ×4, tilt ×4, fin ×4].
    pub cmd: [f64; 12],
    pub act: [f64; 12],
}

pub struct AirshipMetrics {
    spec: AirshipSpec,
    start: Option<Vec3>,
    rows: Vec<Row>,
}

pub(crate) use skein_core::math::wrap_pi as wrap;

impl AirshipMetrics {
    pub fn new(spec: AirshipSpec, ticks: usize) -> Self {
        Self {
            spec,
            start: None,
            rows: Vec::with_capacity(ticks + 1),
        }
    }

    /// For a world with an airship (its `[airship]` spec and agent).
    pub fn for_world(world: &WorldCore) -> Option<Self> {
        let spec = world.scn.raw.airship.clone()?;
        world.airship_index()?;
        Some(Self::new(spec, world.scn.ticks as usize))
    }

    /// Extra `metrics.csv` columns for agent `id`.
    fn columns(id: &str) -> String {
        let mut h = String::new();
        for c in [
            "mode", "leg", "xtrack", "alt", "u", "v", "w", "p", "q", "r", "f_fl", "f_fr", "f_bl",
            "f_br", "tilt_fl", "tilt_fr", "tilt_bl", "tilt_br", "fin_tl", "fin_tr", "fin_bl",
            "fin_br",
        ] {
            let _ = write!(h, ",{id}.{c}");
        }
        h
    }

    /// Leg `k` as (A, B), horizontal NED.
    fn leg(&self, start: &Vec3, k: usize) -> (Vec3, Vec3) {
        let w = &self.spec.mission.waypoints;
        let p = |i: usize| Vec3::new(w[i][0], w[i][1], 0.0);
        let a = if k == 0 {
            Vec3::new(start.x, start.y, 0.0)
        } else {
            p(k - 1)
        };
        (a, p(k.min(w.len() - 1)))
    }

    /// Signed cross-track error of `pos` from leg `k`, m (eq. 3.38).
    fn xtrack(&self, start: &Vec3, k: usize, pos: &Vec3) -> f64 {
        let (a, b) = self.leg(start, k);
        let ab = b - a;
        let e = ab / ab.norm().max(1e-9);
        let ap = pos - a;
        ap.x * e.y - ap.y * e.x
    }

    /// Record the airship at the current tick; appends its columns to `line`.
    fn sample(&mut self, world: &WorldCore, line: Option<&mut String>) {
        let (Some(f), Some(i)) = (world.airship(), world.airship_index()) else {
            return;
        };
        let x = f.state(i);
        let v = Airship::view(x);
        let vel = Airship::inertial_velocity(&v, &world.wind_at(i));
        // The CG (over the gear) is the reference point, as in the flight software.
        let pos = v.pos + v.q * f.model.p.r_cg;
        let start = *self.start.get_or_insert(pos);
        let (mode, leg) = f.mode(i);
        let xt = if mode == 1 {
            self.xtrack(&start, leg as usize, &pos)
        } else {
            f64::NAN
        };
        let gear_contact = f.model.p.gear.iter().any(|g| (v.pos + v.q * g).z > 0.0);
        let (roll, _, yaw) = v.q.euler_angles();
        self.rows.push(Row {
            t: world.t(),
            mode,
            leg,
            pos,
            vel,
            roll,
            roll_rate: v.omega.x,
            cmd: *f.cmd(i),
            act: std::array::from_fn(|k| x[13 + k]),
            yaw,
            airspeed: v.v_rel.norm(),
            gear_contact,
        });
        let Some(line) = line else { return };
        let _ = write!(line, ",{mode},{leg},{xt},{}", start.z - pos.z);
        for c in v.v_rel.iter().chain(v.omega.iter()) {
            let _ = write!(line, ",{c}");
        }
        for c in v.thrust.iter().chain(&v.tilt).chain(&v.fin) {
            let _ = write!(line, ",{c}");
        }
    }

    /// The mission metrics (none before the mission started, so a criterion on one fails).
    fn mission(&self, wind: &Vec3, p: &super::AirshipParams) -> Vec<(String, f64)> {
        if let Some(ap) = &self.spec.autopilot {
            return super::autopilot_metrics::finish(ap, &self.spec.criteria, &self.rows, p);
        }
        let mut m = Vec::new();
        let (Some(start), Some(last)) = (self.start, self.rows.last()) else {
            return m;
        };
        let c = &self.spec.criteria;
        let transient = c.turn_transient.unwrap_or(20.0);
        let n_legs = self.spec.mission.waypoints.len();
        let mission = &self.spec.mission;
        let cruise_alt = mission.takeoff_altitude;
        let mut worst_rms: f64 = 0.0;
        let mut alt_err: f64 = 0.0;
        let mut speed_err: f64 = 0.0;
        for k in 0..n_legs {
            let rows: Vec<&Row> = self
                .rows
                .iter()
                .filter(|r| r.mode == 1 && r.leg as usize == k)
                .collect();
            let Some(first) = rows.first() else { continue };
            // Turn into this leg: heading change from the previous leg (leg 0: from the nose).
            let (a, b) = self.leg(&start, k);
            let course = (b.y - a.y).atan2(b.x - a.x);
            let before = if k == 0 {
                first.yaw
            } else {
                let (a0, b0) = self.leg(&start, k - 1);
                (b0.y - a0.y).atan2(b0.x - a0.x)
            };
            // Leg 0 starts from the take-off hover (airspeed 0, take-off altitude).
            let (alt_before, speed_before) = if k == 0 {
                (cruise_alt, 0.0)
            } else {
                (mission.leg_altitude(k - 1), mission.waypoints[k - 1][2])
            };
            // The leg's airspeed, raised as the flight software raises it so the ground
            // speed along the leg stays at least `min_ground_speed` in the (true) wind.
            let e = (b - a) / (b - a).norm().max(1e-9);
            let (w_par, w_perp) = (wind.x * e.x + wind.y * e.y, wind.y * e.x - wind.x * e.y);
            let need = (self.spec.control.min_ground_speed - w_par).hypot(w_perp);
            let (alt_k, speed_k) = (mission.leg_altitude(k), mission.waypoints[k][2].max(need));
            // Transients left out: a turn (all three), an altitude change (altitude and
            // airspeed), an airspeed change (airspeed).
            let turn = wrap(course - before).abs() > TURN;
            let climb = (alt_k - alt_before).abs() > 0.5;
            let accel = (speed_k - speed_before).abs() > 0.5;
            let after = |on: bool| first.t + if on { transient } else { 0.0 };
            let skip = if turn { transient } else { 0.0 };
            let steady: Vec<&&Row> = rows.iter().filter(|r| r.t >= first.t + skip).collect();
            if steady.is_empty() {
                continue;
            }
            let ss: f64 = steady
                .iter()
                .map(|r| self.xtrack(&start, k, &r.pos).powi(2))
                .sum();
            let rms = (ss / steady.len() as f64).sqrt();
            worst_rms = worst_rms.max(rms);
            m.push((format!("leg{k}_xtrack_rms_m"), rms));
            for r in &rows {
                if r.t >= after(turn || climb) {
                    alt_err = alt_err.max(((start.z - r.pos.z) - alt_k).abs());
                }
                if r.t >= after(turn || climb || accel) {
                    speed_err = speed_err.max((r.airspeed - speed_k).abs());
                }
            }
        }
        let station = if mission.hold {
            Some(Vec3::new(start.x, start.y, start.z - cruise_alt))
        } else if mission.loiter {
            // The loiter point: the last waypoint at the last leg's altitude.
            let w = mission.waypoints[n_legs - 1];
            Some(Vec3::new(
                w[0],
                w[1],
                start.z - mission.leg_altitude(n_legs - 1),
            ))
        } else {
            None
        };
        if let Some(hold) = station {
            // Station keeping: from `station_settle` s after the CG first came within 1 m of
            // the hold (or loiter) point (the approach's tail is not the hold's).
            let settle = c.station_settle.unwrap_or(20.0);
            let reached = self.rows.iter().find(|r| (r.pos - hold).norm() <= 1.0);
            let err = reached.map_or(f64::NAN, |r0| {
                self.rows
                    .iter()
                    .filter(|r| r.t >= r0.t + settle)
                    .map(|r| (r.pos - hold).norm())
                    .fold(f64::NAN, |a: f64, e| if a.is_nan() { e } else { a.max(e) })
            });
            m.push(("max_station_error_m".into(), err));
        }
        m.push(("max_leg_xtrack_rms_m".into(), worst_rms));
        m.push(("max_altitude_error_m".into(), alt_err));
        m.push(("max_airspeed_error_mps".into(), speed_err));
        let landed = last.mode == 3;
        let land_dist = if landed {
            ((last.pos.x - start.x).powi(2) + (last.pos.y - start.y).powi(2)).sqrt()
        } else {
            f64::NAN
        };
        m.push(("landing_distance_m".into(), land_dist));
        // First gear contact after the mission began.
        let td = self
            .rows
            .iter()
            .skip_while(|r| r.mode < 2)
            .find(|r| r.gear_contact)
            .map_or(f64::NAN, |r| r.vel.z.abs());
        m.push(("touchdown_speed_mps".into(), td));
        let td_dist = self
            .rows
            .iter()
            .skip_while(|r| r.mode < 2)
            .find(|r| r.gear_contact)
            .map_or(f64::NAN, |r| (r.pos.x - start.x).hypot(r.pos.y - start.y));
        m.push(("touchdown_distance_m".into(), td_dist));
        if let Some(r) = self.rows.iter().find(|r| r.mode == 1) {
            m.push(("takeoff_time_s".into(), r.t));
        }
        if let Some(r) = self.rows.iter().find(|r| r.gear_contact && r.mode >= 2) {
            m.push(("touchdown_time_s".into(), r.t));
        }
        // Heading from into-the-wind: take-off climb and landing descent above the gear.
        let windy = wind.x.hypot(wind.y) > 0.5;
        let into = (-wind.y).atan2(-wind.x);
        let head_err = self
            .rows
            .iter()
            .filter(|r| {
                let alt = start.z - r.pos.z;
                let climb_or_descent = r.mode == 0 || (r.mode == 2 && alt < cruise_alt - 1.0);
                climb_or_descent && alt > 1.0
            })
            .map(|r| wrap(r.yaw - into).abs().to_degrees())
            .fold(0.0, f64::max);
        if windy {
            m.push(("heading_into_wind_error_deg".into(), head_err));
        }
        m
    }
}

impl Metric for AirshipMetrics {
    fn header(&self, world: &WorldCore, h: &mut CsvRow) {
        if let Some(i) = world.airship_index() {
            h.tail
                .push_str(&Self::columns(&world.scn.topology.nodes[i]));
        }
    }

    /// Every tick (the mission metrics see them all); its columns when a row is due.
    fn record(&mut self, world: &WorldCore, row: Option<&mut CsvRow>, _events: &mut Events) {
        self.sample(world, row.map(|r| &mut r.tail));
    }

    fn finish(&mut self, world: &WorldCore, _events: &mut Events) -> Vec<(String, f64)> {
        let Some(i) = world.airship_index() else {
            return Vec::new();
        };
        let p = world.airship().map(|f| f.base).unwrap_or_default();
        self.mission(&world.wind_at(i), &p)
    }
}
