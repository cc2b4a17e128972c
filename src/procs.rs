//! `skein world|agent|leader`: one process each, for running by hand or across hosts. The
//! launcher spawns the same commands.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use skein_core::bus::{BusConfig, Role};
use skein_core::scenario::Scenario;
use skein_world::viz::VizConfig;

use crate::NetOpts;

/// Exit code of an agent or leader whose world disappeared.
pub const EXIT_WORLD_LOST: u8 = 3;

#[derive(Args, Debug, Clone)]
pub struct WorldCmd {
    #[arg(long)]
    pub scenario: PathBuf,
    #[command(flatten)]
    pub net: NetOpts,
    /// Run folder.
    #[arg(long, default_value = "runs/world")]
    pub out: PathBuf,
    #[arg(long)]
    pub seed: Option<u64>,
    #[arg(long, value_parser = positive_seconds)]
    pub duration: Option<f64>,
    /// Pace to wall time (optionally F times faster).
    #[arg(long, num_args = 0..=1, default_missing_value = "1.0")]
    pub realtime: Option<f64>,
    /// Stream to a live rerun viewer at this URL (rerun+http://HOST:PORT/proxy).
    #[arg(long)]
    pub connect: Option<String>,
    /// Do not write recording.rrd.
    #[arg(long)]
    pub no_recording: bool,
    /// Per-agent command keys (`secrets.toml`); commands that fail their tag are ignored.
    #[arg(long)]
    pub keys: Option<PathBuf>,
    /// `--secure`: zenoh user:password dictionary; the world then enforces per-agent access
    /// control on every key of the run.
    #[arg(long)]
    pub secure_dict: Option<PathBuf>,
}

#[derive(Args, Debug, Clone)]
pub struct AgentCmd {
    /// Topology node id, e.g. uav3.
    #[arg(long)]
    pub id: String,
    #[arg(long)]
    pub scenario: PathBuf,
    #[command(flatten)]
    pub net: NetOpts,
    /// Use the latest data instead of waiting (the world's real-time mode).
    #[arg(long)]
    pub realtime: bool,
    /// Save this agent's own estimates to an .rrd with the run's recording id.
    #[arg(long)]
    pub rerun_save: Option<PathBuf>,
    /// Stream this agent's own estimates to a live viewer (rerun+http://HOST:PORT/proxy).
    #[arg(long)]
    pub rerun_connect: Option<String>,
    /// Read this agent's command key from a `secrets.toml` (else from $SKEIN_AGENT_KEY).
    #[arg(long)]
    pub key_file: Option<PathBuf>,
    /// Fault injection: publish a NaN command at this tick (also $SKEIN_INJECT_NAN_AT).
    #[arg(long, hide = true)]
    pub inject_nan_at: Option<u64>,
}

#[derive(Args, Debug, Clone)]
pub struct LeaderCmd {
    #[arg(long)]
    pub scenario: PathBuf,
    #[command(flatten)]
    pub net: NetOpts,
}

/// Zenoh settings from the flags; loopback unless the user passes endpoints. `identity` names
/// the process's certificate in `--tls-dir`.
pub fn bus_config(net: &NetOpts, default_listen: bool, identity: &str) -> Result<BusConfig> {
    let mut cfg = match (&net.zenoh_listen, &net.zenoh_connect) {
        (Some(l), _) => BusConfig::router(l, net.lowlatency),
        (None, Some(c)) => BusConfig::client(c, net.lowlatency),
        (None, None) if default_listen => BusConfig::router("tcp/127.0.0.1:7447", net.lowlatency),
        (None, None) => BusConfig::client("tcp/127.0.0.1:7447", net.lowlatency),
    };
    if let (Some(_), Some(c)) = (&net.zenoh_listen, &net.zenoh_connect) {
        cfg.connect.push(c.clone());
        cfg.role = Role::Router;
    }
    // `--secure` runs hand each child its zenoh credentials in the environment.
    if let (Ok(u), Ok(p)) = (
        std::env::var("SKEIN_ZENOH_USER"),
        std::env::var("SKEIN_ZENOH_PASSWORD"),
    ) {
        cfg.credentials = Some((u, p));
    }
    if let Some(dir) = &net.tls_dir {
        let f = crate::certs::files(dir, identity);
        for p in [&f.ca, &f.cert, &f.key] {
            if !p.is_file() {
                anyhow::bail!(
                    "--tls-dir {}: no {} (write them with `skein certs`)",
                    dir.display(),
                    p.display()
                );
            }
        }
        cfg.tls = Some(f);
    }
    Ok(cfg)
}

