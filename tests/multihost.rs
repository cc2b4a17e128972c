//! Several hosts on one machine, with no root and no namespaces: three routers, each on its own
//! loopback address (host A 127.0.0.2, B 127.0.0.3, C 127.0.0.4), B and C routing to A,
//! multicast scouting off. The world and the leader connect to A, uav1–uav4 to B, uav5–uav8
//! to C, every process started by hand as the README's "Several hosts" shows. The routers are
//! `zenohd` when it is installed, else `skein router` (the same zenoh router, from the crate).
//!
//! - C's router dies for 3 s: the world logs `agent_lost` for C's four agents at once, keeps
//!   ticking with B's, and C's agents rejoin by themselves when the router is back.
//! - A's router (the world's own) dies for 3 s: the world holds time (`link_lost`), and
//!   resumes with everyone (`link_restored`); nobody is counted lost.
//! - A's router dies for good: the world ends with a clear error after its rejoin timeout,
//!   its outputs written; the agents and the leader give up after theirs.
//!
//! The links queue what they send, as across real hosts (no `--lowlatency`): a lockstep tick
//! crosses two or three routers each way.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use common::{heavy_lock, now_ms, read_events, read_summary, show_events, Ev, Metrics, TempDir};

/// Detection bound for a router that dies (its process exits, so its TCP links close at
/// once): the world's liveliness sees the tokens behind it go within a few ms; 500 ms leaves
/// room for a loaded 2-core CI machine and is still 1/6 of the outage.
const ROUTER_LOSS_DETECT_MS: u128 = 500;
/// A router back after an outage is retried every ≤ 500 ms (core::bus RECONNECT) by each
/// process behind it; rejoining takes a retry, a handshake and the token exchange.
const REJOIN_MS: u128 = 3000;

/// A free TCP port on `ip` (bound, read, released).
fn free_port(ip: &str) -> u16 {
    std::net::TcpListener::bind((ip, 0))
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .unwrap_or_else(|e| panic!("binding {ip}:0: {e}"))
}

/// Every child this test started; killed on drop, so a failing test leaves no orphans.
#[derive(Default)]
struct Procs(Vec<(String, Child)>);

