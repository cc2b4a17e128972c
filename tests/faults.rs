//! Faults on real processes: SIGKILL / SIGSTOP from the test and from a scenario's
//! `[[faults]]`, a killed world, a NaN command, forged traffic from `skein inject`, and a
//! seeded chaos schedule. Every run is hover8 (8 agents, full graph) in lockstep.

mod common;

use std::time::Duration;

use common::{
    assert_stays_in_formation, count, fault_toml, heavy_lock, inject, inject_count, metric, now_ms,
    pid_alive, read_events, read_pid_lines, read_processes, read_run_info, read_summary, rrd_stats,
    show_events, signal, start_hover8, BgRun, Ev, Metrics, TempDir,
};

fn start(
    dir: &TempDir,
    extra: &str,
    duration: f64,
    recording: bool,
    env: &[(&str, &str)],
) -> BgRun {
    start_hover8(dir, extra, duration, recording, &[], env)
}

fn pid_of(procs: &[(String, i64)], id: &str) -> i64 {
    procs
        .iter()
        .rev()
        .find(|(k, _)| k == id)
        .unwrap_or_else(|| panic!("{id} in processes.toml: {procs:?}"))
        .1
}

fn finished_ok(r: &mut BgRun, timeout: Duration) -> common::Out {
    let o = r.finish(timeout);
    assert!(!o.timed_out, "launcher timed out: {}", o.describe());
    assert!(
        matches!(o.code, Some(0) | Some(1)),
        "launcher exit 0 or 1: {}",
        o.describe()
    );
    assert!(!o.stderr.contains("panicked"), "{}", o.describe());
    o
}

fn first<'a>(ev: &'a [Ev], name: &str, args: &str) -> &'a Ev {
    ev.iter()
        .find(|e| e.is(name, args))
        .unwrap_or_else(|| panic!("no `{name} {args}` in events.log:\n{}", show_events(ev)))
}

/// Every process that processes.toml ever listed has exited (zombies count as exited).
fn assert_all_exited(out: &std::path::Path) {
    let procs = read_pid_lines(&out.join("processes.toml"));
    assert!(!procs.is_empty(), "processes.toml lists processes");
    // The launcher has been reaped; give its orphans a moment to be reaped in turn.
    let t = std::time::Instant::now();
    while procs.iter().any(|&(_, p)| pid_alive(p)) && t.elapsed() < Duration::from_secs(2) {
        std::thread::sleep(Duration::from_millis(20));
    }
    for (id, pid) in &procs {
        assert!(
            !pid_alive(*pid),
            "{id} (pid {pid}) still running after the launcher exited"
        );
    }
}

fn median(v: &[i128]) -> i128 {
    let mut s = v.to_vec();
    s.sort_unstable();
    s[s.len() / 2]
}

/// Case 1: SIGKILL uav2..uav8 one by one, ~100 ms apart: the world logs each `agent_lost` within
/// 50 ms of the kill (wall clock), and finishes the run with uav1 alone.
#[test]
fn kill_detection_latency() {
    kill_detection(&[]);
}

/// Case 1 on the Unix-domain-socket transport (`--transport unixsock`): liveliness over it
/// notices a SIGKILL within the same 50 ms.
#[test]
fn kill_detection_latency_unixsock() {
    kill_detection(&["--transport", "unixsock"]);
}

