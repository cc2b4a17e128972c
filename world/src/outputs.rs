//! Run-folder outputs written by the world: `metrics.csv` (one row per control tick, its
//! columns from the metrics plug-ins of `crate::metrics`), `events.log`, `summary.toml` (the
//! plug-ins' metrics against criteria) and the rerun recording. Files are flushed on a
//! bounded period and on every exit path, so a crash leaves readable outputs.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use skein_core::summary::{criterion_reasons, Criterion, Phase, Summary};
use skein_core::SkeinError;

use crate::metrics::{Events, Metric, Row};
use crate::sim::WorldCore;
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
    /// The metrics plug-ins, in column order.
    plugins: Vec<Box<dyn Metric>>,
    row: Row,
    /// Events the plug-ins raised this tick.
    plugin_events: Events,
}

impl Outputs {
    pub fn create(dir: &Path, world: &WorldCore, viz: Option<Viz>) -> Result<Self, SkeinError> {
        std::fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
        let mpath = dir.join("metrics.csv");
        let f = File::create(&mpath).map_err(|e| io(&mpath, e))?;
        let mut metrics = BufWriter::new(f);
        let plugins = crate::metrics::plugins(world);
        let mut header = Row::new(world.n());
        for p in &plugins {
            p.header(world, &mut header);
        }
        header.write_line(&mut metrics).map_err(|e| io(&mpath, e))?;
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
            plugins,
            row: Row::new(world.n()),
            plugin_events: Vec::new(),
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
        self.drain_events(world);
        // Rows may be decimated (`[recording] csv_every`); the plug-ins see every tick.
        let due = world.tick.is_multiple_of(self.csv_every);
        self.row.clear();
        for p in &mut self.plugins {
            p.record(world, due.then_some(&mut self.row), &mut self.plugin_events);
        }
        self.plugin_events_out();
        if due {
            let r = self.row.write_line(&mut self.metrics);
            self.metrics_failed(r);
        }
        if let Some(v) = &mut self.viz {
            v.log_tick(world);
            if v.due(world) {
                for p in &self.plugins {
                    p.plot(world, v);
                }
            }
        }
        if self.last_flush.elapsed() >= FLUSH_PERIOD {
            self.flush();
        }
    }

    /// The plug-ins' events, through the one event path (`events.log` and the recording).
    fn plugin_events_out(&mut self) {
        for (t, e) in self.plugin_events.drain(..) {
            self.events.write(t, &e);
        }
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
        let mut metrics: Vec<(String, f64)> = Vec::new();
        let mut failures = Vec::new();
        for p in &mut self.plugins {
            metrics.extend(p.finish(world, &mut self.plugin_events));
            failures.extend(p.failures());
        }
        metrics.extend(extra.iter().map(|(k, v)| (k.to_string(), *v)));
        self.plugin_events_out();
        let cr = &world.scn.raw.criteria;
        let mut summary = Summary::new(metrics);
        summary.scenario = Some(world.scn.raw.name.clone());
        summary.ticks = Some(world.tick);
        // A criterion's reason is its comments in the scenario file, which the parsed
        // scenario does not keep: read from the file it was loaded from.
        let reasons = std::fs::read_to_string(&world.scn.file)
            .map(|src| criterion_reasons(&src, &["criteria"]))
            .unwrap_or_default();
        summary.judge(&cr.rules, &reasons);
        // A failed integrator fails the run, whatever the criteria say (`<copy>_integrator_ok`:
        // value = the failure time).
        for (name, at) in failures {
            summary.criteria.push(Criterion {
                metric: name.clone(),
                name,
                op: None,
                limit: 0.0,
                value: at,
                pass: false,
                reason: None,
            });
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
