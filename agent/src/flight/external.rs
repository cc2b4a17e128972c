//! Flight software whose decisions come from outside Rust — a Python policy in the PettingZoo
//! environment, or a Python controller joining a distributed run. Each tick it takes one
//! action and flies it through the vehicle's own control stack, the same code the Rust flight
//! software flies ([`MultirotorFlight::actuate`] and its allocation):
//!
//! - `acceleration`: a commanded acceleration a (NED, m/s²) → u = g e3 − a → SE(3) control →
//!   rotor allocation, at the vehicle's configured heading;
//! - `thrust_rates`: collective thrust (N) and body rates (FRD, rad/s) → the SE(3) rate loop →
//!   allocation;
//! - `rotors`: rotor speeds (rpm), straight to the motors.
//!
//! An airship takes its 12 actuators (eq. 3.18 order: thrusts N, tilts rad, fins rad) in every
//! abstraction: it has no multi-rotor control stack to fly through.

use skein_core::math::{Vec3, GRAVITY};
use skein_core::msg::{Actuation, AirshipAct, CmdMsg, Report, ShareMsg, StateMsg, WIRE_VERSION};
use skein_core::scenario::{Scenario, VehicleKind};
use skein_core::SkeinError;

use super::multirotor::MultirotorFlight;

/// How an external policy commands a vehicle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ActionKind {
    Acceleration,
    ThrustRates,
    Rotors,
}

impl ActionKind {
    pub fn parse(s: &str) -> Result<Self, SkeinError> {
        Ok(match s {
            "acceleration" => Self::Acceleration,
            "thrust_rates" => Self::ThrustRates,
            "rotors" => Self::Rotors,
            _ => {
                return Err(SkeinError::Other(format!(
                "unknown action {s:?}: expected \"acceleration\", \"thrust_rates\" or \"rotors\""
            )))
            }
        })
    }
}

/// Body rates an external `thrust_rates` action may ask for, rad/s: about 2.5 × the rate the
/// attitude loop itself reaches on a 30° step (k_Ω = 8/s), so a policy can fly every manoeuvre
/// the Rust stack flies with room to spare.
const RATE_MAX: f64 = 6.0;

enum Vehicle {
    Multirotor(Box<MultirotorFlight>),
    Airship,
}

/// One externally commanded vehicle.
pub struct ExternalFlight {
    index: usize,
    kind: ActionKind,
    vehicle: Vehicle,
    low: Vec<f64>,
    high: Vec<f64>,
    /// The navigation estimate of the current tick, with its report part.
    nav: Option<(StateMsg, [f64; 6], [f64; 6])>,
}

impl ExternalFlight {
    /// Agent `index` of `scn`, commanded by `kind` actions. Bounds come from the agent's own
    /// parameter set (`[flight_vehicle]`, the airship's flight model), never the world's.
    pub fn new(scn: &Scenario, index: usize, kind: ActionKind) -> Result<Self, SkeinError> {
        if index >= scn.n_agents() {
            return Err(SkeinError::Other(format!("no agent {index}")));
        }
        let (vehicle, low, high) = match scn.kinds[index] {
            VehicleKind::Airship => {
                let spec = scn.raw.airship.as_ref().ok_or_else(|| {
                    SkeinError::Other("an airship node needs an [airship] section".into())
                })?;
                let p = skein_models::airship::AirshipParams::from_spec(
                    spec.flight_model.as_ref().unwrap_or(&spec.model),
                );
                let mut high = vec![p.thrust_max; 4];
                high.extend([p.tilt_max; 4]);
                high.extend([p.fin_max; 4]);
                let low = high.iter().map(|h| -h).collect();
                (Vehicle::Airship, low, high)
            }
            _ => {
                let p = &scn.flight_vehicle;
                let f_max = 4.0 * p.k_f * p.max_rpm * p.max_rpm;
                let (low, high) = match kind {
                    // ±g per axis: beyond it the SE(3) stage's tilt and thrust limits saturate.
                    ActionKind::Acceleration => (vec![-GRAVITY; 3], vec![GRAVITY; 3]),
                    ActionKind::ThrustRates => (
                        vec![0.0, -RATE_MAX, -RATE_MAX, -RATE_MAX],
                        vec![f_max, RATE_MAX, RATE_MAX, RATE_MAX],
                    ),
                    ActionKind::Rotors => (vec![0.0; 4], vec![p.max_rpm; 4]),
                };
                (
                    Vehicle::Multirotor(Box::new(MultirotorFlight::new(scn, index))),
                    low,
                    high,
                )
            }
        };
        Ok(Self {
            index,
            kind,
            vehicle,
            low,
            high,
            nav: None,
        })
    }

