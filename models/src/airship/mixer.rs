//! Normalised inputs and mixers of §3.2.1.1 "Linearization of the Airship Model": η̄ = [τM,
//! τDLR, τDFB, µM, µDLR, µDFB, δa, δe, δr] to the 12 commands of eq. 3.18 through f_M = τ f_max,
//! θ_M = µ θ_max, ψ_F = δ ψ_max and the two mixer matrices printed there (motor rows FL, FR,
//! BL, BR; fin rows TL, TR, BL, BR).
//!
//! Signs, checked against this model's geometry (motor y: left −, right +; the fin frame of
//! fins.rs, where a positive ψ pushes each fin toward its local +y), FRD body moments:
//! - τDLR > 0: more thrust on the left, nose right (+N); µDLR > 0: left pods up, right wing
//!   down (+L).
//! - τDFB > 0: more thrust forward, nose up (+M) only once the pods are tilted (at θ_M = 0 all
//!   four thrust lines lie in one plane 0.3 m below the axis, so it does nothing there);
//!   µDFB > 0: front pods up, back pods down, nose up (+M).
//! - δa > 0: right wing down (+L); δr > 0: tail pushed left, nose right (+N) (the printed
//!   columns).
//! - δe > 0: tail pushed up, nose down (−M), the aircraft convention (trailing edge down).
//!   The printed δe column gives nose up in this fin frame; it is negated here so that, as
//!   Fig. 3.11 describes, positive elevator balances the pitching moment of slow, high-α
//!   level flight.
//!
//! The 0.5/0.25 and 1/3 factors mean no single normalised input reaches an actuator's limit on
//! its own (τM = 1 is half thrust on every motor), so the limits are checked per actuator after
//! mixing ([`within_limits`]).

use nalgebra::SMatrix;

use super::geometry::AirshipParams;

/// Number of normalised inputs η̄.
pub const N_ETA: usize = 9;

/// Indices into η̄.
pub const TAU_M: usize = 0;
pub const TAU_DLR: usize = 1;
pub const TAU_DFB: usize = 2;
pub const MU_M: usize = 3;
pub const MU_DLR: usize = 4;
pub const MU_DFB: usize = 5;
pub const DELTA_A: usize = 6;
pub const DELTA_E: usize = 7;
pub const DELTA_R: usize = 8;

/// Names of η̄'s entries, for messages and logs.
pub const ETA_NAMES: [&str; N_ETA] = [
    "tau_m", "tau_dlr", "tau_dfb", "mu_m", "mu_dlr", "mu_dfb", "delta_a", "delta_e", "delta_r",
];

/// Motor mixer (thrust and tilt alike): rows FL, FR, BL, BR; columns main, DLR, DFB.
pub const MOTOR_MIX: [[f64; 3]; 4] = [
    [0.5, 0.25, 0.25],
    [0.5, -0.25, 0.25],
    [0.5, 0.25, -0.25],
    [0.5, -0.25, -0.25],
];

/// Fin mixer: rows TL, TR, BL, BR; columns δa, δe, δr (δe negated from the print, see above).
pub const FIN_MIX: [[f64; 3]; 4] = [
    [1.0 / 3.0, 1.0 / 3.0, -1.0 / 3.0],
    [1.0 / 3.0, -1.0 / 3.0, -1.0 / 3.0],
    [1.0 / 3.0, 1.0 / 3.0, 1.0 / 3.0],
    [1.0 / 3.0, -1.0 / 3.0, 1.0 / 3.0],
];

/// Per-actuator normalised values: (τ ×4, µ ×4, δ ×4), in the model's orders.
pub fn mix_normalised(eta: &[f64; N_ETA]) -> ([f64; 4], [f64; 4], [f64; 4]) {
    let row = |m: &[f64; 3], e: &[f64]| m[0] * e[0] + m[1] * e[1] + m[2] * e[2];
    let tau = MOTOR_MIX.map(|m| row(&m, &eta[0..3]));
    let mu = MOTOR_MIX.map(|m| row(&m, &eta[3..6]));
    let delta = FIN_MIX.map(|m| row(&m, &eta[6..9]));
    (tau, mu, delta)
}

/// The 12 physical commands [f ×4 (N), θ ×4 (rad), ψ ×4 (rad)] for η̄. Not saturated.
pub fn mix(p: &AirshipParams, eta: &[f64; N_ETA]) -> [f64; 12] {
    let (tau, mu, delta) = mix_normalised(eta);
    let mut u = [0.0; 12];
    for i in 0..4 {
        u[i] = tau[i] * p.thrust_max;
        u[4 + i] = mu[i] * p.tilt_max;
        u[8 + i] = delta[i] * p.fin_max;
    }
    u
}

/// `mix` as the matrix it is: commands = M η̄.
pub fn mix_matrix(p: &AirshipParams) -> SMatrix<f64, 12, N_ETA> {
    let mut m = SMatrix::<f64, 12, N_ETA>::zeros();
    for i in 0..4 {
        for j in 0..3 {
            m[(i, j)] = MOTOR_MIX[i][j] * p.thrust_max;
            m[(4 + i, 3 + j)] = MOTOR_MIX[i][j] * p.tilt_max;
            m[(8 + i, 6 + j)] = FIN_MIX[i][j] * p.fin_max;
        }
    }
    m
}

