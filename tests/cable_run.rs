//! `skein run` on the shipped cable scenarios (short horizons; the 1000 s runs are the
//! scenarios themselves), and bad cable scenario input.

mod common;

use std::time::Duration;

use common::{run, TempDir};

fn summary(dir: &TempDir) -> toml::Table {
    let text = std::fs::read_to_string(dir.join("summary.toml")).expect("summary.toml");
    text.parse().expect("summary.toml parses")
}

fn metric(t: &toml::Table, k: &str) -> f64 {
    t["metrics"][k]
        .as_float()
        .unwrap_or_else(|| panic!("metric {k} missing"))
}

/// The exit code agrees with the criteria table.
fn code_matches_criteria(t: &toml::Table, code: Option<i32>) {
    let all = t["criteria"]
        .as_table()
        .expect("criteria")
        .values()
        .all(|c| c["pass"].as_bool() == Some(true));
    assert_eq!(code, Some(if all { 0 } else { 1 }));
}

#[test]
fn catenary_scenario_passes_and_errors_shrink_with_n() {
    let dir = TempDir::new("cable-catenary");
    let out = run(
        &[
            "run",
            "scenarios/cable/catenary.toml",
            "--out",
            dir.path().to_str().unwrap(),
        ],
        Duration::from_secs(60),
    );
    assert_eq!(out.code, Some(0), "{}", out.describe());
    let t = summary(&dir);
    code_matches_criteria(&t, out.code);
    for case in 0..3 {
        let e: Vec<f64> = [20, 30, 40]
            .iter()
            .map(|n| metric(&t, &format!("case{case}_n{n}_shape_err_m")))
            .collect();
        assert!(e[0] > e[1] && e[1] > e[2], "case {case}: {e:?}");
        let te: Vec<f64> = [20, 30, 40]
            .iter()
            .map(|n| metric(&t, &format!("case{case}_n{n}_end_tension_err_rel")))
            .collect();
        assert!(te[0] > te[1] && te[1] > te[2], "case {case}: {te:?}");
    }
    let csv = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    // 3 cases × (21 + 31 + 41 joints) + header.
    assert_eq!(csv.lines().count(), 1 + 3 * (21 + 31 + 41));
    assert!(dir.join("plots/catenary_shape_case0.png").exists());
}

#[test]
fn vi_single_short_run_keeps_invariants() {
    let dir = TempDir::new("cable-single");
    let out = run(
        &[
            "run",
            "scenarios/cable/vi-single.toml",
            "--duration",
            "5",
            "--no-plots",
            "--out",
            dir.path().to_str().unwrap(),
        ],
        Duration::from_secs(120),
    );
    assert!(matches!(out.code, Some(0 | 1)), "{}", out.describe());
    let t = summary(&dir);
    code_matches_criteria(&t, out.code);
    assert!(metric(&t, "vi_q_norm_err_max") < 1e-13);
    assert!(metric(&t, "rk4_q_norm_err_max") > 1e3 * metric(&t, "vi_q_norm_err_max"));
    assert!(metric(&t, "vi_momentum_drift_rel") < 1e-9);
    assert!(metric(&t, "vi_energy_drift_rel") < 2e-6);
    assert_eq!(metric(&t, "vi_diverged"), 0.0);
    let csv = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 500, "one row per 10 ms");
    assert!(csv.lines().next().unwrap().starts_with("t,vi_energy_rel,"));
    let (_, chunks, _) = common::rrd_stats(&dir.join("recording.rrd"));
    assert!(chunks > 0, "recording.rrd: num_chunks = {chunks}");
}

#[test]
fn vi_coop3_short_run_keeps_the_payload_on_axis() {
    let dir = TempDir::new("cable-coop3");
    let out = run(
        &[
            "run",
            "scenarios/cable/vi-coop3.toml",
            "--duration",
            "3",
            "--no-plots",
            "--no-recording",
            "--out",
            dir.path().to_str().unwrap(),
        ],
        Duration::from_secs(120),
    );
    assert!(matches!(out.code, Some(0 | 1)), "{}", out.describe());
    let t = summary(&dir);
    code_matches_criteria(&t, out.code);
    assert!(metric(&t, "vi_q_norm_err_max") < 1e-13);
    assert!(
        metric(&t, "vi_payload_horizontal_max_m") < 1e-9,
        "symmetric: payload stays on the axis"
    );
    // Over 3 s nothing diverges yet, so the RK4 criterion must fail: exit 1.
    assert_eq!(metric(&t, "rk4_diverged"), 0.0);
    assert_eq!(out.code, Some(1));
}

