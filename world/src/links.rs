//! The simulated radio links that neighbour shares travel through when they ride with the
//! world (`[network] shares = "world"`): per-edge loss probability and delay in ticks,
//! deterministic under the seed. Agent i at tick k receives from each in-neighbour j of the
//! current phase's graph the share j sent at tick k − 1 − delay_ij, unless that delivery is
//! lost. Losses are drawn by hashing (seed, k, i, j), so they do not depend on message order.

use skein_core::msg::ShareMsg;
use skein_core::scenario::Scenario;
use skein_core::topology::Topology;

pub struct Links {
    seed: u64,
    /// (loss, delay) for the edge j → i: `edge[i * n + j]`.
    edge: Vec<(f64, u32)>,
    n: usize,
    /// Ring of sent shares per agent: `sent[j * depth + (tick % depth)]`.
    sent: Vec<Option<ShareMsg>>,
    depth: usize,
    /// Deliveries dropped so far.
    pub lost: u64,
}

/// SplitMix64: a well-mixed hash of one word.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

impl Links {
    pub fn new(scn: &Scenario, seed: u64) -> Self {
        let n = scn.n_agents();
        let net = &scn.raw.network;
        let mut edge = vec![(net.loss, net.delay); n * n];
        for l in &net.links {
            if let (Some(j), Some(i)) =
                (scn.topology.index_of(&l.from), scn.topology.index_of(&l.to))
            {
                let e = &mut edge[i * n + j];
                *e = (l.loss.unwrap_or(e.0), l.delay.unwrap_or(e.1));
            }
        }
        let depth = edge.iter().map(|e| e.1 as usize).max().unwrap_or(0) + 1;
        Self {
            seed,
            edge,
            n,
            sent: vec![None; n * depth],
            depth,
            lost: 0,
        }
    }

    /// Record what agent `j` sent at its share's tick.
    pub fn offer(&mut self, j: usize, share: ShareMsg) {
        let slot = j * self.depth + (share.tick as usize % self.depth);
        self.sent[slot] = Some(share);
    }

    /// Shares agent `i` receives at tick `k` over `topo`'s in-edges, appended to `out`.
    pub fn deliver(&mut self, k: u64, i: usize, topo: &Topology, out: &mut Vec<ShareMsg>) {
        for &(j, _) in &topo.in_nbrs[i] {
            let (loss, delay) = self.edge[i * self.n + j];
            let Some(src) = k.checked_sub(1 + delay as u64) else {
                continue;
            };
            let Some(s) =
                self.sent[j * self.depth + (src as usize % self.depth)].filter(|s| s.tick == src)
            else {
                continue;
            };
            if loss > 0.0 {
                let h = mix(self.seed ^ mix(k ^ mix(((i as u64) << 32) | j as u64)));
                if ((h >> 11) as f64) * (1.0 / (1u64 << 53) as f64) < loss {
                    self.lost += 1;
                    continue;
                }
            }
            out.push(s);
        }
    }
}
