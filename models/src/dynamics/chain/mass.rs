//! The mass matrix `A(q)` of `A u̇ = d`: its assembly (the right-hand side `d` comes out of the
//! same pass over the links, which both need), the profile Cholesky by 3×3 blocks that every
//! step factors it with, the profile LU of the Newton Jacobian, and the generalised momentum.

use nalgebra::{DMatrix, DVector};
use skein_core::math::{e3, hat, Mat3, Vec3};

use super::{Base, CableSystem, ChainError, EndInput, Workspace};

impl CableSystem {
    /// Assembles `A` (and `d` when `with_rhs`) of `A u̇ = d` at state `s` (eq. 2.4, 2.19–2.20,
    /// 2.25–2.29, 2.31–2.36).
    pub fn assemble(&self, s: &DVector<f64>, u: &[EndInput], ws: &mut Workspace, with_rhs: bool) {
        self.assemble_parts(s, u, ws, true, with_rhs);
    }

    /// `A` when `with_matrix`, `d` when `with_rhs`.
    pub(super) fn assemble_parts(
        &self,
        s: &DVector<f64>,
        u: &[EndInput],
        ws: &mut Workspace,
        with_matrix: bool,
        with_rhs: bool,
    ) {
        let a = &mut ws.a;
        let d = &mut ws.d;
        d.as_mut_slice().fill(0.0);
        let ge3 = e3() * self.gravity;
        let r = self.base_r(s);
        let w = self.base_w(s);
        let rigid = matches!(self.base, Base::Rigid { .. });
        let tb = 3 * self.n_links; // base translational row

        // No fill of the whole matrix: every entry the factor overwrites is written below (the
        // links' diagonal blocks in full, the base block after zeroing it, since it is summed
        // into); the blocks between cables are never written by anyone and stay zero from
        // [`Self::workspace`]. The fill was a fifth of this function.
        if with_matrix {
            for c in tb..self.dim {
                a.as_mut_slice()[c * self.dim + tb..(c + 1) * self.dim].fill(0.0);
            }
        }
        let rb = tb + 3; // base rotational row
        for gi in 0..self.n_links {
            let q = self.link_q(s, gi);
            let om = self.link_w(s, gi);
            ws.acc[gi] = om.cross(&om.cross(&q));
        }
        let mut d_t = Vec3::zeros();
        let mut d_r = Vec3::zeros();
        for (c, spec) in self.cables.iter().enumerate() {
            let n = spec.links;
            let off = self.link_off[c];
            let l = spec.link_length;
            let mc = self.cable_mass[c];
            let m0 = &self.m0[c];
            let mm = &self.mm[c];
            let f_end = self.end_force(s, c, &u[c]);
            let ra = spec.attach;
            let rra = r * hat(&ra);
            let cent = if rigid {
                r * w.cross(&w.cross(&ra))
            } else {
                Vec3::zeros()
            };
            let mut sum_m0a = Vec3::zeros();
            for j in 0..n {
                let gj = off + j;
                let qj = self.link_q(s, gj);
                let qh = hat(&qj);
                let row = 3 * gj;
                if with_matrix {
                    // Diagonal block, regularised along q_j so that q_j · ω̇_j = 0 (eq. 2.4).
                    for rr in 0..3 {
                        for cc in 0..3 {
                            a[(row + rr, row + cc)] = if rr == cc { mm[j * n + j] } else { 0.0 };
                        }
                    }
                    for i in 0..j {
                        let gi = off + i;
                        let qi = self.link_q(s, gi);
                        // −M_ji q̂_j q̂_i = −M_ji (q_i q_jᵀ − (q_j·q_i) I)
                        let blk =
                            (qi * qj.transpose() - Mat3::identity() * qj.dot(&qi)) * -mm[j * n + i];
                        let col = 3 * gi;
                        for rr in 0..3 {
                            for cc in 0..3 {
                                a[(row + rr, col + cc)] = blk[(rr, cc)];
                                a[(col + cc, row + rr)] = blk[(rr, cc)];
                            }
                        }
                    }
                    if self.nb >= 3 {
                        let blk = qh * m0[j];
                        for rr in 0..3 {
                            for cc in 0..3 {
                                a[(row + rr, tb + cc)] = blk[(rr, cc)];
                                a[(tb + cc, row + rr)] = blk[(rr, cc)];
                            }
                        }
                    }
                    if rigid {
                        let blk = qh * rra * -m0[j];
                        for rr in 0..3 {
                            for cc in 0..3 {
                                a[(row + rr, rb + cc)] = blk[(rr, cc)];
                                a[(rb + cc, row + rr)] = blk[(rr, cc)];
                            }
                        }
                    }
                }
                if with_rhs {
                    let mut sum = Vec3::zeros();
                    for i in 0..n {
                        if i != j {
                            sum += ws.acc[off + i] * mm[j * n + i];
                        }
                    }
                    let rhs = qj.cross(&(ge3 * m0[j] + f_end * l - cent * m0[j] - sum))
                        + self.damping_torque(s, c, j);
                    d[row] = rhs.x;
                    d[row + 1] = rhs.y;
                    d[row + 2] = rhs.z;
                    sum_m0a += ws.acc[gj] * m0[j];
                }
            }
            if with_matrix && rigid {
                let blk = rra * -mc;
                for rr in 0..3 {
                    for cc in 0..3 {
                        a[(tb + rr, rb + cc)] += blk[(rr, cc)];
                        a[(rb + cc, tb + rr)] += blk[(rr, cc)];
                    }
                }
            }
            if with_rhs {
                let fc = ge3 * mc + f_end - cent * mc - sum_m0a;
                d_t += fc;
                if rigid {
                    d_r += ra.cross(&(r.transpose() * fc));
                }
            }
        }
        if self.nb >= 3 {
            if with_matrix {
                for k in 0..3 {
                    a[(tb + k, tb + k)] = self.m00;
                }
            }
            if with_rhs {
                d_t += ge3 * (self.m00 - self.cable_mass.iter().sum::<f64>());
                for k in 0..3 {
                    d[tb + k] = d_t[k];
                }
            }
        }
        if rigid {
            if with_matrix {
                for rr in 0..3 {
                    for cc in 0..3 {
                        a[(rb + rr, rb + cc)] = self.a_rot[(rr, cc)];
                    }
                }
            }
            if with_rhs {
                d_r -= w.cross(&(self.j_p * w));
                for k in 0..3 {
                    d[rb + k] = d_r[k];
                }
            }
        }
    }

