//! `skein bench`: lockstep tick cost against agent count, distributed vs in-process vs the
//! raw zenoh floor (SPEC §8).
//!
//! Scenarios are generated into `<out>/work/`: the text of `scenarios/demo/hover8.toml`
//! (10 ms control tick, 1 ms physics) with the topology replaced by a generated ring
//! (undirected cycle, every agent hears its 2 neighbours, uav1 pinned) or full graph, rerun
//! recording off and the pass criteria dropped.
//!
//! What each column measures, over the same tick count T (`--ticks`):
//! - **distributed**: `skein run <scn> --duration T·dt --no-plots --no-recording` as a child
//!   of this binary, i.e. the launcher's own code path spawning world, leader and agents. The
//!   tick loop alone is `wall_time_s` of `summary.toml` (clock started in `Outputs::create`,
//!   stopped in `Outputs::finish`) minus the world's startup wait, which the world logs as
//!   `startup_ms=` on its "all processes up; running" line in `logs/world.log`. What is left
//!   is ticks 0..T plus the end message, so process spawn, zenoh session setup and the
//!   liveliness handshake are excluded. If that log line is missing, the bench falls back to
//!   running T and 2T ticks and using the difference of the two wall times.
//! - **in-process**: `InProc::tick` called T times in this process, with no outputs.
//! - **floor**: the SPEC §8 round trip. This process is a zenoh router on a free
//!   `tcp/127.0.0.1` port; N `skein bench-floor-agent` child processes are clients. Each
//!   tick the hub sends one 200-byte message to every agent on its own key and waits for one
//!   48-byte reply from each. Publishers are express, and both sides use
//!   `lowlatency = true, qos = false`, as the launcher does. 20 warm-up ticks are not timed.
//!
//! RT factor = 10 ms / (µs per tick). Results go to stdout and `<out>/bench.toml`.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{mpsc, Arc, Condvar, Mutex};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use anyhow::{bail, Context, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;
use skein_core::bus::{Bus, BusConfig};

use crate::inproc::InProc;

/// Base scenario text; only the topology, duration, recording and criteria are changed.
const BASE_SCENARIO: &str = include_str!("../scenarios/demo/hover8.toml");
/// State (hub → agent) and command (agent → hub) sizes of the floor, bytes.
const FLOOR_STATE_BYTES: usize = 200;
const FLOOR_REPLY_BYTES: usize = 48;
const FLOOR_WARMUP: u64 = 20;

#[derive(Args, Debug, Clone)]
pub struct BenchArgs {
    /// Ring sizes to measure.
    #[arg(long, value_delimiter = ',')]
    pub agents: Option<Vec<usize>>,
    /// Full-graph sizes to measure (`--full` with no value: none).
    #[arg(long, value_delimiter = ',', num_args = 0..)]
    pub full: Option<Vec<usize>>,
    /// Control ticks per measurement (10 ms each).
    #[arg(long)]
    pub ticks: Option<u64>,
    /// 300 ticks, rings of 1, 8 and 16 agents.
    #[arg(long)]
    pub quick: bool,
    /// Output folder (default runs/bench-<unix time>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Skip the distributed runs.
    #[arg(long)]
    pub no_distributed: bool,
    /// Skip the zenoh floor.
    #[arg(long)]
    pub no_floor: bool,
    /// Diagnostic: floor agents also publish a 48-byte share each tick that the hub routes
    /// to their two ring neighbours (the share traffic of a ring run, without any work).
    #[arg(long)]
    pub floor_shares: bool,
    /// Diagnostic: floor agents reply from their own thread (the subscriber callback hands
    /// the tick over a channel) instead of from inside zenoh's callback.
    #[arg(long)]
    pub floor_reply_thread: bool,
    /// Diagnostic: run the floor's agents under `taskset -c LIST` (the hub is this process:
    /// pin it with `taskset -c` on the bench itself).
    #[arg(long)]
    pub floor_agent_cpus: Option<String>,
    /// The transport of the distributed runs and the floor: `tcp` (127.0.0.1) or `unixsock`
    /// (Unix-domain sockets), as `skein run --transport`.
    #[arg(long, default_value = "tcp", value_parser = ["tcp", "unixsock"])]
    pub transport: String,
    /// zenoh's thread pools in the floor's agents and in every process of a distributed run,
    /// each measured in turn on the same cases: `compact` (one worker, Skein's default) and/or
    /// `zenoh` (zenoh's own 6 workers). The floor's hub, this process, keeps its own.
    #[arg(long, value_delimiter = ',', default_value = "compact", value_parser = ["compact", "zenoh"])]
    pub zenoh_runtime: Vec<String>,
    /// Cable physics instead: µs per step, VI vs RK4 (Table 4.1 system; 1-40 links).
    #[arg(long)]
    pub cable: bool,
}

