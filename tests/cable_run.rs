//! The cable studies as ordinary runs (short horizons; the 1000 s runs are the scenarios
//! themselves): the catenary analysis, the VI-vs-RK4 invariants with RK4 as a shadow world on
//! the same commands, distributed == in-process, faults with the leader and the recording,
//! streamed outputs, and bad cable input.

mod common;

use std::time::Duration;

use common::{metric, read_summary, run, TempDir};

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
fn catenary_analysis_passes_and_errors_shrink_with_n() {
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
    let t = read_summary(dir.path());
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
    let (_, chunks, _) = common::rrd_stats(&dir.join("recording.rrd"));
    assert!(chunks > 0, "recording.rrd: num_chunks = {chunks}");
}

/// 5 s of the single slung load, distributed with its leader: the VI keeps the links unit
/// length, the momentum and the energy; RK4, on the same commands, leaves the manifold.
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
    let t = read_summary(dir.path());
    code_matches_criteria(&t, out.code);
    assert!(metric(&t, "vi_q_norm_err_max") < 1e-13);
    assert!(metric(&t, "rk4_q_norm_err_max") > 1e3 * metric(&t, "vi_q_norm_err_max"));
    assert!(metric(&t, "vi_momentum_drift_rel") < 1e-9);
    assert!(metric(&t, "vi_energy_drift_rel") < 2e-6);
    assert_eq!(metric(&t, "vi_diverged"), 0.0);
    assert_eq!(metric(&t, "commands_rejected"), 0.0);
    // No formation is flown: its metrics are left out, not reported as 0.
    assert!(t["metrics"].get("final_formation_error").is_none());
    let m = common::Metrics::read(dir.path());
    assert_eq!(m.rows.len(), 500, "one row per 10 ms tick");
    let e = m.column("vi_energy_rel");
    assert!(e.iter().all(|v| v.abs() < 2e-6), "VI energy error bounded");
    assert!(e[0] == 0.0, "the first sample is the start: {}", e[0]);
    let (_, chunks, _) = common::rrd_stats(&dir.join("recording.rrd"));
    assert!(chunks > 0, "recording.rrd: num_chunks = {chunks}");
    let procs = std::fs::read_to_string(dir.join("processes.toml")).unwrap();
    assert!(
        procs.contains("leader = ") && procs.contains("uav1 = "),
        "{procs}"
    );
    assert!(
        procs.contains("# uav1: multirotor (lumped, open loop)"),
        "{procs}"
    );
}

#[test]
fn vi_coop3_short_run_keeps_the_payload_on_axis() {
    let d = TempDir::new("cable-coop3");
    let out = common::run_inproc(
        &common::root().join("scenarios/cable/vi-coop3.toml"),
        d.path(),
        Some("3"),
    );
    let t = read_summary(d.path());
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

/// The vehicles are agent processes; `--inproc` runs the same flight software from the same
/// loop, so both give the same metrics.csv bit for bit (2 s of each multi-vehicle study).
#[test]
fn distributed_and_inproc_cable_runs_are_bit_identical() {
    let _g = common::heavy_lock();
    for shipped in [
        "scenarios/cable/vi-coop3.toml",
        "scenarios/cable/vi-rigid4.toml",
    ] {
        let d = TempDir::new("cable-short");
        // 2 s; the criteria are for the full run, so keep only one that holds over 2 s.
        let src = std::fs::read_to_string(common::root().join(shipped)).unwrap();
        // `[criteria]` is the files' last section.
        let rules = src.find("[criteria]").unwrap();
        let block = src[rules..].to_string();
        let p = common::scenario_variant(
            &d,
            shipped,
            "short.toml",
            &[
                ("duration = ", "duration = 2.0 # was "),
                (
                    &block,
                    "[criteria]\nvi_unit_links = { metric = \"vi_q_norm_err_max\", max = 1e-12 }",
                ),
            ],
        );
        let (a, _b, _) = common::distributed_equals_inproc(&p.display().to_string(), "cable");
        let t = read_summary(a.path());
        assert_eq!(metric(&t, "ticks"), 200.0, "2 s at 10 ms");
        assert_eq!(metric(&t, "late_commands"), 0.0);
    }
}

/// A cable study is an ordinary run: a scheduled kill of one vehicle's agent is detected
/// (its thrust is held, `on_agent_loss = "hold_last"`), a scheduled restart rejoins, the
/// leader runs throughout, and the recording is readable. The physics does not depend on
/// the outage: the held command is the open-loop law's own.
#[test]
fn cable_study_agent_killed_and_restarted() {
    let _g = common::heavy_lock();
    let d = TempDir::new("cable-fault");
    let p = common::scenario_variant(
        &d,
        "scenarios/cable/vi-coop3.toml",
        "fault.toml",
        &[(
            "[criteria]",
            "[[faults]]\nat = 4.0\nkill = \"uav2\"\n\n[[faults]]\nat = 5.0\nrestart = \"uav2\"\n\n[criteria]",
        )],
    );
    let out = d.join("run");
    let o = run(
        &[
            "run",
            &p.display().to_string(),
            "--no-plots",
            "--realtime",
            "2",
            "--duration",
            "10",
            "--out",
            &out.display().to_string(),
        ],
        Duration::from_secs(120),
    );
    assert!(matches!(o.code, Some(0) | Some(1)), "{}", o.describe());
    let ev = std::fs::read_to_string(out.join("events.log")).unwrap();
    assert!(ev.contains("agent_lost uav2"), "{ev}");
    assert!(!ev.contains("agent_lost uav1"), "{ev}");
    let joined = ev
        .lines()
        .filter(|l| l.contains("agent_joined uav2"))
        .count();
    assert_eq!(
        joined, 2,
        "uav2 joined at the start and after its restart:\n{ev}"
    );
    assert!(ev.contains("leader_joined"), "{ev}");
    let t = read_summary(&out);
    assert_eq!(metric(&t, "ticks"), 1000.0, "the run went to the end");
    assert!(metric(&t, "vi_q_norm_err_max") < 1e-12);
    assert!(
        metric(&t, "vi_payload_horizontal_max_m") < 1e-9,
        "held thrust = the law's own"
    );
    let (_, chunks, _) = common::rrd_stats(&out.join("recording.rrd"));
    assert!(chunks > 0, "recording.rrd: num_chunks = {chunks}");
}

/// A cable run streams its outputs: killed with SIGKILL mid-run, it leaves a `metrics.csv`
/// with the rows recorded up to about half a second before.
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
    let header = text.lines().next().unwrap();
    assert!(
        header.starts_with("tick,t,") && header.contains(",vi_energy_rel,"),
        "{header}"
    );
}

