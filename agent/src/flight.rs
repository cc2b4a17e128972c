//! One vehicle's flight software: consensus outer loop (eq. 4.6–4.9) → geometric attitude
//! control (§3.1.2) → allocation (eq. 3.12–3.13). The agent process and the in-process runner
//! both call [`FlightSoftware::update`], which is pure given its inputs.

use skein_core::math::{Quat, UnitQuat, Vec3};
use skein_core::msg::{Actuation, CmdMsg, LeaderMsg, ShareMsg, StateMsg, WIRE_VERSION};
use skein_core::scenario::Scenario;

use crate::control::allocation::Allocator;
use crate::control::consensus::{self, ConsensusGains, LeaderRef, Neighbour};
use crate::control::se3::{Se3Controller, Se3Gains};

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

pub struct FlightSoftware {
    pub index: usize,
    gains: ConsensusGains,
    se3: Se3Controller,
    alloc: Allocator,
    /// Per phase: this agent's in-neighbours `(j, a_ij)` and pinning gain g_i.
    nbrs: Vec<Vec<(usize, f64)>>,
    pin: Vec<f64>,
    /// Per phase: all agents' offsets Δ_0j, NED.
    offsets: Vec<Vec<skein_core::math::Vec3>>,
    yaw: f64,
    last_leader: Option<LeaderMsg>,
    eso: Option<crate::estimation::eso::Eso>,
    /// ‖e_x‖ limit (Remark 4.2.4).
    e_x_max: Option<f64>,
    avoid_radius: f64,
    k_avoid: f64,
    /// Known acceleration applied over the last tick, g e3 − u (the ESO's input), m/s².
    applied: Vec3,
    pub signals: Signals,
}

impl FlightSoftware {
    pub fn new(scn: &Scenario, index: usize) -> Self {
        let c = &scn.raw.control;
        let p = &scn.vehicle;
        let j = skein_core::math::Mat3::from_fn(|r, k| p.inertia[r][k]);
        Self {
            index,
            gains: ConsensusGains {
                k_x: c.k_x,
                k_v: c.k_v,
                a_max: c.a_max,
            },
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
            nbrs: scn
                .phase_topologies
                .iter()
                .map(|t| t.in_nbrs[index].clone())
                .collect(),
            pin: scn.phase_topologies.iter().map(|t| t.pin[index]).collect(),
            offsets: (0..scn.phases.len()).map(|k| scn.offsets_ned(k)).collect(),
            yaw: c.yaw_deg.to_radians(),
            last_leader: None,
            eso: c.eso.then(|| {
                crate::estimation::eso::Eso::new(c.eso_bandwidth, scn.raw.time.control_dt)
            }),
            e_x_max: c.e_x_max,
            avoid_radius: c.avoid_radius,
            k_avoid: c.k_avoid,
            applied: Vec3::zeros(),
            signals: Signals::default(),
        }
    }

    /// In-neighbours for `phase`.
    pub fn in_neighbours(&self, phase: usize) -> &[(usize, f64)] {
        &self.nbrs[phase.min(self.nbrs.len() - 1)]
    }

    /// Every agent this one may hear in any phase (its subscriptions).
    pub fn all_in_neighbours(&self) -> Vec<usize> {
        let mut v: Vec<usize> = self.nbrs.iter().flatten().map(|&(j, _)| j).collect();
        v.sort_unstable();
        v.dedup();
        v
    }

    pub fn pinned(&self, phase: usize) -> bool {
        self.pin[phase.min(self.pin.len() - 1)] > 0.0
    }

    /// True if pinned in any phase.
    pub fn ever_pinned(&self) -> bool {
        self.pin.iter().any(|&g| g > 0.0)
    }

