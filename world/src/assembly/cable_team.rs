//! A cable team in the one world: m multi-rotors carrying a point or rigid payload on N-link
//! cables (dissertation §2.1.2–2.1.3), integrated as one coupled system by the Lie-group VI
//! or RK4 (§2.2). A closed-loop vehicle is the same as a free one: its rotor-speed commands
//! go through the same [`Propulsion`] (first-order motors, drag terms) to a thrust, a body
//! torque and a drag force at its cable end. An open-loop vehicle is a lumped mass under a
//! commanded thrust and moment (the §2.2.3 studies). No ground contact: a team starts and
//! stays airborne.
//!
//! `compare` integrators run as shadow copies of the team on the same commands: two worlds
//! on the same inputs, so the VI and RK4 differ only in the integrator. The primary copy is
//! the world's truth: the vehicles' states, what they sense, the viewer.

use std::time::Instant;

use nalgebra::DVector;
use skein_core::math::{Mat3, UnitQuat, Vec3, Vec4, GRAVITY};
use skein_core::scenario::{Actuator, CableTeam as TeamSpec, Scenario};

use crate::dynamics::chain::{CableSystem, EndInput, VehicleSense};
use crate::dynamics::slung::{self, VehicleMass};
use crate::dynamics::Propulsion;
use crate::integrators::lie_vi::{
    project_onto_manifold, rk4_cable_step, vi_step, CableIntegrator, Rk4Workspace, ViSettings,
    ViWorkspace,
};
use std::any::Any;

use skein_core::msg::{Actuation, StateMsg};

use super::{Assembly, ObsNoise, StepCtx};
use crate::bodies::{Bodies, BodyId};
use crate::sim::Reject;
use crate::wind::Wind;

/// The finest split of a step the VI retakes when Newton fails on it (h/16 at 1 kHz: 62 µs).
const RETAKE_MAX: usize = 16;

/// One integrator's copy of the team.
pub struct Copy {
    pub name: &'static str,
    pub integ: CableIntegrator,
    pub s: DVector<f64>,
    /// The state before the last step: a failed step is undone, so the copy stays finite.
    last: DVector<f64>,
    /// The end inputs in force at the end of the last step (for the energy of the constant
    /// thrust and the tensions), at its start, and their mean (the RK4 copies' input).
    pub cmd: Vec<EndInput>,
    cmd0: Vec<EndInput>,
    mid: Vec<EndInput>,
    /// Per vehicle: rotor speeds, rpm (closed-loop vehicles).
    pub rpm: Vec<Vec4>,
    /// Integrating; `false` after an integrator error or a blow-up (`failed` says why).
    pub alive: bool,
    pub failed: Option<String>,
    vw: ViWorkspace,
    rw: Rk4Workspace,
    pub iters_max: usize,
    pub iters_sum: u64,
    /// Steps the VI retook in substeps.
    pub retaken: u64,
    pub steps: u64,
    pub step_secs: f64,
}

impl Copy {
    /// A copy of `sys` at `s0`, at rest under its trim, every rotor at `rpm`.
    fn new(
        name: &'static str,
        integ: CableIntegrator,
        sys: &CableSystem,
        s0: &DVector<f64>,
        rpm: Vec4,
    ) -> Self {
        Self {
            name,
            integ,
            s: s0.clone(),
            last: s0.clone(),
            cmd: slung::hover_inputs(sys),
            cmd0: slung::hover_inputs(sys),
            mid: slung::hover_inputs(sys),
            rpm: vec![rpm; sys.cables.len()],
            alive: true,
            failed: None,
            vw: ViWorkspace::new(sys),
            rw: Rk4Workspace::new(sys),
            iters_max: 0,
            iters_sum: 0,
            retaken: 0,
            steps: 0,
            step_secs: 0.0,
        }
    }

    /// Steps that needed the VI's exact-Jacobian Newton iteration.
    pub fn exact_newton_steps(&self) -> u64 {
        self.vw.exact_steps
    }
}

