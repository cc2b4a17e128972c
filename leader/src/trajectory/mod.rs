//! Virtual-leader trajectories: `sample(t)` gives position, velocity and acceleration (NED).

mod climb_forward;
mod path;

pub use climb_forward::ClimbForward;
pub use path::Path;

use skein_core::math::Vec3;

/// A reference trajectory.
pub trait Trajectory: Send + Sync {
    /// `(x0, v0, f0)` at time `t`, NED, SI.
    fn sample(&self, t: f64) -> (Vec3, Vec3, Vec3);
}
