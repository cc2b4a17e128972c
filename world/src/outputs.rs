//! Run-folder outputs written by the world: `metrics.csv` (one row per control tick),
//! `events.log`, `summary.toml` (metrics against criteria) and the rerun recording. Files are
//! flushed on a bounded period and on every exit path, so a crash leaves readable outputs.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use skein_core::math::Vec3;
use skein_core::summary::{criterion_reasons, Criterion, Phase, Summary};
use skein_core::SkeinError;

use crate::dynamics::Multirotor;
use crate::sim::{AgentStatus, WorldCore};
use crate::viz::Viz;

/// Flush period for files and the recording.
pub const FLUSH_PERIOD: Duration = Duration::from_millis(500);

fn io(path: &Path, e: std::io::Error) -> SkeinError {
    SkeinError::Other(format!("{}: {e}", path.display()))
}

/// Wall clock, ms since the Unix epoch.
pub fn wall_ms() -> u128 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_millis())
}

/// The run's one event path: append-only `events.log`
/// (`t=<sim s> wall_ms=<unix ms> <event> <details>`) and, when a recording is on, its
/// `/events` panel. [`EventLog::write_at`] is the only writer of either, so the viewer shows
/// every event the log has, in distributed and in-process runs alike.
pub struct EventLog {
    w: BufWriter<File>,
    path: PathBuf,
    /// The first write or flush error: the run must not end as if the log were whole.
    error: Option<String>,
    panel: Option<crate::viz::EventPanel>,
}

impl EventLog {
    pub fn create(path: &Path) -> Result<Self, SkeinError> {
        let f = File::create(path).map_err(|e| io(path, e))?;
        Ok(Self {
            w: BufWriter::new(f),
            path: path.to_path_buf(),
            error: None,
            panel: None,
        })
    }
    /// Show every event from now on in a recording's event panel as well.
    pub fn show_in(&mut self, panel: crate::viz::EventPanel) {
        self.panel = Some(panel);
    }
    pub fn write(&mut self, t: f64, text: &str) {
        self.write_at(t, wall_ms(), text);
    }
    pub fn write_at(&mut self, t: f64, wall: u128, text: &str) {
        let r = writeln!(self.w, "t={t:.3} wall_ms={wall} {text}");
        self.check(r);
        if let Some(p) = &self.panel {
            p.log(t, text);
        }
    }
    pub fn flush(&mut self) {
        let r = self.w.flush();
        self.check(r);
    }
    fn check(&mut self, r: std::io::Result<()>) {
        if let (Err(e), None) = (r, &self.error) {
            tracing::error!("{}: {e}", self.path.display());
            self.error = Some(format!("{}: {e}", self.path.display()));
        }
    }
    /// The first write error, if any.
    pub fn error(&self) -> Option<&str> {
        self.error.as_deref()
    }
}

/// Running statistics the summary needs.
#[derive(Debug, Default, Clone)]
struct Stats {
    err_sq_sum: f64,
    err_count: u64,
    max_err_after_settle: f64,
    /// Smallest distance between two live multi-rotors over the run.
    min_sep: f64,
    history: Vec<TickRow>,
}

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

/// Everything the world writes for one run.
pub struct Outputs {
    dir: PathBuf,
    metrics: BufWriter<File>,
    /// The first `metrics.csv` write error: `finish` then fails, so a truncated CSV never
    /// ends a run with exit 0.
    metrics_error: Option<String>,
    /// Written through [`Outputs::event`] (and the plug-ins' event lists) only.
    events: EventLog,
    pub viz: Option<Viz>,
    last_flush: Instant,
    /// Write a `metrics.csv` row every this many ticks.
    csv_every: u64,
    stats: Stats,
    line: String,
    /// Scratch: live agents this tick.
    live: Vec<usize>,
    started: Instant,
    /// Airship mission metrics (airship scenarios).
    airship: Option<crate::airship::metrics::AirshipMetrics>,
    /// Docking metrics (scenarios with docks).
    docking: Option<crate::metrics::docking::DockMetrics>,
    /// Cable-team metrics (scenarios with cable teams).
    cable: Option<crate::metrics::cable::CableMetrics>,
    /// Suspended-payload tracking (`[payload_control]` runs).
    payload: Option<crate::metrics::payload::PayloadMetrics>,
    /// Swing attenuation (`[lq_game]` runs).
    swing: Option<crate::metrics::swing::SwingMetrics>,
    plugin_events: Vec<(f64, String)>,
    connectivity: crate::metrics::connectivity::Connectivity,
    safety: crate::metrics::safety::Safety,
    estimation: Option<crate::metrics::estimation::Estimation>,
}

