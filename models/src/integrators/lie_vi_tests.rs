//! Tests of the cable models and integrators (short horizons; the long runs are scenarios).

use nalgebra::DVector;
use skein_core::math::{Mat3, Vec3, GRAVITY};

use super::lie_vi::*;
use super::lie_vi::{disc_momentum, displace, exact_jacobian};
use crate::dynamics::chain::{CableSystem, EndInput};
use crate::dynamics::slung::{self, CableParams, VehicleMass};
use crate::dynamics::{cable, catenary::Catenary, coop_rigid};

fn vehicle() -> VehicleMass {
    VehicleMass {
        mass: 1.2,
        inertia: Mat3::from_diagonal(&Vec3::new(1.367e-2, 1.367e-2, 2.586e-2)),
    }
}

fn run(
    sys: &CableSystem,
    s0: &DVector<f64>,
    integ: CableIntegrator,
    h: f64,
    t: f64,
    mut each: impl FnMut(f64, &DVector<f64>),
) -> DVector<f64> {
    let u = slung::hover_inputs(sys);
    let mut s = s0.clone();
    let mut vw = ViWorkspace::new(sys);
    let mut rw = Rk4Workspace::new(sys);
    let n = (t / h).round() as usize;
    for k in 0..n {
        match integ {
            CableIntegrator::Vi => {
                vi_step(sys, &mut s, &u, &u, h, &ViSettings::default(), &mut vw).unwrap();
            }
            CableIntegrator::Rk4 => rk4_cable_step(sys, &mut s, &u, h, &mut rw).unwrap(),
            CableIntegrator::Rk4Projected => {
                rk4_cable_step(sys, &mut s, &u, h, &mut rw).unwrap();
                project_onto_manifold(sys, &mut s);
            }
        }
        each((k + 1) as f64 * h, &s);
    }
    s
}

/// A state with every rate non-zero, to exercise all terms.
fn busy_state(sys: &CableSystem, s0: &DVector<f64>) -> DVector<f64> {
    let mut s = s0.clone();
    for g in 0..sys.n_links() {
        let q = sys.link_q(&s, g);
        let w = Vec3::new(0.3 + 0.1 * g as f64, -0.7, 0.5 * (g as f64).sin());
        let w = w - q * q.dot(&w);
        let o = crate::dynamics::chain::BASE_SLOTS + 6 * g + 3;
        s[o] = w.x;
        s[o + 1] = w.y;
        s[o + 2] = w.z;
    }
    s[3] = 0.2;
    s[4] = -0.1;
    s[5] = 0.3;
    s[15] = 0.4;
    s[16] = -0.2;
    s[17] = 0.1;
    s
}

#[test]
fn newton_jacobian_at_zero_is_the_mass_matrix() {
    let v = vehicle();
    let c = CableParams {
        links: 3,
        length: 1.0,
        link_mass: 0.05,
    };
    let sys = coop_rigid::system(
        3,
        &v,
        &c,
        1.0,
        Mat3::from_diagonal(&Vec3::new(0.08, 0.09, 0.16)),
        1.0,
        GRAVITY,
    )
    .unwrap();
    let s = busy_state(&sys, &coop_rigid::initial_state(&sys, Vec3::zeros(), 0.6));
    let n = sys.dim();
    let h = 1e-3;
    let mut ws = sys.workspace();
    sys.assemble(&s, &slung::hover_inputs(&sys), &mut ws, false);
    let qk: Vec<Vec3> = (0..sys.n_links()).map(|g| sys.link_q(&s, g)).collect();
    let rk = sys.base_r(&s);
    let mut dq = vec![Vec3::zeros(); sys.n_links()];
    let mut qn = dq.clone();
    let mut r = |z: &DVector<f64>| {
        let mut out = DVector::zeros(n);
        displace(&sys, &s, z, h, &mut dq, &mut qn);
        disc_momentum(&sys, &rk, z, h, &dq, &qk, &rk, true, &mut out);
        out
    };
    let eps = 1e-6;
    let mut worst: f64 = 0.0;
    for i in 0..n {
        let mut zp = DVector::zeros(n);
        zp[i] = eps;
        let mut zm = DVector::zeros(n);
        zm[i] = -eps;
        let col = (r(&zp) - r(&zm)) / (2.0 * eps);
        for k in 0..n {
            worst = worst.max((col[k] - ws.a[(k, i)]).abs());
        }
    }
    assert!(worst < 1e-6 * ws.a.amax(), "Jacobian mismatch {worst:.3e}");
}

