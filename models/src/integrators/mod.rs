//! Time integrators behind one interface: a model gives `ẋ = f(t, x, u)` on a flat state
//! vector plus a projection back onto its manifold (unit quaternions); the integrator steps it.

pub mod lie_vi;
mod rk4;

pub use rk4::rk4_step;

use nalgebra::SVector;

/// A continuous-time model on a fixed-size state vector.
pub trait OdeModel<const N: usize> {
    type Input;
    /// State derivative.
    fn deriv(&self, t: f64, x: &SVector<f64, N>, u: &Self::Input) -> SVector<f64, N>;
    /// Restore manifold constraints after a step (e.g. renormalise quaternions).
    fn project(&self, _x: &mut SVector<f64, N>) {}
}

#[cfg(test)]
mod lie_vi_tests;
