//! A carrier's flight software (`flight = "carrier"`): the suspended-payload chain of
//! `control/payload.rs` → SE(3) attitude control → rotor allocation. It flies on what it
//! senses (its own state, its payload's pose and rate) and what it knows beforehand (the
//! payload's desired trajectory, the team's parameters): the distributed controller of
//! Remark 4.1.6. Which carriers are still flying it learns from the world's roster: a
//! carrier whose command has not reached the world for `lost_after` s (the world drops it
//! when its liveliness token goes) is out, and the tensions are re-solved without it.

use skein_core::math::{Mat3, Quat, UnitQuat, Vec3, GRAVITY};
use skein_core::msg::{Actuation, CmdMsg, ShareMsg, StateMsg, WIRE_VERSION};
use skein_core::scenario::Scenario;
use skein_core::scenario_payload::PayloadTrajectory;
use skein_core::SkeinError;
use skein_models::dynamics::{slung, team};

use crate::control::allocation::Allocator;
use crate::control::payload::{CarrierModel, PayloadLaw, PayloadSignals, PayloadState};
use crate::control::se3::{Se3Controller, Se3Gains};

pub struct CarrierFlight {
    pub index: usize,
    /// The team's agents, in cable order.
    agents: Vec<usize>,
    pub law: PayloadLaw,
    traj: PayloadTrajectory,
    se3: Se3Controller,
    alloc: Allocator,
    yaw: f64,
    /// Per carrier: the last tick its command reached the world.
    heard: Vec<u64>,
    lost_ticks: u64,
    alive: Vec<bool>,
    pub signals: PayloadSignals,
}

impl CarrierFlight {
    pub fn new(scn: &Scenario, index: usize) -> Result<Self, SkeinError> {
        let pc = scn
            .raw
            .payload_control
            .as_ref()
            .ok_or_else(|| SkeinError::Other("a carrier needs [payload_control]".into()))?;
        let t = super::cable_team(scn, index, "a carrier")?;
        let me = t
            .agents
            .iter()
            .position(|&a| a == index)
            .expect("found above");
        // Its own model of the team, from its own vehicle parameters.
        let p = &scn.flight_vehicle;
        let j = Mat3::from_fn(|r, c| p.inertia[r][c]);
        let vm = slung::VehicleMass {
            mass: p.mass,
            inertia: j,
        };
        let (sys, _) = team::build(&t.spec, &vm, Vec3::zeros(), GRAVITY)
            .map_err(|e| SkeinError::Other(format!("cable team model: {e}")))?;
        let spec = &t.spec;
        let model = CarrierModel {
            m_q: p.mass,
            m_l: spec.links as f64 * spec.link_mass,
            length: spec.length,
            m_p: spec.payload.mass,
            j_p: spec
                .payload
                .inertia
                .map(|d| Mat3::from_diagonal(&Vec3::from(d))),
            attach: sys.cables.iter().map(|c| c.attach).collect(),
            g: GRAVITY,
        };
        let dt = scn.raw.time.control_dt;
        let c = &scn.raw.control;
        let m = t.agents.len();
        Ok(Self {
            index,
            agents: t.agents.clone(),
            law: PayloadLaw::new(model, me, pc, dt),
            traj: pc.trajectory,
            se3: Se3Controller {
                mass: p.mass,
                j,
                gains: Se3Gains {
                    tilt_max: c.tilt_max_deg.to_radians(),
                    u_z_min: c.thrust_min_g * GRAVITY,
                    k_r: c.k_r,
                    k_omega: c.k_omega,
                    k_r_yaw: c.k_r_yaw,
                    k_omega_yaw: c.k_omega_yaw,
                },
            },
            alloc: Allocator::new(p),
            yaw: pc.yaw_deg.to_radians(),
            heard: vec![0; m],
            lost_ticks: (pc.lost_after / dt).ceil().max(1.0) as u64,
            alive: vec![true; m],
            signals: PayloadSignals::default(),
        })
    }

    /// The carriers it counts as flying this tick.
    pub fn alive(&self) -> &[bool] {
        &self.alive
    }

    pub fn update(&mut self, st: &StateMsg) -> (CmdMsg, ShareMsg) {
        let s = &st.sensed;
        let share = ShareMsg::new(st.tick, self.index as u16, s.pos, s.vel);
        for (c, &a) in self.agents.iter().enumerate() {
            if a == self.index || st.contributed.contains(a) || st.tick <= self.lost_ticks {
                self.heard[c] = st.tick;
            }
            self.alive[c] = st.tick - self.heard[c] < self.lost_ticks;
        }
        let q = UnitQuat::new_normalize(Quat::new(s.quat[0], s.quat[1], s.quat[2], s.quat[3]));
        let omega = Vec3::from(s.omega);
        let (act, e_r) = match &st.cable {
            Some(c) => {
                let pq = c.payload_quat;
                let payload = PayloadState {
                    x: Vec3::from(c.payload_pos),
                    v: Vec3::from(c.payload_vel),
                    r: *UnitQuat::new_normalize(Quat::new(pq[0], pq[1], pq[2], pq[3]))
                        .to_rotation_matrix()
                        .matrix(),
                    w: Vec3::from(c.payload_rate),
                };
                let d = self.traj.sample(st.t);
                self.signals = self.law.update(
                    &Vec3::from(s.pos),
                    &Vec3::from(s.vel),
                    &payload,
                    &d,
                    &self.alive,
                );
                // v̇ = g e3 − u: the thrust-acceleration is −f_Qd / m_Q.
                let u = -self.signals.f_d / self.se3.mass;
                let w = self.se3.update(&u, self.yaw, &q, &omega);
                let b3 = q.to_rotation_matrix() * skein_core::math::e3();
                let upset = b3.dot(&(w.r_c * skein_core::math::e3())) < 0.5;
                let (rpm, _) = self.alloc.rotor_speeds(w.thrust, &w.moment, upset);
                (Actuation::Rotors(rpm), w.e_r)
            }
            // Not on a cable after all: nothing to fly by; motors off.
            None => (Actuation::Rotors([0.0; 4]), Vec3::zeros()),
        };
        let sg = &self.signals;
        let cmd = CmdMsg {
            version: WIRE_VERSION,
            tick: st.tick,
            agent: self.index as u16,
            act,
            share,
            report: skein_core::msg::Report {
                acc_cmd: (-sg.f_d / self.se3.mass).into(),
                e_x: sg.e_x.into(),
                e_v: sg.e_v.into(),
                e_r: e_r.into(),
                ..Default::default()
            },
            request: skein_core::msg::Request::None,
            tag: 0,
        };
        (cmd, share)
    }
}

super::state_only_flight!(CarrierFlight);
