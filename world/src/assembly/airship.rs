//! The airship (dissertation §2.3): RK4 over its 6-DOF model with added mass in the air mass
//! and its actuators' first-order lags. The assembly owns what the body table's row does not
//! hold: the air-relative body velocity and the actuator states it integrates (the row's
//! inertial velocity is computed from them and the wind), the command in force, and the model,
//! rebuilt when a docked guest comes or goes.

use std::any::Any;

use skein_core::math::{Vec3, Vec4};
use skein_core::msg::{Actuation, StateMsg};

use super::{Assembly, GuestLoad, ObsNoise, StepCtx};
use crate::airship::{AirshipParams, AsInput, AsState};
use crate::bodies::{Bodies, BodyId};
use crate::integrators::rk4_step;
use crate::sim::Reject;
use crate::wind::Wind;

pub type Airship = crate::airship::Airship;

pub struct AirshipBody {
    /// The airship as it flies now: `base` plus its active docked guests.
    pub model: Airship,
    /// The airship alone (the scenario's `[airship.model]`).
    pub base: AirshipParams,
    /// The airship agents (one in every shipped scenario).
    agents: Vec<usize>,
    /// Per airship agent, in `agents` order: state, command in force, and the guidance mode
    /// and leg it reported with it.
    states: Vec<AsState>,
    cmds: Vec<[f64; 12]>,
    modes: Vec<(u8, u8)>,
    ground: bool,
}

impl AirshipBody {
    /// `agents` fly `model`, each starting at `start[k]` under command `cmd[k]`; their rows
    /// are written at `t` in `wind`.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        model: Airship,
        base: AirshipParams,
        agents: Vec<usize>,
        start: Vec<(AsState, [f64; 12])>,
        ground: bool,
        bodies: &mut Bodies,
        wind: &dyn Wind,
    ) -> Self {
        let n = agents.len();
        let (states, cmds) = start.into_iter().unzip();
        let a = Self {
            model,
            base,
            agents,
            states,
            cmds,
            modes: vec![(0, 0); n],
            ground,
        };
        for k in 0..n {
            a.write_row(k, 0.0, bodies, wind);
        }
        a
    }

    fn slot(&self, i: usize) -> usize {
        self.agents
            .iter()
            .position(|&a| a == i)
            .expect("an airship agent")
    }

    /// Airship agent `i`'s state (nose, attitude, air-relative body velocity, rate,
    /// actuators).
    pub fn state(&self, i: usize) -> &AsState {
        &self.states[self.slot(i)]
    }
    /// Its mutable state (tests set up motions with it).
    pub fn state_mut(&mut self, i: usize) -> &mut AsState {
        let k = self.slot(i);
        &mut self.states[k]
    }
    /// Agent `i`'s actuator command in force.
    pub fn cmd(&self, i: usize) -> &[f64; 12] {
        &self.cmds[self.slot(i)]
    }
    /// Agent `i`'s reported guidance mode and leg.
    pub fn mode(&self, i: usize) -> (u8, u8) {
        self.modes[self.slot(i)]
    }

    /// The body row of slot `k`: the nose, its inertial velocity in the wind at time `t`.
    fn write_row(&self, k: usize, t: f64, bodies: &mut Bodies, wind: &dyn Wind) {
        let x = &self.states[k];
        let v = Airship::view(x);
        let w = wind.velocity(t, &v.pos);
        let vel = Airship::inertial_velocity(&v, &w);
        bodies.set(
            BodyId(self.agents[k]),
            v.pos,
            vel,
            *v.q.quaternion(),
            v.omega,
        );
    }
}

impl Assembly for AirshipBody {
    fn agents(&self) -> &[usize] {
        &self.agents
    }

    fn check(&self, _i: usize, act: &Actuation) -> Result<(), Reject> {
        match act {
            // Beyond ten times any actuator limit the command is nonsense.
            Actuation::Airship(a) if a.act.iter().all(|x| x.abs() <= 250.0) => Ok(()),
            _ => Err(Reject::OutOfRange),
        }
    }

    fn command(&mut self, i: usize, act: &Actuation) {
        if let Actuation::Airship(a) = act {
            let k = self.slot(i);
            self.cmds[k] = a.act;
            self.modes[k] = (a.mode, a.leg);
        }
    }

    fn motors_off(&mut self, i: usize) -> Vec<String> {
        let k = self.slot(i);
        self.cmds[k] = [0.0; 12];
        Vec::new()
    }

    fn step(&mut self, ctx: &mut StepCtx, bodies: &mut Bodies) {
        for k in 0..self.agents.len() {
            let i = self.agents[k];
            let mut x = self.states[k];
            for s in 0..ctx.substeps {
                let t = ctx.t0 + s as f64 * ctx.h;
                let pos = Vec3::new(x[0], x[1], x[2]);
                let u = AsInput {
                    cmd: self.cmds[k],
                    wind: ctx.wind.velocity(t, &pos),
                    wind_accel: ctx.wind.acceleration(t, &pos),
                };
                x = rk4_step(&self.model, t, &x, &u, ctx.h);
            }
            let t1 = if x.iter().all(|v| v.is_finite()) {
                ctx.t0 + ctx.h * ctx.substeps as f64
            } else {
                ctx.diverge(i);
                ctx.t0
            };
            if ctx.frozen[i] {
                // Held where it was last finite, at rest in the air mass.
                self.states[k].fixed_rows_mut::<6>(7).fill(0.0);
            } else {
                self.states[k] = x;
            }
            self.write_row(k, t1, bodies, ctx.wind);
        }
    }

    fn observe(&self, i: usize, bodies: &Bodies, noise: ObsNoise, msg: &mut StateMsg) {
        // Air-data probe: the true air-relative body velocity plus the velocity noise (its own
        // white noise with on-board sensors).
        let vr = Airship::view(self.state(i)).v_rel;
        msg.sensed.air_vel = match (noise.suite, &msg.sensors) {
            (Some(s), Some(_)) => (vr + s.air_noise()).into(),
            _ => {
                let truth = bodies.view(BodyId(i));
                let e = Vec3::from(msg.sensed.vel) - truth.vel;
                (vr + truth.q.inverse_transform_vector(&e)).into()
            }
        };
    }

    fn momentum(&self, i: usize, _bodies: &Bodies, t: f64, wind: &dyn Wind) -> Vec3 {
        // The CG's velocity: the air the airship carries along is not counted.
        let v = Airship::view(self.state(i));
        let w = wind.velocity(t, &v.pos);
        let v_cg = Airship::inertial_velocity(&v, &w) + v.q * v.omega.cross(&self.model.p.r_cg);
        v_cg * self.model.p.mass
    }

    fn rotor_rpm(&self, _i: usize) -> Option<Vec4> {
        None
    }

    fn carry(&mut self, _b: BodyId, guests: &[GuestLoad]) -> bool {
        let mut p = self.base;
        for g in guests {
            p = p.with_guest(g.mass, &g.inertia, &g.r, g.drag_area);
        }
        let terrain = self.model.terrain.clone();
        self.model = Airship::new(p, self.ground)
            .expect("a positive guest mass keeps the mass matrix invertible")
            .with_terrain(terrain);
        true
    }

    fn as_any(&self) -> &dyn Any {
        self
    }
    fn as_any_mut(&mut self) -> &mut dyn Any {
        self
    }
}
