//! Formation metrics: each body's distance from its slot (x0 + Δ_0i, the leader's state in
//! force dead-reckoned), the worst and mean over the live bodies that fly the formation, the
//! closest approach between them and, per phase, the settle time, steady offset and ESO error
//! against the graph's own limits (see [`phases`]). Only the bodies with the formation role
//! have a formation-error column and series; the plug-in is in the list only when some body
//! has it (not for a lone airship, open-loop cable vehicles or carriers, which fly no slot),
//! and `summary.toml` carries its numbers only when a multi-rotor flies the formation at the
//! end (a criterion on a missing one fails).

use std::fmt::Write as _;

use skein_core::math::Vec3;

use super::{Events, Metric, Row};
use crate::bodies::Roles;
use crate::sim::{AgentStatus, WorldCore};
use crate::viz::Viz;

/// Per-tick aggregates kept for the phase metrics at the end: 32 bytes, the world's one
/// memory that grows with the run (1.9 MB over a 10-minute soak). The worst error, which
/// settling is judged on, stays f64; the means and the ESO sums are reported to 7 digits.
#[derive(Debug, Clone, Copy)]
struct TickRow {
    emax: f64,
    emean: f32,
    /// Σ‖d̂ − d‖ and Σ‖d‖ over live agents.
    eso_num: f32,
    eso_den: f32,
    tick: u32,
    phase: u16,
}

impl TickRow {
    /// Simulation time, as `WorldCore::t` computes it.
    fn t(&self, dt: f64) -> f64 {
        self.tick as f64 * dt
    }
}

pub struct Formation {
    err_sq_sum: f64,
    err_count: u64,
    max_err_after_settle: f64,
    /// Smallest distance between two live formation bodies over the run.
    min_sep: f64,
    history: Vec<TickRow>,
    /// This tick's formation error per body (NaN before the leader is heard).
    errs: Vec<f64>,
    /// Scratch: the live bodies flying the formation this tick.
    live: Vec<usize>,
    /// Per body: it has the formation role (its column and series).
    slot: Vec<bool>,
    /// Per body, built once: its formation-error series in the recording.
    paths: Vec<rerun::EntityPath>,
}

impl Formation {
    pub fn new(world: &WorldCore) -> Self {
        Self {
            err_sq_sum: 0.0,
            err_count: 0,
            max_err_after_settle: 0.0,
            min_sep: f64::INFINITY,
            history: Vec::with_capacity(world.scn.ticks as usize + 1),
            errs: vec![f64::NAN; world.n()],
            live: Vec::with_capacity(world.n()),
            slot: (0..world.n())
                .map(|i| world.roles(i).has(Roles::FORMATION))
                .collect(),
            paths: world
                .scn
                .topology
                .nodes
                .iter()
                .map(|id| format!("plots/formation_error/{id}").into())
                .collect(),
        }
    }

    /// Time after which the formation is judged settled: the last 20% of the run.
    fn settle_time(world: &WorldCore) -> f64 {
        0.8 * world.scn.raw.duration
    }

    /// The final formation error (worst and mean over the live formation bodies) and the
    /// settled-tail statistics.
    fn finals(&self, world: &WorldCore) -> Vec<(String, f64)> {
        let judged: Vec<usize> = (0..world.n())
            .filter(|&i| world.status[i] != AgentStatus::Lost && world.in_formation(i))
            .collect();
        // No data: a criterion on the final formation error fails.
        let mut final_err: f64 = if judged.is_empty() { f64::NAN } else { 0.0 };
        let mut final_err_mean = 0.0;
        for &i in &judged {
            let v = world.body(i);
            let e = world.reference(i).map_or(f64::NAN, |r| (v.pos - r).norm());
            final_err = final_err.max(e);
            final_err_mean += e / judged.len() as f64;
        }
        vec![
            ("final_formation_error".into(), final_err),
            ("final_formation_error_mean".into(), final_err_mean),
            (
                "rms_formation_error_settled".into(),
                (self.err_sq_sum / self.err_count.max(1) as f64).sqrt(),
            ),
            (
                "max_formation_error_settled".into(),
                self.max_err_after_settle,
            ),
        ]
    }
}

impl Metric for Formation {
    fn header(&self, world: &WorldCore, h: &mut Row) {
        h.head
            .push_str(",leader.x,leader.y,leader.z,formation_error_max,formation_error_mean");
        for (i, (id, b)) in world
            .scn
            .topology
            .nodes
            .iter()
            .zip(&mut h.bodies)
            .enumerate()
        {
            if self.slot[i] {
                let _ = write!(b, ",{id}.formation_error");
            }
        }
    }

