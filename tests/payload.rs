//! Suspended-payload control as a distributed system (issue 11): the catenary-guided single
//! carrier of §3.1.2 passes its tracking criteria, its distributed lockstep run equals the
//! in-process one bit for bit, a carrier senses its payload with its own noise, and bad
//! `[payload_control]` input is a file:line:field error.

mod common;

use std::time::Duration;

use common::{
    assert_check_fails, heavy_lock, metric, read_pid_lines, read_summary, run, run_inproc,
    scenario_variant, signal, skein, BgRun, TempDir,
};

const INF: &str = "scenarios/slung/catenary-infinity.toml";

/// The whole 40 s ∞ in-process: every criterion passes, and the numbers are the physics'
/// (the payload well inside the dissertation's 2 cm, the rotors near the hover speed of the
/// 1.6 kg system, √(1.6 g / (4 k_F)) = 6262 rpm).
#[test]
fn catenary_infinity_tracks_within_its_criteria() {
    let dir = TempDir::new("payload-inf");
    let scn = scenario_variant(&dir, INF, "inf.toml", &[]);
    let out = run_inproc(&scn, &dir.join("out"), None);
    assert_eq!(out.code, Some(0), "{}", out.describe());
    let t = read_summary(&dir.join("out"));
    let h = metric(&t, "payload_err_h_rms_m");
    let v = metric(&t, "payload_err_v_rms_m");
    println!("payload error RMS: {h:.4} m horizontal, {v:.4} m vertical");
    assert!(h > 0.0 && h < 0.011);
    let rpm = t["metrics"]["uav1"]["rotor_rms_mean_rpm"]
        .as_float()
        .unwrap();
    assert!((rpm - 6262.0).abs() < 200.0, "rotor RMS {rpm} rpm");
    // A carrier follows the payload's trajectory, not a formation slot: no formation metrics
    // and no phases table (they would judge its distance from a slot it never flies to).
    assert!(t.get("phases").is_none(), "phases in a payload run");
    for k in [
        "final_formation_error",
        "settle_margin_min_s",
        "steady_offset_max_m",
    ] {
        assert!(t["metrics"].get(k).is_none(), "{k} in a payload run");
    }
}

/// Distributed == in-process, bit for bit, over 3 s (3000 lockstep ticks at 1 kHz).
#[test]
fn catenary_infinity_distributed_equals_inproc() {
    let dir = TempDir::new("payload-bit");
    // Judged from 1 s: still in the catch-up, so the tracking bounds are opened.
    let scn = scenario_variant(
        &dir,
        INF,
        "short.toml",
        &[
            ("duration = 40.0", "duration = 3.0"),
            ("catch_up = 5.0", "catch_up = 1.0"),
            ("max = 0.02 }", "max = 1.0 }"),
            ("max = 0.011 }", "max = 1.0 }"),
            ("max = 0.027 }", "max = 1.0 }"),
            ("max = 0.013 }", "max = 1.0 }"),
            ("max = 3.0 }", "max = 90.0 }"),
        ],
    );
    common::distributed_equals_inproc(scn.to_str().unwrap(), "payload-bit");
}

/// With Table 4.4's payload noise the carrier flies on what it senses: the run changes, and
/// still tracks within a few centimetres (5 cm of position noise on the payload).
#[test]
fn payload_noise_reaches_the_carrier() {
    let dir = TempDir::new("payload-noise");
    let scn = scenario_variant(
        &dir,
        INF,
        "noisy.toml",
        &[(
            "[leader]",
            "[noise]\nposition = 0.02\nvelocity = 0.01\nattitude = 0.0017\nrate = 0.0009\n\
             payload_position = 0.05\npayload_velocity = 0.01\n\n[leader]",
        )],
    );
    let out = run_inproc(&scn, &dir.join("out"), Some("20"));
    let t = read_summary(&dir.join("out"));
    let h = metric(&t, "payload_err_h_rms_m");
    println!("noisy payload error RMS {h:.4} m (exit {:?})", out.code);
    assert!(h.is_finite() && h > 0.0055 && h < 0.1, "{h}");
}

