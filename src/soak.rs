//! `skein soak`: a long seeded chaos run in the several-hosts layout. Three `skein router`s on
//! their own loopback addresses (A 127.0.0.2 with the world and the leader, B 127.0.0.3 and
//! C 127.0.0.4 with half the agents each), `--realtime` flight, and a seeded schedule of agent
//! kills and restarts, agent stops, leader kills and restarts, and router restarts. It checks
//! what a user relies on: every loss is detected, nothing hangs, no process is orphaned, the
//! outputs stay valid and the world's memory stays flat; and writes `soak.toml`.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use anyhow::{bail, Context, Result};
use clap::Args;
use skein_core::summary::Summary;

#[derive(Args, Debug, Clone)]
pub struct SoakArgs {
    /// The run's scenario (its vehicles are split over hosts B and C).
    #[arg(long, default_value = "scenarios/demo/hover8.toml")]
    pub scenario: PathBuf,
    /// Wall minutes of `--realtime 1` flight.
    #[arg(long, default_value_t = 10.0)]
    pub minutes: f64,
    /// Chaos events over the run.
    #[arg(long, default_value_t = 200)]
    pub events: usize,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    #[arg(long, default_value = "runs/soak")]
    pub out: PathBuf,
}

/// splitmix64: the schedule's only randomness, so a seed replays it.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
    fn pick(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

fn now_ms() -> u128 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_millis())
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    KillAgent,
    StopAgent,
    KillLeader,
    RestartRouter,
}

/// A fault under way: what to undo at `until`.
struct Pending {
    until: Instant,
    undo: Undo,
}
enum Undo {
    StartAgent(usize),
    Continue(usize),
    StartLeader,
    StartRouter(usize),
}

/// A loss the world must log: `event` with these words, after `at` (Unix ms).
struct Expect {
    at: u128,
    event: String,
    what: String,
}

struct Layout {
    exe: PathBuf,
    scenario: String,
    run_id: String,
    ep: [String; 3],
    logs: PathBuf,
    out: PathBuf,
    duration: f64,
    ids: Vec<String>,
}

impl Layout {
    fn host_of(&self, agent: usize) -> usize {
        1 + usize::from(agent >= self.ids.len() / 2)
    }
    fn spawn(&self, name: &str, args: &[String]) -> Result<Child> {
        let log = self.logs.join(format!("{name}-{}.log", now_ms()));
        let f = std::fs::File::create(&log).with_context(|| log.display().to_string())?;
        Command::new(&self.exe)
            .args(args)
            .env("RUST_LOG", "info,zenoh=warn,zenoh_transport=error")
            .stdin(Stdio::null())
            .stdout(f.try_clone()?)
            .stderr(f)
            .spawn()
            .with_context(|| format!("spawning {name}"))
    }
    fn router(&self, i: usize) -> Result<Child> {
        let mut a = vec!["router".to_string(), "--listen".into(), self.ep[i].clone()];
        if i > 0 {
            a.extend(["--connect".into(), self.ep[0].clone()]);
        }
        let c = self.spawn(&format!("router{}", ["A", "B", "C"][i]), &a)?;
        let addr = self.ep[i].trim_start_matches("tcp/").to_string();
        let t = Instant::now();
        while std::net::TcpStream::connect(&addr).is_err() {
            if t.elapsed() > Duration::from_secs(10) {
                bail!("router {i} never listened on {addr}");
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        Ok(c)
    }
    fn process(&self, role: &[&str], host: usize) -> Vec<String> {
        let mut a: Vec<String> = role.iter().map(|s| s.to_string()).collect();
        a.extend(
            [
                "--scenario",
                &self.scenario,
                "--run-id",
                &self.run_id,
                "--zenoh-connect",
                &self.ep[host],
                "--rejoin-timeout",
                "30",
            ]
            .map(String::from),
        );
        a
    }
    fn agent(&self, i: usize) -> Result<Child> {
        let id = &self.ids[i];
        let mut a = self.process(&["agent", "--id", id], self.host_of(i));
        a.push("--realtime".into());
        self.spawn(id, &a)
    }
    fn leader(&self) -> Result<Child> {
        self.spawn("leader", &self.process(&["leader"], 0))
    }
    fn world(&self) -> Result<Child> {
        let mut a = self.process(&["world"], 0);
        a.extend([
            "--out".to_string(),
            self.out.display().to_string(),
            "--realtime".into(),
            "1".into(),
            "--duration".into(),
            self.duration.to_string(),
        ]);
        self.spawn("world", &a)
    }
}

fn free_port(ip: &str) -> Result<u16> {
    Ok(std::net::TcpListener::bind((ip, 0))?.local_addr()?.port())
}

fn rss_kb(pid: u32) -> Option<u64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    s.lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.split_whitespace().next()?.parse().ok())
}