pub struct CableTeam {
    /// The vehicles' agent indices, in cable order.
    pub agents: Vec<usize>,
    /// Their names, for the events the team raises.
    names: Vec<String>,
    /// The payload's body.
    pub payload_body: BodyId,
    /// Per vehicle: the command in force, rpm or (lumped) `[thrust, moment]`.
    cmds: Vec<[f64; 4]>,
    /// Rotor-speed limit of the vehicles, rpm.
    max_rpm: f64,
    /// A vehicle lost with its motors off loses its cable (a breakaway).
    release_on_loss: bool,
    /// A vehicle's mass, kg (for its momentum).
    vehicle_mass: f64,
    pub sys: CableSystem,
    /// Open-loop vehicles: commands are thrust and moment, no rotors.
    pub lumped: bool,
    /// `copies[0]` is the primary; the rest are the `compare` shadows.
    pub copies: Vec<Copy>,
    prop: Propulsion,
    h: f64,
    settings: ViSettings,
    ws: crate::dynamics::chain::Workspace,
    sd: DVector<f64>,
    /// Every link's axial tension (global link order), N.
    pub tens: Vec<f64>,
    /// Per vehicle: its cable came off it (`release_on_loss`); it flies free of the team.
    pub released: Vec<bool>,
}

fn integrator(name: &str) -> (&'static str, CableIntegrator) {
    match name {
        "rk4" => ("rk4", CableIntegrator::Rk4),
        "rk4p" => ("rk4p", CableIntegrator::Rk4Projected),
        _ => ("vi", CableIntegrator::Vi),
    }
}

impl CableTeam {
    /// The team of `team` laid out as its spec says (`pos`: the agents' `[initial]`
    /// positions), at rest; closed-loop rotors at the speed that holds the team up.
    pub fn new(scn: &Scenario, team: &TeamSpec, pos: &[[f64; 3]], payload_body: BodyId) -> Self {
        let p = &scn.vehicle;
        let spec = &team.spec;
        let vm = VehicleMass {
            mass: p.mass,
            inertia: Mat3::from_fn(|r, c| p.inertia[r][c]),
        };
        let (sys, s0) =
            crate::dynamics::team::build(spec, &vm, Vec3::from(pos[team.agents[0]]), GRAVITY)
                .expect("cable team validated with the scenario");
        let m = team.agents.len();
        let hover = (sys.total_mass() * GRAVITY / (m as f64 * 4.0 * p.k_f)).sqrt();
        let lumped = scn.actuators[team.agents[0]] == Actuator::Thrust;
        let copies = std::iter::once(&spec.integrator)
            .chain(&spec.compare)
            .map(|n| {
                let (name, integ) = integrator(n);
                // The team starts under its trim (the open-loop law; the rotors' hover), so the
                // energy of the constant thrust and the tensions are right from the first sample.
                let rpm = if lumped {
                    Vec4::zeros()
                } else {
                    Vec4::repeat(hover)
                };
                Copy::new(name, integ, &sys, &s0, rpm)
            })
            .collect();
        let mut t = Self {
            names: team
                .agents
                .iter()
                .map(|&i| scn.topology.nodes[i].clone())
                .collect(),
            payload_body,
            cmds: vec![[0.0; 4]; m],
            max_rpm: p.max_rpm,
            release_on_loss: spec.release_on_loss,
            vehicle_mass: p.mass,
            released: vec![false; m],
            ws: sys.workspace(),
            sd: DVector::zeros(sys.state_len()),
            tens: Vec::with_capacity(sys.n_links()),
            agents: team.agents.clone(),
            sys,
            lumped,
            copies,
            prop: Propulsion::new(p),
            h: scn.raw.time.physics_dt,
            settings: ViSettings {
                tol: spec.vi.tol,
                max_iter: spec.vi.max_iter,
            },
        };
        t.update_tensions();
        t
    }

