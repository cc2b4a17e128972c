//! A flooding rogue on `cmd/uav3`: 100,000 malformed commands a second from `skein inject`
//! (batched, as a rogue's would be) into a real-time hover8.
//!
//! - The world keeps pace: its real-time factor drops by no more than 2×.
//! - uav3's own commands still get through (never hung or lost, in formation), and the
//!   leader is never silent.
//! - `events.log` stays under 1 MB; the exact count is in summary.toml.
//! - With `--secure`, a flooder without credentials never reaches the world.

mod common;

use std::time::{Duration, Instant};

use common::{
    assert_stays_in_formation, count, heavy_lock, inject_count, inject_with, metric, read_events,
    read_run_info, read_summary, show_events, start_hover8, TempDir,
};

/// Sim seconds and pacing of the run: 40 s at 4× real time, 10 s of wall clock.
const SIM_S: f64 = 40.0;
const PACE: f64 = 4.0;
/// Flood rate asked for, messages/s, and for how long (s of wall clock).
const RATE: f64 = 100_000.0;
const FLOOD_S: f64 = 5.0;

#[test]
#[ignore = "needs the machine to itself: on 2 cores the flooder takes one, and any other load \
            starves the flight software (a busy loop beside it: uav3 10.9 m off its slot). \
            Run: cargo test --release --test flood -- --ignored"]
fn flood_of_malformed_commands() {
    let _g = heavy_lock();
    let dir = TempDir::new("flood");
    let pace = PACE.to_string();
    let mut r = start_hover8(&dir, "", SIM_S, false, &["--realtime", &pace], &[]);
    r.wait_processes(10, Duration::from_secs(30));
    r.wait_stepping(Duration::from_secs(30));
    let t_run = Instant::now();
    let info = read_run_info(&r.out);
    let rate = RATE.to_string();
    let extra = vec!["--rate".to_string(), rate];
    let o = inject_with(&info, &info.zenoh, "uav3", 2, "garbage", 0, FLOOD_S, &extra);
    assert_eq!(o.code, Some(0), "{}", o.describe());
    let sent = inject_count(&o, "sent").unwrap_or(0);
    let achieved = inject_count(&o, "rate").unwrap_or(0) as f64;
    println!("flood: {sent} messages, {achieved:.0}/s");
    let run = r.finish(Duration::from_secs(120));
    let wall = t_run.elapsed().as_secs_f64() + 1.0; // stepping began before t_run
    assert!(
        !run.timed_out && matches!(run.code, Some(0) | Some(1)),
        "{}",
        run.describe()
    );
    let ev = read_events(&r.out);
    let s = read_summary(&r.out);
    let all = || format!("{}\n{}", show_events(&ev), run.describe());
    assert!(
        achieved >= 0.5 * RATE,
        "the flood reached {achieved:.0} msg/s of {RATE}: the test would prove little"
    );
    // The world kept pace: sim seconds per wall second, against the 4× asked.
    let rt = SIM_S / wall;
    println!("real-time factor under the flood: {rt:.2} (asked {PACE})");
    assert!(
        rt >= PACE / 2.0,
        "real-time factor {rt:.2} < {}: {}",
        PACE / 2.0,
        all()
    );
    // Every message the world saw was dropped and counted; the log stayed small.
    let dropped = metric(&s, "messages_dropped");
    println!("dropped {dropped} of {sent}");
    assert!(dropped > 0.0, "the world saw the flood: {}", all());
    assert!(dropped <= sent as f64, "{dropped} > {sent}");
    // Random bytes: a wrong version byte mostly, else malformed.
    let logged = count(&ev, "message_dropped", "cmd_malformed")
        + count(&ev, "message_dropped", "cmd_wrong_version");
    assert_eq!(
        logged as f64,
        dropped,
        "events.log's counts add up to the summary's: {}",
        all()
    );
    let log = std::fs::metadata(r.out.join("events.log")).map_or(0, |m| m.len());
    println!("events.log: {log} bytes");
    assert!(log < 1_000_000, "events.log is {log} bytes");
    // uav3's real commands still got through, and the leader was never silent.
    assert_eq!(metric(&s, "agents_alive"), 8.0, "{}", all());
    for e in &ev {
        assert!(
            !(e.is("agent_hung", "uav3") || e.is("agent_lost", "uav3")),
            "uav3 was cut off by the flood: {}",
            all()
        );
    }
    let silent = metric(&s, "leader_silent_ticks");
    println!(
        "leader silent in {silent} of {} ticks",
        (SIM_S / 0.01) as u64
    );
    assert_eq!(count(&ev, "leader_silent", "") as f64, silent, "{}", all());
    // Never: the leader answers with a preview LEADER_PREVIEW ticks ahead, so a starved leader
    // process still leaves the world its samples (0 of 4000 measured, twice; 164-230 before
    // the preview; 1 with a busy loop on one of the two cores beside the run).
    assert_eq!(
        silent,
        0.0,
        "the leader was silent in {silent} ticks: {}",
        all()
    );
    assert_eq!(metric(&s, "commands_rejected"), 0.0, "{}", all());
    assert_stays_in_formation(&r.out, "uav3", 10.0);
}

#[test]
fn secure_flood_never_reaches_the_world() {
    let _g = heavy_lock();
    let dir = TempDir::new("flood-secure");
    let pace = PACE.to_string();
    let mut r = start_hover8(
        &dir,
        "",
        SIM_S,
        false,
        &["--realtime", &pace, "--secure"],
        &[],
    );
    r.wait_processes(10, Duration::from_secs(30));
    r.wait_stepping(Duration::from_secs(30));
    let info = read_run_info(&r.out);
    let extra = vec!["--rate".to_string(), RATE.to_string()];
    let o = inject_with(&info, &info.zenoh, "uav3", 2, "garbage", 0, 2.0, &extra);
    assert_eq!(o.code, Some(0), "{}", o.describe());
    assert!(
        o.stdout.contains("connect_refused"),
        "a flooder without credentials is refused: {}",
        o.describe()
    );
    let run = r.finish(Duration::from_secs(120));
    assert!(
        !run.timed_out && matches!(run.code, Some(0) | Some(1)),
        "{}",
        run.describe()
    );
    let s = read_summary(&r.out);
    assert_eq!(
        metric(&s, "messages_dropped"),
        0.0,
        "nothing reached the world"
    );
    assert_eq!(metric(&s, "commands_unauthenticated"), 0.0);
}
