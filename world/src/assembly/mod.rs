//! Assemblies: the world's bodies grouped by how they are integrated. Each assembly owns the
//! integration state behind its bodies' rows (rotor speeds, the airship's air-relative
//! velocity, a cable team's links), the commands in force for its agents, steps itself over a
//! control tick and writes its rows of the [`Bodies`] table; it adds its observation block to
//! what its agents sense. The world core only loops over them.
//!
//! Adding a vehicle kind or a coupling is one file here implementing [`Assembly`], and its
//! construction in [`build`].

pub mod airship;
pub mod cable_team;
pub mod free;

use std::any::Any;

use skein_core::math::{Mat3, Vec3, Vec4};
use skein_core::msg::{Actuation, StateMsg};

use crate::bodies::{Bodies, BodyId};
use crate::sensing::{Sensor, SensorSuite};
use crate::sim::Reject;
use crate::wind::Wind;

/// What an assembly's step sees of the world: the clock, the wind, which bodies a weld holds
/// and which agents are frozen.
pub struct StepCtx<'a> {
    /// Time at the tick's start, s.
    pub t0: f64,
    /// Physics step, s, and steps per control tick.
    pub h: f64,
    pub substeps: u32,
    pub wind: &'a dyn Wind,
    /// Per body: an active weld holds it (its assembly does not integrate it).
    pub held: &'a [bool],
    /// Per agent: its physics diverged and it is held where it was last finite.
    pub frozen: &'a mut [bool],
    /// Agents whose physics diverged in this step (the world counts and logs them).
    pub diverged: Vec<usize>,
    /// Events the step raised (the world timestamps them).
    pub events: Vec<String>,
    /// Compute outputs that are not state (a cable's tensions) after the step.
    pub outputs: bool,
}

impl StepCtx<'_> {
    /// Agent `i`'s physics stopped being finite: freeze it (once).
    pub fn diverge(&mut self, i: usize) {
        if !self.frozen[i] {
            self.frozen[i] = true;
            self.diverged.push(i);
        }
    }
}

/// The noise sources of agent `i`'s sensing, for an assembly's observation block.
pub struct ObsNoise<'a> {
    pub sensor: &'a mut Sensor,
    /// On-board sensors (`[sensing] model = "sensors"`), when the agent has them.
    pub suite: Option<&'a mut SensorSuite>,
}

/// A docked guest as its host carries it: mass, inertia about its CG, its CG in the host's
/// body frame and the frontal area it adds.
#[derive(Debug, Clone, Copy)]
pub struct GuestLoad {
    pub mass: f64,
    pub inertia: Mat3,
    pub r: Vec3,
    pub drag_area: f64,
}

/// `Send`: a world moves between threads (the Python environment releases the GIL around a step).
pub trait Assembly: Any + Send {
    /// The agents whose bodies this assembly integrates.
    fn agents(&self) -> &[usize];

    /// Whether `act` is a command agent `i`'s body can take (kind and range).
    fn check(&self, i: usize, act: &Actuation) -> Result<(), Reject>;

    /// Put agent `i`'s checked command in force.
    fn command(&mut self, i: usize, act: &Actuation);

    /// Agent `i` is lost under `on_agent_loss = "motors_off"`: its actuators stop. Returns
    /// the events this raises (a cable coming off it).
    fn motors_off(&mut self, i: usize) -> Vec<String>;

    /// One control tick: integrate, then write the rows of this assembly's bodies.
    fn step(&mut self, ctx: &mut StepCtx, bodies: &mut Bodies);

    /// Add this assembly's observation block for agent `i` to `msg` (whose `sensed` part the
    /// world has filled from the body's row).
    fn observe(&self, i: usize, bodies: &Bodies, noise: ObsNoise, msg: &mut StateMsg) {
        let _ = (i, bodies, noise, msg);
    }

    /// Linear momentum of agent `i`'s body at time `t`, kg m/s.
    fn momentum(&self, i: usize, bodies: &Bodies, t: f64, wind: &dyn Wind) -> Vec3;

    /// Agent `i`'s rotor speeds, rpm, if its body has rotors.
    fn rotor_rpm(&self, i: usize) -> Option<Vec4> {
        let _ = i;
        None
    }

    /// Carry `guests` welded to body `b` (rebuild its mass properties); `false` when this
    /// assembly's bodies cannot host.
    fn carry(&mut self, b: BodyId, guests: &[GuestLoad]) -> bool {
        let _ = (b, guests);
        false
    }

    /// Whether this assembly still integrates agent `i`'s body (a cable team lets go of a
    /// carrier whose cable came off; the world then flies it as a free body).
    fn integrates(&self, i: usize) -> bool {
        let _ = i;
        true
    }

    fn as_any(&self) -> &dyn Any;
    fn as_any_mut(&mut self) -> &mut dyn Any;
}