fn kill_detection(args: &[&str]) {
    let _g = heavy_lock();
    let dir = TempDir::new("fault-detect");
    let mut r = common::start_hover8(&dir, "", 120.0, false, args, &[]);
    let procs = r.wait_processes(10, Duration::from_secs(30));
    if args.contains(&"unixsock") {
        let info = read_run_info(&r.out);
        assert!(
            info.zenoh.starts_with("unixsock-stream/"),
            "the run is on a Unix socket: {}",
            info.zenoh
        );
    }
    r.wait_stepping(Duration::from_secs(20));
    let victims: Vec<String> = (2..=8).map(|i| format!("uav{i}")).collect();
    let mut kills: Vec<(String, u128)> = Vec::new();
    for id in &victims {
        let pid = pid_of(&procs, id);
        assert!(pid_alive(pid), "{id} (pid {pid}) alive before its kill");
        let t = now_ms();
        assert!(signal(pid, libc::SIGKILL), "kill -9 {pid}");
        kills.push((id.clone(), t));
        std::thread::sleep(Duration::from_millis(100));
    }
    assert!(
        r.launcher_running(),
        "the run ended before the last kill: the test would prove nothing"
    );
    let o = finished_ok(&mut r, Duration::from_secs(90));
    let ev = read_events(&r.out);
    let all = || format!("{}\n{}", show_events(&ev), o.describe());
    let mut lat = Vec::new();
    for (id, t_kill) in &kills {
        let lost = first(&ev, "agent_lost", id);
        assert_eq!(
            count(&ev, "agent_lost", id),
            1,
            "one agent_lost {id}:\n{}",
            all()
        );
        lat.push(lost.wall as i128 - *t_kill as i128);
    }
    println!("detection_ms={lat:?}");
    println!(
        "detection latency: median {} ms, max {} ms over {} kills",
        median(&lat),
        lat.iter().max().unwrap(),
        lat.len()
    );
    for ((id, _), l) in kills.iter().zip(&lat) {
        assert!(
            (0..50).contains(l),
            "agent_lost {id} {l} ms after the kill (limit 50 ms); all: {lat:?}"
        );
    }
    assert_eq!(
        count(&ev, "agent_lost", "uav1"),
        0,
        "uav1 never lost:\n{}",
        all()
    );
    let s = read_summary(&r.out);
    assert_eq!(metric(&s, "agents_alive"), 1.0, "only uav1 left");
    assert!(metric(&s, "sim_time_s") >= 120.0 - 1e-9, "ran to the end");
    assert_all_exited(&r.out);
}

/// Case 2: SIGSTOP uav5 for 2 s of wall time: the world reports it hung within agent_timeout
/// (0.5 s) + 0.3 s, carries on without it, reports it resumed after SIGCONT, and it is
/// still alive at the end.
#[test]
fn sigstop_agent_hangs_and_resumes() {
    let _g = heavy_lock();
    let dir = TempDir::new("fault-stop");
    let mut r = start(&dir, "", 120.0, false, &[]);
    let procs = r.wait_processes(10, Duration::from_secs(30));
    r.wait_stepping(Duration::from_secs(20));
    let pid = pid_of(&procs, "uav5");
    let t_stop = now_ms();
    assert!(signal(pid, libc::SIGSTOP), "SIGSTOP {pid}");
    std::thread::sleep(Duration::from_secs(2));
    let t_cont = now_ms();
    assert!(signal(pid, libc::SIGCONT), "SIGCONT {pid}");
    assert!(
        r.launcher_running(),
        "the run ended during the stop: the test would prove nothing"
    );
    let o = finished_ok(&mut r, Duration::from_secs(90));
    let ev = read_events(&r.out);
    let all = || format!("{}\n{}", show_events(&ev), o.describe());
    let hung = first(&ev, "agent_hung", "uav5");
    let dt = hung.wall as i128 - t_stop as i128;
    println!(
        "agent_hung uav5 {dt} ms after SIGSTOP; {} hung / {} resumed events",
        count(&ev, "agent_hung", "uav5"),
        count(&ev, "agent_resumed", "uav5")
    );
    assert!(
        (0..=800).contains(&dt),
        "agent_hung uav5 {dt} ms after SIGSTOP (agent_timeout 500 ms + 300 ms):\n{}",
        all()
    );
    let resumed = ev
        .iter()
        .find(|e| e.is("agent_resumed", "uav5") && e.wall >= t_cont)
        .unwrap_or_else(|| {
            panic!(
                "agent_resumed uav5 after SIGCONT (wall {t_cont}):\n{}",
                all()
            )
        });
    println!(
        "agent_resumed uav5 {} ms after SIGCONT",
        resumed.wall - t_cont
    );
    assert!(resumed.t > hung.t, "resumed after hung");
    assert_eq!(count(&ev, "agent_lost", ""), 0, "nobody lost:\n{}", all());
    let s = read_summary(&r.out);
    assert_eq!(metric(&s, "agents_alive"), 8.0);
    assert_all_exited(&r.out);
}

