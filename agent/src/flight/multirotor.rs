//! Multi-rotor flight software: guidance (consensus today) → geometric attitude control on
//! SE(3) (§3.1.2) → prioritised rotor allocation (eq. 3.12–3.13). The SE(3) and allocation
//! stages are the reusable part; the guidance stage says what acceleration to fly.
//! [`MultirotorFlight`] is pure given its inputs: the agent process and the in-process runner
//! call the same `update`.

use skein_core::math::{Quat, UnitQuat, Vec3};
use skein_core::msg::{
    Actuation, CmdMsg, LeaderMsg, Report, RigidSensed, ShareMsg, StateMsg, WIRE_VERSION,
};
use skein_core::scenario::Scenario;

use crate::control::allocation::Allocator;
use crate::control::se3::{Se3Controller, Se3Gains, Wrench};
use crate::guidance::consensus::ConsensusGuidance;

/// Internal signals of one update, for logging.
#[derive(Debug, Clone, Copy, Default)]
pub struct Signals {
    pub e_x: Vec3,
    pub e_v: Vec3,
    /// Commanded acceleration k_x e_x + k_v e_v (saturated), m/s².
    pub acc_cmd: Vec3,
    pub thrust: f64,
    /// Leader estimate was dead-reckoned this tick.
    pub leader_extrapolated: bool,
    /// ESO total-disturbance estimate d̂ (zero without the ESO), m/s².
    pub d_hat: Vec3,
}

/// SE(3) attitude control plus allocation, flown under consensus guidance.
pub struct MultirotorFlight {
    pub index: usize,
    pub guidance: ConsensusGuidance,
    se3: Se3Controller,
    alloc: Allocator,
    yaw: f64,
    /// Known acceleration applied over the last tick, g e3 − u (the ESO's input), m/s².
    applied: Vec3,
    pub signals: Signals,
    /// Its navigation filter, when it flies on on-board sensors.
    eskf: Option<crate::estimation::eskf::Eskf>,
}

impl MultirotorFlight {
    pub fn new(scn: &Scenario, index: usize) -> Self {
        let c = &scn.raw.control;
        // Its own model of the vehicle, never the world's: `[flight_vehicle]` over `[vehicle]`.
        let p = &scn.flight_vehicle;
        let j = skein_core::math::Mat3::from_fn(|r, k| p.inertia[r][k]);
        Self {
            index,
            guidance: ConsensusGuidance::new(scn, index),
            se3: Se3Controller {
                mass: p.mass,
                j,
                gains: Se3Gains {
                    tilt_max: c.tilt_max_deg.to_radians(),
                    u_z_min: c.thrust_min_g * skein_core::math::GRAVITY,
                    k_r: c.k_r,
                    k_omega: c.k_omega,
                    k_r_yaw: c.k_r_yaw,
                    k_omega_yaw: c.k_omega_yaw,
                },
            },
            alloc: Allocator::new(p),
            yaw: c.yaw_deg.to_radians(),
            applied: Vec3::zeros(),
            signals: Signals::default(),
            eskf: scn.raw.sensing.sensors().then(|| {
                crate::estimation::eskf::Eskf::new(
                    skein_models::sensors::SensorModel::for_grade(&scn.raw.sensing.gnss),
                    scn.raw.time.control_dt,
                )
            }),
        }
    }

    /// In-neighbours for `phase`.
    pub fn in_neighbours(&self, phase: usize) -> &[(usize, f64)] {
        self.guidance.nbhd.in_neighbours(phase)
    }

    pub fn pinned(&self, phase: usize) -> bool {
        self.guidance.nbhd.pinned(phase)
    }

    /// On on-board sensors, one step of the navigation filter: the estimate the flight
    /// software flies on in place of the (empty) sensed state, with the estimated position and
    /// velocity and their variances for the report. `None` without a filter: it flies on the
    /// sensed state. Call once per tick.
    pub fn navigate(&mut self, st: &StateMsg) -> Option<(RigidSensed, [f64; 6], [f64; 6])> {
        let (f, o) = (self.eskf.as_mut()?, st.sensors.as_ref()?);
        let sensed = f.step(o);
        let mut pv = [0.0; 6];
        pv[..3].copy_from_slice(&sensed.pos);
        pv[3..].copy_from_slice(&sensed.vel);
        Some((sensed, pv, f.pv_var()))
    }

    /// SE(3) attitude control and allocation for thrust-acceleration `u` (NED, m/s², eq. 4.5's
    /// virtual input): rotor speeds and the wrench. Records the specific force the allocated
    /// thrust produces, the ESO's known input next tick.
    pub fn actuate(&mut self, s: &RigidSensed, u: &Vec3) -> ([f64; 4], Wrench) {
        let q = UnitQuat::new_normalize(Quat::new(s.quat[0], s.quat[1], s.quat[2], s.quat[3]));
        let omega = Vec3::from(s.omega);
        let w = self.se3.update(u, self.yaw, &q, &omega);
        // Upset: the body axis more than 60° from the commanded one (e.g. after a stretch of
        // held commands while this process was stopped).
        let b3 = q.to_rotation_matrix() * skein_core::math::e3();
        let upset = b3.dot(&(w.r_c * skein_core::math::e3())) < 0.5;
        let (rpm, thrust) = self.alloc.rotor_speeds(w.thrust, &w.moment, upset);
        // The ESO's known input is the specific force the allocated rotor thrust produces at
        // the measured attitude, not the commanded u: attitude lag and the tilt, thrust and
        // rotor limits are then not mistaken for disturbance (which would feed back via d̂).
        self.applied =
            Vec3::new(0.0, 0.0, skein_core::math::GRAVITY) - b3 * (thrust / self.se3.mass);
        (rpm, w)
    }

