//! Finite-horizon differential Riccati equation of the two-player LQ differential game
//! (dissertation §3.1.1.2): with cost
//!   C = ½ s(tf)ᵀ Qf s(tf) + ½ ∫ (sᵀQs + δu_Qᵀ R_Q δu_Q − γ² δu_wᵀ R_w δu_w) dt
//! and plant ṡ = A s + B_Q δu_Q + B_w δu_w, the co-state λ = P(t) s (eq. 3.7–3.9) gives
//!   −Ṗ = AᵀP + PA − P B_Q R_Q⁻¹ B_Qᵀ P + γ⁻² P B_w R_w⁻¹ B_wᵀ P + Q,   P(tf) = Qf   (eq. 3.10)
//! and the minimising player's law δu_Q = −K(t) s, K = R_Q⁻¹ B_Qᵀ P(t)   (eq. 3.11).
//! Without a disturbance player (`b_w = None`) this is the ordinary finite-horizon LQR.
//!
//! A and B are constant (linearisation about hover); the matrix ODE is integrated backwards in
//! time with classical RK4 on a uniform output grid, symmetrised after every step; each grid step is
//! split into as many RK4 substeps as the closed loop's stiffness needs (see [`advance`]).

use nalgebra::DMatrix;

use super::LinearError;

/// P(t) on the uniform grid `t0, t0 + dt, …, t0 + (len − 1) dt = tf`.
#[derive(Debug, Clone)]
pub struct DreSchedule {
    pub t0: f64,
    pub dt: f64,
    pub p: Vec<DMatrix<f64>>,
}

/// Feedback gains K(t) = R_Q⁻¹ B_Qᵀ P(t) on the same kind of grid; δu_Q = −K(t) s (eq. 3.11).
#[derive(Debug, Clone)]
pub struct GainSchedule {
    pub t0: f64,
    pub dt: f64,
    pub k: Vec<DMatrix<f64>>,
}

/// Linear interpolation on a uniform grid, clamped to its ends.
fn interp(t0: f64, dt: f64, m: &[DMatrix<f64>], t: f64) -> DMatrix<f64> {
    let last = m.len() - 1;
    let x = (t - t0) / dt;
    if x.is_nan() || x <= 0.0 || last == 0 {
        // Also catches NaN: the first sample is the safe answer.
        return m[0].clone();
    }
    if x >= last as f64 {
        return m[last].clone();
    }
    let i = x.floor() as usize;
    let w = x - i as f64;
    &m[i] * (1.0 - w) + &m[i + 1] * w
}

impl DreSchedule {
    /// Final time of the grid.
    pub fn tf(&self) -> f64 {
        self.t0 + self.dt * (self.p.len() - 1) as f64
    }

    /// P(t), linearly interpolated, clamped to `[t0, tf]`.
    pub fn p_at(&self, t: f64) -> DMatrix<f64> {
        interp(self.t0, self.dt, &self.p, t)
    }

    /// K(t) = R_Q⁻¹ B_Qᵀ P(t) at one time.
    pub fn gain(
        &self,
        t: f64,
        r_q: &DMatrix<f64>,
        b_q: &DMatrix<f64>,
    ) -> Result<DMatrix<f64>, LinearError> {
        let chol = chol(r_q, "R_Q")?;
        check_shape("B_Q", b_q, self.p[0].nrows(), r_q.nrows())?;
        Ok(chol.solve(&(b_q.transpose() * self.p_at(t))))
    }

    /// The whole gain schedule K(t) = R_Q⁻¹ B_Qᵀ P(t) on this grid.
    pub fn gains(
        &self,
        r_q: &DMatrix<f64>,
        b_q: &DMatrix<f64>,
    ) -> Result<GainSchedule, LinearError> {
        let chol = chol(r_q, "R_Q")?;
        check_shape("B_Q", b_q, self.p[0].nrows(), r_q.nrows())?;
        let bt = b_q.transpose();
        Ok(GainSchedule {
            t0: self.t0,
            dt: self.dt,
            k: self.p.iter().map(|p| chol.solve(&(&bt * p))).collect(),
        })
    }
}

