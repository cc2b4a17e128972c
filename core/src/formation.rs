//! Formation shapes: desired offsets Δ_0i of each agent from the virtual leader (eq. 4.6),
//! in the leader's heading frame (x forward, y right, metres), for 8 agents as in Fig. 4.12–4.13.
//!
//! The layouts match the shipped topology files: every edge of `square`, `circle` and
//! `triangle` joins agents that are neighbours in the shape. Other agent counts fall back to
//! generic shapes. Offsets scale with the nominal spacing (designed at 2 m).

use crate::math::Vec3;

/// Known shape names.
pub const SHAPES: &[&str] = &["line", "square", "circle", "triangle"];

const S3: f64 = 1.732_050_807_568_877_2;

/// uav1 sits at the leader; the rest abreast to the right.
fn line8(k: usize) -> [f64; 2] {
    [0.0, 2.0 * k as f64]
}

/// Corners and edge midpoints of a 4 m square, clockwise from the front midpoint (uav1).
const SQUARE8: [[f64; 2]; 8] = [
    [0.0, 0.0],
    [0.0, 2.0],
    [-2.0, 2.0],
    [-4.0, 2.0],
    [-4.0, 0.0],
    [-4.0, -2.0],
    [-2.0, -2.0],
    [0.0, -2.0],
];

/// Rows 1-2-3-2 on a 2 m triangular lattice, apex (uav1) forward, hub uav5.
const TRIANGLE8: [[f64; 2]; 8] = [
    [0.0, 0.0],
    [-S3, -1.0],
    [-S3, 1.0],
    [-2.0 * S3, -2.0],
    [-2.0 * S3, 0.0],
    [-2.0 * S3, 2.0],
    [-3.0 * S3, -1.0],
    [-3.0 * S3, 1.0],
];

/// Offsets of `n` agents for `shape`, leader-heading frame, at nominal `spacing`.
pub fn offsets(shape: &str, n: usize, spacing: f64) -> Vec<Vec3> {
    let s = spacing / 2.0;
    let pts: Vec<[f64; 2]> = match (shape, n) {
        ("square", 8) => SQUARE8.to_vec(),
        ("triangle", 8) => TRIANGLE8.to_vec(),
        ("circle", _) | ("square", _) | ("triangle", _) => {
            // Regular polygon with 2 m chords, uav1 at the front.
            let r = if n > 1 {
                1.0 / (std::f64::consts::PI / n as f64).sin()
            } else {
                0.0
            };
            (0..n)
                .map(|k| {
                    let a = 2.0 * std::f64::consts::PI * k as f64 / n as f64;
                    [r * a.cos() - r, r * a.sin()]
                })
                .collect()
        }
        _ => (0..n).map(line8).collect(),
    };
    pts.iter()
        .map(|p| Vec3::new(p[0] * s, p[1] * s, 0.0))
        .collect()
}

/// Slot for each agent in `next` minimising Σ‖next[slot] − prev[agent]‖², with agent 0 kept
/// in slot 0 (the pinned front). Exhaustive for up to 9 agents (8! permutations), identity
/// beyond that.
pub fn assign(prev: &[Vec3], next: &[Vec3]) -> Vec<usize> {
    let n = prev.len();
    let identity: Vec<usize> = (0..n).collect();
    if !(2..=9).contains(&n) || next.len() != n {
        return identity;
    }
    let cost = |p: &[usize]| -> f64 { (0..n).map(|i| (next[p[i]] - prev[i]).norm_squared()).sum() };
    let mut rest: Vec<usize> = (1..n).collect();
    let mut best = identity.clone();
    let mut best_cost = cost(&identity);
    // Heap's algorithm over slots 1..n for agents 1..n.
    let m = rest.len();
    let mut c = vec![0usize; m];
    let mut i = 0;
    while i < m {
        if c[i] < i {
            if i % 2 == 0 {
                rest.swap(0, i);
            } else {
                rest.swap(c[i], i);
            }
            let mut p = vec![0];
            p.extend_from_slice(&rest);
            let v = cost(&p);
            if v < best_cost - 1e-12 {
                best_cost = v;
                best = p;
            }
            c[i] += 1;
            i = 0;
        } else {
            c[i] = 0;
            i += 1;
        }
    }
    best
}

/// Rotate a heading-frame offset to NED by the leader yaw.
pub fn to_ned(off: &Vec3, yaw: f64) -> Vec3 {
    let (s, c) = yaw.sin_cos();
    Vec3::new(c * off.x - s * off.y, s * off.x + c * off.y, off.z)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn assignment_keeps_the_front_and_never_costs_more() {
        let line = offsets("line", 8, 2.0);
        for shape in ["square", "circle", "triangle"] {
            let next = offsets(shape, 8, 2.0);
            let s = assign(&line, &next);
            assert_eq!(s[0], 0);
            let mut sorted = s.clone();
            sorted.sort_unstable();
            assert_eq!(sorted, (0..8).collect::<Vec<_>>(), "a permutation");
            let cost = |p: &[usize]| {
                (0..8)
                    .map(|i| (next[p[i]] - line[i]).norm_squared())
                    .sum::<f64>()
            };
            let id: Vec<usize> = (0..8).collect();
            assert!(cost(&s) <= cost(&id) + 1e-12);
        }
    }

    #[test]
    fn closest_pair_is_spacing() {
        for shape in SHAPES {
            let o = offsets(shape, 8, 2.0);
            let mut dmin = f64::INFINITY;
            for i in 0..8 {
                for j in i + 1..8 {
                    dmin = dmin.min((o[i] - o[j]).norm());
                }
            }
            assert!((dmin - 2.0).abs() < 1e-9, "{shape}: {dmin}");
            assert_eq!(o[0], Vec3::zeros(), "{shape}: uav1 at the leader");
        }
    }
}
