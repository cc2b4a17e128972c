//! Lie-group variational integrator for the cable systems (dissertation §2.2, eq. 2.59–2.78,
//! Algorithm 1), plus RK4 on the continuous model as the baseline.
//!
//! Discrete Lagrangian (midpoint rule, eq. 2.63): kinetic energy of the lumped masses from the
//! finite differences `(y_{k+1} − y_k)/h`, rigid-body terms `Tr[(I − F)J_d]/h` (eq. 2.67), and
//! the trapezoidal potential. Group updates: `R_{k+1} = R_k F_k` on SO(3) and
//! `q_{k+1} = F_k q_k` on S², with `F_k = exp(h ŵ)`. The discrete Legendre transforms
//! (eq. 2.71–2.74 for one vehicle, 2.75–2.78 for the point payload; the rigid payload adds
//! its SO(3) terms in the same form) are
//!   p_k     = J_kᵀ P(Δ) + K⁻(F) − h/2 Q_k          (solved for the step, implicit)
//!   p_{k+1} = J_{k+1}ᵀ P(Δ) + K⁺(F) + h/2 Q_{k+1}  (explicit)
//! with `P` the discrete momenta of the lumped masses, `K⁻ = (F J_d − J_d Fᵀ)^∨/h`,
//! `K⁺ = (J_d F − Fᵀ J_d)^∨/h` and `Q` the generalised gravity and end forces. The implicit
//! equation is solved by Newton's method in the unknowns `z = (w_links…, v̄, Ω̄)` (mean rates
//! over the step). Its Jacobian at `z = 0` is exactly the continuous mass matrix `A(q_k)`
//! (checked against finite differences in the tests), which is factored once per step and
//! reused for the Legendre transform back to velocities, so each step costs one profile
//! Cholesky. That chord iteration contracts by O(h·|rates|) per iteration; when it is slow
//! (violent motion, stiff light links) the step switches to full Newton with the exact analytic
//! Jacobian at `z` (same block pattern; profile LU; backtracking line search; also checked
//! against finite differences). Not reaching the tolerance within the iteration cap is an
//! error, never a silent step.
//!
//! Vehicle attitudes are decoupled (eq. 2.21) and use Lee's SO(3) variational integrator:
//! `(F J_d − J_d Fᵀ)^∨ = h Π_k + h²/2 τ_k`, `Π_{k+1} = Fᵀ Π_k + h/2 (Fᵀ τ_k + τ_{k+1})`.

use nalgebra::DVector;
use skein_core::math::{e3, hat, so3_exp, vee, Mat3, Vec3};

use crate::dynamics::chain::{
    m3, put3, put_m3, v3, Base, CableSystem, ChainError, EndInput, Workspace, BASE_SLOTS,
};

/// Which integrator a cable scenario uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CableIntegrator {
    /// Lie-group variational integrator.
    Vi,
    /// Classical RK4 on the continuous model (no projection), the dissertation's baseline.
    Rk4,
    /// RK4 followed by a projection back onto the configuration manifold each step: unit
    /// links, no twist, orthonormal attitudes ([`project_onto_manifold`]).
    Rk4Projected,
}