    /// One control tick. `shares` holds the share(k−1) of in-neighbours that contributed
    /// (any order); `leader` is leader(k) when heard.
    pub fn update(
        &mut self,
        st: &StateMsg,
        shares: &[ShareMsg],
        leader: Option<&LeaderMsg>,
    ) -> (CmdMsg, ShareMsg) {
        let phase = st.phase as usize;
        let s = &st.sensed;
        let pos = Vec3::from(s.pos);
        let vel = Vec3::from(s.vel);
        let q = UnitQuat::new_normalize(Quat::new(s.quat[0], s.quat[1], s.quat[2], s.quat[3]));
        let omega = Vec3::from(s.omega);
        let offs = &self.offsets[phase.min(self.offsets.len() - 1)];

        let mut nb = [Neighbour {
            a: 0.0,
            pos: Vec3::zeros(),
            vel: Vec3::zeros(),
            offset: Vec3::zeros(),
        }; 32];
        let mut count = 0;
        let mut extra = Vec::new();
        for &(j, a) in self.in_neighbours(phase) {
            if let Some(sh) = shares.iter().find(|m| m.agent as usize == j) {
                let n = Neighbour {
                    a,
                    pos: Vec3::from(sh.pos),
                    vel: Vec3::from(sh.vel),
                    offset: offs[j],
                };
                if count < nb.len() {
                    nb[count] = n;
                    count += 1;
                } else {
                    extra.push(n);
                }
            }
        }
        let g = self.pin[phase.min(self.pin.len() - 1)];
        let mut extrapolated = false;
        let lref = if g > 0.0 {
            if let Some(l) = leader {
                self.last_leader = Some(*l);
            } else {
                extrapolated = true;
            }
            self.last_leader.map(|l| {
                let dt = st.t - l.t;
                LeaderRef {
                    g,
                    pos: Vec3::from(l.pos) + Vec3::from(l.vel) * dt,
                    vel: Vec3::from(l.vel),
                }
            })
        } else {
            None
        };
        let (mut ex, mut ev) = consensus::neighbourhood_errors(
            &pos,
            &vel,
            &offs[self.index],
            &nb[..count],
            lref.as_ref(),
        );
        if !extra.is_empty() {
            let (x2, v2) =
                consensus::neighbourhood_errors(&pos, &vel, &offs[self.index], &extra, None);
            ex += x2;
            ev += v2;
        }
        // Remark 4.2.4, on the horizontal part only: transitions are horizontal, and an altitude
        // error must stay free to grow against a vertical disturbance (rotor lift in wind)
        // larger than k_x·e_x_max, or the formation would climb away without the ESO.
        if let Some(m) = self.e_x_max {
            let n = (ex.x * ex.x + ex.y * ex.y).sqrt();
            if n > m {
                ex.x *= m / n;
                ex.y *= m / n;
            }
        }
        let d_hat = match &mut self.eso {
            Some(eso) => eso.update(&pos, &vel, &self.applied),
            None => Vec3::zeros(),
        };
        // Collision avoidance on top of eq. 4.9, from what the proximity sensor sees (out to
        // 2R): inside the safety radius R the consensus command may not drive toward another
        // vehicle (that component is removed) and a barrier push k_avoid (R/r − 1) (k_avoid at
        // r = R/2, capped at 3 k_avoid) drives away from it.
        let (mut u, mut acc) = consensus::control(&ex, &ev, &d_hat, &self.gains);
        if self.avoid_radius > 0.0 {
            let mut push = Vec3::zeros();
            // Closing speed is damped too, at 2√(k_avoid/R): the barrier alone lets a fast
            // approach coast inside it.
            let c_damp = 2.0 * (self.k_avoid / self.avoid_radius).sqrt();
            let mut normals = [Vec3::zeros(); skein_core::msg::MAX_NEARBY];
            let mut nn = 0;
            for (rel, rel_vel) in st.nearby.iter() {
                let d = -Vec3::from(*rel);
                let r = d.norm();
                if r <= 1e-6 {
                    continue;
                }
                let n = d / r;
                // Closing-speed damping reaches out to 2R (the sensor's range), fading in from
                // there: a vehicle closing at several m/s needs more than R to stop.
                let closing = Vec3::from(*rel_vel).dot(&n);
                if closing > 0.0 && r < 2.0 * self.avoid_radius {
                    let w = (2.0 - r / self.avoid_radius).min(1.0);
                    push += n * (c_damp * closing * w);
                }
                if r < self.avoid_radius {
                    normals[nn] = n;
                    nn += 1;
                    let mag =
                        (self.k_avoid * (self.avoid_radius / r - 1.0)).min(3.0 * self.k_avoid);
                    push += n * mag;
                }
            }
            // Remove the components toward every close vehicle; a second pass catches what
            // one projection re-adds toward another.
            for _ in 0..2 {
                for n in &normals[..nn] {
                    let toward = acc.dot(n);
                    if toward < 0.0 {
                        acc -= n * toward;
                    }
                }
            }
            acc += push;
            u = Vec3::new(0.0, 0.0, skein_core::math::GRAVITY) + d_hat - acc;
        }
        let w = self.se3.update(&u, self.yaw, &q, &omega);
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
        self.signals = Signals {
            e_x: ex,
            e_v: ev,
            acc_cmd: acc,
            thrust: w.thrust,
            leader_extrapolated: extrapolated,
            d_hat,
        };
        let share = ShareMsg::new(st.tick, self.index as u16, s.pos, s.vel);
        let cmd = CmdMsg {
            version: WIRE_VERSION,
            tick: st.tick,
            agent: self.index as u16,
            act: Actuation::Rotors(rpm),
            share,
            report: skein_core::msg::Report {
                acc_cmd: acc.into(),
                d_hat: d_hat.into(),
                e_x: ex.into(),
                e_v: ev.into(),
            },
            tag: 0,
        };
        (cmd, share)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use skein_core::msg::RigidSensed;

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
        }
    }

    /// A vehicle the proximity sensor sees inside the avoidance radius pushes the agent straight
    /// away from it; outside it, or with avoidance off, the command is the plain consensus one.
    #[test]
    fn avoidance_pushes_apart_only_when_close() {
        let acc = |extra: &str, gap: f64| {
            let scn = scenario(extra);
            let mut f = FlightSoftware::new(&scn, 1);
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