fn alive(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|s| {
        !s.rsplit_once(')')
            .is_some_and(|(_, r)| matches!(r.trim_start().chars().next(), Some('Z' | 'X')))
    })
}

/// (wall_ms, event, args) of every events.log line.
fn events(out: &Path) -> Vec<(u128, String, String)> {
    let text = std::fs::read_to_string(out.join("events.log")).unwrap_or_default();
    text.lines()
        .filter_map(|l| {
            let mut p = l.splitn(4, ' ');
            let _t = p.next()?;
            let wall = p.next()?.strip_prefix("wall_ms=")?.parse().ok()?;
            Some((
                wall,
                p.next()?.to_string(),
                p.next().unwrap_or("").to_string(),
            ))
        })
        .collect()
}

/// Whether the world last logged `who` as joined (`agent_joined uav3`, or `leader_joined` with
/// `who` empty). Only then can a fault's loss be expected: a process restarted a moment ago,
/// or behind a router that just came back, may not have rejoined yet.
fn up_in_world(ev: &[(u128, String, String)], kind: &str, who: &str) -> bool {
    let (joined, lost) = (format!("{kind}_joined"), format!("{kind}_lost"));
    ev.iter()
        .rev()
        .find(|(_, e, args)| {
            (*e == joined || *e == lost)
                && (who.is_empty() || args.split_whitespace().next() == Some(who))
        })
        .is_some_and(|(_, e, _)| *e == joined)
}

/// Whether the world is linked: no `link_lost` since its last `link_restored`. While it holds
/// time (its router down, or back but waiting for everyone to rejoin) it sees no loss, so a
/// fault then has no loss to expect.
fn world_linked(ev: &[(u128, String, String)]) -> bool {
    ev.iter()
        .rev()
        .find(|(_, e, _)| e == "link_lost" || e == "link_restored")
        .is_none_or(|(_, e, _)| e == "link_restored")
}

/// The last simulation time in metrics.csv (complete rows only).
fn last_t(out: &Path) -> f64 {
    let text = std::fs::read_to_string(out.join("metrics.csv")).unwrap_or_default();
    text.rsplit('\n')
        .skip(1) // the unfinished tail (or the empty string after the last '\n')
        .find_map(|l| l.split(',').nth(1)?.parse().ok())
        .unwrap_or(0.0)
}