/// `--secure` grants for a run: each agent may publish only its own cmd/share/event keys and
/// receive only its own state, its in-neighbours' shares and (if pinned) the leader.
pub fn grants(scn: &Scenario, run_id: &str) -> Vec<skein_core::bus::Grant> {
    use skein_core::bus::Grant;
    let k = skein_core::keys::Keys::new(run_id);
    let mut g = Vec::new();
    for (i, id) in scn.topology.nodes.iter().enumerate() {
        let mut subscribe = vec![k.state(id), k.end()];
        let mut nbrs: Vec<usize> = scn
            .phase_topologies
            .iter()
            .flat_map(|t| t.in_nbrs[i].iter().map(|&(j, _)| j))
            .collect();
        nbrs.sort_unstable();
        nbrs.dedup();
        subscribe.extend(nbrs.iter().map(|&j| k.share(&scn.topology.nodes[j])));
        if scn.phase_topologies.iter().any(|t| t.pin[i] > 0.0) {
            subscribe.push(k.leader());
        }
        g.push(Grant {
            user: id.clone(),
            publish: vec![k.cmd(id), k.share(id), k.event(id)],
            subscribe,
        });
    }
    g.push(Grant {
        user: "world".into(),
        publish: [k.clock(), k.end()]
            .into_iter()
            .chain(scn.topology.nodes.iter().map(|id| k.state(id)))
            .collect(),
        subscribe: vec![k.cmd_all(), k.leader(), k.event_all(), k.fault()],
    });
    g.push(Grant {
        user: "leader".into(),
        publish: vec![k.leader()],
        subscribe: vec![k.clock(), k.end()],
    });
    g.push(Grant {
        user: "launcher".into(),
        publish: vec![k.fault()],
        subscribe: vec![k.clock()],
    });
    // Routers between hosts (`--tls`) forward everything of the run.
    g.push(Grant {
        user: "router".into(),
        publish: vec![k.all()],
        subscribe: vec![k.all()],
    });
    g
}

/// Clap parser for a finite, positive number of seconds (bad values exit 2, like bad files).
pub fn positive_seconds(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!(
            "expected a finite number of seconds > 0, got {s:?}"
        )),
    }
}

/// Clap parser for a finite number of seconds ≥ 0.
pub fn non_negative_seconds(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
        _ => Err(format!(
            "expected a finite number of seconds >= 0, got {s:?}"
        )),
    }
}

pub use skein_runner::load::load;

fn run_id(net: &NetOpts, scn: &Scenario) -> String {
    net.run_id.clone().unwrap_or_else(|| scn.raw.name.clone())
}