/// The first actuator outside its normalised range after mixing: (name, value).
pub fn limit_violation(eta: &[f64; N_ETA]) -> Option<(&'static str, f64)> {
    const TAU: [&str; 4] = ["tau_fl", "tau_fr", "tau_bl", "tau_br"];
    const MU: [&str; 4] = ["mu_fl", "mu_fr", "mu_bl", "mu_br"];
    const DELTA: [&str; 4] = ["delta_tl", "delta_tr", "delta_bl", "delta_br"];
    let (tau, mu, delta) = mix_normalised(eta);
    // τ ∈ [−1, 1], not the dissertation's [0, 1]: this airship's propellers are reversible
    // (geometry.rs, ±thrust_max), and a slow turn needs the outer pair reversed (at 6 m/s and
    // 5 °/s the differential thrust exceeds the collective).
    let bad_sym = |t: f64| !(-1.0..=1.0).contains(&t);
    (0..4)
        .find_map(|i| bad_sym(tau[i]).then_some((TAU[i], tau[i])))
        .or_else(|| (0..4).find_map(|i| bad_sym(mu[i]).then_some((MU[i], mu[i]))))
        .or_else(|| (0..4).find_map(|i| bad_sym(delta[i]).then_some((DELTA[i], delta[i]))))
}

/// Every actuator within range after mixing: τ, µ, δ ∈ [−1, 1] (NaN fails).
pub fn within_limits(eta: &[f64; N_ETA]) -> bool {
    limit_violation(eta).is_none()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::airship::model::{Airship, AsState};
    use skein_core::math::Vec3;

    /// Body moment (L, M, N) and force of the actuators alone (motors and fins, no hull or
    /// gravity) for η̄ at 10 m/s straight ahead, minus that at `base`.
    fn actuator_wrench(a: &Airship, base: &[f64; N_ETA], eta: &[f64; N_ETA]) -> [f64; 6] {
        let w = |e: &[f64; N_ETA]| {
            let u = mix(&a.p, e);
            let mut x = AsState::zeros();
            x[3] = 1.0;
            x[7] = 10.0;
            for i in 0..12 {
                x[13 + i] = u[i];
            }
            let w = a.wrenches(&x, &Vec3::zeros());
            w.motors + w.fins
        };
        let d = w(eta) - w(base);
        [d[0], d[1], d[2], d[3], d[4], d[5]]
    }

    #[test]
    fn airship_mixer_inputs_give_their_named_moments() {
        let a = Airship::new(AirshipParams::default(), false).unwrap();
        // Tilted pods (µM = 1: every pod at 67.5°) so that τDFB has a lever; thrust half on.
        let mut base = [0.0; N_ETA];
        base[TAU_M] = 1.0;
        // (input, step, moment axis 0 = L, 1 = M, 2 = N, its sign, pods tilted)
        let cases = [
            (TAU_DLR, 0.2, 2, 1.0, false),
            (TAU_DFB, 0.2, 1, 1.0, true),
            (MU_DLR, 0.2, 0, 1.0, false),
            (MU_DFB, 0.2, 1, 1.0, false),
            (DELTA_A, 0.5, 0, 1.0, false),
            (DELTA_E, 0.5, 1, -1.0, false),
            (DELTA_R, 0.5, 2, 1.0, false),
        ];
        for (k, step, axis, sign, tilted) in cases {
            let mut b = base;
            if tilted {
                b[MU_M] = 1.0;
            }
            let mut e = b;
            e[k] += step;
            let w = actuator_wrench(&a, &b, &e);
            let m = [w[3], w[4], w[5]];
            assert!(sign * m[axis] > 0.5, "{}: moment {m:?}", ETA_NAMES[k]);
            for (j, mj) in m.iter().enumerate() {
                if j != axis {
                    assert!(
                        mj.abs() < 0.05 * m[axis].abs(),
                        "{}: parasitic moment {m:?}",
                        ETA_NAMES[k]
                    );
                }
            }
        }
        // τDFB at zero tilt: the four thrust lines are coplanar, so no moment at all.
        let mut e = base;
        e[TAU_DFB] = 0.2;
        let w = actuator_wrench(&a, &base, &e);
        assert!(w.iter().all(|v| v.abs() < 1e-9), "{w:?}");
        // τM and µM: force along x, then up, no moment about the CG's roll and yaw axes.
        let mut e = base;
        e[TAU_M] += 0.2;
        let w = actuator_wrench(&a, &base, &e);
        assert!(
            w[0] > 0.0 && w[3].abs() < 1e-9 && w[5].abs() < 1e-9,
            "{w:?}"
        );
        let mut e = base;
        e[MU_M] = 0.2;
        let w = actuator_wrench(&a, &base, &e);
        assert!(
            w[2] < 0.0 && w[3].abs() < 1e-9 && w[5].abs() < 1e-9,
            "{w:?}"
        );
    }

    #[test]
    fn airship_mixer_matrix_and_limits() {
        let p = AirshipParams::default();
        let eta = [0.9, 0.1, -0.2, 0.3, -0.1, 0.2, 0.5, -0.4, 0.7];
        let u = mix(&p, &eta);
        let m = mix_matrix(&p) * nalgebra::SVector::<f64, N_ETA>::from_column_slice(&eta);
        for i in 0..12 {
            assert!((u[i] - m[i]).abs() < 1e-12);
        }
        assert!(within_limits(&eta));
        // τM = 2 is full thrust everywhere; a differential on top exceeds one motor.
        assert!(within_limits(&[
            2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
        ]));
        assert_eq!(
            limit_violation(&[2.0, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]).map(|v| v.0),
            Some("tau_fl")
        );
        // The propellers reverse: negative thrust is in, down to full reverse.
        assert!(within_limits(&[
            -0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
        ]));
        assert!(!within_limits(&[
            -2.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
        ]));
        assert!(within_limits(&[
            0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 3.0, 0.0, 0.0
        ]));
        assert_eq!(
            limit_violation(&[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0, 0.0, 1.5]).map(|v| v.0),
            Some("delta_bl")
        );
        assert!(!within_limits(&[
            0.5,
            0.0,
            0.0,
            f64::NAN,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0
        ]));
    }
}
