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
    #[arg(long, default_value_t = 50)]
    pub count: u32,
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
}

pub fn run(a: InjectArgs) -> Result<u8> {
    let mut cfg = BusConfig::client(&a.zenoh_connect, a.lowlatency);
    cfg.connect_timeout_ms = Some(3000);
    if let (Some(u), Some(p)) = (&a.user, &a.password) {
        cfg.credentials = Some((u.clone(), p.clone()));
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
            let p = bus.publisher(keys.cmd(&a.target))?;
            let mut buf = vec![0u8; MAX_MSG];
            let mut sent = 0;
            let mut seed = 0x9e37_79b9_7f4a_7c15u64;
            while sent < a.count && Instant::now() < deadline {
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
                std::thread::sleep(Duration::from_millis(5));
            }
            println!("sent {sent}");
        }
    }
    bus.close();
    Ok(0)
}
