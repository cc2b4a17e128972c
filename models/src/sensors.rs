//! The on-board sensors' error model (data-sheet values): the world draws the errors from it
//! (world/src/sensing.rs), the flight software's estimator assumes it
//! (agent/src/estimation/eskf.rs).

/// Error parameters of the on-board sensors (`[sensing] model = "sensors"`): consumer MEMS
/// IMU, barometer and magnetometer; the GNSS by grade. A Gauss–Markov error x has
/// x_{k+1} = e^{−dt/τ} x_k + σ √(1 − e^{−2dt/τ}) w_k: steady deviation σ, correlation time τ.
/// The flight software's estimator assumes the same values (it knows its sensors' data sheet).
#[derive(Debug, Clone, Copy)]
pub struct SensorModel {
    /// Accelerometer white noise per sample (m/s²), bias instability (σ, τ) and turn-on bias σ.
    pub accel_noise: f64,
    pub accel_bias: (f64, f64),
    pub accel_turn_on: f64,
    /// Gyro white noise per sample (rad/s), bias instability, turn-on bias σ.
    pub gyro_noise: f64,
    pub gyro_bias: (f64, f64),
    pub gyro_turn_on: f64,
    /// Barometer: white noise (m) and drift (σ m, τ s).
    pub baro_noise: f64,
    pub baro_drift: (f64, f64),
    /// Heading: white noise (rad) and a slow error (σ rad, τ s).
    pub heading_noise: f64,
    pub heading_drift: (f64, f64),
    /// GNSS: white position noise (m), correlated position error horizontal and vertical (σ),
    /// its τ, and velocity white noise (m/s).
    pub gnss_white: f64,
    pub gnss_h: f64,
    pub gnss_v: f64,
    pub gnss_tau: f64,
    pub gnss_vel: f64,
    /// Air-data probe white noise per axis (the airship), m/s.
    pub air_noise: f64,
}

impl SensorModel {
    /// The model for a GNSS grade (`rtk`, `sbas`, `standard`).
    pub fn for_grade(grade: &str) -> Self {
        let (white, h, v, vel) = match grade {
            "rtk" => (0.005, 0.02, 0.03, 0.02),
            "sbas" => (0.1, 0.5, 1.0, 0.05),
            _ => (0.3, 1.5, 3.0, 0.1),
        };
        Self {
            accel_noise: 0.03,
            accel_bias: (0.01, 300.0),
            accel_turn_on: 0.05,
            gyro_noise: 0.003,
            gyro_bias: (3e-4, 300.0),
            gyro_turn_on: 0.002,
            baro_noise: 0.1,
            baro_drift: (0.3, 300.0),
            heading_noise: 0.01,
            heading_drift: (0.01, 300.0),
            gnss_white: white,
            gnss_h: h,
            gnss_v: v,
            gnss_tau: 60.0,
            gnss_vel: vel,
            air_noise: 0.05,
        }
    }
}
