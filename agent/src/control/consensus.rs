//! Second-order leader–follower consensus with pinning (dissertation §4.2.2, eq. 4.6–4.9).
//!
//! Local neighbourhood errors (eq. 4.6), per axis, NED:
//!   e_x,i = Σ_j a_ij (x_j − x_i − Δ_ji) + g_i (x0 − x_i + Δ_0i),   Δ_ji = Δ_0j − Δ_0i
//!   e_v,i = Σ_j a_ij (v_j − v_i)        + g_i (v0 − v_i)
//! Control (eq. 4.9): u_i = f_i + d̂_i − k_x e_x,i − k_v e_v,i with f_i = g e3, so the
//! closed loop is v̇_i = k_x e_x,i + k_v e_v,i + (d_i − d̂_i). Stability: H* of eq. 4.10 must be
//! Hurwitz, i.e. every eigenvalue μ of L + G gives roots of s² + k_v μ s + k_x μ in the open
//! left half-plane (see [`hstar_eigenvalues`]).

use nalgebra::DMatrix;
use skein_core::math::{Vec3, GRAVITY};

/// One in-neighbour's contribution.
#[derive(Debug, Clone, Copy)]
pub struct Neighbour {
    /// Edge weight a_ij.
    pub a: f64,
    pub pos: Vec3,
    pub vel: Vec3,
    /// Its formation offset Δ_0j, NED.
    pub offset: Vec3,
}

/// Leader as heard by a pinned agent.
#[derive(Debug, Clone, Copy)]
pub struct LeaderRef {
    /// Pinning gain g_i.
    pub g: f64,
    pub pos: Vec3,
    pub vel: Vec3,
}

/// Eq. 4.6 for agent i: `(e_x, e_v)`.
pub fn neighbourhood_errors(
    pos: &Vec3,
    vel: &Vec3,
    offset: &Vec3,
    nbrs: &[Neighbour],
    leader: Option<&LeaderRef>,
) -> (Vec3, Vec3) {
    let mut ex = Vec3::zeros();
    let mut ev = Vec3::zeros();
    for n in nbrs {
        let d_ji = n.offset - offset;
        ex += n.a * (n.pos - pos - d_ji);
        ev += n.a * (n.vel - vel);
    }
    if let Some(l) = leader {
        ex += l.g * (l.pos - pos + offset);
        ev += l.g * (l.vel - vel);
    }
    (ex, ev)
}

/// Gains of the protocol.
#[derive(Debug, Clone, Copy)]
pub struct ConsensusGains {
    pub k_x: f64,
    pub k_v: f64,
    /// Limit on ‖k_x e_x + k_v e_v‖, m/s².
    pub a_max: f64,
}

/// Eq. 4.9: thrust-acceleration input u_i (NED, m/s²) and the commanded acceleration.
pub fn control(ex: &Vec3, ev: &Vec3, d_hat: &Vec3, g: &ConsensusGains) -> (Vec3, Vec3) {
    let mut acc = g.k_x * ex + g.k_v * ev;
    let n = acc.norm();
    if n > g.a_max {
        acc *= g.a_max / n;
    }
    let u = Vec3::new(0.0, 0.0, GRAVITY) + d_hat - acc;
    (u, acc)
}

/// Eigenvalues of H* (eq. 4.10) for L + G, as `(re, im)` pairs.
///
/// H* = [[0, I], [−k_x M, −k_v M]] with M = L + G is block-triangularised by M's eigenvectors,
/// so each eigenvalue μ of M gives the two roots of s² + k_v μ s + k_x μ = 0 (complex μ for
/// directed graphs). This is exact and avoids an iterative 2N×2N eigen-solve, which stalls on
/// the highly repeated spectra of graphs such as K8.
pub fn hstar_eigenvalues(lg: &DMatrix<f64>, k_x: f64, k_v: f64) -> Vec<(f64, f64)> {
    use nalgebra::Complex;
    let (re, im) = skein_core::topology::eigenvalues(lg);
    let mut ev = Vec::with_capacity(2 * re.len());
    for (r, i) in re.iter().zip(&im) {
        let mu = Complex::new(*r, *i);
        let b = mu * k_v;
        let c = mu * k_x;
        let disc = (b * b - c * 4.0).sqrt();
        for s in [(-b - disc) * 0.5, (-b + disc) * 0.5] {
            ev.push((s.re, s.im));
        }
    }
    ev.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    ev
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zero_error_in_formation() {
        let x0 = Vec3::new(1.0, 2.0, -10.0);
        let v0 = Vec3::new(2.0, 0.0, 0.0);
        let oi = Vec3::new(0.0, 2.0, 0.0);
        let oj = Vec3::new(-2.0, 0.0, 0.0);
        let n = [Neighbour {
            a: 1.0,
            pos: x0 + oj,
            vel: v0,
            offset: oj,
        }];
        let l = LeaderRef {
            g: 1.0,
            pos: x0,
            vel: v0,
        };
        let (ex, ev) = neighbourhood_errors(&(x0 + oi), &v0, &oi, &n, Some(&l));
        assert!(ex.norm() < 1e-12 && ev.norm() < 1e-12);
        // Displaced agent is pulled back.
        let (ex, _) = neighbourhood_errors(
            &(x0 + oi + Vec3::new(1.0, 0.0, 0.0)),
            &v0,
            &oi,
            &n,
            Some(&l),
        );
        assert_eq!(ex, Vec3::new(-2.0, 0.0, 0.0));
    }

    #[test]
    fn hstar_matches_the_full_matrix() {
        // Compare with the 2N×2N matrix on a small directed pinned graph: L+G below.
        let lg = DMatrix::from_row_slice(3, 3, &[2.0, -1.0, 0.0, 0.0, 1.0, -1.0, -1.0, 0.0, 1.0]);
        let (kx, kv) = (0.7, 1.3);
        let n = 3;
        let mut h = DMatrix::zeros(2 * n, 2 * n);
        for i in 0..n {
            h[(i, n + i)] = 1.0;
            for j in 0..n {
                h[(n + i, j)] = -kx * lg[(i, j)];
                h[(n + i, n + j)] = -kv * lg[(i, j)];
            }
        }
        let mut full: Vec<(f64, f64)> = h
            .complex_eigenvalues()
            .iter()
            .map(|c| (c.re, c.im))
            .collect();
        full.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
        let ours = hstar_eigenvalues(&lg, kx, kv);
        for (a, b) in full.iter().zip(&ours) {
            assert!(
                (a.0 - b.0).abs() < 1e-8 && (a.1 - b.1).abs() < 1e-8,
                "{full:?} vs {ours:?}"
            );
        }
    }

    #[test]
    fn hstar_matches_scalar_roots() {
        // For L + G = μ (1×1), H* eigenvalues are the roots of s² + k_v μ s + k_x μ.
        let mu = 0.5;
        let (kx, kv) = (1.0, 4.0);
        let ev = hstar_eigenvalues(&DMatrix::from_element(1, 1, mu), kx, kv);
        let disc = (kv * mu).powi(2) - 4.0 * kx * mu;
        let r1 = (-kv * mu - disc.sqrt()) / 2.0;
        let r2 = (-kv * mu + disc.sqrt()) / 2.0;
        assert!(
            disc > 0.0 && (ev[0].0 - r1).abs() < 1e-9 && (ev[1].0 - r2).abs() < 1e-9,
            "{ev:?}"
        );
    }
}