impl GainSchedule {
    /// Final time of the grid.
    pub fn tf(&self) -> f64 {
        self.t0 + self.dt * (self.k.len() - 1) as f64
    }

    /// K(t), linearly interpolated, clamped to `[t0, tf]` (past `tf` the terminal gain holds).
    pub fn gain_at(&self, t: f64) -> DMatrix<f64> {
        interp(self.t0, self.dt, &self.k, t)
    }
}

fn check_shape(name: &str, m: &DMatrix<f64>, rows: usize, cols: usize) -> Result<(), LinearError> {
    if m.nrows() != rows || m.ncols() != cols {
        return Err(LinearError::Dimension(format!(
            "{name} is {}×{}, expected {rows}×{cols}",
            m.nrows(),
            m.ncols()
        )));
    }
    Ok(())
}

fn chol(
    r: &DMatrix<f64>,
    name: &'static str,
) -> Result<nalgebra::Cholesky<f64, nalgebra::Dyn>, LinearError> {
    if r.nrows() != r.ncols() || r.nrows() == 0 {
        return Err(LinearError::Dimension(format!(
            "{name} is {}×{}, expected square",
            r.nrows(),
            r.ncols()
        )));
    }
    if r.iter().any(|x| !x.is_finite()) {
        return Err(LinearError::NotPositiveDefinite(name));
    }
    r.clone()
        .cholesky()
        .ok_or(LinearError::NotPositiveDefinite(name))
}

/// Everything the right-hand side needs, validated once. The quadratic terms are kept as
/// `P G Gᵀ P` with `G = B L⁻ᵀ` (`R = L Lᵀ`): `B` is thin, so this costs `O(n² m)`, not `O(n³)`.
struct Rhs {
    a: DMatrix<f64>,
    q: DMatrix<f64>,
    g_q: DMatrix<f64>,
    g_w: Option<DMatrix<f64>>,
}

impl Rhs {
    /// F(P) = AᵀP + PA − P B_Q R_Q⁻¹ B_Qᵀ P + γ⁻² P B_w R_w⁻¹ B_wᵀ P + Q = −Ṗ.
    fn eval(&self, p: &DMatrix<f64>) -> DMatrix<f64> {
        let pa = p * &self.a;
        let pg = p * &self.g_q;
        let mut f = &pa + pa.transpose() + &self.q - &pg * pg.transpose();
        if let Some(g_w) = &self.g_w {
            let pgw = p * g_w;
            f += &pgw * pgw.transpose();
        }
        f
    }
}

/// `G = B L⁻ᵀ` for `R = L Lᵀ`, so that `B R⁻¹ Bᵀ = G Gᵀ`.
fn half_gain(
    b: &DMatrix<f64>,
    r: &DMatrix<f64>,
    name: &'static str,
) -> Result<DMatrix<f64>, LinearError> {
    let c = chol(r, name)?;
    check_shape(name, r, b.ncols(), b.ncols())?;
    // Solve L X = Bᵀ, then G = Xᵀ = B L⁻ᵀ.
    let x = c
        .l()
        .solve_lower_triangular(&b.transpose())
        .ok_or(LinearError::NotPositiveDefinite(name))?;
    Ok(x.transpose())
}