/// The floor's agent side, spawned by `skein bench` (hidden subcommand).
#[derive(Args, Debug, Clone)]
pub struct FloorArgs {
    /// The hub's endpoint, tcp/127.0.0.1:PORT.
    #[arg(long)]
    pub connect: String,
    /// Key prefix of this floor run.
    #[arg(long)]
    pub prefix: String,
    #[arg(long)]
    pub index: usize,
    /// Ring size: publish a share to, and hear shares from, the two ring neighbours.
    #[arg(long)]
    pub ring: Option<usize>,
    /// Reply from this process's own thread, not from zenoh's callback.
    #[arg(long)]
    pub reply_thread: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "lowercase")]
enum Graph {
    Ring,
    Full,
}

impl Graph {
    fn name(self) -> &'static str {
        match self {
            Graph::Ring => "ring",
            Graph::Full => "full",
        }
    }
}

#[derive(Debug, Clone, Serialize)]
struct Row {
    graph: Graph,
    agents: usize,
    /// zenoh's thread pools (`--zenoh-runtime`).
    zenoh_runtime: String,
    distributed_us_per_tick: f64,
    distributed_rt: f64,
    inproc_us_per_tick: f64,
    inproc_rt: f64,
    floor_us_per_tick: f64,
    distributed_over_floor: f64,
    distributed_over_inproc: f64,
    /// How the distributed tick-loop time was obtained.
    distributed_method: String,
}

#[derive(Serialize)]
struct Report {
    /// The floor included ring-neighbour share traffic (`--floor-shares`).
    floor_shares: bool,
    ticks: u64,
    control_dt_s: f64,
    physics_dt_s: f64,
    cores: usize,
    unix_time: u64,
    row: Vec<Row>,
}

fn unix_time() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_secs())
}

fn ids(n: usize) -> Vec<String> {
    (1..=n).map(|i| format!("uav{i}")).collect()
}

