//! Trim conditions for gain scheduling, §3.2.1.3 "Gain Scheduling" (Remark 3.2.3; the airspeed,
//! heading and altitude change trims of §3.2.1.3.1–3.2.1.3.3, Figs. 3.11, 3.14, 3.17).
//!
//! Forward flight as Remark 3.2.3 restricts it: all pods along body x and still (µM = µDLR =
//! µDFB = 0), the thrusters as a left and a right set (τDFB = 0, which has no lever at zero tilt
//! anyway). Unknowns z = [α, β, φ, θ, τM, τDLR, δa, δe, δr]; the state is
//! u = V cα cβ, v = V sβ, w = V sα cβ (α, β of v_B/W at the nose) and the turn kinematics
//! p = −ψ̇ sθ, q = ψ̇ sφ cθ, r = ψ̇ cφ cθ (so φ̇ = θ̇ = 0). Equations g(z) = 0: the six body
//! accelerations and ż = climb rate. Seven equations in nine unknowns: the lateral set
//! (β, φ, τDLR, δa, δr against side force, roll and yaw) has two spare directions.
//!
//! Choice: the trim is the minimum-norm solution, min ‖z‖ subject to g(z) = 0 (angles in rad,
//! inputs normalised). Each Gauss–Newton step is the minimum-norm solution of the linearised
//! constraints, z⁺ = J⁺(J z − g) with J⁺ the SVD pseudo-inverse (no damping: a damped
//! Jᵀ(J Jᵀ + λI)⁻¹ would bias the fixed point off g = 0), the step capped and backtracked on
//! ‖g‖ far from the solution; its fixed points satisfy g = 0 with z ⊥ null(J), the optimality
//! condition. The result is then a function of the demand alone, not of the starting guess,
//! hence continuous along a sweep, which the gain-scheduling interpolation needs.

use nalgebra::SVector;

use super::linearize::{central_jacobian, rates, N_XI};
use super::mixer::{limit_violation, N_ETA};
use super::model::Airship;

/// Bounds on the trim angles beyond which the hull model (Munk terms, cross-flow) is not
/// trusted, rad.
pub const ALPHA_MAX: f64 = 30.0 * std::f64::consts::PI / 180.0;
pub const BETA_MAX: f64 = 30.0 * std::f64::consts::PI / 180.0;
pub const ATTITUDE_MAX: f64 = 60.0 * std::f64::consts::PI / 180.0;
/// Convergence: ‖g‖∞ (m/s², rad/s², m/s) and the last step's ‖∆z‖∞.
pub const RESIDUAL_TOL: f64 = 1e-10;
const STEP_TOL: f64 = 1e-9;
const MAX_ITER: usize = 100;
/// Largest Gauss–Newton step in any unknown (rad or normalised).
const MAX_STEP: f64 = 0.2;
/// Steps of the demand continuation `trim` falls back to without a guess.
const RAMP_STEPS: usize = 8;

const NZ: usize = 9;
const NG: usize = 7;

/// A flight condition to trim for (the scheduling variables of §3.2.1.3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrimDemand {
    /// m/s, ‖v_B/W‖
    pub airspeed: f64,
    /// rad/s, ψ̇
    pub yaw_rate: f64,
    /// m/s, ż in NED: negative climbs, as the dissertation's Fig. 3.17
    pub climb_rate: f64,
}

impl TrimDemand {
    pub fn level(airspeed: f64) -> Self {
        Self {
            airspeed,
            yaw_rate: 0.0,
            climb_rate: 0.0,
        }
    }
}

impl std::fmt::Display for TrimDemand {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "V = {:.2} m/s, yaw rate = {:.2} deg/s, z-dot = {:.2} m/s",
            self.airspeed,
            self.yaw_rate.to_degrees(),
            self.climb_rate
        )
    }
}

