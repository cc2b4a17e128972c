//! Second-order leader–follower consensus with pinning (dissertation §4.2.2, eq. 4.6–4.9).
//!
//! Local neighbourhood errors (eq. 4.6), per axis, NED:
//!   e_x,i = Σ_j a_ij (x_j − x_i − Δ_ji) + g_i (x0 − x_i + Δ_0i),   Δ_ji = Δ_0j − Δ_0i
//!   e_v,i = Σ_j a_ij (v_j − v_i)        + g_i (v0 − v_i)
//! Control (eq. 4.9): u_i = f_i + d̂_i − k_x e_x,i − k_v e_v,i with f_i = g e3, so the
//! closed loop is v̇_i = k_x e_x,i + k_v e_v,i + (d_i − d̂_i). Stability: H* of eq. 4.10 must be
//! Hurwitz, i.e. every eigenvalue μ of L + G gives roots of s² + k_v μ s + k_x μ in the open
//! left half-plane (see [`hstar_eigenvalues`]).

use skein_core::math::{Vec3, GRAVITY};
use skein_core::msg::{LeaderMsg, ShareMsg, StateMsg};
use skein_core::scenario::Scenario;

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

pub use skein_core::topology::hstar_eigenvalues;

/// Per phase, who this agent hears and whether it is pinned: the graph file's view from one
/// node. The agent host uses it for its subscriptions whatever flight software it runs.
#[derive(Debug, Clone)]
pub struct Neighbourhood {
    /// Per phase: this agent's in-neighbours `(j, a_ij)`.
    nbrs: Vec<Vec<(usize, f64)>>,
    /// Per phase: pinning gain g_i.
    pin: Vec<f64>,
}

impl Neighbourhood {
    pub fn new(scn: &Scenario, index: usize) -> Self {
        Self {
            nbrs: scn
                .phase_topologies
                .iter()
                .map(|t| t.in_nbrs[index].clone())
                .collect(),
            pin: scn.phase_topologies.iter().map(|t| t.pin[index]).collect(),
        }
    }

    /// In-neighbours for `phase`.
    pub fn in_neighbours(&self, phase: usize) -> &[(usize, f64)] {
        &self.nbrs[phase.min(self.nbrs.len() - 1)]
    }

    /// Every agent this one may hear in any phase (its subscriptions).
    pub fn all_in_neighbours(&self) -> Vec<usize> {
        let mut v: Vec<usize> = self.nbrs.iter().flatten().map(|&(j, _)| j).collect();
        v.sort_unstable();
        v.dedup();
        v
    }

    /// Pinning gain g_i in `phase`.
    pub fn pin(&self, phase: usize) -> f64 {
        self.pin[phase.min(self.pin.len() - 1)]
    }

    pub fn pinned(&self, phase: usize) -> bool {
        self.pin(phase) > 0.0
    }

    /// True if pinned in any phase.
    pub fn ever_pinned(&self) -> bool {
        self.pin.iter().any(|&g| g > 0.0)
    }
}

/// What consensus guidance asks of the attitude loop this tick.
#[derive(Debug, Clone, Copy)]
pub struct GuidanceOut {
    /// Thrust-acceleration input u_i (eq. 4.9, NED, m/s²): g e3 + d̂ − a.
    pub u: Vec3,
    /// Commanded acceleration a (saturated, with avoidance), m/s².
    pub acc: Vec3,
    pub e_x: Vec3,
    pub e_v: Vec3,
    /// ESO total-disturbance estimate d̂ (zero without the ESO), m/s².
    pub d_hat: Vec3,
    /// The leader estimate was dead-reckoned this tick.
    pub leader_extrapolated: bool,
}