#[derive(Debug, thiserror::Error)]
pub enum ViError {
    #[error("variational integrator: Newton did not converge in {iters} iterations (residual {residual:.3e}, tolerance {tol:.3e})")]
    NoConvergence {
        iters: usize,
        residual: f64,
        tol: f64,
    },
    #[error("vehicle attitude step did not converge (residual {0:.3e})")]
    AttitudeNoConvergence(f64),
    #[error(transparent)]
    Chain(#[from] ChainError),
    #[error("state is not finite")]
    NotFinite,
}

/// Newton settings.
#[derive(Debug, Clone, Copy)]
pub struct ViSettings {
    /// Relative residual tolerance on the discrete Legendre equation (default 1e-12).
    pub tol: f64,
    /// Iteration cap (default 25).
    pub max_iter: usize,
}

impl Default for ViSettings {
    fn default() -> Self {
        Self {
            tol: 1e-12,
            max_iter: 25,
        }
    }
}

/// Scratch for the VI; holds the factored mass matrix of the current configuration and the
/// current discrete momentum. Allocated once per model.
#[derive(Debug, Clone)]
pub struct ViWorkspace {
    ws: Workspace,
    p: DVector<f64>,
    b: DVector<f64>,
    z: DVector<f64>,
    r: DVector<f64>,
    dz: DVector<f64>,
    dq: Vec<Vec3>,
    qn: Vec<Vec3>,
    qk: Vec<Vec3>,
    jac: nalgebra::DMatrix<f64>,
    dmat: Vec<Mat3>,
    ready: bool,
    /// `z` holds the last step's solution (a warm start for the next).
    warm: bool,
    /// `z_prev` holds the solution of the step before it (the start is then extrapolated).
    warm2: bool,
    z_prev: DVector<f64>,
    /// `ws.a` holds the factor of `A(q)` at the state the last step returned.
    factored: bool,
    /// Steps that needed the exact-Jacobian Newton iteration.
    pub exact_steps: u64,
    /// Newton iterations of the last step.
    pub last_iters: usize,
    /// Largest iteration count seen.
    pub max_iters_seen: usize,
    /// Steps accepted at the residual's rounding floor (Newton stagnated there).
    pub floor_accepts: u64,
}

impl ViWorkspace {
    pub fn new(sys: &CableSystem) -> Self {
        let n = sys.dim();
        Self {
            ws: sys.workspace(),
            p: DVector::zeros(n),
            b: DVector::zeros(n),
            z: DVector::zeros(n),
            r: DVector::zeros(n),
            dz: DVector::zeros(n),
            dq: vec![Vec3::zeros(); sys.n_links()],
            qn: vec![Vec3::zeros(); sys.n_links()],
            qk: vec![Vec3::zeros(); sys.n_links()],
            jac: nalgebra::DMatrix::zeros(n, n),
            dmat: vec![Mat3::zeros(); sys.n_links()],
            exact_steps: 0,
            ready: false,
            warm: false,
            warm2: false,
            z_prev: DVector::zeros(n),
            factored: false,
            last_iters: 0,
            max_iters_seen: 0,
            floor_accepts: 0,
        }
    }

    /// Forget the momentum (call after the state was changed from outside).
    pub fn reset(&mut self) {
        self.ready = false;
        self.warm = false;
        self.warm2 = false;
        self.factored = false;
    }

