//! Live algebraic connectivity: the graph actually in force this tick — the current phase's
//! edges j → i whose two ends are alive and undocked and whose sender was heard, and the
//! pinning of nodes that heard the leader — with λ₂ of its Laplacian (the Fiedler value of
//! its undirected version) and λ_min(L + G) (smallest real part), recomputed whenever an edge
//! appears or dies (§4.2.4.5). A follower that loses every path to the leader is logged
//! (`leader_path_lost <id>`), and again when it has one (`leader_path_restored <id>`).

use nalgebra::DMatrix;
use skein_core::topology::eigenvalues;

use super::{Events, Metric, Row};
use crate::sim::{AgentStatus, WorldCore};
use crate::viz::Viz;

pub struct Connectivity {
    /// The in-force edges and pins of the last computation, as a bit set.
    key: Vec<bool>,
    scratch: Vec<bool>,
    lambda2: f64,
    lambda_min_lg: f64,
    /// Per agent: it had a path to the leader at the last computation.
    path: Vec<bool>,
    /// Smallest values over the run.
    min_lambda2: f64,
    min_lambda_lg: f64,
    changes: u64,
}

impl Connectivity {
    pub fn new(world: &WorldCore) -> Self {
        Self {
            key: Vec::new(),
            scratch: Vec::new(),
            // Tick 0: nobody heard yet, no edge in force.
            lambda2: 0.0,
            lambda_min_lg: 0.0,
            path: vec![false; world.n()],
            min_lambda2: f64::INFINITY,
            min_lambda_lg: f64::INFINITY,
            changes: 0,
        }
    }

    /// Every tick: recompute when the graph in force changed; events into `events`.
    fn update(&mut self, world: &WorldCore, events: &mut Events) {
        // At tick 0 nobody has been heard yet: the graph starts at tick 1.
        if world.tick == 0 {
            return;
        }
        let n = world.n();
        let phase = world.phase().min(world.scn.phase_topologies.len() - 1);
        let topo = &world.scn.phase_topologies[phase];
        let live = |i: usize| world.status[i] != AgentStatus::Lost && !world.is_docked(i);
        let leader = world.leader.is_some();
        // O(edges) per tick; the spectra only when something changed.
        let mut key = std::mem::take(&mut self.scratch);
        key.clear();
        key.resize(n * n + n, false);
        for i in 0..n {
            for &(j, _) in &topo.in_nbrs[i] {
                key[i * n + j] = live(i) && live(j) && world.contributed.contains(j);
            }
            key[n * n + i] = live(i) && leader && topo.pin[i] > 0.0;
        }
        if key == self.key {
            self.scratch = key;
            return;
        }
        self.scratch = std::mem::replace(&mut self.key, key);
        self.changes += 1;
        // The Laplacians over the live nodes.
        let nodes: Vec<usize> = (0..n).filter(|&i| live(i)).collect();
        let m = nodes.len();
        let mut l = DMatrix::<f64>::zeros(m, m);
        let mut sym = DMatrix::<f64>::zeros(m, m);
        let mut slot = vec![usize::MAX; n];
        for (a, &i) in nodes.iter().enumerate() {
            slot[i] = a;
        }
        for (a, &i) in nodes.iter().enumerate() {
            for &(j, w) in &topo.in_nbrs[i] {
                let b = slot[j];
                if self.key[i * n + j] && b != usize::MAX {
                    l[(a, b)] -= w;
                    l[(a, a)] += w;
                    sym[(a, b)] -= 0.5 * w;
                    sym[(b, a)] -= 0.5 * w;
                    sym[(a, a)] += 0.5 * w;
                    sym[(b, b)] += 0.5 * w;
                }
            }
        }
        let mut lg = l.clone();
        for (a, &i) in nodes.iter().enumerate() {
            if self.key[n * n + i] {
                lg[(a, a)] += topo.pin[i];
            }
        }
        self.lambda2 = if m >= 2 { eigenvalues(&sym).0[1] } else { 0.0 };
        self.lambda_min_lg = if m >= 1 { eigenvalues(&lg).0[0] } else { 0.0 };
        self.min_lambda2 = self.min_lambda2.min(self.lambda2);
        self.min_lambda_lg = self.min_lambda_lg.min(self.lambda_min_lg);
        // Paths to the leader: from the nodes pinned in force, along edges j → i.
        let mut reach = vec![false; n];
        let mut stack: Vec<usize> = (0..n).filter(|&i| self.key[n * n + i]).collect();
        for &i in &stack {
            reach[i] = true;
        }
        while let Some(j) = stack.pop() {
            for (i, r) in reach.iter_mut().enumerate() {
                if !*r && self.key[i * n + j] {
                    *r = true;
                    stack.push(i);
                }
            }
        }
        let t = world.t();
        for (i, &r) in reach.iter().enumerate() {
            let has = r || !live(i);
            if has != self.path[i] && self.changes > 1 {
                let id = &world.scn.topology.nodes[i];
                let what = if has { "restored" } else { "lost" };
                events.push((t, format!("leader_path_{what} {id}")));
            }
            self.path[i] = has;
        }
    }
}

impl Metric for Connectivity {
    fn header(&self, _world: &WorldCore, h: &mut Row) {
        h.tail.push_str(",lambda2,lambda_min_lg");
    }

    fn record(&mut self, world: &WorldCore, row: Option<&mut Row>, events: &mut Events) {
        use std::fmt::Write as _;
        self.update(world, events);
        if let Some(r) = row {
            let _ = write!(r.tail, ",{},{}", self.lambda2, self.lambda_min_lg);
        }
    }

    /// λ₂ and λ_min(L + G) of the graph in force.
    fn plot(&self, world: &WorldCore, viz: &Viz) {
        if world.flies_on_graph() {
            viz.scalar(&"plots/connectivity/lambda2".into(), self.lambda2);
            viz.scalar(
                &"plots/connectivity/lambda_min_lg".into(),
                self.lambda_min_lg,
            );
        }
    }

    fn finish(&mut self, _world: &WorldCore, _events: &mut Events) -> Vec<(String, f64)> {
        vec![
            ("lambda2_min".into(), self.min_lambda2),
            ("lambda_min_lg_min".into(), self.min_lambda_lg),
            ("graph_changes".into(), self.changes as f64),
        ]
    }
}