/// Topology text: ring = undirected cycle (a single edge at n = 2, none at n = 1), or the
/// complete graph. uav1 is pinned.
fn topology_text(g: Graph, n: usize) -> String {
    let nodes = ids(n);
    let mut edges: Vec<(usize, usize)> = Vec::new();
    match g {
        Graph::Ring if n == 2 => edges.push((0, 1)),
        Graph::Ring if n > 2 => edges.extend((0..n).map(|i| (i, (i + 1) % n))),
        Graph::Ring => {}
        Graph::Full => {
            for i in 0..n {
                edges.extend((i + 1..n).map(|j| (i, j)));
            }
        }
    }
    let mut s = format!(
        "# generated by skein bench\nname = \"{}{n}\"\nundirected = true\nnodes = [{}]\npinned = {{ uav1 = 1.0 }}\nedges = [\n",
        g.name(),
        nodes
            .iter()
            .map(|id| format!("{id:?}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    for (a, b) in edges {
        let _ = writeln!(s, "  {{ from = {:?}, to = {:?} }},", nodes[a], nodes[b]);
    }
    s.push_str("]\n");
    s
}

/// Scenario text from hover8 with the topology at `topo`, `ticks` ticks long.
fn scenario_text(name: &str, topo: &Path, ticks: u64) -> Result<String> {
    let mut t: toml::Table = BASE_SCENARIO.parse().context("parsing hover8.toml")?;
    let dt = t
        .get("time")
        .and_then(|v| v.get("control_dt"))
        .and_then(toml::Value::as_float)
        .context("hover8.toml has no time.control_dt")?;
    t.insert("name".into(), name.into());
    t.insert(
        "description".into(),
        "generated by skein bench from hover8.toml".into(),
    );
    t.insert("duration".into(), (ticks as f64 * dt).into());
    t.remove("criteria");
    let tab = |t: &toml::Table, k: &str| -> toml::Table {
        t.get(k)
            .and_then(|v| v.as_table())
            .cloned()
            .unwrap_or_default()
    };
    let mut topology = tab(&t, "topology");
    topology.insert("file".into(), topo.display().to_string().into());
    t.insert("topology".into(), topology.into());
    let mut rec = tab(&t, "recording");
    rec.insert("rerun".into(), false.into());
    t.insert("recording".into(), rec.into());
    let mut time = tab(&t, "time");
    time.insert("startup_timeout".into(), 120.0.into());
    t.insert("time".into(), time.into());
    Ok(toml::to_string(&t)?)
}

struct Case {
    graph: Graph,
    n: usize,
    scenario: PathBuf,
}

fn write_case(work: &Path, g: Graph, n: usize, ticks: u64) -> Result<Case> {
    let topo = work.join(format!("{}{n}.topology.toml", g.name()));
    std::fs::write(&topo, topology_text(g, n))
        .with_context(|| format!("writing {}", topo.display()))?;
    let topo = topo.canonicalize()?;
    let name = format!("bench-{}{n}", g.name());
    let text = scenario_text(&name, &topo, ticks)?;
    let scenario = work.join(format!("{name}.toml"));
    std::fs::write(&scenario, text).with_context(|| format!("writing {}", scenario.display()))?;
    // Validate before anything is spawned.
    crate::procs::load(&scenario, None)?;
    Ok(Case {
        graph: g,
        n,
        scenario,
    })
}

pub fn run(a: BenchArgs) -> Result<u8> {
    if a.cable {
        return crate::bench_cable::run(if a.quick { 500 } else { 3000 });
    }
    let ticks = a.ticks.unwrap_or(if a.quick { 300 } else { 1000 });
    if ticks == 0 {
        bail!("--ticks must be > 0");
    }
    let rings = a.agents.clone().unwrap_or_else(|| {
        if a.quick {
            vec![1, 8, 16]
        } else {
            vec![1, 8, 16, 32, 64]
        }
    });
    let fulls = a.full.clone().unwrap_or_else(|| vec![8, 16]);
    if let Some(&n) = rings.iter().chain(&fulls).find(|&&n| n == 0 || n > 128) {
        bail!("agent counts must be 1..=128, got {n}");
    }
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("runs").join(format!("bench-{}", unix_time())));
    let work = out.join("work");
    std::fs::create_dir_all(&work).with_context(|| format!("creating {}", work.display()))?;
    let out = out.canonicalize()?;
    let work = work.canonicalize()?;
    let exe = std::env::current_exe().context("locating the skein binary")?;

    let mut cases = Vec::new();
    for &n in &rings {
        cases.push(write_case(&work, Graph::Ring, n, ticks)?);
    }
    for &n in &fulls {
        cases.push(write_case(&work, Graph::Full, n, ticks)?);
    }
    let mut floor_ns: Vec<usize> = cases.iter().map(|c| c.n).collect();
    floor_ns.sort_unstable();
    floor_ns.dedup();
    let nrt = a.zenoh_runtime.len();
    let steps = cases.len() * (1 + nrt * usize::from(!a.no_distributed))
        + if a.no_floor { 0 } else { floor_ns.len() * nrt };
    let pb = ProgressBar::new(steps as u64);
    pb.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:30}] {pos}/{len} {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    println!(
        "skein bench: {ticks} ticks of 10 ms (1 ms physics), rings {rings:?}, full {fulls:?} -> {}",
        out.display()
    );

    // Progress lines go above the bar, or to stderr when there is no terminal.
    let note = |s: String| {
        if pb.is_hidden() {
            eprintln!("{s}");
        } else {
            pb.println(s);
        }
    };
    let mut floors: BTreeMap<(usize, String), f64> = BTreeMap::new();
    let mut rows = Vec::new();
    for c in &cases {
        let label = format!("{} N={}", c.graph.name(), c.n);
        pb.set_message(format!("{label}: in-process"));
        let inproc = inproc_us(&c.scenario, ticks)?;
        pb.inc(1);
        note(format!("{label}: in-process {inproc:.1} µs/tick"));

        for rt in &a.zenoh_runtime {
            let key = (c.n, rt.clone());
            if !a.no_floor && !floors.contains_key(&key) {
                pb.set_message(format!("N={} {rt}: zenoh floor", c.n));
                let f = floor_us(&exe, c.n, ticks, &work, &a, rt)?;
                pb.inc(1);
                note(format!("N={} {rt}: floor {f:.1} µs/tick", c.n));
                floors.insert(key.clone(), f);
            }
            let floor = floors.get(&key).copied().unwrap_or(f64::NAN);

            let (dist, method) = if a.no_distributed {
                (f64::NAN, "skipped".to_string())
            } else {
                pb.set_message(format!("{label} {rt}: distributed"));
                let r = distributed_us(&exe, c, ticks, &out, &a.transport, rt)?;
                pb.inc(1);
                note(format!(
                    "{label} {rt}: distributed {:.1} µs/tick ({})",
                    r.0, r.1
                ));
                r
            };
            let rtf = |us: f64| 10_000.0 / us;
            rows.push(Row {
                graph: c.graph,
                agents: c.n,
                zenoh_runtime: rt.clone(),
                distributed_us_per_tick: dist,
                distributed_rt: rtf(dist),
                inproc_us_per_tick: inproc,
                inproc_rt: rtf(inproc),
                floor_us_per_tick: floor,
                distributed_over_floor: dist / floor,
                distributed_over_inproc: dist / inproc,
                distributed_method: method,
            });
        }
    }
    pb.finish_and_clear();

    let table = render(&rows, ticks);
    println!("{table}");
    let report = Report {
        floor_shares: a.floor_shares,
        ticks,
        control_dt_s: 0.01,
        physics_dt_s: 0.001,
        cores: std::thread::available_parallelism().map_or(0, |n| n.get()),
        unix_time: unix_time(),
        row: rows,
    };
    let mut text = String::from("# skein bench: µs per lockstep tick; rt = 10 ms / µs per tick\n");
    text.push_str(&toml::to_string(&toml_safe(&report)?)?);
    let path = out.join("bench.toml");
    std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
    println!("wrote {}", path.display());
    Ok(0)
}