/// Consensus guidance for one agent: eq. 4.6 on the in-neighbours heard this tick, the
/// horizontal saturation of Remark 4.2.4, the ESO (eq. 4.11–4.14), eq. 4.9 with an
/// acceleration limit, and collision avoidance from the on-board proximity sensor.
pub struct ConsensusGuidance {
    pub index: usize,
    gains: ConsensusGains,
    pub nbhd: Neighbourhood,
    /// Per phase: all agents' offsets Δ_0j, NED.
    offsets: Vec<Vec<Vec3>>,
    last_leader: Option<LeaderMsg>,
    eso: Option<crate::estimation::eso::Eso>,
    /// ‖e_x‖ limit (Remark 4.2.4).
    e_x_max: Option<f64>,
    avoid_radius: f64,
    k_avoid: f64,
    /// The relay node (an airship passing the leader on), if any, and its last share: a
    /// relay's share is its slot by its leader estimate, dead-reckoned here while it is
    /// silent, so a follower keeps formation on its last leader estimate.
    relay: Option<usize>,
    last_relay: Option<ShareMsg>,
    dt: f64,
    /// The acceleration command's low-pass: gain per tick (0: off) and state.
    acc_alpha: f64,
    acc_filtered: Option<Vec3>,
}

impl ConsensusGuidance {
    pub fn new(scn: &Scenario, index: usize) -> Self {
        let c = &scn.raw.control;
        Self {
            index,
            gains: ConsensusGains {
                k_x: c.k_x,
                k_v: c.k_v,
                a_max: c.a_max,
            },
            nbhd: Neighbourhood::new(scn, index),
            offsets: (0..scn.phases.len()).map(|k| scn.offsets_ned(k)).collect(),
            last_leader: None,
            eso: c.eso.then(|| {
                crate::estimation::eso::Eso::new(c.eso_bandwidth, scn.raw.time.control_dt)
            }),
            e_x_max: c.e_x_max,
            avoid_radius: c.avoid_radius,
            k_avoid: c.k_avoid,
            relay: scn
                .raw
                .airship
                .as_ref()
                .filter(|a| a.mission.relay_leader)
                .and_then(|_| {
                    (0..scn.n_agents())
                        .find(|&i| scn.kinds[i] == skein_core::scenario::VehicleKind::Airship)
                }),
            last_relay: None,
            acc_alpha: if c.acc_filter_tau > 0.0 {
                1.0 - (-scn.raw.time.control_dt / c.acc_filter_tau).exp()
            } else {
                0.0
            },
            acc_filtered: None,
            dt: scn.raw.time.control_dt,
        }
    }

