//! Continuous-time algebraic Riccati equation (CARE) of the infinite-horizon LQ regulator
//! (dissertation §3.2.1.2): minimising J = ½∫(ΔξᵀQΔξ + Δη̄ᵀRΔη̄) dt subject to Δξ̇ = AΔξ + BΔη̄
//! gives Δη̄ = −KΔξ, K = R⁻¹BᵀP, with P the stabilising solution of
//!   AᵀP + PA − PBR⁻¹BᵀP + Q = 0.
//!
//! P comes from the matrix sign function of the Hamiltonian (Newton iteration with Byers'
//! determinant scaling), then Newton–Kleinman refinement. Every result is checked: a residual
//! above [`CARE_RESIDUAL_TOL`] or a closed loop that is not Hurwitz is an error, never a P.
//! Meant for controller construction (n up to a few tens), not for a per-tick loop.

use nalgebra::{Complex, DMatrix, Schur};

use super::LinearError;

/// Largest accepted relative residual
/// ‖AᵀP + PA − PBR⁻¹BᵀP + Q‖_F / (‖Q‖_F + 2‖AᵀP‖_F + ‖PBR⁻¹BᵀP‖_F), and the same measure for
/// [`solve_lyapunov`].
pub const CARE_RESIDUAL_TOL: f64 = 1e-9;

/// The stabilising CARE solution and what was verified about it.
#[derive(Debug, Clone)]
pub struct Care {
    /// Stabilising solution P = Pᵀ.
    pub p: DMatrix<f64>,
    /// Optimal gain K = R⁻¹BᵀP (the law is Δη̄ = −KΔξ).
    pub k: DMatrix<f64>,
    /// Relative residual of P (see [`CARE_RESIDUAL_TOL`]).
    pub residual: f64,
    /// Eigenvalues of A − BK, all with negative real part.
    pub closed_loop_eigs: Vec<Complex<f64>>,
    /// Newton–Kleinman steps accepted after the sign-function solution.
    pub newton_steps: usize,
}

/// Sign iteration limit; with determinant scaling a well-posed problem needs ~10–20.
const MAX_SIGN_ITER: usize = 100;
/// Newton–Kleinman limit (quadratic convergence from a stabilising start; the sign-function
/// start normally needs one or two).
const MAX_NEWTON: usize = 50;
/// Up to this n the Lyapunov equation is solved as its Kronecker system (n² unknowns, pivoted
/// LU: simple and robust); above, by Bartels–Stewart (O(n³) instead of O(n⁶)).
const KRON_MAX_N: usize = 16;
/// Largest n for which the Kronecker system is still a usable fallback (n² ≈ 1000).
const KRON_FALLBACK_N: usize = 32;
/// Relative tolerance for the symmetry of Q and R and the PSD test of Q.
const SYM_TOL: f64 = 1e-10;

fn fro(m: &DMatrix<f64>) -> f64 {
    m.norm()
}

fn check_finite(name: &'static str, m: &DMatrix<f64>) -> Result<(), LinearError> {
    if m.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(LinearError::NonFinite(name))
    }
}

fn check_symmetric(name: &'static str, m: &DMatrix<f64>) -> Result<(), LinearError> {
    if fro(&(m - m.transpose())) > SYM_TOL * fro(m) {
        return Err(LinearError::NotSymmetric(name));
    }
    Ok(())
}

fn dim_err(name: &str, m: &DMatrix<f64>, want: String) -> LinearError {
    LinearError::Dimension(format!(
        "{name} is {}×{}, expected {want}",
        m.nrows(),
        m.ncols()
    ))
}

/// Validated problem data; `g = B L⁻ᵀ` with R = LLᵀ, so BR⁻¹Bᵀ = GGᵀ.
struct Problem {
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    q: DMatrix<f64>,
    r_chol: nalgebra::Cholesky<f64, nalgebra::Dyn>,
    g: DMatrix<f64>,
}

