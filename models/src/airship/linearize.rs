//! §3.2.1.1 "Linearization of the Airship Model": the 12-state rate function ξ̇ = f(ξ, η̄) with
//! ξ = [x y z u v w φ θ ψ p q r] (nose position NED, air-relative body velocity v_B/W, ZYX
//! Euler angles, body rates) and the Jacobians A = ∂f/∂ξ, B = ∂f/∂η̄ about a trim point, by
//! central differences (the dissertation derives the kinematic rows in closed form,
//! §3.2.1.1.1–3.2.1.1.2, and leaves the force partials of §3.2.1.1.3–3.2.1.1.4 symbolic; the
//! tests check the closed forms). Longitudinal (u, w, θ, q) and lateral-directional
//! (v, φ, p, r) subsystems as in §3.2.1.2.
//!
//! The actuators sit at their commanded values (mixed η̄, not saturated): the first-order lags
//! of the 25-state model (Remark 3.2.5) are outside the linear design, as in the dissertation.
//! Free flight: no ground contact.

use nalgebra::{SMatrix, SVector};
use skein_core::math::{UnitQuat, Vec3};

use super::mixer::{mix, N_ETA};
use super::model::{Airship, AsState};
use super::trim::TrimPoint;

/// Number of linear-model states ξ.
pub const N_XI: usize = 12;

pub const LON_STATES: [usize; 4] = [3, 5, 7, 10];
pub const LON_INPUTS: [usize; 5] = [0, 2, 3, 5, 7];
pub const LAT_STATES: [usize; 4] = [4, 6, 9, 11];
pub const LAT_INPUTS: [usize; 4] = [1, 4, 6, 8];

/// Column error (step-halving discrepancy, relative to the column's size) above which a
/// Jacobian column is reported as inaccurate.
pub const COLUMN_TOL: f64 = 1e-5;

/// The linear model ∆ξ̇ = A ∆ξ + B ∆η̄.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Linear {
    pub a: SMatrix<f64, 12, 12>,
    pub b: SMatrix<f64, 12, 9>,
}

fn select<const RR: usize, const CC: usize, const R: usize, const C: usize>(
    m: &SMatrix<f64, RR, CC>,
    rows: &[usize; R],
    cols: &[usize; C],
) -> SMatrix<f64, R, C> {
    SMatrix::from_fn(|i, j| m[(rows[i], cols[j])])
}

impl Linear {
    /// (u, w, θ, q) with (τM, τDFB, µM, µDFB, δe): ξ indices [3,5,7,10], η̄ indices [0,2,3,5,7]
    pub fn longitudinal(&self) -> (SMatrix<f64, 4, 4>, SMatrix<f64, 4, 5>) {
        (
            select(&self.a, &LON_STATES, &LON_STATES),
            select(&self.b, &LON_STATES, &LON_INPUTS),
        )
    }

    /// (v, φ, p, r) with (τDLR, µDLR, δa, δr): ξ indices [4,6,9,11], η̄ indices [1,4,6,8]
    pub fn lateral(&self) -> (SMatrix<f64, 4, 4>, SMatrix<f64, 4, 4>) {
        (
            select(&self.a, &LAT_STATES, &LAT_STATES),
            select(&self.b, &LAT_STATES, &LAT_INPUTS),
        )
    }
}

/// How trustworthy the numerical Jacobians are: per column, the step-halving discrepancy of
/// [`central_jacobian`].
#[derive(Debug, Clone, Copy)]
pub struct JacobianCheck {
    pub a_col_error: [f64; N_XI],
    pub b_col_error: [f64; N_ETA],
}

