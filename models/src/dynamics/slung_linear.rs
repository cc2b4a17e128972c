//! Linearisations about hover of one multi-rotor carrying a point payload on an n-link cable,
//! for the LQ differential game of dissertation §3.1.1 (eq. 3.1–3.6, §3.1.1.1.1–3.1.1.1.3).
//!
//! This module uses the dissertation's §3.1.1 variables, NOT Skein's chain layout: links are
//! numbered from the vehicle down, `x_i = x_Q + Σ_{j<i} l q_j + ½ l q_i`, `x_P = x_Q + Σ l q_i`,
//! so at hover every `q_id = e3` (NED, pointing down). Skein's `chain.rs` numbers links from the
//! payload up with `q` pointing up; [`links_from_payload_order`] converts.
//!
//! Error coordinates (after eq. 3.6): `δx = x_Q − x_Qd`, `δv`, `η ≈ ½(R_dᵀR − RᵀR_d)^∨`,
//! `δω = ω − RᵀR_d ω_d`, `ξ_i = q̂_id q_i`, `δω_i = ω_i + q̂_i² ω_id`. `ξ_i` and `δω_i` are kept as
//! 3-vectors (the dissertation's layout); only their components ⟂ `q_id = e3` are physical. The
//! `e3` components have zero dynamics and no input (zero eigenvalues, uncontrollable); the
//! finite-horizon Riccati solve does not need stabilisability, so this is harmless.
//!
//! Hover (`x_Qd = v_Qd = v̇_Qd = ω_Qd = 0`, `R_Qd = I`, `q_id = e3`, `ω_id = ω̇_id = 0`,
//! `f_Bd = M00 g`, `τ_d = 0`) removes every term carrying a desired rate; what is left is
//!   δẋ = δv                                                              (eq. 3.1)
//!   M00 δv̇ − Σ_i M0i ê3 δω̇_i = f_Bd ê3 η − e3 δf_B + δf_wQ              (eq. 3.2)
//!   η̇ = δω,   J_Q δω̇ = δτ                                               (eq. 3.3, 3.4)
//!   ξ̇_i = (I − e3e3ᵀ) δω_i                                              (eq. 3.5)
//!   M_ii δω̇_i − Σ_{j≠i} M_ij ê3ê3 δω̇_j + M0i ê3 δv̇ = M0i g ê3ê3 ξ_i      (eq. 3.6)
//! The accelerations are coupled (δv̇ in the link rows, δω̇_i in the vehicle rows), so the mass
//! matrix is assembled and inverted. Its `e3` rows of the link blocks reduce to `M_ii δω̇_i·e3 = 0`,
//! which keeps it invertible in the 3-vector layout.
//!
//! Sign: with `ξ = q̂_d q` (so `q ≈ q_d + ξ × q_d`, `δq = −q̂_d ξ`) the variation of
//! `q_i × M0i g e3` is `+M0i g ê3² ξ_i = −M0i g ξ_i⊥`, a restoring (pendulum) term. The printed
//! linearisations (§3.1.1.1.2, §3.1.1.1.3) carry the opposite sign, `−M0i g ê3 q̂_id ξ_i`, which
//! together with their own `ξ̇ = (I − q qᵀ) δω` would make the hanging cable an inverted
//! pendulum; the test against the nonlinear eq. 3.1–3.6 fixes the sign used here.
//!
//! The virtual-link case (§3.1.1.1.2) is the same equations with one link of length `L = n l`,
//! `M*01 = n m_i L/2 + m_P L`, `M*11 = n m_i L²/4 + m_P L²`, plus a disturbance `δf_wC` on its row,
//! projected onto the tangent plane `(I − e3e3ᵀ) δf_wC` (see `hover_linearisation`).

use nalgebra::{DMatrix, DVector};
use skein_core::math::{e3, hat, vee, Mat3, Vec3, GRAVITY};

use crate::linear::LinearError;

/// Physical parameters of §3.1.1.3.1.
#[derive(Debug, Clone, Copy)]
pub struct SlungParams {
    /// Vehicle mass m_Q, kg.
    pub m_q: f64,
    /// Vehicle inertia J_Q, body frame, kg m².
    pub j_q: Mat3,
    /// Number of links n.
    pub n: usize,
    /// Link length l, m.
    pub l: f64,
    /// Mass per link m_i, kg.
    pub m_i: f64,
    /// Payload mass m_P, kg.
    pub m_p: f64,
    /// Gravity g, m/s².
    pub g: f64,
}

impl SlungParams {
    /// The dissertation's hover example (§3.1.1.3.1).
    pub fn dissertation() -> Self {
        Self {
            m_q: 1.2,
            j_q: Mat3::from_diagonal(&Vec3::new(1.367e-2, 1.367e-2, 2.586e-2)),
            n: 10,
            l: 0.1,
            m_i: 0.01,
            m_p: 0.3,
            g: GRAVITY,
        }
    }

    /// M00 = m_Q + n m_i + m_P (scalar factor of I3).
    pub fn m00(&self) -> f64 {
        self.m_q + self.n as f64 * self.m_i + self.m_p
    }

    /// Hover thrust f_Bd = M00 g.
    pub fn hover_thrust(&self) -> f64 {
        self.m00() * self.g
    }

    /// M0i for 1-based link `i`: ((2(n − i) + 1)/2) l m_i + l m_P.
    pub fn m0(&self, i: usize) -> f64 {
        let n = self.n as f64;
        (2.0 * (n - i as f64) + 1.0) / 2.0 * self.l * self.m_i + self.l * self.m_p
    }