    /// Vehicle `c`'s cable comes off it (a breakaway at the carrier's end): the cable's end
    /// becomes bare and hangs from the payload, the vehicle leaves the team. The state keeps
    /// its layout (the bare end's attitude slots are no longer integrated); each integrator
    /// re-derives its momenta from the velocities under the new mass terms.
    pub fn release(&mut self, c: usize) -> Result<(), crate::dynamics::chain::ChainError> {
        let mut cables = self.sys.cables.clone();
        cables[c].end_mass = 0.0;
        cables[c].end_inertia = None;
        self.sys = CableSystem::new(self.sys.base.clone(), cables, self.sys.gravity)?;
        self.ws = self.sys.workspace();
        for cp in &mut self.copies {
            cp.vw.reset();
            cp.cmd[c] = EndInput::default();
            cp.cmd0[c] = EndInput::default();
            cp.mid[c] = EndInput::default();
            cp.rpm[c] = Vec4::zeros();
        }
        self.released[c] = true;
        Ok(())
    }

    /// The links' axial tensions in the primary under the commands in force, into `tens`.
    /// They are outputs (metrics, the viewer), not something a vehicle senses, so the world
    /// computes them only where outputs read them.
    pub fn update_tensions(&mut self) {
        let cp = &self.copies[0];
        // The VI has just factored A(q) at this state: reuse it (the same tensions, to the bit).
        match cp.vw.mass_factor() {
            Some(l) => {
                let (ws, sd, tens) = (&mut self.ws, &mut self.sd, &mut self.tens);
                self.sys
                    .link_axial_tensions_factored(&cp.s, &cp.cmd, l, ws, sd, tens);
            }
            None => {
                // A failed factor leaves the last tensions standing.
                let _ = self.sys.link_axial_tensions(
                    &cp.s,
                    &cp.cmd,
                    &mut self.ws,
                    &mut self.sd,
                    &mut self.tens,
                );
            }
        }
    }

