//! The world side of a cable run (dissertation §2.1.2–2.1.3 models, §2.2 integrators): owns
//! the coupled vehicles–cables–payload system, its state and the integrator chosen in the
//! scenario; gives each vehicle its sensed view (own state, cable direction, attachment point)
//! and takes its command, held until replaced. A non-finite command is rejected, the previous
//! one held and the rejection counted, so the physics state is never poisoned (SPEC §1).

use nalgebra::DVector;
use skein_core::math::Vec3;
use skein_core::msg::{CableAct, CableSensed};

use crate::dynamics::chain::{CableSystem, EndInput, VehicleSense};
use crate::integrators::lie_vi::{
    rk4_cable_step, vi_step, CableIntegrator, Rk4Workspace, ViError, ViSettings, ViWorkspace,
};

pub struct CableWorld {
    pub sys: CableSystem,
    pub integ: CableIntegrator,
    /// Physics step, s.
    pub h: f64,
    pub settings: ViSettings,
    s: DVector<f64>,
    cmd: Vec<EndInput>,
    vw: ViWorkspace,
    rw: Rk4Workspace,
    steps: u64,
    /// Commands rejected as non-finite.
    pub rejected: u64,
}

impl CableWorld {
    pub fn new(
        sys: CableSystem,
        s0: DVector<f64>,
        integ: CableIntegrator,
        h: f64,
        settings: ViSettings,
    ) -> Self {
        let vw = ViWorkspace::new(&sys);
        let rw = Rk4Workspace::new(&sys);
        let cmd = vec![EndInput::default(); sys.cables.len()];
        Self {
            sys,
            integ,
            h,
            settings,
            s: s0,
            cmd,
            vw,
            rw,
            steps: 0,
            rejected: 0,
        }
    }

    pub fn state(&self) -> &DVector<f64> {
        &self.s
    }

    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.steps as f64 * self.h
    }

    /// What vehicle `c` senses.
    pub fn sense(&self, c: usize) -> VehicleSense {
        self.sys.vehicle_sense(&self.s, c)
    }

    /// Set vehicle `c`'s command; `false` (and the previous command held) when it is not finite.
    pub fn command(&mut self, c: usize, u: EndInput) -> bool {
        let finite =
            u.thrust.is_finite() && u.force.iter().chain(u.torque.iter()).all(|v| v.is_finite());
        if finite {
            self.cmd[c] = u;
        } else {
            self.rejected += 1;
            tracing::warn!("command for vehicle {c} rejected: not finite");
        }
        finite
    }

    /// The commands in force.
    pub fn commands(&self) -> &[EndInput] {
        &self.cmd
    }

    /// One physics step with the commands held; returns the VI's Newton iterations (0 for RK4).
    pub fn step(&mut self) -> Result<usize, ViError> {
        let it = match self.integ {
            CableIntegrator::Vi => vi_step(
                &self.sys,
                &mut self.s,
                &self.cmd,
                &self.cmd,
                self.h,
                &self.settings,
                &mut self.vw,
            )?,
            CableIntegrator::Rk4 => {
                rk4_cable_step(&self.sys, &mut self.s, &self.cmd, self.h, &mut self.rw)?;
                0
            }
        };
        self.steps += 1;
        Ok(it)
    }

    /// Steps that needed the VI's exact-Jacobian Newton iteration.
    pub fn exact_newton_steps(&self) -> u64 {
        self.vw.exact_steps
    }
}

pub use skein_models::dynamics::team::build;

fn arr(a: [f64; 3]) -> Vec3 {
    Vec3::new(a[0], a[1], a[2])
}

/// A vehicle's sensed view as it goes on the wire.
pub fn to_wire(v: &VehicleSense) -> CableSensed {
    let mut rot = [0.0; 9];
    rot.copy_from_slice(v.attitude.as_slice());
    CableSensed {
        pos: v.position.into(),
        vel: v.velocity.into(),
        rot,
        omega: v.rate.into(),
        cable_dir: v.cable_direction.into(),
        attach_rel: v.attachment_relative.into(),
    }
}

/// A wire command as the vehicle model's input (thrust along −R_Q e3, body moment).
pub fn from_wire(a: &CableAct) -> EndInput {
    EndInput {
        thrust: a.thrust,
        torque: arr(a.moment),
        ..EndInput::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::slung;
    use skein_core::math::{Vec3, GRAVITY};

    #[test]
    fn rejects_non_finite_commands_and_holds_the_last() {
        let (sys, s0) = slung::dissertation_single(4, GRAVITY);
        let hover = slung::hover_inputs(&sys)[0];
        let mut w = CableWorld::new(sys, s0, CableIntegrator::Vi, 1e-3, ViSettings::default());
        assert!(w.command(0, hover));
        let bad = EndInput {
            thrust: f64::NAN,
            ..hover
        };
        assert!(!w.command(0, bad));
        assert_eq!(w.rejected, 1);
        assert_eq!(w.commands()[0].thrust, hover.thrust);
        for _ in 0..100 {
            w.step().unwrap();
        }
        assert!(w.state().iter().all(|v| v.is_finite()));
        assert!((w.time() - 0.1).abs() < 1e-12);
        let v = w.sense(0);
        assert!(
            (v.attachment_relative.norm() - 1.0).abs() < 0.2,
            "payload about a cable length away"
        );
        assert!(
            v.cable_direction.dot(&Vec3::z()) > 0.0,
            "load below the vehicle"
        );
    }
}