pub fn run(a: SoakArgs) -> Result<u8> {
    let scn = crate::procs::load(&a.scenario, None)?;
    let ids = scn.topology.nodes.clone();
    if ids.len() < 2 {
        bail!("the soak splits the vehicles over two hosts: the scenario needs two or more");
    }
    std::fs::create_dir_all(&a.out)?;
    let logs = a.out.join("logs");
    std::fs::create_dir_all(&logs)?;
    let wall = a.minutes * 60.0;
    let hosts = ["127.0.0.2", "127.0.0.3", "127.0.0.4"];
    let mut ep = [String::new(), String::new(), String::new()];
    for (e, ip) in ep.iter_mut().zip(hosts) {
        *e = format!("tcp/{ip}:{}", free_port(ip)?);
    }
    let l = Layout {
        exe: std::env::current_exe()?,
        scenario: std::fs::canonicalize(&a.scenario)?.display().to_string(),
        run_id: format!("soak-{}", std::process::id()),
        ep,
        logs,
        out: a.out.join("run"),
        duration: wall,
        ids: ids.clone(),
    };
    let mut routers: Vec<Option<Child>> = Vec::new();
    for i in 0..3 {
        routers.push(Some(l.router(i)?));
    }
    let mut world = l.world()?;
    let mut leader = Some(l.leader()?);
    let mut agents: Vec<Option<Child>> = (0..ids.len())
        .map(|i| l.agent(i).map(Some))
        .collect::<Result<_>>()?;
    let mut all_pids: Vec<u32> = routers.iter().flatten().map(Child::id).collect();
    all_pids.push(world.id());
    all_pids.extend(leader.iter().map(Child::id));
    all_pids.extend(agents.iter().flatten().map(Child::id));

    // Wait for the run to start.
    let t0 = Instant::now();
    while !events(&l.out).iter().any(|e| e.1 == "run_started") {
        if t0.elapsed() > Duration::from_secs(60) {
            bail!("the run never started: see {}", l.logs.display());
        }
        if let Some(st) = world.try_wait()? {
            bail!("the world exited during startup ({st})");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let start = Instant::now();
    println!(
        "soak: {} vehicles on hosts B/C, {:.0} min, {} events, seed {}",
        ids.len(),
        a.minutes,
        a.events,
        a.seed
    );
    // The schedule: event times uniform over the run after the first 20 s, before the last 30 s.
    let mut rng = Rng(a.seed);
    let mut times: Vec<f64> = (0..a.events)
        .map(|_| rng.range(20.0, wall - 30.0))
        .collect();
    times.sort_by(f64::total_cmp);
    let mut next = 0;
    let mut pending: Vec<Pending> = Vec::new();
    let mut expects: Vec<Expect> = Vec::new();
    let mut done = [0usize; 4];
    let mut busy_agent = vec![false; ids.len()];
    let mut busy_router = [false; 3];
    let mut leader_busy = false;
    let mut rss_base: Option<u64> = None;
    let mut rss_max = 0u64;
    let (mut last_progress, mut last_seen_t) = (Instant::now(), 0.0);
    let mut hangs = 0usize;
    let bar = indicatif::ProgressBar::new(a.events as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} events, ETA {eta}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let mut last_sample = Instant::now() - Duration::from_secs(10);
    while world.try_wait()?.is_none() {
        let now = start.elapsed().as_secs_f64();
        // Undo what is due.
        let due: Vec<Pending> = {
            let (d, keep): (Vec<_>, Vec<_>) =
                pending.drain(..).partition(|p| p.until <= Instant::now());
            pending = keep;
            d
        };
        for p in due {
            match p.undo {
                Undo::StartAgent(i) => {
                    let c = l.agent(i)?;
                    all_pids.push(c.id());
                    agents[i] = Some(c);
                    busy_agent[i] = false;
                }
                Undo::Continue(i) => {
                    if let Some(c) = &agents[i] {
                        crate::faults::signal(c.id(), libc::SIGCONT);
                    }
                    busy_agent[i] = false;
                }
                Undo::StartLeader => {
                    let c = l.leader()?;
                    all_pids.push(c.id());
                    leader = Some(c);
                    leader_busy = false;
                }
                Undo::StartRouter(i) => {
                    let c = l.router(i)?;
                    all_pids.push(c.id());
                    routers[i] = Some(c);
                    busy_router[i] = false;
                }
            }
        }
        // The next event, on a target not already under a fault.
        if next < times.len() && now >= times[next] {
            let r = rng.unit();
            let kind = match r {
                r if r < 0.40 => Kind::KillAgent,
                r if r < 0.70 => Kind::StopAgent,
                r if r < 0.82 => Kind::KillLeader,
                _ => Kind::RestartRouter,
            };
            let at = now_ms();
            // A target under a fault, or not rejoined yet, is no target, and while the world
            // holds time there is none: try again shortly.
            let fired = 'fire: {
                if !world_linked(&events(&l.out)) {
                    break 'fire false;
                }
                match kind {
                    Kind::KillAgent | Kind::StopAgent => {
                        let i = rng.pick(ids.len());
                        // Behind a router that is down, the agent is already lost; while
                        // the world's own (A) is down, the world holds time and sees nothing.
                        if busy_agent[i]
                            || busy_router[l.host_of(i)]
                            || busy_router[0]
                            || !up_in_world(&events(&l.out), "agent", &ids[i])
                        {
                            break 'fire false;
                        }
                        let Some(c) = agents[i].as_mut() else {
                            break 'fire false;
                        };
                        busy_agent[i] = true;
                        if kind == Kind::KillAgent {
                            let _ = c.kill();
                            let _ = c.wait();
                            agents[i] = None;
                            expects.push(Expect {
                                at,
                                event: "agent_lost".into(),
                                what: ids[i].clone(),
                            });
                            pending.push(Pending {
                                until: Instant::now()
                                    + Duration::from_secs_f64(rng.range(1.0, 3.0)),
                                undo: Undo::StartAgent(i),
                            });
                        } else {
                            crate::faults::signal(c.id(), libc::SIGSTOP);
                            pending.push(Pending {
                                until: Instant::now()
                                    + Duration::from_secs_f64(rng.range(0.5, 2.0)),
                                undo: Undo::Continue(i),
                            });
                        }
                        done[kind as usize] += 1;
                        true
                    }
                    Kind::KillLeader => {
                        if leader_busy
                            || busy_router[0]
                            || !up_in_world(&events(&l.out), "leader", "")
                        {
                            break 'fire false;
                        }
                        if let Some(mut c) = leader.take() {
                            let _ = c.kill();
                            let _ = c.wait();
                        }
                        leader_busy = true;
                        expects.push(Expect {
                            at,
                            event: "leader_lost".into(),
                            what: String::new(),
                        });
                        pending.push(Pending {
                            until: Instant::now() + Duration::from_secs_f64(rng.range(1.0, 2.0)),
                            undo: Undo::StartLeader,
                        });
                        done[2] += 1;
                        true
                    }
                    Kind::RestartRouter => {
                        // B or C mostly; A (the world's own, which holds time) one time in five.
                        let i = if rng.unit() < 0.2 { 0 } else { 1 + rng.pick(2) };
                        if busy_router.iter().any(|&b| b) || (i == 0 && leader_busy) {
                            break 'fire false;
                        }
                        if let Some(mut c) = routers[i].take() {
                            let _ = c.kill();
                            let _ = c.wait();
                        }
                        busy_router[i] = true;
                        if i == 0 {
                            expects.push(Expect {
                                at,
                                event: "link_lost".into(),
                                what: String::new(),
                            });
                        } else {
                            let ev = events(&l.out);
                            for (k, id) in ids.iter().enumerate() {
                                if l.host_of(k) == i
                                    && !busy_agent[k]
                                    && up_in_world(&ev, "agent", id)
                                {
                                    expects.push(Expect {
                                        at,
                                        event: "agent_lost".into(),
                                        what: id.clone(),
                                    });
                                }
                            }
                        }
                        pending.push(Pending {
                            until: Instant::now() + Duration::from_secs_f64(rng.range(2.0, 4.0)),
                            undo: Undo::StartRouter(i),
                        });
                        done[3] += 1;
                        true
                    }
                }
            };
            if fired {
                next += 1;
                bar.inc(1);
            }
        }
        if last_sample.elapsed() >= Duration::from_secs(1) {
            last_sample = Instant::now();
            if let Some(kb) = rss_kb(world.id()) {
                if now >= 60.0 && rss_base.is_none() {
                    rss_base = Some(kb);
                }
                if rss_base.is_some() {
                    rss_max = rss_max.max(kb);
                }
            }
            let t = last_t(&l.out);
            if t > last_seen_t {
                last_seen_t = t;
                last_progress = Instant::now();
            } else if last_progress.elapsed() > Duration::from_secs(15) {
                hangs += 1;
                tracing::error!(t, "no progress for 15 s");
                last_progress = Instant::now();
            }
        }
        if start.elapsed().as_secs_f64() > wall + 120.0 {
            hangs += 1;
            tracing::error!("the world is still running 2 min after its duration; killing it");
            let _ = world.kill();
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    bar.finish();
    let world_exit = world.wait()?;
    // Undo what was still under way (a stopped agent must be able to exit).
    for p in pending.drain(..) {
        if let Undo::Continue(i) = p.undo {
            if let Some(c) = &agents[i] {
                crate::faults::signal(c.id(), libc::SIGCONT);
            }
        }
    }
    // Everyone exits on the world's end message; give them 10 s, then count orphans.
    let t = Instant::now();
    while t.elapsed() < Duration::from_secs(10)
        && agents
            .iter_mut()
            .flatten()
            .any(|c| matches!(c.try_wait(), Ok(None)))
    {
        std::thread::sleep(Duration::from_millis(50));
    }
    let router_pids: Vec<u32> = routers.iter().flatten().map(Child::id).collect();
    for mut c in routers.into_iter().flatten() {
        let _ = c.kill();
        let _ = c.wait();
    }
    for c in agents.iter_mut().flatten() {
        let _ = c.try_wait();
    }
    if let Some(c) = leader.as_mut() {
        let t = Instant::now();
        while t.elapsed() < Duration::from_secs(5) && matches!(c.try_wait(), Ok(None)) {
            std::thread::sleep(Duration::from_millis(50));
        }
    }
    let orphans: Vec<u32> = all_pids
        .iter()
        .copied()
        .filter(|p| !router_pids.contains(p) && alive(*p))
        .collect();
    for &p in &orphans {
        crate::faults::signal(p, libc::SIGKILL);
    }

    // Every loss detected: the matching event after the fault, within 2 s.
    let ev = events(&l.out);
    let mut missed = Vec::new();
    let mut latency: Vec<u128> = Vec::new();
    for e in &expects {
        let hit = ev.iter().find(|(w, name, args)| {
            *w + 50 >= e.at
                && *w <= e.at + 2000
                && *name == e.event
                && (e.what.is_empty() || args.split_whitespace().next() == Some(&e.what))
        });
        match hit {
            Some((w, _, _)) => latency.push(w.saturating_sub(e.at)),
            None => missed.push(format!("{} {} at {}", e.event, e.what, e.at)),
        }
    }
    latency.sort_unstable();
    let pct = |q: f64| {
        latency
            .get(((latency.len() as f64 - 1.0) * q) as usize)
            .copied()
    };
    // Outputs valid: metrics.csv complete rows, summary, recording.
    let metrics = std::fs::read_to_string(l.out.join("metrics.csv")).unwrap_or_default();
    let rows = metrics.lines().count().saturating_sub(1);
    let cols = metrics.lines().next().map_or(0, |h| h.split(',').count());
    let ragged = metrics
        .lines()
        .filter(|r| r.split(',').count() != cols)
        .count();
    let summary_ok = Summary::read(&l.out.join("summary.toml")).is_ok();
    let rrd = std::fs::metadata(l.out.join("recording.rrd")).map_or(0, |m| m.len());
    let growth = match (rss_base, rss_max) {
        (Some(b), m) if b > 0 => m as f64 / b as f64 - 1.0,
        _ => f64::NAN,
    };
    let pass = missed.is_empty()
        && hangs == 0
        && orphans.is_empty()
        && ragged == 0
        && rows > 0
        && summary_ok
        && rrd > 0
        && growth.is_finite()
        && growth <= 0.10;
    let report = format!(
        "# skein soak: {:.0} min of --realtime flight, seed {}\n\
         pass = {pass}\n\
         events = {}\n\
         agent_kills = {}\nagent_stops = {}\nleader_kills = {}\nrouter_restarts = {}\n\
         losses_expected = {}\nlosses_detected = {}\nmissed = {missed:?}\n\
         detect_ms_median = {}\ndetect_ms_p95 = {}\ndetect_ms_max = {}\n\
         hangs = {hangs}\norphans = {}\n\
         world_exit = {:?}\n\
         metrics_rows = {rows}\nmetrics_ragged_rows = {ragged}\nsummary_valid = {summary_ok}\n\
         recording_bytes = {rrd}\n\
         world_rss_kb_after_1min = {}\nworld_rss_kb_max = {rss_max}\nworld_rss_growth = {:.4}\n",
        a.minutes,
        a.seed,
        done.iter().sum::<usize>(),
        done[0],
        done[1],
        done[2],
        done[3],
        expects.len(),
        latency.len(),
        pct(0.5).unwrap_or(0),
        pct(0.95).unwrap_or(0),
        latency.last().copied().unwrap_or(0),
        orphans.len(),
        world_exit.code(),
        rss_base.unwrap_or(0),
        growth,
    );
    std::fs::write(a.out.join("soak.toml"), &report)?;
    print!("{report}");
    Ok(if pass { 0 } else { 1 })
}