    /// What vehicle `c` observes of its cable and the payload (the primary copy).
    pub fn cable_obs(&self, c: usize) -> skein_core::msg::CableObs {
        let v = self.sense(c);
        let s = &self.copies[0].s;
        // Closed form (Shepperd): `from_matrix` iterates, and was 14% of a team's tick.
        let q = UnitQuat::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(
            self.sys.base_r(s),
        ));
        skein_core::msg::CableObs {
            direction: v.cable_direction.into(),
            rate: self.sys.link_w(s, self.sys.last_link(c)).into(),
            attachment: v.attachment_relative.into(),
            payload_pos: self.sys.base_x(s).into(),
            payload_vel: self.sys.base_v(s).into(),
            payload_quat: [q.w, q.i, q.j, q.k],
            payload_rate: self.sys.base_w(s).into(),
        }
    }

    /// One physics step at time `t`; `cmds[c]` is vehicle c's command in force: rotor speeds
    /// (rpm, saturated) or, for a lumped vehicle, `[thrust, moment]`. `false` when the
    /// primary's integrator failed or its state stopped being finite (a shadow that fails
    /// stops, with `failed` set).
    pub fn step_once(&mut self, t: f64, cmds: &[[f64; 4]], wind: &dyn Wind) -> bool {
        let (sys, prop, h, set) = (&self.sys, &self.prop, self.h, &self.settings);
        for (k, cp) in self.copies.iter_mut().enumerate() {
            if !cp.alive {
                continue;
            }
            for (c, cmd) in cmds.iter().enumerate() {
                if self.released[c] {
                    continue;
                }
                cp.cmd[c] = if self.lumped {
                    EndInput {
                        thrust: cmd[0],
                        torque: Vec3::new(cmd[1], cmd[2], cmd[3]),
                        ..EndInput::default()
                    }
                } else {
                    // The motors advance as a free F450's do (Propulsion::advance_rotors); the
                    // VI takes the wrench at both ends of the step, the air-relative velocity
                    // held at its start.
                    let v = sys.vehicle_sense(&cp.s, c);
                    let r = v.attitude;
                    let v_rel = r.transpose() * (v.velocity - wind.velocity(t, &v.position));
                    let end = |rpm: &Vec4| {
                        let (fb, torque) = prop.wrench(rpm, &v_rel);
                        // Thrust along −b3; the in-plane drag as a world force at the cable end.
                        EndInput {
                            force: r * Vec3::new(fb.x, fb.y, 0.0),
                            thrust: -fb.z,
                            torque,
                        }
                    };
                    cp.cmd0[c] = end(&cp.rpm[c]);
                    cp.rpm[c] = prop.advance_rotors(&cp.rpm[c], cmd, h);
                    end(&cp.rpm[c])
                };
                if self.lumped {
                    cp.cmd0[c] = cp.cmd[c];
                }
                let (a, b) = (&cp.cmd0[c], &cp.cmd[c]);
                cp.mid[c] = EndInput {
                    force: (a.force + b.force) * 0.5,
                    thrust: 0.5 * (a.thrust + b.thrust),
                    torque: (a.torque + b.torque) * 0.5,
                };
            }
            cp.last.copy_from(&cp.s);
            let t0 = Instant::now();
            let r = match cp.integ {
                CableIntegrator::Vi => {
                    let mut r = vi_step(sys, &mut cp.s, &cp.cmd0, &cp.cmd, h, set, &mut cp.vw);
                    // A step Newton cannot take (an impulsive jerk: a falling vehicle caught by
                    // its cable) is retaken from the same state in 2, 4, … RETAKE_MAX substeps,
                    // the momentum re-derived from the velocities.
                    let mut k = 2;
                    while r.is_err() && k <= RETAKE_MAX {
                        cp.s.copy_from(&cp.last);
                        cp.vw.reset();
                        let hs = h / k as f64;
                        r = (0..k).try_fold(0, |worst, _| {
                            vi_step(sys, &mut cp.s, &cp.cmd0, &cp.cmd, hs, set, &mut cp.vw)
                                .map(|it| worst.max(it))
                        });
                        cp.retaken += 1;
                        k *= 2;
                    }
                    r
                }
                CableIntegrator::Rk4 => {
                    rk4_cable_step(sys, &mut cp.s, &cp.mid, h, &mut cp.rw).map(|()| 0)
                }
                CableIntegrator::Rk4Projected => {
                    rk4_cable_step(sys, &mut cp.s, &cp.mid, h, &mut cp.rw).map(|()| {
                        project_onto_manifold(sys, &mut cp.s);
                        0
                    })
                }
            };
            cp.step_secs += t0.elapsed().as_secs_f64();
            cp.steps += 1;
            let why = match r {
                Ok(it) => {
                    cp.iters_max = cp.iters_max.max(it);
                    cp.iters_sum += it as u64;
                    (!cp.s.iter().all(|x| x.is_finite())).then(|| "state not finite".to_string())
                }
                Err(e) => Some(e.to_string()),
            };
            if let Some(why) = why {
                cp.s.copy_from(&cp.last);
                cp.alive = false;
                cp.failed = Some(why);
                if k == 0 {
                    return false;
                }
            }
        }
        true
    }

    /// Once per tick: a copy whose links have stretched by a tenth has blown up and stops
    /// (a VI copy never gets there; RK4 may). `false` when the primary did.
    pub fn check_blown_up(&mut self) -> bool {
        for cp in self.copies.iter_mut().filter(|c| c.alive) {
            // Only the links' lengths: the full diagnostics are the metrics' job.
            let q = (0..self.sys.n_links())
                .map(|g| (self.sys.link_q(&cp.s, g).norm() - 1.0).abs())
                .fold(0.0, f64::max);
            if q.is_nan() || q > 0.1 {
                cp.alive = false;
                cp.failed = Some(format!("blown up: |q|-1 = {q:.3e}"));
            }
        }
        self.copies[0].alive
    }

    /// What vehicle `c` senses in the primary copy.
    pub fn sense(&self, c: usize) -> VehicleSense {
        self.sys.vehicle_sense(&self.copies[0].s, c)
    }

    /// The largest swing over the vehicles: the angle of a last link from the vertical, rad.
    pub fn swing(&self) -> f64 {
        (0..self.agents.len())
            .map(|c| self.sense(c).cable_direction.z.clamp(-1.0, 1.0).acos())
            .fold(0.0, f64::max)
    }

    /// Payload position (its CG), NED.
    pub fn payload(&self) -> Vec3 {
        self.sys.base_x(&self.copies[0].s)
    }
}