impl Problem {
    fn new(
        a: &DMatrix<f64>,
        b: &DMatrix<f64>,
        q: &DMatrix<f64>,
        r: &DMatrix<f64>,
    ) -> Result<Self, LinearError> {
        let n = a.nrows();
        if n == 0 || a.ncols() != n {
            return Err(dim_err("A", a, "n×n with n > 0".into()));
        }
        let m = b.ncols();
        if b.nrows() != n || m == 0 {
            return Err(dim_err("B", b, format!("{n}×m with m > 0")));
        }
        if q.shape() != (n, n) {
            return Err(dim_err("Q", q, format!("{n}×{n}")));
        }
        if r.shape() != (m, m) {
            return Err(dim_err("R", r, format!("{m}×{m}")));
        }
        check_finite("A", a)?;
        check_finite("B", b)?;
        check_finite("Q", q)?;
        check_finite("R", r)?;
        check_symmetric("Q", q)?;
        check_symmetric("R", r)?;
        let q = (q + q.transpose()) * 0.5;
        let r = (r + r.transpose()) * 0.5;
        let eig = q.clone().symmetric_eigenvalues();
        let (lo, hi) = (eig.min(), eig.amax());
        if lo < -SYM_TOL * hi.max(f64::MIN_POSITIVE) {
            return Err(LinearError::NotPositiveSemidefinite {
                name: "Q",
                min_eig: lo,
            });
        }
        let r_chol = r.cholesky().ok_or(LinearError::NotPositiveDefinite("R"))?;
        let g = r_chol
            .l()
            .solve_lower_triangular(&b.transpose())
            .ok_or(LinearError::NotPositiveDefinite("R"))?
            .transpose();
        Ok(Self {
            a: a.clone(),
            b: b.clone(),
            q,
            r_chol,
            g,
        })
    }

    fn n(&self) -> usize {
        self.a.nrows()
    }

    /// Residual matrix 𝓡(P) (symmetric for symmetric P) and its relative size.
    fn residual(&self, p: &DMatrix<f64>) -> (DMatrix<f64>, f64) {
        let atp = self.a.transpose() * p;
        let pg = p * &self.g;
        let psp = &pg * pg.transpose();
        let res = &atp + atp.transpose() - &psp + &self.q;
        let scale = fro(&self.q) + 2.0 * fro(&atp) + fro(&psp);
        let rel = if scale > 0.0 { fro(&res) / scale } else { 0.0 };
        // NaN must compare as "bad", never as "better".
        (res, if rel.is_nan() { f64::INFINITY } else { rel })
    }

    fn gain(&self, p: &DMatrix<f64>) -> DMatrix<f64> {
        self.r_chol.solve(&(self.b.transpose() * p))
    }

    /// Initial P from W = sign(H), H = [[A, −GGᵀ], [−Q, −Aᵀ]]: the stable invariant subspace
    /// [I; P] spans the null space of W + I.
    fn sign_solution(&self) -> Result<DMatrix<f64>, LinearError> {
        let n = self.n();
        let n2 = 2 * n;
        let mut h = DMatrix::zeros(n2, n2);
        h.view_mut((0, 0), (n, n)).copy_from(&self.a);
        h.view_mut((0, n), (n, n))
            .copy_from(&(-(&self.g * self.g.transpose())));
        h.view_mut((n, 0), (n, n)).copy_from(&(-&self.q));
        h.view_mut((n, n), (n, n)).copy_from(&(-self.a.transpose()));

        let w = matrix_sign(h)?;
        let mut m = w.view((0, n), (n2, n)).clone_owned();
        for i in 0..n {
            m[(n + i, i)] += 1.0;
        }
        let mut rhs = -w.view((0, 0), (n2, n)).clone_owned();
        for i in 0..n {
            rhs[(i, i)] -= 1.0;
        }
        let svd = m.svd(true, true);
        let s = &svd.singular_values;
        let (smin, smax) = (s.min(), s.max());
        // Rank-deficient [W12; W22 + I] means the stable subspace has no graph form [I; P]:
        // an unstable mode that B cannot reach.
        if smin.is_nan() || smin <= 1e-12 * smax {
            return Err(LinearError::NotStabilizable(format!(
                "stable invariant subspace of the Hamiltonian is not a graph [I; P] \
                 (σ_min/σ_max = {:e})",
                smin / smax
            )));
        }
        let p = svd
            .solve(&rhs, 0.0)
            .map_err(|e| LinearError::NotStabilizable(format!("least squares for P: {e}")))?;
        check_finite("P (sign function)", &p)
            .map_err(|_| LinearError::NotStabilizable("sign-function P is not finite".into()))?;
        Ok((&p + p.transpose()) * 0.5)
    }

