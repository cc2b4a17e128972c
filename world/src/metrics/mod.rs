//! Metrics plug-ins behind one trait, [`Metric`]: each adds its columns to `metrics.csv`,
//! sees every control tick, may draw its time series into the recording, and adds its
//! numbers to `summary.toml`. `Outputs` holds them in one list, built once by [`plugins`]
//! from what the world holds; no metric is filtered afterwards. One module per concern: the
//! run's clock and counters, the bodies' states, the formation, the fleet's liveness, the
//! flight software's reports, docking, the airship's mission (`airship/metrics.rs`), the live
//! connectivity, the estimators, terrain safety, cable teams, payload tracking, swing.

use crate::bodies::Roles;
use crate::sim::WorldCore;
use crate::viz::Viz;

pub mod bodies;
pub mod cable;
pub mod connectivity;
pub mod docking;
pub mod estimation;
pub mod fleet;
pub mod formation;
pub mod payload;
pub mod report;
pub mod run;
pub mod safety;
pub mod swing;
pub mod tracking;

/// One `metrics.csv` line (or the header) in its three sections, in file order: the run-wide
/// head, one block per body, the tail. The plug-ins write into the sections in list order,
/// so a plug-in can put a column inside every body's block without owning the whole line.
/// Every column is written with its leading comma but the line's first.
#[derive(Debug, Default, Clone)]
pub struct Row {
    pub head: String,
    pub bodies: Vec<String>,
    pub tail: String,
}

impl Row {
    pub fn new(n_bodies: usize) -> Self {
        Self {
            head: String::with_capacity(256),
            bodies: (0..n_bodies).map(|_| String::with_capacity(512)).collect(),
            tail: String::with_capacity(1024),
        }
    }

    pub fn clear(&mut self) {
        self.head.clear();
        self.bodies.iter_mut().for_each(String::clear);
        self.tail.clear();
    }

    /// The line, sections joined, with its newline.
    pub fn write_line(&self, w: &mut impl std::io::Write) -> std::io::Result<()> {
        w.write_all(self.head.as_bytes())?;
        for b in &self.bodies {
            w.write_all(b.as_bytes())?;
        }
        w.write_all(self.tail.as_bytes())?;
        w.write_all(b"\n")
    }

    /// The line as text, without its newline.
    pub fn line(&self) -> String {
        let mut s = self.head.clone();
        self.bodies.iter().for_each(|b| s.push_str(b));
        s.push_str(&self.tail);
        s
    }
}

/// Events a metric raises: (sim time, text), for `events.log` and the recording.
pub type Events = Vec<(f64, String)>;

/// A metrics plug-in.
pub trait Metric {
    /// Its `metrics.csv` columns, once, into the sections where its values will go.
    fn header(&self, _world: &WorldCore, _h: &mut Row) {}

    /// Every control tick, after the commands and before the physics: sample the world; when
    /// a `metrics.csv` row is due (`[recording] csv_every`), write its columns into `row`.
    fn record(&mut self, world: &WorldCore, row: Option<&mut Row>, events: &mut Events);

    /// At the recording's rate, after the tick's transforms: its time series.
    fn plot(&self, _world: &WorldCore, _viz: &Viz) {}

    /// At the end: its `summary.toml` metrics (NaN where there is no data, so a criterion on
    /// it fails; absent where the metric means nothing for this world).
    fn finish(&mut self, world: &WorldCore, events: &mut Events) -> Vec<(String, f64)>;

    /// Criteria that fail the run whatever `[criteria]` says, as (name, value), once
    /// `finish` ran: a failed integrator.
    fn failures(&self) -> Vec<(String, f64)> {
        Vec::new()
    }
}

