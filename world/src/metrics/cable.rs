//! Cable-team metrics, per team and per integrator copy (the primary and its `compare`
//! shadows): the payload's swing; the constraint residuals ‖q‖ − 1 and RᵀR − I; and, for a
//! conservative team (open-loop vehicles under constant vertical thrust, no drag), the
//! energy and linear-momentum drift of §2.2.3 with the time each copy first diverges. These
//! are the VI-vs-RK4 studies' numbers (Fig. 2.22–2.26), measured every control tick.

use std::fmt::Write as _;

use skein_core::math::Vec3;
use skein_core::scenario::DivergenceSpec;

use super::{Events, Metric, Row};
use crate::dynamics::chain::Diagnostics;
use crate::dynamics::slung;
use crate::sim::WorldCore;

#[derive(Debug, Default, Clone)]
struct CopyStats {
    e_max: f64,
    e_first: f64,
    e_last: f64,
    p_max: f64,
    q_max: f64,
    orth_max: f64,
    twist_max: f64,
    drift_max: f64,
    diverged_at: Option<f64>,
    t_q: Option<f64>,
    t_e: Option<f64>,
    t_drift: Option<f64>,
    failed_at: Option<f64>,
}

struct TeamStats {
    /// Metric-name prefix: empty for a world with one team, else `<lead vehicle>_`.
    pre: String,
    lead: String,
    conservative: bool,
    d0: Diagnostics,
    x0: Vec3,
    e_scale: f64,
    p_scale: f64,
    div: DivergenceSpec,
    copies: Vec<CopyStats>,
    swing_max: f64,
    swing_sq: f64,
}

pub struct CableMetrics {
    teams: Vec<TeamStats>,
    /// Integrator copies that failed: (criterion name, time), filled by `finish`.
    failures: Vec<(String, f64)>,
    n: u64,
    duration: f64,
}

impl CableMetrics {
    pub fn new(world: &WorldCore) -> Self {
        let several = world.n_cable_teams() > 1;
        let teams = world
            .cable_teams()
            .zip(&world.scn.cable_teams)
            .map(|(t, spec)| {
                let lead = world.scn.topology.nodes[t.agents[0]].clone();
                let cp = &t.copies[0];
                let l = spec.spec.length;
                TeamStats {
                    pre: if several {
                        format!("{lead}_")
                    } else {
                        String::new()
                    },
                    lead,
                    conservative: t.lumped,
                    d0: t.sys.diagnostics(&cp.s, &slung::hover_inputs(&t.sys)),
                    x0: t.sys.base_x(&cp.s),
                    e_scale: t.sys.total_mass() * t.sys.gravity * l,
                    p_scale: t.sys.total_mass() * (t.sys.gravity * l).sqrt(),
                    div: spec.spec.divergence,
                    copies: vec![CopyStats::default(); t.copies.len()],
                    swing_max: 0.0,
                    swing_sq: 0.0,
                }
            })
            .collect();
        Self {
            teams,
            failures: Vec::new(),
            n: 0,
            duration: world.scn.raw.duration,
        }
    }

    /// `metrics.csv` columns.
    fn columns(&self, world: &WorldCore) -> String {
        let mut h = String::new();
        for (ts, t) in self.teams.iter().zip(world.cable_teams()) {
            for cp in &t.copies {
                let mut cols = vec![
                    "q_norm_err",
                    "orth_err",
                    "payload_x",
                    "payload_y",
                    "payload_z",
                ];
                if ts.conservative {
                    cols.splice(
                        0..0,
                        ["energy_rel", "momentum_x", "momentum_y", "momentum_z"],
                    );
                }
                for c in cols {
                    let _ = write!(h, ",{}{}_{c}", ts.pre, cp.name);
                }
            }
            // Axial tension of every link (primary), cable c, link j from the payload.
            for (c, spec) in t.sys.cables.iter().enumerate() {
                for j in 0..spec.links {
                    let _ = write!(h, ",{}axial_{}_{}", ts.pre, c + 1, j + 1);
                }
            }
        }
        h
    }