    /// M_ij for 1-based links: ((4(n − i) + 1)/4) l² m_i + l² m_P on the diagonal,
    /// ((2(n − a) + 1)/2) l² m_i + l² m_P with a = max(i, j) off it.
    pub fn mij(&self, i: usize, j: usize) -> f64 {
        let n = self.n as f64;
        let l2 = self.l * self.l;
        if i == j {
            (4.0 * (n - i as f64) + 1.0) / 4.0 * l2 * self.m_i + l2 * self.m_p
        } else {
            let a = i.max(j) as f64;
            (2.0 * (n - a) + 1.0) / 2.0 * l2 * self.m_i + l2 * self.m_p
        }
    }

    /// Length of the virtual link, L = n l.
    pub fn virtual_length(&self) -> f64 {
        self.n as f64 * self.l
    }

    /// M*01 = n m_i L/2 + m_P L.
    pub fn m01_star(&self) -> f64 {
        let ll = self.virtual_length();
        self.n as f64 * self.m_i * ll / 2.0 + self.m_p * ll
    }

    /// M*11 = n m_i L²/4 + m_P L².
    pub fn m11_star(&self) -> f64 {
        let ll = self.virtual_length();
        self.n as f64 * self.m_i * ll * ll / 4.0 + self.m_p * ll * ll
    }
}

/// Which cable/payload states the controller knows (§3.1.1.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Feedback {
    /// §3.1.1.1.1: vehicle states only; the cable's pull is the disturbance δf_wQ.
    None,
    /// §3.1.1.1.2: payload direction only, an imaginary rigid link of length L = n l.
    Virtual,
    /// §3.1.1.1.3: every link; no disturbance player.
    Full,
}

impl Feedback {
    /// Dimension of the error state s.
    pub fn state_dim(self, n: usize) -> usize {
        match self {
            Feedback::None => 12,
            Feedback::Virtual => 18,
            Feedback::Full => 12 + 6 * n,
        }
    }
}

/// The linear game ṡ = A s + B_Q δu_Q + B_w δu_w, with δu_Q = [δf_B, δτ] ∈ R⁴.
#[derive(Debug, Clone)]
pub struct LinearGame {
    pub a: DMatrix<f64>,
    pub b_q: DMatrix<f64>,
    /// δu_w = δf_wQ (None case, R³) or [δf_wQ, δf_wC] (Virtual, R⁶); absent for Full.
    pub b_w: Option<DMatrix<f64>>,
}

/// State offsets shared by every case.
pub const IX: usize = 0;
pub const IV: usize = 3;
pub const IETA: usize = 6;
pub const IW: usize = 9;
/// First cable slot: `ξ_1..ξ_k` then `δω_1..δω_k` (k = 1 for Virtual, n for Full).
pub const ICABLE: usize = 12;

fn put(m: &mut DMatrix<f64>, r: usize, c: usize, b: &Mat3) {
    m.fixed_view_mut::<3, 3>(r, c).copy_from(b);
}