    /// Newton's method on 𝓡(P) = 0 (Kleinman's iteration) in defect-correction form: with
    /// A_k = A − BK_k, solve A_kᵀΔ + ΔA_k + 𝓡(P_k) = 0, P_{k+1} = P_k + Δ. Identical to
    /// A_kᵀP_{k+1} + P_{k+1}A_k + Q + K_kᵀRK_k = 0, but the Lyapunov solve's rounding is
    /// relative to the small defect, not to P. Stops when the residual stops improving.
    fn refine(&self, p0: DMatrix<f64>) -> (DMatrix<f64>, f64, usize) {
        let mut p = p0;
        let (mut res_m, mut res) = self.residual(&p);
        let mut steps = 0;
        for _ in 0..MAX_NEWTON {
            if res == 0.0 {
                break;
            }
            let acl = &self.a - &self.b * self.gain(&p);
            let Ok((d, _)) = lyap(&acl, &res_m) else {
                break;
            };
            let next = &p + (&d + d.transpose()) * 0.5;
            let (next_m, next_res) = self.residual(&next);
            let improved = next_res < res;
            if !improved && res < CARE_RESIDUAL_TOL {
                break;
            }
            // Above the tolerance, keep going even if the residual rose: from a stabilising
            // start Kleinman's iterates decrease monotonically in P, not in ‖𝓡‖.
            let slow = next_res > 0.5 * res;
            p = next;
            res = next_res;
            res_m = next_m;
            steps += 1;
            if slow && res < CARE_RESIDUAL_TOL {
                break;
            }
        }
        (p, res, steps)
    }

    /// Accept P only if its residual is small and A − BK is Hurwitz.
    fn finish(
        &self,
        p: DMatrix<f64>,
        residual: f64,
        newton_steps: usize,
    ) -> Result<Care, LinearError> {
        if residual.is_nan() || residual > CARE_RESIDUAL_TOL {
            return Err(LinearError::Residual {
                residual,
                tol: CARE_RESIDUAL_TOL,
            });
        }
        let k = self.gain(&p);
        let acl = &self.a - &self.b * &k;
        let n = self.n();
        let schur = Schur::try_new(acl, f64::EPSILON, 1000 * n.max(10)).ok_or_else(|| {
            LinearError::NotStabilizable("eigenvalues of A − BK did not converge".into())
        })?;
        let closed_loop_eigs: Vec<Complex<f64>> =
            schur.complex_eigenvalues().iter().copied().collect();
        let max_real = closed_loop_eigs
            .iter()
            .map(|z| z.re)
            .fold(f64::NEG_INFINITY, f64::max);
        if max_real.is_nan() || max_real >= 0.0 {
            return Err(LinearError::NotHurwitz { max_real });
        }
        Ok(Care {
            p,
            k,
            residual,
            closed_loop_eigs,
            newton_steps,
        })
    }
}

/// sign(H) by the scaled Newton iteration Z ← (cZ + (cZ)⁻¹)/2, c = |det Z|^(−1/N) (Byers).
/// Eigenvalues on (or numerically at) the imaginary axis make Z singular or stall the iteration.
fn matrix_sign(mut z: DMatrix<f64>) -> Result<DMatrix<f64>, LinearError> {
    let nn = z.nrows();
    let mut scale = true;
    let mut prev = f64::INFINITY;
    for _ in 0..MAX_SIGN_ITER {
        let lu = z.clone().lu();
        let u = lu.u();
        let mut logdet = 0.0;
        for i in 0..nn {
            logdet += u[(i, i)].abs().ln();
        }
        let inv = match lu.try_inverse() {
            Some(inv) if logdet.is_finite() && inv.iter().all(|x| x.is_finite()) => inv,
            _ => {
                return Err(LinearError::NotStabilizable(
                    "Hamiltonian is singular (eigenvalue at 0)".into(),
                ))
            }
        };
        let c = if scale {
            (-logdet / nn as f64).exp()
        } else {
            1.0
        };
        let next = (&z * c + inv / c) * 0.5;
        let change = (&next - &z).norm() / next.norm();
        z = next;
        if !change.is_finite() {
            break;
        }
        // Scaling only speeds up the early phase; near convergence it would perturb it.
        if change < 1e-2 {
            scale = false;
        }
        // Converged to rounding: tiny, or no longer shrinking once small (convergence is
        // quadratic, so a stall below 1e-6 is the rounding floor of an ill-conditioned H;
        // Newton–Kleinman and the residual check take it from there).
        if change < 1e-14 || (change < 1e-6 && change >= prev) {
            return Ok(z);
        }
        prev = change;
    }
    Err(LinearError::NotStabilizable(
        "the Hamiltonian's sign iteration did not converge: eigenvalues on or near the \
         imaginary axis ((A, B) not stabilisable or (Q, A) not detectable there)"
            .into(),
    ))
}

