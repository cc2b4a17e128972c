//! The autopilot modes of dissertation Table 3.2 (§3.2.1.4): hold, airspeed change (sigmoid
//! command), heading change (constant-yaw-rate turn, then PD), altitude change (PD), loiter,
//! mission (proportional navigation, §3.2.1.4.2) and return-to-base. Each mode turns the
//! navigation state into the demand the inner loop flies: airspeed, yaw rate ψ̇ and climb rate
//! ż (NED, negative climbs), which are also the LQR's scheduling variables (§3.2.1.3).

use skein_core::math::Vec3;
use skein_core::scenario_autopilot::{AutopilotGains, AutopilotSpec, StepSpec};

/// Outside this heading error the heading mode turns at the constant rate V/R_d (Table 3.2).
const TURN_ZONE: f64 = 15.0 * std::f64::consts::PI / 180.0;

/// What the autopilot needs of the vehicle: its own sensed state.
#[derive(Debug, Clone, Copy)]
pub struct Nav {
    pub t: f64,
    /// The CG, NED, m.
    pub pos: Vec3,
    /// Inertial velocity of the CG, NED, m/s.
    pub vel: Vec3,
    /// ‖v_B/W‖, m/s.
    pub airspeed: f64,
    /// ψ and ψ̇, rad and rad/s.
    pub yaw: f64,
    pub yaw_rate: f64,
}

/// The demand for the inner loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Demand {
    /// m/s.
    pub airspeed: f64,
    /// ψ̇, rad/s.
    pub yaw_rate: f64,
    /// ż, NED, m/s.
    pub climb_rate: f64,
    /// Step index and, in a mission step, the waypoint flown to.
    pub step: usize,
    pub leg: usize,
}

pub use skein_core::math::wrap_pi as wrap;

/// The sigmoid airspeed command of Table 3.2: from `v0` to `v1` centred 5τ after the switch.
pub fn sigmoid(v0: f64, v1: f64, tau: f64, since: f64) -> f64 {
    v0 + (v1 - v0) / (1.0 + (-(since - 5.0 * tau) / tau).exp())
}

/// PN yaw-rate command (§3.2.1.4.2): ψ̇ = −N ‖v_I‖ sin(ψ_v − ψ_LOS) / ‖R_LOS,xy‖, for a
/// waypoint ahead. For one behind (|ψ_v − ψ_LOS| > 90°, where the sine falls back to zero and
/// PN would fly away) the turn toward the line of sight at `r_max`.
pub fn pn_yaw_rate(n: f64, pos: &Vec3, vel: &Vec3, target: &Vec3, r_max: f64) -> f64 {
    let los = target - pos;
    let r = (los.x * los.x + los.y * los.y).sqrt().max(1.0);
    let v = (vel.x * vel.x + vel.y * vel.y).sqrt();
    let psi_v = vel.y.atan2(vel.x);
    let psi_los = los.y.atan2(los.x);
    let e = wrap(psi_v - psi_los);
    if e.abs() > std::f64::consts::FRAC_PI_2 {
        return -e.signum() * r_max;
    }
    -n * v * e.sin() / r
}

pub struct Autopilot {
    steps: Vec<StepSpec>,
    g: AutopilotGains,
    step: usize,
    leg: usize,
    t_switch: f64,
    /// Airspeed, heading and altitude at the switch (the held values of Table 3.2).
    hold_v: f64,
    hold_psi: f64,
    hold_alt: f64,
    /// Home: the CG at the first update, NED.
    home: Option<Vec3>,
    settled_since: Option<f64>,
    yaw_rate_prev: f64,
}

impl Autopilot {
    pub fn new(spec: &AutopilotSpec) -> Self {
        Self {
            steps: spec.steps.clone(),
            g: spec.gains.clone(),
            step: 0,
            leg: 0,
            t_switch: 0.0,
            hold_v: spec.initial_airspeed,
            hold_psi: 0.0,
            hold_alt: 0.0,
            home: None,
            settled_since: None,
            yaw_rate_prev: 0.0,
        }
    }

    pub fn step_index(&self) -> usize {
        self.step
    }

    fn enter(&mut self, k: usize, nav: &Nav) {
        self.step = k;
        self.leg = 0;
        self.t_switch = nav.t;
        self.hold_v = nav.airspeed;
        self.hold_psi = nav.yaw;
        self.hold_alt = -nav.pos.z;
        self.settled_since = None;
        tracing::info!(
            "autopilot step {k} ({}) at t = {:.1} s",
            self.steps.get(k).map_or("hold (end)", |s| s.name()),
            nav.t
        );
    }