    /// The factor of the mass matrix `A(q)` at the state the last [`vi_step`] returned, for
    /// [`CableSystem::deriv_factored`]; `None` before a step, after a failed one or a
    /// [`Self::reset`].
    pub fn mass_factor(&self) -> Option<&nalgebra::DMatrix<f64>> {
        self.factored.then_some(&self.ws.a)
    }
}

/// Generalised applied force (gravity and end forces) at the configuration `s`, added into
/// `out` scaled by `scale`.
fn applied(
    sys: &CableSystem,
    s: &DVector<f64>,
    u: &[EndInput],
    scale: f64,
    out: &mut DVector<f64>,
) {
    let ge3 = e3() * sys.gravity;
    let tb = 3 * sys.n_links;
    let r = sys.base_r(s);
    let mut ft = ge3 * (sys.m00 - sys.cable_mass.iter().sum::<f64>());
    let mut tr = Vec3::zeros();
    for (c, spec) in sys.cables.iter().enumerate() {
        let f = sys.end_force(s, c, &u[c]);
        for j in 0..spec.links {
            let g = sys.link_off[c] + j;
            let q = sys.link_q(s, g);
            let t =
                q.cross(&(ge3 * sys.m0[c][j] + f * spec.link_length)) + sys.damping_torque(s, c, j);
            add3(out, 3 * g, &(t * scale));
        }
        let fc = ge3 * sys.cable_mass[c] + f;
        ft += fc;
        tr += spec.attach.cross(&(r.transpose() * fc));
    }
    if sys.nb >= 3 {
        add3(out, tb, &(ft * scale));
    }
    if sys.nb == 6 {
        add3(out, tb + 3, &(tr * scale));
    }
}

/// Configuration after a step with unknowns `z`: fills `dq` (Δq per link) and `qn` (q_{k+1}).
#[doc(hidden)]
pub fn displace(
    sys: &CableSystem,
    s: &DVector<f64>,
    z: &DVector<f64>,
    h: f64,
    dq: &mut [Vec3],
    qn: &mut [Vec3],
) {
    for g in 0..sys.n_links {
        let q = sys.link_q(s, g);
        let w = v3(z, 3 * g);
        let wp = w - q * q.dot(&w);
        let wn = wp.norm();
        let th = h * wn;
        let q1 = if wn > 0.0 {
            q * th.cos() + wp.cross(&q) * (th.sin() / wn)
        } else {
            q
        };
        qn[g] = q1;
        dq[g] = q1 - q;
    }
}

/// Discrete momentum `J_cfgᵀ P(Δ) + K(F)` at the configuration `cfg` (links `qc`, rotation
/// `rc`); `minus` selects K⁻ and adds the no-twist gauge term.
#[allow(clippy::too_many_arguments)]
#[doc(hidden)]
pub fn disc_momentum(
    sys: &CableSystem,
    r_k: &Mat3,
    z: &DVector<f64>,
    h: f64,
    dq: &[Vec3],
    qc: &[Vec3],
    rc: &Mat3,
    minus: bool,
    out: &mut DVector<f64>,
) {
    let tb = 3 * sys.n_links;
    let rigid = matches!(sys.base, Base::Rigid { .. });
    let dx = if sys.nb >= 3 {
        v3(z, tb) * h
    } else {
        Vec3::zeros()
    };
    let f = if rigid {
        so3_exp(&(v3(z, tb + 3) * h))
    } else {
        Mat3::identity()
    };
    let m_p = sys.m00 - sys.cable_mass.iter().sum::<f64>();
    let mut mom_t = dx * (m_p / h);
    let mut mom_r = Vec3::zeros();
    for (c, spec) in sys.cables.iter().enumerate() {
        let n = spec.links;
        let off = sys.link_off[c];
        let mm = &sys.mm[c];
        let m0 = &sys.m0[c];
        let da = if rigid {
            dx + r_k * ((f - Mat3::identity()) * spec.attach)
        } else {
            dx
        };
        let mut pc = da * sys.cable_mass[c];
        for j in 0..n {
            pc += dq[off + j] * m0[j];
            let mut e = da * m0[j];
            for i in 0..n {
                e += dq[off + i] * mm[j * n + i];
            }
            let mut t = qc[off + j].cross(&e) / h;
            if minus {
                let q = qc[off + j];
                t += q * (mm[j * n + j] * q.dot(&v3(z, 3 * (off + j))));
            }
            put3(out, 3 * (off + j), &t);
        }
        pc /= h;
        mom_t += pc;
        if rigid {
            mom_r += spec.attach.cross(&(rc.transpose() * pc));
        }
    }
    if sys.nb >= 3 {
        put3(out, tb, &mom_t);
    }
    if rigid {
        let jd = Mat3::identity() * (0.5 * sys.j_p.trace()) - sys.j_p;
        let k = if minus {
            f * jd - jd * f.transpose()
        } else {
            jd * f - f.transpose() * jd
        };
        put3(out, tb + 3, &(mom_r + vee(&k) / h));
    }
}

/// Right Jacobian of the SO(3) exponential: `d exp(φ̂) = exp(φ̂) (J_r(φ) dφ)^`.
fn so3_right_jacobian(phi: &Vec3) -> Mat3 {
    let t2 = phi.norm_squared();
    let k = hat(phi);
    let (a, b) = if t2 < 1e-8 {
        (0.5 - t2 / 24.0, 1.0 / 6.0 - t2 / 120.0)
    } else {
        let t = t2.sqrt();
        ((1.0 - t.cos()) / t2, (t - t.sin()) / (t2 * t))
    };
    Mat3::identity() - k * a + k * k * b
}

/// `∂q_{k+1}/∂w` for `q_{k+1} = cos(hρ) q + sin(hρ)/ρ · a`, `a = w × q`, `ρ = |a|`.
fn s2_step_jacobian(q: &Vec3, w: &Vec3, h: f64) -> Mat3 {
    let qh = hat(q);
    let a = w.cross(q);
    let rho = a.norm();
    let th = h * rho;
    if th < 1e-6 {
        // Series: D = −s(ρ) q̂ + O(h²ρ), s → h(1 − θ²/6).
        let s = h * (1.0 - th * th / 6.0);
        let g = if rho > 0.0 {
            -(qh.transpose() * a) / rho
        } else {
            Vec3::zeros()
        };
        let sp = -h * th * h / 3.0;
        return (q * (-h * th.sin()) + a * sp) * g.transpose() - qh * s;
    }
    let s = th.sin() / rho;
    let sp = (th * th.cos() - th.sin()) / (rho * rho);
    // ∂ρ/∂w = (aᵀ/ρ)(−q̂) as a row: gᵀ with g = −q̂ᵀ a / ρ = q̂ a / ρ.
    let g = (qh * a) / rho;
    (q * (-h * th.sin()) + a * sp) * g.transpose() - qh * s
}

/// Exact Jacobian `∂r/∂z` of the implicit step equation at `z` (same block pattern as `A`).
#[allow(clippy::too_many_arguments)]
#[doc(hidden)]
pub fn exact_jacobian(
    sys: &CableSystem,
    z: &DVector<f64>,
    h: f64,
    qk: &[Vec3],
    rk: &Mat3,
    jac: &mut nalgebra::DMatrix<f64>,
    dmat: &mut [Mat3],
) {
    jac.as_mut_slice().fill(0.0);
    let tb = 3 * sys.n_links;
    let rb = tb + 3;
    let rigid = matches!(sys.base, Base::Rigid { .. });
    let (f, jr) = if rigid {
        let phi = v3(z, rb) * h;
        (so3_exp(&phi), so3_right_jacobian(&phi))
    } else {
        (Mat3::identity(), Mat3::identity())
    };
    for g in 0..sys.n_links {
        dmat[g] = s2_step_jacobian(&qk[g], &v3(z, 3 * g), h);
    }
    let set = |jac: &mut nalgebra::DMatrix<f64>, r0: usize, c0: usize, m: &Mat3| {
        for rr in 0..3 {
            for cc in 0..3 {
                jac[(r0 + rr, c0 + cc)] += m[(rr, cc)];
            }
        }
    };
    let mut rot_rot = Mat3::zeros();
    for (c, spec) in sys.cables.iter().enumerate() {
        let n = spec.links;
        let off = sys.link_off[c];
        let mm = &sys.mm[c];
        let m0 = &sys.m0[c];
        let mc = sys.cable_mass[c];
        // ∂Δa_c/∂Ω̄ = −h R_k F r̂_c J_r
        let da_dw = if rigid {
            -(rk * f * hat(&spec.attach) * jr) * h
        } else {
            Mat3::zeros()
        };
        let rtr = if rigid {
            hat(&spec.attach) * rk.transpose()
        } else {
            Mat3::zeros()
        };
        for j in 0..n {
            let gj = off + j;
            let qh = hat(&qk[gj]);
            for i in 0..n {
                let gi = off + i;
                let mut blk = qh * dmat[gi] * (mm[j * n + i] / h);
                if i == j {
                    blk += qk[gj] * qk[gj].transpose() * mm[j * n + j];
                }
                set(jac, 3 * gj, 3 * gi, &blk);
            }
            if sys.nb >= 3 {
                set(jac, 3 * gj, tb, &(qh * m0[j]));
                set(jac, tb, 3 * gj, &(dmat[gj] * (m0[j] / h)));
            }
            if rigid {
                set(jac, 3 * gj, rb, &(qh * da_dw * (m0[j] / h)));
                set(jac, rb, 3 * gj, &(rtr * dmat[gj] * (m0[j] / h)));
            }
        }
        if rigid {
            set(jac, tb, rb, &(da_dw * (mc / h)));
            set(jac, rb, tb, &(rtr * mc));
            rot_rot += rtr * da_dw * (mc / h);
        }
    }
    if sys.nb >= 3 {
        set(jac, tb, tb, &(Mat3::identity() * sys.m00));
    }
    if rigid {
        let jd = Mat3::identity() * (0.5 * sys.j_p.trace()) - sys.j_p;
        for k in 0..3 {
            let w = jr * Vec3::ith(k, h);
            let wh = hat(&w);
            let col = vee(&(f * wh * jd + jd * wh * f.transpose())) / h;
            for rr in 0..3 {
                rot_rot[(rr, k)] += col[rr];
            }
        }
        set(jac, rb, rb, &rot_rot);
    }
}

fn add3(s: &mut DVector<f64>, o: usize, v: &Vec3) {
    s[o] += v.x;
    s[o + 1] += v.y;
    s[o + 2] += v.z;
}

fn amax(v: &DVector<f64>) -> f64 {
    v.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

/// Size of the momentum terms for the rounding floor: the total mass times the larger of a
/// link's length and its square (link angular momenta go as m ℓ², the base's as m ℓ).
fn rounding_scale(sys: &CableSystem) -> f64 {
    let l = sys
        .cables
        .iter()
        .map(|c| c.link_length)
        .fold(0.0f64, f64::max);
    sys.total_mass() * l.max(l * l).max(1e-3)
}

/// Writes the generalised velocity `u` into the state's velocity slots.
fn write_velocity(sys: &CableSystem, s: &mut DVector<f64>, u: &DVector<f64>) {
    let tb = 3 * sys.n_links;
    for g in 0..sys.n_links {
        put3(s, BASE_SLOTS + 6 * g + 3, &v3(u, 3 * g));
    }
    if sys.nb >= 3 {
        put3(s, 3, &v3(u, tb));
    }
    if sys.nb == 6 {
        put3(s, 15, &v3(u, tb + 3));
    }
}

/// One VI step `(q_k, p_k) → (q_{k+1}, p_{k+1})` (Algorithm 1), in place. `u_k` and `u_k1` are
/// the end inputs at `t_k` and `t_{k+1}` (midpoint forcing `f⁻ = h/2 f_k`, `f⁺ = h/2 f_{k+1}`).
/// Returns the Newton iteration count.
pub fn vi_step(
    sys: &CableSystem,
    s: &mut DVector<f64>,
    u_k: &[EndInput],
    u_k1: &[EndInput],
    h: f64,
    set: &ViSettings,
    vw: &mut ViWorkspace,
) -> Result<usize, ViError> {
    vw.factored = false;
    if !vw.ready {
        // Continuous Legendre transform of the initial (q0, q̇0), eq. 2.22–2.23.
        sys.momentum_of(s, &mut vw.ws, &mut vw.p);
        sys.factor(&mut vw.ws.a)?;
        vw.ready = true;
    }
    vw.b.copy_from(&vw.p);
    applied(sys, s, u_k, 0.5 * h, &mut vw.b);
    // Stop relative to the momenta, but never below the residual's rounding floor: the
    // discrete momenta are built from (q_{k+1} − q_k)/h, so their rounding error grows like
    // ε·Σ|M Δq|/h ~ ε m ℓ²/h (a fixed 1e-12 is out of reach at h ≲ 2e-5 s).
    let floor = 4.0 * f64::EPSILON * rounding_scale(sys) / h;
    let tol = (set.tol * amax(&vw.b).max(1.0)).max(floor);
    // Warm start from the last two steps' solutions, extrapolated (the mean rates change
    // smoothly over h: 2.4 -> 1.x Newton iterations a step on coop4); a fresh workspace starts
    // from rest.
    if !vw.warm {
        vw.z.fill(0.0);
        vw.warm = true;
        vw.warm2 = false;
    } else if vw.warm2 {
        vw.dz.copy_from(&vw.z);
        vw.z.axpy(-1.0, &vw.z_prev, 2.0);
        vw.z_prev.copy_from(&vw.dz);
    } else {
        vw.z_prev.copy_from(&vw.z);
        vw.warm2 = true;
    }
    let mut iters = 0;
    let rk = sys.base_r(s);
    for g in 0..sys.n_links {
        vw.qk[g] = sys.link_q(s, g);
    }
    let mut prev = f64::INFINITY;
    let mut exact = false;
    let mut alpha = 1.0;
    loop {
        displace(sys, s, &vw.z, h, &mut vw.dq, &mut vw.qn);
        disc_momentum(sys, &rk, &vw.z, h, &vw.dq, &vw.qk, &rk, true, &mut vw.r);
        vw.r -= &vw.b;
        let res = amax(&vw.r);
        tracing::trace!(iters, res, tol, exact, alpha, "vi newton");
        if res <= tol {
            break;
        }
        // Stagnation at the rounding floor: accept, and count it.
        if iters >= 3 && res >= 0.9 * prev && res <= 10.0 * floor {
            vw.floor_accepts += 1;
            break;
        }
        if iters >= set.max_iter {
            return Err(ViError::NoConvergence {
                iters,
                residual: res,
                tol,
            });
        }
        iters += 1;
        // Backtrack a full-Newton step that did not reduce the residual.
        if exact && (res >= prev || res.is_nan()) && alpha > 1e-3 {
            alpha *= 0.5;
            vw.z.axpy(alpha, &vw.dz, 1.0);
            continue;
        }
        if !res.is_finite() {
            return Err(ViError::NotFinite);
        }
        // The chord iteration (Jacobian A(q_k), exact at z = 0) contracts by O(h·rates);
        // when that is slow, switch to full Newton with the exact Jacobian at z.
        if !exact && iters >= 3 && res > 0.05 * prev {
            exact = true;
            vw.exact_steps += 1;
        }
        prev = res;
        alpha = 1.0;
        if exact {
            exact_jacobian(sys, &vw.z, h, &vw.qk, &rk, &mut vw.jac, &mut vw.dmat);
            sys.lu_factor(&mut vw.jac)?;
            sys.lu_solve(&vw.jac, &mut vw.r);
        } else {
            sys.solve(&vw.ws.a, &mut vw.r);
        }
        vw.dz.copy_from(&vw.r);
        vw.z -= &vw.dz;
    }
    // Group updates.
    let tb = 3 * sys.n_links;
    if sys.nb >= 3 {
        let x = v3(s, 0) + v3(&vw.z, tb) * h;
        put3(s, 0, &x);
    }
    if sys.nb == 6 {
        let f = so3_exp(&(v3(&vw.z, tb + 3) * h));
        put_m3(s, 6, &(rk * f));
    }
    for g in 0..sys.n_links {
        put3(s, BASE_SLOTS + 6 * g, &vw.qn[g]);
    }
    // Discrete Legendre transform at k+1 (explicit), eq. 2.73–2.74.
    let r1 = sys.base_r(s);
    disc_momentum(sys, &rk, &vw.z, h, &vw.dq, &vw.qn, &r1, false, &mut vw.p);
    applied(sys, s, u_k1, 0.5 * h, &mut vw.p);
    // Velocities from momenta, with A(q_{k+1}) factored for the next step too.
    sys.assemble(s, u_k1, &mut vw.ws, false);
    sys.factor(&mut vw.ws.a)?;
    vw.r.copy_from(&vw.p);
    sys.solve(&vw.ws.a, &mut vw.r);
    write_velocity(sys, s, &vw.r);
    // Vehicle attitudes (decoupled).
    for (c, spec) in sys.cables.iter().enumerate() {
        if let Some(j) = spec.end_inertia {
            let o = sys.quad_off(c);
            let r = m3(s, o);
            let w = v3(s, o + 9);
            let (r1, w1) = so3_vi_step(
                &j,
                &sys.j_q_inv[c],
                &r,
                &w,
                &u_k[c].torque,
                &u_k1[c].torque,
                h,
                set,
            )?;
            put_m3(s, o, &r1);
            put3(s, o + 9, &w1);
        }
    }
    vw.last_iters = iters;
    vw.max_iters_seen = vw.max_iters_seen.max(iters);
    vw.factored = true;
    Ok(iters)
}

/// Lee's SO(3) variational step for a free rigid body with torque (body frame).
#[allow(clippy::too_many_arguments)]
pub fn so3_vi_step(
    j: &Mat3,
    j_inv: &Mat3,
    r: &Mat3,
    w: &Vec3,
    tau_k: &Vec3,
    tau_k1: &Vec3,
    h: f64,
    set: &ViSettings,
) -> Result<(Mat3, Vec3), ViError> {
    let pi = j * w;
    let rhs = pi * h + tau_k * (0.5 * h * h);
    let jd = Mat3::identity() * (0.5 * j.trace()) - j;
    let tol = set.tol * rhs.amax().max(1.0) * h;
    let mut th = j_inv * rhs;
    let mut f = so3_exp(&th);
    for it in 0..=set.max_iter {
        f = so3_exp(&th);
        let g = vee(&(f * jd - jd * f.transpose())) - rhs;
        if g.amax() <= tol {
            break;
        }
        if it == set.max_iter {
            return Err(ViError::AttitudeNoConvergence(g.amax()));
        }
        th -= j_inv * g;
    }
    let pi1 = f.transpose() * (pi + tau_k * (0.5 * h)) + tau_k1 * (0.5 * h);
    Ok((r * f, j_inv * pi1))
}

/// Scratch for RK4 on the continuous cable model.
#[derive(Debug, Clone)]
pub struct Rk4Workspace {
    ws: Workspace,
    k: [DVector<f64>; 4],
    tmp: DVector<f64>,
}

impl Rk4Workspace {
    pub fn new(sys: &CableSystem) -> Self {
        let n = sys.state_len();
        Self {
            ws: sys.workspace(),
            k: std::array::from_fn(|_| DVector::zeros(n)),
            tmp: DVector::zeros(n),
        }
    }
}

/// One classical RK4 step on `A u̇ = d` with the inputs held (the baseline; no projection
/// back onto S² or SO(3), as in the dissertation's comparison).
/// Project a state back onto the manifold: each link direction normalised and its angular
/// velocity made perpendicular to it, and the payload's and vehicles' attitudes replaced by
/// their nearest rotations (polar decomposition, via SVD).
pub fn project_onto_manifold(sys: &CableSystem, s: &mut DVector<f64>) {
    let nearest = |m: Mat3| -> Mat3 {
        let svd = m.svd(true, true);
        match (svd.u, svd.v_t) {
            (Some(u), Some(vt)) => u * vt,
            _ => m,
        }
    };
    for g in 0..sys.n_links {
        let o = BASE_SLOTS + 6 * g;
        let q = v3(s, o).normalize();
        let w = v3(s, o + 3);
        put3(s, o, &q);
        put3(s, o + 3, &(w - q * w.dot(&q)));
    }
    if sys.nb == 6 {
        let r = nearest(m3(s, 6));
        put_m3(s, 6, &r);
    }
    for (c, spec) in sys.cables.iter().enumerate() {
        if spec.end_inertia.is_some() {
            let o = sys.quad_off(c);
            let r = nearest(m3(s, o));
            put_m3(s, o, &r);
        }
    }
}

pub fn rk4_cable_step(
    sys: &CableSystem,
    s: &mut DVector<f64>,
    u: &[EndInput],
    h: f64,
    rw: &mut Rk4Workspace,
) -> Result<(), ViError> {
    let Rk4Workspace { ws, k, tmp } = rw;
    sys.deriv(s, u, ws, &mut k[0])?;
    for (i, c) in [(1usize, 0.5), (2, 0.5), (3, 1.0)] {
        tmp.copy_from(s);
        tmp.axpy(c * h, &k[i - 1], 1.0);
        let (done, rest) = k.split_at_mut(i);
        let _ = done;
        sys.deriv(tmp, u, ws, &mut rest[0])?;
    }
    s.axpy(h / 6.0, &k[0], 1.0);
    s.axpy(h / 3.0, &k[1], 1.0);
    s.axpy(h / 3.0, &k[2], 1.0);
    s.axpy(h / 6.0, &k[3], 1.0);
    if s.iter().any(|x| !x.is_finite()) {
        return Err(ViError::NotFinite);
    }
    Ok(())
}