/// Relative residual of AᵀX + XA + Q = 0.
fn lyap_residual(a: &DMatrix<f64>, x: &DMatrix<f64>, q: &DMatrix<f64>) -> f64 {
    let atx = a.transpose() * x;
    let res = &atx + x * a + q;
    let scale = fro(q) + fro(&atx) + fro(&(x * a));
    if scale > 0.0 {
        fro(&res) / scale
    } else {
        0.0
    }
}

/// AᵀX + XA + Q = 0 with its relative residual, unchecked. Kronecker LU for small n,
/// Bartels–Stewart above.
fn lyap(a: &DMatrix<f64>, q: &DMatrix<f64>) -> Result<(DMatrix<f64>, f64), LinearError> {
    let n = a.nrows();
    let x = if n <= KRON_MAX_N {
        lyap_kron(a, q)?
    } else {
        match lyap_schur(a, q) {
            Ok(x) => x,
            Err(_) if n <= KRON_FALLBACK_N => lyap_kron(a, q)?,
            Err(e) => return Err(e),
        }
    };
    let res = lyap_residual(a, &x, q);
    Ok((x, if res.is_nan() { f64::INFINITY } else { res }))
}

const LYAP_SINGULAR: &str =
    "Lyapunov operator X ↦ AᵀX + XA is singular (A has eigenvalues with λᵢ + λⱼ = 0)";

/// (I ⊗ Aᵀ + Aᵀ ⊗ I) vec X = −vec Q, column-major vec, by LU.
fn lyap_kron(a: &DMatrix<f64>, q: &DMatrix<f64>) -> Result<DMatrix<f64>, LinearError> {
    let n = a.nrows();
    let mut m = DMatrix::zeros(n * n, n * n);
    for j in 0..n {
        for i in 0..n {
            let row = i + j * n;
            for k in 0..n {
                m[(row, k + j * n)] += a[(k, i)];
                m[(row, i + k * n)] += a[(k, j)];
            }
        }
    }
    let rhs = nalgebra::DVector::from_iterator(n * n, q.iter().map(|x| -x));
    let v = m
        .lu()
        .solve(&rhs)
        .ok_or_else(|| LinearError::Singular(LYAP_SINGULAR.into()))?;
    Ok(DMatrix::from_column_slice(n, n, v.as_slice()))
}

/// Bartels–Stewart on the complex Schur form A = UTUᴴ: TᴴY + YT = −UᴴQU is solved entry by
/// entry (Tᴴ lower, T upper triangular), X = UYUᴴ.
fn lyap_schur(a: &DMatrix<f64>, q: &DMatrix<f64>) -> Result<DMatrix<f64>, LinearError> {
    let n = a.nrows();
    let ac = a.map(|x| Complex::new(x, 0.0));
    let (u, t) = Schur::try_new(ac, f64::EPSILON, 1000 * n)
        .ok_or_else(|| LinearError::Singular("Schur form of A did not converge".into()))?
        .unpack();
    let qc = q.map(|x| Complex::new(x, 0.0));
    let c = -(u.adjoint() * qc * &u);
    let mut y = DMatrix::<Complex<f64>>::zeros(n, n);
    let tiny = f64::EPSILON * t.iter().map(|z| z.norm()).fold(0.0, f64::max);
    for j in 0..n {
        for i in 0..n {
            let mut s = c[(i, j)];
            for k in 0..i {
                s -= t[(k, i)].conj() * y[(k, j)];
            }
            for k in 0..j {
                s -= y[(i, k)] * t[(k, j)];
            }
            let d = t[(i, i)].conj() + t[(j, j)];
            if d.norm() <= tiny {
                return Err(LinearError::Singular(LYAP_SINGULAR.into()));
            }
            y[(i, j)] = s / d;
        }
    }
    Ok((&u * y * u.adjoint()).map(|z| z.re))
}

