//! The leader process: answers the world's clock with leader(k) on `leader/state`, holds a
//! liveliness token, and exits when the world ends the run or disappears.

use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use skein_core::bus::{Bus, BusConfig, WorldSignal};
use skein_core::keys::Keys;
use skein_core::msg::{decode, ClockMsg, LEADER_PREVIEW};
use skein_core::scenario::Scenario;
use skein_core::SkeinError;

use crate::schedule::LeaderCore;

#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LeaderExit {
    Finished,
    WorldLost,
    NoWorld,
}

pub struct LeaderArgs {
    pub scenario: Scenario,
    pub run_id: String,
    pub bus: BusConfig,
    /// How long to wait for a lost world to return before exiting (zero: exit at once).
    pub rejoin: Duration,
}

pub fn run(args: LeaderArgs) -> Result<LeaderExit, SkeinError> {
    let keys = Keys::new(&args.run_id);
    let bus = Bus::open(&args.bus)?;
    let core = LeaderCore::new(&args.scenario);
    let publisher = Arc::new(Mutex::new(bus.publisher(keys.leader())?));
    let (tx, rx) = mpsc::channel::<WorldSignal>();
    let mut subs = Vec::new();
    {
        let p = publisher.clone();
        subs.push(bus.subscribe(keys.clock(), move |_, bytes| {
            let Ok(c) = decode::<ClockMsg>(bytes) else {
                return;
            };
            let mut p = p.lock().unwrap_or_else(|e| e.into_inner());
            // The asked tick, then the preview (see LEADER_PREVIEW).
            for k in [c.want, c.want + LEADER_PREVIEW] {
                if let Err(e) = p.send(&core.sample(k)) {
                    tracing::warn!("leader publish failed: {e}");
                }
            }
        })?);
    }
    subs.extend(bus.follow_world(&keys, move |s| {
        let _ = tx.send(s);
    })?);
    let _token = bus.token(keys.alive("leader", "leader"))?;
    tracing::info!("leader up");
    let startup = Instant::now() + Duration::from_secs_f64(args.scenario.raw.time.startup_timeout);
    // As an agent does: a router outage between us looks like the world's loss.
    let (mut up, mut lost_since) = (false, None::<Instant>);
    let exit = loop {
        let deadline = if up {
            lost_since.map(|t| t + args.rejoin)
        } else {
            Some(startup)
        };
        let signal = match deadline {
            Some(d) => match rx.recv_timeout(d.saturating_duration_since(Instant::now())) {
                Ok(s) => s,
                Err(mpsc::RecvTimeoutError::Timeout) if !up => break LeaderExit::NoWorld,
                Err(_) => break LeaderExit::WorldLost,
            },
            None => match rx.recv() {
                Ok(s) => s,
                Err(_) => break LeaderExit::WorldLost,
            },
        };
        match signal {
            WorldSignal::Up => {
                up = true;
                if lost_since.take().is_some() {
                    tracing::info!("world back; rejoining");
                }
            }
            WorldSignal::Ended => break LeaderExit::Finished,
            WorldSignal::Lost if args.rejoin.is_zero() => break LeaderExit::WorldLost,
            WorldSignal::Lost => {
                tracing::warn!("world lost; waiting for it to return");
                lost_since.get_or_insert_with(Instant::now);
            }
        }
    };
    skein_core::bus::shutdown((subs, publisher, _token), bus, Duration::from_secs(2));
    Ok(exit)
}