    /// In-place profile Cholesky `A = L Lᵀ`, by 3×3 blocks (every link, the base's translation
    /// and its rotation are three rows). `A` is symmetric, so its column `i` in nalgebra's
    /// column-major storage is also its row `i`; row `i` of `L` overwrites it (entries
    /// `env[i]..=i`), and the diagonal holds `1/L_ii`. The blocks' products are unrolled
    /// fixed-size arithmetic, and the cables' blocks are computed side by side, cable after
    /// cable, so that their independent chains overlap in the pipeline. Only [`Self::solve`]
    /// reads the factor.
    pub fn factor(&self, a: &mut DMatrix<f64>) -> Result<(), ChainError> {
        let n = self.dim;
        let d = a.as_mut_slice();
        let longest = self.cables.iter().map(|c| c.links).max().unwrap_or(0);
        for r in 0..longest {
            for k in 0..=r {
                for (c, spec) in self.cables.iter().enumerate() {
                    if r >= spec.links {
                        continue;
                    }
                    let o = self.link_off[c];
                    block_entry(d, n, o + r, o + k, o)?;
                }
            }
        }
        // The base's blocks couple to every cable: their columns interleave the same way.
        let nl = self.n_links;
        for bi in nl..self.dim / 3 {
            for r in 0..longest {
                for (c, spec) in self.cables.iter().enumerate() {
                    if r < spec.links {
                        let o = self.link_off[c];
                        block_entry(d, n, bi, o + r, o)?;
                    }
                }
            }
            for kb in nl..=bi {
                block_entry(d, n, bi, kb, 0)?;
            }
        }
        Ok(())
    }

    /// Solves `L Lᵀ x = b` in place with the factor from [`Self::factor`].
    pub fn solve(&self, l: &DMatrix<f64>, b: &mut DVector<f64>) {
        let n = self.dim;
        let l = l.as_slice();
        let b = b.as_mut_slice();
        for &i in &self.order {
            let ei = self.env[i];
            let row = &l[i * n..i * n + n];
            let (lo, hi) = b.split_at_mut(i);
            hi[0] = (hi[0] - dot(&row[ei..i], &lo[ei..i])) * row[i];
        }
        for &i in self.order.iter().rev() {
            let ei = self.env[i];
            let row = &l[i * n..i * n + n];
            let (lo, hi) = b.split_at_mut(i);
            hi[0] *= row[i];
            let x = hi[0];
            for (bk, lk) in lo[ei..].iter_mut().zip(&row[ei..i]) {
                *bk -= lk * x;
            }
        }
    }

    /// In-place profile LU without pivoting (`A = L U`, unit `L` below the diagonal) for the
    /// non-symmetric Newton Jacobian, which shares `A`'s block-arrow pattern.
    pub fn lu_factor(&self, a: &mut DMatrix<f64>) -> Result<(), ChainError> {
        let n = self.dim;
        for k in 0..n {
            for j in k..n {
                if self.env[j] > k {
                    continue;
                }
                let mut sum = a[(k, j)];
                for p in self.env[k].max(self.env[j])..k {
                    sum -= a[(k, p)] * a[(p, j)];
                }
                a[(k, j)] = sum;
            }
            let piv = a[(k, k)];
            if piv.abs() < 1e-300 || !piv.is_finite() {
                return Err(ChainError::NotPositiveDefinite(k));
            }
            for i in k + 1..n {
                if self.env[i] > k {
                    continue;
                }
                let mut sum = a[(i, k)];
                for p in self.env[i].max(self.env[k])..k {
                    sum -= a[(i, p)] * a[(p, k)];
                }
                a[(i, k)] = sum / piv;
            }
        }
        Ok(())
    }

