//! The leader process: answers the world's clock with leader(k) on `leader/state`, holds a
//! liveliness token, and exits when the world ends the run or disappears.

use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use skein_core::bus::{Bus, BusConfig, WorldSignal};
use skein_core::keys::Keys;
use skein_core::msg::{decode, ClockMsg};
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
}

pub fn run(args: LeaderArgs) -> Result<LeaderExit, SkeinError> {
    let keys = Keys::new(&args.run_id);
    let bus = Bus::open(&args.bus)?;
    let core = LeaderCore::new(&args.scenario);
    let publisher = Arc::new(Mutex::new(bus.publisher(keys.leader())?));
    let (tx, rx) = mpsc::channel::<LeaderExit>();
    let mut subs = Vec::new();
    {
        let p = publisher.clone();
        subs.push(bus.subscribe(keys.clock(), move |_, bytes| {
            let Ok(c) = decode::<ClockMsg>(bytes) else {
                return;
            };
            let msg = core.sample(c.want);
            let mut p = p.lock().unwrap_or_else(|e| e.into_inner());
            if let Err(e) = p.send(&msg) {
                tracing::warn!("leader publish failed: {e}");
            }
        })?);
    }
    let (seen_tx, seen_rx) = mpsc::channel::<()>();
    subs.extend(bus.follow_world(&keys, move |s| match s {
        WorldSignal::Up => {
            let _ = seen_tx.send(());
        }
        WorldSignal::Ended => {
            let _ = tx.send(LeaderExit::Finished);
        }
        WorldSignal::Lost => {
            let _ = tx.send(LeaderExit::WorldLost);
        }
    })?);
    let _token = bus.token(keys.alive("leader", "leader"))?;
    tracing::info!("leader up");
    let startup = Duration::from_secs_f64(args.scenario.raw.time.startup_timeout);
    let exit = match seen_rx.recv_timeout(startup) {
        Ok(()) => rx.recv().unwrap_or(LeaderExit::WorldLost),
        Err(_) => LeaderExit::NoWorld,
    };
    skein_core::bus::shutdown((subs, publisher, _token), bus, Duration::from_secs(2));
    Ok(exit)
}