/// A trimmed flight condition (ξ0, η̄0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrimPoint {
    pub demand: TrimDemand,
    /// ξ0 with x = y = z = ψ = 0
    pub xi: [f64; 12],
    pub eta: [f64; 9],
    /// Angle of attack and side-slip of v_B/W at the nose, rad.
    pub alpha: f64,
    pub beta: f64,
    /// ‖g‖∞ at the solution: body accelerations (m/s², rad/s²) and the climb-rate error (m/s).
    pub residual: f64,
    pub iterations: usize,
}

/// A demand that has no trim point in the forward-flight envelope.
#[derive(Debug, Clone, thiserror::Error)]
pub enum TrimError {
    #[error("no trim at {demand}: {why}")]
    InvalidDemand {
        demand: TrimDemand,
        why: &'static str,
    },
    #[error("no trim at {demand}: no convergence after {iterations} iterations (residual {residual:.2e})")]
    NoConvergence {
        demand: TrimDemand,
        residual: f64,
        iterations: usize,
    },
    #[error("no trim at {demand}: it needs {actuator} = {value:.3}, outside the actuator's range")]
    OutOfLimits {
        demand: TrimDemand,
        actuator: &'static str,
        value: f64,
    },
    #[error(
        "no trim at {demand}: it needs {angle} = {deg:.1} deg, beyond the {max_deg:.0} deg bound"
    )]
    AngleOutOfBounds {
        demand: TrimDemand,
        angle: &'static str,
        deg: f64,
        max_deg: f64,
    },
}

/// ξ and η̄ for unknowns z.
fn unpack(d: &TrimDemand, z: &SVector<f64, NZ>) -> ([f64; N_XI], [f64; N_ETA]) {
    let (alpha, beta, phi, theta) = (z[0], z[1], z[2], z[3]);
    let (sa, ca) = alpha.sin_cos();
    let (sb, cb) = beta.sin_cos();
    let (sf, cf) = phi.sin_cos();
    let (st, ct) = theta.sin_cos();
    let v = d.airspeed;
    let w = d.yaw_rate;
    let xi = [
        0.0,
        0.0,
        0.0,
        v * ca * cb,
        v * sb,
        v * sa * cb,
        phi,
        theta,
        0.0,
        -w * st,
        w * sf * ct,
        w * cf * ct,
    ];
    let eta = [z[4], z[5], 0.0, 0.0, 0.0, 0.0, z[6], z[7], z[8]];
    (xi, eta)
}

fn residual(model: &Airship, d: &TrimDemand, z: &SVector<f64, NZ>) -> SVector<f64, NG> {
    let (xi, eta) = unpack(d, z);
    let r = rates(model, &xi, &eta);
    SVector::<f64, NG>::from_column_slice(&[
        r[3],
        r[4],
        r[5],
        r[9],
        r[10],
        r[11],
        r[2] - d.climb_rate,
    ])
}

/// Unknowns of a trim point.
fn pack(t: &TrimPoint) -> SVector<f64, NZ> {
    SVector::<f64, NZ>::from_column_slice(&[
        t.alpha, t.beta, t.xi[6], t.xi[7], t.eta[0], t.eta[1], t.eta[6], t.eta[7], t.eta[8],
    ])
}

/// A level-flight starting point: thrust for the hull's axial drag plus a fifth.
fn default_guess(model: &Airship, d: &TrimDemand) -> SVector<f64, NZ> {
    let p = &model.p;
    let q0 = 0.5 * super::geometry::RHO_AIR * d.airspeed * d.airspeed;
    let drag = 1.2 * q0 * (p.cdh0 * p.s_h + p.cdg0 * p.s_g);
    // Each motor carries a quarter at 0.5 τM.
    let tau_m = drag / (2.0 * p.thrust_max);
    SVector::<f64, NZ>::from_column_slice(&[0.05, 0.0, 0.0, 0.05, tau_m, 0.0, 0.0, 0.0, 0.0])
}