impl JacobianCheck {
    /// Columns above [`COLUMN_TOL`]: (true for A / false for B, column).
    pub fn flagged(&self) -> impl Iterator<Item = (bool, usize)> + '_ {
        let a =
            (0..N_XI).filter(|&j| self.a_col_error[j].is_nan() || self.a_col_error[j] > COLUMN_TOL);
        let b = (0..N_ETA)
            .filter(|&j| self.b_col_error[j].is_nan() || self.b_col_error[j] > COLUMN_TOL);
        a.map(|j| (true, j)).chain(b.map(|j| (false, j)))
    }
}

/// Central-difference Jacobian of `f` at `x`, step h_j = ε^(1/3) max(|x_j|, scale_j) (the
/// step that balances truncation and rounding), with a step-halving comparison per column:
/// returns the Jacobian at h and each column's discrepancy |D(h) − D(h/2)|∞ relative to
/// max(|D|∞, 1e-6 max(|f(x)|∞, 1) / max(|x_j|, scale_j)) (a column that is only rounding noise
/// next to the function's own size is not flagged).
pub fn central_jacobian<const N: usize, const M: usize, F>(
    f: F,
    x: &SVector<f64, N>,
    scale: &SVector<f64, N>,
) -> (SMatrix<f64, M, N>, [f64; N])
where
    F: Fn(&SVector<f64, N>) -> SVector<f64, M>,
{
    let cbrt_eps = f64::EPSILON.cbrt();
    let mut jac = SMatrix::<f64, M, N>::zeros();
    let mut err = [0.0; N];
    let f0 = f(x).amax().max(1.0);
    let diff = |j: usize, h: f64| {
        let (mut xp, mut xm) = (*x, *x);
        xp[j] += h;
        xm[j] -= h;
        // The step actually represented in floating point.
        (f(&xp) - f(&xm)) / (xp[j] - xm[j])
    };
    for j in 0..N {
        let s = x[j].abs().max(scale[j]);
        let h = cbrt_eps * s;
        let d1 = diff(j, h);
        let d2 = diff(j, 0.5 * h);
        err[j] = (d1 - d2).amax() / d1.amax().max(1e-6 * f0 / s);
        jac.set_column(j, &d1);
    }
    (jac, err)
}

/// The 25-state model state for ξ with the actuators at their commands for η̄.
pub fn full_state(model: &Airship, xi: &[f64; N_XI], eta: &[f64; N_ETA]) -> AsState {
    let mut x = AsState::zeros();
    x[0] = xi[0];
    x[1] = xi[1];
    x[2] = xi[2];
    let q = UnitQuat::from_euler_angles(xi[6], xi[7], xi[8]);
    x[3] = q.w;
    x[4] = q.i;
    x[5] = q.j;
    x[6] = q.k;
    x[7] = xi[3];
    x[8] = xi[4];
    x[9] = xi[5];
    x[10] = xi[9];
    x[11] = xi[10];
    x[12] = xi[11];
    let u = mix(&model.p, eta);
    for (k, v) in u.iter().enumerate() {
        x[13 + k] = *v;
    }
    x
}

/// ξ̇ in a steady wind (NED, m/s): the wind only moves the position, since v_B/W is
/// air-relative.
pub fn rates_in_wind(
    model: &Airship,
    xi: &[f64; N_XI],
    eta: &[f64; N_ETA],
    wind: &Vec3,
) -> [f64; N_XI] {
    let x = full_state(model, xi, eta);
    let v = Airship::view(&x);
    let w = model.wrenches(&x, wind);
    let total = w.gravity + w.hull + w.fins + w.motors;
    let acc = model.accel(&v.v_rel, &v.omega, &total);
    let pos = Airship::inertial_velocity(&v, wind);
    let (sp, cp) = xi[6].sin_cos();
    let (tt, ct) = (xi[7].tan(), xi[7].cos());
    let (p, q, r) = (xi[9], xi[10], xi[11]);
    let qr = q * sp + r * cp;
    [
        pos.x,
        pos.y,
        pos.z,
        acc[0],
        acc[1],
        acc[2],
        p + qr * tt,
        q * cp - r * sp,
        qr / ct,
        acc[3],
        acc[4],
        acc[5],
    ]
}