/// Solve AᵀX + XA + Q = 0 (A square, Q the same size; unique when no λᵢ + λⱼ = 0). A
/// relative residual above [`CARE_RESIDUAL_TOL`] is an error.
pub fn solve_lyapunov(a: &DMatrix<f64>, q: &DMatrix<f64>) -> Result<DMatrix<f64>, LinearError> {
    let n = a.nrows();
    if n == 0 || a.ncols() != n {
        return Err(dim_err("A", a, "n×n with n > 0".into()));
    }
    if q.shape() != (n, n) {
        return Err(dim_err("Q", q, format!("{n}×{n}")));
    }
    check_finite("A", a)?;
    check_finite("Q", q)?;
    let (x, residual) = lyap(a, q)?;
    if residual.is_nan() || residual > CARE_RESIDUAL_TOL {
        return Err(LinearError::Residual {
            residual,
            tol: CARE_RESIDUAL_TOL,
        });
    }
    Ok(x)
}

/// Stabilising solution of AᵀP + PA − PBR⁻¹BᵀP + Q = 0 and the LQR gain K = R⁻¹BᵀP.
/// A is n×n, B n×m, Q n×n symmetric PSD, R m×m symmetric positive definite. Errors unless
/// the relative residual is below [`CARE_RESIDUAL_TOL`] and A − BK is Hurwitz.
pub fn solve_care(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<Care, LinearError> {
    let pr = Problem::new(a, b, q, r)?;
    let p0 = pr.sign_solution()?;
    let (p, residual, steps) = pr.refine(p0);
    pr.finish(p, residual, steps)
}

/// Kleinman's iteration alone, from a stabilising gain K₀: the first step solves
/// (A − BK₀)ᵀP + P(A − BK₀) + Q + K₀ᵀRK₀ = 0, then Newton as in [`Problem::refine`].
#[cfg(test)]
fn newton_kleinman(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    k0: &DMatrix<f64>,
) -> Result<Care, LinearError> {
    let pr = Problem::new(a, b, q, r)?;
    let acl = &pr.a - &pr.b * k0;
    let p1 = solve_lyapunov(&acl, &(&pr.q + k0.transpose() * r * k0))?;
    let (p, residual, steps) = pr.refine((&p1 + p1.transpose()) * 0.5);
    pr.finish(p, residual, steps + 1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linear::solve_dre;

    fn m1(x: f64) -> DMatrix<f64> {
        DMatrix::from_element(1, 1, x)
    }

    fn rel_err(x: &DMatrix<f64>, y: &DMatrix<f64>) -> f64 {
        (x - y).norm() / y.norm()
    }

    /// A 4-state plant with one unstable real mode and a lightly damped pair, 4 inputs.
    fn plant4() -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
        let a = DMatrix::from_row_slice(
            4,
            4,
            &[
                0.3, 1.0, -0.2, 0.0, //
                -0.5, -0.1, 0.4, 0.2, //
                0.1, 0.0, -0.8, 1.1, //
                0.0, -0.3, -1.0, 0.05,
            ],
        );
        let b = DMatrix::from_row_slice(
            4,
            4,
            &[
                1.0, 0.2, 0.0, 0.0, //
                0.0, 0.8, 0.3, 0.0, //
                0.1, 0.0, 1.2, 0.0, //
                0.0, 0.0, 0.2, 0.5,
            ],
        );
        let q = DMatrix::from_diagonal(&nalgebra::DVector::from_row_slice(&[2.0, 1.0, 0.5, 3.0]));
        let r = DMatrix::from_row_slice(
            4,
            4,
            &[
                1.0, 0.1, 0.0, 0.0, //
                0.1, 2.0, 0.0, 0.0, //
                0.0, 0.0, 0.5, 0.05, //
                0.0, 0.0, 0.05, 1.5,
            ],
        );
        (a, b, q, r)
    }

    #[test]
    fn scalar_matches_closed_form() {
        for &(a, b, q, r) in &[
            (-1.0, 1.0, 1.0, 1.0),
            (0.7, 1.3, 2.0, 0.8),
            (5.0, 0.2, 0.0, 3.0), // unstable, Q = 0: P still stabilises
            (2.0, 1.0, 1.0, 1e-2),
        ] {
            let s = solve_care(&m1(a), &m1(b), &m1(q), &m1(r)).expect("solves");
            let exact = r * (a + (a * a + b * b * q / r).sqrt()) / (b * b);
            let err = (s.p[(0, 0)] - exact).abs() / exact.abs().max(1e-300);
            assert!(
                err < 1e-13,
                "a = {a}: P = {}, exact {exact}, rel err {err:e}",
                s.p[(0, 0)]
            );
            assert!(s.residual < 1e-14, "residual {:e}", s.residual);
            assert!((s.k[(0, 0)] - b * exact / r).abs() < 1e-12 * (b * exact / r).abs());
            let pole = a - b * s.k[(0, 0)];
            assert!((s.closed_loop_eigs[0].re - pole).abs() < 1e-12 * pole.abs());
            assert!(pole < 0.0);
        }
    }

    #[test]
    fn double_integrator() {
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let s = solve_care(&a, &b, &DMatrix::identity(2, 2), &m1(1.0)).expect("solves");
        let s3 = 3f64.sqrt();
        let exact = DMatrix::from_row_slice(2, 2, &[s3, 1.0, 1.0, s3]);
        let err = (&s.p - &exact).amax();
        assert!(err < 1e-14, "|P − exact| = {err:e}");
        assert!((&s.k - DMatrix::from_row_slice(1, 2, &[1.0, s3])).amax() < 1e-14);
        // Closed loop s² + √3 s + 1: poles −√3/2 ± j/2.
        for z in &s.closed_loop_eigs {
            assert!((z.re + s3 / 2.0).abs() < 1e-12 && (z.im.abs() - 0.5).abs() < 1e-12);
        }
        assert!(s.residual < 1e-15, "residual {:e}", s.residual);
    }

    #[test]
    fn matches_long_horizon_dre() {
        let (a, b, q, r) = plant4();
        let s = solve_care(&a, &b, &q, &r).expect("solves");
        assert!(
            a.complex_eigenvalues().iter().any(|z| z.re > 0.0),
            "plant is unstable"
        );
        let slowest = s
            .closed_loop_eigs
            .iter()
            .map(|z| -z.re)
            .fold(f64::INFINITY, f64::min);
        // P(0) − P∞ decays like e^{−2 σ tf}; RK4 is exact at the fixed point.
        let tf = 20.0 / slowest;
        let dre = solve_dre(
            &a,
            &b,
            None,
            &q,
            &r,
            None,
            1.0,
            &DMatrix::zeros(4, 4),
            tf,
            1e-2,
        )
        .expect("DRE solves");
        let err = rel_err(&dre.p[0], &s.p);
        assert!(err < 1e-9, "‖P_DRE(0) − P_CARE‖/‖P‖ = {err:e} (tf = {tf})");
        assert!(s.residual < 1e-13, "residual {:e}", s.residual);
    }

    #[test]
    fn newton_kleinman_from_stabilising_gain_agrees() {
        let (a, b, q, r) = plant4();
        let s = solve_care(&a, &b, &q, &r).expect("solves");
        // B is square and invertible, so K₀ = B⁻¹(A + 2I) places every pole at −2.
        let k0 =
            b.clone().try_inverse().expect("B invertible") * (&a + DMatrix::identity(4, 4) * 2.0);
        let acl0 = &a - &b * &k0;
        assert!(acl0.complex_eigenvalues().iter().all(|z| z.re < 0.0));
        let nk = newton_kleinman(&a, &b, &q, &r, &k0).expect("NK converges");
        let err = rel_err(&nk.p, &s.p);
        assert!(err < 1e-12, "‖P_NK − P_sign‖/‖P‖ = {err:e}");
        assert!(nk.newton_steps >= 3, "{} steps", nk.newton_steps);
        assert!(nk.residual < 1e-13, "residual {:e}", nk.residual);
    }

    #[test]
    fn unstable_uncontrollable_mode_is_an_error() {
        // x₁ is unstable and B cannot reach it.
        let a = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, -1.0]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let err = solve_care(&a, &b, &DMatrix::identity(2, 2), &m1(1.0)).expect_err("no P");
        assert!(matches!(err, LinearError::NotStabilizable(_)), "{err}");
        // The same mode, but marginal (Re λ = 0): the Hamiltonian has eigenvalues at 0.
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 0.0, 0.0, -1.0]);
        let err = solve_care(&a, &b, &DMatrix::identity(2, 2), &m1(1.0)).expect_err("no P");
        assert!(matches!(err, LinearError::NotStabilizable(_)), "{err}");
        // An uncontrollable but stable mode is fine.
        let a = DMatrix::from_row_slice(2, 2, &[-1.0, 0.0, 0.0, 1.0]);
        let s = solve_care(&a, &b, &DMatrix::identity(2, 2), &m1(1.0)).expect("stabilisable");
        assert!((s.p[(0, 0)] - 0.5).abs() < 1e-14, "P₁₁ = {}", s.p[(0, 0)]);
    }

    #[test]
    fn badly_scaled_system() {
        // x = T x̃, u = S ũ with T spanning 1e-2..1e2 turns plant4 into one whose entries
        // span six decades and more; the transformed CARE has P̃ = TPT.
        let (a, b, q, r) = plant4();
        let t = DMatrix::from_diagonal(&nalgebra::DVector::from_row_slice(&[1e-2, 1e-1, 1e1, 1e2]));
        let ti = t.clone().try_inverse().unwrap();
        let su = DMatrix::from_diagonal(&nalgebra::DVector::from_row_slice(&[1e-1, 1.0, 1e1, 1.0]));
        let a2 = &ti * &a * &t;
        let b2 = &ti * &b * &su;
        let q2 = &t * &q * &t;
        let r2 = &su * &r * &su;
        let span = |m: &DMatrix<f64>| {
            let nz: Vec<f64> = m.iter().map(|x| x.abs()).filter(|&x| x > 0.0).collect();
            nz.iter().cloned().fold(0.0, f64::max)
                / nz.iter().cloned().fold(f64::INFINITY, f64::min)
        };
        assert!(
            span(&a2) > 1e6 && span(&q2) > 1e6,
            "entries really are spread: A {:e}, B {:e}, Q {:e}, R {:e}",
            span(&a2),
            span(&b2),
            span(&q2),
            span(&r2)
        );
        let s = solve_care(&a, &b, &q, &r).expect("solves");
        let s2 = solve_care(&a2, &b2, &q2, &r2).expect("badly scaled solves");
        assert!(s2.residual < 1e-12, "residual {:e}", s2.residual);
        let err = rel_err(&(&ti * &s2.p * &ti), &s.p);
        assert!(err < 1e-8, "‖T⁻¹P̃T⁻¹ − P‖/‖P‖ = {err:e}");
    }

    #[test]
    fn lyapunov_closed_form_2x2() {
        // A = [[0, 1], [−k, −c]], Q = diag(q1, q2): x12 = q1/2k, x22 = (q1/k + q2)/2c,
        // x11 = k x22 + c x12.
        let (k, c, q1, q2) = (2.0, 3.0, 1.0, 1.0);
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -k, -c]);
        let q = DMatrix::from_row_slice(2, 2, &[q1, 0.0, 0.0, q2]);
        let x = solve_lyapunov(&a, &q).expect("solves");
        let x12 = q1 / (2.0 * k);
        let x22 = (q1 / k + q2) / (2.0 * c);
        let exact = DMatrix::from_row_slice(2, 2, &[k * x22 + c * x12, x12, x12, x22]);
        assert!((&x - &exact).amax() < 1e-15, "X = {x}");
        assert_eq!(
            exact,
            DMatrix::from_row_slice(2, 2, &[1.25, 0.25, 0.25, 0.25])
        );
        // λᵢ + λⱼ = 0 (A has ±1): singular.
        let a = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, -1.0]);
        assert!(matches!(
            solve_lyapunov(&a, &q),
            Err(LinearError::Singular(_))
        ));
    }

    #[test]
    fn lyapunov_kronecker_and_bartels_stewart_agree() {
        let n = 7;
        let a = DMatrix::from_fn(n, n, |i, j| {
            ((i * 7 + j * 3) % 11) as f64 / 5.0 - 1.0 - if i == j { 2.0 } else { 0.0 }
        });
        let q = DMatrix::from_fn(n, n, |i, j| 1.0 / (1.0 + i as f64 + j as f64));
        let xk = lyap_kron(&a, &q).unwrap();
        let xs = lyap_schur(&a, &q).unwrap();
        assert!(rel_err(&xs, &xk) < 1e-12, "{:e}", rel_err(&xs, &xk));
        assert!(lyap_residual(&a, &xk, &q) < 1e-14);
        assert!(lyap_residual(&a, &xs, &q) < 1e-14);
    }

    #[test]
    fn larger_system_uses_bartels_stewart() {
        // n = 40 > KRON_FALLBACK_N: a chain of unstable-ish integrators, every other state actuated.
        let n = 40;
        let a = DMatrix::from_fn(n, n, |i, j| match j as isize - i as isize {
            0 => 0.05 * ((i % 5) as f64 - 2.0),
            1 => 1.0,
            -1 => -0.3,
            _ => 0.0,
        });
        let m = n / 2;
        let b = DMatrix::from_fn(n, m, |i, j| if i == 2 * j + 1 { 1.0 } else { 0.0 });
        let s =
            solve_care(&a, &b, &DMatrix::identity(n, n), &DMatrix::identity(m, m)).expect("solves");
        assert!(s.residual < 1e-12, "residual {:e}", s.residual);
        assert_eq!(s.closed_loop_eigs.len(), n);
    }

    #[test]
    fn checks_reject_bogus_solutions() {
        // The anti-stabilising root r(a − √(a² + b²q/r))/b² satisfies the scalar CARE exactly,
        // but A − BK = +√(a² + b²q/r): rejected as not Hurwitz.
        let (a, b, q, r) = (0.7, 1.3, 2.0, 0.8);
        let pr = Problem::new(&m1(a), &m1(b), &m1(q), &m1(r)).unwrap();
        let anti = m1(r * (a - (a * a + b * b * q / r).sqrt()) / (b * b));
        let (_, res) = pr.residual(&anti);
        assert!(res < 1e-15, "anti-stabilising root residual {res:e}");
        match pr.finish(anti, res, 0) {
            Err(LinearError::NotHurwitz { max_real }) => {
                assert!((max_real - (a * a + b * b * q / r).sqrt()).abs() < 1e-12)
            }
            other => panic!("expected NotHurwitz, got {other:?}"),
        }
        // A P off by 1e-6 relative has a residual above the tolerance: an error, not a P.
        let s = solve_care(&m1(a), &m1(b), &m1(q), &m1(r)).unwrap();
        let off = &s.p * (1.0 + 1e-6);
        let (_, res) = pr.residual(&off);
        assert!(matches!(
            pr.finish(off, res, 0),
            Err(LinearError::Residual { residual, .. }) if residual > CARE_RESIDUAL_TOL
        ));
    }

    #[test]
    fn bad_inputs_are_reported() {
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let q = DMatrix::identity(2, 2);
        let r = m1(1.0);
        assert!(matches!(
            solve_care(&a, &b, &q, &m1(-1.0)),
            Err(LinearError::NotPositiveDefinite("R"))
        ));
        assert!(matches!(
            solve_care(&a, &b, &DMatrix::identity(3, 3), &r),
            Err(LinearError::Dimension(_))
        ));
        assert!(matches!(
            solve_care(&a, &b, &q, &DMatrix::identity(2, 2)),
            Err(LinearError::Dimension(_))
        ));
        let mut an = a.clone();
        an[(0, 1)] = f64::NAN;
        assert!(matches!(
            solve_care(&an, &b, &q, &r),
            Err(LinearError::NonFinite("A"))
        ));
        let qa = DMatrix::from_row_slice(2, 2, &[1.0, 0.5, 0.0, 1.0]);
        assert!(matches!(
            solve_care(&a, &b, &qa, &r),
            Err(LinearError::NotSymmetric("Q"))
        ));
        let qn = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, -0.1]);
        assert!(matches!(
            solve_care(&a, &b, &qn, &r),
            Err(LinearError::NotPositiveSemidefinite { name: "Q", .. })
        ));
        // Q = 0 on the double integrator: the poles at 0 are unobservable on the imaginary axis.
        assert!(matches!(
            solve_care(&a, &b, &DMatrix::zeros(2, 2), &r),
            Err(LinearError::NotStabilizable(_))
        ));
    }
}
