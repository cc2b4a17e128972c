//! Scheduled fault injection (`[[faults]]` in a scenario): the launcher follows the world's
//! clock over zenoh and, at each fault's simulation time, sends SIGKILL / SIGSTOP / SIGCONT to
//! the real child process or starts an agent again. Every action is reported to the world,
//! which logs it in `events.log` with the wall time it happened.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::Result;
use skein_core::bus::{Bus, BusConfig};
use skein_core::keys::Keys;
use skein_core::msg::{decode, ClockMsg, FaultKind, FaultMsg, FAULT_TARGET_LEADER, WIRE_VERSION};
use skein_core::scenario::{FaultAction, Scenario};

use crate::launcher::Proc;

/// Send a signal to a child.
pub fn signal(pid: u32, sig: libc::c_int) -> bool {
    // SAFETY: kill(2) on a pid we spawned; no memory is shared.
    unsafe { libc::kill(pid as libc::pid_t, sig) == 0 }
}

fn now_ms() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_millis() as u64)
}

/// Follows the clock and carries out the schedule.
pub struct FaultRunner {
    bus: Bus,
    _sub: skein_core::bus::Sub,
    tick: Arc<AtomicU64>,
    dt: f64,
    pending: Vec<(f64, FaultAction)>,
    /// (wall time to continue, process id)
    resume: Vec<(Instant, String)>,
    fault_pub: skein_core::bus::Pub,
    nodes: Vec<String>,
    /// What was done, for the caller: (sim time, action, target).
    pub done: Vec<(f64, &'static str, String)>,
    /// Pids this runner killed.
    pub killed: Vec<u32>,
}

impl FaultRunner {
    pub fn new(scn: &Scenario, run_id: &str, endpoint: &BusConfig) -> Result<Self> {
        let keys = Keys::new(run_id);
        let bus = Bus::open(endpoint)?;
        let tick = Arc::new(AtomicU64::new(0));
        let t2 = tick.clone();
        let sub = bus.subscribe(keys.clock(), move |_, bytes| {
            if let Ok(c) = decode::<ClockMsg>(bytes) {
                t2.fetch_max(c.want, Ordering::Relaxed);
            }
        })?;
        let mut pending: Vec<(f64, FaultAction)> = scn
            .raw
            .faults
            .iter()
            .filter_map(|f| f.action().map(|a| (f.at, a)))
            .collect();
        pending.sort_by(|a, b| a.0.total_cmp(&b.0));
        pending.reverse();
        let fault_pub = bus.publisher(keys.fault())?;
        Ok(Self {
            bus,
            _sub: sub,
            tick,
            dt: scn.raw.time.control_dt,
            pending,
            resume: Vec::new(),
            fault_pub,
            nodes: scn.topology.nodes.clone(),
            done: Vec::new(),
            killed: Vec::new(),
        })
    }

    /// Simulation time the world has reached.
    pub fn sim_time(&self) -> f64 {
        self.tick.load(Ordering::Relaxed).saturating_sub(1) as f64 * self.dt
    }

    fn report(&mut self, kind: FaultKind, target: &str) {
        let t = match target {
            "leader" => FAULT_TARGET_LEADER,
            id => self.nodes.iter().position(|n| n == id).unwrap_or(0) as u16,
        };
        let _ = self.fault_pub.send(&FaultMsg {
            version: WIRE_VERSION,
            wall_ms: now_ms(),
            kind,
            target: t,
        });
    }

    /// Carry out whatever is due. `respawn` starts an agent again and returns its process.
    pub fn poll(
        &mut self,
        procs: &mut Vec<Proc>,
        respawn: &mut dyn FnMut(&str) -> Result<Proc>,
    ) -> Result<()> {
        let t = self.sim_time();
        let now = Instant::now();
        let mut k = 0;
        while k < self.resume.len() {
            if self.resume[k].0 <= now {
                let (_, id) = self.resume.swap_remove(k);
                if let Some(p) = procs.iter().rev().find(|p| p.id == id) {
                    signal(p.child.id(), libc::SIGCONT);
                }
                self.report(FaultKind::Continue, &id);
                self.done.push((t, "continue", id));
            } else {
                k += 1;
            }
        }
        while self.pending.last().is_some_and(|(at, _)| *at <= t) {
            let Some((_, action)) = self.pending.pop() else {
                break;
            };
            match action {
                FaultAction::Kill(id) => {
                    if id != "world" {
                        self.report(FaultKind::Kill, &id);
                    }
                    if let Some(p) = procs.iter_mut().rev().find(|p| p.id == id) {
                        self.killed.push(p.child.id());
                        let _ = p.child.kill();
                        let _ = p.child.wait();
                    }
                    self.done.push((t, "kill", id));
                }
                FaultAction::Restart(id) => {
                    let p = respawn(&id)?;
                    self.report(FaultKind::Restart, &id);
                    procs.push(p);
                    self.done.push((t, "restart", id));
                }
                FaultAction::Stop(id, secs) => {
                    if let Some(p) = procs.iter().rev().find(|p| p.id == id) {
                        self.report(FaultKind::Stop, &id);
                        signal(p.child.id(), libc::SIGSTOP);
                        self.resume
                            .push((now + Duration::from_secs_f64(secs), id.clone()));
                    }
                    self.done.push((t, "stop", id));
                }
            }
        }
        Ok(())
    }

    /// Continue anything still stopped (the run is ending).
    pub fn release(&mut self, procs: &[Proc]) {
        for (_, id) in self.resume.drain(..) {
            if let Some(p) = procs.iter().rev().find(|p| p.id == id) {
                signal(p.child.id(), libc::SIGCONT);
            }
        }
    }

    pub fn close(self) {
        self.bus.close();
    }
}