#[allow(clippy::too_many_arguments)]
fn setup(
    a: &DMatrix<f64>,
    b_q: &DMatrix<f64>,
    b_w: Option<&DMatrix<f64>>,
    q: &DMatrix<f64>,
    r_q: &DMatrix<f64>,
    r_w: Option<&DMatrix<f64>>,
    gamma: f64,
    qf: &DMatrix<f64>,
    tf: f64,
    dt: f64,
) -> Result<(Rhs, usize, f64), LinearError> {
    let n = a.nrows();
    check_shape("A", a, n, n)?;
    if n == 0 {
        return Err(LinearError::Dimension("A is empty".into()));
    }
    check_shape("Q", q, n, n)?;
    check_shape("Qf", qf, n, n)?;
    if b_q.nrows() != n || b_q.ncols() == 0 {
        return Err(LinearError::Dimension(format!(
            "B_Q is {}×{}, expected {n}×m",
            b_q.nrows(),
            b_q.ncols()
        )));
    }
    check_shape("R_Q", r_q, b_q.ncols(), b_q.ncols())?;
    if !(tf > 0.0 && tf.is_finite() && dt > 0.0 && dt.is_finite()) {
        return Err(LinearError::Invalid(format!(
            "need tf > 0 and dt > 0, got tf = {tf}, dt = {dt}"
        )));
    }
    let g_q = half_gain(b_q, r_q, "R_Q")?;
    let g_w = match b_w {
        None => None,
        Some(b_w) => {
            if b_w.nrows() != n {
                return Err(LinearError::Dimension(format!(
                    "B_w has {} rows, expected {n}",
                    b_w.nrows()
                )));
            }
            if !(gamma > 0.0 && gamma.is_finite()) {
                return Err(LinearError::Invalid(format!(
                    "γ must be positive, got {gamma}"
                )));
            }
            let r_w = match r_w {
                Some(r) => r.clone(),
                None => DMatrix::identity(b_w.ncols(), b_w.ncols()),
            };
            Some(half_gain(b_w, &r_w, "R_w")? / gamma)
        }
    };
    // A whole number of steps; dt is adjusted (never increased) so the grid ends at tf.
    let steps = (tf / dt - 1e-9).ceil().max(1.0) as usize;
    let h = tf / steps as f64;
    Ok((
        Rhs {
            a: a.clone(),
            q: q.clone(),
            g_q,
            g_w,
        },
        steps,
        h,
    ))
}

/// One backward RK4 step in τ = tf − t: dP/dτ = F(P).
fn rk4_back(rhs: &Rhs, p: &DMatrix<f64>, h: f64) -> DMatrix<f64> {
    let k1 = rhs.eval(p);
    let k2 = rhs.eval(&(p + &k1 * (0.5 * h)));
    let k3 = rhs.eval(&(p + &k2 * (0.5 * h)));
    let k4 = rhs.eval(&(p + &k3 * h));
    let mut next = p + (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0);
    // Rounding breaks symmetry slowly; keep P on the symmetric subspace.
    let t = next.transpose();
    next += t;
    next *= 0.5;
    next
}

/// Largest RK4 substep, as a fraction of 1/ρ(A_cl).
const SUBSTEP_FRACTION: f64 = 0.5;
/// More substeps than this in one grid step means the solution is running away.
const MAX_SUBSTEPS: usize = 1_000_000;

impl Rhs {
    /// Bound on the spectral radius of A_cl = A − (B_Q R_Q⁻¹ B_Qᵀ − γ⁻² B_w R_w⁻¹ B_wᵀ) P. The
    /// Fréchet derivative of F at P is X ↦ A_clᵀX + XA_cl, whose eigenvalues are λᵢ + λⱼ of
    /// A_cl, so this is the stiffness the RK4 step must resolve. ‖A_cl‖∞ alone overestimates
    /// ρ by orders of magnitude for the cable (light links, large off-diagonal mass-inverse
    /// entries), so use Gelfand's ρ ≤ ‖A_cl¹⁶‖^{1/16} (four squarings, normalised against
    /// overflow).
    fn closed_loop_norm(&self, p: &DMatrix<f64>) -> f64 {
        let mut acl = &self.a - &self.g_q * (p * &self.g_q).transpose();
        if let Some(g_w) = &self.g_w {
            acl += g_w * (p * g_w).transpose();
        }
        let inf = |m: &DMatrix<f64>| {
            m.row_iter()
                .map(|r| r.iter().map(|x| x.abs()).sum::<f64>())
                .fold(0.0, f64::max)
        };
        let n0 = inf(&acl);
        if n0.is_nan() || n0 <= 0.0 || !n0.is_finite() {
            return n0;
        }
        let mut m = acl / n0;
        for _ in 0..4 {
            m = &m * &m;
        }
        n0 * inf(&m).powf(1.0 / 16.0)
    }
}