pub fn world(a: WorldCmd) -> Result<u8> {
    let scn = load(&a.scenario, a.duration)?;
    let run_id = run_id(&a.net, &scn);
    let seed = a.seed.unwrap_or(scn.raw.seed);
    let realtime = a
        .realtime
        .or((scn.raw.time.mode == skein_core::scenario::Mode::Realtime)
            .then_some(scn.raw.time.realtime_factor));
    let viz = VizConfig {
        enabled: scn.raw.recording.rerun && (!a.no_recording || a.connect.is_some()),
        save: (!a.no_recording).then(|| a.out.join("recording.rrd")),
        connect: a.connect.clone(),
        recording_id: run_id.clone(),
        footer: realtime.is_none(),
    };
    let mut bus = bus_config(&a.net, true, "world")?;
    let root = format!("skein/{run_id}");
    if let Some(dict) = &a.secure_dict {
        bus.dictionary = Some(dict.clone());
        bus.acl = Some(skein_core::bus::acl_json5(
            &root,
            &grants(&scn, &run_id),
            skein_core::bus::Subject::Username,
        ));
    } else if bus.tls.is_some() && bus.role == Role::Router {
        // Routing for the others over mutual TLS: grant by certificate.
        bus.acl = Some(skein_core::bus::acl_json5(
            &root,
            &grants(&scn, &run_id),
            skein_core::bus::Subject::CertCommonName,
        ));
    }
    let keys = match &a.keys {
        Some(p) => {
            let map = skein_core::auth::load_keys(p)?;
            let v: Option<Vec<_>> = scn
                .topology
                .nodes
                .iter()
                .map(|id| map.get(id).copied())
                .collect();
            Some(v.ok_or_else(|| {
                anyhow::anyhow!("{}: a key is missing for some agent", p.display())
            })?)
        }
        None => None,
    };
    let pass = skein_runner::process::run(skein_runner::process::WorldArgs {
        keys,
        scenario: scn,
        seed,
        run_id,
        out: a.out,
        bus,
        realtime,
        viz,
        link_timeout: std::time::Duration::from_secs_f64(a.net.rejoin_timeout),
    })?;
    Ok(if pass { 0 } else { 1 })
}

pub fn agent(a: AgentCmd) -> Result<u8> {
    let scn = load(&a.scenario, None)?;
    let run_id = run_id(&a.net, &scn);
    let realtime = a.realtime || scn.raw.time.mode == skein_core::scenario::Mode::Realtime;
    let key = match (&a.key_file, std::env::var("SKEIN_AGENT_KEY")) {
        (Some(p), _) => Some(
            *skein_core::auth::load_keys(p)?
                .get(&a.id)
                .ok_or_else(|| anyhow::anyhow!("{}: no key for {}", p.display(), a.id))?,
        ),
        (None, Ok(hex)) => Some(
            skein_core::auth::AgentKey::from_hex(&hex)
                .ok_or_else(|| anyhow::anyhow!("SKEIN_AGENT_KEY is not 32 hex digits"))?,
        ),
        (None, Err(_)) => None,
    };
    let nan_at = a.inject_nan_at.or_else(|| {
        std::env::var(format!("SKEIN_INJECT_NAN_{}", a.id.to_uppercase()))
            .ok()
            .and_then(|v| v.parse().ok())
    });
    let exit = skein_agent::process::run(skein_agent::process::AgentArgs {
        nan_at,
        key,
        bus: bus_config(&a.net, false, &a.id)?,
        scenario: scn,
        id: a.id.clone(),
        telemetry: skein_agent::telemetry::TelemetryConfig {
            save: a.rerun_save.clone(),
            connect: a.rerun_connect.clone(),
            recording_id: run_id.clone(),
            every: 2,
        },
        run_id,
        realtime,
        rejoin: std::time::Duration::from_secs_f64(a.net.rejoin_timeout),
    })?;
    use skein_agent::process::AgentExit;
    match exit {
        AgentExit::Finished => Ok(0),
        AgentExit::WorldLost => {
            eprintln!("agent {}: the world disappeared; exiting", a.id);
            Ok(EXIT_WORLD_LOST)
        }
        AgentExit::NoWorld => {
            eprintln!(
                "agent {}: no world appeared within the startup timeout",
                a.id
            );
            Ok(EXIT_WORLD_LOST)
        }
    }
}

pub fn leader(a: LeaderCmd) -> Result<u8> {
    let scn = load(&a.scenario, None)?;
    let run_id = run_id(&a.net, &scn);
    let exit = skein_leader::process::run(skein_leader::process::LeaderArgs {
        bus: bus_config(&a.net, false, "leader")?,
        scenario: scn,
        run_id,
        rejoin: std::time::Duration::from_secs_f64(a.net.rejoin_timeout),
    })?;
    use skein_leader::process::LeaderExit;
    match exit {
        LeaderExit::Finished => Ok(0),
        LeaderExit::WorldLost | LeaderExit::NoWorld => {
            eprintln!("leader: the world disappeared or never appeared; exiting");
            Ok(EXIT_WORLD_LOST)
        }
    }
}