impl Outputs {
    pub fn create(dir: &Path, world: &WorldCore, viz: Option<Viz>) -> Result<Self, SkeinError> {
        std::fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
        let mpath = dir.join("metrics.csv");
        let f = File::create(&mpath).map_err(|e| io(&mpath, e))?;
        let mut metrics = BufWriter::new(f);
        let mut header = String::from("tick,t,phase,leader.x,leader.y,leader.z,formation_error_max,formation_error_mean,altitude_min");
        for id in &world.scn.topology.nodes {
            for c in [
                "x",
                "y",
                "z",
                "vx",
                "vy",
                "vz",
                "roll",
                "pitch",
                "yaw",
                "rpm_mean",
                "formation_error",
                "alive",
                "acc_x",
                "acc_y",
                "acc_z",
                "dhat_x",
                "dhat_y",
                "dhat_z",
                "dtrue_x",
                "dtrue_y",
                "dtrue_z",
                "ex_norm",
                "ev_norm",
            ] {
                header.push_str(&format!(",{id}.{c}"));
            }
        }
        let airship = world.scn.raw.airship.clone().zip(world.airship_index());
        if let Some((_, i)) = &airship {
            header.push_str(&crate::airship::metrics::AirshipMetrics::header(
                &world.scn.topology.nodes[*i],
            ));
        }
        header.push_str(crate::metrics::connectivity::Connectivity::header());
        header.push_str(&crate::metrics::safety::Safety::header(world));
        let cable =
            (world.n_cable_teams() > 0).then(|| crate::metrics::cable::CableMetrics::new(world));
        if let Some(c) = &cable {
            header.push_str(&c.header(world));
        }
        let payload = crate::metrics::payload::PayloadMetrics::new(world);
        if let Some(p) = &payload {
            header.push_str(&p.header(world));
        }
        let swing = crate::metrics::swing::SwingMetrics::new(world);
        if swing.is_some() {
            header.push_str(crate::metrics::swing::SwingMetrics::header());
        }
        writeln!(metrics, "{header}").map_err(|e| io(&mpath, e))?;
        let mut events = EventLog::create(&dir.join("events.log"))?;
        if let Some(v) = &viz {
            events.show_in(v.event_panel());
        }
        Ok(Self {
            dir: dir.to_path_buf(),
            metrics,
            metrics_error: None,
            events,
            viz,
            last_flush: Instant::now(),
            csv_every: world.scn.raw.recording.csv_every.max(1),
            stats: Stats {
                history: Vec::with_capacity(world.scn.ticks as usize + 1),
                min_sep: f64::INFINITY,
                ..Stats::default()
            },
            line: String::with_capacity(4096),
            live: Vec::with_capacity(world.n()),
            started: Instant::now(),
            cable,
            payload,
            swing,
            plugin_events: Vec::new(),
            connectivity: crate::metrics::connectivity::Connectivity::new(world),
            safety: crate::metrics::safety::Safety::new(world),
            estimation: world
                .scn
                .raw
                .sensing
                .sensors()
                .then(crate::metrics::estimation::Estimation::new),
            docking: (!world.docks.is_empty())
                .then(|| crate::metrics::docking::DockMetrics::new(world)),
            airship: airship.map(|(a, _)| {
                crate::airship::metrics::AirshipMetrics::new(a, world.scn.ticks as usize)
            }),
        })
    }

    /// An event at simulation time `t`, seen at wall-clock `wall_ms`: into `events.log` and
    /// the recording's event panel. Every event of a run comes through here.
    pub fn event(&mut self, t: f64, wall_ms: u128, text: &str) {
        self.events.write_at(t, wall_ms, text);
    }

    /// Make the events written so far durable now (the launcher reads some as they happen).
    pub fn flush_events(&mut self) {
        self.events.flush();
    }

    /// Write pending world events.
    pub fn drain_events(&mut self, world: &mut WorldCore) {
        for e in world.events.drain(..) {
            self.events.write(e.t, &e.text);
        }
    }

