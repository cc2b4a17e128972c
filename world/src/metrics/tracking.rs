//! The suspended payload's tracking against its desired trajectory (§4.1.3.2, Fig. 4.10–4.11),
//! measured on the world's truth: one definition for a run's payload metrics (`payload.rs`)
//! and for the Monte Carlo batch's sampled series (`skein batch`).
//!
//! Inputs are the cable system, its state and the desired sample, whoever holds them, so the
//! same numbers come out of a run and of a batch, bit for bit.

use nalgebra::DVector;
use skein_core::math::{Mat3, Vec3, Vec4};
use skein_core::scenario_payload::PayloadRef;

use crate::dynamics::chain::CableSystem;

/// The payload's errors from its desired state at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PayloadTracking {
    /// Position error x_P − x_Pd, world NED, m.
    pub e_x: Vec3,
    /// Velocity error v_P − v_Pd, world NED, m/s.
    pub e_v: Vec3,
    /// Attitude error R_dᵀ R_P, with R_d the desired heading about e3 (roll and pitch zero).
    pub r_err: Mat3,
}

impl PayloadTracking {
    /// The errors of the payload (the base of `sys` in state `s`) from the desired `d`.
    pub fn new(sys: &CableSystem, s: &DVector<f64>, d: &PayloadRef) -> Self {
        let r_d = *nalgebra::Rotation3::from_axis_angle(&Vec3::z_axis(), d.yaw).matrix();
        Self {
            e_x: sys.base_x(s) - d.x,
            e_v: sys.base_v(s) - d.v,
            r_err: r_d.transpose() * sys.base_r(s),
        }
    }

    /// Horizontal position error ‖(e_x, e_y)‖, m.
    pub fn err_h(&self) -> f64 {
        self.e_x.xy().norm()
    }

    /// Vertical position error |e_z|, m.
    pub fn err_v(&self) -> f64 {
        self.e_x.z.abs()
    }

    /// Configuration error Ψ_P = ½ tr(I − R_dᵀR) (0 aligned, 2 upside down); meaningful for a
    /// rigid payload only.
    pub fn psi(&self) -> f64 {
        0.5 * (Mat3::identity() - self.r_err).trace()
    }

    /// Roll, pitch and yaw of the attitude error R_dᵀR, rad.
    pub fn attitude_err(&self) -> (f64, f64, f64) {
        nalgebra::Rotation3::from_matrix_unchecked(self.r_err).euler_angles()
    }
}

/// A carrier's rotor RMS(Ω) = √(¼ Σ Ω_i²), in the unit of `rpm`.
pub fn rotor_rms(rpm: &Vec4) -> f64 {
    (rpm.norm_squared() / 4.0).sqrt()
}

/// The batch's channels before the carriers' rotor RMS: position, velocity and attitude
/// errors, and the horizontal error.
const SERIES: [&str; 10] = [
    "ex", "ey", "ez", "evx", "evy", "evz", "roll", "pitch", "yaw", "eh",
];

/// Names of the sampled series' channels (time excluded), with one `<id>.rotor_rms` per
/// carrier in cable order.
pub fn series_channels<'a>(carriers: impl IntoIterator<Item = &'a str>) -> Vec<String> {
    SERIES
        .iter()
        .map(|s| s.to_string())
        .chain(carriers.into_iter().map(|id| format!("{id}.rotor_rms")))
        .collect()
}

/// One sample of the series at time `t`: `t`, then [`series_channels`]' values.
pub fn series_row(t: f64, tr: &PayloadTracking, rpm: &[Vec4]) -> Vec<f64> {
    let (e, ev) = (tr.e_x, tr.e_v);
    let (ro, pi, ya) = tr.attitude_err();
    let mut row = Vec::with_capacity(1 + SERIES.len() + rpm.len());
    row.extend([t, e.x, e.y, e.z, ev.x, ev.y, ev.z, ro, pi, ya, tr.err_h()]);
    row.extend(rpm.iter().map(rotor_rms));
    row
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::chain::{Base, CableSpec};

    fn point_payload() -> CableSystem {
        let spec = CableSpec {
            attach: Vec3::zeros(),
            links: 2,
            link_length: 0.5,
            link_mass: 0.01,
            end_mass: 1.0,
            end_inertia: None,
            joint_damping: 0.0,
        };
        CableSystem::new(Base::Point { mass: 0.5 }, vec![spec], 9.81).unwrap()
    }

    #[test]
    fn errors_are_truth_minus_desired() {
        let sys = point_payload();
        let mut s = sys.straight_state(Vec3::new(1.0, 2.0, -3.0), &[-Vec3::z()]);
        s[3] = 0.5; // v_x
        let d = PayloadRef {
            x: Vec3::new(4.0, -2.0, -1.0),
            v: Vec3::new(0.5, 1.0, 0.0),
            yaw: 0.0,
            ..PayloadRef::default()
        };
        let tr = PayloadTracking::new(&sys, &s, &d);
        assert_eq!(tr.e_x, Vec3::new(-3.0, 4.0, -2.0));
        assert_eq!(tr.e_v, Vec3::new(0.0, -1.0, 0.0));
        assert_eq!(tr.err_h(), 5.0);
        assert_eq!(tr.err_v(), 2.0);
        assert_eq!(tr.psi(), 0.0);
    }

    #[test]
    fn a_heading_error_shows_in_yaw_and_psi() {
        let sys = point_payload();
        let s = sys.straight_state(Vec3::zeros(), &[-Vec3::z()]);
        // The payload holds R = I; the trajectory wants a 90° heading.
        let d = PayloadRef {
            yaw: std::f64::consts::FRAC_PI_2,
            ..PayloadRef::default()
        };
        let tr = PayloadTracking::new(&sys, &s, &d);
        let (ro, pi, ya) = tr.attitude_err();
        assert!(ro.abs() < 1e-12 && pi.abs() < 1e-12);
        assert!((ya + std::f64::consts::FRAC_PI_2).abs() < 1e-12, "{ya}");
        // ½ tr(I − R_z(−90°)) = ½ (3 − 1) = 1.
        assert!((tr.psi() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn the_series_row_follows_its_channels() {
        let names = series_channels(["uav1", "uav2"]);
        assert_eq!(names.len(), 12);
        assert_eq!(names[9], "eh");
        assert_eq!(names[11], "uav2.rotor_rms");
        let tr = PayloadTracking {
            e_x: Vec3::new(3.0, 4.0, 1.0),
            e_v: Vec3::new(0.1, 0.2, 0.3),
            r_err: Mat3::identity(),
        };
        let rpm = [Vec4::repeat(1000.0), Vec4::new(1.0, 1.0, 1.0, 5.0)];
        let row = series_row(2.5, &tr, &rpm);
        assert_eq!(row.len(), 1 + names.len());
        assert_eq!(&row[..4], &[2.5, 3.0, 4.0, 1.0]);
        assert_eq!(row[10], 5.0);
        assert_eq!(row[11], 1000.0);
        assert!((row[12] - 7f64.sqrt()).abs() < 1e-12);
    }
}