/// The report as a TOML value with skipped (NaN) measurements left out: serde_json maps a
/// non-finite float to null, and nulls are dropped.
fn toml_safe(r: &Report) -> Result<toml::Value> {
    let v = serde_json::to_value(r)?;
    fn conv(v: serde_json::Value) -> Option<toml::Value> {
        Some(match v {
            serde_json::Value::Null => return None,
            serde_json::Value::Bool(b) => b.into(),
            serde_json::Value::Number(n) => match n.as_i64() {
                Some(i) => i.into(),
                None => n.as_f64()?.into(),
            },
            serde_json::Value::String(s) => s.into(),
            serde_json::Value::Array(a) => {
                toml::Value::Array(a.into_iter().filter_map(conv).collect())
            }
            serde_json::Value::Object(o) => toml::Value::Table(
                o.into_iter()
                    .filter_map(|(k, v)| conv(v).map(|v| (k, v)))
                    .collect(),
            ),
        })
    }
    conv(v).context("empty report")
}

fn render(rows: &[Row], ticks: u64) -> String {
    let f = |v: f64, p: usize| {
        if v.is_finite() {
            format!("{v:.p$}")
        } else {
            "-".into()
        }
    };
    let mut s = format!(
        "\n{ticks} ticks, 10 ms control / 1 ms physics; µs per lockstep tick, RT = 10 ms / tick\n"
    );
    let _ = writeln!(
        s,
        "{:<5} {:>4} {:>8} {:>11} {:>8} {:>11} {:>8} {:>10} {:>10} {:>11}",
        "graph",
        "N",
        "zenoh rt",
        "dist µs",
        "dist RT",
        "inproc µs",
        "inp RT",
        "floor µs",
        "dist/flr",
        "dist/inp"
    );
    for r in rows {
        let _ = writeln!(
            s,
            "{:<5} {:>4} {:>8} {:>11} {:>8} {:>11} {:>8} {:>10} {:>10} {:>11}",
            r.graph.name(),
            r.agents,
            r.zenoh_runtime,
            f(r.distributed_us_per_tick, 0),
            f(r.distributed_rt, 1),
            f(r.inproc_us_per_tick, 1),
            f(r.inproc_rt, 0),
            f(r.floor_us_per_tick, 0),
            f(r.distributed_over_floor, 2),
            f(r.distributed_over_inproc, 1),
        );
    }
    s
}