    fn record(&mut self, world: &WorldCore, row: Option<&mut Row>, _events: &mut Events) {
        for (i, e) in self.errs.iter_mut().enumerate() {
            let v = world.body(i);
            *e = world.reference(i).map_or(f64::NAN, |r| (v.pos - r).norm());
        }
        let errs = &self.errs;
        let live = &mut self.live;
        live.clear();
        live.extend(
            (0..world.n())
                .filter(|&i| world.status[i] != AgentStatus::Lost && world.in_formation(i)),
        );
        let emax = live.iter().map(|&i| errs[i]).fold(0.0, f64::max);
        let emean = live.iter().map(|&i| errs[i]).sum::<f64>() / live.len().max(1) as f64;
        let mut min_sep = f64::INFINITY;
        let (mut eso_num, mut eso_den) = (0.0, 0.0);
        for (a, &i) in live.iter().enumerate() {
            let pi = world.body(i).pos;
            for &j in &live[a + 1..] {
                min_sep = min_sep.min((pi - world.body(j).pos).norm());
            }
            let d = world.aero_disturbance(i);
            eso_num += (Vec3::from(world.reports[i].d_hat) - d).norm();
            eso_den += d.norm();
        }
        self.min_sep = self.min_sep.min(min_sep);
        self.history.push(TickRow {
            emax,
            emean: emean as f32,
            eso_num: eso_num as f32,
            eso_den: eso_den as f32,
            tick: world.tick as u32,
            phase: world.phase() as u16,
        });
        if world.t() >= Self::settle_time(world) {
            self.err_sq_sum += live.iter().map(|&i| errs[i] * errs[i]).sum::<f64>();
            self.err_count += live.len() as u64;
            self.max_err_after_settle = self.max_err_after_settle.max(emax);
        }
        let Some(row) = row else { return };
        let leader = world
            .leader_state()
            .map_or(Vec3::zeros(), |l| Vec3::from(l.pos));
        let _ = write!(
            row.head,
            ",{},{},{},{emax},{emean}",
            leader.x, leader.y, leader.z
        );
        for ((b, e), _) in row
            .bodies
            .iter_mut()
            .zip(errs)
            .zip(&self.slot)
            .filter(|x| *x.1)
        {
            let _ = write!(b, ",{e}");
        }
    }

    fn plot(&self, _world: &WorldCore, viz: &Viz) {
        // A docked guest too: it has its slot, which it flies to once released.
        for ((path, &e), _) in self
            .paths
            .iter()
            .zip(&self.errs)
            .zip(&self.slot)
            .filter(|x| *x.1)
        {
            if e.is_finite() {
                viz.scalar(path, e);
            }
        }
    }

    fn finish(&mut self, world: &WorldCore, _events: &mut Events) -> Vec<(String, f64)> {
        if !world.flies_formation() {
            return Vec::new();
        }
        let ph = phases(world, &self.history);
        let mut m = vec![(
            "min_separation_m".to_string(),
            if self.min_sep.is_finite() {
                self.min_sep
            } else {
                0.0
            },
        )];
        for p in &ph {
            m.extend(p.metrics());
        }
        m.extend(self.finals(world));
        m.extend(aggregates(world, &ph));
        m
    }
}

/// One phase's settling, offset and graph numbers.
struct Phase {
    k: usize,
    /// `phase<k>_<formation>`, the metrics' prefix.
    name: String,
    settle: f64,
    iae: f64,
    steady_max: f64,
    offset_mean: f64,
    sigma: f64,
    limit: f64,
    spec: skein_core::topology::Spectrum,
    eso: Option<f64>,
}

impl Phase {
    fn metrics(&self) -> Vec<(String, f64)> {
        let name = &self.name;
        let mut out = vec![
            (format!("{name}_settle_s"), self.settle),
            // ∫ e_max dt over the phase, m s: the worst agent's error, integrated (NaN if it
            // ever was); with the settle time, what the topology study compares across graphs.
            (format!("{name}_iae_max_ms"), self.iae),
            (format!("{name}_steady_offset_m"), self.steady_max),
            (format!("{name}_steady_offset_mean_m"), self.offset_mean),
            (format!("{name}_slowest_decay"), self.sigma),
            (format!("{name}_settle_limit_s"), self.limit),
            (format!("{name}_lambda_min_lg"), self.spec.lambda_min_lg),
            (format!("{name}_fiedler"), self.spec.fiedler),
            (format!("{name}_vol"), self.spec.vol),
        ];
        if let Some(e) = self.eso {
            out.push((format!("{name}_eso_rel_error"), e));
        }
        out
    }
}