    /// One tick. `shares` holds the share(k−1) of in-neighbours that contributed (any order);
    /// `leader` is leader(k) when heard; `applied` is the specific force the vehicle's thrust
    /// produced over the last tick, g e3 − u (the ESO's known input), m/s².
    pub fn update(
        &mut self,
        st: &StateMsg,
        shares: &[ShareMsg],
        leader: Option<&LeaderMsg>,
        applied: &Vec3,
    ) -> GuidanceOut {
        let phase = st.phase as usize;
        let s = &st.sensed;
        let pos = Vec3::from(s.pos);
        let vel = Vec3::from(s.vel);
        let offs = &self.offsets[phase.min(self.offsets.len() - 1)];
        let mut nb = [Neighbour {
            a: 0.0,
            pos: Vec3::zeros(),
            vel: Vec3::zeros(),
            offset: Vec3::zeros(),
        }; 32];
        let mut count = 0;
        let mut extra = Vec::new();
        for &(j, a) in self.nbhd.in_neighbours(phase) {
            let heard = shares.iter().find(|m| m.agent as usize == j).copied();
            let sh = if self.relay == Some(j) {
                if heard.is_some() {
                    self.last_relay = heard;
                }
                // Dead-reckoned from the share's tick to this one's.
                self.last_relay.map(|mut r| {
                    let dt = (st.tick as f64 - r.tick as f64 - 1.0).max(0.0) * self.dt;
                    for k in 0..3 {
                        r.pos[k] += r.vel[k] * dt;
                    }
                    r
                })
            } else {
                heard
            };
            if let Some(sh) = sh {
                let n = Neighbour {
                    a,
                    pos: Vec3::from(sh.pos),
                    vel: Vec3::from(sh.vel),
                    offset: offs[j],
                };
                if count < nb.len() {
                    nb[count] = n;
                    count += 1;
                } else {
                    extra.push(n);
                }
            }
        }
        let g = self.nbhd.pin(phase);
        let mut extrapolated = false;
        let lref = if g > 0.0 {
            if let Some(l) = leader {
                self.last_leader = Some(*l);
            } else {
                extrapolated = true;
            }
            self.last_leader.map(|l| {
                let dt = st.t - l.t;
                LeaderRef {
                    g,
                    pos: Vec3::from(l.pos) + Vec3::from(l.vel) * dt,
                    vel: Vec3::from(l.vel),
                }
            })
        } else {
            None
        };
        let (mut ex, mut ev) =
            neighbourhood_errors(&pos, &vel, &offs[self.index], &nb[..count], lref.as_ref());
        if !extra.is_empty() {
            let (x2, v2) = neighbourhood_errors(&pos, &vel, &offs[self.index], &extra, None);
            ex += x2;
            ev += v2;
        }
        // Remark 4.2.4, on the horizontal part only: transitions are horizontal, and an altitude
        // error must stay free to grow against a vertical disturbance (rotor lift in wind)
        // larger than k_x·e_x_max, or the formation would climb away without the ESO.
        if let Some(m) = self.e_x_max {
            let n = (ex.x * ex.x + ex.y * ex.y).sqrt();
            if n > m {
                ex.x *= m / n;
                ex.y *= m / n;
            }
        }
        let d_hat = match &mut self.eso {
            Some(eso) => eso.update(&pos, &vel, applied),
            None => Vec3::zeros(),
        };
        // Collision avoidance on top of eq. 4.9, from what the proximity sensor sees (out to
        // 2R): inside the safety radius R the consensus command may not drive toward another
        // vehicle (that component is removed) and a barrier push k_avoid (R/r − 1) (k_avoid at
        // r = R/2, capped at 3 k_avoid) drives away from it.
        let (mut u, mut acc) = control(&ex, &ev, &d_hat, &self.gains);
        // The command to the attitude loop, low-passed (`control.acc_filter_tau`): the
        // consensus sums pass every neighbour's zero-mean noise straight into it, and its
        // jitter, turned into rotor speeds through ω = √(f/k_F) and the motor lag, loses
        // thrust on average (Jensen: E[√f] < √E[f]) — a steady sag, not noise.
        if self.acc_alpha > 0.0 {
            let f = self.acc_filtered.get_or_insert(acc);
            *f += (acc - *f) * self.acc_alpha;
            acc = *f;
            u = Vec3::new(0.0, 0.0, GRAVITY) + d_hat - acc;
        }
        if self.avoid_radius > 0.0 {
            let mut push = Vec3::zeros();
            // Closing speed is damped too, at 2√(k_avoid/R): the barrier alone lets a fast
            // approach coast inside it.
            let c_damp = 2.0 * (self.k_avoid / self.avoid_radius).sqrt();
            let mut normals = [Vec3::zeros(); skein_core::msg::MAX_NEARBY];
            let mut nn = 0;
            for (rel, rel_vel) in st.nearby.iter() {
                let d = -Vec3::from(*rel);
                let r = d.norm();
                if r <= 1e-6 {
                    continue;
                }
                let n = d / r;
                // Closing-speed damping reaches out to 2R (the sensor's range), fading in from
                // there: a vehicle closing at several m/s needs more than R to stop.
                let closing = Vec3::from(*rel_vel).dot(&n);
                if closing > 0.0 && r < 2.0 * self.avoid_radius {
                    let w = (2.0 - r / self.avoid_radius).min(1.0);
                    push += n * (c_damp * closing * w);
                }
                if r < self.avoid_radius {
                    normals[nn] = n;
                    nn += 1;
                    let mag =
                        (self.k_avoid * (self.avoid_radius / r - 1.0)).min(3.0 * self.k_avoid);
                    push += n * mag;
                }
            }
            // Remove the components toward every close vehicle; a second pass catches what
            // one projection re-adds toward another.
            for _ in 0..2 {
                for n in &normals[..nn] {
                    let toward = acc.dot(n);
                    if toward < 0.0 {
                        acc -= n * toward;
                    }
                }
            }
            acc += push;
            u = Vec3::new(0.0, 0.0, skein_core::math::GRAVITY) + d_hat - acc;
        }
        GuidanceOut {
            u,
            acc,
            e_x: ex,
            e_v: ev,
            d_hat,
            leader_extrapolated: extrapolated,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DMatrix;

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
