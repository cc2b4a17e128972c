//! Free multi-rotors (dissertation §2.1.1): each F450 flies on its own, RK4 over eq. 2.1–2.4
//! with its first-order motors inside the state. The assembly owns their rotor speeds and
//! commands; the pose and twist are the body table's rows, gathered into the model's state for
//! the step and written back after it.

use std::any::Any;

use skein_core::math::{Vec3, Vec4};
use skein_core::msg::Actuation;

use super::{Assembly, StepCtx};
use crate::bodies::{Bodies, BodyId};
use crate::dynamics::{MrInput, MrState, Multirotor};
use crate::integrators::rk4_step;
use crate::sim::Reject;
use crate::wind::Wind;

pub struct FreeMultirotors {
    pub model: Multirotor,
    agents: Vec<usize>,
    /// Per agent (indexed by agent): rotor speeds, rpm, and the rotor-speed command in force.
    rpm: Vec<Vec4>,
    cmd: Vec<[f64; 4]>,
}

impl FreeMultirotors {
    /// The multi-rotors `agents` (of `n`), each at `rest` (a state of the model's layout).
    pub fn new(model: Multirotor, agents: Vec<usize>, n: usize) -> Self {
        Self {
            model,
            agents,
            rpm: vec![Vec4::zeros(); n],
            cmd: vec![[0.0; 4]; n],
        }
    }

    /// Take over agent `i`'s body (let go of by its assembly) with its rotors at `rpm`.
    pub fn adopt(&mut self, i: usize, rpm: Vec4) {
        if !self.agents.contains(&i) {
            self.agents.push(i);
        }
        self.rpm[i] = rpm;
        self.cmd[i] = [0.0; 4];
    }

    /// Body `i`'s row and rotor speeds in the model's state layout.
    pub fn state(&self, i: usize, bodies: &Bodies) -> MrState {
        let b = BodyId(i);
        let mut x = MrState::zeros();
        x.fixed_rows_mut::<3>(0).copy_from(&bodies.pos[b.0]);
        x.fixed_rows_mut::<3>(3).copy_from(&bodies.vel[b.0]);
        x.fixed_rows_mut::<4>(6)
            .copy_from(&bodies.quat[b.0].coords_wijk());
        x.fixed_rows_mut::<3>(10).copy_from(&bodies.omega[b.0]);
        x.fixed_rows_mut::<4>(13).copy_from(&self.rpm[i]);
        x
    }

    /// Write a model state into body `i`'s row and rotor speeds.
    pub fn set_state(&mut self, i: usize, x: &MrState, bodies: &mut Bodies) {
        let v = Multirotor::view(x);
        bodies.set(BodyId(i), v.pos, v.vel, *v.q.quaternion(), v.omega);
        self.rpm[i] = v.rpm;
    }
}

/// A quaternion's coordinates in the state layout's order (w, i, j, k).
trait Wijk {
    fn coords_wijk(&self) -> Vec4;
}
impl Wijk for skein_core::math::Quat {
    fn coords_wijk(&self) -> Vec4 {
        Vec4::new(self.w, self.i, self.j, self.k)
    }
}

impl Assembly for FreeMultirotors {
    fn agents(&self) -> &[usize] {
        &self.agents
    }

    fn check(&self, _i: usize, act: &Actuation) -> Result<(), Reject> {
        rotor_check(act, self.model.p.max_rpm)
    }

    fn command(&mut self, i: usize, act: &Actuation) {
        if let Actuation::Rotors(w) = act {
            self.cmd[i] = *w;
        }
    }

    fn motors_off(&mut self, i: usize) -> Vec<String> {
        self.cmd[i] = [0.0; 4];
        Vec::new()
    }

    fn step(&mut self, ctx: &mut StepCtx, bodies: &mut Bodies) {
        let max = self.model.p.max_rpm;
        for k in 0..self.agents.len() {
            let i = self.agents[k];
            if ctx.held[i] {
                // Welded to a host: it rides there, rotors stopped.
                self.rpm[i] = Vec4::zeros();
                continue;
            }
            let cmd = self.cmd[i].map(|w| w.clamp(0.0, max));
            let mut x = self.state(i, bodies);
            for s in 0..ctx.substeps {
                let t = ctx.t0 + s as f64 * ctx.h;
                let pos = Vec3::new(x[0], x[1], x[2]);
                let u = MrInput {
                    rpm_cmd: cmd,
                    wind: ctx.wind.velocity(t, &pos),
                };
                x = rk4_step(&self.model, t, &x, &u, ctx.h);
            }
            if x.iter().all(|v| v.is_finite()) {
                self.set_state(i, &x, bodies);
            } else {
                ctx.diverge(i);
            }
            if ctx.frozen[i] {
                bodies.stop(BodyId(i));
            }
        }
    }

    fn momentum(&self, i: usize, bodies: &Bodies, _t: f64, _wind: &dyn Wind) -> Vec3 {
        bodies.vel[i] * self.model.p.mass
    }

    fn rotor_rpm(&self, i: usize) -> Option<Vec4> {
        Some(self.rpm[i])
    }

    fn as_any(&self) -> &dyn Any {
        self
    }
    fn as_any_mut(&mut self) -> &mut dyn Any {
        self
    }
}

/// A rotor-speed command: finite is checked by the world; above ω_max the motor saturates,
/// beyond twice that the command is nonsense.
pub fn rotor_check(act: &Actuation, max_rpm: f64) -> Result<(), Reject> {
    let Actuation::Rotors(w) = act else {
        return Err(Reject::OutOfRange);
    };
    if w.iter().any(|&x| !(0.0..=2.0 * max_rpm).contains(&x)) {
        return Err(Reject::OutOfRange);
    }
    Ok(())
}