    pub fn kind(&self) -> ActionKind {
        self.kind
    }

    /// Action bounds, per component.
    pub fn bounds(&self) -> (&[f64], &[f64]) {
        (&self.low, &self.high)
    }

    pub fn action_dim(&self) -> usize {
        self.low.len()
    }

    /// Start a tick: the state this vehicle flies on (its sensed state, or on on-board sensors
    /// its own estimate). Call once per tick, before [`Self::act`].
    pub fn observe(&mut self, st: &StateMsg) -> &StateMsg {
        let nav = match &mut self.vehicle {
            Vehicle::Multirotor(f) => match f.navigate(st) {
                Some((sensed, pv, var)) => (StateMsg { sensed, ..*st }, pv, var),
                None => (*st, [0.0; 6], [0.0; 6]),
            },
            Vehicle::Airship => (*st, [0.0; 6], [0.0; 6]),
        };
        &self.nav.insert(nav).0
    }

    /// The state observed this tick (until [`Self::act`] takes it).
    pub fn nav(&self) -> Option<&StateMsg> {
        self.nav.as_ref().map(|n| &n.0)
    }

    /// Every actuator off (a vehicle whose episode ended falls; the airship drifts): rotor
    /// speeds zero, or the airship's thrusts, tilts and fins zero.
    pub fn cut(&mut self) -> Result<(CmdMsg, ShareMsg), SkeinError> {
        match &self.vehicle {
            Vehicle::Airship => self.act(&[0.0; 12]),
            Vehicle::Multirotor(f) => {
                let (nav, _, _) = self
                    .nav
                    .take()
                    .ok_or_else(|| SkeinError::Other("cut() before observe() this tick".into()))?;
                Ok(f.command(&nav, Actuation::Rotors([0.0; 4]), Report::default()))
            }
        }
    }