    /// Sample every team at the current tick; columns go on `line` when a row is due, and
    /// divergence and failure events into `events`.
    fn sample(&mut self, world: &WorldCore, mut line: Option<&mut String>, events: &mut Events) {
        let t = world.t();
        let (f_lo, f_hi) = (0.1 * self.duration, 0.9 * self.duration);
        self.n += 1;
        for (ts, team) in self.teams.iter_mut().zip(world.cable_teams()) {
            let a = team.swing();
            ts.swing_max = ts.swing_max.max(a);
            ts.swing_sq += a * a;
            for (st, cp) in ts.copies.iter_mut().zip(&team.copies) {
                if let (Some(why), None) = (&cp.failed, st.failed_at) {
                    st.failed_at = Some(t);
                    st.diverged_at.get_or_insert(t);
                    events.push((
                        t,
                        format!("integrator_failed {} {} {why}", ts.lead, cp.name),
                    ));
                }
                let d = team.sys.diagnostics(&cp.s, &cp.cmd);
                let xp = team.sys.base_x(&cp.s);
                let e = (d.energy - ts.d0.energy) / ts.e_scale;
                let dp = d.momentum - ts.d0.momentum;
                if let Some(l) = line.as_deref_mut() {
                    if st.failed_at.is_some() {
                        let n = if ts.conservative { 9 } else { 5 };
                        l.push_str(&",nan".repeat(n));
                    } else {
                        if ts.conservative {
                            let _ = write!(l, ",{e:.6e},{:.6e},{:.6e},{:.6e}", dp.x, dp.y, dp.z);
                        }
                        let _ = write!(
                            l,
                            ",{:.3e},{:.3e},{:.6},{:.6},{:.6}",
                            d.q_norm_err, d.orth_err, xp.x, xp.y, xp.z
                        );
                    }
                }
                if st.failed_at.is_some() {
                    continue;
                }
                st.q_max = st.q_max.max(d.q_norm_err);
                st.orth_max = st.orth_max.max(d.orth_err);
                st.twist_max = st.twist_max.max(d.twist_err);
                let drift = (xp - ts.x0).xy().norm();
                st.drift_max = st.drift_max.max(drift);
                let mut newly = Vec::new();
                if st.t_q.is_none() && d.q_norm_err > ts.div.q_norm {
                    st.t_q = Some(t);
                    newly.push(format!(
                        "q_norm_err {:.3e} > {:.1e}",
                        d.q_norm_err, ts.div.q_norm
                    ));
                }
                if ts.conservative {
                    st.e_max = st.e_max.max(e.abs());
                    if t <= f_lo {
                        st.e_first = st.e_first.max(e.abs());
                    }
                    if t >= f_hi {
                        st.e_last = st.e_last.max(e.abs());
                    }
                    st.p_max = st.p_max.max(dp.norm() / ts.p_scale);
                    if st.t_e.is_none() && (e.is_nan() || e.abs() > ts.div.energy_rel) {
                        st.t_e = Some(t);
                        newly.push(format!("energy_rel {e:.3e} > {:.1e}", ts.div.energy_rel));
                    }
                }
                if let Some(lim) = ts.div.payload_horizontal {
                    if st.t_drift.is_none() && drift > lim {
                        st.t_drift = Some(t);
                        newly.push(format!("payload_horizontal {drift:.3e} m > {lim} m"));
                    }
                }
                for why in &newly {
                    events.push((t, format!("diverged {} {} {why}", ts.lead, cp.name)));
                }
                if !newly.is_empty() {
                    st.diverged_at.get_or_insert(t);
                }
            }
            if let Some(l) = line.as_deref_mut() {
                for x in &team.tens {
                    let _ = write!(l, ",{x:.6}");
                }
            }
        }
    }
}

impl Metric for CableMetrics {
    fn header(&self, world: &WorldCore, h: &mut Row) {
        h.tail.push_str(&self.columns(world));
    }

    fn record(&mut self, world: &WorldCore, row: Option<&mut Row>, events: &mut Events) {
        self.sample(world, row.map(|r| &mut r.tail), events);
    }