    /// Solves with the factor from [`Self::lu_factor`], in place.
    pub fn lu_solve(&self, lu: &DMatrix<f64>, b: &mut DVector<f64>) {
        let n = self.dim;
        for i in 0..n {
            let mut sum = b[i];
            for p in self.env[i]..i {
                sum -= lu[(i, p)] * b[p];
            }
            b[i] = sum;
        }
        for i in (0..n).rev() {
            let mut sum = b[i];
            for j in i + 1..n {
                if self.env[j] <= i {
                    sum -= lu[(i, j)] * b[j];
                }
            }
            b[i] = sum / lu[(i, i)];
        }
    }

    /// Generalised momentum `p = A u` at the state (continuous Legendre transform, eq. 2.22–2.23).
    pub fn momentum_of(&self, s: &DVector<f64>, ws: &mut Workspace, p: &mut DVector<f64>) {
        let dummy = vec![EndInput::default(); self.cables.len()];
        self.assemble(s, &dummy, ws, false);
        let uvec = self.velocity_vector(s);
        ws.a.mul_to(&uvec, p);
    }
}

/// The 3×3 block (row block `bi`, column block `kb`) of the row-stored factor.
#[inline(always)]
fn load_block(d: &[f64], n: usize, bi: usize, kb: usize) -> Mat3 {
    let (r0, c0) = (3 * bi, 3 * kb);
    let at = |r: usize, c: usize| d[(r0 + r) * n + c0 + c];
    Mat3::new(
        at(0, 0),
        at(0, 1),
        at(0, 2),
        at(1, 0),
        at(1, 1),
        at(1, 2),
        at(2, 0),
        at(2, 1),
        at(2, 2),
    )
}

#[inline(always)]
fn store_block(d: &mut [f64], n: usize, bi: usize, kb: usize, m: &Mat3) {
    let (r0, c0) = (3 * bi, 3 * kb);
    for r in 0..3 {
        for c in 0..3 {
            d[(r0 + r) * n + c0 + c] = m[(r, c)];
        }
    }
}

/// Block `L_{bi,kb}` of the factor, from the blocks left of it from block column `kb0` on
/// (`kb == bi`: the diagonal block, its own 3×3 Cholesky with `1/L_ii` on its diagonal).
#[inline(always)]
fn block_entry(
    d: &mut [f64],
    n: usize,
    bi: usize,
    kb: usize,
    kb0: usize,
) -> Result<(), ChainError> {
    let mut s = load_block(d, n, bi, kb);
    for jb in kb0..kb {
        s -= load_block(d, n, bi, jb) * load_block(d, n, kb, jb).transpose();
    }
    if kb < bi {
        // X L_kkᵀ = S, row by row (forward substitution with L_kk's inverse diagonal).
        let l = load_block(d, n, kb, kb);
        let mut x = Mat3::zeros();
        for r in 0..3 {
            let x0 = s[(r, 0)] * l[(0, 0)];
            let x1 = (s[(r, 1)] - l[(1, 0)] * x0) * l[(1, 1)];
            let x2 = (s[(r, 2)] - l[(2, 0)] * x0 - l[(2, 1)] * x1) * l[(2, 2)];
            x[(r, 0)] = x0;
            x[(r, 1)] = x1;
            x[(r, 2)] = x2;
        }
        store_block(d, n, bi, kb, &x);
    } else {
        let bad = |k: usize| ChainError::NotPositiveDefinite(3 * bi + k);
        let p0 = s[(0, 0)];
        if p0 <= 0.0 || !p0.is_finite() {
            return Err(bad(0));
        }
        let i00 = 1.0 / p0.sqrt();
        let l10 = s[(1, 0)] * i00;
        let l20 = s[(2, 0)] * i00;
        let p1 = s[(1, 1)] - l10 * l10;
        if p1 <= 0.0 || !p1.is_finite() {
            return Err(bad(1));
        }
        let i11 = 1.0 / p1.sqrt();
        let l21 = (s[(2, 1)] - l20 * l10) * i11;
        let p2 = s[(2, 2)] - l20 * l20 - l21 * l21;
        if p2 <= 0.0 || !p2.is_finite() {
            return Err(bad(2));
        }
        let i22 = 1.0 / p2.sqrt();
        let r0 = 3 * bi;
        d[r0 * n + r0] = i00;
        d[(r0 + 1) * n + r0] = l10;
        d[(r0 + 1) * n + r0 + 1] = i11;
        d[(r0 + 2) * n + r0] = l20;
        d[(r0 + 2) * n + r0 + 1] = l21;
        d[(r0 + 2) * n + r0 + 2] = i22;
    }
    Ok(())
}

/// Inner product with four partial sums (one sum's dependent chain bounds a short dot).
#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        acc[0] += x[0] * y[0];
        acc[1] += x[1] * y[1];
        acc[2] += x[2] * y[2];
        acc[3] += x[3] * y[3];
    }
    let mut s = (acc[0] + acc[2]) + (acc[1] + acc[3]);
    for (x, y) in ra.iter().zip(rb) {
        s += x * y;
    }
    s
}