// ------------------------------------------------------------------------------------------
// In-process

fn inproc_us(scenario: &Path, ticks: u64) -> Result<f64> {
    let scn = crate::procs::load(scenario, None)?;
    debug_assert_eq!(scn.ticks, ticks);
    let mut sim = InProc::new(&scn, scn.raw.seed)?;
    let t0 = Instant::now();
    for _ in 0..ticks {
        sim.tick(|_| {});
    }
    let el = t0.elapsed();
    std::hint::black_box(sim.world.bodies());
    Ok(el.as_secs_f64() * 1e6 / ticks as f64)
}

// ------------------------------------------------------------------------------------------
// Distributed

/// One `skein run`: (summary wall_time_s, startup_ms from the world log if present).
fn skein_run(
    exe: &Path,
    scenario: &Path,
    ticks: u64,
    dir: &Path,
    transport: &str,
    rt: &str,
) -> Result<(f64, Option<f64>)> {
    if dir.exists() {
        std::fs::remove_dir_all(dir)?;
    }
    std::fs::create_dir_all(dir)?;
    let log = File::create(dir.join("launcher.log"))?;
    let log2 = log.try_clone()?;
    let dur = format!("{}", ticks as f64 * 0.01);
    let st = Command::new(exe)
        .arg("run")
        .arg(scenario)
        .args(["--duration", &dur, "--no-plots", "--no-recording"])
        .args(["--transport", transport, "--out"])
        .arg(dir)
        // The same filter as the default, without colours so the world log parses.
        .env("RUST_LOG", "info,zenoh=warn,zenoh_transport=error,re_=warn")
        .env("NO_COLOR", "1")
        .env("ZENOH_RUNTIME", runtime_env(rt))
        .stdin(Stdio::null())
        .stdout(Stdio::from(log))
        .stderr(Stdio::from(log2))
        .status()
        .context("spawning skein run")?;
    let summary = dir.join("summary.toml");
    let text = std::fs::read_to_string(&summary).with_context(|| {
        format!(
            "skein run exited with {st} and wrote no {}; see {}",
            summary.display(),
            dir.join("launcher.log").display()
        )
    })?;
    let t: toml::Table = text.parse()?;
    let m = t
        .get("metrics")
        .and_then(|m| m.as_table())
        .context("summary.toml has no [metrics]")?;
    let num = |k: &str| {
        m.get(k)
            .and_then(|v| v.as_float().or(v.as_integer().map(|i| i as f64)))
    };
    let wall = num("wall_time_s").context("summary.toml has no wall_time_s")?;
    let got = num("ticks").unwrap_or(0.0) as u64;
    if got != ticks {
        bail!("{}: ran {got} ticks, expected {ticks}", summary.display());
    }
    for k in ["late_commands", "messages_dropped", "commands_rejected"] {
        if num(k).unwrap_or(0.0) > 0.0 {
            eprintln!(
                "warning: {}: {k} = {} (timeouts inflate the tick time)",
                summary.display(),
                num(k).unwrap_or(0.0)
            );
        }
    }
    let wlog = std::fs::read_to_string(dir.join("logs").join("world.log")).unwrap_or_default();
    Ok((wall, startup_ms(&wlog)))
}