/// Per-phase settle time, steady offset and ESO error (phases the run never reached left
/// out).
///
/// A phase has settled once the worst agent's formation error stays within
/// `criteria.settle_band` (or `settle_fraction` of the transient's peak, if larger) of its
/// steady value (its mean over the phase's last 20%) for the
/// rest of the phase: without the ESO the steady value is a drag offset, not zero, and
/// settling is about the transient dying out. The steady offset is the mean formation error
/// over that tail; the ESO error there is Σ‖d̂ − d‖ / Σ‖d‖ with d the true aerodynamic
/// disturbance. Each phase also reports its graph's λ_min(L + G) and Fiedler value.
fn phases(world: &WorldCore, h: &[TickRow]) -> Vec<Phase> {
    let scn = &world.scn;
    let band = scn.raw.criteria.settle_band.unwrap_or(0.5);
    let frac = scn.raw.criteria.settle_fraction.unwrap_or(0.0);
    let dt = scn.raw.time.control_dt;
    let mut out = Vec::new();
    let rejoins = &world.rejoins;
    for (k, ph) in scn.phases.iter().enumerate() {
        let rows: Vec<&TickRow> = h.iter().filter(|r| r.phase as usize == k).collect();
        let (Some(first), Some(last)) = (rows.first(), rows.last()) else {
            continue;
        };
        let (t_phase, t_last) = (first.t(dt), last.t(dt));
        // A vehicle restarted in this phase is a transient of its own: the phase settles from
        // the later of its start and the last rejoin, so the time its process took to start
        // (wall clock, load) is not charged to the graph.
        let t_first = rejoins
            .iter()
            .copied()
            .filter(|&t| t > t_phase && t < t_last)
            .fold(t_phase, f64::max);
        let rows: Vec<&TickRow> = rows.into_iter().filter(|r| r.t(dt) >= t_first).collect();
        let tail_start = t_first + 0.8 * (t_last - t_first);
        let tail: Vec<&&TickRow> = rows.iter().filter(|r| r.t(dt) >= tail_start).collect();
        let nt = tail.len().max(1) as f64;
        let offset_mean = tail.iter().map(|r| r.emean as f64).sum::<f64>() / nt;
        // Formation metrics judge the worst agent: the steady offset is the tail mean of the
        // largest error, not of the mean one.
        let steady_max = tail.iter().map(|r| r.emax).sum::<f64>() / nt;
        // 5%-style settling: the band is also a fraction of the transient's peak excursion.
        let peak = rows
            .iter()
            .map(|r| (r.emax - steady_max).abs())
            .fold(0.0, f64::max);
        let band = band.max(frac * peak);
        let settled_from = match rows
            .iter()
            .rposition(|r| (r.emax - steady_max).abs() > band || r.emax.is_nan())
        {
            None => Some(0),
            Some(p) if p + 1 < rows.len() => Some(p + 1),
            Some(_) => None,
        };
        let settle = settled_from.map_or(f64::NAN, |p| rows[p].t(dt) - t_first);
        let (num, den) = tail.iter().fold((0.0, 0.0), |a, r| {
            (a.0 + r.eso_num as f64, a.1 + r.eso_den as f64)
        });
        // The settle-time limit: `settle_time_constants` time constants of the graph's slowest
        // H* mode (eq. 4.10), capped by `max_settle_time`, and always inside the 80% of the
        // phase before its steady tail (a limit at or past the tail cannot fail).
        let c = &scn.raw.control;
        let sigma = scn.phase_topologies[k].slowest_decay(c.k_x, c.k_v);
        let limit = scn
            .raw
            .criteria
            .settle_time_constants
            .map_or(f64::INFINITY, |n| n / sigma)
            .min(scn.raw.criteria.max_settle_time.unwrap_or(f64::INFINITY))
            .min(0.8 * (t_last - t_first));
        out.push(Phase {
            k,
            name: format!("phase{k}_{}", ph.formation),
            settle,
            iae: rows.iter().map(|r| r.emax * dt).sum(),
            steady_max,
            offset_mean,
            sigma,
            limit,
            spec: scn.phase_topologies[k].spectrum(),
            eso: (scn.raw.control.eso && den > 0.0).then(|| num / den),
        });
    }
    out
}

/// Over the phases after the take-off: the smallest settle margin (every transition settles
/// within its own graph's limit), the worst steady offset and ESO error.
fn aggregates(world: &WorldCore, ph: &[Phase]) -> Vec<(String, f64)> {
    let after_takeoff = || ph.iter().filter(|p| p.k > 0);
    // Worst value; NaN (never settled, no such phase) wins: no data is no pass.
    let worst = |vals: Vec<f64>| {
        if vals.is_empty() || vals.iter().any(|v| v.is_nan()) {
            f64::NAN
        } else {
            vals.iter().copied().fold(0.0, f64::max)
        }
    };
    // NaN when a phase never settled, was never reached or has no limit.
    let mut margin = f64::NAN;
    for k in 1..world.scn.phases.len() {
        let m = ph
            .iter()
            .find(|p| p.k == k)
            .map_or(f64::NAN, |p| p.limit - p.settle);
        margin = if k == 1 || m.is_nan() {
            m
        } else {
            margin.min(m)
        };
    }
    vec![
        ("settle_margin_min_s".into(), margin),
        (
            "steady_offset_max_m".into(),
            worst(after_takeoff().map(|p| p.steady_max).collect()),
        ),
        (
            "eso_rel_error_max".into(),
            worst(after_takeoff().filter_map(|p| p.eso).collect()),
        ),
    ]
}