/// Advance P by one grid step `h` backwards, in as many RK4 substeps as the closed loop needs.
/// Near `tf` a heavy terminal weight on a strongly actuated state (e.g. Qf_ω = 50 with
/// J_Q⁻¹ ≈ 73) makes the DRE decay on a microsecond scale: a single RK4 step of 1 ms would be
/// unstable there, so the step is split until h ρ(A_cl) ≤ ½ (classical RK4 throughout).
fn advance(
    rhs: &Rhs,
    p: &DMatrix<f64>,
    h: f64,
    t_end: f64,
    gamma: f64,
) -> Result<DMatrix<f64>, LinearError> {
    let mut cur = p.clone();
    let mut left = h;
    let mut n = 0usize;
    while left > 0.0 {
        let bound = rhs.closed_loop_norm(&cur);
        if !bound.is_finite() {
            return Err(LinearError::Diverged {
                t: t_end + left,
                gamma,
                what: "P not finite",
            });
        }
        let hmax = SUBSTEP_FRACTION / bound.max(1e-300);
        // Split what is left evenly, so the last substep is not a sliver.
        let m = (left / hmax).ceil().max(1.0);
        let hs = left / m;
        cur = rk4_back(rhs, &cur, hs);
        left = if m <= 1.0 { 0.0 } else { left - hs };
        n += 1;
        if n > MAX_SUBSTEPS {
            return Err(LinearError::Diverged {
                t: t_end + left,
                gamma,
                what: "step size collapsed",
            });
        }
        check_finite(&cur, t_end + left, gamma)?;
    }

    Ok(cur)
}

fn check_finite(p: &DMatrix<f64>, t: f64, gamma: f64) -> Result<(), LinearError> {
    let mut scale = 0.0f64;
    for x in p.iter() {
        if !x.is_finite() {
            return Err(LinearError::Diverged {
                t,
                gamma,
                what: "P not finite",
            });
        }
        scale = scale.max(x.abs());
    }
    if scale > 1e100 {
        return Err(LinearError::Diverged {
            t,
            gamma,
            what: "‖P‖ > 1e100",
        });
    }
    Ok(())
}

/// Finite, and not past a conjugate point. The value of the game is nonnegative (the maximiser
/// can always play zero), so P ⪰ 0 while it exists; a negative diagonal entry means RK4 stepped
/// over the blow-up onto the next branch.
fn check_p(p: &DMatrix<f64>, t: f64, gamma: f64) -> Result<(), LinearError> {
    check_finite(p, t, gamma)?;
    let scale = p.amax().max(1.0);
    if (0..p.nrows()).any(|i| p[(i, i)] < -1e-8 * scale) {
        return Err(LinearError::Diverged {
            t,
            gamma,
            what: "P lost positive semidefiniteness",
        });
    }
    Ok(())
}

/// The backward sweep both solvers share: P(tf) = Qf, then eq. 3.10 back to 0, each grid
/// value handed to `keep` (from tf down); returns the grid step.
#[allow(clippy::too_many_arguments)]
fn sweep(
    a: &DMatrix<f64>,
    b_q: &DMatrix<f64>,
    b_w: Option<&DMatrix<f64>>,
    q: &DMatrix<f64>,
    r_q: &DMatrix<f64>,
    r_w: Option<&DMatrix<f64>>,
    gamma: f64,
    qf: &DMatrix<f64>,
    tf: f64,
    dt: f64,
    mut keep: impl FnMut(&DMatrix<f64>),
) -> Result<f64, LinearError> {
    let (rhs, steps, h) = setup(a, b_q, b_w, q, r_q, r_w, gamma, qf, tf, dt)?;
    let mut cur = (qf + qf.transpose()) * 0.5;
    check_p(&cur, tf, gamma)?;
    keep(&cur);
    for k in 0..steps {
        let t = tf - (k + 1) as f64 * h;
        cur = advance(&rhs, &cur, h, t, gamma)?;
        check_p(&cur, t, gamma)?;
        keep(&cur);
    }
    Ok(h)
}

