//! `skein`: the command-line front end. `run` launches a scenario (one process per vehicle,
//! or in-process), `check` validates files, `world`/`agent`/`leader` run one process by hand,
//! `router` routes between hosts, `plot` draws a run's metrics, `bench` measures the runtime.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand};

mod analysis;
mod batch;
mod bench;
mod bench_cable;
mod certs;
mod check;
mod faults;
mod inject;
use skein_runner::inproc;
mod inspect;
mod inspect_trim;
mod launcher;
mod plot;
mod plot_airship;
mod plot_cable;
mod procs;
mod reproduce;
mod router;
mod soak;
mod validate;

#[derive(Parser)]
#[command(
    name = "skein",
    version,
    about = "Distributed simulation of cooperative aerial teams"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

/// Zenoh endpoint options shared by the per-process commands.
#[derive(Args, Clone, Debug)]
pub struct NetOpts {
    /// Connect to this zenoh endpoint (a zenohd router or the world), e.g. tcp/10.0.0.2:7447.
    #[arg(long)]
    pub zenoh_connect: Option<String>,
    /// Listen on this endpoint and route for the others (default for the world: none).
    #[arg(long)]
    pub zenoh_listen: Option<String>,
    /// Low-latency transport (must match on every process of the run).
    #[arg(long)]
    pub lowlatency: bool,
    /// Run namespace: every key lives under skein/<run-id>/. Defaults to the scenario name.
    #[arg(long)]
    pub run_id: Option<String>,
    /// Seconds to ride out a lost router: an agent or the leader waits this long for the
    /// world to return, the world holds time this long for its router (0: give up at once;
    /// the launcher's processes on one machine use 0).
    #[arg(long, default_value_t = 30.0, value_parser = procs::non_negative_seconds)]
    pub rejoin_timeout: f64,
    /// Mutual TLS (`tls/` endpoints): the folder of `skein certs` (ca.pem and this process's
    /// <id>.pem and <id>.key).
    #[arg(long)]
    pub tls_dir: Option<PathBuf>,
}