/// Case 3: A `[[faults]]` schedule: kill uav3 at 20, stop uav5 at 25 for 2 s, restart uav3 at
/// 30, kill the leader at 40. events.log shows each action at its time and the world's
/// reaction to it; every process ends; all 8 agents are alive at the end.
#[test]
fn scheduled_faults() {
    let _g = heavy_lock();
    let dir = TempDir::new("fault-sched");
    let extra = [
        fault_toml(20.0, "kill", "uav3", None),
        fault_toml(30.0, "restart", "uav3", None),
        fault_toml(25.0, "stop", "uav5", Some(2.0)),
        fault_toml(40.0, "kill", "leader", None),
    ]
    .concat();
    let mut r = start(&dir, &extra, 120.0, false, &[]);
    r.wait_processes(10, Duration::from_secs(30));
    let o = finished_ok(&mut r, Duration::from_secs(90));
    let ev = read_events(&r.out);
    let all = || format!("{}\n{}", show_events(&ev), o.describe());

    let faults: Vec<&Ev> = ev.iter().filter(|e| e.name == "fault_injected").collect();
    let sched: Vec<(&str, f64)> = faults
        .iter()
        .filter(|e| !e.args.starts_with("continue"))
        .map(|e| (e.args.as_str(), e.t))
        .collect();
    let want = [
        ("kill uav3", 20.0),
        ("stop uav5", 25.0),
        ("restart uav3", 30.0),
        ("kill leader", 40.0),
    ];
    assert_eq!(
        sched.iter().map(|s| s.0).collect::<Vec<_>>(),
        want.iter().map(|w| w.0).collect::<Vec<_>>(),
        "fault_injected lines in schedule order:\n{}",
        all()
    );
    for ((what, t), (_, at)) in sched.iter().zip(&want) {
        assert!(
            *t >= at - 1e-9 && *t < at + 2.0,
            "fault_injected {what} at t={t}, scheduled at {at}"
        );
    }
    let cont: Vec<&&Ev> = faults
        .iter()
        .filter(|e| e.args == "continue uav5")
        .collect();
    assert_eq!(
        cont.len(),
        1,
        "one fault_injected continue uav5:\n{}",
        all()
    );
    let stop = first(&ev, "fault_injected", "stop uav5");
    let held = cont[0].wall as i128 - stop.wall as i128;
    println!("uav5 stopped for {held} ms of wall time");
    assert!(
        (1990..2500).contains(&held),
        "SIGCONT {held} ms after SIGSTOP, `for = 2.0`"
    );

    // The world's reactions, each after its cause.
    let kill3 = first(&ev, "fault_injected", "kill uav3");
    let lost3 = first(&ev, "agent_lost", "uav3");
    assert!(
        lost3.wall >= kill3.wall && lost3.t >= kill3.t - 0.05,
        "{}",
        all()
    );
    let joins: Vec<&Ev> = ev.iter().filter(|e| e.is("agent_joined", "uav3")).collect();
    assert_eq!(joins.len(), 2, "uav3 joined twice:\n{}", all());
    let restart = first(&ev, "fault_injected", "restart uav3");
    assert!(
        joins[1].t >= restart.t - 0.05 && joins[1].t > lost3.t,
        "second agent_joined uav3 after the restart:\n{}",
        all()
    );
    let hung5 = first(&ev, "agent_hung", "uav5");
    assert!(hung5.wall >= stop.wall, "{}", all());
    assert!(
        ev.iter()
            .any(|e| e.is("agent_resumed", "uav5") && e.wall >= cont[0].wall),
        "agent_resumed uav5 after the continue:\n{}",
        all()
    );
    let kl = first(&ev, "fault_injected", "kill leader");
    let ll = first(&ev, "leader_lost", "");
    assert!(ll.wall >= kl.wall, "{}", all());
    assert!(ev.iter().any(|e| e.name == "world_finished"), "{}", all());

    let s = read_summary(&r.out);
    assert_eq!(metric(&s, "agents_alive"), 8.0, "uav3 back: {}", all());
    let procs = read_pid_lines(&r.out.join("processes.toml"));
    assert_eq!(
        procs.len(),
        10,
        "processes.toml: one line per id, uav3 being the restarted process: {procs:?}"
    );
    assert_eq!(
        procs.iter().filter(|p| p.0 == "uav3").count(),
        1,
        "{procs:?}"
    );
    assert_all_exited(&r.out);
    // processes.toml stays valid `<id> = <pid>` TOML after a restart.
    assert!(
        read_processes(&r.out.join("processes.toml")).is_some(),
        "processes.toml is not valid TOML after a restart (duplicate key):\n{}",
        std::fs::read_to_string(r.out.join("processes.toml")).unwrap_or_default()
    );
}

