//! `skein router`: a zenoh router in a process of its own, from the zenoh crate, for runs
//! across hosts where `zenohd` is not installed, and for the multi-host tests. Multicast
//! scouting stays off; it routes until it is killed. With `--tls-dir` it speaks mutual TLS
//! as `router` and, given the run's scenario, enforces the run's access control by
//! certificate common name on the processes that connect to it.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::Args;
use skein_core::bus::{Bus, BusConfig, Role};

#[derive(Args, Debug, Clone)]
pub struct RouterArgs {
    /// Listen on this endpoint, e.g. tcp/10.0.0.1:7447 or tls/10.0.0.1:7447 (repeatable).
    #[arg(long, required = true)]
    pub listen: Vec<String>,
    /// Route to this other router as well (repeatable); retried in the background while it
    /// is down.
    #[arg(long)]
    pub connect: Vec<String>,
    /// Mutual TLS with the certificates of `skein certs` (this router presents router.pem).
    #[arg(long)]
    pub tls_dir: Option<PathBuf>,
    /// With --tls-dir: the run's scenario, whose grants the router enforces.
    #[arg(long, requires = "tls_dir")]
    pub scenario: Option<PathBuf>,
    /// The run id (default: the scenario's name).
    #[arg(long)]
    pub run_id: Option<String>,
}

pub fn run(a: RouterArgs) -> Result<u8> {
    let mut cfg = BusConfig {
        role: Role::Router,
        listen: a.listen.clone(),
        connect: a.connect.clone(),
        lowlatency: false,
        credentials: None,
        dictionary: None,
        acl: None,
        connect_timeout_ms: None,
        tls: None,
    };
    if let Some(dir) = &a.tls_dir {
        let f = crate::certs::files(dir, "router");
        if !f.cert.is_file() || !f.key.is_file() || !f.ca.is_file() {
            bail!(
                "--tls-dir {}: no router.pem, router.key or ca.pem",
                dir.display()
            );
        }
        cfg.tls = Some(f);
    }
    if let Some(p) = &a.scenario {
        let scn = crate::procs::load(p, None)?;
        let run_id = a.run_id.clone().unwrap_or_else(|| scn.raw.name.clone());
        cfg.acl = Some(skein_core::bus::acl_json5(
            &format!("skein/{run_id}"),
            &crate::procs::grants(&scn, &run_id),
            skein_core::bus::Subject::CertCommonName,
        ));
    }
    let _bus = Bus::open(&cfg).with_context(|| format!("opening a router on {:?}", a.listen))?;
    tracing::info!(listen = ?a.listen, connect = ?a.connect, acl = cfg.acl.is_some(), "router up");
    loop {
        std::thread::park();
    }
}