    /// Body-rate control and allocation for collective thrust `f` (N, along −b3) and body
    /// rates `rates` (FRD, rad/s): the SE(3) controller's rate loop with Ω_c = `rates`,
    /// M = J(−k_Ω (Ω − Ω_c)) + Ω × JΩ.
    pub fn actuate_rates(&mut self, s: &RigidSensed, f: f64, rates: &Vec3) -> [f64; 4] {
        let q = UnitQuat::new_normalize(Quat::new(s.quat[0], s.quat[1], s.quat[2], s.quat[3]));
        let omega = Vec3::from(s.omega);
        let g = &self.se3.gains;
        let kw = Vec3::new(g.k_omega, g.k_omega, g.k_omega_yaw);
        let j = &self.se3.j;
        let m = j * (-kw.component_mul(&(omega - rates))) + omega.cross(&(j * omega));
        let (rpm, thrust) = self.alloc.rotor_speeds(f, &m, false);
        let b3 = q.to_rotation_matrix() * skein_core::math::e3();
        self.applied =
            Vec3::new(0.0, 0.0, skein_core::math::GRAVITY) - b3 * (thrust / self.se3.mass);
        rpm
    }

    /// The command and share for `act`, from the state flown on.
    pub fn command(&self, nav: &StateMsg, act: Actuation, report: Report) -> (CmdMsg, ShareMsg) {
        let s = &nav.sensed;
        let share = ShareMsg::new(nav.tick, self.index as u16, s.pos, s.vel);
        let cmd = CmdMsg {
            version: WIRE_VERSION,
            tick: nav.tick,
            agent: self.index as u16,
            act,
            share,
            report,
            request: skein_core::msg::Request::None,
            tag: 0,
        };
        (cmd, share)
    }

    /// One control tick. `shares` holds the share(k−1) of in-neighbours that contributed
    /// (any order); `leader` is leader(k) when heard.
    pub fn update(
        &mut self,
        st: &StateMsg,
        shares: &[ShareMsg],
        leader: Option<&LeaderMsg>,
    ) -> (CmdMsg, ShareMsg) {
        // On on-board sensors it flies on its own estimate: the rest of the flight software
        // sees the estimate where the sensed state would be.
        let est_st;
        let (nav, est, est_var) = match self.navigate(st) {
            Some((sensed, pv, var)) => {
                est_st = StateMsg { sensed, ..*st };
                (&est_st, pv, var)
            }
            None => (st, [0.0; 6], [0.0; 6]),
        };
        if nav.docked {
            // Riding on a host: motors stopped, guidance not running; it starts at release.
            return self.command(nav, Actuation::Rotors([0.0; 4]), Report::default());
        }
        let g = self.guidance.update(nav, shares, leader, &self.applied);
        let (u, acc, ex, ev, d_hat) = (g.u, g.acc, g.e_x, g.e_v, g.d_hat);
        let (rpm, w) = self.actuate(&nav.sensed, &u);
        self.signals = Signals {
            e_x: ex,
            e_v: ev,
            acc_cmd: acc,
            thrust: w.thrust,
            leader_extrapolated: g.leader_extrapolated,
            d_hat,
        };
        let report = Report {
            acc_cmd: acc.into(),
            d_hat: d_hat.into(),
            e_x: ex.into(),
            e_v: ev.into(),
            est,
            est_var,
            e_r: w.e_r.into(),
        };
        self.command(nav, Actuation::Rotors(rpm), report)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scenario(extra_control: &str) -> Scenario {
        let root = concat!(env!("CARGO_MANIFEST_DIR"), "/..");
        let path = std::path::Path::new(root).join("scenarios/demo/hover8.toml");
        let src = std::fs::read_to_string(&path).unwrap().replace(
            "law = \"consensus\"",
            &format!("law = \"consensus\"\n{extra_control}"),
        );
        Scenario::parse(&src, &path).unwrap()
    }

    fn state(pos: [f64; 3]) -> StateMsg {
        StateMsg {
            version: WIRE_VERSION,
            tick: 1,
            t: 0.01,
            phase: 0,
            leader_ok: false,
            contributed: Default::default(),
            sensed: RigidSensed {
                pos,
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

    /// A vehicle the proximity sensor sees inside the avoidance radius pushes the agent straight
    /// away from it; outside it, or with avoidance off, the command is the plain consensus one.
    #[test]
    fn avoidance_pushes_apart_only_when_close() {
        let acc = |extra: &str, gap: f64| {
            let scn = scenario(extra);
            let mut f = MultirotorFlight::new(&scn, 1);
            // uav2 sits at its slot (0, 2, -10); uav3 is `gap` metres East of it, also at rest.
            let nb = ShareMsg {
                version: WIRE_VERSION,
                tick: 0,
                agent: 2,
                pos: [0.0, 2.0 + gap, -10.0],
                vel: [0.0; 3],
            };
            let mut st = state([0.0, 2.0, -10.0]);
            st.nearby.n = 1;
            st.nearby.rel[0] = [0.0, gap, 0.0];
            f.update(&st, &[nb], None);
            f.signals.acc_cmd
        };
        let base = acc("", 0.5);
        let near = acc("avoid_radius = 1.5\nk_avoid = 4.0", 0.5);
        let far = acc("avoid_radius = 1.5\nk_avoid = 4.0", 2.0);
        // The consensus part toward the vehicle (+y) is removed, then the barrier pushes
        // 4 (1.5/0.5 − 1) = 8 m/s² toward −y; the other axes are untouched.
        let expect = Vec3::new(base.x, base.y.min(0.0) - 8.0, base.z);
        assert!((near - expect).norm() < 1e-9, "{near} vs {expect}");
        let base_far = acc("", 2.0);
        assert!((far - base_far).norm() < 1e-12);
    }
}
