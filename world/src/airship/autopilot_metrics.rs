//! Metrics of an autopilot mission (Table 3.2 modes, §3.2.1.5), from the world's truth:
//! per step, the airspeed, heading or altitude error at its end and its settling time; per
//! mission step, how close each waypoint was passed, the cross-track RMS along the legs and
//! the altitude error; and for the whole flight the control effort (∫ of the squared
//! normalised actuator commands), the time any command sat at its limit, the peak roll and a
//! count of reversals of the actuators themselves (a limit cycle shows as many; sensor noise
//! on the commands, which the actuators filter, does not).
//!
//! Steps follow what the flight software reports: mode `32 + k` while it flies step k, the leg
//! the waypoint it flies to.

use skein_core::math::Vec3;
use skein_core::scenario_airship::AirshipCriteria;
use skein_core::scenario_autopilot::{AutopilotSpec, StepSpec};

use super::metrics::{wrap, Row};
use super::AirshipParams;

use skein_core::scenario_autopilot::MODE_BASE as BASE;
/// A reversal: the command retreats from its running extreme by this fraction of its range.
const REVERSAL: f64 = 0.05;

/// Max that keeps a NaN (no data) once there is one.
fn nan_max(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

fn push(m: &mut Vec<(String, f64)>, k: &str, v: f64) {
    m.push((k.to_string(), v));
}

/// Mean of `f` over the rows of the last `window` seconds of `rows` (NaN when none).
fn tail_mean(rows: &[&Row], window: f64, f: impl Fn(&Row) -> f64) -> f64 {
    let Some(last) = rows.last() else {
        return f64::NAN;
    };
    let tail: Vec<f64> = rows
        .iter()
        .filter(|r| r.t >= last.t - window)
        .map(|r| f(r))
        .collect();
    tail.iter().sum::<f64>() / tail.len() as f64
}

/// Time from the step's start until `ok` holds to its end (NaN if it never does).
fn settle_time(rows: &[&Row], ok: impl Fn(&Row) -> bool) -> f64 {
    let (Some(first), Some(last)) = (rows.first(), rows.last()) else {
        return f64::NAN;
    };
    if !ok(last) {
        return f64::NAN;
    }
    let from = rows
        .iter()
        .rposition(|r| !ok(r))
        .map_or(first.t, |k| rows[(k + 1).min(rows.len() - 1)].t);
    from - first.t
}

/// Actuator commands or states normalised by their limits.
fn normalised(u: &[f64; 12], p: &AirshipParams) -> [f64; 12] {
    let mut n = [0.0; 12];
    for (k, c) in u.iter().enumerate() {
        let lim = match k {
            0..=3 => p.thrust_max,
            4..=7 => p.tilt_max,
            _ => p.fin_max,
        };
        n[k] = c / lim;
    }
    n
}

/// The mission steps' tracking: waypoint misses, and the cross-track and altitude errors
/// along each leg after its turn.
#[derive(Default)]
struct Track {
    wp_miss: f64,
    xt_ss: f64,
    xt_n: usize,
    alt_ss: f64,
    alt_max: f64,
}

impl Track {
    fn mission(
        &mut self,
        k: usize,
        s: &[&Row],
        s0: &Row,
        waypoints: &[[f64; 3]],
        transient: f64,
        m: &mut Vec<(String, f64)>,
    ) {
        for (j, w) in waypoints.iter().enumerate() {
            let target = Vec3::new(w[0], w[1], 0.0);
            let miss = s
                .iter()
                .map(|r| (r.pos.x - target.x).hypot(r.pos.y - target.y))
                .fold(f64::INFINITY, f64::min);
            push(m, &format!("step{k}_wp{j}_miss_m"), miss);
            self.wp_miss = nan_max(self.wp_miss, miss);
            // The leg to waypoint j, from the previous one (the first: from where the
            // step began); its first `turn_transient` seconds are the turn.
            let legs: Vec<&&Row> = s.iter().filter(|r| r.leg as usize == j).collect();
            let Some(l0) = legs.first() else { continue };
            let a = if j == 0 {
                Vec3::new(s0.pos.x, s0.pos.y, 0.0)
            } else {
                Vec3::new(waypoints[j - 1][0], waypoints[j - 1][1], 0.0)
            };
            let ab = target - a;
            let e = ab / ab.norm().max(1e-9);
            for r in legs.iter().filter(|r| r.t >= l0.t + transient) {
                let ap = r.pos - a;
                let xt = ap.x * e.y - ap.y * e.x;
                self.xt_ss += xt * xt;
                self.xt_n += 1;
                let ea = -r.pos.z - w[2];
                self.alt_ss += ea * ea;
                self.alt_max = self.alt_max.max(ea.abs());
            }
        }
    }
}

/// Effort, saturation, roll and actuator reversals over the whole run.
fn effort(rows: &[Row], p: &AirshipParams, t0: f64, m: &mut Vec<(String, f64)>) {
    // Effort, saturation, roll, reversals.
    let (mut effort, mut sat) = (0.0, 0.0);
    let mut ext = [(0.0f64, 0i8); 12];
    let mut reversals = [0usize; 12];
    let (mut max_roll, mut max_p): (f64, f64) = (0.0, 0.0);
    for (k, r) in rows.iter().enumerate() {
        let dt = rows.get(k + 1).map_or(0.0, |n| n.t - r.t);
        let n = normalised(&r.cmd, p);
        effort += n.iter().map(|x| x * x).sum::<f64>() * dt;
        if n.iter().any(|x| x.abs() >= 0.99) {
            sat += dt;
        }
        let n = normalised(&r.act, p);
        max_roll = max_roll.max(r.roll.abs());
        max_p = max_p.max(r.roll_rate.abs());
        for a in 0..12 {
            let (e, dir) = &mut ext[a];
            if k == 0 {
                *e = n[a];
                continue;
            }
            let x = n[a];
            let up = x > *e;
            if *dir == 0 {
                if (x - *e).abs() > REVERSAL {
                    *dir = if up { 1 } else { -1 };
                    *e = x;
                }
            } else if (*dir > 0 && up) || (*dir < 0 && !up) {
                *e = x;
            } else if (x - *e).abs() > REVERSAL {
                reversals[a] += 1;
                *dir = -*dir;
                *e = x;
            }
        }
    }
    let minutes = (rows.last().map_or(0.0, |r| r.t) - t0) / 60.0;
    push(m, "control_effort", effort);
    push(m, "saturation_time_s", sat);
    push(m, "max_roll_deg", max_roll.to_degrees());
    push(m, "max_roll_rate_dps", max_p.to_degrees());
    let worst_rev = reversals.iter().copied().max().unwrap_or(0) as f64;
    push(
        m,
        "max_actuator_reversals_per_min",
        if minutes > 0.0 {
            worst_rev / minutes
        } else {
            f64::NAN
        },
    );
}

pub(crate) fn finish(
    ap: &AutopilotSpec,
    crit: &AirshipCriteria,
    rows: &[Row],
    p: &AirshipParams,
) -> Vec<(String, f64)> {
    let mut m = Vec::new();
    let Some(first) = rows.first() else {
        return m;
    };
    let home = first.pos;
    let g = &ap.gains;
    let transient = crit.turn_transient.unwrap_or(20.0);
    let n_steps = ap.steps.len();
    let (mut worst_v, mut worst_psi, mut worst_alt, mut worst_settle) =
        (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let mut timed_out = 0usize;
    let mut track = Track::default();
    let mut completed = 0usize;
    for (k, step) in ap.steps.iter().enumerate() {
        let code = BASE + k as u8;
        let s: Vec<&Row> = rows.iter().filter(|r| r.mode == code).collect();
        let Some(s0) = s.first().copied() else {
            // A step never flown leaves its kind's worst value without data: NaN, so a
            // criterion on it fails.
            match step {
                StepSpec::Airspeed { .. } => worst_v = f64::NAN,
                StepSpec::Heading { .. } => worst_psi = f64::NAN,
                StepSpec::Altitude { .. } | StepSpec::Hold { .. } | StepSpec::Loiter { .. } => {
                    worst_alt = f64::NAN
                }
                StepSpec::Mission { .. } => track.wp_miss = f64::NAN,
                StepSpec::ReturnToBase { .. } => {}
            }
            continue;
        };
        // A step has ended when the next one has begun.
        let next = rows.iter().find(|r| r.mode > code);
        if next.is_some() {
            completed += 1;
        }
        let targeted = matches!(
            step,
            StepSpec::Airspeed { .. } | StepSpec::Heading { .. } | StepSpec::Altitude { .. }
        );
        if targeted && next.is_some_and(|r| r.t - s0.t + 1e-9 >= g.timeout) {
            timed_out += 1;
        }
        let mut settle = |name: &str, ok: &dyn Fn(&Row) -> bool| {
            let t = settle_time(&s, ok);
            push(&mut m, &format!("step{k}_{name}_settle_s"), t);
            worst_settle = worst_settle.max(if t.is_nan() { f64::INFINITY } else { t });
        };
        match step {
            StepSpec::Airspeed { airspeed, .. } => {
                settle("airspeed", &|r: &Row| {
                    (r.airspeed - airspeed).abs() < g.airspeed_tol
                });
                let e = tail_mean(&s, g.settle, |r| (r.airspeed - airspeed).abs());
                push(&mut m, &format!("step{k}_airspeed_error_mps"), e);
                worst_v = nan_max(worst_v, e);
            }
            StepSpec::Heading { heading_deg, .. } => {
                let psi = heading_deg.to_radians();
                settle("heading", &|r: &Row| {
                    wrap(r.yaw - psi).abs() < g.heading_tol_deg.to_radians()
                });
                let e = tail_mean(&s, g.settle, |r| wrap(r.yaw - psi).abs().to_degrees());
                push(&mut m, &format!("step{k}_heading_error_deg"), e);
                worst_psi = nan_max(worst_psi, e);
            }
            StepSpec::Altitude { altitude } => {
                settle("altitude", &|r: &Row| {
                    (-r.pos.z - altitude).abs() < g.altitude_tol
                });
                let e = tail_mean(&s, g.settle, |r| (-r.pos.z - altitude).abs());
                push(&mut m, &format!("step{k}_altitude_error_m"), e);
                worst_alt = nan_max(worst_alt, e);
            }
            StepSpec::Mission { waypoints, .. } => {
                track.mission(k, &s, s0, waypoints, transient, &mut m);
            }
            StepSpec::ReturnToBase { .. } => {
                let last = s.last().copied().unwrap_or(s0);
                push(
                    &mut m,
                    &format!("step{k}_home_distance_m"),
                    (last.pos.x - home.x).hypot(last.pos.y - home.y),
                );
            }
            StepSpec::Hold { .. } | StepSpec::Loiter { .. } => {
                // Altitude held from the switch: its worst deviation after the transient.
                let alt0 = -s0.pos.z;
                let dev = s
                    .iter()
                    .filter(|r| r.t >= s0.t + transient)
                    .map(|r| (-r.pos.z - alt0).abs())
                    .fold(0.0, f64::max);
                push(&mut m, &format!("step{k}_altitude_deviation_m"), dev);
                worst_alt = nan_max(worst_alt, dev);
            }
        }
    }
    push(&mut m, "autopilot_steps", n_steps as f64);
    push(&mut m, "autopilot_steps_completed", completed as f64);
    push(&mut m, "autopilot_steps_timed_out", timed_out as f64);
    push(&mut m, "max_step_airspeed_error_mps", worst_v);
    push(&mut m, "max_step_heading_error_deg", worst_psi);
    push(&mut m, "max_step_altitude_error_m", worst_alt);
    push(&mut m, "max_settle_s", worst_settle);
    let has_mission = ap
        .steps
        .iter()
        .any(|s| matches!(s, StepSpec::Mission { .. }));
    if has_mission {
        let t = &track;
        push(&mut m, "max_waypoint_miss_m", t.wp_miss);
        let rms = |ss: f64| {
            if t.xt_n == 0 {
                f64::NAN
            } else {
                (ss / t.xt_n as f64).sqrt()
            }
        };
        push(&mut m, "mission_xtrack_rms_m", rms(t.xt_ss));
        push(&mut m, "mission_altitude_rms_m", rms(t.alt_ss));
        push(
            &mut m,
            "mission_altitude_max_m",
            if t.xt_n == 0 { f64::NAN } else { t.alt_max },
        );
    }
    effort(rows, p, first.t, &mut m);
    m
}