/// A carrier needs `[payload_control]`, and its values are checked.
#[test]
fn bad_payload_control_is_a_file_error() {
    let dir = TempDir::new("payload-bad");
    let p = scenario_variant(&dir, INF, "neg.toml", &[("k_x_q = 5.0", "k_x_q = -5.0")]);
    assert_check_fails(&p, "payload_control.k_x_q");
    let src = std::fs::read_to_string(&p).unwrap();
    let a = src.find("[payload_control]").unwrap();
    let b = src.find("[leader]").unwrap();
    let none = dir.write("none.toml", &format!("{}{}", &src[..a], &src[b..]));
    assert_check_fails(&none, "nodes.uav1.flight");
}

/// `skein batch` over 4 runs of 3 s on one machine, and as two shards merged: the envelopes
/// and the summary are byte-identical; a run re-run alone with its seed flies the same
/// trajectory.
#[test]
fn batch_shards_merge_bit_identical_and_runs_rerun_alone() {
    let dir = TempDir::new("payload-batch");
    let scn = scenario_variant(
        &dir,
        "scenarios/payload/coop4-montecarlo.toml",
        "mc.toml",
        &[("catch_up = 10.0", "catch_up = 1.0")],
    );
    let s = scn.display().to_string();
    let b = |extra: &[&str], out: &str| {
        let o = dir.join(out).display().to_string();
        let mut a = vec![
            "batch",
            &s,
            "--runs",
            "4",
            "--duration",
            "3",
            "--jobs",
            "2",
            "--out",
            &o,
        ];
        a.extend_from_slice(extra);
        let r = run(&a, Duration::from_secs(300));
        assert!(r.code.is_some(), "{}", r.describe());
        r
    };
    b(&[], "one");
    b(&["--shard", "0/2"], "s0");
    b(&["--shard", "1/2"], "s1");
    let (s0, s1, m) = (
        dir.join("s0").display().to_string(),
        dir.join("s1").display().to_string(),
        dir.join("merged").display().to_string(),
    );
    let r = run(
        &["batch", "merge", &s0, &s1, "--out", &m],
        Duration::from_secs(60),
    );
    assert!(r.code.is_some(), "{}", r.describe());
    for f in ["envelopes.csv", "summary.toml"] {
        let a = std::fs::read_to_string(dir.join("one").join(f)).unwrap();
        let c = std::fs::read_to_string(dir.join("merged").join(f)).unwrap();
        assert!(
            a == c,
            "{f}: merged shards differ from the one-machine batch"
        );
    }
    // Run 2 alone, from the seed its file records: the payload's path agrees with the batch's
    // samples to the precision metrics.csv prints (1e-6 m).
    let run2 = std::fs::read_to_string(dir.join("one/runs/run-00002.csv")).unwrap();
    let seed = run2
        .lines()
        .next()
        .unwrap()
        .split("seed=")
        .nth(1)
        .unwrap()
        .trim()
        .to_string();
    let out = dir.join("alone");
    let o = out.display().to_string();
    let r = run(
        &[
            "run",
            &s,
            "--inproc",
            "--no-plots",
            "--no-recording",
            "--duration",
            "3",
            "--seed",
            &seed,
            "--out",
            &o,
        ],
        Duration::from_secs(120),
    );
    assert!(r.code.is_some(), "{}", r.describe());
    let csv = std::fs::read_to_string(out.join("metrics.csv")).unwrap();
    let mut lines = csv.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| head.iter().position(|h| *h == n).unwrap();
    let (ct, cx, cxd) = (col("t"), col("vi_payload_x"), col("payload_xd"));
    let row = lines
        .map(|l| {
            l.split(',')
                .map(|v| v.parse::<f64>().unwrap_or(f64::NAN))
                .collect::<Vec<_>>()
        })
        .find(|r| (r[ct] - 2.0).abs() < 1e-9)
        .expect("a row at t = 2 s");
    let sample = run2
        .lines()
        .skip(2)
        .map(|l| {
            l.split(',')
                .map(|v| v.parse::<f64>().unwrap())
                .collect::<Vec<_>>()
        })
        .find(|r| (r[0] - 2.0).abs() < 1e-9)
        .expect("a sample at t = 2 s");
    let ex_alone = row[cx] - row[cxd];
    assert!(
        (ex_alone - sample[1]).abs() < 2e-6,
        "{ex_alone} vs {}",
        sample[1]
    );
}