/// Hover linearisation for one feedback case (see the module header for the equations).
pub fn hover_linearisation(p: &SlungParams, fb: Feedback) -> LinearGame {
    // Links the controller models: (M0i, M_ij) for k links.
    let (k, m0, mm): (usize, Vec<f64>, DMatrix<f64>) = match fb {
        Feedback::None => (0, vec![], DMatrix::zeros(0, 0)),
        Feedback::Virtual => (
            1,
            vec![p.m01_star()],
            DMatrix::from_element(1, 1, p.m11_star()),
        ),
        Feedback::Full => (
            p.n,
            (1..=p.n).map(|i| p.m0(i)).collect(),
            DMatrix::from_fn(p.n, p.n, |i, j| p.mij(i + 1, j + 1)),
        ),
    };
    let ns = 12 + 6 * k;
    let e3h = hat(&e3());
    let e3h2 = e3h * e3h; // −(I − e3e3ᵀ)
    let perp = -e3h2;
    let m00 = p.m00();
    let fbd = p.hover_thrust();

    // Coupled accelerations y = [δv̇, δω̇_1..k] (eq. 3.2, 3.6): 𝕄 y = F_s s + F_u δu_Q + F_w δu_w.
    let ny = 3 + 3 * k;
    let mut mass = DMatrix::zeros(ny, ny);
    put(&mut mass, 0, 0, &(Mat3::identity() * m00));
    for i in 0..k {
        let r = 3 + 3 * i;
        put(&mut mass, 0, r, &(-e3h * m0[i]));
        put(&mut mass, r, 0, &(e3h * m0[i]));
        for j in 0..k {
            let c = 3 + 3 * j;
            let blk = if i == j {
                Mat3::identity() * mm[(i, i)]
            } else {
                -e3h2 * mm[(i, j)]
            };
            put(&mut mass, r, c, &blk);
        }
    }
    let mut fs = DMatrix::zeros(ny, ns);
    put(&mut fs, 0, IETA, &(e3h * fbd));
    for (i, m0i) in m0.iter().enumerate() {
        put(&mut fs, 3 + 3 * i, ICABLE + 3 * i, &(e3h2 * (m0i * p.g)));
    }
    let mut fu = DMatrix::zeros(ny, 4);
    fu.fixed_view_mut::<3, 1>(0, 0).copy_from(&(-e3()));
    let nw = match fb {
        Feedback::None => 3,
        Feedback::Virtual => 6,
        Feedback::Full => 0,
    };
    let mut fw = DMatrix::zeros(ny, nw);
    if nw >= 3 {
        put(&mut fw, 0, 0, &Mat3::identity());
    }
    if nw == 6 {
        // δf_wC acts on the link only through its part ⟂ q_Pd: an e3 part would spin ω_P about
        // the link (not a motion of S²) and, since no input reaches it, would hand the
        // maximiser an uncontested channel: the DRE then has a conjugate point within 10 ms of
        // tf at γ = 1.5 with the dissertation's weights.
        put(&mut fw, 3, 3, &perp);
    }
    // 𝕄 is symmetric positive definite (kinetic energy; e3 link rows diagonal): Cholesky, with
    // LU as a fallback that cannot fail for these parameters but keeps the path unwrap-free.
    let solve = |rhs: &DMatrix<f64>| -> DMatrix<f64> {
        match mass.clone().cholesky() {
            Some(c) => c.solve(rhs),
            None => mass
                .clone()
                .lu()
                .solve(rhs)
                .unwrap_or_else(|| DMatrix::from_element(rhs.nrows(), rhs.ncols(), f64::NAN)),
        }
    };
    let ys = solve(&fs);
    let yu = solve(&fu);
    let yw = solve(&fw);

    let mut a = DMatrix::zeros(ns, ns);
    put(&mut a, IX, IV, &Mat3::identity());
    put(&mut a, IETA, IW, &Mat3::identity());
    for i in 0..k {
        put(&mut a, ICABLE + 3 * i, ICABLE + 3 * k + 3 * i, &perp);
    }
    // Acceleration rows: δv̇ → IV, δω̇_i → ICABLE + 3k + 3i.
    let acc_row = |r: usize| {
        if r < 3 {
            IV + r
        } else {
            ICABLE + 3 * k + (r - 3)
        }
    };
    for r in 0..ny {
        for c in 0..ns {
            a[(acc_row(r), c)] = ys[(r, c)];
        }
    }
    let mut b_q = DMatrix::zeros(ns, 4);
    for r in 0..ny {
        for c in 0..4 {
            b_q[(acc_row(r), c)] = yu[(r, c)];
        }
    }
    // J_Q δω̇ = δτ (ω_Qd = 0 kills the gyroscopic term).
    let jinv = p
        .j_q
        .try_inverse()
        .unwrap_or_else(|| Mat3::from_element(f64::NAN));
    b_q.fixed_view_mut::<3, 3>(IW, 1).copy_from(&jinv);
    let b_w = (nw > 0).then(|| {
        let mut b = DMatrix::zeros(ns, nw);
        for r in 0..ny {
            for c in 0..nw {
                b[(acc_row(r), c)] = yw[(r, c)];
            }
        }
        b
    });
    LinearGame { a, b_q, b_w }
}

/// Convert Skein's chain order (links from the payload up, `q` pointing up towards the vehicle)
/// to the dissertation's (from the vehicle down, `q` pointing down). `ω` is unchanged:
/// `d(−q)/dt = ω × (−q)`.
pub fn links_from_payload_order<I>(links: I) -> impl Iterator<Item = (Vec3, Vec3)>
where
    I: DoubleEndedIterator<Item = (Vec3, Vec3)>,
{
    links.rev().map(|(q, w)| (-q, w))
}

/// Payload direction q_P = (x_P − x_Q)/‖x_P − x_Q‖ and its angular velocity ω_P = q_P × q̇_P
/// (§3.1.1.1.2). `None` when the payload sits on the vehicle.
pub fn payload_direction(x_q: Vec3, v_q: Vec3, x_p: Vec3, v_p: Vec3) -> Option<(Vec3, Vec3)> {
    let d = x_p - x_q;
    let len = d.norm();
    if len.is_nan() || len <= 1e-12 {
        return None;
    }
    let q = d / len;
    let dd = v_p - v_q;
    let qdot = (dd - q * q.dot(&dd)) / len;
    Some((q, q.cross(&qdot)))
}

/// Error state s about hover at `x_qd` (R_Qd = I, q_id = e3, all desired rates zero), from the
/// nonlinear quantities, per the definitions after eq. 3.6. `links` are (q_i, ω_i) in vehicle →
/// payload order (the dissertation's convention, see [`links_from_payload_order`]); needed for
/// `Full`. `payload_dir` is (q_P, ω_P), needed for `Virtual`.
#[allow(clippy::too_many_arguments)]
pub fn hover_error_state(
    fb: Feedback,
    x_q: Vec3,
    v_q: Vec3,
    r_q: &Mat3,
    w_q: Vec3,
    links: &[(Vec3, Vec3)],
    payload_dir: Option<(Vec3, Vec3)>,
    x_qd: Vec3,
    s: &mut DVector<f64>,
) -> Result<(), LinearError> {
    let one;
    let cable: &[(Vec3, Vec3)] = match fb {
        Feedback::None => &[],
        Feedback::Virtual => {
            one = [payload_dir.ok_or(LinearError::MissingState("payload direction (q_P, ω_P)"))?];
            &one
        }
        Feedback::Full => {
            if links.is_empty() {
                return Err(LinearError::MissingState("cable links (q_i, ω_i)"));
            }
            links
        }
    };
    let k = cable.len();
    // Sized once by the caller's first use; every tick after writes in place.
    if s.len() != 12 + 6 * k {
        *s = DVector::zeros(12 + 6 * k);
    }
    let e3h = hat(&e3());
    // R_d = I, ω_d = 0: η = ½(R − Rᵀ)^∨, δω = ω.
    let eta = 0.5 * vee(&(r_q - r_q.transpose()));
    s.fixed_rows_mut::<3>(IX).copy_from(&(x_q - x_qd));
    s.fixed_rows_mut::<3>(IV).copy_from(&v_q);
    s.fixed_rows_mut::<3>(IETA).copy_from(&eta);
    s.fixed_rows_mut::<3>(IW).copy_from(&w_q);
    for (i, (q, w)) in cable.iter().enumerate() {
        // ξ_i = q̂_id q_i; δω_i = ω_i + q̂_i² ω_id = ω_i at hover.
        s.fixed_rows_mut::<3>(ICABLE + 3 * i).copy_from(&(e3h * q));
        s.fixed_rows_mut::<3>(ICABLE + 3 * k + 3 * i).copy_from(w);
    }
    Ok(())
}