    /// Per team, per copy, and the VI-vs-RK4 ratios; the worst swing over the teams (NaN with
    /// no team, so a criterion on it fails). Samples the final state first.
    fn finish(&mut self, world: &WorldCore, events: &mut Events) -> Vec<(String, f64)> {
        self.sample(world, None, events);
        let mut m: Vec<(String, f64)> = Vec::new();
        let mut worst = f64::NAN;
        let dur = self.duration;
        for (ts, team) in self.teams.iter().zip(world.cable_teams()) {
            let max = ts.swing_max.to_degrees();
            let rms = (ts.swing_sq / self.n.max(1) as f64).sqrt().to_degrees();
            m.push((format!("{}_payload_swing_max_deg", ts.lead), max));
            m.push((format!("{}_payload_swing_rms_deg", ts.lead), rms));
            worst = if worst.is_nan() { max } else { worst.max(max) };
            for (st, cp) in ts.copies.iter().zip(&team.copies) {
                let k = |q: &str| format!("{}{}_{q}", ts.pre, cp.name);
                let flag = |b: bool| if b { 1.0 } else { 0.0 };
                if let Some(at) = st.failed_at {
                    // A failed copy's metrics would be garbage: they are absent (a criterion
                    // on one fails), and the failure itself fails the run.
                    m.push((k("failed"), 1.0));
                    m.push((k("failed_at_s"), at));
                    self.failures.push((k("integrator_ok"), at));
                    continue;
                }
                m.push((k("q_norm_err_max"), st.q_max));
                m.push((k("orth_err_max"), st.orth_max));
                m.push((k("twist_err_max"), st.twist_max));
                m.push((k("payload_horizontal_max_m"), st.drift_max));
                m.push((k("diverged"), flag(st.diverged_at.is_some())));
                m.push((k("divergence_time_s"), st.diverged_at.unwrap_or(dur)));
                m.push((k("failed"), flag(st.failed_at.is_some())));
                m.push((k("time_q_norm_exceeded_s"), st.t_q.unwrap_or(dur)));
                if ts.div.payload_horizontal.is_some() {
                    m.push((
                        k("time_payload_drift_exceeded_s"),
                        st.t_drift.unwrap_or(dur),
                    ));
                }
                if ts.conservative {
                    m.push((k("energy_drift_rel"), st.e_max));
                    m.push((k("energy_err_first_tenth"), st.e_first));
                    m.push((k("energy_err_last_tenth"), st.e_last));
                    m.push((
                        k("energy_growth"),
                        if st.e_first > 0.0 {
                            st.e_last / st.e_first
                        } else {
                            f64::NAN
                        },
                    ));
                    m.push((k("momentum_drift_rel"), st.p_max));
                    m.push((k("time_energy_exceeded_s"), st.t_e.unwrap_or(dur)));
                }
                let h = world.scn.raw.time.physics_dt;
                m.push((
                    k("us_per_step"),
                    1e6 * cp.step_secs / cp.steps.max(1) as f64,
                ));
                m.push((
                    k("realtime_factor"),
                    cp.steps as f64 * h / cp.step_secs.max(1e-12),
                ));
                if cp.name == "vi" {
                    m.push((k("newton_iters_max"), cp.iters_max as f64));
                    m.push((
                        k("newton_iters_mean"),
                        cp.iters_sum as f64 / cp.steps.max(1) as f64,
                    ));
                    m.push((k("exact_newton_steps"), cp.exact_newton_steps() as f64));
                    // Steps Newton could not take whole and that were retaken in substeps.
                    m.push((k("retaken_steps"), cp.retaken as f64));
                }
            }
            let get = |q: &str, n: &str| {
                let key = format!("{}{n}_{q}", ts.pre);
                m.iter().find(|(x, _)| *x == key).map(|(_, v)| *v)
            };
            let mut ratios = Vec::new();
            for (q, name) in [
                ("energy_drift_rel", "energy_drift"),
                ("q_norm_err_max", "q_norm_err"),
                ("momentum_drift_rel", "momentum_drift"),
            ] {
                if let (Some(vi), Some(rk)) = (get(q, "vi"), get(q, "rk4")) {
                    ratios.push((format!("{}rk4_over_vi_{name}", ts.pre), rk / vi.max(1e-300)));
                }
            }
            m.extend(ratios);
        }
        m.push(("payload_swing_max_deg".into(), worst));
        m
    }

    /// A failed integrator copy fails the run: `<copy>_integrator_ok`, its value the failure
    /// time.
    fn failures(&self) -> Vec<(String, f64)> {
        self.failures.clone()
    }
}