impl Procs {
    fn spawn(&mut self, name: &str, mut cmd: Command, log: &Path) {
        let f = std::fs::File::create(log).expect("log file");
        let child = cmd
            .stdin(Stdio::null())
            .stdout(f.try_clone().expect("dup log"))
            .stderr(f)
            .spawn()
            .unwrap_or_else(|e| panic!("spawn {name}: {e}"));
        self.0.push((name.to_string(), child));
    }
    fn kill(&mut self, name: &str) {
        for (n, c) in self.0.iter_mut().filter(|(n, _)| n == name) {
            let _ = c.kill();
            let _ = c.wait();
            let _ = n;
        }
        self.0.retain(|(n, _)| n != name);
    }
    /// Wait for `name` to exit, at most `timeout`; its exit code.
    fn wait(&mut self, name: &str, timeout: Duration) -> Option<i32> {
        let t = Instant::now();
        let (_, c) = self
            .0
            .iter_mut()
            .find(|(n, _)| n == name)
            .unwrap_or_else(|| panic!("no process {name}"));
        loop {
            if let Some(st) = c.try_wait().expect("try_wait") {
                return st.code();
            }
            if t.elapsed() > timeout {
                return None;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }
    fn running(&mut self) -> Vec<String> {
        self.0
            .iter_mut()
            .filter_map(|(n, c)| matches!(c.try_wait(), Ok(None)).then(|| n.clone()))
            .collect()
    }
}

impl Drop for Procs {
    fn drop(&mut self) {
        for (_, c) in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// Three routers and a hover8 started host by host.
struct Hosts {
    dir: TempDir,
    procs: Procs,
    ep: [String; 3],
    scenario: PathBuf,
    zenohd: Option<PathBuf>,
    /// Mutual TLS on every link (`skein certs`): the certificates' folder.
    tls: Option<PathBuf>,
}

const HOSTS: [&str; 3] = ["127.0.0.2", "127.0.0.3", "127.0.0.4"];

impl Hosts {
    fn new(tag: &str, duration: f64) -> Self {
        Self::with(tag, duration, false)
    }

    /// `tls`: every process and router on zenoh's TLS transport with a certificate of its own
    /// from `skein certs`, the routers granting by common name.
    fn with(tag: &str, duration: f64, tls: bool) -> Self {
        let dir = TempDir::new(tag);
        let proto = if tls { "tls" } else { "tcp" };
        let ep = HOSTS.map(|ip| format!("{proto}/{ip}:{}", free_port(ip)));
        // Held open-loop (the last command) while a router is down, so the lost vehicles
        // stay up; the criteria are not what this test judges.
        let scn = common::hover8_with("")
            .replace("duration = 90.0", &format!("duration = {duration:?}"))
            .replace(
                "on_agent_loss = \"motors_off\"",
                "on_agent_loss = \"hold_last\"",
            );
        let scenario = dir.write("hover8-hosts.toml", &scn);
        let tls = tls.then(|| {
            let certs = dir.join("certs");
            let o = common::run(
                &[
                    "certs",
                    "--scenario",
                    &scenario.display().to_string(),
                    "--out",
                    &certs.display().to_string(),
                ],
                Duration::from_secs(30),
            );
            assert_eq!(o.code, Some(0), "{}", o.describe());
            certs
        });
        // zenohd would need a TLS config file of its own: over TLS the routers are skein's.
        let zenohd = common::find_on_path("zenohd").filter(|_| tls.is_none());
        eprintln!(
            "routers: {}",
            zenohd
                .as_ref()
                .map_or("skein router (zenohd is not installed)".into(), |p| p
                    .display()
                    .to_string())
        );
        let mut h = Hosts {
            dir,
            procs: Procs::default(),
            ep,
            scenario,
            zenohd,
            tls,
        };
        for i in 0..3 {
            h.start_router(i);
        }
        h
    }

    fn start_router(&mut self, i: usize) {
        let name = format!("router{}", ["A", "B", "C"][i]);
        let up = (i > 0).then(|| self.ep[0].clone());
        let cmd = match &self.zenohd {
            Some(z) => {
                let mut c = Command::new(z);
                c.args(["--no-multicast-scouting", "-l", &self.ep[i]]);
                if let Some(a) = &up {
                    c.args(["-e", a]);
                }
                c
            }
            None => {
                let mut c = Command::new(common::BIN);
                c.args(["router", "--listen", &self.ep[i]]);
                if let Some(a) = &up {
                    c.args(["--connect", a]);
                }
                if let Some(d) = &self.tls {
                    c.args(["--tls-dir", &d.display().to_string()])
                        .args(["--scenario", &self.scenario.display().to_string()])
                        .args(["--run-id", "hosts"]);
                }
                c
            }
        };
        let log = self.dir.join(format!("{name}-{}.log", now_ms()));
        self.procs.spawn(&name, cmd, &log);
        // Listening before anyone connects (or reconnects) to it.
        let addr = self.ep[i].split_once('/').unwrap().1.to_string();
        let t = Instant::now();
        while std::net::TcpStream::connect(&addr).is_err() {
            assert!(
                t.elapsed() < Duration::from_secs(10),
                "{name} never listened on {addr}"
            );
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    fn skein(&self, args: &[&str], host: usize, rejoin: f64) -> Command {
        let mut c = Command::new(common::BIN);
        c.args(args)
            .args(["--scenario", &self.scenario.display().to_string()])
            .args(["--run-id", "hosts", "--zenoh-connect", &self.ep[host]])
            .args(["--rejoin-timeout", &rejoin.to_string()])
            .env("RUST_LOG", "info,zenoh=warn,zenoh_transport=error");
        if let Some(d) = &self.tls {
            c.args(["--tls-dir", &d.display().to_string()]);
        }
        c
    }

    /// World and leader on A, uav1–4 on B, uav5–8 on C.
    fn start_run(&mut self, world_rejoin: f64, agent_rejoin: f64) {
        let out = self.dir.join("run").display().to_string();
        let w = self.skein(&["world", "--out", &out, "--no-recording"], 0, world_rejoin);
        self.procs.spawn("world", w, &self.dir.join("world.log"));
        let l = self.skein(&["leader"], 0, agent_rejoin);
        self.procs.spawn("leader", l, &self.dir.join("leader.log"));
        for k in 1..=8 {
            let id = format!("uav{k}");
            let a = self.skein(
                &["agent", "--id", &id],
                if k <= 4 { 1 } else { 2 },
                agent_rejoin,
            );
            self.procs
                .spawn(&id, a, &self.dir.join(format!("{id}.log")));
        }
    }

    fn out(&self) -> PathBuf {
        self.dir.join("run")
    }

    fn events(&self) -> Vec<Ev> {
        if self.out().join("events.log").exists() {
            read_events(&self.out())
        } else {
            Vec::new()
        }
    }

    /// Wait until `pred` holds on events.log.
    fn wait_for(&self, what: &str, timeout: Duration, pred: impl Fn(&[Ev]) -> bool) -> Vec<Ev> {
        let t = Instant::now();
        loop {
            let ev = self.events();
            if pred(&ev) {
                return ev;
            }
            assert!(
                t.elapsed() < timeout,
                "{what} not within {timeout:?}; events:\n{}\nworld log:\n{}",
                show_events(&ev),
                std::fs::read_to_string(self.dir.join("world.log")).unwrap_or_default()
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Sim time the world has reached: the last metrics row.
    fn sim_t(&self) -> f64 {
        let m = Metrics::read(&self.out());
        m.rows.last().map_or(0.0, |r| r[1])
    }
}

fn has(ev: &[Ev], name: &str, args: &str) -> bool {
    ev.iter().any(|e| e.is(name, args))
}

/// The world finished the run (exit 0 or 1: criteria are judged, not what is tested here)
/// and everyone exited.
fn finish(h: &mut Hosts, timeout: Duration) {
    let code = h.procs.wait("world", timeout);
    assert!(
        matches!(code, Some(0) | Some(1)),
        "world exit {code:?}; events:\n{}\nworld log:\n{}",
        show_events(&h.events()),
        std::fs::read_to_string(h.dir.join("world.log")).unwrap_or_default()
    );
    for id in (1..=8).map(|k| format!("uav{k}")).chain(["leader".into()]) {
        let c = h.procs.wait(&id, Duration::from_secs(10));
        assert_eq!(
            c,
            Some(0),
            "{id} exits 0 after the run; log:\n{}",
            std::fs::read_to_string(h.dir.join(format!("{id}.log"))).unwrap_or_default()
        );
    }
    read_summary(&h.out());
}

#[test]
fn router_of_an_agent_host_dies_and_returns() {
    agent_host_router_dies_and_returns(false);
}

/// The same over mutual TLS, each process with its own certificate and the routers granting
/// by common name, as the README's several-hosts TLS command lines.
#[test]
fn router_of_an_agent_host_dies_and_returns_over_tls() {
    agent_host_router_dies_and_returns(true);
}

fn agent_host_router_dies_and_returns(tls: bool) {
    let _g = heavy_lock();
    // 90 s of flight: lockstep across the routers runs at 1-6x real time here (the leader's
    // preview took it off the critical path), and the run must outlast the ~5 s of wall clock
    // to the router's return.
    let mut h = Hosts::with(if tls { "mh-c-tls" } else { "mh-c" }, 90.0, tls);
    h.start_run(20.0, 20.0);
    h.wait_for("run_started", Duration::from_secs(60), |e| {
        has(e, "run_started", "")
    });
    std::thread::sleep(Duration::from_millis(1500));
    let killed = now_ms();
    h.procs.kill("routerC");
    let ev = h.wait_for("C's agents lost", Duration::from_secs(10), |e| {
        (5..=8).all(|k| has(e, "agent_lost", &format!("uav{k}")))
    });
    let lost_ms: Vec<u128> = (5..=8)
        .map(|k| {
            let e = ev
                .iter()
                .find(|e| e.is("agent_lost", &format!("uav{k}")))
                .unwrap();
            e.wall.saturating_sub(killed)
        })
        .collect();
    let worst = *lost_ms.iter().max().unwrap();
    eprintln!("router C killed (tls: {tls}): agent_lost after {lost_ms:?} ms");
    assert!(
        worst <= ROUTER_LOSS_DETECT_MS,
        "agent_lost {worst} ms after router C died (bound {ROUTER_LOSS_DETECT_MS} ms)"
    );
    // Lockstep goes on with B's agents while C is down.
    let t_lost = h.sim_t();
    std::thread::sleep(Duration::from_secs(3));
    let t_back = h.sim_t();
    assert!(
        t_back > t_lost + 1.0,
        "the world kept ticking with B's agents: sim t {t_lost:.2} → {t_back:.2} s over 3 s"
    );
    let restarted = now_ms();
    h.start_router(2);
    let ev = h.wait_for("C's agents rejoin", Duration::from_secs(15), |e| {
        (5..=8).all(|k| {
            e.iter()
                .any(|x| x.is("agent_joined", &format!("uav{k}")) && x.wall >= restarted)
        })
    });
    let join_ms: Vec<u128> = (5..=8)
        .map(|k| {
            let e = ev
                .iter()
                .rev()
                .find(|e| e.is("agent_joined", &format!("uav{k}")))
                .unwrap();
            e.wall.saturating_sub(restarted)
        })
        .collect();
    eprintln!("router C back (tls: {tls}): agent_joined after {join_ms:?} ms");
    let worst = *join_ms.iter().max().unwrap();
    assert!(
        worst <= REJOIN_MS,
        "rejoined {worst} ms after router C came back (bound {REJOIN_MS} ms)"
    );
    // B's agents never missed a beat while C was down and coming back. Only events from the
    // kill on count: a slow first tick over TLS (handshakes, routes still being declared) can
    // mark everyone hung at t = 0, which is the start-up, not the outage under test.
    let outage: Vec<Ev> = ev.iter().filter(|e| e.wall >= killed).cloned().collect();
    for k in 1..=4 {
        let id = format!("uav{k}");
        assert!(
            !has(&outage, "agent_lost", &id) && !has(&outage, "agent_hung", &id),
            "{id} on host B was never lost or hung:\n{}",
            show_events(&ev)
        );
    }
    finish(&mut h, Duration::from_secs(240));
    let ev = h.events();
    assert!(has(&ev, "world_finished", ""), "{}", show_events(&ev));
}

#[test]
fn router_of_the_world_dies_and_returns() {
    let _g = heavy_lock();
    let mut h = Hosts::new("mh-a", 30.0);
    h.start_run(20.0, 20.0);
    h.wait_for("run_started", Duration::from_secs(60), |e| {
        has(e, "run_started", "")
    });
    std::thread::sleep(Duration::from_millis(1500));
    h.procs.kill("routerA");
    let ev = h.wait_for("link_lost", Duration::from_secs(10), |e| {
        has(e, "link_lost", "")
    });
    let t_lost = ev.iter().find(|e| e.is("link_lost", "")).unwrap().t;
    std::thread::sleep(Duration::from_secs(3));
    let restarted = now_ms();
    h.start_router(0);
    let ev = h.wait_for("link_restored", Duration::from_secs(20), |e| {
        has(e, "link_restored", "")
    });
    let back = ev.iter().find(|e| e.is("link_restored", "")).unwrap();
    eprintln!(
        "router A back: link_restored {} ms later ({})",
        back.wall.saturating_sub(restarted),
        back.args
    );
    assert!(
        (back.t - t_lost).abs() < 0.05,
        "time was held while the link was down: lost at t={t_lost}, restored at t={}",
        back.t
    );
    assert!(
        back.wall.saturating_sub(restarted) <= REJOIN_MS,
        "everyone rejoined within {REJOIN_MS} ms of router A's return: {}",
        back.args
    );
    finish(&mut h, Duration::from_secs(240));
    let ev = h.events();
    for e in &ev {
        assert!(
            !(e.name == "agent_lost" || e.name == "leader_lost"),
            "the world's own link loss is not anyone's loss:\n{}",
            show_events(&ev)
        );
    }
    assert!(has(&ev, "world_finished", ""), "{}", show_events(&ev));
}

#[test]
fn router_of_the_world_never_returns() {
    let _g = heavy_lock();
    let mut h = Hosts::new("mh-a-gone", 60.0);
    h.start_run(2.0, 4.0);
    h.wait_for("run_started", Duration::from_secs(60), |e| {
        has(e, "run_started", "")
    });
    std::thread::sleep(Duration::from_millis(1000));
    let killed = Instant::now();
    h.procs.kill("routerA");
    let code = h.procs.wait("world", Duration::from_secs(20));
    let took = killed.elapsed();
    let log = std::fs::read_to_string(h.dir.join("world.log")).unwrap_or_default();
    assert_eq!(code, Some(3), "the world ends with an error: {log}");
    assert!(
        log.contains("zenoh router was gone for 2.0 s"),
        "a clear error names the cause: {log}"
    );
    assert!(
        took < Duration::from_secs(8),
        "the world gave up after its 2 s rejoin timeout, took {took:?}"
    );
    // The outputs stay readable.
    let ev = h.events();
    assert!(
        has(&ev, "link_lost", "") && has(&ev, "aborted", ""),
        "{}",
        show_events(&ev)
    );
    let m = Metrics::read(&h.out());
    assert!(!m.rows.is_empty() && m.partial == 0, "metrics.csv complete");
    read_summary(&h.out());
    // The agents and the leader (rejoin 4 s) give up too; B and C keep routing.
    let t = Instant::now();
    loop {
        let left: Vec<String> = h
            .procs
            .running()
            .into_iter()
            .filter(|n| !n.starts_with("router"))
            .collect();
        if left.is_empty() {
            break;
        }
        assert!(
            t.elapsed() < Duration::from_secs(15),
            "still running 15 s after the world ended: {left:?}"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}