    /// Record the state at the current tick (before integration).
    pub fn record(&mut self, world: &mut WorldCore) {
        use std::fmt::Write as _;
        self.drain_events(world);
        let n = world.n();
        let leader = world
            .leader_state()
            .map_or(Vec3::zeros(), |l| Vec3::from(l.pos));
        let mut errs = [0.0f64; skein_core::msg::MAX_AGENTS];
        let mut alt_min = f64::INFINITY;
        for (i, e) in errs.iter_mut().enumerate().take(n) {
            let v = Multirotor::view(&world.mr_state(i));
            *e = world.reference(i).map_or(f64::NAN, |r| (v.pos - r).norm());
            alt_min = alt_min.min(-v.pos.z);
        }
        let mut live = std::mem::take(&mut self.live);
        live.clear();
        // Formation metrics judge the live multi-rotors (`WorldCore::in_formation`).
        live.extend(
            (0..n).filter(|&i| world.status[i] != AgentStatus::Lost && world.in_formation(i)),
        );
        if let Some(d) = &mut self.docking {
            d.record(world);
        }
        let emax = live.iter().map(|&i| errs[i]).fold(0.0, f64::max);
        let emean = live.iter().map(|&i| errs[i]).sum::<f64>() / live.len().max(1) as f64;
        let t = world.t();
        let mut min_sep = f64::INFINITY;
        let (mut eso_num, mut eso_den) = (0.0, 0.0);
        for (a, &i) in live.iter().enumerate() {
            let pi = Multirotor::view(&world.mr_state(i)).pos;
            for &j in &live[a + 1..] {
                min_sep = min_sep.min((pi - Multirotor::view(&world.mr_state(j)).pos).norm());
            }
            let d = world.aero_disturbance(i);
            eso_num += (Vec3::from(world.reports[i].d_hat) - d).norm();
            eso_den += d.norm();
        }
        self.stats.min_sep = self.stats.min_sep.min(min_sep);
        self.stats.history.push(TickRow {
            emax,
            emean: emean as f32,
            eso_num: eso_num as f32,
            eso_den: eso_den as f32,
            tick: world.tick as u32,
            phase: world.phase() as u16,
        });
        if t >= self.settle_time(world) {
            self.stats.err_sq_sum += live.iter().map(|&i| errs[i] * errs[i]).sum::<f64>();
            self.stats.err_count += live.len() as u64;
            self.stats.max_err_after_settle = self.stats.max_err_after_settle.max(emax);
        }
        // Rows may be decimated (`[recording] csv_every`); the phase metrics above use every tick.
        let due = world.tick.is_multiple_of(self.csv_every);
        if due {
            self.line.clear();
            let _ = write!(
                self.line,
                "{},{},{},{},{},{},{},{},{}",
                world.tick,
                t,
                world.phase(),
                leader.x,
                leader.y,
                leader.z,
                emax,
                emean,
                alt_min
            );
            for (i, e) in errs.iter().enumerate().take(n) {
                let v = Multirotor::view(&world.mr_state(i));
                let (roll, pitch, yaw) = v.q.euler_angles();
                let alive = u8::from(world.status[i] != AgentStatus::Lost);
                let _ = write!(
                    self.line,
                    ",{},{},{},{},{},{},{},{},{},{},{},{}",
                    v.pos.x,
                    v.pos.y,
                    v.pos.z,
                    v.vel.x,
                    v.vel.y,
                    v.vel.z,
                    roll,
                    pitch,
                    yaw,
                    v.rpm.mean(),
                    e,
                    alive
                );
                let r = &world.reports[i];
                let d = world.aero_disturbance(i);
                let norm = |a: &[f64; 3]| (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
                let _ = write!(
                    self.line,
                    ",{},{},{},{},{},{},{},{},{},{},{}",
                    r.acc_cmd[0],
                    r.acc_cmd[1],
                    r.acc_cmd[2],
                    r.d_hat[0],
                    r.d_hat[1],
                    r.d_hat[2],
                    d.x,
                    d.y,
                    d.z,
                    norm(&r.e_x),
                    norm(&r.e_v)
                );
            }
        }
        // The airship's metrics see every tick; its columns go on the row when one is due.
        if let Some(a) = &mut self.airship {
            a.record(world, due.then_some(&mut self.line));
        }
        self.connectivity.record(world, &mut self.plugin_events);
        if let Some(e) = &mut self.estimation {
            e.record(world);
        }
        if due {
            self.connectivity.columns(&mut self.line);
        }
        self.safety.record(
            world,
            due.then_some(&mut self.line),
            &mut self.plugin_events,
        );
        if let Some(v) = &self.viz {
            v.connectivity(
                world,
                self.connectivity.lambda2,
                self.connectivity.lambda_min_lg,
            );
        }
        if let Some(c) = &mut self.cable {
            c.record(
                world,
                due.then_some(&mut self.line),
                &mut self.plugin_events,
            );
        }
        if let Some(p) = &mut self.payload {
            p.record(world, due.then_some(&mut self.line));
        }
        if let Some(p) = &mut self.swing {
            p.record(world, due.then_some(&mut self.line));
        }
        for (t, e) in self.plugin_events.drain(..) {
            self.events.write(t, &e);
        }
        if due {
            let r = writeln!(self.metrics, "{}", self.line);
            self.metrics_failed(r);
        }
        self.live = live;
        if let Some(v) = &mut self.viz {
            v.log_tick(world, &errs[..n]);
        }
        if self.last_flush.elapsed() >= FLUSH_PERIOD {
            self.flush();
        }
    }

    /// Time after which the formation is judged settled: the last 20% of the run.
    fn settle_time(&self, world: &WorldCore) -> f64 {
        0.8 * world.scn.raw.duration
    }

    fn metrics_failed(&mut self, r: std::io::Result<()>) {
        if let (Err(e), None) = (r, &self.metrics_error) {
            let m = format!("{}: {e}", self.dir.join("metrics.csv").display());
            tracing::error!("{m}");
            self.metrics_error = Some(m);
        }
    }

    /// The first error writing `metrics.csv` or `events.log`.
    pub fn write_error(&self) -> Option<String> {
        self.metrics_error
            .clone()
            .or_else(|| self.events.error().map(str::to_owned))
    }

    pub fn flush(&mut self) {
        let r = self.metrics.flush();
        self.metrics_failed(r);
        self.events.flush();
        if let Some(v) = &self.viz {
            v.flush();
        }
        self.last_flush = Instant::now();
    }

    /// Final metrics and criteria → `summary.toml`. Returns whether every criterion passed.
    pub fn finish(
        &mut self,
        world: &mut WorldCore,
        extra: &[(&str, f64)],
    ) -> Result<bool, SkeinError> {
        self.drain_events(world);
        let n = world.n();
        let live: Vec<usize> = (0..n)
            .filter(|&i| world.status[i] != AgentStatus::Lost)
            .collect();
        let mut final_err: f64 = 0.0;
        let mut final_err_mean = 0.0;
        let mut alt_min = f64::INFINITY;
        let judged: Vec<usize> = live
            .iter()
            .copied()
            .filter(|&i| world.in_formation(i))
            .collect();
        for &i in &live {
            let v = Multirotor::view(&world.mr_state(i));
            alt_min = alt_min.min(-v.pos.z);
        }
        if judged.is_empty() {
            // No data: a criterion on the final formation error fails.
            final_err = f64::NAN;
        }
        for &i in &judged {
            let v = Multirotor::view(&world.mr_state(i));
            let e = world.reference(i).map_or(f64::NAN, |r| (v.pos - r).norm());
            final_err = final_err.max(e);
            final_err_mean += e / judged.len() as f64;
        }
        let c = world.counters;
        let wall = self.started.elapsed().as_secs_f64();
        let sim = world.t();
        let mut metrics: Vec<(String, f64)> =
            phase_metrics(world, &self.stats.history, self.stats.min_sep);
        metrics.extend(vec![
            ("ticks".into(), world.tick as f64),
            ("sim_time_s".into(), sim),
            ("final_formation_error".into(), final_err),
            ("final_formation_error_mean".into(), final_err_mean),
            (
                "rms_formation_error_settled".into(),
                (self.stats.err_sq_sum / self.stats.err_count.max(1) as f64).sqrt(),
            ),
            (
                "max_formation_error_settled".into(),
                self.stats.max_err_after_settle,
            ),
            (
                "min_final_altitude".into(),
                if live.is_empty() { 0.0 } else { alt_min },
            ),
            ("agents_alive".into(), live.len() as f64),
            ("commands_rejected".into(), c.commands_rejected as f64),
            (
                "commands_unauthenticated".into(),
                c.commands_unauthenticated as f64,
            ),
            ("messages_dropped".into(), c.messages_dropped as f64),
            ("leader_silent_ticks".into(), c.leader_silent as f64),
            ("late_commands".into(), c.late_commands as f64),
            ("physics_diverged".into(), c.physics_diverged as f64),
            ("shares_lost".into(), world.links.lost as f64),
            ("wall_time_s".into(), wall),
            (
                "realtime_factor".into(),
                if wall > 0.0 { sim / wall } else { 0.0 },
            ),
        ]);
        metrics.extend(extra.iter().map(|(k, v)| (k.to_string(), *v)));
        let get = |k: &str| {
            metrics
                .iter()
                .find(|(m, _)| m == k)
                .map_or(f64::NAN, |(_, v)| *v)
        };
        let cr = &world.scn.raw.criteria;
        let over_phases = |suffix: &str| -> f64 {
            // Worst value over the phases after the first (the take-off phase is excluded);
            // NaN (never settled, no such phase) wins: no data is no pass.
            let vals: Vec<f64> = metrics
                .iter()
                .filter(|(k, _)| k.ends_with(suffix) && !k.starts_with("phase0_"))
                .map(|(_, v)| *v)
                .collect();
            if vals.is_empty() || vals.iter().any(|v| v.is_nan()) {
                f64::NAN
            } else {
                vals.iter().copied().fold(0.0, f64::max)
            }
        };
        // Every transition settles within its own graph's limit: the smallest margin over the
        // phases after the take-off (NaN when one never settled or has no limit).
        let mut margin = f64::NAN;
        for (k, ph) in world.scn.phases.iter().enumerate().skip(1) {
            let p = format!("phase{k}_{}", ph.formation);
            let m = get(&format!("{p}_settle_limit_s")) - get(&format!("{p}_settle_s"));
            margin = if k == 1 || m.is_nan() {
                m
            } else {
                margin.min(m)
            };
        }
        let aggregates = [
            ("settle_margin_min_s", margin),
            ("steady_offset_max_m", over_phases("_steady_offset_m")),
            ("eso_rel_error_max", over_phases("_eso_rel_error")),
            // Every vehicle airborne: a lost one counts as down.
            (
                "min_final_altitude_all",
                if live.len() == n { alt_min } else { 0.0 },
            ),
        ];
        metrics.extend(aggregates.iter().map(|(k, v)| (k.to_string(), *v)));
        if let Some(d) = &self.docking {
            metrics.extend(d.finish(world));
        }
        metrics.extend(self.connectivity.finish());
        metrics.extend(self.safety.finish(world));
        if let Some(e) = &self.estimation {
            metrics.extend(e.finish());
        }
        if let Some(p) = &mut self.payload {
            metrics.extend(p.finish(world));
        }
        if let Some(p) = &self.swing {
            metrics.extend(p.finish());
        }
        if let Some(c) = &mut self.cable {
            metrics.extend(c.finish(world, &mut self.plugin_events));
            for (t, e) in self.plugin_events.drain(..) {
                self.events.write(t, &e);
            }
        }
        if let (Some(a), Some(i)) = (&self.airship, world.airship_index()) {
            let p = world.airship().map(|f| f.base).unwrap_or_default();
            metrics.extend(a.finish(&world.wind_at(i), &p));
        }
        // The formation metrics mean nothing when nobody flies a formation (a lone airship,
        // open-loop cable vehicles): they are left out, and a criterion on one fails.
        if !world.flies_formation() {
            metrics.retain(|(k, _)| {
                !(k.starts_with("phase")
                    || k.contains("formation")
                    || k == "min_separation_m"
                    || k == "settle_margin_min_s"
                    || k == "steady_offset_max_m"
                    || k == "eso_rel_error_max")
            });
        }
        let mut summary = Summary::new(metrics);
        summary.scenario = Some(world.scn.raw.name.clone());
        summary.ticks = Some(world.tick);
        // A criterion's reason is its comments in the scenario file, which the parsed
        // scenario does not keep: read from the file it was loaded from.
        let reasons = std::fs::read_to_string(&world.scn.file)
            .map(|src| criterion_reasons(&src, &["criteria"]))
            .unwrap_or_default();
        summary.judge(&cr.rules, &reasons);
        // A failed integrator fails the run, whatever the criteria say.
        if let Some(c) = &self.cable {
            // (`<copy>_integrator_ok`: value = the failure time.)
            for (name, at) in &c.failures {
                summary.criteria.push(Criterion {
                    name: name.clone(),
                    metric: name.clone(),
                    op: None,
                    limit: 0.0,
                    value: *at,
                    pass: false,
                    reason: None,
                });
            }
        }
        // One row per phase: the settle time next to the graph's λ_min(L+G) and Fiedler value
        // (the dissertation's scenario-2 comparison).
        let formation = world.flies_formation();
        for (k, ph) in world.scn.phases.iter().enumerate().filter(|_| formation) {
            let p = format!("phase{k}_{}", ph.formation);
            let values = [
                "lambda_min_lg",
                "fiedler",
                "slowest_decay",
                "settle_s",
                "settle_limit_s",
                "steady_offset_m",
                "steady_offset_mean_m",
                "eso_rel_error",
            ]
            .iter()
            .filter_map(|q| {
                summary
                    .metric(&format!("{p}_{q}"))
                    .map(|v| (q.to_string(), v))
            })
            .collect();
            summary.phases.push(Phase {
                index: k,
                start_s: ph.at,
                formation: ph.formation.clone(),
                topology: world.scn.phase_topologies[k].name.clone(),
                values,
            });
        }
        let pass = summary.pass();
        summary.write(&self.dir.join("summary.toml"))?;
        self.flush();
        if let Some(e) = self.write_error() {
            return Err(SkeinError::Other(format!("outputs incomplete: {e}")));
        }
        Ok(pass)
    }
}

/// Per-phase settle time, steady offset and ESO error, plus the closest approach.
///
/// A phase has settled once the worst agent's formation error stays within
/// `criteria.settle_band` (or `settle_fraction` of the transient's peak, if larger) of its
/// steady value (its mean over the phase's last 20%) for the
/// rest of the phase: without the ESO the steady value is a drag offset, not zero, and
/// settling is about the transient dying out. The steady offset is the mean formation error
/// over that tail; the ESO error there is Σ‖d̂ − d‖ / Σ‖d‖ with d the true aerodynamic
/// disturbance. Each phase also reports its graph's λ_min(L + G) and Fiedler value.
fn phase_metrics(world: &WorldCore, h: &[TickRow], min_sep: f64) -> Vec<(String, f64)> {
    let scn = &world.scn;
    let band = scn.raw.criteria.settle_band.unwrap_or(0.5);
    let frac = scn.raw.criteria.settle_fraction.unwrap_or(0.0);
    let dt = scn.raw.time.control_dt;
    let mut out = Vec::new();
    out.push((
        "min_separation_m".to_string(),
        if min_sep.is_finite() { min_sep } else { 0.0 },
    ));
    let rejoins = &world.rejoins;
    for (k, ph) in scn.phases.iter().enumerate() {
        let rows: Vec<&TickRow> = h.iter().filter(|r| r.phase as usize == k).collect();
        let (Some(first), Some(last)) = (rows.first(), rows.last()) else {
            continue;
        };
        let name = format!("phase{k}_{}", ph.formation);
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
        out.push((format!("{name}_settle_s"), settle));
        // ∫ e_max dt over the phase, m s: the worst agent's error, integrated (NaN if it ever
        // was); with the settle time, what the topology study compares across graphs.
        let iae: f64 = rows.iter().map(|r| r.emax * dt).sum();
        out.push((format!("{name}_iae_max_ms"), iae));
        out.push((format!("{name}_steady_offset_m"), steady_max));
        out.push((format!("{name}_steady_offset_mean_m"), offset_mean));
        // The settle-time limit: `settle_time_constants` time constants of the graph's slowest
        // H* mode (eq. 4.10), capped by `max_settle_time`, and always inside the 80% of the
        // phase before its steady tail (a limit at or past the tail cannot fail).
        let c = &scn.raw.control;
        let sigma = scn.phase_topologies[k].slowest_decay(c.k_x, c.k_v);
        let len = t_last - t_first;
        let limit = scn
            .raw
            .criteria
            .settle_time_constants
            .map_or(f64::INFINITY, |n| n / sigma)
            .min(scn.raw.criteria.max_settle_time.unwrap_or(f64::INFINITY))
            .min(0.8 * len);
        out.push((format!("{name}_slowest_decay"), sigma));
        out.push((format!("{name}_settle_limit_s"), limit));
        let spec = scn.phase_topologies[k].spectrum();
        out.push((format!("{name}_lambda_min_lg"), spec.lambda_min_lg));
        out.push((format!("{name}_fiedler"), spec.fiedler));
        out.push((format!("{name}_vol"), spec.vol));
        if scn.raw.control.eso && den > 0.0 {
            out.push((format!("{name}_eso_rel_error"), num / den));
        }
    }
    out
}

/// TOML float literal (TOML has `nan` and `inf`).
/// A float as TOML writes it (nan, ±inf, integral values with a `.0`).
pub fn toml_f64(v: f64) -> String {
    if v.is_nan() {
        "nan".into()
    } else if v.is_infinite() {
        if v > 0.0 {
            "inf".into()
        } else {
            "-inf".into()
        }
    } else if v.fract() == 0.0 && v.abs() < 1e15 {
        format!("{v:.1}")
    } else {
        format!("{v}")
    }
}
