//! The airship in the world: its model lives in `skein_models::airship` (re-exported here);
//! the world adds the mission metrics and the trimmed start of the autopilot missions.

pub mod autopilot_metrics;
pub mod metrics;

pub use skein_models::airship::*;

use skein_core::math::{UnitQuat, Vec3};

/// The state and actuator commands of `model` trimmed in straight-and-level flight at
/// `airspeed` (air-relative), heading `yaw`, with its CG at `cg` (NED): the start of an
/// autopilot mission (the dissertation's missions begin in forward flight, §3.2.1.5).
pub fn trimmed_state(
    model: &Airship,
    cg: [f64; 3],
    yaw: f64,
    airspeed: f64,
) -> Result<(AsState, [f64; 12]), String> {
    let d = trim::TrimDemand {
        airspeed,
        yaw_rate: 0.0,
        climb_rate: 0.0,
    };
    let t = trim::trim(model, &d, None).map_err(|e| e.to_string())?;
    let cmd = mixer::mix(&model.p, &t.eta);
    let q = UnitQuat::from_euler_angles(t.xi[6], t.xi[7], yaw);
    let nose = Vec3::from(cg) - q * model.p.r_cg;
    let mut x = AsState::zeros();
    x.fixed_rows_mut::<3>(0).copy_from(&nose);
    x[3] = q.w;
    x[4] = q.i;
    x[5] = q.j;
    x[6] = q.k;
    for k in 0..3 {
        x[7 + k] = t.xi[3 + k];
        x[10 + k] = t.xi[9 + k];
    }
    for (k, c) in cmd.iter().enumerate() {
        x[13 + k] = *c;
    }
    Ok((x, cmd))
}