/// The LQ differential game's three feedback cases (§3.1.1.3.3), in-process: every case
/// attenuates the swing of the bent start and passes its criteria; the swing left at t_f and
/// its integral ∫C_ξ both order as the dissertation's Fig. 3.3 does: none > virtual > full.
#[test]
fn lq_game_cases_order_by_what_they_know() {
    let dir = TempDir::new("payload-lq");
    let mut final_xi = Vec::new();
    let mut int_xi = Vec::new();
    for fb in ["none", "virtual", "full"] {
        let scn = scenario_variant(
            &dir,
            &format!("scenarios/slung/lq-game-{fb}.toml"),
            &format!("{fb}.toml"),
            &[],
        );
        let out = dir.join(fb);
        let r = run_inproc(&scn, &out, None);
        assert_eq!(r.code, Some(0), "{fb}: {}", r.describe());
        let t = read_summary(&out);
        final_xi.push(metric(&t, "c_xi_final"));
        int_xi.push(metric(&t, "c_xi_integral_s"));
        println!(
            "{fb:8} C_xi(tf) {:.4}  ∫C_xi {:.4} s  ∫|Ω̄−C_Ω| {:.1} rpm s",
            final_xi.last().unwrap(),
            int_xi.last().unwrap(),
            metric(&t, "c_omega_extra_integral_rpm_s")
        );
    }
    assert!(
        final_xi[0] > final_xi[1] && final_xi[1] > final_xi[2],
        "{final_xi:?}"
    );
    assert!(int_xi[0] > int_xi[1] && int_xi[1] > int_xi[2], "{int_xi:?}");
}

/// The three methods of §4.1.3.3.1 on the same trajectory, each carrier under Table 4.4's
/// noise: every file passes its criteria, and Method 1 (catenary-guided) has the calmest cables
/// after the catch-up (Fig. 4.8) and the best payload tracking (Fig. 4.6).
#[test]
fn coop4_method1_has_the_calmest_cables() {
    let dir = TempDir::new("payload-methods");
    let mut w = Vec::new();
    let mut h = Vec::new();
    for m in 1..=3 {
        let scn = scenario_variant(
            &dir,
            &format!("scenarios/payload/coop4-method{m}.toml"),
            &format!("m{m}.toml"),
            &[],
        );
        let out = dir.join(format!("m{m}"));
        let r = run_inproc(&scn, &out, None);
        assert_eq!(r.code, Some(0), "method {m}: {}", r.describe());
        let t = read_summary(&out);
        w.push(metric(&t, "cable_rms_w_mean"));
        h.push(metric(&t, "payload_err_h_rms_m"));
        println!(
            "method {m}: cable RMS(w) {:.4} rad/s, payload RMS {:.2} cm horizontal, {:.2} cm vertical",
            w[m - 1],
            100.0 * h[m - 1],
            100.0 * metric(&t, "payload_err_v_rms_m")
        );
    }
    assert!(w[0] < w[1] && w[0] < w[2], "cable RMS(w) {w:?}");
    assert!(h[0] < h[1] && h[0] < h[2], "payload RMS {h:?}");
}