/// The plug-ins for `world`, in `metrics.csv` column order: a plug-in is in the list when the
/// world holds what it measures.
pub fn plugins(world: &WorldCore) -> Vec<Box<dyn Metric>> {
    let mut v: Vec<Box<dyn Metric>> = vec![Box::new(run::Run::new()), Box::new(bodies::Bodies)];
    if world.bodies().with_role(Roles::FORMATION).next().is_some() {
        v.push(Box::new(formation::Formation::new(world)));
    }
    v.push(Box::new(fleet::Fleet));
    v.push(Box::new(report::Reports));
    if !world.docks.is_empty() {
        v.push(Box::new(docking::DockMetrics::new(world)));
    }
    if let Some(m) = crate::airship::metrics::AirshipMetrics::for_world(world) {
        v.push(Box::new(m));
    }
    v.push(Box::new(connectivity::Connectivity::new(world)));
    if world.scn.raw.sensing.sensors() {
        v.push(Box::new(estimation::Estimation::new()));
    }
    v.push(Box::new(safety::Safety::new(world)));
    if world.n_cable_teams() > 0 {
        v.push(Box::new(cable::CableMetrics::new(world)));
    }
    if let Some(m) = payload::PayloadMetrics::new(world) {
        v.push(Box::new(m));
    }
    if let Some(m) = swing::SwingMetrics::new(world) {
        v.push(Box::new(m));
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::outputs::Outputs;

    fn world(scn: &str) -> WorldCore {
        let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../scenarios")
            .join(format!("{scn}.toml"));
        let s =
            skein_core::scenario::Scenario::load(&p).unwrap_or_else(|e| panic!("{scn} loads: {e}"));
        WorldCore::new(s, 1)
    }

    /// The sections join in file order whatever order the plug-ins wrote them in.
    #[test]
    fn row_joins_head_bodies_tail() {
        let mut r = Row::new(2);
        r.tail.push_str(",z");
        r.bodies[1].push_str(",b.x");
        r.head.push_str("tick");
        r.bodies[0].push_str(",a.x");
        assert_eq!(r.line(), "tick,a.x,b.x,z");
        let mut out = Vec::new();
        r.write_line(&mut out).unwrap();
        assert_eq!(out, b"tick,a.x,b.x,z\n");
        r.clear();
        assert_eq!(r.line(), "");
    }

    /// Every `metrics.csv` line has as many fields as the header, in every kind of world: a
    /// plug-in writing a value into another section than its column's would shift the rest.
    #[test]
    fn rows_match_the_header() {
        for scn in [
            "demo/hover8",
            "demo/mixed",
            "mission/search-and-rescue",
            "airship/ndi-mission-calm",
            "cable/vi-rigid4",
            "payload/coop4-method1",
            "slung/lq-game-full",
        ] {
            let mut w = world(scn);
            // A row every tick (some scenarios decimate).
            w.scn.raw.recording.csv_every = 1;
            let dir = std::env::temp_dir().join(format!(
                "skein-metrics-{}-{}",
                std::process::id(),
                scn.replace('/', "-")
            ));
            let mut o = Outputs::create(&dir, &w, None).expect("outputs");
            for _ in 0..3 {
                o.record(&mut w);
                w.end_tick();
            }
            o.flush();
            let text = std::fs::read_to_string(dir.join("metrics.csv")).expect("metrics.csv");
            let _ = std::fs::remove_dir_all(&dir);
            let lines: Vec<&str> = text.lines().collect();
            assert_eq!(lines.len(), 4, "{scn}: header and three rows");
            let n = lines[0].split(',').count();
            assert!(lines[0].starts_with("tick,t,phase,"), "{scn}: {}", lines[0]);
            for (k, l) in lines.iter().enumerate().skip(1) {
                assert_eq!(l.split(',').count(), n, "{scn}: row {k} against the header");
                assert!(l.starts_with(&format!("{},", k - 1)), "{scn}: row {k} tick");
            }
            // Section by section: each plug-in's values land where its columns are.
            let commas = |s: &str| s.matches(',').count();
            let mut h = Row::new(w.n());
            let mut r = Row::new(w.n());
            for p in plugins(&w).iter_mut() {
                p.header(&w, &mut h);
                p.record(&w, Some(&mut r), &mut Vec::new());
                assert_eq!(commas(&h.head), commas(&r.head), "{scn}: head");
                assert_eq!(commas(&h.tail), commas(&r.tail), "{scn}: tail");
                for (a, b) in h.bodies.iter().zip(&r.bodies) {
                    assert_eq!(commas(a), commas(b), "{scn}: body block {a}");
                }
            }
        }
    }
}