/// `startup_ms=N` from the world's "all processes up" line (ANSI escapes stripped).
fn startup_ms(log: &str) -> Option<f64> {
    let line = log.lines().find(|l| l.contains("all processes up"))?;
    let mut plain = String::with_capacity(line.len());
    let mut esc = false;
    for ch in line.chars() {
        match (esc, ch) {
            (false, '\x1b') => esc = true,
            (true, c) if c.is_ascii_alphabetic() => esc = false,
            (true, _) => {}
            (false, c) => plain.push(c),
        }
    }
    let rest = &plain[plain.find("startup_ms=")? + "startup_ms=".len()..];
    let digits: String = rest.chars().take_while(char::is_ascii_digit).collect();
    digits.parse().ok()
}

fn distributed_us(
    exe: &Path,
    c: &Case,
    ticks: u64,
    out: &Path,
    transport: &str,
    rt: &str,
) -> Result<(f64, String)> {
    let dir = out
        .join("runs")
        .join(format!("{}{}-{rt}", c.graph.name(), c.n));
    let (wall, startup) = skein_run(exe, &c.scenario, ticks, &dir, transport, rt)?;
    if let Some(ms) = startup {
        let loop_s = wall - ms / 1000.0;
        return Ok((
            loop_s * 1e6 / ticks as f64,
            "wall_time_s - startup_ms".into(),
        ));
    }
    // No startup line: cancel startup with a second run twice as long.
    let scn2 = c.scenario.with_extension("2x.toml");
    let text = std::fs::read_to_string(&c.scenario)?;
    let mut t: toml::Table = text.parse()?;
    let d = t
        .get("duration")
        .and_then(toml::Value::as_float)
        .unwrap_or(0.0);
    t.insert("duration".into(), (2.0 * d).into());
    std::fs::write(&scn2, toml::to_string(&t)?)?;
    let dir2 = out
        .join("runs")
        .join(format!("{}{}-{rt}-2x", c.graph.name(), c.n));
    let (wall2, _) = skein_run(exe, &scn2, 2 * ticks, &dir2, transport, rt)?;
    Ok((
        (wall2 - wall) * 1e6 / ticks as f64,
        "wall_time_s(2T) - wall_time_s(T)".into(),
    ))
}

/// The `ZENOH_RUNTIME` a child gets for a `--zenoh-runtime` name.
fn runtime_env(name: &str) -> &'static str {
    match name {
        "zenoh" => "()",
        _ => skein_core::bus::COMPACT_RUNTIME,
    }
}

// ------------------------------------------------------------------------------------------
// Raw zenoh floor

struct Hub {
    tick: u64,
    got: usize,
    alive: usize,
}

fn kill_children(children: &mut [Child]) {
    for c in children {
        let _ = c.kill();
        let _ = c.wait();
    }
}