#[test]
fn bad_cable_scenarios_exit_2_naming_file_line_and_field() {
    let dir = TempDir::new("cable-bad");
    let cases = [
        ("kind = \"cable\"\nname = \"x\"\nmodel = \"slung\"\nduration = 1.0\nh = -0.001\nintegrators = [\"vi\"]\n", "h", 5),
        ("kind = \"cable\"\nname = \"x\"\nmodel = \"pendulum\"\n", "model", 3),
        ("kind = \"cable\"\nname = \"x\"\nmodel = \"slung\"\nduration = 1.0\nh = 0.001\ncontrol_dt = 0.0015\nintegrators = [\"vi\"]\n", "control_dt", 6),
        ("kind = \"cable\"\nname = \"x\"\nmodel = \"catenary\"\n\n[[catenary]]\nstart = [0.0, 0.0, 0.0]\nend = [1.0, 0.0, 0.0]\nlength = nan\nmass = 0.1\nlinks = [10]\n", "catenary[0].length", 8),
        ("kind = \"cable\"\nname = \"x\"\nmodel = \"catenary\"\n\n[[catenary]]\nstart = [0.0, 0.0, 0.0]\nend = [1.0, 0.0, 0.0]\nlength = 2.0\nmass = 0.1\nlinks = [10]\n\n[criteria]\nc = { metric = \"no_such_metric\", max = 1.0 }\n", "criteria.c.metric", 13),
    ];
    for (i, (src, field, line)) in cases.iter().enumerate() {
        let p = dir.write(&format!("bad{i}.toml"), src);
        let out = run(
            &[
                "run",
                p.to_str().unwrap(),
                "--out",
                dir.join(format!("o{i}")).to_str().unwrap(),
            ],
            Duration::from_secs(30),
        );
        assert_eq!(out.code, Some(2), "case {i}: {}", out.describe());
        let needle = format!("bad{i}.toml:{line}: field `{field}`");
        assert!(
            out.stderr.contains(&needle),
            "case {i}: want {needle:?} in {}",
            out.stderr
        );
    }
}

