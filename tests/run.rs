//! `skein run` as a user runs it (SPEC §9): the distributed hover8 demo with recording and
//! plots writes every output file in the documented format; and killing an agent mid-run is a
//! fault the run survives.

mod common;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use common::{heavy_lock, read_processes, run, skein, wait, TempDir};

const SCN: &str = "scenarios/demo/hover8.toml";

fn ids() -> Vec<String> {
    let mut v = vec!["world".to_string(), "leader".to_string()];
    v.extend((1..=8).map(|i| format!("uav{i}")));
    v
}

fn is_num(s: &str) -> bool {
    !s.is_empty() && s.parse::<f64>().is_ok_and(f64::is_finite)
}

/// Check one `events.log` line against `t=<sim s> wall_ms=<unix ms> <event> <details>`;
/// returns (t, event, details).
fn parse_event(line: &str) -> (f64, String, String) {
    let mut parts = line.splitn(4, ' ');
    let t = parts
        .next()
        .and_then(|s| s.strip_prefix("t="))
        .unwrap_or_else(|| panic!("no t= in {line:?}"));
    assert!(is_num(t), "t is a number in {line:?}");
    let w = parts
        .next()
        .and_then(|s| s.strip_prefix("wall_ms="))
        .unwrap_or_else(|| panic!("no wall_ms= in {line:?}"));
    let wall: u128 = w
        .parse()
        .unwrap_or_else(|_| panic!("wall_ms is an integer in {line:?}"));
    assert!(wall > 1_500_000_000_000, "wall_ms is unix ms in {line:?}");
    let ev = parts
        .next()
        .unwrap_or_else(|| panic!("no event in {line:?}"));
    assert!(
        !ev.is_empty() && ev.chars().all(|c| c.is_ascii_lowercase() || c == '_'),
        "event name in {line:?}"
    );
    (
        t.parse().unwrap(),
        ev.to_string(),
        parts.next().unwrap_or("").to_string(),
    )
}

fn events(dir: &Path) -> Vec<(f64, String, String)> {
    let text = std::fs::read_to_string(dir.join("events.log")).expect("events.log");
    text.lines().map(parse_event).collect()
}

fn summary(dir: &Path) -> toml::Table {
    common::read_summary(dir)
}

/// `[metrics]` are numbers; every `[criteria]` entry has value, limit and pass. Returns
/// whether every criterion passed.
fn check_summary(s: &toml::Table) -> bool {
    let m = s
        .get("metrics")
        .and_then(|v| v.as_table())
        .expect("[metrics] table");
    assert!(!m.is_empty(), "[metrics] is empty");
    for (k, v) in m {
        assert!(
            v.is_float() || v.is_integer(),
            "metric {k} = {v} is a number"
        );
    }
    let c = s
        .get("criteria")
        .and_then(|v| v.as_table())
        .expect("[criteria] table");
    assert!(!c.is_empty(), "[criteria] is empty (hover8 lists three)");
    let mut all = true;
    for (k, v) in c {
        let t = v
            .as_table()
            .unwrap_or_else(|| panic!("criterion {k} is a table"));
        for f in ["value", "limit"] {
            let x = t.get(f).unwrap_or_else(|| panic!("criterion {k} has {f}"));
            assert!(
                x.is_float() || x.is_integer(),
                "criterion {k}.{f} is a number"
            );
        }
        all &= t
            .get("pass")
            .and_then(|p| p.as_bool())
            .unwrap_or_else(|| panic!("criterion {k}.pass is a bool"));
    }
    all
}

fn metric(s: &toml::Table, k: &str) -> f64 {
    let v = &s["metrics"][k];
    v.as_float()
        .or(v.as_integer().map(|i| i as f64))
        .unwrap_or_else(|| panic!("metric {k}"))
}

fn process_exists(pid: i64) -> bool {
    // Signal 0: existence check only.
    unsafe { libc::kill(pid as libc::pid_t, 0) == 0 }
}

