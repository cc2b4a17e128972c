//! One event path (issue 29, item 7): every event a run writes to `events.log` — joins,
//! losses, edge drops, faults, the run's start and end — is in the recording's `/events`
//! panel too, read back with the real rerun CLI, in a distributed run with an agent killed
//! and in an in-process run alike.

mod common;

use std::path::Path;
use std::time::Duration;

use common::{fault_toml, heavy_lock, read_events, rerun_cli, show_events, start_hover8, Ev};

/// Everything `rerun rrd print -vvv` shows of a recording (its chunks and their data).
fn recording_text(rrd: &Path) -> String {
    let out = std::process::Command::new(rerun_cli())
        .args(["rrd", "print", "-vvv"])
        .arg(rrd)
        .env("RUST_LOG", "warn")
        .output()
        .expect("run rerun rrd print");
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "rerun rrd print failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    text
}

/// Every line of `<out>/events.log` is an event of the recording: its text is in the print.
/// Returns the events.
fn assert_every_event_recorded(out: &Path) -> Vec<Ev> {
    let ev = read_events(out);
    assert!(!ev.is_empty(), "events.log is empty");
    let rec = recording_text(&out.join("recording.rrd"));
    assert!(
        rec.contains("/events"),
        "the recording has no /events entity"
    );
    let missing: Vec<String> = ev
        .iter()
        .map(|e| format!("{} {}", e.name, e.args).trim_end().to_string())
        .filter(|text| !rec.contains(text.as_str()))
        .collect();
    assert!(
        missing.is_empty(),
        "in events.log but not in the recording: {missing:#?}\nevents:\n{}",
        show_events(&ev)
    );
    ev
}

/// A distributed hover8 with uav3 killed: the loss, the fault and the neighbours' dropped
/// edges are in the recording, as is every other event.
#[test]
fn distributed_kill_reaches_the_recording() {
    let _g = heavy_lock();
    let dir = common::TempDir::new("events-dist");
    let mut r = start_hover8(
        &dir,
        &fault_toml(1.0, "kill", "uav3", None),
        3.0,
        true,
        &[],
        &[],
    );
    let o = r.finish(Duration::from_secs(120));
    assert!(!o.timed_out, "{}", o.describe());
    assert!(!o.stderr.contains("panicked"), "{}", o.describe());
    let ev = assert_every_event_recorded(&r.out);
    for (name, args) in [
        ("agent_lost", "uav3"),
        ("fault_injected", "kill uav3"),
        ("world_started", ""),
        ("run_started", ""),
        ("world_finished", ""),
    ] {
        assert!(
            ev.iter().any(|e| e.is(name, args)),
            "no `{name} {args}` in events.log:\n{}",
            show_events(&ev)
        );
    }
    assert!(
        ev.iter().any(|e| e.name == "edge_dropped"),
        "no edge_dropped in events.log:\n{}",
        show_events(&ev)
    );
}

/// An in-process run's events (its start, every agent's join, its end) are in its recording.
#[test]
fn inproc_events_reach_the_recording() {
    let _g = heavy_lock();
    let dir = common::TempDir::new("events-inproc");
    let scn = common::root().join("scenarios/demo/hover8.toml");
    let (s, o) = (scn.display().to_string(), dir.path().display().to_string());
    let run = common::run(
        &[
            "run",
            &s,
            "--inproc",
            "--no-plots",
            "--duration",
            "1",
            "--out",
            &o,
        ],
        Duration::from_secs(120),
    );
    assert!(!run.timed_out, "{}", run.describe());
    let ev = assert_every_event_recorded(dir.path());
    for (name, args) in [
        ("inproc_started", "agents=8"),
        ("agent_joined", "uav1"),
        ("agent_joined", "uav8"),
        ("world_finished", ""),
    ] {
        assert!(
            ev.iter().any(|e| e.is(name, args)),
            "no `{name} {args}` in events.log:\n{}",
            show_events(&ev)
        );
    }
}