#[derive(Subcommand)]
enum Cmd {
    /// Run a scenario: spawn world, leader and one agent per topology node (or --inproc).
    Run(launcher::RunArgs),
    /// Validate a topology or scenario file and print its graph spectra.
    Check {
        file: PathBuf,
        /// One JSON object instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Run the world process by hand.
    World(procs::WorldCmd),
    /// Run one agent process by hand.
    Agent(procs::AgentCmd),
    /// Run the leader process by hand.
    Leader(procs::LeaderCmd),
    /// A zenoh router (for several hosts, when zenohd is not installed).
    Router(router::RouterArgs),
    /// A long seeded chaos run across three loopback "hosts" (kills, stops, restarts, router
    /// restarts) that checks detection, hangs, orphans, outputs and memory.
    Soak(soak::SoakArgs),
    /// Write a run's TLS material for `--tls-dir`: a CA and a certificate per process.
    Certs(certs::CertsArgs),
    /// Write PNG time-series plots of a run's metrics.csv (an airship run: also give a second
    /// run, e.g. `skein plot out/calm out/wind`, for the calm-vs-wind trajectory figure).
    Plot {
        run_dir: PathBuf,
        /// More runs to compare with it: an airship's second run (the calm-vs-wind top view),
        /// or any number of payload runs (the LQ cases, the coop4 methods) overlaid.
        others: Vec<PathBuf>,
    },
    /// Print a vehicle's parameters and derived coefficients (`skein inspect airship`); with
    /// `--trim`, the airship's trim curves and LQR eigenvalues (printed, CSV and plots).
    Inspect {
        vehicle: String,
        /// Trim sweeps over airspeed, yaw rate and climb rate, with open/closed-loop poles.
        #[arg(long)]
        trim: bool,
        /// Take the flight model and LQR weights from this scenario (with --trim).
        #[arg(long)]
        scenario: Option<PathBuf>,
        /// Folder for trim.csv and the plots (with --trim).
        #[arg(long, default_value = "trim")]
        out: PathBuf,
    },
    /// Misbehave on purpose: forged, malformed or eavesdropping traffic (for testing defences).
    #[command(hide = true)]
    Inject(inject::InjectArgs),
    /// A Monte Carlo over seeds, in-process and parallel (`--shard i/n` for a scheduler's
    /// array job), or `skein batch merge <dirs> --out DIR` to combine shards.
    Batch(batch::BatchArgs),
    /// Re-run every claim of the dissertation (every shipped scenario, the Monte Carlo batch,
    /// the topology study) and write REPRODUCTION.md with its figures.
    Reproduce(reproduce::ReproduceArgs),
    /// Measure lockstep tick cost: distributed vs in-process vs the raw zenoh floor.
    Bench(bench::BenchArgs),
    #[command(hide = true)]
    BenchFloorAgent(bench::FloorArgs),
    /// A cable cross-check case through Skein's chain (validation/mujoco_chain.py).
    #[command(hide = true)]
    Chain(validate::ChainArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // Before any thread exists. Only a process whose every session is low-latency (no
    // transmission queue) hands zenoh's tx over to its one worker: the launcher of a plain
    // one-machine run and the processes it starts (`--lowlatency`).
    let lowlatency = match &cli.cmd {
        Cmd::Run(a) => !(a.secure || a.tls) && a.zenoh_connect.is_none(),
        Cmd::World(a) => a.net.lowlatency,
        Cmd::Agent(a) => a.net.lowlatency,
        Cmd::Leader(a) => a.net.lowlatency,
        Cmd::Inject(a) => a.lowlatency,
        Cmd::Router(_) | Cmd::Soak(_) => false,
        _ => true,
    } && std::env::var_os("SKEIN_ZENOH_PASSWORD").is_none();
    skein_core::bus::init_runtime(lowlatency);
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| {
                tracing_subscriber::EnvFilter::new("info,zenoh=warn,zenoh_transport=error,re_=warn")
            }),
        )
        .with_writer(std::io::stderr)
        .init();
    // The world's own failure (an output it could not write, a bus error) must not look like
    // a failed criterion (exit 1) to the launcher that waits for it.
    let world_error = u8::from(matches!(cli.cmd, Cmd::World(_))) * 2 + 1;
    let r = match cli.cmd {
        Cmd::Run(a) => launcher::run(a),
        Cmd::Check { file, json } => check::run(&file, json),
        Cmd::World(a) => procs::world(a),
        Cmd::Agent(a) => procs::agent(a),
        Cmd::Leader(a) => procs::leader(a),
        Cmd::Router(a) => router::run(a),
        Cmd::Certs(a) => certs::run(a),
        Cmd::Soak(a) => soak::run(a),
        Cmd::Inspect {
            vehicle,
            trim,
            scenario,
            out,
        } => {
            if trim {
                if vehicle != "airship" {
                    Err(anyhow::anyhow!(
                        "--trim: only the airship trims; got {vehicle:?}"
                    ))
                } else {
                    inspect_trim::run(scenario.as_deref(), &out)
                }
            } else {
                inspect::run(&vehicle)
            }
        }
        Cmd::Plot { run_dir, others } => plot_airship::run_any(&run_dir, &others).map(|n| {
            println!("wrote {n} plots to {}", run_dir.join("plots").display());
            0
        }),
        Cmd::Bench(a) => bench::run(a),
        Cmd::Batch(a) => batch::run(a),
        Cmd::Reproduce(a) => reproduce::run(a),
        Cmd::Inject(a) => inject::run(a),
        Cmd::BenchFloorAgent(a) => bench::floor_agent(a),
        Cmd::Chain(a) => validate::run(a),
    };
    match r {
        Ok(code) => ExitCode::from(code),
        Err(e) => {
            // Bad input is exit 2 (SPEC §9); anything else is 1.
            if let Some(fe) = e.downcast_ref::<skein_core::FileError>() {
                eprintln!("error: {fe}");
                return ExitCode::from(2);
            }
            eprintln!("error: {e:#}");
            ExitCode::from(world_error)
        }
    }
}
