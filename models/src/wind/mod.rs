//! Wind models: `velocity(t, position)` in the world frame (NED, m/s, the air velocity) and the
//! air's `acceleration` (for vehicles whose state is air-relative). `Steady` (the default)
//! and the seeded Dryden turbulence of MIL-F-8785C over a steady mean (`dryden.rs`).

pub mod dryden;

pub use dryden::{Dryden, DrydenError, DrydenParams, Intensity};

use skein_core::math::Vec3;

/// A wind field.
pub trait Wind: Send {
    fn velocity(&self, t: f64, pos: &Vec3) -> Vec3;

    /// The air's acceleration ∂v_W/∂t, NED, m/s² (zero for a steady field).
    fn acceleration(&self, _t: f64, _pos: &Vec3) -> Vec3 {
        Vec3::zeros()
    }
}

/// Steady, uniform wind.
#[derive(Debug, Clone, Copy)]
pub struct Steady(pub Vec3);

impl Wind for Steady {
    #[inline]
    fn velocity(&self, _t: f64, _pos: &Vec3) -> Vec3 {
        self.0
    }
}