fn floor_us(exe: &Path, n: usize, ticks: u64, work: &Path, a: &BenchArgs, rt: &str) -> Result<f64> {
    let ep = if a.transport == "unixsock" {
        let p = work.join(format!("floor-{n}.sock"));
        let _ = std::fs::remove_file(&p);
        format!("unixsock-stream/{}", p.display())
    } else {
        format!("tcp/127.0.0.1:{}", crate::launcher::free_port()?)
    };
    let prefix = format!("skein-bench/floor-{}-{n}", std::process::id());
    let bus = Bus::open(&BusConfig::router(&ep, true))?;
    let hub = Arc::new((
        Mutex::new(Hub {
            tick: u64::MAX,
            got: 0,
            alive: 0,
        }),
        Condvar::new(),
    ));
    let mut subs = Vec::new();
    {
        let h = hub.clone();
        subs.push(bus.subscribe(format!("{prefix}/c/*"), move |_, bytes| {
            let Some(k) = bytes.get(..8).and_then(|b| b.try_into().ok()) else {
                return;
            };
            let (m, cv) = &*h;
            let mut b = m.lock().unwrap_or_else(|p| p.into_inner());
            if u64::from_le_bytes(k) == b.tick {
                b.got += 1;
                if b.got == n {
                    cv.notify_one();
                }
            }
        })?);
    }
    {
        let h = hub.clone();
        subs.push(bus.watch(format!("{prefix}/alive/*"), move |_, alive| {
            let (m, cv) = &*h;
            let mut b = m.lock().unwrap_or_else(|p| p.into_inner());
            if alive {
                b.alive += 1;
            } else {
                b.alive = b.alive.saturating_sub(1);
            }
            cv.notify_one();
        })?);
    }
    let _token = bus.token(format!("{prefix}/hub"))?;
    let pubs = (0..n)
        .map(|i| bus.publisher(format!("{prefix}/s/{i}")))
        .collect::<Result<Vec<_>, _>>()?;
    let end = bus.publisher(format!("{prefix}/end"))?;

    let mut children = Vec::with_capacity(n);
    for i in 0..n {
        let log = File::create(work.join(format!("floor{n}-agent{i}.log")))?;
        let log2 = log.try_clone()?;
        let mut cmd = match &a.floor_agent_cpus {
            Some(cpus) => {
                let mut c = Command::new("taskset");
                c.args(["-c", cpus]).arg(exe);
                c
            }
            None => Command::new(exe),
        };
        let child = cmd
            .args(["bench-floor-agent", "--connect", &ep, "--prefix", &prefix])
            .args(["--index", &i.to_string()])
            .args(if a.floor_shares {
                vec!["--ring".to_string(), n.to_string()]
            } else {
                vec![]
            })
            .args(a.floor_reply_thread.then_some("--reply-thread"))
            .env("ZENOH_RUNTIME", runtime_env(rt))
            .env("NO_COLOR", "1")
            .stdin(Stdio::null())
            .stdout(Stdio::from(log))
            .stderr(Stdio::from(log2))
            .spawn();
        match child {
            Ok(c) => children.push(c),
            Err(e) => {
                kill_children(&mut children);
                return Err(e).context("spawning a floor agent");
            }
        }
    }

    let result = (|| -> Result<f64> {
        let (m, cv) = &*hub;
        {
            let t0 = Instant::now();
            let mut b = m.lock().unwrap_or_else(|p| p.into_inner());
            while b.alive < n {
                let left = Duration::from_secs(60).saturating_sub(t0.elapsed());
                if left.is_zero() {
                    bail!("floor: only {} of {n} agents came up in 60 s", b.alive);
                }
                b = cv
                    .wait_timeout(b, left)
                    .unwrap_or_else(|p| p.into_inner())
                    .0;
            }
        }
        let mut buf = [0u8; FLOOR_STATE_BYTES];
        let mut t0 = Instant::now();
        for k in 0..FLOOR_WARMUP + ticks {
            if k == FLOOR_WARMUP {
                t0 = Instant::now();
            }
            {
                let mut b = m.lock().unwrap_or_else(|p| p.into_inner());
                b.tick = k;
                b.got = 0;
            }
            buf[..8].copy_from_slice(&k.to_le_bytes());
            for p in &pubs {
                p.send_raw(&buf)?;
            }
            let deadline = Instant::now() + Duration::from_secs(5);
            let mut b = m.lock().unwrap_or_else(|p| p.into_inner());
            while b.got < n {
                let left = deadline.saturating_duration_since(Instant::now());
                if left.is_zero() {
                    bail!("floor: tick {k}: {} of {n} replies after 5 s", b.got);
                }
                b = cv
                    .wait_timeout(b, left)
                    .unwrap_or_else(|p| p.into_inner())
                    .0;
            }
        }
        Ok(t0.elapsed().as_secs_f64() * 1e6 / ticks as f64)
    })();

    let _ = end.send_raw(b"end");
    let t0 = Instant::now();
    for c in &mut children {
        loop {
            match c.try_wait() {
                Ok(Some(_)) => break,
                Ok(None) if t0.elapsed() < Duration::from_secs(5) => {
                    std::thread::sleep(Duration::from_millis(5));
                }
                _ => {
                    let _ = c.kill();
                    let _ = c.wait();
                    break;
                }
            }
        }
    }
    drop(subs);
    bus.close();
    result
}

/// One floor agent's replies: the command and, in ring mode, the share.
struct FloorReply {
    cmd: skein_core::bus::Pub,
    share: Option<skein_core::bus::Pub>,
    buf: [u8; FLOOR_REPLY_BYTES],
}

