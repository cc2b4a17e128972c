//! Wind models: `velocity(t, position)` in the world frame (NED, m/s, the air velocity).

use skein_core::math::Vec3;

/// A wind field.
pub trait Wind: Send {
    fn velocity(&self, t: f64, pos: &Vec3) -> Vec3;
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