#[test]
fn hover8_distributed_with_recording() {
    let _g = heavy_lock();
    let dir = TempDir::new("run-hover8");
    let d = dir.path().display().to_string();
    let o = run(
        &["run", SCN, "--duration", "20", "--out", &d],
        Duration::from_secs(120),
    );
    let ctx = || o.describe();
    assert!(!o.timed_out, "run timed out: {}", ctx());
    assert!(
        matches!(o.code, Some(0) | Some(1)),
        "exit 0 or 1: {}",
        ctx()
    );
    assert!(!o.stderr.contains("panicked"), "{}", ctx());
    assert!(
        o.stdout.contains("summary"),
        "stdout has the summary: {}",
        ctx()
    );

    // summary.toml, and the exit code follows the criteria.
    let s = summary(dir.path());
    let all = check_summary(&s);
    assert_eq!(o.code == Some(0), all, "exit code vs criteria: {}", ctx());
    assert_eq!(metric(&s, "agents_alive"), 8.0);
    for (k, v) in s["criteria"].as_table().unwrap() {
        let word = if v["pass"].as_bool().unwrap() {
            "PASS"
        } else {
            "FAIL"
        };
        assert!(
            o.stdout.contains(&format!("[{word}] {k}")),
            "stdout lists criterion {k}: {}",
            ctx()
        );
    }

    // processes.toml: world, leader, uav1..uav8 with distinct pids, all gone after the run.
    let procs = read_processes(&dir.join("processes.toml"))
        .expect("processes.toml parses with integer pids");
    let mut got: Vec<String> = procs.iter().map(|(k, _)| k.clone()).collect();
    let mut want = ids();
    got.sort();
    want.sort();
    assert_eq!(got, want, "processes.toml entries");
    let mut pids: Vec<i64> = procs.iter().map(|&(_, p)| p).collect();
    assert!(pids.iter().all(|&p| p > 1), "{procs:?}");
    pids.sort();
    pids.dedup();
    assert_eq!(pids.len(), 10, "distinct pids: {procs:?}");
    for (id, pid) in &procs {
        assert!(
            !process_exists(*pid),
            "{id} (pid {pid}) still running after the launcher exited"
        );
    }

    // events.log: SPEC §9 format on every line; every agent joined.
    let ev = events(dir.path());
    for id in ids().iter().skip(2) {
        assert!(
            ev.iter()
                .any(|(_, e, d)| e == "agent_joined"
                    && d.split_whitespace().next() == Some(id.as_str())),
            "agent_joined {id} in events.log: {ev:?}"
        );
    }
    assert!(
        !ev.iter().any(|(_, e, _)| e == "agent_lost"),
        "no agent lost: {ev:?}"
    );

    // metrics.csv: header, then one row per tick with as many columns.
    let m = std::fs::read_to_string(dir.join("metrics.csv")).expect("metrics.csv");
    let mut lines = m.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    for c in ["tick", "t", "uav1.x", "uav8.z", "uav3.alive"] {
        assert!(header.contains(&c), "metrics.csv header has {c}");
    }
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), 2000, "20 s at control_dt 0.01");
    for (k, r) in rows.iter().enumerate() {
        let f: Vec<&str> = r.split(',').collect();
        assert_eq!(f.len(), header.len(), "row {k} width");
        assert_eq!(f[0], k.to_string(), "row {k} tick");
    }

    // recording.rrd, non-trivial; rerun can read it.
    let rrd = dir.join("recording.rrd");
    let size = std::fs::metadata(&rrd)
        .map(|m| m.len())
        .expect("recording.rrd exists");
    assert!(size > 100_000, "recording.rrd is only {size} bytes");
    {
        let (text, chunks, paths) = common::rrd_stats(&rrd);
        assert!(chunks > 0, "num_chunks = {chunks}");
        assert!(paths >= 10, "num_entity_paths = {paths}");
        for id in ["uav1", "uav8"] {
            assert!(
                text.contains(id),
                "recording has entities for {id}:\n{text}"
            );
        }
    }

    // Plots: written by the run, and again by `skein plot`.
    let pngs = |p: &Path| -> Vec<PathBuf> {
        std::fs::read_dir(p)
            .map(|r| {
                r.filter_map(|e| e.ok().map(|e| e.path()))
                    .filter(|p| p.extension().is_some_and(|x| x == "png"))
                    .collect()
            })
            .unwrap_or_default()
    };
    assert!(
        !pngs(&dir.join("plots")).is_empty(),
        "the run wrote plots/*.png"
    );
    std::fs::remove_dir_all(dir.join("plots")).unwrap();
    let o = run(&["plot", &d], Duration::from_secs(60));
    assert_eq!(o.code, Some(0), "skein plot: {}", o.describe());
    let files = pngs(&dir.join("plots"));
    assert!(
        !files.is_empty(),
        "skein plot wrote no PNGs: {}",
        o.describe()
    );
    for f in &files {
        let bytes = std::fs::read(f).unwrap();
        assert!(bytes.len() > 1000, "{} is tiny", f.display());
        assert_eq!(
            &bytes[..8],
            b"\x89PNG\r\n\x1a\n",
            "{} is a PNG",
            f.display()
        );
    }
}