    /// The command for `action` (clamped to the bounds) on this tick's observed state.
    /// A non-finite action is an error: it never reaches the world.
    pub fn act(&mut self, action: &[f64]) -> Result<(CmdMsg, ShareMsg), SkeinError> {
        if action.len() != self.low.len() {
            return Err(SkeinError::Other(format!(
                "agent {}: action has {} values, expected {}",
                self.index,
                action.len(),
                self.low.len()
            )));
        }
        if let Some(k) = action.iter().position(|a| !a.is_finite()) {
            return Err(SkeinError::Other(format!(
                "agent {}: action[{k}] is {}",
                self.index, action[k]
            )));
        }
        let (nav, est, est_var) = self
            .nav
            .take()
            .ok_or_else(|| SkeinError::Other("act() before observe() this tick".into()))?;
        let mut a = [0.0; 12];
        for (k, v) in action.iter().enumerate() {
            a[k] = v.clamp(self.low[k], self.high[k]);
        }
        Ok(match &mut self.vehicle {
            Vehicle::Airship => {
                let s = &nav.sensed;
                let share = ShareMsg::new(nav.tick, self.index as u16, s.pos, s.vel);
                let cmd = CmdMsg {
                    version: WIRE_VERSION,
                    tick: nav.tick,
                    agent: self.index as u16,
                    act: Actuation::Airship(AirshipAct {
                        act: a,
                        mode: 0,
                        leg: 0,
                    }),
                    share,
                    report: Report::default(),
                    request: skein_core::msg::Request::None,
                    tag: 0,
                };
                (cmd, share)
            }
            Vehicle::Multirotor(f) => {
                if nav.docked {
                    return Ok(f.command(&nav, Actuation::Rotors([0.0; 4]), Report::default()));
                }
                let mut report = Report {
                    est,
                    est_var,
                    ..Default::default()
                };
                let rpm = match self.kind {
                    ActionKind::Acceleration => {
                        let acc = Vec3::new(a[0], a[1], a[2]);
                        let u = Vec3::new(0.0, 0.0, GRAVITY) - acc;
                        let (rpm, w) = f.actuate(&nav.sensed, &u);
                        report.acc_cmd = acc.into();
                        report.e_r = w.e_r.into();
                        rpm
                    }
                    ActionKind::ThrustRates => {
                        f.actuate_rates(&nav.sensed, a[0], &Vec3::new(a[1], a[2], a[3]))
                    }
                    ActionKind::Rotors => [a[0], a[1], a[2], a[3]],
                };
                f.command(&nav, Actuation::Rotors(rpm), report)
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use skein_core::msg::RigidSensed;

    fn hover8() -> Scenario {
        let root = concat!(env!("CARGO_MANIFEST_DIR"), "/..");
        Scenario::load(&std::path::Path::new(root).join("scenarios/demo/hover8.toml")).unwrap()
    }

    fn level(tick: u64) -> StateMsg {
        StateMsg {
            version: WIRE_VERSION,
            tick,
            t: tick as f64 * 0.01,
            phase: 0,
            leader_ok: false,
            contributed: Default::default(),
            sensed: RigidSensed {
                pos: [0.0, 0.0, -10.0],
                vel: [0.0; 3],
                quat: [1.0, 0.0, 0.0, 0.0],
                omega: [0.0; 3],
                air_vel: [0.0; 3],
            },
            leader: None,
            n_shares: 0,
            nearby: Default::default(),
            docked: false,
            agl: 10.0,
            cable: None,
            sensors: None,
            chain: None,
        }
    }

    /// A zero acceleration command on a level vehicle is hover: four equal rotor speeds whose
    /// thrust k_F ω² sums to m g (the flight model's own mass and k_F).
    #[test]
    fn zero_acceleration_is_hover_thrust() {
        let scn = hover8();
        let mut f = ExternalFlight::new(&scn, 0, ActionKind::Acceleration).unwrap();
        f.observe(&level(1));
        let (cmd, share) = f.act(&[0.0, 0.0, 0.0]).unwrap();
        let Actuation::Rotors(w) = cmd.act else {
            panic!("{:?}", cmd.act)
        };
        let p = &scn.flight_vehicle;
        let thrust: f64 = w.iter().map(|w| p.k_f * w * w).sum();
        assert!(
            (thrust - p.mass * GRAVITY).abs() < 1e-9 * thrust,
            "{thrust}"
        );
        assert!(w.iter().all(|x| (x - w[0]).abs() < 1e-9), "{w:?}");
        assert_eq!(share.pos, [0.0, 0.0, -10.0]);
    }

    /// The thrust-and-rates action at zero rates on a still vehicle gives the asked thrust
    /// and no moment; a yaw-rate demand speeds up the rotors that yaw it that way.
    #[test]
    fn thrust_rates_give_thrust_and_moment() {
        let scn = hover8();
        let p = scn.flight_vehicle;
        let mut f = ExternalFlight::new(&scn, 0, ActionKind::ThrustRates).unwrap();
        f.observe(&level(1));
        let (cmd, _) = f.act(&[12.0, 0.0, 0.0, 0.0]).unwrap();
        let w = cmd.act.values().to_vec();
        let thrust: f64 = w.iter().map(|w| p.k_f * w * w).sum();
        assert!((thrust - 12.0).abs() < 1e-9, "{thrust}");
        f.observe(&level(2));
        let (cmd, _) = f.act(&[12.0, 0.0, 0.0, 1.0]).unwrap();
        let y = cmd.act.values().to_vec();
        assert!(y.iter().zip(&w).any(|(a, b)| (a - b).abs() > 1.0), "{y:?}");
    }

    /// Out-of-range actions are clamped to the bounds; a NaN is refused; act() needs observe().
    #[test]
    fn bounds_and_refusals() {
        let scn = hover8();
        let mut f = ExternalFlight::new(&scn, 0, ActionKind::Rotors).unwrap();
        assert!(f.act(&[1.0; 4]).is_err(), "act before observe");
        f.observe(&level(1));
        let (cmd, _) = f.act(&[-5.0, 1e9, 3000.0, 3000.0]).unwrap();
        assert_eq!(
            cmd.act.values(),
            &[0.0, scn.flight_vehicle.max_rpm, 3000.0, 3000.0]
        );
        f.observe(&level(2));
        assert!(f.act(&[f64::NAN, 0.0, 0.0, 0.0]).is_err());
        f.observe(&level(3));
        assert!(f.act(&[0.0; 3]).is_err(), "wrong length");
    }
}