    /// Heading PD on `psi_d` (inside the turn zone) or a constant-rate turn (outside).
    fn heading_rate(&self, nav: &Nav, psi_d: f64, radius: f64, direction: i8) -> f64 {
        let e = wrap(psi_d - nav.yaw);
        if e.abs() >= TURN_ZONE {
            let d = if direction == 0 {
                e.signum()
            } else {
                direction as f64
            };
            d * nav.airspeed / radius
        } else {
            self.g.k_psi * e - self.g.kd_psi * nav.yaw_rate
        }
    }

    fn altitude_rate(&self, nav: &Nav, alt_d: f64) -> f64 {
        let z_d = -alt_d;
        (self.g.k_alt * (z_d - nav.pos.z) - self.g.kd_alt * nav.vel.z)
            .clamp(-self.g.climb_max, self.g.climb_max)
    }

    /// Track `ok` held for `settle` s; true once it has.
    fn settled(&mut self, t: f64, ok: bool) -> bool {
        if !ok {
            self.settled_since = None;
            return false;
        }
        let s = *self.settled_since.get_or_insert(t);
        t - s >= self.g.settle
    }

    /// One tick: the demand, advancing through the steps.
    pub fn update(&mut self, nav: &Nav, dt: f64) -> Demand {
        // The first update: home is here, and step 0 starts.
        if self.home.is_none() {
            self.home = Some(nav.pos);
            self.enter(0, nav);
        }
        let home = self.home.unwrap_or(nav.pos);
        let since = nav.t - self.t_switch;
        // Only a step with a target times out: a mission or return ends at its waypoint.
        let targeted = matches!(
            self.steps.get(self.step),
            Some(&StepSpec::Airspeed { .. } | StepSpec::Heading { .. } | StepSpec::Altitude { .. })
        );
        let timed_out = targeted && since >= self.g.timeout;
        // Holding a heading: PD inside the turn zone, the fastest turn (a 1 m radius, clamped
        // to the yaw-rate limit below) outside it.
        let hold_turn = |me: &Self| me.heading_rate(nav, me.hold_psi, 1.0, 0);
        let r_max = self.g.yaw_rate_max_deg.to_radians();
        // Taken for the match (no clone of a mission's waypoints per tick), put back after it.
        let steps = std::mem::take(&mut self.steps);
        let (v_c, r_c, zd_c, done) = match steps.get(self.step) {
            None => (
                self.hold_v,
                hold_turn(self),
                self.altitude_rate(nav, self.hold_alt),
                false,
            ),
            Some(&StepSpec::Hold { duration }) => (
                self.hold_v,
                hold_turn(self),
                self.altitude_rate(nav, self.hold_alt),
                since >= duration,
            ),
            Some(&StepSpec::Airspeed { airspeed, tau }) => {
                let ok = (nav.airspeed - airspeed).abs() < self.g.airspeed_tol;
                let done = since >= 10.0 * tau && self.settled(nav.t, ok);
                (
                    sigmoid(self.hold_v, airspeed, tau, since),
                    hold_turn(self),
                    self.altitude_rate(nav, self.hold_alt),
                    done,
                )
            }
            Some(&StepSpec::Heading {
                heading_deg,
                radius,
                direction,
            }) => {
                let psi_d = heading_deg.to_radians();
                let ok = wrap(psi_d - nav.yaw).abs() < self.g.heading_tol_deg.to_radians();
                let done = self.settled(nav.t, ok);
                (
                    self.hold_v,
                    self.heading_rate(nav, psi_d, radius, direction),
                    self.altitude_rate(nav, self.hold_alt),
                    done,
                )
            }
            Some(&StepSpec::Altitude { altitude }) => {
                let ok = (-nav.pos.z - altitude).abs() < self.g.altitude_tol;
                let done = self.settled(nav.t, ok);
                (
                    self.hold_v,
                    hold_turn(self),
                    self.altitude_rate(nav, altitude),
                    done,
                )
            }
            Some(&StepSpec::Loiter {
                radius,
                direction,
                duration,
            }) => (
                self.hold_v,
                direction as f64 * nav.airspeed / radius,
                self.altitude_rate(nav, self.hold_alt),
                since >= duration,
            ),
            Some(StepSpec::Mission {
                airspeed,
                waypoints,
            }) => {
                let w = waypoints[self.leg.min(waypoints.len() - 1)];
                let target = Vec3::new(w[0], w[1], -w[2]);
                let d = ((target.x - nav.pos.x).powi(2) + (target.y - nav.pos.y).powi(2)).sqrt();
                let mut done = false;
                if d < self.g.acceptance_radius {
                    if self.leg + 1 >= waypoints.len() {
                        done = true;
                    } else {
                        self.leg += 1;
                        tracing::info!("waypoint {} reached at t = {:.1} s", self.leg, nav.t);
                    }
                }
                (
                    sigmoid(self.hold_v, *airspeed, 2.0, since),
                    pn_yaw_rate(self.g.pn_n, &nav.pos, &nav.vel, &target, r_max),
                    self.altitude_rate(nav, w[2]),
                    done,
                )
            }
            Some(&StepSpec::ReturnToBase { airspeed }) => {
                let target = Vec3::new(home.x, home.y, -self.hold_alt);
                let d = ((target.x - nav.pos.x).powi(2) + (target.y - nav.pos.y).powi(2)).sqrt();
                (
                    sigmoid(self.hold_v, airspeed, 2.0, since),
                    pn_yaw_rate(self.g.pn_n, &nav.pos, &nav.vel, &target, r_max),
                    self.altitude_rate(nav, self.hold_alt),
                    d < self.g.acceptance_radius,
                )
            }
        };
        self.steps = steps;
        let mut r_c = r_c.clamp(-r_max, r_max);
        if self.g.yaw_accel_max_deg > 0.0 {
            let a = self.g.yaw_accel_max_deg.to_radians() * dt;
            r_c = self.yaw_rate_prev + (r_c - self.yaw_rate_prev).clamp(-a, a);
        }
        self.yaw_rate_prev = r_c;
        let out = Demand {
            airspeed: v_c,
            yaw_rate: r_c,
            climb_rate: zd_c,
            step: self.step,
            leg: self.leg,
        };
        if self.step < self.steps.len() && (done || timed_out) {
            if timed_out && !done {
                tracing::warn!(
                    "autopilot step {} ({}) timed out after {:.0} s",
                    self.step,
                    self.steps[self.step].name(),
                    since
                );
            }
            self.enter(self.step + 1, nav);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sigmoid_runs_from_start_to_target_centred_at_five_tau() {
        assert!((sigmoid(6.0, 10.0, 2.0, 0.0) - 6.0).abs() < 0.03);
        assert!((sigmoid(6.0, 10.0, 2.0, 10.0) - 8.0).abs() < 1e-12);
        assert!((sigmoid(6.0, 10.0, 2.0, 20.0) - 10.0).abs() < 0.03);
    }

    #[test]
    fn pn_turns_toward_the_line_of_sight() {
        // Flying north, target to the north-east: turn right (ψ̇ > 0 in NED).
        let r = pn_yaw_rate(
            5.0,
            &Vec3::zeros(),
            &Vec3::new(10.0, 0.0, 0.0),
            &Vec3::new(100.0, 100.0, 0.0),
            0.2,
        );
        assert!(r > 0.0);
        // Behind and to the left: the full-rate turn left, not PN's vanishing sine.
        let r = pn_yaw_rate(
            5.0,
            &Vec3::zeros(),
            &Vec3::new(10.0, 0.0, 0.0),
            &Vec3::new(-100.0, -1.0, 0.0),
            0.2,
        );
        assert_eq!(r, -0.2);
        // On the line of sight: no turn.
        let r = pn_yaw_rate(
            5.0,
            &Vec3::zeros(),
            &Vec3::new(10.0, 0.0, 0.0),
            &Vec3::new(100.0, 0.0, 0.0),
            0.2,
        );
        assert!(r.abs() < 1e-12);
    }

    fn nav(t: f64, yaw: f64) -> Nav {
        Nav {
            t,
            pos: Vec3::new(0.0, 0.0, -50.0),
            vel: Vec3::new(10.0, 0.0, 0.0),
            airspeed: 10.0,
            yaw,
            yaw_rate: 0.0,
        }
    }

    #[test]
    fn heading_step_turns_at_v_over_r_then_settles_and_ends() {
        let spec = AutopilotSpec {
            initial_airspeed: 10.0,
            steps: vec![StepSpec::Heading {
                heading_deg: 90.0,
                radius: 100.0,
                direction: 0,
            }],
            gains: AutopilotGains::default(),
        };
        let mut ap = Autopilot::new(&spec);
        let d = ap.update(&nav(0.0, 0.0), 0.02);
        assert!((d.yaw_rate - 0.1).abs() < 1e-12, "V/R = 0.1 rad/s");
        assert_eq!(d.step, 0);
        // On the heading for longer than `settle`: the step ends.
        let mut t = 1.0;
        while t < 8.0 {
            ap.update(&nav(t, std::f64::consts::FRAC_PI_2), 0.02);
            t += 0.02;
        }
        assert_eq!(ap.step_index(), 1);
    }
}