/// A carrier's process is killed mid-trajectory (coop4-fault.toml, shortened): the world
/// drops it within 50 ms, its cable comes off it, the three others re-solve the tensions and
/// keep the plate aloft within a bounded error.
#[test]
fn carrier_killed_mid_flight_the_others_keep_the_payload() {
    let dir = TempDir::new("payload-fault");
    let scn = scenario_variant(
        &dir,
        "scenarios/payload/coop4-fault.toml",
        "fault.toml",
        &[
            ("duration = 40.0", "duration = 14.0"),
            ("catch_up = 10.0", "catch_up = 4.0"),
            ("at = 20.0", "at = 8.0"),
            ("max = 20.05", "max = 8.05"),
        ],
    );
    let o = dir.join("out").display().to_string();
    let r = run(
        &[
            "run",
            scn.to_str().unwrap(),
            "--no-plots",
            "--no-recording",
            "--out",
            &o,
        ],
        Duration::from_secs(300),
    );
    assert!(r.code.is_some(), "{}", r.describe());
    let t = read_summary(&dir.join("out"));
    let lost = metric(&t, "carrier_lost_at_s");
    let peak = metric(&t, "fault_peak_err_m");
    println!(
        "lost at {lost:.3} s, peak {peak:.3} m, recovery {:.2} s",
        metric(&t, "fault_recovery_s")
    );
    assert!((8.0..8.05).contains(&lost), "{lost}");
    assert_eq!(metric(&t, "agents_alive"), 3.0);
    assert!(peak.is_finite() && peak < 2.0, "{peak}");
    let events = std::fs::read_to_string(dir.join("out/events.log")).unwrap();
    assert!(events.contains("cable_released uav2"), "{events}");
    assert!(!events.contains("integrator_failed"), "{events}");
}

/// A carrier killed by hand in `coop4-method1` (no breakaway, no scheduled fault): the three
/// others fly on and nothing hangs; the dead carrier falls and its cable catches it, a jerk
/// the VI retakes in substeps instead of stopping the team; the plate is lost, and the run
/// says so: a loss nobody scheduled is not excused, so the tracking criteria fail.
#[test]
fn carrier_killed_by_hand_fails_the_tracking_criteria() {
    let _g = heavy_lock();
    let dir = TempDir::new("payload-hand-kill");
    let scn = scenario_variant(
        &dir,
        "scenarios/payload/coop4-method1.toml",
        "m1.toml",
        &[
            ("duration = 40.0", "duration = 12.0"),
            ("catch_up = 10.0", "catch_up = 3.0"),
        ],
    );
    let out = dir.join("out");
    let mut cmd = skein(&["run", scn.to_str().unwrap(), "--no-plots", "--no-recording"]);
    cmd.arg("--out").arg(&out);
    let mut r = BgRun::start(cmd, &out);
    r.wait_processes(6, Duration::from_secs(60));
    // Past the catch-up, then SIGKILL uav3's flight software. The sim time is metrics.csv's
    // second column (the first is the tick).
    let t0 = std::time::Instant::now();
    loop {
        let rows = std::fs::read_to_string(out.join("metrics.csv")).unwrap_or_default();
        let t = rows
            .lines()
            .last()
            .and_then(|l| l.split(',').nth(1))
            .and_then(|x| x.parse::<f64>().ok())
            .unwrap_or(0.0);
        if t > 4.0 {
            break;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "the run never reached 4 s"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let pid = read_pid_lines(&out.join("processes.toml"))
        .into_iter()
        .find(|(id, _)| id == "uav3")
        .expect("uav3 listed")
        .1;
    assert!(signal(pid, libc::SIGKILL));
    let o = r.finish(Duration::from_secs(300));
    assert_eq!(
        o.code,
        Some(1),
        "the run fails its criteria: {}",
        o.describe()
    );
    let events = std::fs::read_to_string(out.join("events.log")).unwrap();
    assert!(events.contains("agent_lost uav3"), "{events}");
    let t = read_summary(&out);
    let v = metric(&t, "payload_err_v_max_m");
    let retaken = metric(&t, "vi_retaken_steps");
    let lost = metric(&t, "carrier_lost_at_s");
    println!(
        "uav3 lost at {lost:.2} s; payload vertical error worst {v:.2} m; VI steps retaken in \
         substeps {retaken}"
    );
    assert!(lost > 3.0, "killed past the 3 s catch-up, not at {lost} s");
    assert!(v > 1.0, "the plate fell: {v}");
    assert!(retaken >= 1.0, "{retaken}");
    assert_eq!(
        t["criteria"]["payload_v_worst"]["pass"].as_bool(),
        Some(false)
    );
}