impl FloorReply {
    fn send(&mut self, k: &[u8]) {
        self.buf[..8].copy_from_slice(k);
        if let Some(s) = &self.share {
            let _ = s.send_raw(&self.buf[..]);
        }
        let _ = self.cmd.send_raw(&self.buf[..]);
    }
}

/// What wakes a floor agent's own thread.
enum FloorWake {
    Tick([u8; 8]),
    End,
}

/// `skein bench-floor-agent`: answer every state with one reply until the hub says end.
pub fn floor_agent(a: FloorArgs) -> Result<u8> {
    let bus = Bus::open(&BusConfig::client(&a.connect, true))?;
    let reply = Arc::new(Mutex::new(FloorReply {
        cmd: bus.publisher(format!("{}/c/{}", a.prefix, a.index))?,
        share: match a.ring {
            Some(n) if n > 1 => Some(bus.publisher(format!("{}/sh/{}", a.prefix, a.index))?),
            _ => None,
        },
        buf: [0u8; FLOOR_REPLY_BYTES],
    }));
    let (tx, rx) = mpsc::channel::<FloorWake>();
    let mut subs = Vec::new();
    if let Some(n) = a.ring.filter(|&n| n > 1) {
        let mut nbrs = vec![(a.index + 1) % n, (a.index + n - 1) % n];
        nbrs.dedup();
        for j in nbrs {
            subs.push(bus.subscribe(format!("{}/sh/{j}", a.prefix), |_, b| {
                std::hint::black_box(b);
            })?);
        }
    }
    {
        let (reply, tx, own) = (reply.clone(), tx.clone(), a.reply_thread);
        subs.push(
            bus.subscribe(format!("{}/s/{}", a.prefix, a.index), move |_, bytes| {
                let Some(k) = bytes.get(..8).and_then(|k| <[u8; 8]>::try_from(k).ok()) else {
                    return;
                };
                if own {
                    let _ = tx.send(FloorWake::Tick(k));
                } else {
                    reply.lock().unwrap_or_else(|p| p.into_inner()).send(&k);
                }
            })?,
        );
    }
    {
        let tx = tx.clone();
        subs.push(bus.subscribe(format!("{}/end", a.prefix), move |_, _| {
            let _ = tx.send(FloorWake::End);
        })?);
    }
    subs.push(bus.watch(format!("{}/hub", a.prefix), move |_, alive| {
        if !alive {
            let _ = tx.send(FloorWake::End);
        }
    })?);
    let _token = bus.token(format!("{}/alive/{}", a.prefix, a.index))?;
    // The hub ends the run, or disappears; never outlive it by more than 10 minutes.
    while let Ok(FloorWake::Tick(k)) = rx.recv_timeout(Duration::from_secs(600)) {
        reply.lock().unwrap_or_else(|p| p.into_inner()).send(&k);
    }
    drop(subs);
    bus.close();
    Ok(0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn startup_line_parses_with_and_without_colour() {
        let plain = "2025-01-01T00:00:00.1Z  INFO skein_world::process: all processes up; running agents=8 startup_ms=1234";
        assert_eq!(startup_ms(plain), Some(1234.0));
        let ansi = "\x1b[2m2025\x1b[0m \x1b[32m INFO\x1b[0m all processes up; running \x1b[3magents\x1b[0m\x1b[2m=\x1b[0m8 \x1b[3mstartup_ms\x1b[0m\x1b[2m=\x1b[0m77";
        assert_eq!(startup_ms(ansi), Some(77.0));
        assert_eq!(startup_ms("nothing"), None);
    }

    #[test]
    fn generated_topologies_parse() {
        for (g, n, edges) in [
            (Graph::Ring, 1, 0),
            (Graph::Ring, 2, 1),
            (Graph::Ring, 16, 16),
            (Graph::Full, 8, 28),
        ] {
            let text = topology_text(g, n);
            let t = skein_core::topology::Topology::parse(&text, Path::new("gen.toml"))
                .expect("valid topology");
            assert_eq!(t.nodes.len(), n);
            let directed: usize = t.in_nbrs.iter().map(Vec::len).sum();
            assert_eq!(directed, 2 * edges, "{g:?} {n}");
        }
    }
}
