//! Ground contact below a body (NED, so penetration is z − ground_z > 0; the ground's z comes
//! from the [`Terrain`](crate::terrain::Terrain)): a stiff spring–damper normal force,
//! viscous friction and rotational damping, scaled with the body mass so contact behaves
//! the same for every vehicle. Natural frequency 60 rad/s, critically damped.

use skein_core::math::Vec3;

/// Contact natural frequency, rad/s; with a 1 ms step RK4 resolves it (ω h = 0.06).
pub const OMEGA_N: f64 = 60.0;

/// Contact force (world frame, N) and body damping torque factor for a body of `mass` at
/// `pos` moving at `vel`, over ground at NED z `ground_z`. Returns `(force, in_contact)`.
#[inline]
pub fn contact(mass: f64, pos: &Vec3, vel: &Vec3, ground_z: f64) -> (Vec3, bool) {
    let pen = pos.z - ground_z;
    if pen <= 0.0 {
        return (Vec3::zeros(), false);
    }
    let k = mass * OMEGA_N * OMEGA_N;
    let c = 2.0 * mass * OMEGA_N;
    let normal = (k * pen + c * vel.z).max(0.0);
    // Viscous friction, time constant 0.1 s.
    let friction = -10.0 * mass * Vec3::new(vel.x, vel.y, 0.0);
    (Vec3::new(friction.x, friction.y, -normal), true)
}

/// Static penetration at rest, m: m g / k.
pub fn rest_penetration() -> f64 {
    skein_core::math::GRAVITY / (OMEGA_N * OMEGA_N)
}