#[test]
fn exact_newton_jacobian_matches_finite_differences() {
    let v = vehicle();
    let c = CableParams {
        links: 3,
        length: 1.0,
        link_mass: 0.05,
    };
    let sys = coop_rigid::system(
        3,
        &v,
        &c,
        1.0,
        Mat3::from_diagonal(&Vec3::new(0.08, 0.09, 0.16)),
        1.0,
        GRAVITY,
    )
    .unwrap();
    let s = busy_state(&sys, &coop_rigid::initial_state(&sys, Vec3::zeros(), 0.6));
    let n = sys.dim();
    let h = 0.05;
    let qk: Vec<Vec3> = (0..sys.n_links()).map(|g| sys.link_q(&s, g)).collect();
    let rk = sys.base_r(&s);
    let mut dq = vec![Vec3::zeros(); sys.n_links()];
    let mut qn = dq.clone();
    let mut r = |z: &DVector<f64>| {
        let mut out = DVector::zeros(n);
        displace(&sys, &s, z, h, &mut dq, &mut qn);
        disc_momentum(&sys, &rk, z, h, &dq, &qk, &rk, true, &mut out);
        out
    };
    // A far-from-zero z so the nonlinear terms matter.
    let z0 = DVector::from_fn(n, |i, _| 2.0 * ((i as f64) * 0.7).sin());
    let mut jac = nalgebra::DMatrix::zeros(n, n);
    let mut dmat = vec![Mat3::zeros(); sys.n_links()];
    exact_jacobian(&sys, &z0, h, &qk, &rk, &mut jac, &mut dmat);
    let eps = 1e-6;
    let mut worst: f64 = 0.0;
    for i in 0..n {
        let mut zp = z0.clone();
        zp[i] += eps;
        let mut zm = z0.clone();
        zm[i] -= eps;
        let col = (r(&zp) - r(&zm)) / (2.0 * eps);
        for k in 0..n {
            worst = worst.max((col[k] - jac[(k, i)]).abs());
        }
    }
    assert!(
        worst < 1e-6 * jac.amax(),
        "exact Jacobian mismatch {worst:.3e}"
    );
    // And the profile LU solves it.
    let b = DVector::from_fn(n, |i, _| (i as f64).cos());
    let mut x = b.clone();
    let mut lu = jac.clone();
    sys.lu_factor(&mut lu).unwrap();
    sys.lu_solve(&lu, &mut x);
    assert!((&jac * &x - &b).amax() < 1e-9);
}

fn pendulum(n: usize) -> (CableSystem, DVector<f64>) {
    let sys = cable::nlink(Vec3::zeros(), n, 1.0, 0.1, GRAVITY).unwrap();
    let d = Vec3::new(0.6f64.sin(), 0.0, 0.6f64.cos());
    let mut s = sys.straight_state(Vec3::zeros(), &[d]);
    // Bend the chain a little so the links move relative to each other.
    for g in 1..n {
        let q = Vec3::new(
            (0.6 + 0.3 * g as f64).sin(),
            0.1,
            (0.6 + 0.3 * g as f64).cos(),
        )
        .normalize();
        let o = crate::dynamics::chain::BASE_SLOTS + 6 * g;
        s[o] = q.x;
        s[o + 1] = q.y;
        s[o + 2] = q.z;
    }
    (sys, s)
}

fn run_free(
    sys: &CableSystem,
    s0: &DVector<f64>,
    integ: CableIntegrator,
    h: f64,
    t: f64,
    mut each: impl FnMut(f64, &DVector<f64>),
) {
    let u = vec![EndInput::default(); sys.cables.len()];
    let mut s = s0.clone();
    let mut vw = ViWorkspace::new(sys);
    let mut rw = Rk4Workspace::new(sys);
    let n = (t / h).round() as usize;
    for k in 0..n {
        match integ {
            CableIntegrator::Vi => {
                vi_step(sys, &mut s, &u, &u, h, &ViSettings::default(), &mut vw).unwrap();
            }
            CableIntegrator::Rk4 => rk4_cable_step(sys, &mut s, &u, h, &mut rw).unwrap(),
            CableIntegrator::Rk4Projected => {
                rk4_cable_step(sys, &mut s, &u, h, &mut rw).unwrap();
                project_onto_manifold(sys, &mut s);
            }
        }
        each((k + 1) as f64 * h, &s);
    }
}