/// Integrate eq. 3.10 backwards from `P(tf) = Qf` over `[0, tf]` with RK4 at step `dt`
/// (rounded down so a whole number of steps fits). `b_w = None` drops the disturbance player;
/// `r_w = None` means `R_w = I`. The schedule starts at `t0 = 0`.
#[allow(clippy::too_many_arguments)]
pub fn solve_dre(
    a: &DMatrix<f64>,
    b_q: &DMatrix<f64>,
    b_w: Option<&DMatrix<f64>>,
    q: &DMatrix<f64>,
    r_q: &DMatrix<f64>,
    r_w: Option<&DMatrix<f64>>,
    gamma: f64,
    qf: &DMatrix<f64>,
    tf: f64,
    dt: f64,
) -> Result<DreSchedule, LinearError> {
    let mut p = Vec::new();
    let h = sweep(a, b_q, b_w, q, r_q, r_w, gamma, qf, tf, dt, |m| {
        p.push(m.clone())
    })?;
    p.reverse();
    Ok(DreSchedule { t0: 0.0, dt: h, p })
}

/// As [`solve_dre`], but keep only the gains K(t) = R_Q⁻¹ B_Qᵀ P(t) (memory `O(steps n m)`
/// instead of `O(steps n²)`, which matters for the full cable's 72-state model).
#[allow(clippy::too_many_arguments)]
pub fn solve_dre_gains(
    a: &DMatrix<f64>,
    b_q: &DMatrix<f64>,
    b_w: Option<&DMatrix<f64>>,
    q: &DMatrix<f64>,
    r_q: &DMatrix<f64>,
    r_w: Option<&DMatrix<f64>>,
    gamma: f64,
    qf: &DMatrix<f64>,
    tf: f64,
    dt: f64,
) -> Result<GainSchedule, LinearError> {
    let c = chol(r_q, "R_Q")?;
    let bt = b_q.transpose();
    let mut k = Vec::new();
    let h = sweep(a, b_q, b_w, q, r_q, r_w, gamma, qf, tf, dt, |p| {
        k.push(c.solve(&(&bt * p)))
    })?;
    k.reverse();
    Ok(GainSchedule { t0: 0.0, dt: h, k })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn m1(x: f64) -> DMatrix<f64> {
        DMatrix::from_element(1, 1, x)
    }

    /// Closed form of dp/dτ = 2a p − s p² + q, p(0) = qf (τ = tf − t), when a² + s q > 0:
    /// (p − p₊)/(p − p₋) = C e^{−2βτ}, β = √(a² + s q), p± = (a ± β)/s.
    fn scalar_closed_form(a: f64, s: f64, q: f64, qf: f64, tau: f64) -> f64 {
        let beta = (a * a + s * q).sqrt();
        let (pp, pm) = ((a + beta) / s, (a - beta) / s);
        let c = (qf - pp) / (qf - pm);
        let e = c * (-2.0 * beta * tau).exp();
        (pp - e * pm) / (1.0 - e)
    }

    #[test]
    fn scalar_lqr_matches_closed_form() {
        let (a, b, r, q, qf, tf) = (0.7, 1.3, 0.8, 2.0, 0.5, 3.0);
        let sch = solve_dre(
            &m1(a),
            &m1(b),
            None,
            &m1(q),
            &m1(r),
            None,
            1.0,
            &m1(qf),
            tf,
            1e-3,
        )
        .expect("solves");
        let s = b * b / r;
        let mut worst = 0.0f64;
        for (i, p) in sch.p.iter().enumerate() {
            let t = i as f64 * sch.dt;
            worst = worst.max((p[(0, 0)] - scalar_closed_form(a, s, q, qf, tf - t)).abs());
        }
        assert!(worst < 1e-8, "max |P − closed form| = {worst:e}");
        assert!((sch.tf() - tf).abs() < 1e-12);
    }

    #[test]
    fn scalar_game_matches_closed_form() {
        // Disturbance stronger than the control (s < 0) but a stable plant keeps a² + s q > 0.
        let (a, b, r, bw, rw, q, qf, tf) = (-2.0, 1.0, 1.0, 1.0, 1.0, 1.0, 3.0, 4.0);
        let gamma = (2.0f64 / 3.0).sqrt();
        let s = b * b / r - bw * bw / (rw * gamma * gamma);
        assert!((s + 0.5).abs() < 1e-12);
        let sch = solve_dre(
            &m1(a),
            &m1(b),
            Some(&m1(bw)),
            &m1(q),
            &m1(r),
            Some(&m1(rw)),
            gamma,
            &m1(qf),
            tf,
            1e-3,
        )
        .expect("solves");
        let worst = sch
            .p
            .iter()
            .enumerate()
            .map(|(i, p)| {
                (p[(0, 0)] - scalar_closed_form(a, s, q, qf, tf - i as f64 * sch.dt)).abs()
            })
            .fold(0.0, f64::max);
        assert!(worst < 1e-8, "max |P − closed form| = {worst:e}");
        // The gain at t is R⁻¹ B P.
        let k = sch.gains(&m1(r), &m1(b)).expect("gains");
        let t = 1.2345;
        assert!((k.gain_at(t)[(0, 0)] - sch.p_at(t)[(0, 0)] * b / r).abs() < 1e-12);
    }

    #[test]
    fn double_integrator_approaches_are() {
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let q = DMatrix::identity(2, 2);
        let r = m1(1.0);
        let qf = DMatrix::zeros(2, 2);
        let sch = solve_dre(&a, &b, None, &q, &r, None, 1.0, &qf, 30.0, 1e-2).expect("solves");
        let s3 = 3f64.sqrt();
        let are = DMatrix::from_row_slice(2, 2, &[s3, 1.0, 1.0, s3]);
        let err = (&sch.p[0] - &are).abs().max();
        assert!(err < 1e-9, "|P(0) − P_ARE| = {err:e}");
        let g = solve_dre_gains(&a, &b, None, &q, &r, None, 1.0, &qf, 30.0, 1e-2).expect("gains");
        assert!(
            (g.gain_at(0.0) - DMatrix::from_row_slice(1, 2, &[1.0, s3]))
                .abs()
                .max()
                < 1e-9
        );
        // Clamped past the ends, interpolated between samples.
        assert_eq!(g.gain_at(-1.0), g.k[0]);
        assert_eq!(g.gain_at(99.0), g.k[g.k.len() - 1]);
        let mid = g.gain_at(0.5 * g.dt);
        assert!((mid - (&g.k[0] + &g.k[1]) * 0.5).abs().max() < 1e-14);
    }

    #[test]
    fn small_gamma_is_a_conjugate_point() {
        // a = 0, b = b_w = 1, γ = ½: dp/dτ = q + 3p², p = tan(√3 τ)/√3 blows up at τ ≈ 0.907.
        let z = m1(0.0);
        let err = solve_dre(
            &z,
            &m1(1.0),
            Some(&m1(1.0)),
            &m1(1.0),
            &m1(1.0),
            None,
            0.5,
            &z,
            2.0,
            1e-3,
        )
        .expect_err("must blow up");
        match err {
            LinearError::Diverged { t, .. } => {
                let t_star = 2.0 - std::f64::consts::PI / (2.0 * 3f64.sqrt());
                assert!(
                    (t - t_star).abs() < 0.05,
                    "diverged at t = {t}, pole at {t_star}"
                );
            }
            e => panic!("wrong error {e}"),
        }
        // Large γ on the same problem is fine.
        assert!(solve_dre(
            &z,
            &m1(1.0),
            Some(&m1(1.0)),
            &m1(1.0),
            &m1(1.0),
            None,
            2.0,
            &z,
            2.0,
            1e-3
        )
        .is_ok());
    }

    #[test]
    fn bad_inputs_are_reported() {
        let a = DMatrix::zeros(2, 2);
        let b = DMatrix::zeros(2, 1);
        let q = DMatrix::identity(2, 2);
        assert!(matches!(
            solve_dre(&a, &b, None, &q, &m1(-1.0), None, 1.0, &q, 1.0, 0.1),
            Err(LinearError::NotPositiveDefinite("R_Q"))
        ));
        assert!(matches!(
            solve_dre(
                &a,
                &b,
                None,
                &DMatrix::identity(3, 3),
                &m1(1.0),
                None,
                1.0,
                &q,
                1.0,
                0.1
            ),
            Err(LinearError::Dimension(_))
        ));
        assert!(matches!(
            solve_dre(
                &a,
                &b,
                Some(&b),
                &q,
                &m1(1.0),
                Some(&m1(0.0)),
                1.0,
                &q,
                1.0,
                0.1
            ),
            Err(LinearError::NotPositiveDefinite("R_w"))
        ));
    }
}