/// SIGKILL one agent mid-run: the world notices (`agent_lost uav3`), finishes the run with 7
/// agents, and the launcher exits.
///
/// The brief's `--duration 30` with a kill at ~3 s of wall time doesn't work here: lockstep
/// hover8 runs ~25x faster than real time, so 30 s are over in about a second. The run is
/// 60 s long and the kill comes once the world has visibly started stepping (metrics.csv
/// has rows), which is mid-run on any machine.
#[test]
fn kill_agent_mid_run() {
    let _g = heavy_lock();
    let dir = TempDir::new("run-fault");
    let d = dir.path().display().to_string();
    let t0 = Instant::now();
    let child = skein(&[
        "run",
        SCN,
        "--duration",
        "60",
        "--no-plots",
        "--no-recording",
        "--out",
        &d,
    ])
    .spawn()
    .expect("spawn skein run");
    let launcher_pid = child.id();

    // processes.toml is written as soon as the children start; wait for all 10.
    let ptoml = dir.join("processes.toml");
    let procs = loop {
        if let Some(p) = read_processes(&ptoml).filter(|p| p.len() == 10) {
            break p;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "processes.toml never had 10 entries"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    let uav3 = procs
        .iter()
        .find(|(k, _)| k == "uav3")
        .expect("uav3 in processes.toml")
        .1;

    // Wait until the world is stepping (metrics.csv has data rows; it is flushed every 0.5 s).
    let since = Instant::now();
    while since.elapsed() < Duration::from_secs(10) {
        let rows =
            std::fs::read_to_string(dir.join("metrics.csv")).map_or(0, |m| m.lines().count());
        if rows > 2 {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(
        process_exists(uav3),
        "uav3 (pid {uav3}) is running before the kill"
    );
    let rc = unsafe { libc::kill(uav3 as libc::pid_t, libc::SIGKILL) };
    assert_eq!(rc, 0, "kill -9 {uav3}");

    let o = wait(child, Duration::from_secs(60).saturating_sub(t0.elapsed()));
    if o.timed_out {
        // Don't leave the run's children behind.
        for (_, pid) in &procs {
            unsafe { libc::kill(*pid as libc::pid_t, libc::SIGKILL) };
        }
    }
    assert!(
        !o.timed_out,
        "launcher {launcher_pid} did not exit within 60 s: {}",
        o.describe()
    );
    assert!(matches!(o.code, Some(0) | Some(1)), "{}", o.describe());
    assert!(!o.stderr.contains("panicked"), "{}", o.describe());

    let ev = events(dir.path());
    let lost: Vec<_> = ev.iter().filter(|(_, e, _)| e == "agent_lost").collect();
    assert_eq!(lost.len(), 1, "exactly one agent_lost: {ev:?}");
    assert_eq!(
        lost[0].2.split_whitespace().next(),
        Some("uav3"),
        "agent_lost uav3: {ev:?}"
    );
    let t_lost = lost[0].0;
    assert!(
        t_lost > 0.0 && t_lost < 60.0,
        "lost mid-run, at t = {t_lost}"
    );
    assert!(
        ev.iter().any(|(_, e, _)| e == "world_finished"),
        "world finished: {ev:?}"
    );

    let s = summary(dir.path());
    check_summary(&s);
    assert_eq!(metric(&s, "agents_alive"), 7.0, "agents_alive");
    assert!(
        metric(&s, "sim_time_s") >= 60.0 - 1e-9,
        "the run went to the end"
    );

    // metrics.csv: every tick present; uav3.alive drops to 0 and stays there, others stay 1.
    let m = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    let mut lines = m.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |c: &str| {
        header
            .iter()
            .position(|h| *h == c)
            .unwrap_or_else(|| panic!("column {c}"))
    };
    let (a3, a4, tc) = (col("uav3.alive"), col("uav4.alive"), col("t"));
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 6000, "one row per tick");
    let alive = |r: &Vec<&str>, c: usize| r[c].parse::<f64>().unwrap() != 0.0;
    let first_dead = rows
        .iter()
        .position(|r| !alive(r, a3))
        .expect("uav3.alive goes to 0");
    assert!(
        rows[first_dead..].iter().all(|r| !alive(r, a3)),
        "uav3 stays lost"
    );
    assert!(rows.iter().all(|r| alive(r, a4)), "uav4 alive throughout");
    let t_dead: f64 = rows[first_dead][tc].parse().unwrap();
    assert!(
        (t_dead - t_lost).abs() < 0.05,
        "metrics loss at {t_dead}, event at {t_lost}"
    );

    for (id, pid) in &procs {
        assert!(!process_exists(*pid), "{id} (pid {pid}) still running");
    }
}

/// `--realtime F` paces the world to F× wall time instead of lockstep: a 3 s scenario at
/// F = 2 takes at least 1.5 s of tick loop, never runs faster than asked, and still finishes
/// with every agent flying.
#[test]
fn realtime_mode_paces_to_the_wall_clock() {
    let _g = heavy_lock();
    let dir = TempDir::new("realtime");
    let out = dir.join("rt");
    let o = run(
        &[
            "run",
            "scenarios/demo/hover8.toml",
            "--realtime",
            "2",
            "--duration",
            "3",
            "--no-plots",
            "--no-recording",
            "--out",
            out.to_str().unwrap(),
        ],
        Duration::from_secs(60),
    );
    assert!(
        !o.timed_out && matches!(o.code, Some(0) | Some(1)),
        "{}",
        o.describe()
    );
    let s = common::read_summary(&out);
    let m = s["metrics"].as_table().unwrap();
    let rt = m["realtime_factor"].as_float().unwrap();
    // The factor includes start-up in the wall time, so it can only be below the target.
    assert!(rt <= 2.05, "paced run went faster than 2x real time: {rt}");
    assert!(rt > 1.0, "paced run far slower than asked: {rt}");
    assert_eq!(m["ticks"].as_float().unwrap(), 300.0);
    assert_eq!(m["agents_alive"].as_float().unwrap(), 8.0);
}

/// A `metrics.csv` that cannot be written (here: a link to /dev/full, a disk that is full)
/// must not end a run with exit 0, in-process or distributed, and the error names the file.
#[test]
fn a_metrics_write_error_fails_the_run() {
    let _g = heavy_lock();
    for mode in [Some("--inproc"), None] {
        let dir = TempDir::new("full-disk");
        std::fs::create_dir_all(dir.path()).unwrap();
        std::os::unix::fs::symlink("/dev/full", dir.join("metrics.csv")).unwrap();
        let o = dir.path().display().to_string();
        let mut args = vec![
            "run",
            SCN,
            "--duration",
            "2",
            "--no-plots",
            "--no-recording",
        ];
        args.extend(["--out", &o]);
        args.extend(mode);
        let out = run(&args, Duration::from_secs(60));
        assert!(
            !matches!(out.code, Some(0)),
            "{mode:?}: a run with an unwritable metrics.csv exited 0: {}",
            out.describe()
        );
        assert!(
            out.stderr.contains("metrics.csv") || out.stdout.contains("metrics.csv"),
            "{mode:?}: the error names metrics.csv: {}",
            out.describe()
        );
    }
}

/// `[world] terrain`: a height field raises the ground; vehicles spawned "on the ground" rest
/// on it (5 m up here), and a malformed height field is refused naming the file and field.
#[test]
fn terrain_raises_the_ground() {
    let d = TempDir::new("terrain");
    let t = d.write(
        "hill.toml",
        "origin = [-50.0, -50.0]\nspacing = 100.0\nheights = [[5.0, 5.0], [5.0, 5.0]]\n",
    );
    let edit = format!("ground = true\nterrain = {:?}", t.display().to_string());
    let p = common::scenario_variant(&d, SCN, "hill-run.toml", &[("ground = true", &edit)]);
    let out = d.join("out");
    let o = common::run_inproc(&p, &out, Some("1"));
    assert!(matches!(o.code, Some(0) | Some(1)), "{}", o.describe());
    let m = common::Metrics::read(&out);
    let z0 = m.column("uav1.z")[0];
    assert!(
        (z0 + 5.0).abs() < 0.01,
        "uav1 starts on the 5 m ground: z = {z0}"
    );
    let bad = d.write(
        "bad-hill.toml",
        "origin = [0.0, 0.0]\nspacing = 10.0\nheights = [[1.0, 2.0], [3.0]]\n",
    );
    let edit = format!("ground = true\nterrain = {:?}", bad.display().to_string());
    let p = common::scenario_variant(&d, SCN, "bad.toml", &[("ground = true", &edit)]);
    let o = run(
        &["check", &p.display().to_string()],
        Duration::from_secs(30),
    );
    assert_eq!(o.code, Some(2), "{}", o.describe());
    assert!(
        o.stderr.contains("bad-hill.toml") && o.stderr.contains("heights"),
        "{}",
        o.stderr
    );
}