/// ξ̇ = f(ξ, η̄) in still air.
pub fn rates(model: &Airship, xi: &[f64; 12], eta: &[f64; 9]) -> [f64; 12] {
    rates_in_wind(model, xi, eta, &Vec3::zeros())
}

/// Finite-difference scales: positions and velocities 1 m, m/s; angles, rates and normalised
/// inputs 0.1.
fn xi_scale() -> SVector<f64, N_XI> {
    SVector::<f64, N_XI>::from_column_slice(&[
        1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1,
    ])
}

/// A, B at (ξ0, η̄0) in a steady wind, with the accuracy of every column.
pub fn linearize_at(
    model: &Airship,
    xi0: &[f64; N_XI],
    eta0: &[f64; N_ETA],
    wind: &Vec3,
) -> (Linear, JacobianCheck) {
    let xs = SVector::<f64, N_XI>::from_column_slice(xi0);
    let es = SVector::<f64, N_ETA>::from_column_slice(eta0);
    let fx = |x: &SVector<f64, N_XI>| {
        let xi: [f64; N_XI] = x.as_slice().try_into().unwrap_or([f64::NAN; N_XI]);
        SVector::<f64, N_XI>::from(rates_in_wind(model, &xi, eta0, wind))
    };
    let fu = |e: &SVector<f64, N_ETA>| {
        let eta: [f64; N_ETA] = e.as_slice().try_into().unwrap_or([f64::NAN; N_ETA]);
        SVector::<f64, N_XI>::from(rates_in_wind(model, xi0, &eta, wind))
    };
    let (a, a_col_error) = central_jacobian(fx, &xs, &xi_scale());
    let (b, b_col_error) = central_jacobian(fu, &es, &SVector::<f64, N_ETA>::repeat(0.1));
    (
        Linear { a, b },
        JacobianCheck {
            a_col_error,
            b_col_error,
        },
    )
}

