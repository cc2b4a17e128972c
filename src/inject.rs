//! `skein inject`: a deliberately misbehaving zenoh client, for testing the world's defences
//! by hand or from the test suite. It publishes forged, malformed or wrong-version commands
//! for a vehicle, or tries to eavesdrop on an agent's state, and reports what it managed.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use skein_core::bus::{Bus, BusConfig};
use skein_core::keys::Keys;
use skein_core::msg::{encode, Actuation, CmdMsg, ShareMsg, MAX_MSG, WIRE_VERSION};

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum Kind {
    /// Well-formed commands for the target with its agent index but no valid tag.
    Spoof,
    /// Random bytes on the target's command key.
    Garbage,
    /// A command with another wire version.
    WrongVersion,
    /// Subscribe to the target's state and count what arrives.
    Eavesdrop,
}

#[derive(Args, Debug, Clone)]
pub struct InjectArgs {
    #[arg(long)]
    pub zenoh_connect: String,
    #[arg(long)]
    pub run_id: String,
    /// Vehicle to attack, e.g. uav3.
    #[arg(long)]
    pub target: String,
    /// Its index in the topology (for forged commands).
    #[arg(long, default_value_t = 0)]
    pub index: u16,
    #[arg(long, value_enum)]
    pub kind: Kind,
    /// How many to send (0: no limit, until --seconds).
    #[arg(long, default_value_t = 50)]
    pub count: u32,
    /// Messages per second (0: as fast as the link takes them, batched: a flood).
    #[arg(long, default_value_t = 200.0)]
    pub rate: f64,
    /// How long to keep going, s.
    #[arg(long, default_value_t = 1.0)]
    pub seconds: f64,
    #[arg(long)]
    pub lowlatency: bool,
    /// Zenoh credentials to present (`--secure` runs).
    #[arg(long)]
    pub user: Option<String>,
    #[arg(long)]
    pub password: Option<String>,
    /// Mutual TLS with a certificate of this folder (`--tls-as` picks whose).
    #[arg(long)]
    pub tls_dir: Option<std::path::PathBuf>,
    /// Present this process's certificate (e.g. uav5), with --tls-dir.
    #[arg(long, requires = "tls_dir")]
    pub tls_as: Option<String>,
}

pub fn run(a: InjectArgs) -> Result<u8> {
    let mut cfg = BusConfig::client(&a.zenoh_connect, a.lowlatency);
    cfg.connect_timeout_ms = Some(3000);
    if let (Some(u), Some(p)) = (&a.user, &a.password) {
        cfg.credentials = Some((u.clone(), p.clone()));
    }
    if let (Some(dir), Some(id)) = (&a.tls_dir, &a.tls_as) {
        cfg.tls = Some(crate::certs::files(dir, id));
    } else if let Some(dir) = &a.tls_dir {
        // The CA only: a client with no certificate of its own.
        cfg.tls = Some(skein_core::bus::TlsFiles {
            ca: dir.join("ca.pem"),
            cert: std::path::PathBuf::new(),
            key: std::path::PathBuf::new(),
        });
    }
    let bus = match Bus::open(&cfg) {
        Ok(b) => b,
        Err(e) => {
            println!("connect_refused {e}");
            return Ok(0);
        }
    };
    let keys = Keys::new(&a.run_id);
    let deadline = Instant::now() + Duration::from_secs_f64(a.seconds);
    match a.kind {
        Kind::Eavesdrop => {
            let n = Arc::new(AtomicU64::new(0));
            let n2 = n.clone();
            let _sub = bus.subscribe(keys.state(&a.target), move |_, _| {
                n2.fetch_add(1, Ordering::Relaxed);
            })?;
            std::thread::sleep(deadline.saturating_duration_since(Instant::now()));
            println!("received {}", n.load(Ordering::Relaxed));
        }
        kind => {
            // A flood is batched and dropped on congestion, as a rogue's would be; paced
            // injections go one by one.
            let flood = a.rate == 0.0 || a.rate > 1000.0;
            let p = if flood {
                bus.bulk_publisher(keys.cmd(&a.target))?
            } else {
                bus.publisher(keys.cmd(&a.target))?
            };
            let mut buf = vec![0u8; MAX_MSG];
            let mut sent: u64 = 0;
            let mut seed = 0x9e37_79b9_7f4a_7c15u64;
            let t0 = Instant::now();
            while (a.count == 0 || sent < u64::from(a.count)) && Instant::now() < deadline {
                let cmd = CmdMsg {
                    version: WIRE_VERSION,
                    tick: 0,
                    agent: a.index,
                    act: Actuation::Rotors([10_000.0; 4]),
                    share: ShareMsg {
                        version: WIRE_VERSION,
                        tick: 0,
                        agent: a.index,
                        pos: [0.0; 3],
                        vel: [0.0; 3],
                    },
                    report: Default::default(),
                    request: skein_core::msg::Request::None,
                    tag: 0,
                };
                let bytes: Vec<u8> = match kind {
                    Kind::Garbage => (0..37)
                        .map(|_| {
                            seed ^= seed << 13;
                            seed ^= seed >> 7;
                            seed ^= seed << 17;
                            seed as u8
                        })
                        .collect(),
                    Kind::WrongVersion => {
                        let mut v = encode(&cmd, &mut buf).context("encode")?.to_vec();
                        v[0] = WIRE_VERSION.wrapping_add(1);
                        v
                    }
                    _ => encode(&cmd, &mut buf).context("encode")?.to_vec(),
                };
                p.send_raw(&bytes)?;
                sent += 1;
                if a.rate > 0.0 {
                    // Paced: sleep until this message's slot (in chunks of ≥ 1 ms at high rates).
                    let due = t0 + Duration::from_secs_f64(sent as f64 / a.rate);
                    if let Some(d) = due.checked_duration_since(Instant::now()) {
                        if d >= Duration::from_millis(1) || !flood {
                            std::thread::sleep(d);
                        }
                    }
                }
            }
            let secs = t0.elapsed().as_secs_f64();
            println!("rate {:.0}", sent as f64 / secs.max(1e-9));
            println!("sent {sent}");
        }
    }
    bus.close();
    Ok(0)
}
