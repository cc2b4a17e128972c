//! `skein world|agent|leader`: one process each, for running by hand or across hosts. The
//! launcher spawns the same commands.

use std::path::PathBuf;

use anyhow::{bail, Result};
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
    #[arg(long)]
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
}

#[derive(Args, Debug, Clone)]
pub struct LeaderCmd {
    #[arg(long)]
    pub scenario: PathBuf,
    #[command(flatten)]
    pub net: NetOpts,
}

/// Zenoh settings from the flags; loopback unless the user passes endpoints.
pub fn bus_config(net: &NetOpts, default_listen: bool) -> Result<BusConfig> {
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
    Ok(cfg)
}

pub fn load(path: &std::path::Path, duration: Option<f64>) -> Result<Scenario> {
    let mut scn = Scenario::load(path)?;
    if let Some(d) = duration {
        if !(d > 0.0 && d.is_finite()) {
            bail!("--duration must be > 0, got {d}");
        }
        scn.raw.duration = d;
        scn.ticks = (d / scn.raw.time.control_dt).round() as u64;
    }
    Ok(scn)
}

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
    };
    let bus = bus_config(&a.net, true)?;
    let pass = skein_world::process::run(skein_world::process::WorldArgs {
        scenario: scn,
        seed,
        run_id,
        out: a.out,
        bus,
        realtime,
        viz,
    })?;
    Ok(if pass { 0 } else { 1 })
}

pub fn agent(a: AgentCmd) -> Result<u8> {
    let scn = load(&a.scenario, None)?;
    let run_id = run_id(&a.net, &scn);
    let realtime = a.realtime || scn.raw.time.mode == skein_core::scenario::Mode::Realtime;
    let exit = skein_agent::process::run(skein_agent::process::AgentArgs {
        bus: bus_config(&a.net, false)?,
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
        bus: bus_config(&a.net, false)?,
        scenario: scn,
        run_id,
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