#[test]
fn single_link_is_a_spherical_pendulum() {
    // A link with its mass at the centre is a point pendulum of length l/2.
    let sys = cable::nlink(Vec3::zeros(), 1, 0.8, 0.2, GRAVITY).unwrap();
    let th0: f64 = 0.02;
    let s0 = sys.straight_state(Vec3::zeros(), &[Vec3::new(th0.sin(), 0.0, th0.cos())]);
    let period = 2.0 * std::f64::consts::PI * (0.4 / GRAVITY).sqrt() * (1.0 + th0 * th0 / 16.0);
    for integ in [CableIntegrator::Vi, CableIntegrator::Rk4] {
        let mut crossings = Vec::new();
        let mut last = th0;
        run_free(&sys, &s0, integ, 1e-3, 5.0 * period, |t, s| {
            let x = sys.link_q(s, 0).x;
            if last > 0.0 && x <= 0.0 {
                crossings.push(t - 1e-3 * x / (x - last));
            }
            last = x;
        });
        assert!(crossings.len() >= 4, "{integ:?}: {crossings:?}");
        let measured =
            (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f64;
        assert!(
            (measured / period - 1.0).abs() < 2e-4,
            "{integ:?}: period {measured} vs {period}"
        );
    }
    // Conical motion: at angle α from the vertical the rate is √(g / (r cos α)), r = l/2.
    let alpha: f64 = 0.5;
    let r = 0.4;
    let rate = (GRAVITY / (r * alpha.cos())).sqrt();
    let q = Vec3::new(alpha.sin(), 0.0, alpha.cos());
    let mut s0 = sys.straight_state(Vec3::zeros(), &[q]);
    let w = Vec3::new(0.0, 0.0, rate);
    let w = w - q * q.dot(&w);
    let o = crate::dynamics::chain::BASE_SLOTS + 3;
    s0[o] = w.x;
    s0[o + 1] = w.y;
    s0[o + 2] = w.z;
    let mut worst: f64 = 0.0;
    run_free(&sys, &s0, CableIntegrator::Vi, 1e-3, 5.0, |_, s| {
        worst = worst.max((sys.link_q(s, 0).z - alpha.cos()).abs());
    });
    assert!(worst < 1e-5, "cone angle drifted by {worst}");
}

#[test]
fn vi_energy_bounded_while_rk4_drifts() {
    // Coarse step on a free 2-link chain: VI's energy error oscillates without a trend;
    // RK4's grows (numerical dissipation).
    let (sys, s0) = pendulum(2);
    let u = vec![EndInput::default(); 1];
    let e0 = sys.diagnostics(&s0, &u).energy;
    let scale = 0.1 * GRAVITY;
    let h = 0.02;
    let t = 1000.0;
    let mut out = Vec::new();
    for integ in [CableIntegrator::Vi, CableIntegrator::Rk4] {
        let (mut first, mut last, mut end) = (0.0f64, 0.0f64, 0.0);
        run_free(&sys, &s0, integ, h, t, |tt, s| {
            let e = (sys.diagnostics(s, &u).energy - e0) / scale;
            if tt < 0.1 * t {
                first = first.max(e.abs());
            }
            if tt > 0.9 * t {
                last = last.max(e.abs());
            }
            end = e;
        });
        out.push((first, last, end));
    }
    let (vi, rk) = (out[0], out[1]);
    // Measured on the bent chain (h = 20 ms, 1000 s): VI 2.47e-4 in the first and 2.50e-4 in
    // the last tenth; RK4 8.8e-5 → 4.8e-4, ending at −3.4e-4. At 400 s RK4's loss (−1.9e-4)
    // had not yet passed VI's bounded oscillation, hence the longer run.
    assert!(vi.1 < 1.5 * vi.0, "VI energy error grew: {vi:?}");
    assert!(rk.1 > 5.0 * rk.0, "RK4 energy did not drift: {rk:?}");
    assert!(rk.2 < 0.0 && rk.2.abs() > vi.1, "RK4 {rk:?} vs VI {vi:?}");
}

#[test]
fn vi_keeps_the_manifold_and_momentum() {
    let v = vehicle();
    let c = CableParams {
        links: 5,
        length: 1.0,
        link_mass: 0.04,
    };
    let sys = coop_rigid::system(
        4,
        &v,
        &c,
        1.0,
        Mat3::from_diagonal(&Vec3::new(0.0835, 0.0835, 0.1667)),
        1.0,
        GRAVITY,
    )
    .unwrap();
    let s0 = busy_state(&sys, &coop_rigid::initial_state(&sys, Vec3::zeros(), 0.5));
    let u = slung::hover_inputs(&sys);
    let p0 = sys.diagnostics(&s0, &u).momentum;
    let mut s = s0.clone();
    let mut vw = ViWorkspace::new(&sys);
    let mut rw = Rk4Workspace::new(&sys);
    let mut s_rk = s0.clone();
    for _ in 0..2000 {
        vi_step(&sys, &mut s, &u, &u, 1e-3, &ViSettings::default(), &mut vw).unwrap();
        rk4_cable_step(&sys, &mut s_rk, &u, 1e-3, &mut rw).unwrap();
    }
    let d = sys.diagnostics(&s, &u);
    let d_rk = sys.diagnostics(&s_rk, &u);
    assert!(d.q_norm_err < 1e-13, "VI |q| drift {:.3e}", d.q_norm_err);
    assert!(d.orth_err < 1e-13, "VI RᵀR drift {:.3e}", d.orth_err);
    assert!(d.twist_err < 1e-12, "VI twist {:.3e}", d.twist_err);
    assert!(
        (d.momentum - p0).amax() < 1e-9,
        "VI momentum drift {:.3e}",
        (d.momentum - p0).amax()
    );
    // RK4 leaves the manifold measurably in the same run.
    assert!(
        d_rk.q_norm_err > 100.0 * d.q_norm_err.max(1e-16),
        "RK4 {:.3e}",
        d_rk.q_norm_err
    );
}

fn state_error(sys: &CableSystem, a: &DVector<f64>, b: &DVector<f64>) -> f64 {
    let mut e = (sys.base_x(a) - sys.base_x(b)).norm();
    for g in 0..sys.n_links() {
        e = e.max((sys.link_q(a, g) - sys.link_q(b, g)).norm());
    }
    e
}

#[test]
fn vi_is_second_order_and_matches_the_continuous_model() {
    let (sys, s0) = {
        let c = CableParams {
            links: 4,
            length: 1.0,
            link_mass: 0.02,
        };
        let sys = slung::system(&vehicle(), &c, 0.5, GRAVITY).unwrap();
        let s = busy_state(&sys, &slung::initial_state(&sys, Vec3::zeros(), 0.5));
        (sys, s)
    };
    let t = 0.5;
    let fine = run(&sys, &s0, CableIntegrator::Rk4, 2.5e-5, t, |_, _| {});
    let e1 = state_error(
        &sys,
        &run(&sys, &s0, CableIntegrator::Vi, 1e-3, t, |_, _| {}),
        &fine,
    );
    let e2 = state_error(
        &sys,
        &run(&sys, &s0, CableIntegrator::Vi, 5e-4, t, |_, _| {}),
        &fine,
    );
    let e3 = state_error(
        &sys,
        &run(&sys, &s0, CableIntegrator::Vi, 2.5e-4, t, |_, _| {}),
        &fine,
    );
    let (r1, r2) = (e1 / e2, e2 / e3);
    assert!(
        (3.5..4.5).contains(&r1) && (3.5..4.5).contains(&r2),
        "order ratios {r1:.3} {r2:.3} ({e1:.3e} {e2:.3e} {e3:.3e})"
    );
    // Short horizon: the VI at 1 ms agrees with the continuous model (this initial state is
    // deliberately violent: every link spinning).
    assert!(e1 < 5e-4, "VI vs continuous model {e1:.3e}");
}

#[test]
fn static_shape_is_an_equilibrium_and_tends_to_the_catenary() {
    let a = Vec3::zeros();
    let b = Vec3::new(1.5, 0.2, -0.3);
    let (len, mass) = (2.0, 0.2);
    let cat = Catenary::between(a, b, len, mass * GRAVITY / len).unwrap();
    let mut prev = (f64::INFINITY, f64::INFINITY);
    for n in [10, 20, 40] {
        let sh = cable::static_between(a, b, n, len, mass, GRAVITY).unwrap();
        // The dynamic model at rest in this shape, with the end force of the far support,
        // has zero acceleration (eq. 2.4), and the fixed-end multiplier λ (eq. 2.5) equals it.
        let sys = cable::nlink(a, n, len, mass, GRAVITY).unwrap();
        let s = sh.state(&sys, a);
        let mut ws = sys.workspace();
        let res = sh.equilibrium_residual(&sys, &s, &mut ws).unwrap();
        assert!(res < 1e-9, "n={n}: not at rest, max accel {res:.3e}");
        let lam = cable::fixed_end_accel(&sys, &s, b, (1.0, 10.0), &mut ws).unwrap();
        assert!(
            (lam - sh.end_force).norm() < 1e-8 * sh.end_force.norm(),
            "λ {lam} vs {}",
            sh.end_force
        );
        assert!(ws.d.amax() < 1e-8);
        // Shape and end tension errors against the catenary shrink with n.
        let shape = sh
            .joints
            .iter()
            .enumerate()
            .map(|(j, p)| (p - cat.point_at_arc(len * j as f64 / n as f64)).norm())
            .fold(0.0, f64::max);
        let (t1, _) = cat.end_tensions();
        let tens = (sh.start_force.norm() - t1).abs() / t1;
        assert!(
            shape < 0.6 * prev.0 && tens < 0.6 * prev.1,
            "n={n}: {shape:.3e} {tens:.3e} vs {prev:?}"
        );
        prev = (shape, tens);
    }
    assert!(prev.0 < 5e-4 && prev.1 < 1e-4, "{prev:?}");
}

#[test]
fn free_rigid_body_attitude_vi() {
    let j = Mat3::from_diagonal(&Vec3::new(1.367e-2, 1.367e-2 * 1.3, 2.586e-2));
    let ji = j.try_inverse().unwrap();
    let mut r = Mat3::identity();
    let mut w = Vec3::new(3.0, 0.5, 1.0);
    let e0 = 0.5 * w.dot(&(j * w));
    let l0 = (r * j * w).norm();
    let mut worst: f64 = 0.0;
    for _ in 0..20000 {
        let (r1, w1) = so3_vi_step(
            &j,
            &ji,
            &r,
            &w,
            &Vec3::zeros(),
            &Vec3::zeros(),
            1e-3,
            &ViSettings::default(),
        )
        .unwrap();
        r = r1;
        w = w1;
        worst = worst.max((0.5 * w.dot(&(j * w)) - e0).abs() / e0);
    }
    assert!((r.transpose() * r - Mat3::identity()).norm() < 1e-13);
    assert!(
        ((r * j * w).norm() - l0).abs() < 1e-12 * l0,
        "spatial momentum"
    );
    assert!(worst < 1e-5, "energy {worst:.3e}");
}

#[test]
fn non_convergence_is_an_error_not_a_silent_step() {
    // 40 light links at 1 ms: the chain's zig-zag mode (link centres still, joints
    // alternating, inertia only from the end masses) is far too stiff; the VI must say so.
    let (sys, s0) = slung::dissertation_single(40, GRAVITY);
    let u = slung::hover_inputs(&sys);
    let mut s = s0.clone();
    let mut vw = ViWorkspace::new(&sys);
    let mut failed = false;
    for _ in 0..50 {
        match vi_step(&sys, &mut s, &u, &u, 1e-3, &ViSettings::default(), &mut vw) {
            Ok(_) => assert!(s.iter().all(|x| x.is_finite())),
            Err(ViError::NoConvergence { .. })
            | Err(ViError::NotFinite)
            | Err(ViError::Chain(_)) => {
                failed = true;
                break;
            }
            Err(e) => panic!("unexpected {e}"),
        }
    }
    assert!(failed, "expected the VI to report non-convergence");
}

#[test]
fn hanging_chain_tensions_and_vehicle_sense() {
    // A cable hanging straight down from a fixed point, at rest: the tension at link j's
    // centre is the weight below it.
    let n = 8;
    let sys = cable::nlink(Vec3::zeros(), n, 1.0, 0.4, GRAVITY).unwrap();
    let s = sys.straight_state(Vec3::zeros(), &[Vec3::z()]);
    let u = [EndInput::default()];
    let mut ws = sys.workspace();
    let mut sd = DVector::zeros(sys.state_len());
    let mut t = Vec::new();
    sys.link_tensions(&s, &u, &mut ws, &mut sd, &mut t).unwrap();
    let ml = 0.4 / n as f64;
    for (j, tj) in t.iter().enumerate() {
        let want = ml * GRAVITY * (n as f64 - j as f64 - 0.5);
        assert!((tj - want).abs() < 1e-9, "link {j}: {tj} vs {want}");
    }
    // The vehicle's view of the slung load: payload straight below a level vehicle.
    let c = CableParams {
        links: 4,
        length: 1.0,
        link_mass: 0.01,
    };
    let sys = slung::system(&vehicle(), &c, 0.5, GRAVITY).unwrap();
    let s = slung::initial_state(&sys, Vec3::new(1.0, 2.0, 3.0), std::f64::consts::FRAC_PI_2);
    let v = sys.vehicle_sense(&s, 0);
    assert!((v.position - Vec3::new(1.0, 2.0, 2.0)).norm() < 1e-12);
    assert!((v.cable_direction - Vec3::z()).norm() < 1e-12);
    assert!((v.attachment_relative - Vec3::new(0.0, 0.0, 1.0)).norm() < 1e-12);
    // And the tensions in the hovering system: payload weight at the bottom, more above.
    let u = slung::hover_inputs(&sys);
    let mut ws = sys.workspace();
    let mut sd = DVector::zeros(sys.state_len());
    sys.link_tensions(&s, &u, &mut ws, &mut sd, &mut t).unwrap();
    let want0 = (0.5 + 0.5 * 0.01) * GRAVITY;
    assert!((t[0] - want0).abs() < 1e-9, "{} vs {want0}", t[0]);
}

#[test]
fn rigid_payload_vi_is_second_order_against_the_continuous_model() {
    let c = CableParams {
        links: 2,
        length: 1.0,
        link_mass: 0.05,
    };
    let j = Mat3::from_diagonal(&Vec3::new(0.08, 0.09, 0.16));
    let sys = coop_rigid::system(3, &vehicle(), &c, 1.0, j, 1.0, GRAVITY).unwrap();
    let s0 = busy_state(&sys, &coop_rigid::initial_state(&sys, Vec3::zeros(), 0.7));
    let t = 0.3;
    let err = |a: &DVector<f64>, b: &DVector<f64>| {
        state_error(&sys, a, b).max((sys.base_r(a) - sys.base_r(b)).norm())
    };
    let fine = run(&sys, &s0, CableIntegrator::Rk4, 2.5e-5, t, |_, _| {});
    let e: Vec<f64> = [2e-3, 1e-3, 5e-4]
        .iter()
        .map(|&h| err(&run(&sys, &s0, CableIntegrator::Vi, h, t, |_, _| {}), &fine))
        .collect();
    let (r1, r2) = (e[0] / e[1], e[1] / e[2]);
    assert!(
        (3.3..4.7).contains(&r1) && (3.3..4.7).contains(&r2),
        "order ratios {r1:.3} {r2:.3} ({e:?})"
    );
    assert!(e[1] < 1e-3, "VI vs continuous model {:.3e}", e[1]);
}

#[test]
fn damped_fixed_end_cable_settles_onto_the_static_shape() {
    // Eq. 2.5: both ends held, λ from the constraint. Start from a straight-ish guess that
    // misses the far support, add joint damping, and let it settle: the rest shape is the
    // static equilibrium (and so approaches the catenary as N grows) and λ the end force.
    let (a, b) = (Vec3::zeros(), Vec3::new(1.2, 0.0, -0.2));
    let (n, len, mass) = (10, 1.6, 0.16);
    let sys = cable::nlink(a, n, len, mass, GRAVITY).unwrap();
    let sh = cable::static_between(a, b, n, len, mass, GRAVITY).unwrap();
    let mut s = sys.straight_state(a, &[Vec3::z()]);
    for (g, q) in sh.q.iter().enumerate() {
        // Perturb the static shape by a smooth bend.
        let bend = Vec3::new(
            0.0,
            0.15 * (g as f64 * 0.7).sin(),
            0.1 * (g as f64 * 0.4).cos(),
        );
        let q = (q + bend).normalize();
        let o = crate::dynamics::chain::BASE_SLOTS + 6 * g;
        s[o] = q.x;
        s[o + 1] = q.y;
        s[o + 2] = q.z;
    }
    let mut ws = sys.workspace();
    let (h, damping) = (5e-4, 4.0);
    let mut lam = Vec3::zeros();
    for _ in 0..(30.0 / h) as usize {
        lam = cable::fixed_end_accel(&sys, &s, b, (1.0, 20.0), &mut ws).unwrap();
        for g in 0..n {
            let o = crate::dynamics::chain::BASE_SLOTS + 6 * g;
            let q = sys.link_q(&s, g);
            let mut w = sys.link_w(&s, g);
            let wd = Vec3::new(ws.d[3 * g], ws.d[3 * g + 1], ws.d[3 * g + 2]);
            w += (wd - w * damping) * h;
            w -= q * q.dot(&w);
            let q1 = skein_core::math::so3_exp(&(w * h)) * q;
            for k in 0..3 {
                s[o + k] = q1[k];
                s[o + 3 + k] = w[k];
            }
        }
    }
    let worst = (0..n)
        .map(|g| (sys.link_q(&s, g) - sh.q[g]).norm())
        .fold(0.0, f64::max);
    assert!(
        worst < 1e-4,
        "rest shape differs from the static solution by {worst:.3e}"
    );
    assert!(
        (lam - sh.end_force).norm() < 1e-3 * sh.end_force.norm(),
        "λ {lam} vs {}",
        sh.end_force
    );
    assert!(
        (sys.end_position(&s, 0) - b).norm() < 1e-6,
        "end constraint"
    );
}

/// The Newton stopping rule scales with the step: vi-single (10 links, 1 m, 30° at rest) runs
/// at h = 1e-3, 1e-4, 2e-5 and 1e-5 s (a fixed 1e-12 tolerance failed on the first step at
/// 1e-5 s, below the residual's rounding floor); the error against a fine RK4 falls as h², and
/// the momentum stays conserved to the Newton
/// tolerance summed over the steps (under 1e-7 kg m/s, 2e-8 of m √(gL), over up to 20,000
/// steps).
#[test]
fn vi_runs_at_small_steps_and_stays_second_order() {
    let (sys, s0) = slung::dissertation_single(10, GRAVITY);
    let t = 0.2;
    let fine = run(&sys, &s0, CableIntegrator::Rk4, 1e-5, t, |_, _| {});
    let u = slung::hover_inputs(&sys);
    let p0 = sys.diagnostics(&s0, &u).momentum;
    let mut errs = Vec::new();
    for h in [1e-3, 1e-4, 2e-5, 1e-5] {
        let mut drift: f64 = 0.0;
        let end = run(&sys, &s0, CableIntegrator::Vi, h, t, |_, s| {
            drift = drift.max((sys.diagnostics(s, &u).momentum - p0).norm());
        });
        assert!(drift < 1e-7, "h = {h}: momentum drift {drift:.3e}");
        errs.push(state_error(&sys, &end, &fine));
    }
    // Second order once h is small enough for the chain's fast modes (at 1 ms it is not yet
    // asymptotic: ×30 to 1e-4): ×25 from 1e-4 to 2e-5, ×4 from 2e-5 to 1e-5.
    let (r1, r2) = (errs[1] / errs[2], errs[2] / errs[3]);
    assert!(
        (18.0..32.0).contains(&r1) && (3.2..4.8).contains(&r2),
        "second order: ratios {r1:.1} (×25) and {r2:.2} (×4), errors {errs:?}"
    );
}

/// RK4 projected onto the manifold keeps the links unit length, untwisted and the attitudes
/// orthonormal where plain RK4 drifts off (Table 4.1's rigid-payload team, 2 s, busy start).
#[test]
fn projected_rk4_stays_on_the_manifold() {
    let (sys, s0) = coop_rigid::table_4_1(GRAVITY);
    let s0 = busy_state(&sys, &s0);
    let u = slung::hover_inputs(&sys);
    let (mut a, mut b) = (s0.clone(), s0.clone());
    let mut rw = Rk4Workspace::new(&sys);
    for _ in 0..2000 {
        rk4_cable_step(&sys, &mut a, &u, 1e-3, &mut rw).unwrap();
        rk4_cable_step(&sys, &mut b, &u, 1e-3, &mut rw).unwrap();
        project_onto_manifold(&sys, &mut b);
    }
    let (da, db) = (sys.diagnostics(&a, &u), sys.diagnostics(&b, &u));
    assert!(
        db.q_norm_err < 1e-14 && db.orth_err < 1e-13,
        "{:.3e} {:.3e}",
        db.q_norm_err,
        db.orth_err
    );
    assert!(db.twist_err < 1e-12, "twist {:.3e}", db.twist_err);
    assert!(
        da.q_norm_err > 1e3 * db.q_norm_err.max(1e-16),
        "plain RK4 drifts: {:.3e}",
        da.q_norm_err
    );
}

#[test]
fn joint_damping_dissipates_in_both_integrators_and_they_agree() {
    // A bent 4-link chain on a fixed support with damping between its links: its energy only
    // falls (6% in 2 s), never rising in a step; VI and RK4 integrate the same damping force
    // (their paths agree to O(h) over 2 s). (At 10x this damping the VI's Newton iteration did
    // not converge on this light chain: a limit of its explicit damping not yet charted.)
    let (mut sys, s0) = pendulum(4);
    sys.cables[0].joint_damping = 0.002;
    let u = vec![EndInput::default(); 1];
    let e0 = sys.diagnostics(&s0, &u).energy;
    let h = 1e-3;
    let mut ends = Vec::new();
    for integ in [CableIntegrator::Vi, CableIntegrator::Rk4] {
        let mut prev = e0;
        let mut rise: f64 = 0.0;
        let mut last = s0.clone();
        run_free(&sys, &s0, integ, h, 2.0, |_, s| {
            let e = sys.diagnostics(s, &u).energy;
            rise = rise.max(e - prev);
            prev = e;
            last.copy_from(s);
        });
        println!("{integ:?}: energy {e0:.6} -> {prev:.6} J, largest one-step rise {rise:.2e} J");
        assert!(
            prev < e0 - 1e-3,
            "{integ:?} did not dissipate: {e0} -> {prev}"
        );
        assert!(rise < 1e-6, "{integ:?} energy rose by {rise}");
        ends.push(last);
    }
    let d = (0..4)
        .map(|g| (sys.link_q(&ends[0], g) - sys.link_q(&ends[1], g)).norm())
        .fold(0.0, f64::max);
    assert!(d < 1e-2, "VI and RK4 damped paths differ by {d}");
    // Undamped, the same chain keeps its energy (the VI to its bounded error).
    sys.cables[0].joint_damping = 0.0;
    let mut worst: f64 = 0.0;
    run_free(&sys, &s0, CableIntegrator::Vi, h, 2.0, |_, s| {
        worst = worst.max((sys.diagnostics(s, &u).energy - e0).abs());
    });
    assert!(worst < 1e-4, "undamped energy error {worst}");
}

/// The profile Cholesky (rows interleaved across the cables, 1/L_ii on the diagonal) solves
/// `A x = b` as a dense factorisation does, re-assembling over it restores `A` exactly, and the
/// tensions from the VI's own factor equal those from a fresh one to the bit.
#[test]
fn profile_cholesky_solves_and_the_vi_factor_is_reused_exactly() {
    let c = CableParams {
        links: 5,
        length: 2.0,
        link_mass: 0.2,
    };
    let j = Mat3::from_diagonal(&Vec3::new(0.08, 0.09, 0.16));
    let sys = coop_rigid::system(4, &vehicle(), &c, 1.0, j, 1.0, GRAVITY).unwrap();
    let s = busy_state(&sys, &coop_rigid::initial_state(&sys, Vec3::zeros(), 0.6));
    let n = sys.dim();
    let u = slung::hover_inputs(&sys);
    let mut ws = sys.workspace();
    sys.assemble(&s, &u, &mut ws, false);
    let a = ws.a.clone();
    let b = DVector::from_fn(n, |i, _| ((i * 7919) % 13) as f64 - 6.0);
    let dense = a.clone().cholesky().expect("A is SPD").solve(&b);
    sys.factor(&mut ws.a).unwrap();
    let mut x = b.clone();
    sys.solve(&ws.a, &mut x);
    let err = (&x - &dense).amax() / dense.amax();
    assert!(err < 1e-12, "relative error {err:.3e}");
    assert!((&a * &x - &b).amax() < 1e-10 * b.amax());
    // Assembling over a factor (no full fill) gives the matrix a fresh workspace does.
    sys.assemble(&s, &u, &mut ws, false);
    assert_eq!(ws.a, a);

    // One VI step, then the tensions at its state from its factor and from scratch.
    let mut s1 = s.clone();
    let mut vw = ViWorkspace::new(&sys);
    assert!(vw.mass_factor().is_none());
    vi_step(&sys, &mut s1, &u, &u, 1e-3, &ViSettings::default(), &mut vw).unwrap();
    let (mut sd, mut t_fresh, mut t_reused) = (DVector::zeros(sys.state_len()), vec![], vec![]);
    sys.link_axial_tensions(&s1, &u, &mut ws, &mut sd, &mut t_fresh)
        .unwrap();
    let l = vw.mass_factor().expect("factored after a step");
    sys.link_axial_tensions_factored(&s1, &u, l, &mut ws, &mut sd, &mut t_reused);
    assert_eq!(t_fresh, t_reused);
    vw.reset();
    assert!(vw.mass_factor().is_none());
}
