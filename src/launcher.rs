//! `skein run`: validate, start the world (which hosts the embedded zenoh endpoint on a free
//! 127.0.0.1 port), the leader and one agent per topology node as child processes; write
//! `processes.toml`; wait; print a one-screen summary; exit 0/1/2 (SPEC §9).

use std::fs::File;
use std::net::{TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use anyhow::{bail, Context, Result};
use clap::Args;
use skein_core::summary::Summary;
use skein_world::viz::VizConfig;

use crate::procs::load;

#[derive(Args, Debug, Clone)]
pub struct RunArgs {
    pub scenario: PathBuf,
    /// Run world, leader and agents inside this process (no zenoh).
    #[arg(long)]
    pub inproc: bool,
    /// Override the scenario's duration, s.
    #[arg(long, value_parser = crate::procs::positive_seconds)]
    pub duration: Option<f64>,
    #[arg(long)]
    pub seed: Option<u64>,
    /// Run folder (default runs/<scenario>-<timestamp>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Pace to wall time, optionally F times faster.
    #[arg(long, num_args = 0..=1, default_missing_value = "1.0")]
    pub realtime: Option<f64>,
    /// Spawn the rerun viewer (when `rerun` is on PATH) and stream to it.
    #[arg(long)]
    pub viewer: bool,
    /// Stream to a running rerun viewer at this URL.
    #[arg(long)]
    pub connect: Option<String>,
    /// Use this zenoh endpoint (e.g. a zenohd router) instead of the embedded one.
    #[arg(long)]
    pub zenoh_connect: Option<String>,
    /// Do not write recording.rrd.
    #[arg(long)]
    pub no_recording: bool,
    /// Zenoh user/password authentication plus per-agent access control, with per-run
    /// credentials: a process without agent i's credentials can neither publish `cmd/i` nor
    /// read another agent's state.
    #[arg(long)]
    pub secure: bool,
    /// `--secure` over mutual TLS instead of user/password: a CA of the run's own, a
    /// certificate per process (common name = its id) in `<out>/tls/`, access control by
    /// common name. What crosses a network cannot be read or forged (implies --secure).
    #[arg(long)]
    pub tls: bool,
    /// Don't write PNG plots at the end.
    #[arg(long)]
    pub no_plots: bool,
    /// The embedded endpoint's transport on this machine: `tcp` (127.0.0.1, the default) or
    /// `unixsock` (a Unix-domain socket in the temp folder). Ignored with --zenoh-connect and
    /// --secure, which stay on TCP.
    #[arg(long, default_value = "tcp", value_parser = ["tcp", "unixsock"])]
    pub transport: String,
    /// Start every process but this agent's and wait for it to join by hand (Python flight
    /// software: `skein.Agent(run_dir, id).run(update)`). Repeatable.
    #[arg(long = "external", value_name = "ID")]
    pub external: Vec<String>,
}

/// A spawned child with its role id.
pub struct Proc {
    pub id: String,
    pub child: Child,
}

pub fn free_port() -> Result<u16> {
    let l = TcpListener::bind("127.0.0.1:0").context("no free 127.0.0.1 port")?;
    Ok(l.local_addr()?.port())
}

pub(crate) fn now_stamp() -> String {
    let s = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    // UTC yyyymmdd-hhmmss without a date crate.
    let (days, rem) = (s / 86_400, s % 86_400);
    let (y, m, d) = civil_from_days(days as i64);
    format!(
        "{y:04}{m:02}{d:02}-{:02}{:02}{:02}",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let y = yoe + era * 400;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (if m <= 2 { y + 1 } else { y }, m, d)
}

pub(crate) fn spawn_env(
    exe: &Path,
    args: &[String],
    log: &Path,
    env: &[(&str, String)],
) -> Result<Child> {
    let f = File::create(log).with_context(|| format!("creating {}", log.display()))?;
    let f2 = f.try_clone()?;
    let mut cmd = Command::new(exe);
    for (k, v) in env {
        cmd.env(k, v);
    }
    cmd.args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::from(f))
        .stderr(Stdio::from(f2))
        .spawn()
        .with_context(|| format!("spawning {}", exe.display()))
}

pub fn write_processes(
    path: &Path,
    procs: &[Proc],
    scn: Option<&skein_core::scenario::Scenario>,
) -> Result<()> {
    let mut s = String::from("# pid of every child process; `kill -9 <pid>` injects a fault\n");
    // What each agent flies, as comment lines (the pid lines stay `id = pid` for scripts):
    // a mixed world lists several kinds.
    if let Some(scn) = scn {
        for (i, id) in scn.topology.nodes.iter().enumerate() {
            let k = match scn.kinds[i] {
                skein_core::scenario::VehicleKind::Airship => "airship",
                skein_core::scenario::VehicleKind::Multirotor => "multirotor",
            };
            let open = scn.flights[i] == skein_core::scenario::FlightKind::OpenLoop;
            let extra = if open {
                " (lumped, open loop), carrying a payload on a cable"
            } else if scn.cable_teams.iter().any(|t| t.agents.contains(&i)) {
                ", carrying a payload on a cable"
            } else if scn.docks.iter().any(|d| d.0 == i) {
                ", docked on the airship"
            } else {
                ""
            };
            s.push_str(&format!("# {id}: {k}{extra}\n"));
        }
    }
    // One line per id: a restarted process replaces the one it follows.
    for (k, p) in procs.iter().enumerate() {
        if !procs[k + 1..].iter().any(|q| q.id == p.id) {
            s.push_str(&format!("{} = {}\n", p.id, p.child.id()));
        }
    }
    std::fs::write(path, s).with_context(|| format!("writing {}", path.display()))
}

/// Wait until the world accepts connections on `endpoint` (`tcp/127.0.0.1:PORT` or
/// `unixsock-stream/PATH`).
pub(crate) fn wait_endpoint(endpoint: &str, world: &mut Child, timeout: Duration) -> Result<()> {
    let Some(path) = endpoint.strip_prefix("unixsock-stream/") else {
        let port: u16 = endpoint
            .rsplit(':')
            .next()
            .and_then(|p| p.parse().ok())
            .unwrap_or(0);
        return wait_port(port, world, timeout);
    };
    let t0 = Instant::now();
    while t0.elapsed() < timeout {
        if let Some(st) = world.try_wait()? {
            bail!("world exited during startup with {st}");
        }
        if std::os::unix::net::UnixStream::connect(path).is_ok() {
            return Ok(());
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    bail!("world did not open {path} within {timeout:?}")
}

pub(crate) fn wait_port(port: u16, world: &mut Child, timeout: Duration) -> Result<()> {
    let t0 = Instant::now();
    while t0.elapsed() < timeout {
        if let Some(st) = world.try_wait()? {
            bail!("world exited during startup with {st}");
        }
        if TcpStream::connect(("127.0.0.1", port)).is_ok() {
            return Ok(());
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    bail!("world did not open 127.0.0.1:{port} within {timeout:?}")
}

pub fn run(mut a: RunArgs) -> Result<u8> {
    a.secure |= a.tls;
    if let skein_core::scenario_analysis::ScenarioFile::Analysis(an) =
        skein_core::scenario_analysis::ScenarioFile::load(&a.scenario)?
    {
        return crate::analysis::run(&an, &a);
    }
    let scn = load(&a.scenario, a.duration)?;
    let seed = a.seed.unwrap_or(scn.raw.seed);
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("runs").join(format!("{}-{}", scn.raw.name, now_stamp())));
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let run_id = format!("{}-{}-{}", scn.raw.name, now_stamp(), std::process::id());
    let mut viewer = None;
    let mut connect = a.connect.clone();
    if a.viewer && connect.is_none() {
        match which("rerun") {
            Some(bin) => {
                let port = free_port()?;
                let child = Command::new(bin)
                    .args(["--port", &port.to_string(), "--bind", "127.0.0.1"])
                    .stdin(Stdio::null())
                    .stdout(Stdio::null())
                    .stderr(Stdio::null())
                    .spawn()
                    .context("spawning rerun")?;
                viewer = Some(child);
                std::thread::sleep(Duration::from_millis(1500));
                connect = Some(format!("rerun+http://127.0.0.1:{port}/proxy"));
            }
            None => eprintln!("--viewer: `rerun` is not on PATH (pip install rerun-sdk==0.36.3); recording to file only"),
        }
    }
    println!(
        "skein run {}: {} agents, {:.1} s ({} ticks of {} s), seed {seed}, {} -> {}",
        scn.raw.name,
        scn.n_agents(),
        scn.raw.duration,
        scn.ticks,
        scn.raw.time.control_dt,
        if a.inproc {
            "in-process"
        } else {
            "distributed"
        },
        out.display()
    );
    for id in &a.external {
        if scn.topology.index_of(id).is_none() {
            bail!(
                "--external {id}: not a node of {}",
                scn.topology.file.display()
            );
        }
    }
    if a.inproc && !a.external.is_empty() {
        bail!("--external joins a distributed run; it cannot be combined with --inproc");
    }
    let t0 = Instant::now();
    let world_ok = if a.inproc {
        let viz = VizConfig {
            enabled: scn.raw.recording.rerun && (!a.no_recording || connect.is_some()),
            save: (!a.no_recording).then(|| out.join("recording.rrd")),
            connect: connect.clone(),
            recording_id: run_id.clone(),
            footer: true,
        };
        crate::inproc::run(&scn, seed, &out, &viz).map(|_| true)?
    } else {
        distributed(&a, &scn, seed, &out, &run_id, connect.as_deref())?
    };
    let wall = t0.elapsed().as_secs_f64();
    if let Some(mut v) = viewer {
        println!("viewer left running (pid {}); close it when done", v.id());
        let _ = v.try_wait();
    }
    if !a.no_plots {
        if let Err(e) = crate::plot_airship::run_any(&out, &[]) {
            eprintln!("plots: {e:#}");
        }
    }
    print_summary(&out, wall, world_ok)
}

fn distributed(
    a: &RunArgs,
    scn: &skein_core::scenario::Scenario,
    seed: u64,
    out: &Path,
    run_id: &str,
    connect: Option<&str>,
) -> Result<bool> {
    let exe = std::env::current_exe().context("locating the skein binary")?;
    let logs = out.join("logs");
    std::fs::create_dir_all(&logs)?;
    // Absolute, so that a process joining by hand from anywhere finds it.
    let scen = std::fs::canonicalize(&a.scenario)
        .unwrap_or_else(|_| a.scenario.clone())
        .display()
        .to_string();
    let (world_net, mut peer_net): (Vec<String>, Vec<String>) = match &a.zenoh_connect {
        Some(ep) => (
            vec!["--zenoh-connect".into(), ep.clone()],
            vec!["--zenoh-connect".into(), ep.clone()],
        ),
        None if a.secure => {
            // The launcher hosts the router so that every process, the world included, is an
            // authenticated remote face that access control applies to.
            let port = free_port()?;
            let ep = format!("{}/127.0.0.1:{port}", if a.tls { "tls" } else { "tcp" });
            (
                vec!["--zenoh-connect".into(), ep.clone()],
                vec!["--zenoh-connect".into(), ep],
            )
        }
        None => {
            let port = free_port()?;
            let ep = if a.transport == "unixsock" {
                // A short path: a Unix socket's is limited to 107 bytes.
                let p =
                    std::env::temp_dir().join(format!("skein-{}-{port}.sock", std::process::id()));
                let _ = std::fs::remove_file(&p);
                format!("unixsock-stream/{}", p.display())
            } else {
                format!("tcp/127.0.0.1:{port}")
            };
            (
                vec!["--zenoh-listen".into(), ep.clone(), "--lowlatency".into()],
                vec!["--zenoh-connect".into(), ep, "--lowlatency".into()],
            )
        }
    };
    // On one machine the world's loss is final: its agents and leader exit at once.
    peer_net.extend(["--rejoin-timeout".into(), "0".into()]);
    let tls_dir = out.join("tls");
    let mut world_net = world_net;
    if a.tls {
        crate::certs::generate(&tls_dir, &crate::certs::ids(scn))?;
        for v in [&mut world_net, &mut peer_net] {
            v.extend(["--tls-dir".into(), tls_dir.display().to_string()]);
        }
    }
    let common = |v: &mut Vec<String>| {
        v.extend([
            "--scenario".into(),
            scen.clone(),
            "--run-id".into(),
            run_id.to_string(),
        ]);
    };
    // Per-run command keys: only agent i can command vehicle i.
    let mut keys = std::collections::BTreeMap::new();
    for id in &scn.topology.nodes {
        keys.insert(
            id.clone(),
            skein_core::auth::AgentKey::random().context("reading /dev/urandom")?,
        );
    }
    let secrets = out.join("secrets.toml");
    skein_core::auth::save_keys(&secrets, &keys)
        .with_context(|| format!("writing {}", secrets.display()))?;
    // --secure: one zenoh user per process, random passwords, a dictionary only the world reads.
    let mut passwords = std::collections::BTreeMap::new();
    if a.secure && !a.tls {
        for id in scn
            .topology
            .nodes
            .iter()
            .map(String::as_str)
            .chain(["world", "leader", "launcher"])
        {
            passwords.insert(
                id.to_string(),
                skein_core::auth::AgentKey::random()?.to_hex(),
            );
        }
        let dict = out.join("secure-dictionary.txt");
        let text: String = passwords
            .iter()
            .map(|(u, p)| format!("{u}:{p}\n"))
            .collect();
        {
            use std::io::Write as _;
            use std::os::unix::fs::OpenOptionsExt as _;
            let mut f = std::fs::OpenOptions::new()
                .write(true)
                .create(true)
                .truncate(true)
                .mode(0o600)
                .open(&dict)?;
            f.write_all(text.as_bytes())?;
        }
    }
    let creds = |user: &str| -> Vec<(&'static str, String)> {
        match passwords.get(user) {
            Some(p) => vec![
                ("SKEIN_ZENOH_USER", user.to_string()),
                ("SKEIN_ZENOH_PASSWORD", p.clone()),
            ],
            None => vec![],
        }
    };
    let mut wargs: Vec<String> = vec!["world".into()];
    common(&mut wargs);
    wargs.extend(["--keys".into(), secrets.display().to_string()]);
    let _router = if a.secure && a.zenoh_connect.is_none() {
        let ep = world_net[1].clone();
        let mut cfg = skein_core::bus::BusConfig::router(&ep, false);
        let root = format!("skein/{run_id}");
        let subject = if a.tls {
            cfg.tls = Some(crate::certs::files(&tls_dir, "router"));
            skein_core::bus::Subject::CertCommonName
        } else {
            cfg.dictionary = Some(out.join("secure-dictionary.txt"));
            skein_core::bus::Subject::Username
        };
        cfg.acl = Some(skein_core::bus::acl_json5(
            &root,
            &crate::procs::grants(scn, run_id),
            subject,
        ));
        Some(skein_core::bus::Bus::open(&cfg).context("opening the secure router")?)
    } else {
        None
    };
    wargs.extend(world_net.iter().cloned());
    wargs.extend([
        "--out".into(),
        out.display().to_string(),
        "--seed".into(),
        seed.to_string(),
    ]);
    if let Some(d) = a.duration {
        wargs.extend(["--duration".into(), d.to_string()]);
    }
    if let Some(f) = a.realtime {
        wargs.extend(["--realtime".into(), f.to_string()]);
    }
    if let Some(c) = connect {
        wargs.extend(["--connect".into(), c.to_string()]);
    }
    if a.no_recording {
        wargs.push("--no-recording".into());
    }
    let mut procs = vec![Proc {
        id: "world".into(),
        child: spawn_env(&exe, &wargs, &logs.join("world.log"), &creds("world"))?,
    }];
    // External agents join by hand; in a --secure run each gets its zenoh user in a file only
    // its owner reads (the key is in secrets.toml, as for every agent). Written before
    // run.toml, which a joining agent waits for.
    for id in &a.external {
        if let Some(p) = passwords.get(id) {
            use std::io::Write as _;
            use std::os::unix::fs::OpenOptionsExt as _;
            let dir = out.join("external");
            std::fs::create_dir_all(&dir)?;
            let mut f = std::fs::OpenOptions::new()
                .write(true)
                .create(true)
                .truncate(true)
                .mode(0o600)
                .open(dir.join(format!("{id}.toml")))?;
            writeln!(f, "user = {id:?}\npassword = {p:?}")?;
        }
    }
    let ptoml = out.join("processes.toml");
    write_processes(&ptoml, &procs, Some(scn))?;
    if a.zenoh_connect.is_none() && !a.secure {
        if let Err(e) = wait_endpoint(&world_net[1], &mut procs[0].child, Duration::from_secs(30)) {
            kill_all(&mut procs);
            return Err(e);
        }
    }
    // How to join this run by hand (restart an agent, attach a tool), once the endpoint is
    // up: an external agent starts when it appears.
    let endpoint = peer_net[1].clone();
    std::fs::write(
        out.join("run.toml"),
        format!(
            "# join this run by hand: skein agent --id <id> --scenario {scen} --run-id {run_id} --zenoh-connect {endpoint}{}{} --key-file {}\nrun_id = {run_id:?}\nzenoh = {endpoint:?}\nlowlatency = {}\nscenario = {scen:?}\nrealtime = {}\nsecure = {}\n{}",
            if a.zenoh_connect.is_none() && !a.secure { " --lowlatency" } else { "" },
            if a.tls { format!(" --tls-dir {}", tls_dir.display()) } else { String::new() },
            out.join("secrets.toml").display(),
            a.zenoh_connect.is_none() && !a.secure,
            a.realtime.is_some(),
            a.secure,
            if a.tls { format!("tls_dir = {:?}\n", tls_dir.display().to_string()) } else { String::new() },
        ),
    )?;
    let mut largs: Vec<String> = vec!["leader".into()];
    common(&mut largs);
    largs.extend(peer_net.iter().cloned());
    procs.push(Proc {
        id: "leader".into(),
        child: spawn_env(&exe, &largs, &logs.join("leader.log"), &creds("leader"))?,
    });
    // `gen` counts starts of the same agent, so a restarted agent gets its own log and rrd.
    let agent_args = |id: &str, gen: usize| -> Result<Vec<String>> {
        let suffix = if gen == 0 {
            String::new()
        } else {
            format!("-{gen}")
        };
        let mut aargs: Vec<String> = vec!["agent".into(), "--id".into(), id.to_string()];
        common(&mut aargs);
        aargs.extend(peer_net.iter().cloned());
        if a.realtime.is_some() {
            aargs.push("--realtime".into());
        }
        if scn.raw.recording.agents && scn.raw.recording.rerun {
            if let Some(c) = connect {
                aargs.extend(["--rerun-connect".into(), c.to_string()]);
            } else if !a.no_recording {
                let dir = out.join("agents");
                std::fs::create_dir_all(&dir)?;
                let file = dir.join(format!("{id}{suffix}.rrd"));
                aargs.extend(["--rerun-save".into(), file.display().to_string()]);
            }
        }
        Ok(aargs)
    };
    let spawn_agent = |id: &str, gen: usize| -> Result<Proc> {
        let suffix = if gen == 0 {
            String::new()
        } else {
            format!("-{gen}")
        };
        let log = logs.join(format!("{id}{suffix}.log"));
        let mut env = creds(id);
        if let Some(k) = keys.get(id) {
            env.push(("SKEIN_AGENT_KEY", k.to_hex()));
        }
        Ok(Proc {
            id: id.to_string(),
            child: spawn_env(&exe, &agent_args(id, gen)?, &log, &env)?,
        })
    };
    for id in &scn.topology.nodes {
        if a.external.contains(id) {
            continue;
        }
        procs.push(spawn_agent(id, 0)?);
    }
    for id in &a.external {
        println!(
            "waiting for external agent {id}: python -c \"import skein; skein.Agent({:?}, {id:?}).run(update)\" (the world waits {} s for it)",
            out.display(),
            scn.raw.time.startup_timeout
        );
    }
    write_processes(&ptoml, &procs, Some(scn))?;
    println!("processes ({}):", ptoml.display());
    for p in &procs {
        print!("  {}={}", p.id, p.child.id());
    }
    println!();

    let mut killed: Vec<u32> = Vec::new();
    let status = if scn.raw.faults.is_empty() {
        // Until every process is up (the world's `run_started`), a process that fails to come
        // up by itself (an error exit: an agent whose own model does not build, say) is the
        // run's error: report it now, not at the world's startup timeout. A process killed by
        // a signal, or one that dies after the start, is a fault the run survives.
        let events = out.join("events.log");
        let mut started = false;
        loop {
            if let Some(st) = procs[0].child.try_wait()? {
                break st;
            }
            if !started {
                started = std::fs::read_to_string(&events).is_ok_and(|e| e.contains("run_started"));
            }
            if !started {
                for k in 1..procs.len() {
                    let Some(st) = procs[k].child.try_wait()? else {
                        continue;
                    };
                    if st.code().is_none_or(|c| c == 0) {
                        continue;
                    }
                    let id = procs[k].id.clone();
                    for p in procs.iter_mut() {
                        let _ = p.child.kill();
                        let _ = p.child.wait();
                    }
                    let log =
                        std::fs::read_to_string(logs.join(format!("{id}.log"))).unwrap_or_default();
                    let tail: Vec<&str> = log.lines().rev().take(12).collect();
                    let tail: Vec<&str> = tail.into_iter().rev().collect();
                    bail!(
                        "{id} exited during startup ({st}); its log ({}):\n{}",
                        logs.join(format!("{id}.log")).display(),
                        tail.join("\n")
                    );
                }
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    } else {
        let endpoint = peer_net[1].clone();
        let mut bus = skein_core::bus::BusConfig::client(&endpoint, a.zenoh_connect.is_none());
        if let Some(p) = passwords.get("launcher") {
            bus.credentials = Some(("launcher".into(), p.clone()));
        }
        if a.tls {
            bus.tls = Some(crate::certs::files(&tls_dir, "launcher"));
        }
        let mut runner = crate::faults::FaultRunner::new(scn, run_id, &bus)?;
        let mut gens: std::collections::HashMap<String, usize> = Default::default();
        let status = loop {
            if let Some(st) = procs[0].child.try_wait()? {
                break st;
            }
            let mut respawn = |id: &str| -> Result<Proc> {
                let g = gens.entry(id.to_string()).or_insert(0);
                *g += 1;
                spawn_agent(id, *g)
            };
            let before = procs.len();
            runner.poll(&mut procs, &mut respawn)?;
            if procs.len() != before {
                write_processes(&ptoml, &procs, Some(scn))?;
            }
            std::thread::sleep(Duration::from_millis(1));
        };
        runner.release(&procs);
        for (t, what, id) in &runner.done {
            println!("fault at t={t:.2} s: {what} {id}");
        }
        if runner
            .done
            .iter()
            .any(|(_, w, id)| *w == "kill" && id == "world")
        {
            // The world cannot log its own death; the launcher appends it.
            let mut log = std::fs::OpenOptions::new()
                .append(true)
                .create(true)
                .open(out.join("events.log"))?;
            use std::io::Write as _;
            let wall = std::time::SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .map_or(0, |d| d.as_millis());
            let _ = writeln!(
                log,
                "t={:.3} wall_ms={wall} world_lost killed_by_fault",
                runner.sim_time()
            );
        }
        killed = runner.killed.clone();
        runner.close();
        status
    };
    // Everyone else exits on the world's end message or on losing its liveliness token.
    let t0 = Instant::now();
    let mut codes = Vec::new();
    for p in procs
        .iter_mut()
        .skip(1)
        .filter(|p| !killed.contains(&p.child.id()))
    {
        loop {
            match p.child.try_wait()? {
                Some(st) => {
                    codes.push((p.id.clone(), st.code()));
                    break;
                }
                None if t0.elapsed() > Duration::from_secs(5) => {
                    let _ = p.child.kill();
                    let _ = p.child.wait();
                    codes.push((p.id.clone(), None));
                    eprintln!("{} did not exit after the world; killed", p.id);
                    break;
                }
                None => std::thread::sleep(Duration::from_millis(10)),
            }
        }
    }
    let bad: Vec<String> = codes
        .iter()
        .filter(|(_, c)| *c != Some(0))
        .map(|(id, c)| format!("{id}:{c:?}"))
        .collect();
    if !bad.is_empty() {
        eprintln!("processes that did not finish cleanly: {}", bad.join(" "));
    }
    if let Some(p) = world_net[1].strip_prefix("unixsock-stream/") {
        let _ = std::fs::remove_file(p);
    }
    match status.code() {
        Some(0) | Some(1) => Ok(true),
        other => {
            let log = logs.join("world.log");
            let last_error = std::fs::read_to_string(&log).ok().and_then(|t| {
                t.lines()
                    .rev()
                    .find(|l| l.starts_with("error:"))
                    .map(str::to_owned)
            });
            eprintln!(
                "world exited with {other:?}{}; see {}",
                last_error.map_or(String::new(), |e| format!(" ({e})")),
                log.display()
            );
            Ok(false)
        }
    }
}

fn kill_all(procs: &mut [Proc]) {
    for p in procs {
        let _ = p.child.kill();
        let _ = p.child.wait();
    }
}

pub fn which(name: &str) -> Option<PathBuf> {
    std::env::var_os("PATH")?
        .to_str()?
        .split(':')
        .map(|d| Path::new(d).join(name))
        .find(|p| p.is_file())
}

/// Print the one-screen summary from summary.toml; the exit code follows the criteria.
fn print_summary(out: &Path, wall: f64, world_ok: bool) -> Result<u8> {
    let path = out.join("summary.toml");
    if !path.is_file() {
        eprintln!(
            "no summary.toml in {} (the world did not finish)",
            out.display()
        );
        return Ok(1);
    }
    let t = Summary::read(&path)?;
    println!("\n== summary ({}) ==", path.display());
    let has_phases = !t.phases.is_empty();
    for (k, v) in &t.metrics {
        // Per-phase values are shown in the phase table below.
        if !(has_phases && k.starts_with("phase")) {
            println!("  {k:<32} {}", fmt_val(*v));
        }
    }
    if has_phases {
        println!("phases:");
        println!(
            "  {:<3} {:>7} {:<9} {:<9} {:>9} {:>8} {:>9} {:>10} {:>9}",
            "#",
            "start s",
            "shape",
            "graph",
            "λmin(L+G)",
            "fiedler",
            "settle s",
            "offset m",
            "ESO err"
        );
        for p in &t.phases {
            let f = |k: &str| p.get(k).map_or("-".to_string(), |v| format!("{v:.3}"));
            println!(
                "  {:<3} {:>7} {:<9} {:<9} {:>9} {:>8} {:>9} {:>10} {:>9}",
                p.index,
                format!("{:.3}", p.start_s),
                p.formation,
                p.topology,
                f("lambda_min_lg"),
                f("fiedler"),
                f("settle_s"),
                f("steady_offset_m"),
                f("eso_rel_error")
            );
        }
    }
    let mut all = world_ok;
    println!("criteria:");
    for c in &t.criteria {
        all &= c.pass;
        println!(
            "  [{}] {:<28} value {} limit {}",
            if c.pass { "PASS" } else { "FAIL" },
            c.name,
            fmt_val(c.value),
            fmt_val(c.limit)
        );
    }
    println!(
        "wall time {wall:.1} s; outputs: recording.rrd metrics.csv summary.toml events.log plots/"
    );
    println!("result: {}", if all { "PASS" } else { "FAIL" });
    Ok(if all { 0 } else { 1 })
}

/// Small and large numbers (constraint residuals, drift ratios) in scientific form.
fn fmt_val(f: f64) -> String {
    if f != 0.0 && (f.abs() < 1e-3 || f.abs() >= 1e6) {
        format!("{f:.4e}")
    } else {
        format!("{f:.4}")
    }
}