/// A, B about a trim point (still air). Inaccurate columns are logged as warnings; use
/// [`linearize_at`] for the check itself.
pub fn linearize(model: &Airship, trim: &TrimPoint) -> Linear {
    let (lin, check) = linearize_at(model, &trim.xi, &trim.eta, &Vec3::zeros());
    for (is_a, j) in check.flagged() {
        let (m, e) = if is_a {
            ("A", check.a_col_error[j])
        } else {
            ("B", check.b_col_error[j])
        };
        tracing::warn!(
            "airship linearisation at {}: {m} column {j} inaccurate (step-halving discrepancy {e:.1e})",
            trim.demand
        );
    }
    lin
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::airship::geometry::{AirshipParams, RHO_AIR};
    use skein_core::math::{Mat3, GRAVITY};

    fn ship() -> Airship {
        Airship::new(AirshipParams::default(), false).unwrap()
    }

    /// A generic (not trimmed) point: every angle and rate nonzero.
    const XI: [f64; 12] = [
        3.0, -2.0, -40.0, 8.0, 0.7, 0.9, 0.2, 0.15, 0.6, 0.05, -0.04, 0.08,
    ];
    const ETA: [f64; 9] = [0.8, 0.1, 0.05, 0.1, -0.05, 0.05, 0.2, 0.3, -0.2];

    #[test]
    fn airship_central_jacobian_of_known_function() {
        let f = |x: &SVector<f64, 3>| {
            SVector::<f64, 2>::new(x[0].sin() * x[1], x[2].exp() + x[0] * x[0] * x[1] * x[2])
        };
        let x = SVector::<f64, 3>::new(0.7, -1.3, 0.4);
        let (j, err) = central_jacobian(f, &x, &SVector::repeat(1.0));
        let exact = SMatrix::<f64, 2, 3>::new(
            0.7f64.cos() * -1.3,
            0.7f64.sin(),
            0.0,
            2.0 * 0.7 * -1.3 * 0.4,
            0.49 * 0.4,
            0.4f64.exp() + 0.49 * -1.3,
        );
        assert!((j - exact).amax() < 1e-9, "{j} vs {exact}");
        assert!(err.iter().all(|&e| e < COLUMN_TOL), "{err:?}");
        // A kink between h/2 and h: the halving comparison flags that column only.
        let h = f64::EPSILON.cbrt();
        let kink = |x: &SVector<f64, 2>| {
            SVector::<f64, 1>::new(x[0] + 10.0 * (x[0] - (1.0 + 0.7 * h)).max(0.0) + x[1])
        };
        let (_, err) = central_jacobian(
            kink,
            &SVector::<f64, 2>::new(1.0, 1.0),
            &SVector::repeat(1.0),
        );
        assert!(err[0] > 0.1 && err[1] < COLUMN_TOL, "{err:?}");
    }

    /// §3.2.1.1.1–3.2.1.1.2: the kinematic rows in closed form.
    #[test]
    fn airship_kinematic_partials_match_the_dissertation() {
        let a = ship();
        let (lin, check) = linearize_at(&a, &XI, &ETA, &Vec3::new(1.0, -2.0, 0.5));
        assert_eq!(check.flagged().count(), 0, "{check:?}");
        let (u, v, w) = (XI[3], XI[4], XI[5]);
        let (sf, cf) = XI[6].sin_cos();
        let (st, ct) = XI[7].sin_cos();
        let (ss, cs) = XI[8].sin_cos();
        let tt = st / ct;
        let (q, r) = (XI[10], XI[11]);
        let am = &lin.a;
        let tol = 1e-7;
        let close = |got: f64, want: f64, what: &str| {
            assert!((got - want).abs() < tol, "{what}: {got} vs {want}");
        };
        // ∂ẋ_I/∂v_B/W = R_BI^T (body to NED).
        let rot: Mat3 = *UnitQuat::from_euler_angles(XI[6], XI[7], XI[8])
            .to_rotation_matrix()
            .matrix();
        for i in 0..3 {
            for j in 0..3 {
                close(am[(i, 3 + j)], rot[(i, j)], "dpos/dv");
            }
            for j in [0, 1, 2, 9, 10, 11] {
                close(am[(i, j)], 0.0, "dpos/d(pos, omega)");
            }
        }
        close(
            am[(0, 6)],
            v * (sf * ss + cf * st * cs) + w * (cf * ss - sf * st * cs),
            "dx/dphi",
        );
        close(
            am[(0, 7)],
            -u * st * cs + v * sf * ct * cs + w * cf * ct * cs,
            "dx/dtheta",
        );
        close(
            am[(0, 8)],
            -u * ct * ss - v * (cf * cs + sf * st * ss) + w * (sf * cs - cf * st * ss),
            "dx/dpsi",
        );
        close(
            am[(1, 6)],
            v * (-sf * cs + cf * st * ss) - w * (cf * cs + sf * st * ss),
            "dy/dphi",
        );
        close(
            am[(1, 7)],
            -u * st * ss + v * sf * ct * ss + w * cf * ct * ss,
            "dy/dtheta",
        );
        close(
            am[(1, 8)],
            u * ct * cs - v * (cf * ss - sf * st * cs) + w * (sf * ss + cf * st * cs),
            "dy/dpsi",
        );
        close(am[(2, 6)], v * cf * ct - w * sf * ct, "dz/dphi");
        close(am[(2, 7)], -u * ct - v * sf * st - w * cf * st, "dz/dtheta");
        close(am[(2, 8)], 0.0, "dz/dpsi");
        // Euler-angle rates.
        let sec = 1.0 / ct;
        close(am[(6, 6)], (q * cf - r * sf) * tt, "dphidot/dphi");
        close(am[(6, 7)], (q * sf + r * cf) * sec * sec, "dphidot/dtheta");
        close(am[(7, 6)], -q * sf - r * cf, "dthetadot/dphi");
        close(am[(7, 7)], 0.0, "dthetadot/dtheta");
        close(am[(8, 6)], (q * cf - r * sf) * sec, "dpsidot/dphi");
        close(am[(8, 7)], (q * sf + r * cf) * tt * sec, "dpsidot/dtheta");
        for i in 6..9 {
            close(am[(i, 8)], 0.0, "deuler/dpsi");
            for j in 0..6 {
                close(am[(i, j)], 0.0, "deuler/d(pos, v)");
            }
        }
        close(am[(6, 9)], 1.0, "dphidot/dp");
        close(am[(6, 10)], sf * tt, "dphidot/dq");
        close(am[(6, 11)], cf * tt, "dphidot/dr");
        close(am[(7, 9)], 0.0, "dthetadot/dp");
        close(am[(7, 10)], cf, "dthetadot/dq");
        close(am[(7, 11)], -sf, "dthetadot/dr");
        close(am[(8, 9)], 0.0, "dpsidot/dp");
        close(am[(8, 10)], sf * sec, "dpsidot/dq");
        close(am[(8, 11)], cf * sec, "dpsidot/dr");
        // Kinematics do not see the inputs; dynamics do not see position or heading.
        for i in [0, 1, 2, 6, 7, 8] {
            for j in 0..N_ETA {
                close(lin.b[(i, j)], 0.0, "dkin/deta");
            }
        }
        for i in [3, 4, 5, 9, 10, 11] {
            for j in [0, 1, 2, 8] {
                close(am[(i, j)], 0.0, "ddyn/d(pos, psi)");
            }
        }
    }

    /// §3.2.1.1.3–3.2.1.1.4: only weight and buoyancy depend on φ and θ, through
    /// g_B = g [−sθ, sφ cθ, cφ cθ], so ∂[v̇; ω̇]/∂(φ, θ) = M⁻¹ ∂[f; τ]/∂(φ, θ) in closed form.
    #[test]
    fn airship_gravity_partials_match_closed_form() {
        let a = ship();
        let (lin, _) = linearize_at(&a, &XI, &ETA, &Vec3::zeros());
        let (sf, cf) = XI[6].sin_cos();
        let (st, ct) = XI[7].sin_cos();
        let mb = RHO_AIR * a.p.volume;
        let moment_arm = a.p.r_cg * a.p.mass - a.p.r_cov * mb;
        for (col, dg) in [
            (6, Vec3::new(0.0, cf * ct, -sf * ct) * GRAVITY),
            (7, Vec3::new(-ct, -sf * st, -cf * st) * GRAVITY),
        ] {
            let f = dg * (a.p.mass - mb);
            let t = moment_arm.cross(&dg);
            let want = a.m_inv * nalgebra::Vector6::new(f.x, f.y, f.z, t.x, t.y, t.z);
            for (k, row) in [3, 4, 5, 9, 10, 11].into_iter().enumerate() {
                let got = lin.a[(row, col)];
                assert!(
                    (got - want[k]).abs() < 1e-7 * (1.0 + want[k].abs()),
                    "row {row} col {col}: {got} vs {}",
                    want[k]
                );
            }
        }
    }

    #[test]
    fn airship_subsystems_pick_their_rows_and_columns() {
        let a = ship();
        let (lin, _) = linearize_at(&a, &XI, &ETA, &Vec3::zeros());
        let (al, bl) = lin.longitudinal();
        let (ad, bd) = lin.lateral();
        assert_eq!(al[(2, 3)], lin.a[(7, 10)]);
        assert_eq!(bl[(3, 4)], lin.b[(10, 7)]);
        assert_eq!(ad[(1, 2)], lin.a[(6, 9)]);
        assert_eq!(bd[(3, 3)], lin.b[(11, 8)]);
    }
}