/// Wait until the world of a distributed cable run reports every agent up, then return the
/// run's pids by id.
fn wait_running(dir: &TempDir, timeout: Duration) -> Vec<(String, i64)> {
    let t0 = std::time::Instant::now();
    loop {
        let log = std::fs::read_to_string(dir.join("logs/world.log")).unwrap_or_default();
        if log.contains("all agents up; running") {
            if let Some(p) = common::read_processes(&dir.join("processes.toml")) {
                return p;
            }
        }
        assert!(t0.elapsed() < timeout, "run did not start: {log}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn kill9(pid: i64) {
    let st = std::process::Command::new("kill")
        .args(["-9", &pid.to_string()])
        .status()
        .expect("kill");
    assert!(st.success(), "kill -9 {pid}");
}

/// The vehicles are agent processes; `--inproc` runs the same flight software from the same
/// loop, so both give the same metrics.csv bit for bit.
#[test]
fn distributed_and_inproc_cable_runs_are_bit_identical() {
    let _g = common::heavy_lock();
    for (scn, n_agents) in [
        ("scenarios/cable/vi-single.toml", 1),
        ("scenarios/cable/vi-coop3.toml", 3),
    ] {
        let dist = TempDir::new("cable-dist");
        let inp = TempDir::new("cable-inproc");
        for (dir, extra) in [(&dist, None), (&inp, Some("--inproc"))] {
            let mut args = vec![
                "run",
                scn,
                "--duration",
                "2",
                "--no-plots",
                "--no-recording",
                "--out",
                dir.path().to_str().unwrap(),
            ];
            args.extend(extra);
            let out = run(&args, Duration::from_secs(120));
            assert!(matches!(out.code, Some(0 | 1)), "{}", out.describe());
            code_matches_criteria(&summary(dir), out.code);
        }
        let a = std::fs::read(dist.join("metrics.csv")).unwrap();
        let b = std::fs::read(inp.join("metrics.csv")).unwrap();
        assert!(
            a == b,
            "{scn}: metrics.csv differ between distributed and --inproc"
        );
        let procs = common::read_processes(&dist.join("processes.toml")).expect("processes");
        let agents: Vec<&str> = procs
            .iter()
            .map(|(id, _)| id.as_str())
            .filter(|id| id.starts_with("uav"))
            .collect();
        assert_eq!(agents.len(), n_agents, "{procs:?}");
        let t = summary(&dist);
        assert_eq!(metric(&t, "control_ticks"), 200.0, "2 s at 10 ms");
        assert_eq!(metric(&t, "commands_held"), 0.0);
        assert!(t["info"]["execution"]
            .as_str()
            .unwrap()
            .starts_with("distributed"));
        assert!(!inp.join("processes.toml").exists());
    }
}

/// Killing a cable agent mid-run: the world sees its token vanish, logs agent_lost, holds its
/// last command and finishes the run.
#[test]
fn killed_cable_agent_is_lost_and_the_run_completes() {
    let _g = common::heavy_lock();
    let dir = TempDir::new("cable-kill-agent");
    let child = common::skein(&[
        "run",
        "scenarios/cable/vi-coop3.toml",
        "--duration",
        "60",
        "--no-plots",
        "--no-recording",
        "--out",
        dir.path().to_str().unwrap(),
    ])
    .spawn()
    .expect("spawn");
    let procs = wait_running(&dir, Duration::from_secs(60));
    std::thread::sleep(Duration::from_millis(300));
    let uav2 = procs.iter().find(|(id, _)| id == "uav2").expect("uav2").1;
    kill9(uav2);
    let out = common::wait(child, Duration::from_secs(180));
    assert!(!out.timed_out, "{}", out.describe());
    assert!(matches!(out.code, Some(0 | 1)), "{}", out.describe());
    let events = std::fs::read_to_string(dir.join("events.log")).unwrap();
    assert!(events.contains("agent_lost uav2"), "{events}");
    assert!(!events.contains("agent_lost uav1"), "{events}");
    let t = summary(&dir);
    code_matches_criteria(&t, out.code);
    assert_eq!(metric(&t, "control_ticks"), 6000.0);
    let held = metric(&t, "commands_held");
    assert!(held > 0.0 && held < 6000.0, "held {held}");
    let csv = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 6000, "the run went to the end");
}

/// Killing the world of a cable run: the agents see its token vanish and exit by themselves.
#[test]
fn killed_cable_world_makes_agents_exit() {
    let _g = common::heavy_lock();
    let dir = TempDir::new("cable-kill-world");
    let child = common::skein(&[
        "run",
        "scenarios/cable/vi-coop3.toml",
        "--duration",
        "60",
        "--no-plots",
        "--no-recording",
        "--out",
        dir.path().to_str().unwrap(),
    ])
    .spawn()
    .expect("spawn");
    let procs = wait_running(&dir, Duration::from_secs(60));
    std::thread::sleep(Duration::from_millis(300));
    let world = procs.iter().find(|(id, _)| id == "world").expect("world").1;
    kill9(world);
    let out = common::wait(child, Duration::from_secs(60));
    assert!(!out.timed_out, "{}", out.describe());
    assert_eq!(out.code, Some(1), "no summary: {}", out.describe());
    assert!(
        !out.stderr.contains("did not exit after the world"),
        "{}",
        out.describe()
    );
    for id in ["uav1", "uav2", "uav3"] {
        let log = std::fs::read_to_string(dir.join(format!("logs/{id}.log"))).unwrap();
        assert!(log.contains("the world disappeared"), "{id}: {log}");
    }
}

/// A cable run streams its outputs: killed with SIGKILL mid-run, it leaves a `metrics.csv`
/// with the rows recorded up to about half a second before (it used to hold them all in
/// memory until the end).
#[test]
fn a_killed_cable_run_leaves_its_metrics() {
    let dir = TempDir::new("cable-kill");
    let mut child = common::skein(&[
        "run",
        "scenarios/cable/vi-coop3.toml",
        "--inproc",
        "--no-plots",
        "--no-recording",
        "--out",
        &dir.path().display().to_string(),
    ])
    .spawn()
    .expect("spawn");
    let csv = dir.join("metrics.csv");
    let t0 = std::time::Instant::now();
    let rows = |p: &std::path::Path| std::fs::read_to_string(p).map_or(0, |s| s.lines().count());
    while rows(&csv) < 200 {
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "metrics.csv never grew"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    child.kill().expect("SIGKILL");
    let _ = child.wait();
    let text = std::fs::read_to_string(&csv).unwrap();
    let n = text.lines().count();
    assert!(n >= 200, "{n} lines");
    assert!(text.starts_with("t,vi_energy_rel,"), "header first");
}