impl CableTeam {
    fn slot(&self, i: usize) -> usize {
        self.agents
            .iter()
            .position(|&a| a == i)
            .expect("a vehicle of this team")
    }

    /// Write the rows of the vehicles still on their cables and of the payload.
    pub(crate) fn write_rows(&self, bodies: &mut Bodies) {
        for c in 0..self.agents.len() {
            if self.released[c] {
                continue;
            }
            let v = self.sense(c);
            let q = UnitQuat::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(
                v.attitude,
            ));
            bodies.set(
                BodyId(self.agents[c]),
                v.position,
                v.velocity,
                *q.quaternion(),
                v.rate,
            );
        }
        let s = &self.copies[0].s;
        let q = UnitQuat::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(
            self.sys.base_r(s),
        ));
        bodies.set(
            self.payload_body,
            self.sys.base_x(s),
            self.sys.base_v(s),
            *q.quaternion(),
            self.sys.base_w(s),
        );
    }

    /// Agent `i` still hangs its cable (not released from it).
    pub fn holds(&self, i: usize) -> bool {
        self.agents
            .iter()
            .position(|&a| a == i)
            .is_some_and(|c| !self.released[c])
    }

    /// Every link of vehicle `c`'s cable, from the payload up (for flight software that feeds
    /// it back: the LQ game's `full`).
    pub fn chain_obs(&self, c: usize) -> skein_core::msg::ChainObs {
        use skein_core::msg::{ChainObs, MAX_LINKS};
        let s = &self.copies[0].s;
        let n = self.sys.cables[c].links.min(MAX_LINKS);
        let first = self.sys.first_link(c);
        let mut o = ChainObs {
            n: n as u8,
            q: [[0.0; 3]; MAX_LINKS],
            w: [[0.0; 3]; MAX_LINKS],
        };
        for j in 0..n {
            o.q[j] = self.sys.link_q(s, first + j).into();
            o.w[j] = self.sys.link_w(s, first + j).into();
        }
        o
    }
}

impl Assembly for CableTeam {
    fn agents(&self) -> &[usize] {
        &self.agents
    }

    fn check(&self, _i: usize, act: &Actuation) -> Result<(), Reject> {
        match (act, self.lumped) {
            (Actuation::Thrust(t), true) => {
                // A lumped vehicle's thrust: beyond ten times its team's weight, or a moment
                // beyond 100 N m, the command is nonsense.
                let w = 10.0 * self.sys.total_mass() * self.sys.gravity;
                let ok = (0.0..=w).contains(&t[0]) && t[1..].iter().all(|m| m.abs() <= 100.0);
                if ok {
                    Ok(())
                } else {
                    Err(Reject::OutOfRange)
                }
            }
            (Actuation::Rotors(_), false) => super::free::rotor_check(act, self.max_rpm),
            _ => Err(Reject::OutOfRange),
        }
    }

    fn command(&mut self, i: usize, act: &Actuation) {
        if let Actuation::Rotors(w) | Actuation::Thrust(w) = act {
            let c = self.slot(i);
            self.cmds[c] = *w;
        }
    }