/// (Q, Qf, R_Q, R_w, γ, tf) for [`crate::linear::solve_dre`].
pub type GameWeights = (
    DMatrix<f64>,
    DMatrix<f64>,
    DMatrix<f64>,
    Option<DMatrix<f64>>,
    f64,
    f64,
);

/// Cost weights of §3.1.1.3.1: (Q, Qf, R_Q, R_w, γ, tf). R_w = I for the game cases, absent
/// for Full. γ = 1.5 is the printed value; for `Virtual` it is below the game's conjugate-point
/// threshold (γ* ≈ 6.73 at tf = 5 s, see the tests), so [`crate::linear::solve_dre`] reports
/// `Diverged` and the caller must pick a larger γ.
pub fn dissertation_weights(p: &SlungParams, fb: Feedback) -> GameWeights {
    let ns = fb.state_dim(p.n);
    let k = (ns - 12) / 6;
    let mut q = DVector::zeros(ns);
    let mut qf = DVector::zeros(ns);
    for (blk, (wq, wf)) in [(100.0, 100.0), (25.0, 50.0), (40.0, 50.0), (5.0, 50.0)]
        .iter()
        .enumerate()
    {
        for r in 0..3 {
            q[3 * blk + r] = *wq;
            qf[3 * blk + r] = *wf;
        }
    }
    // (Q_q, Qf_q, Q_ω, Qf_ω) per modelled link.
    let (wq_q, wf_q, wq_w, wf_w) = match fb {
        Feedback::None => (0.0, 0.0, 0.0, 0.0),
        Feedback::Virtual => (5.0, 10.0, 5.0, 10.0),
        Feedback::Full => (5.0, 100.0, 0.05, 1.0),
    };
    for r in 0..3 * k {
        q[ICABLE + r] = wq_q;
        qf[ICABLE + r] = wf_q;
        q[ICABLE + 3 * k + r] = wq_w;
        qf[ICABLE + 3 * k + r] = wf_w;
    }
    let r_w = match fb {
        Feedback::None => Some(DMatrix::identity(3, 3)),
        Feedback::Virtual => Some(DMatrix::identity(6, 6)),
        Feedback::Full => None,
    };
    (
        DMatrix::from_diagonal(&q),
        DMatrix::from_diagonal(&qf),
        DMatrix::identity(4, 4),
        r_w,
        1.5,
        5.0,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linear::riccati::{solve_dre, solve_dre_gains};
    use skein_core::math::so3_exp;

    /// The full error state of an n-link cable hanging straight, rotated `th` about the body
    /// y axis (q_i = R_y(th) e3, ξ_i = ê3 q_i), the vehicle at rest on its trim.
    fn straight_start(n: usize, th: f64) -> DVector<f64> {
        let qi = Vec3::new(th.sin(), 0.0, th.cos());
        start_from(&vec![(qi, Vec3::zeros()); n])
    }

    /// The full error state of the cable with links `(q_i, ω_i)`, the vehicle at rest on its
    /// trim.
    fn start_from(links: &[(Vec3, Vec3)]) -> DVector<f64> {
        let mut s = DVector::zeros(0);
        hover_error_state(
            Feedback::Full,
            Vec3::zeros(),
            Vec3::zeros(),
            &Mat3::identity(),
            Vec3::zeros(),
            links,
            None,
            Vec3::zeros(),
            &mut s,
        )
        .expect("state");
        s
    }

    /// Nonlinear state in the dissertation's variables.
    struct Nl {
        x: Vec3,
        v: Vec3,
        r: Mat3,
        w: Vec3,
        q: Vec<Vec3>,
        om: Vec<Vec3>,
    }

    /// Accelerations of eq. 3.2, 3.4, 3.6 (full cable): the coupled system in (v̇, ω̇_i) is
    /// assembled as written, with the e3-free 3-vector unknowns; its q_i rows read
    /// `M_ii q_i·ω̇_i = 0`, which keeps ω_i ⟂ q_i.
    fn nonlinear_accels(p: &SlungParams, s: &Nl, f: f64, tau: Vec3) -> (Vec3, Vec3, Vec<Vec3>) {
        let n = p.n;
        let ny = 3 + 3 * n;
        let mut m = DMatrix::zeros(ny, ny);
        let mut rhs = DVector::zeros(ny);
        put(&mut m, 0, 0, &(Mat3::identity() * p.m00()));
        let mut r0 = p.m00() * p.g * e3() - f * s.r * e3();
        for i in 0..n {
            let qh = hat(&s.q[i]);
            put(&mut m, 0, 3 + 3 * i, &(-qh * p.m0(i + 1)));
            r0 += p.m0(i + 1) * s.om[i].norm_squared() * s.q[i];
            put(&mut m, 3 + 3 * i, 0, &(qh * p.m0(i + 1)));
            let mut ri = p.m0(i + 1) * p.g * e3();
            for j in 0..n {
                if j == i {
                    put(
                        &mut m,
                        3 + 3 * i,
                        3 + 3 * j,
                        &(Mat3::identity() * p.mij(i + 1, i + 1)),
                    );
                } else {
                    let mij = p.mij(i + 1, j + 1);
                    put(&mut m, 3 + 3 * i, 3 + 3 * j, &(-qh * hat(&s.q[j]) * mij));
                    ri += s.om[j].norm_squared() * mij * s.q[j];
                }
            }
            rhs.fixed_rows_mut::<3>(3 + 3 * i).copy_from(&(qh * ri));
        }
        rhs.fixed_rows_mut::<3>(0).copy_from(&r0);
        let y = m.lu().solve(&rhs).expect("mass matrix invertible");
        let vdot = Vec3::new(y[0], y[1], y[2]);
        let wq_dot = p.j_q.try_inverse().unwrap() * (tau - s.w.cross(&(p.j_q * s.w)));
        let omdot = (0..n)
            .map(|i| Vec3::new(y[3 + 3 * i], y[4 + 3 * i], y[5 + 3 * i]))
            .collect();
        (vdot, wq_dot, omdot)
    }

    /// Retraction from error coordinates to a nonlinear state near hover.
    fn from_error(p: &SlungParams, s: &DVector<f64>) -> Nl {
        let v3 = |i: usize| Vec3::new(s[i], s[i + 1], s[i + 2]);
        let n = p.n;
        let q: Vec<Vec3> = (0..n)
            .map(|i| so3_exp(&v3(ICABLE + 3 * i)) * e3())
            .collect();
        let om = (0..n)
            .map(|i| {
                let w = v3(ICABLE + 3 * n + 3 * i);
                w - q[i] * q[i].dot(&w)
            })
            .collect();
        Nl {
            x: v3(IX),
            v: v3(IV),
            r: so3_exp(&v3(IETA)),
            w: v3(IW),
            q,
            om,
        }
    }

    /// ṡ of the nonlinear system in error coordinates (each error definition differentiated
    /// along eq. 3.1–3.6 at R_d = I, q_d = e3, zero desired rates).
    fn error_rate(p: &SlungParams, s: &DVector<f64>, du: &[f64; 4]) -> DVector<f64> {
        let st = from_error(p, s);
        let (vdot, wdot, omdot) = nonlinear_accels(
            p,
            &st,
            p.hover_thrust() + du[0],
            Vec3::new(du[1], du[2], du[3]),
        );
        let n = p.n;
        let mut out = DVector::zeros(12 + 6 * n);
        let wh = hat(&st.w);
        let eta_dot = 0.5 * vee(&(st.r * wh + wh * st.r.transpose()));
        out.fixed_rows_mut::<3>(IX).copy_from(&st.v);
        out.fixed_rows_mut::<3>(IV).copy_from(&vdot);
        out.fixed_rows_mut::<3>(IETA).copy_from(&eta_dot);
        out.fixed_rows_mut::<3>(IW).copy_from(&wdot);
        for (i, wd) in omdot.iter().enumerate() {
            let xi_dot = e3().cross(&st.om[i].cross(&st.q[i]));
            out.fixed_rows_mut::<3>(ICABLE + 3 * i).copy_from(&xi_dot);
            out.fixed_rows_mut::<3>(ICABLE + 3 * n + 3 * i)
                .copy_from(wd);
        }
        // The error map itself must reproduce s from the retracted state (to first order).
        let links: Vec<(Vec3, Vec3)> = st.q.iter().cloned().zip(st.om.iter().cloned()).collect();
        let mut back = DVector::zeros(0);
        hover_error_state(
            Feedback::Full,
            st.x,
            st.v,
            &st.r,
            st.w,
            &links,
            None,
            Vec3::zeros(),
            &mut back,
        )
        .expect("full state");
        assert!((back - s).amax() < 1e-9 + 1e-3 * s.amax());
        out
    }

    fn is_physical(p: &SlungParams, c: usize) -> bool {
        // The e3 components of ξ_i and δω_i are not physical.
        c < ICABLE || (c - ICABLE) % 3 != 2 || c >= ICABLE + 6 * p.n
    }

    fn jacobian_check(p: &SlungParams) -> (f64, f64) {
        let g = hover_linearisation(p, Feedback::Full);
        let ns = 12 + 6 * p.n;
        let eps = 1e-5;
        let mut num_a = DMatrix::zeros(ns, ns);
        for c in (0..ns).filter(|&c| is_physical(p, c)) {
            let mut sp = DVector::zeros(ns);
            sp[c] = eps;
            let d =
                (error_rate(p, &sp, &[0.0; 4]) - error_rate(p, &(-&sp), &[0.0; 4])) / (2.0 * eps);
            num_a.set_column(c, &d);
        }
        let mut num_b = DMatrix::zeros(ns, 4);
        for c in 0..4 {
            let mut du = [0.0; 4];
            du[c] = eps;
            let up = error_rate(p, &DVector::zeros(ns), &du);
            du[c] = -eps;
            let dn = error_rate(p, &DVector::zeros(ns), &du);
            num_b.set_column(c, &((up - dn) / (2.0 * eps)));
        }
        let mut ea = 0.0f64;
        for c in 0..ns {
            for r in 0..ns {
                if is_physical(p, c) {
                    ea = ea.max((num_a[(r, c)] - g.a[(r, c)]).abs());
                } else {
                    // Non-physical columns must not drive anything.
                    assert_eq!(g.a[(r, c)], 0.0, "A[{r},{c}] on an e3 component");
                }
            }
        }
        let eb = (&num_b - &g.b_q).amax();
        (ea / g.a.amax(), eb / g.b_q.amax())
    }

    #[test]
    fn full_matches_nonlinear_jacobian() {
        let p = SlungParams::dissertation();
        let (ea, eb) = jacobian_check(&p);
        eprintln!("full n=10: rel |A_fd − A| = {ea:.2e}, rel |B_fd − B_Q| = {eb:.2e}");
        assert!(ea < 1e-6 && eb < 1e-6, "A err {ea:e}, B err {eb:e}");
        // The virtual link is the full model with one lumped link (n = 1, l = L, m_1 = n m_i):
        // checks the Virtual case against the nonlinear equations too.
        let lumped = SlungParams {
            n: 1,
            l: p.virtual_length(),
            m_i: p.n as f64 * p.m_i,
            ..p
        };
        assert!((lumped.m0(1) - p.m01_star()).abs() < 1e-15);
        assert!((lumped.mij(1, 1) - p.m11_star()).abs() < 1e-15);
        let (ea1, eb1) = jacobian_check(&lumped);
        eprintln!("one lumped link: rel |A_fd − A| = {ea1:.2e}, rel |B_fd − B_Q| = {eb1:.2e}");
        assert!(ea1 < 1e-6 && eb1 < 1e-6);
        let v = hover_linearisation(&p, Feedback::Virtual);
        let f1 = hover_linearisation(&lumped, Feedback::Full);
        assert!((&v.a - &f1.a).amax() < 1e-12 && (&v.b_q - &f1.b_q).amax() < 1e-12);
        // The None case is the Full one without the cable rows and coupling.
        let none = hover_linearisation(&p, Feedback::None);
        assert!((none.b_q[(IV + 2, 0)] + 1.0 / p.m00()).abs() < 1e-15);
        // Tilt about +y turns the thrust −f R e3 towards −x.
        assert!((none.a[(IV, IETA + 1)] + p.g).abs() < 1e-12);
        let bw = none.b_w.as_ref().expect("game");
        assert!((bw.view((IV, 0), (3, 3)) - Mat3::identity() / p.m00()).amax() < 1e-15);
    }

    /// Cable block (ξ, δω_links) of A: the rest is block-triangular with nilpotent diagonal
    /// blocks ([η, δω] upstream, [δx, δv] downstream), so these are the nonzero eigenvalues.
    fn cable_eigs(g: &LinearGame, k: usize) -> Vec<nalgebra::Complex<f64>> {
        let blk = g.a.view((ICABLE, ICABLE), (6 * k, 6 * k)).into_owned();
        blk.complex_eigenvalues().iter().cloned().collect()
    }

    #[test]
    fn cable_modes_are_conservative_and_virtual_pendulum_frequency() {
        let p = SlungParams::dissertation();
        let full = hover_linearisation(&p, Feedback::Full);
        let eig = cable_eigs(&full, p.n);
        let re = eig.iter().map(|l| l.re.abs()).fold(0.0, f64::max);
        let mut freqs: Vec<f64> = eig.iter().map(|l| l.im).filter(|&w| w > 1e-6).collect();
        freqs.sort_by(f64::total_cmp);
        eprintln!(
            "full: max|Re λ| = {re:.2e}, ω = {:.4} … {:.2} rad/s ({} positive)",
            freqs[0],
            freqs[freqs.len() - 1],
            freqs.len()
        );
        assert!(re < 1e-8, "max |Re λ| = {re:e}");
        // 2 ⟂ directions × n links, each a ±iω pair.
        assert_eq!(freqs.len(), 2 * p.n);

        // Free vehicle (force-balanced, η = 0): M00 δv̇ = M*01 ê3 δω̇, M*11 δω̇ + M*01 ê3 δv̇ =
        // −M*01 g ξ⟂  ⇒  (M*11 − M*01²/M00) δω̇⟂ = −M*01 g ξ⟂, ξ̇⟂ = δω⟂, so
        // ω² = g M00 M*01 / (M00 M*11 − M*01²).
        let (m00, m01, m11) = (p.m00(), p.m01_star(), p.m11_star());
        let w_an = (p.g * m00 * m01 / (m00 * m11 - m01 * m01)).sqrt();
        let virt = hover_linearisation(&p, Feedback::Virtual);
        let ev = cable_eigs(&virt, 1);
        let wv = ev.iter().map(|l| l.im.abs()).fold(0.0, f64::max);
        let rev = ev.iter().map(|l| l.re.abs()).fold(0.0, f64::max);
        eprintln!("virtual: ω = {wv:.6} rad/s, analytic {w_an:.6}, max|Re λ| = {rev:.1e}; slowest full-cable mode {:.6}", freqs[0]);
        assert!((wv - w_an).abs() < 1e-9 * w_an && rev < 1e-8);
        // The rigid virtual link is stiffer than the real cable's slowest mode but close to it.
        assert!(freqs[0] < wv && freqs[0] > 0.8 * wv);
    }

    fn psd_check(p: &DMatrix<f64>) -> f64 {
        assert!((p - p.transpose()).amax() == 0.0, "P not symmetric");
        let e = p.clone().symmetric_eigen().eigenvalues;
        let min = e.min();
        assert!(min >= -1e-9 * e.amax().max(1.0), "P has eigenvalue {min:e}");
        min
    }

    #[test]
    fn dissertation_weights_solve_for_all_three_cases() {
        let p = SlungParams::dissertation();
        for fb in [Feedback::None, Feedback::Virtual, Feedback::Full] {
            let g = hover_linearisation(&p, fb);
            let (q, _, r_q, _, gamma, _) = dissertation_weights(&p, fb);
            assert_eq!(q.nrows(), fb.state_dim(p.n));
            let solve = |gamma: f64| dissertation_dre(fb, gamma);
            let sch = if fb == Feedback::Virtual {
                // With the printed weights the virtual-link game has a conjugate point: the
                // maximiser's δf_wC reaches δω̇_P directly while the vehicle reaches it only
                // through τ → δω → η → δv̇, and Qf_ωp = 10 is paid at tf. Measured γ* ≈ 6.73
                // (bisection); γ = 1.5 must report it, γ = 7 solves.
                match solve(gamma) {
                    Err(LinearError::Diverged { t, .. }) => assert!(t > 4.9, "diverged at {t}"),
                    other => panic!(
                        "expected a conjugate point at γ = {gamma}, got {:?}",
                        other.map(|_| ())
                    ),
                }
                solve(7.0).unwrap_or_else(|e| panic!("{fb:?}: {e}"))
            } else {
                solve(gamma).unwrap_or_else(|e| panic!("{fb:?}: {e}"))
            };
            assert_eq!(sch.p.len(), 5001);
            let step = if fb == Feedback::Full { 500 } else { 50 };
            let mut min = f64::INFINITY;
            for pk in sch.p.iter().step_by(step) {
                min = min.min(psd_check(pk));
            }
            let k0 = sch.gain(0.0, &r_q, &g.b_q).expect("gain");
            eprintln!(
                "{fb:?}: ‖P(0)‖max = {:.3e}, min eig = {min:.3e}, ‖K(0)‖max = {:.3}",
                sch.p[0].amax(),
                k0.amax()
            );
        }
    }

    #[test]
    fn full_feedback_closed_loop_damps_the_cable() {
        let p = SlungParams::dissertation();
        let g = hover_linearisation(&p, Feedback::Full);
        let (q, qf, r_q, _, _, tf) = dissertation_weights(&p, Feedback::Full);
        let dt = 1e-3;
        let ks =
            solve_dre_gains(&g.a, &g.b_q, None, &q, &r_q, None, 1.0, &qf, tf, dt).expect("solves");
        let th = 30f64.to_radians();
        let mut s = straight_start(p.n, th);
        let c_xi = |s: &DVector<f64>| (s.rows(ICABLE, 3 * p.n).norm_squared() / p.n as f64).sqrt();
        let c0 = c_xi(&s);
        assert!((c0 - th.sin()).abs() < 1e-12);
        // A 1 kHz controller: δu = −K(t_k) s(t_k) held over the step (the terminal sample K(tf)
        // carries the stiff Qf and is never applied).
        let steps = (tf / dt).round() as usize;
        let mut peak_thrust = 0.0f64;
        for k in 0..steps {
            let t = k as f64 * dt;
            let u = -(ks.gain_at(t) * &s);
            peak_thrust = peak_thrust.max(u[0].abs());
            let bu = &g.b_q * u;
            let f = |s: &DVector<f64>| &g.a * s + &bu;
            let k1 = f(&s);
            let k2 = f(&(&s + &k1 * (0.5 * dt)));
            let k3 = f(&(&s + &k2 * (0.5 * dt)));
            let k4 = f(&(&s + &k3 * dt));
            s += (k1 + (k2 + k3) * 2.0 + k4) * (dt / 6.0);
        }
        let c5 = c_xi(&s);
        eprintln!("C_ξ: {c0:.4} → {c5:.3e} at t = 5 s ({:.2}%), |δx(5)| = {:.3e} m, peak |δf_B| = {peak_thrust:.3} N", 100.0 * c5 / c0, s.rows(IX, 3).norm());
        assert!(c5 < 0.1 * c0, "C_ξ(5) = {c5}, C_ξ(0) = {c0}");
    }
    /// The three controllers of §3.1.1.1 on one plant, the full 10-link linear model, from the
    /// 30° straight-cable start: each sees its own part of s (none: the vehicle's 12 states;
    /// virtual: those and the payload direction, which to first order is the links' mean,
    /// ξ_P = Σ ξ_i / n, δω_P = Σ δω_i / n). The ∫C_ξ order of the nonlinear runs (none >
    /// full > virtual from a straight start, none > virtual > full from the scenarios' bent
    /// one) comes out here too, without the world, its sensing or the motors. From the straight
    /// start the virtual case leads because its γ = 7 sits just above the game's conjugate
    /// point (6.73), which makes its gains on the link the most aggressive, and there is little
    /// inter-link motion it cannot see; far from it (γ = 1000, the virtual model's LQR) it
    /// falls behind full.
    #[test]
    fn three_cases_on_the_full_linear_plant() {
        let p = SlungParams::dissertation();
        let n = p.n;
        let plant = hover_linearisation(&p, Feedback::Full);
        let dt = 1e-3;
        let th = 30f64.to_radians();
        // The scenarios' bent start: 3° from the vertical at the vehicle (link 1) to 57° at
        // the payload, linearly along the cable; the same 30° mean as the straight one.
        let links: Vec<(Vec3, Vec3)> = (0..n)
            .map(|i| {
                let a = (3.0 + 54.0 * (i as f64 + 0.5) / n as f64).to_radians();
                (Vec3::new(a.sin(), 0.0, a.cos()), Vec3::zeros())
            })
            .collect();
        let bent = start_from(&links);
        // What each controller sees of the full state: s_fb = C s.
        let view = |fb: Feedback| -> DMatrix<f64> {
            let ns = fb.state_dim(n);
            let mut c = DMatrix::zeros(ns, 12 + 6 * n);
            for r in 0..12 {
                c[(r, r)] = 1.0;
            }
            match fb {
                Feedback::None => {}
                Feedback::Virtual => {
                    for i in 0..n {
                        for r in 0..3 {
                            c[(ICABLE + r, ICABLE + 3 * i + r)] = 1.0 / n as f64;
                            c[(ICABLE + 3 + r, ICABLE + 3 * n + 3 * i + r)] = 1.0 / n as f64;
                        }
                    }
                }
                Feedback::Full => {
                    for r in 12..ns {
                        c[(r, r)] = 1.0;
                    }
                }
            }
            c
        };
        let c_xi = |s: &DVector<f64>| (s.rows(ICABLE, 3 * n).norm_squared() / n as f64).sqrt();
        for (start, s0) in [("straight", straight_start(n, th)), ("bent", bent)] {
            let mut ints = Vec::new();
            for (fb, gamma) in [
                (Feedback::None, 1.5),
                (Feedback::Virtual, 7.0),
                (Feedback::Full, 1.0),
                (Feedback::Virtual, 1000.0),
            ] {
                let g = hover_linearisation(&p, fb);
                let (q, qf, r_q, r_w, _, tf) = dissertation_weights(&p, fb);
                let ks = solve_dre_gains(
                    &g.a,
                    &g.b_q,
                    g.b_w.as_ref(),
                    &q,
                    &r_q,
                    r_w.as_ref(),
                    gamma,
                    &qf,
                    tf,
                    dt,
                )
                .expect("solves");
                let c = view(fb);
                let mut s = s0.clone();
                let mut int = 0.0;
                let steps = (tf / dt).round() as usize;
                for k in 0..steps {
                    let t = k as f64 * dt;
                    int += c_xi(&s) * dt;
                    let u = -(ks.gain_at(t) * (&c * &s));
                    let bu = &plant.b_q * u;
                    let f = |s: &DVector<f64>| &plant.a * s + &bu;
                    let k1 = f(&s);
                    let k2 = f(&(&s + &k1 * (0.5 * dt)));
                    let k3 = f(&(&s + &k2 * (0.5 * dt)));
                    let k4 = f(&(&s + &k3 * dt));
                    s += (k1 + (k2 + k3) * 2.0 + k4) * (dt / 6.0);
                }
                eprintln!(
                    "{start}: {fb:?} (γ {gamma}): ∫C_ξ = {int:.4} s, C_ξ(tf) = {:.4}",
                    c_xi(&s)
                );
                ints.push(int);
            }
            if start == "straight" {
                // Barely any inter-link motion to see: the virtual link leads.
                assert!(ints[0] > ints[2] && ints[2] > ints[1], "{ints:?}");
                assert!(ints[3] > ints[2], "{ints:?}");
            } else {
                // §3.1.1.3.3's order: the inter-link swing only the full feedback sees.
                assert!(ints[0] > ints[1] && ints[1] > ints[2], "{ints:?}");
            }
        }
    }

    /// The game's Riccati equation for case `fb` with §3.1.1.3.1's weights at `gamma`,
    /// swept at 1 ms.
    fn dissertation_dre(
        fb: Feedback,
        gamma: f64,
    ) -> Result<crate::linear::riccati::DreSchedule, LinearError> {
        let p = SlungParams::dissertation();
        let g = hover_linearisation(&p, fb);
        let (q, qf, r_q, r_w, _, tf) = dissertation_weights(&p, fb);
        solve_dre(
            &g.a,
            &g.b_q,
            g.b_w.as_ref(),
            &q,
            &r_q,
            r_w.as_ref(),
            gamma,
            &qf,
            tf,
            1e-3,
        )
    }

    /// The smallest γ whose game Riccati equation solves over [0, t_f] (bisection).
    fn gamma_star(fb: Feedback) -> f64 {
        let ok = |gamma: f64| dissertation_dre(fb, gamma).is_ok();
        let (mut lo, mut hi) = (0.1_f64, 100.0_f64);
        assert!(ok(hi) && !ok(lo));
        for _ in 0..30 {
            let mid = (lo * hi).sqrt();
            if ok(mid) {
                hi = mid
            } else {
                lo = mid
            }
        }
        hi
    }

    /// The printed γ = 1.5 sits just above the no-cable game's conjugate point (γ* ≈ 1.42, a
    /// margin of 1.06); the virtual-link game's γ* is ≈ 6.72, and the γ = 7 of its scenario
    /// keeps about the same margin (1.04): the two games are equally close to their
    /// worst-case disturbance, as printed.
    #[test]
    fn virtual_gamma_keeps_the_printed_margin() {
        let none = gamma_star(Feedback::None);
        let virt = gamma_star(Feedback::Virtual);
        eprintln!(
            "γ*: none {none:.4} (1.5 is {:.3}×), virtual {virt:.4} (7 is {:.3}×)",
            1.5 / none,
            7.0 / virt
        );
        assert!((1.3..1.5).contains(&none), "{none}");
        assert!((6.5..7.0).contains(&virt), "{virt}");
        assert!(((7.0 / virt) / (1.5 / none) - 1.0).abs() < 0.05);
    }
}