/// Minimum-norm Gauss–Newton from `z`: Ok((z, residual, iterations)) or the last residual.
fn solve(
    model: &Airship,
    d: &TrimDemand,
    mut z: SVector<f64, NZ>,
) -> Result<(SVector<f64, NZ>, f64, usize), (f64, usize)> {
    let scale = SVector::<f64, NZ>::repeat(0.1);
    let mut g = residual(model, d, &z);
    for it in 1..=MAX_ITER {
        let (jac, _) = central_jacobian(|z| residual(model, d, z), &z, &scale);
        // SVD pseudo-inverse: singular values below 1e-10 σ_max count as zero, so a column
        // without effect (or a rank drop) cannot blow up the step.
        let svd = jac.svd(true, true);
        let tol = 1e-10 * svd.singular_values.max();
        let Ok(pinv) = svd.pseudo_inverse(tol) else {
            return Err((g.amax(), it));
        };
        let mut step = pinv * (jac * z - g) - z;
        let big = step.amax();
        if big > MAX_STEP {
            step *= MAX_STEP / big;
        }
        // Backtrack on ‖g‖ while far from the constraint surface; close to it the nullspace
        // part of the step may raise ‖g‖ slightly and the next step removes that.
        let g0 = g.norm();
        let mut t = 1.0;
        let (mut zn, mut gn);
        loop {
            zn = z + step * t;
            gn = residual(model, d, &zn);
            if !(gn.norm() > (1.0 - 1e-4 * t) * g0 && g0 > 1e-6 && t > 1e-3) {
                break;
            }
            t *= 0.5;
        }
        if !zn.iter().all(|v| v.is_finite()) || !gn.iter().all(|v| v.is_finite()) {
            return Err((f64::INFINITY, it));
        }
        z = zn;
        g = gn;
        if g.amax() < RESIDUAL_TOL && (step * t).amax() < STEP_TOL {
            return Ok((z, g.amax(), it));
        }
    }
    Err((g.amax(), MAX_ITER))
}