/// Bad cable input exits 2 naming the file, line and field.
#[test]
fn bad_cable_scenarios_exit_2_naming_file_line_and_field() {
    let dir = TempDir::new("cable-bad");
    let shipped = "scenarios/cable/vi-coop3.toml";
    for (i, (from, to, field)) in [
        (
            "compare = [\"rk4\"]",
            "compare = [\"euler\"]",
            "cable_teams[0].compare",
        ),
        (
            "payload = { mass = 0.5 }",
            "payload = { mass = 0.5, side = 1.0 }",
            "cable_teams[0].payload.side",
        ),
        (
            "elevation_deg = 30.0",
            "elevation_deg = 120.0",
            "cable_teams[0].elevation_deg",
        ),
        (
            "vehicles = [\"uav1\", \"uav2\", \"uav3\"]",
            "vehicles = [\"uav1\", \"uav2\"]",
            "nodes.uav3.flight",
        ),
        (
            "vehicles = [\"uav1\", \"uav2\", \"uav3\"]",
            "vehicles = [\"uav1\", \"uav2\", \"uav9\"]",
            "cable_teams[0].vehicles",
        ),
    ]
    .iter()
    .enumerate()
    {
        let p = common::scenario_variant(&dir, shipped, &format!("bad{i}.toml"), &[(from, to)]);
        common::assert_check_fails(&p, field);
    }
    let cases = [
        ("name = \"x\"\n\n[[analysis.catenary]]\nstart = [0.0, 0.0, 0.0]\nend = [1.0, 0.0, 0.0]\nlength = nan\nmass = 0.1\nlinks = [10]\n", "analysis.catenary[0].length", 6),
        ("name = \"x\"\n\n[[analysis.catenary]]\nstart = [0.0, 0.0, 0.0]\nend = [1.0, 0.0, 0.0]\nlength = 2.0\nmass = 0.1\nlinks = [10]\n\n[criteria]\nc = { metric = \"m\" }\n", "criteria.c", 11),
    ];
    for (i, (src, field, line)) in cases.iter().enumerate() {
        let p = dir.write(&format!("an{i}.toml"), src);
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
        let needle = format!("an{i}.toml:{line}: field `{field}`");
        assert!(
            out.stderr.contains(&needle),
            "case {i}: want {needle:?} in {}",
            out.stderr
        );
    }
    // A rule on a metric the analysis does not produce fails (no data is no pass).
    let p = dir.write(
        "an_nodata.toml",
        "name = \"x\"\n\n[[analysis.catenary]]\nstart = [0.0, 0.0, 0.0]\nend = [1.0, 0.0, 0.0]\nlength = 2.0\nmass = 0.1\nlinks = [10]\n\n[criteria]\nc = { metric = \"no_such_metric\", max = 1.0 }\n",
    );
    let o = dir.join("nodata");
    let out = run(
        &[
            "run",
            p.to_str().unwrap(),
            "--no-plots",
            "--out",
            o.to_str().unwrap(),
        ],
        Duration::from_secs(30),
    );
    assert_eq!(out.code, Some(1), "{}", out.describe());
}

/// A failed integrator fails the run: vi-single with no criteria at all, its VI made to fail
/// (one Newton iteration allowed), exits 1; the failed copy's metrics are absent, not 0, and
/// the summary says when it failed.
#[test]
fn a_failed_integrator_fails_the_run() {
    let d = TempDir::new("cable-vi-fails");
    let shipped = "scenarios/cable/vi-single.toml";
    let src = std::fs::read_to_string(common::root().join(shipped)).unwrap();
    let criteria = src[src.find("[criteria]").unwrap()..].to_string();
    let p = common::scenario_variant(
        &d,
        shipped,
        "fails.toml",
        &[
            (
                "vi = { tol = 1e-12, max_iter = 25 }",
                "vi = { tol = 1e-12, max_iter = 1 }",
            ),
            (&criteria, "[criteria]\n"),
        ],
    );
    let out = common::run_inproc(&p, d.path(), Some("1"));
    assert_eq!(out.code, Some(1), "{}", out.describe());
    let t = read_summary(d.path());
    assert_eq!(metric(&t, "vi_failed"), 1.0);
    assert!(metric(&t, "vi_failed_at_s") < 0.1);
    assert!(
        t["metrics"].get("vi_energy_drift_rel").is_none(),
        "absent, not 0"
    );
    assert_eq!(
        t["criteria"]["vi_integrator_ok"]["pass"].as_bool(),
        Some(false)
    );
}