/// Case 4: Kill the world at t = 15 s (with recording on): the launcher exits 1, every other
/// process exits within 1 s of the world's death, events.log ends with `world_lost`, and
/// metrics.csv and recording.rrd are readable.
#[test]
fn world_killed() {
    let _g = heavy_lock();
    let dir = TempDir::new("fault-world");
    let mut r = start(
        &dir,
        &fault_toml(15.0, "kill", "world", None),
        60.0,
        true,
        &[],
    );
    let procs = r.wait_processes(10, Duration::from_secs(30));
    let world = pid_of(&procs, "world");
    // Poll every pid; note when each disappears.
    let mut gone: Vec<Option<std::time::Instant>> = vec![None; procs.len()];
    let t = std::time::Instant::now();
    while gone.iter().any(Option::is_none) && t.elapsed() < Duration::from_secs(40) {
        for (k, &(_, pid)) in procs.iter().enumerate() {
            if gone[k].is_none() && !pid_alive(pid) {
                gone[k] = Some(std::time::Instant::now());
            }
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    let o = r.finish(Duration::from_secs(30));
    assert!(!o.timed_out, "{}", o.describe());
    assert_eq!(o.code, Some(1), "launcher exit code: {}", o.describe());
    assert!(!o.stderr.contains("panicked"), "{}", o.describe());
    assert!(
        !o.stderr.contains("did not exit after the world"),
        "the launcher had to kill someone: {}",
        o.describe()
    );
    let wk = procs.iter().position(|&(_, p)| p == world).unwrap();
    let t_world = gone[wk].unwrap_or_else(|| panic!("the world never died: {}", o.describe()));
    let mut after = Vec::new();
    for (k, (id, pid)) in procs.iter().enumerate() {
        let g = gone[k].unwrap_or_else(|| panic!("{id} (pid {pid}) never exited"));
        let ms = g.saturating_duration_since(t_world).as_millis();
        after.push((id.clone(), ms));
        assert!(
            ms < 1000,
            "{id} exited {ms} ms after the world (limit 1000 ms)"
        );
    }
    println!("exit after the world's death, ms: {after:?}");

    let ev = read_events(&r.out);
    let last = ev.last().expect("events.log is not empty");
    assert!(
        last.name == "world_lost" && last.args == "killed_by_fault",
        "events.log ends with `world_lost killed_by_fault`:\n{}",
        show_events(&ev)
    );
    assert!(!ev.iter().any(|e| e.name == "world_finished"));
    assert!(
        !r.out.join("summary.toml").exists(),
        "no summary from a killed world"
    );

    let m = Metrics::read(&r.out);
    assert!(!m.rows.is_empty(), "metrics.csv has at least one full row");
    let ticks = m.column("tick");
    for (k, t) in ticks.iter().enumerate() {
        assert_eq!(*t, k as f64, "metrics.csv row {k} tick");
    }
    println!(
        "metrics.csv: {} full rows (+{} partial) up to t = {:.2} s",
        m.rows.len(),
        m.partial,
        m.column("t").last().unwrap()
    );

    let rrd = r.out.join("recording.rrd");
    assert!(rrd.exists(), "recording.rrd exists");
    {
        let (_, chunks, _) = rrd_stats(&rrd);
        println!("recording.rrd: num_chunks = {chunks}");
        assert!(chunks > 0, "num_chunks = {chunks}");
    }
}

/// Case 5: Agent uav4 publishes a NaN command at tick 300: the world rejects exactly that one,
/// holds the previous command, and nothing non-finite reaches the physics or metrics.
#[test]
fn nan_command_rejected() {
    let _g = heavy_lock();
    let dir = TempDir::new("fault-nan");
    let mut r = start(&dir, "", 10.0, false, &[("SKEIN_INJECT_NAN_UAV4", "300")]);
    finished_ok(&mut r, Duration::from_secs(60));
    let ev = read_events(&r.out);
    let rej: Vec<&Ev> = ev.iter().filter(|e| e.name == "command_rejected").collect();
    assert_eq!(rej.len(), 1, "one command_rejected:\n{}", show_events(&ev));
    assert!(
        rej[0].is("command_rejected", "uav4 non_finite"),
        "{:?}",
        rej[0]
    );
    assert!(
        (rej[0].t - 3.0).abs() < 0.02,
        "rejected at tick 300, got t = {}",
        rej[0].t
    );
    let s = read_summary(&r.out);
    assert_eq!(metric(&s, "commands_rejected"), 1.0);
    let m = Metrics::read(&r.out);
    assert_eq!(m.rows.len(), 1000, "10 s of ticks");
    for (k, row) in m.rows.iter().enumerate() {
        for (c, v) in row.iter().enumerate() {
            assert!(
                v.is_finite(),
                "metrics.csv row {k} column {} = {v}",
                m.header[c]
            );
        }
    }
    let e4 = m.column("uav4.formation_error");
    let max = e4.iter().copied().fold(0.0, f64::max);
    println!("uav4 formation error max {max:.3} m");
    assert!(max < 10.0, "uav4 formation error reached {max} m");
    assert_eq!(metric(&s, "agents_alive"), 8.0);
}

/// Case 6: Forged traffic on uav3's command key (normal mode): 20 spoofed commands are rejected
/// as `not_from_agent`, garbage and wrong-version messages are dropped and counted, and uav3
/// keeps flying (a spoofed 10 000 rpm command would send it up).
#[test]
fn forged_traffic_rejected() {
    let _g = heavy_lock();
    let dir = TempDir::new("fault-forge");
    let mut r = start(&dir, "", 150.0, false, &[]);
    r.wait_processes(10, Duration::from_secs(30));
    r.wait_stepping(Duration::from_secs(20));
    let info = read_run_info(&r.out);
    assert!(info.lowlatency, "normal runs use lowlatency");
    for (kind, word) in [
        ("spoof", "sent"),
        ("garbage", "sent"),
        ("wrong-version", "sent"),
    ] {
        let o = inject(&info, "uav3", 2, kind, 20, 3.0, None);
        assert_eq!(o.code, Some(0), "inject {kind}: {}", o.describe());
        assert_eq!(
            inject_count(&o, word),
            Some(20),
            "inject {kind}: {}",
            o.describe()
        );
    }
    assert!(
        r.launcher_running(),
        "the run ended before the injections were done: the test would prove nothing"
    );
    finished_ok(&mut r, Duration::from_secs(90));
    let ev = read_events(&r.out);
    assert_eq!(
        count(&ev, "command_rejected", "uav3 not_from_agent"),
        20,
        "20 spoofed commands rejected:\n{}",
        show_events(&ev)
    );
    assert_eq!(
        count(&ev, "command_rejected", ""),
        20,
        "no other command rejected"
    );
    // Refused traffic is logged in aggregate (at most a line a second per reason, with its
    // count), so a burst's line may come later than the burst: judge the counts.
    let wrongv = count(&ev, "message_dropped", "cmd_wrong_version");
    let dropped = count(&ev, "message_dropped", "");
    println!("message_dropped: {dropped} in all, cmd_wrong_version {wrongv}");
    assert!(
        wrongv >= 20,
        "wrong-version: {wrongv} of 20 counted as cmd_wrong_version"
    );
    assert!(
        dropped >= 40,
        "garbage + wrong-version: {dropped} of 40 dropped"
    );
    let s = read_summary(&r.out);
    // The spoofs are unauthenticated traffic, not uav3's own rejected commands.
    assert_eq!(metric(&s, "commands_unauthenticated"), 20.0);
    assert_eq!(metric(&s, "commands_rejected"), 0.0);
    assert_eq!(metric(&s, "messages_dropped"), dropped as f64);
    assert_eq!(metric(&s, "agents_alive"), 8.0);
    assert_stays_in_formation(&r.out, "uav3", 10.0);
}

/// Case 8: Chaos from a seeded RNG: three distinct agents among uav2..uav8 killed at random times
/// in [10, 40] s, one of them restarted 10 s later, another survivor stopped for 1.5 s at a
/// random time in [10, 40] s. The run finishes, events.log shows exactly the schedule, and
/// the six survivors end in formation.
#[test]
fn chaos_seeded() {
    use rand::seq::SliceRandom;
    use rand::{Rng, SeedableRng};
    let _g = heavy_lock();
    let seed = 0x5ce1_u64;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut pool: Vec<String> = (2..=8).map(|i| format!("uav{i}")).collect();
    pool.shuffle(&mut rng);
    let killed: Vec<String> = pool[..3].to_vec();
    let stopped = pool[3].clone();
    let round = |x: f64| (x * 100.0).round() / 100.0;
    let mut plan: Vec<(f64, &str, String)> = killed
        .iter()
        .map(|id| (round(rng.random_range(10.0..=40.0)), "kill", id.clone()))
        .collect();
    let back = rng.random_range(0..3);
    let restart_at = plan[back].0 + 10.0;
    plan.push((restart_at, "restart", killed[back].clone()));
    plan.push((
        round(rng.random_range(10.0..=40.0)),
        "stop",
        stopped.clone(),
    ));
    plan.sort_by(|a, b| a.0.total_cmp(&b.0));
    println!("chaos seed {seed:#x}: {plan:?}");
    let extra: String = plan
        .iter()
        .map(|(at, what, id)| fault_toml(*at, what, id, (*what == "stop").then_some(1.5)))
        .collect();

    let dir = TempDir::new("fault-chaos");
    let mut r = start(&dir, &extra, 90.0, false, &[]);
    r.wait_processes(10, Duration::from_secs(30));
    let o = finished_ok(&mut r, Duration::from_secs(120));
    let ev = read_events(&r.out);
    let all = || format!("{}\n{}", show_events(&ev), o.describe());
    assert_all_exited(&r.out);

    let faults: Vec<&Ev> = ev.iter().filter(|e| e.name == "fault_injected").collect();
    let got: Vec<&str> = faults
        .iter()
        .filter(|e| !e.args.starts_with("continue"))
        .map(|e| e.args.as_str())
        .collect();
    let want: Vec<String> = plan.iter().map(|(_, w, id)| format!("{w} {id}")).collect();
    assert_eq!(
        got,
        want,
        "fault_injected lines vs the schedule:\n{}",
        all()
    );
    let conts: Vec<&&Ev> = faults
        .iter()
        .filter(|e| e.args.starts_with("continue"))
        .collect();
    assert_eq!(conts.len(), 1, "one continue:\n{}", all());
    assert_eq!(conts[0].args, format!("continue {stopped}"));
    let stop = first(&ev, "fault_injected", &format!("stop {stopped}"));
    assert!(conts[0].wall >= stop.wall + 1490, "{}", all());
    for (at, what, id) in &plan {
        let e = first(&ev, "fault_injected", &format!("{what} {id}"));
        assert!(
            e.t >= at - 1e-9 && e.t < at + 2.0,
            "{what} {id} at t={}, scheduled {at}",
            e.t
        );
    }
    for id in &killed {
        let k = first(&ev, "fault_injected", &format!("kill {id}"));
        assert!(
            ev.iter()
                .any(|e| e.is("agent_lost", id) && e.wall >= k.wall),
            "agent_lost {id} after its kill:\n{}",
            all()
        );
    }
    let rs = &killed[back];
    assert_eq!(
        count(&ev, "agent_joined", rs),
        2,
        "{rs} joined again after its restart:\n{}",
        all()
    );
    assert!(ev.iter().any(|e| e.is("agent_hung", &stopped)), "{}", all());

    let s = read_summary(&r.out);
    assert_eq!(metric(&s, "agents_alive"), 6.0, "8 - 2 dead: {}", all());
    let fe = metric(&s, "final_formation_error");
    println!("chaos: final_formation_error {fe:.3} m over the 6 survivors");
    assert!(
        fe < 1.0,
        "survivors not in formation at the end: {fe} m\n{}",
        all()
    );
}
