//! A cable team in the one world: a closed-loop multi-rotor carrying a point payload on an
//! N-link cable (dissertation §2.1.2–2.1.3), integrated as one coupled system by the
//! Lie-group VI or RK4 (`CableWorld`). The vehicle is the same as a free one: its rotor-speed
//! commands go through the same [`Propulsion`] (first-order motors, drag terms) to a thrust,
//! a body torque and a drag force at its cable end; its flight software sees its own rigid
//! state like any multi-rotor. No ground contact yet: a team starts and stays airborne.

use skein_core::math::{Mat3, UnitQuat, Vec3, Vec4, GRAVITY};
use skein_core::scenario::{CableTeamSpec, Scenario};

use crate::cable_world::CableWorld;
use crate::dynamics::chain::EndInput;
use crate::dynamics::slung::{self, CableParams, VehicleMass};
use crate::dynamics::{MrState, Propulsion};
use crate::integrators::lie_vi::{CableIntegrator, ViSettings};
use crate::wind::Wind;

pub struct CableTeam {
    /// The vehicle's agent index.
    pub agent: usize,
    pub cw: CableWorld,
    prop: Propulsion,
    /// Rotor speeds, rpm (the motors' state).
    pub rpm: Vec4,
}

impl CableTeam {
    /// The team of `spec` with its vehicle at `pos` (NED), the payload hanging straight
    /// below, rotors at the speed that holds the whole team up.
    pub fn new(scn: &Scenario, agent: usize, spec: &CableTeamSpec, pos: [f64; 3]) -> Self {
        let p = &scn.vehicle;
        let vm = VehicleMass {
            mass: p.mass,
            inertia: Mat3::from_fn(|r, c| p.inertia[r][c]),
        };
        let cp = CableParams {
            links: spec.links,
            length: spec.length,
            link_mass: spec.link_mass,
        };
        let sys = slung::system(&vm, &cp, spec.payload_mass, GRAVITY)
            .expect("cable team validated with the scenario");
        let payload = Vec3::new(pos[0], pos[1], pos[2] + spec.length);
        let s0 = slung::initial_state(&sys, payload, std::f64::consts::FRAC_PI_2);
        let hover = (sys.total_mass() * GRAVITY / (4.0 * p.k_f)).sqrt();
        let integ = if spec.integrator == "rk4" {
            CableIntegrator::Rk4
        } else {
            CableIntegrator::Vi
        };
        Self {
            agent,
            cw: CableWorld::new(
                sys,
                s0,
                integ,
                scn.raw.time.physics_dt,
                ViSettings::default(),
            ),
            prop: Propulsion::new(p),
            rpm: Vec4::repeat(hover),
        }
    }

    /// One physics step at time `t` with the rotor command `cmd` (rpm, already saturated);
    /// `false` when the integrator failed or the state stopped being finite.
    pub fn step(&mut self, t: f64, cmd: &[f64; 4], wind: &dyn Wind) -> bool {
        let v = self.cw.sense(0);
        let r = v.attitude;
        let v_rel = r.transpose() * (v.velocity - wind.velocity(t, &v.position));
        let (fb, torque) = self.prop.wrench(&self.rpm, &v_rel);
        // Thrust along −b3; the in-plane drag as a world force at the cable end.
        let u = EndInput {
            force: r * Vec3::new(fb.x, fb.y, 0.0),
            thrust: -fb.z,
            torque,
        };
        self.cw.command(0, u);
        let h = self.cw.h;
        for (w, c) in self.rpm.iter_mut().zip(cmd) {
            *w += h * self.prop.rotor_rate(*c, *w);
        }
        self.cw.step().is_ok() && self.cw.state().iter().all(|x| x.is_finite())
    }

    /// The vehicle's rigid state in the multi-rotor layout.
    pub fn vehicle_state(&self) -> MrState {
        let v = self.cw.sense(0);
        let q = UnitQuat::from_matrix(&v.attitude);
        let mut x = MrState::zeros();
        x.fixed_rows_mut::<3>(0).copy_from(&v.position);
        x.fixed_rows_mut::<3>(3).copy_from(&v.velocity);
        x[6] = q.w;
        x[7] = q.i;
        x[8] = q.j;
        x[9] = q.k;
        x.fixed_rows_mut::<3>(10).copy_from(&v.rate);
        x.fixed_rows_mut::<4>(13).copy_from(&self.rpm);
        x
    }

    /// The payload's swing: the angle of the vehicle's last link from the vertical, rad.
    pub fn swing(&self) -> f64 {
        let d = self.cw.sense(0).cable_direction;
        d.z.clamp(-1.0, 1.0).acos()
    }

    /// Payload position, NED.
    pub fn payload(&self) -> Vec3 {
        let v = self.cw.sense(0);
        v.position + v.attachment_relative
    }
}