    fn motors_off(&mut self, i: usize) -> Vec<String> {
        let c = self.slot(i);
        self.cmds[c] = [0.0; 4];
        if !self.release_on_loss || self.released[c] {
            return Vec::new();
        }
        let id = self.names[c].clone();
        vec![match self.release(c) {
            Ok(()) => format!("cable_released {id}"),
            Err(e) => format!("cable_release_failed {id} {e}"),
        }]
    }

    fn step(&mut self, ctx: &mut StepCtx, bodies: &mut Bodies) {
        let lead = self.agents[0];
        if ctx.frozen[lead] {
            return;
        }
        let m = self.agents.len();
        let mut cmds = [[0.0; 4]; skein_core::msg::MAX_AGENTS];
        for (slot, cmd) in cmds.iter_mut().zip(&self.cmds) {
            *slot = if self.lumped {
                *cmd
            } else {
                cmd.map(|w| w.clamp(0.0, self.max_rpm))
            };
        }
        let mut ok = true;
        for s in 0..ctx.substeps {
            let t = ctx.t0 + s as f64 * ctx.h;
            if !self.step_once(t, &cmds[..m], ctx.wind) {
                ok = false;
                break;
            }
        }
        ok = ok && self.check_blown_up();
        if ok && ctx.outputs {
            self.update_tensions();
        }
        if ok {
            self.write_rows(bodies);
        } else {
            // The team is frozen where it was last finite (the failed step is not kept: the
            // vehicles keep their last state).
            for c in 0..m {
                if !self.released[c] {
                    ctx.diverge(self.agents[c]);
                }
            }
            let why = self.copies[0].failed.clone().unwrap_or_default();
            ctx.events
                .push(format!("integrator_failed {} {why}", self.names[0]));
        }
    }

    fn observe(&self, i: usize, _bodies: &Bodies, noise: ObsNoise, msg: &mut StateMsg) {
        let c = self.slot(i);
        let mut o = self.cable_obs(c);
        noise.sensor.sense_payload(&mut o);
        msg.cable = Some(o);
        msg.chain = Some(self.chain_obs(c));
    }

    fn momentum(&self, i: usize, bodies: &Bodies, _t: f64, _wind: &dyn Wind) -> Vec3 {
        // The vehicle alone (its cable and the payload are not counted).
        let _ = i;
        bodies.vel[i] * self.vehicle_mass
    }

    fn rotor_rpm(&self, i: usize) -> Option<Vec4> {
        (!self.lumped).then(|| self.copies[0].rpm[self.slot(i)])
    }

    fn as_any(&self) -> &dyn Any {
        self
    }
    fn as_any_mut(&mut self) -> &mut dyn Any {
        self
    }

    fn integrates(&self, i: usize) -> bool {
        self.holds(i)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use skein_core::math::GRAVITY;

    /// A lumped team holds its open-loop command over 100 steps: finite, the payload about a
    /// cable length away and below the vehicle; the VI keeps the links unit length.
    #[test]
    fn open_loop_team_steps_and_keeps_unit_links() {
        let (sys, s0) = slung::dissertation_single(4, GRAVITY);
        let mut cp = Copy::new("vi", CableIntegrator::Vi, &sys, &s0, Vec4::zeros());
        for _ in 0..100 {
            vi_step(
                &sys,
                &mut cp.s,
                &cp.cmd,
                &cp.cmd,
                1e-3,
                &ViSettings::default(),
                &mut cp.vw,
            )
            .unwrap();
        }
        let v = sys.vehicle_sense(&cp.s, 0);
        assert!((v.attachment_relative.norm() - 1.0).abs() < 0.2);
        assert!(
            v.cable_direction.dot(&Vec3::z()) > 0.0,
            "load below the vehicle"
        );
        assert!(sys.diagnostics(&cp.s, &cp.cmd).q_norm_err < 1e-12);
    }
}