/// Checks a converged solution and builds the trim point.
fn finish(
    d: &TrimDemand,
    z: &SVector<f64, NZ>,
    res: f64,
    iterations: usize,
) -> Result<TrimPoint, TrimError> {
    let wrap = |a: f64| {
        (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
    };
    for (angle, v, max) in [
        ("alpha", wrap(z[0]), ALPHA_MAX),
        ("beta", wrap(z[1]), BETA_MAX),
        ("roll", wrap(z[2]), ATTITUDE_MAX),
        ("pitch", wrap(z[3]), ATTITUDE_MAX),
    ] {
        if v.is_nan() || v.abs() > max {
            return Err(TrimError::AngleOutOfBounds {
                demand: *d,
                angle,
                deg: v.to_degrees(),
                max_deg: max.to_degrees(),
            });
        }
    }
    let mut zw = *z;
    for k in 0..4 {
        zw[k] = wrap(z[k]);
    }
    let (xi, eta) = unpack(d, &zw);
    if let Some((actuator, value)) = limit_violation(&eta) {
        return Err(TrimError::OutOfLimits {
            demand: *d,
            actuator,
            value,
        });
    }
    Ok(TrimPoint {
        demand: *d,
        xi,
        eta,
        alpha: zw[0],
        beta: zw[1],
        residual: res,
        iterations,
    })
}

/// The trim point for a demand, from `guess` (a nearby trim point) or, without one, from a
/// level-flight guess with the yaw and climb rates ramped in if the direct solve fails.
pub fn trim(
    model: &Airship,
    d: &TrimDemand,
    guess: Option<&TrimPoint>,
) -> Result<TrimPoint, TrimError> {
    let finite = d.airspeed.is_finite() && d.yaw_rate.is_finite() && d.climb_rate.is_finite();
    if !finite {
        return Err(TrimError::InvalidDemand {
            demand: *d,
            why: "non-finite demand",
        });
    }
    if d.airspeed <= 0.0 || d.climb_rate.abs() >= d.airspeed {
        return Err(TrimError::InvalidDemand {
            demand: *d,
            why: "forward flight needs airspeed > 0 and |climb rate| < airspeed",
        });
    }
    let z0 = guess.map_or_else(|| default_guess(model, d), pack);
    match solve(model, d, z0) {
        Ok((z, res, it)) => finish(d, &z, res, it),
        Err((res, it)) if guess.is_some() || d.yaw_rate == 0.0 && d.climb_rate == 0.0 => {
            Err(TrimError::NoConvergence {
                demand: *d,
                residual: res,
                iterations: it,
            })
        }
        Err(_) => {
            // Continuation from level flight at the same airspeed.
            let mut z = default_guess(model, d);
            let mut total = 0;
            for k in 0..=RAMP_STEPS {
                let s = k as f64 / RAMP_STEPS as f64;
                let dk = TrimDemand {
                    airspeed: d.airspeed,
                    yaw_rate: s * d.yaw_rate,
                    climb_rate: s * d.climb_rate,
                };
                match solve(model, &dk, z) {
                    Ok((zk, res, it)) => {
                        total += it;
                        z = zk;
                        if k == RAMP_STEPS {
                            return finish(d, &z, res, total);
                        }
                    }
                    Err((res, it)) => {
                        return Err(TrimError::NoConvergence {
                            demand: *d,
                            residual: res,
                            iterations: total + it,
                        })
                    }
                }
            }
            Err(TrimError::NoConvergence {
                demand: *d,
                residual: f64::INFINITY,
                iterations: total,
            })
        }
    }
}

/// Trims along a path of demands, each from the previous success (continuation).
pub fn sweep(model: &Airship, demands: &[TrimDemand]) -> Vec<Result<TrimPoint, TrimError>> {
    let mut last: Option<TrimPoint> = None;
    demands
        .iter()
        .map(|d| {
            let r = trim(model, d, last.as_ref()).or_else(|e| match (&e, &last) {
                // A failed warm start may just be too far: retry cold before giving up.
                (TrimError::NoConvergence { .. }, Some(_)) => trim(model, d, None),
                _ => Err(e),
            });
            if let Ok(t) = &r {
                last = Some(*t);
            }
            r
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::airship::geometry::AirshipParams;
    use crate::airship::linearize::linearize;

    fn ship() -> Airship {
        Airship::new(AirshipParams::default(), false).unwrap()
    }

    fn dyn_rates_small(a: &Airship, t: &TrimPoint) {
        let r = rates(a, &t.xi, &t.eta);
        for k in [3, 4, 5, 6, 7, 9, 10, 11] {
            assert!(r[k].abs() < 1e-9, "{}: rate {k} = {}", t.demand, r[k]);
        }
        assert!((r[2] - t.demand.climb_rate).abs() < 1e-9);
        assert!((r[8] - t.demand.yaw_rate).abs() < 1e-9);
    }

    fn ok(r: &Result<TrimPoint, TrimError>) -> TrimPoint {
        match r {
            Ok(t) => *t,
            Err(e) => panic!("{e}"),
        }
    }

    fn at_yaw(deg: f64) -> TrimDemand {
        TrimDemand {
            airspeed: 10.0,
            yaw_rate: deg.to_radians(),
            climb_rate: 0.0,
        }
    }

    fn at_climb(c: f64) -> TrimDemand {
        TrimDemand {
            airspeed: 10.0,
            yaw_rate: 0.0,
            climb_rate: c,
        }
    }

    /// Fig. 3.11: thrust grows about quadratically with airspeed, α and δe are largest at low
    /// speed and change fastest below 6 m/s.
    #[test]
    fn airship_trim_level_flight_3_to_15() {
        let a = ship();
        let d: Vec<_> = (3..=15).map(|v| TrimDemand::level(v as f64)).collect();
        let t: Vec<_> = sweep(&a, &d).iter().map(ok).collect();
        for p in &t {
            assert!(p.residual < RESIDUAL_TOL, "{}", p.demand);
            dyn_rates_small(&a, p);
            // Remark 3.2.3: pods along x, no differential thrust, nothing lateral.
            for k in [1, 2, 3, 4, 5, 6, 8] {
                assert!(
                    p.eta[k].abs() < 1e-9,
                    "{}: eta {k} = {}",
                    p.demand,
                    p.eta[k]
                );
            }
            assert!(p.beta.abs() < 1e-9 && p.xi[6].abs() < 1e-9);
            assert!((p.alpha - p.xi[7]).abs() < 1e-9, "level: θ = α");
        }
        for w in t.windows(2) {
            assert!(w[1].eta[0] > w[0].eta[0], "thrust grows with airspeed");
            assert!(w[1].alpha < w[0].alpha, "α falls with airspeed");
            assert!(w[1].eta[7] < w[0].eta[7], "δe falls with airspeed");
        }
        // V 7 -> 14 doubles the dynamic pressure's root: thrust about ×4.
        let ratio = t[11].eta[0] / t[4].eta[0];
        assert!((3.5..4.5).contains(&ratio), "thrust ratio {ratio}");
        assert!(
            t[0].eta[7] > 0.0 && t[3].eta[7] > 0.0,
            "positive elevator at low speed"
        );
        assert!(t[0].alpha > 0.0 && t[0].alpha < 5f64.to_radians());
        let slope = |i: usize| (t[i].alpha - t[i + 1].alpha).abs();
        assert!(slope(0) > 10.0 * slope(11), "nonlinear below 6 m/s");
    }

    /// Fig. 3.14: larger |β| and |δr| with |ψ̇|, the lateral set odd in ψ̇ and the longitudinal
    /// set even; the minimum-norm trim does not depend on the starting guess.
    #[test]
    fn airship_trim_turns_are_antisymmetric() {
        let a = ship();
        let d: Vec<_> = (-10..=10).map(|y| at_yaw(y as f64)).collect();
        let t: Vec<_> = sweep(&a, &d).iter().map(ok).collect();
        for p in &t {
            assert!(p.residual < RESIDUAL_TOL, "{}", p.demand);
            dyn_rates_small(&a, p);
        }
        let mid = 10;
        for k in 1..=10 {
            let (n, p) = (&t[mid - k], &t[mid + k]);
            assert!((n.beta + p.beta).abs() < 1e-8, "β odd");
            for i in [1, 6, 8] {
                assert!((n.eta[i] + p.eta[i]).abs() < 1e-8, "η̄ {i} odd");
            }
            assert!((n.xi[6] + p.xi[6]).abs() < 1e-8, "φ odd");
            for i in [0, 7] {
                assert!((n.eta[i] - p.eta[i]).abs() < 1e-8, "η̄ {i} even");
            }
            assert!((n.alpha - p.alpha).abs() < 1e-8 && (n.xi[7] - p.xi[7]).abs() < 1e-8);
            let q = &t[mid + k - 1];
            assert!(p.beta.abs() > q.beta.abs() && p.eta[8].abs() > q.eta[8].abs());
        }
        assert!(t[20].beta.abs() > 0.5f64.to_radians());
        // Guess-independent: a cold solve lands on the swept point.
        for i in [0, 7, 20] {
            let cold = ok(&trim(&a, &d[i], None));
            for k in 0..9 {
                assert!((cold.eta[k] - t[i].eta[k]).abs() < 1e-7, "{}", d[i]);
            }
            assert!((cold.beta - t[i].beta).abs() < 1e-8);
        }
    }

    /// Fig. 3.17: climbing (ż < 0) pitches up by the flight-path angle, θ − α = asin(−ż / V).
    #[test]
    fn airship_trim_climbs() {
        let a = ship();
        let d: Vec<_> = (-6..=6).map(|c| at_climb(0.5 * c as f64)).collect();
        let t: Vec<_> = sweep(&a, &d).iter().map(ok).collect();
        for p in &t {
            assert!(p.residual < RESIDUAL_TOL, "{}", p.demand);
            dyn_rates_small(&a, p);
            let gamma = (-p.demand.climb_rate / p.demand.airspeed).asin();
            assert!((p.xi[7] - p.alpha - gamma).abs() < 1e-9, "{}", p.demand);
        }
        for w in t.windows(2) {
            // Ordered from climbing to sinking.
            assert!(w[1].xi[7] < w[0].xi[7] && w[1].eta[0] < w[0].eta[0]);
        }
        assert!(t[0].xi[7] > 15f64.to_radians());
    }

    #[test]
    fn airship_trim_unreachable_demands_are_errors() {
        let a = ship();
        match trim(&a, &TrimDemand::level(40.0), None) {
            Err(e @ TrimError::OutOfLimits { actuator, .. }) => {
                assert!(actuator.starts_with("tau"), "{e}");
                assert!(e.to_string().contains("V = 40.00 m/s"), "{e}");
            }
            r => panic!("40 m/s: {r:?}"),
        }
        let r = trim(&a, &at_yaw(60.0), None);
        assert!(r.is_err(), "60 deg/s: {r:?}");
        let r = sweep(&a, &[at_yaw(10.0), at_yaw(60.0), at_yaw(-10.0)]);
        assert!(r[0].is_ok() && r[1].is_err() && r[2].is_ok());
        assert!(matches!(
            trim(&a, &TrimDemand::level(0.0), None),
            Err(TrimError::InvalidDemand { .. })
        ));
        assert!(trim(&a, &at_climb(f64::NAN), None).is_err());
    }

    /// At a level trim the Jacobians are accurate and the longitudinal and lateral sets
    /// decouple, which is what justifies the two LQ designs of §3.2.1.2.
    #[test]
    fn airship_linearized_level_trim_decouples() {
        let a = ship();
        let t = ok(&trim(&a, &TrimDemand::level(10.0), None));
        let (lin, check) = crate::airship::linearize::linearize_at(
            &a,
            &t.xi,
            &t.eta,
            &skein_core::math::Vec3::zeros(),
        );
        assert_eq!(check.flagged().count(), 0, "{check:?}");
        use crate::airship::linearize::{LAT_INPUTS, LAT_STATES, LON_INPUTS, LON_STATES};
        let big = lin.a.amax().max(lin.b.amax());
        for &i in &LON_STATES {
            for &j in &LAT_STATES {
                assert!(lin.a[(i, j)].abs() < 1e-7 * big && lin.a[(j, i)].abs() < 1e-7 * big);
            }
            for &j in &LAT_INPUTS {
                assert!(lin.b[(i, j)].abs() < 1e-7 * big);
            }
        }
        for &i in &LAT_STATES {
            for &j in &LON_INPUTS {
                assert!(lin.b[(i, j)].abs() < 1e-7 * big);
            }
        }
        // The named inputs act on their rates: δe pitches down, δr yaws right, δa rolls right.
        assert!(lin.b[(10, 7)] < 0.0 && lin.b[(11, 8)] > 0.0 && lin.b[(9, 6)] > 0.0);
        assert!(lin.b[(3, 0)] > 0.0, "τM accelerates");
    }

    /// The 25-state model agrees: at rest at the trim point (actuators at their commands), and
    /// a side-slip disturbance grows at the rate of the lateral subsystem's unstable pole.
    #[test]
    fn airship_trim_holds_in_the_full_model() {
        use crate::airship::linearize::full_state;
        use crate::airship::model::AsInput;
        use crate::integrators::{rk4_step, OdeModel};
        let a = ship();
        let t = ok(&trim(&a, &TrimDemand::level(10.0), None));
        let u = AsInput {
            cmd: crate::airship::mixer::mix(&a.p, &t.eta),
            wind: skein_core::math::Vec3::zeros(),
            wind_accel: skein_core::math::Vec3::zeros(),
        };
        let x0 = full_state(&a, &t.xi, &t.eta);
        let d = a.deriv(0.0, &x0, &u);
        assert!((d[0] - t.xi[3] * t.xi[7].cos() - t.xi[5] * t.xi[7].sin()).abs() < 1e-12);
        assert!(d.rows(1, 24).amax() < 1e-12, "{d}");
        let lam = linearize(&a, &t)
            .lateral()
            .0
            .complex_eigenvalues()
            .iter()
            .map(|c| c.re)
            .fold(f64::MIN, f64::max);
        assert!(lam > 0.0, "{lam}");
        let mut x = x0;
        x[8] += 1e-3;
        let h = 0.01;
        let mut v2 = 0.0;
        for i in 0..400 {
            x = rk4_step(&a, i as f64 * h, &x, &u, h);
            if i == 299 {
                v2 = x[8] - x0[8];
            }
        }
        let rate = ((x[8] - x0[8]) / v2).ln();
        assert!(
            (rate - lam).abs() < 0.1 * lam,
            "growth {rate} vs pole {lam}"
        );
    }

    /// The numbers for the report: `cargo test --release -p skein-models airship_trim_table
    /// -- --ignored --nocapture`.
    #[test]
    #[ignore]
    fn airship_trim_table() {
        let a = ship();
        let eig = |t: &TrimPoint| {
            let lin = linearize(&a, t);
            let f = |v: nalgebra::OVector<nalgebra::Complex<f64>, nalgebra::Const<4>>| {
                v.iter()
                    .map(|c| format!("{:.3}{:+.3}i", c.re, c.im))
                    .collect::<Vec<_>>()
                    .join(" ")
            };
            (
                f(lin.longitudinal().0.complex_eigenvalues()),
                f(lin.lateral().0.complex_eigenvalues()),
            )
        };
        let speeds: Vec<_> = (3..=15).map(|v| TrimDemand::level(v as f64)).collect();
        for t in sweep(&a, &speeds).iter().flatten() {
            let (lon, lat) = eig(t);
            println!(
                "V {:4.1}: α {:6.3}° θ {:6.3}° τM {:.4} δe {:+.4} | lon {lon} | lat {lat}",
                t.demand.airspeed,
                t.alpha.to_degrees(),
                t.xi[7].to_degrees(),
                t.eta[0],
                t.eta[7],
            );
        }
        let yaws: Vec<_> = (-10..=10).step_by(5).map(|y| at_yaw(y as f64)).collect();
        for t in sweep(&a, &yaws).iter().flatten() {
            println!(
                "ψ̇ {:+5.1}°/s: β {:+.3}° φ {:+.3}° δr {:+.4} δa {:+.4} τDLR {:+.4} τM {:.4} δe {:+.4}",
                t.demand.yaw_rate.to_degrees(),
                t.beta.to_degrees(),
                t.xi[6].to_degrees(),
                t.eta[8],
                t.eta[6],
                t.eta[1],
                t.eta[0],
                t.eta[7],
            );
        }
        let climbs: Vec<_> = (-3..=3).map(|c| at_climb(c as f64)).collect();
        for t in sweep(&a, &climbs).iter().flatten() {
            println!(
                "ż {:+.1} m/s: θ {:+.3}° α {:+.3}° τM {:.4} δe {:+.4}",
                t.demand.climb_rate,
                t.xi[7].to_degrees(),
                t.alpha.to_degrees(),
                t.eta[0],
                t.eta[7],
            );
        }
        for d in [TrimDemand::level(40.0), at_yaw(60.0)] {
            if let Err(e) = trim(&a, &d, None) {
                println!("{e}");
            }
        }
    }
}
