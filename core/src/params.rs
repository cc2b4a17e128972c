//! Named vehicle parameter sets (dissertation Table 4.6 and §3.1.1.3.1). Rotor speeds are in
//! rpm throughout, so `k_f` is N/rpm².

use serde::{Deserialize, Serialize};

/// Multi-rotor rigid body, rotors and drag. Units in each field's doc.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MultirotorParams {
    /// Mass, kg.
    pub mass: f64,
    /// Inertia about the CG in the FRD body frame, kg m².
    pub inertia: [[f64; 3]; 3],
    /// Arm length L from CG to rotor axis, m.
    pub arm_length: f64,
    /// Thrust coefficient k_F, N/rpm² (eq. 3.13).
    pub k_f: f64,
    /// Yaw moment per unit thrust k_M, m (eq. 3.13).
    pub k_m: f64,
    /// Body drag coefficient k_d, N s/m/rpm (§4.2.4.2).
    pub k_d: f64,
    /// Thrust loss with climb rate k_z, N s/m/rpm.
    pub k_z: f64,
    /// Thrust gain with horizontal airspeed k_h, N s²/m².
    pub k_h: f64,
    /// Drag application offset h above the CG, m.
    pub drag_offset_h: f64,
    /// Rotor speed limit, rpm.
    pub max_rpm: f64,
    /// Motor first-order time constant, s.
    pub motor_tau: f64,
}

impl MultirotorParams {
    /// DJI F450 of §4.2.4.2, Table 4.6. Mass is not given there: 1.5 kg (stated choice).
    /// ω_max is printed as 10×10⁴ rpm, inconsistent with k_F; 1×10⁴ rpm (15 N/motor) is used.
    pub const F450: Self = Self {
        mass: 1.5,
        inertia: [
            [1.3e-2, -8.8e-5, -6.56e-5],
            [-8.8e-5, 1.29e-2, 3.98e-5],
            [-6.56e-5, 3.98e-5, 2.36e-2],
        ],
        arm_length: 0.225,
        k_f: 1.5e-7,
        k_m: 0.01,
        k_d: 1.0587e-5,
        k_z: 6.2e-5,
        k_h: 2.1366e-2,
        drag_offset_h: 0.06,
        max_rpm: 10_000.0,
        motor_tau: 0.005,
    };

    /// Slung-load multi-rotor of §3.1.1.3.1: k_F = 9.12e-6 N/(rad/s)² = 1.0e-7 N/rpm², no drag.
    pub const SLUNG: Self = Self {
        mass: 1.2,
        inertia: [
            [1.367e-2, 0.0, 0.0],
            [0.0, 1.367e-2, 0.0],
            [0.0, 0.0, 2.586e-2],
        ],
        arm_length: 0.3,
        k_f: 9.12e-6 * (std::f64::consts::PI / 30.0) * (std::f64::consts::PI / 30.0),
        k_m: 1.0e-2,
        k_d: 0.0,
        k_z: 0.0,
        k_h: 0.0,
        drag_offset_h: 0.0,
        max_rpm: 10_000.0,
        motor_tau: 0.005,
    };

    pub fn named(name: &str) -> Option<Self> {
        match name {
            "f450" => Some(Self::F450),
            "slung" => Some(Self::SLUNG),
            _ => None,
        }
    }

    /// Names accepted by [`Self::named`].
    pub const NAMES: &'static [&'static str] = &["f450", "slung"];

    /// Allocation matrix of eq. 3.12: `[f, τx, τy, τz]ᵀ = A [f1 … f4]ᵀ`.
    pub fn allocation_matrix(&self) -> crate::math::Mat4 {
        let (l, k) = (self.arm_length, self.k_m);
        crate::math::Mat4::new(
            1.0, 1.0, 1.0, 1.0, 0.0, l, 0.0, -l, -l, 0.0, l, 0.0, k, -k, k, -k,
        )
    }

    /// Per-rotor thrust limit, N.
    pub fn max_thrust(&self) -> f64 {
        self.k_f * self.max_rpm * self.max_rpm
    }
}

/// Partial override of a named set, as written in a scenario's `[vehicle]` table.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MultirotorOverrides {
    pub mass: Option<f64>,
    pub inertia: Option<[[f64; 3]; 3]>,
    pub arm_length: Option<f64>,
    pub k_f: Option<f64>,
    pub k_m: Option<f64>,
    pub k_d: Option<f64>,
    pub k_z: Option<f64>,
    pub k_h: Option<f64>,
    pub drag_offset_h: Option<f64>,
    pub max_rpm: Option<f64>,
    pub motor_tau: Option<f64>,
}

impl MultirotorOverrides {
    pub fn apply(&self, mut p: MultirotorParams) -> MultirotorParams {
        macro_rules! o {
            ($($f:ident),*) => { $( if let Some(v) = self.$f { p.$f = v; } )* };
        }
        o!(
            mass,
            inertia,
            arm_length,
            k_f,
            k_m,
            k_d,
            k_z,
            k_h,
            drag_offset_h,
            max_rpm,
            motor_tau
        );
        p
    }
}
