//! What each agent senses at a tick: its body's row through its sensors (or the on-board
//! suite), its height above the terrain, the proximity sensor, the shares its links deliver,
//! and the observation block of the assembly its body belongs to (the airship's air data, a
//! cable's last link, the payload and the whole chain).

use skein_core::math::Vec3;
use skein_core::msg::{Nearby, ShareMsg, StateMsg, MAX_NEARBY, WIRE_VERSION};

use crate::assembly::ObsNoise;
use crate::sim::WorldCore;

impl WorldCore {
    /// Sensed state message for agent `i` at the current tick.
    pub fn sense(&mut self, i: usize) -> StateMsg {
        let v = self.body(i);
        let tick = self.tick;
        let sensors = self.suites[i]
            .as_mut()
            .map(|s| s.sense(tick, &v.pos, &v.vel, &v.q, &v.omega));
        // With on-board sensors the agent gets measurements, never the truth.
        let sensed = if sensors.is_some() {
            Default::default()
        } else {
            self.sensors[i].sense(&v.pos, &v.vel, &v.q, &v.omega)
        };
        let mut msg = StateMsg {
            version: WIRE_VERSION,
            tick: self.tick,
            t: self.t(),
            phase: self.phase() as u16,
            leader_ok: self.leader.is_some(),
            contributed: self.contributed,
            sensed,
            leader: None,
            n_shares: 0,
            nearby: self.proximity(i, &v.pos, &v.vel),
            docked: self.is_docked(i),
            agl: self.model.terrain.height_above(v.pos.x, v.pos.y, v.pos.z),
            cable: None,
            sensors,
            chain: None,
        };
        let noise = ObsNoise {
            sensor: &mut self.sensors[i],
            suite: self.suites[i].as_mut(),
        };
        self.assemblies[self.owner[i]].observe(i, &self.bodies, noise, &mut msg);
        msg
    }

    /// The proximity sensor: the nearest vehicles within twice the avoidance radius, nearest
    /// first.
    fn proximity(&self, i: usize, pos: &Vec3, vel: &Vec3) -> Nearby {
        let range = 2.0 * self.scn.raw.control.avoid_radius;
        let mut out = Nearby::default();
        if range <= 0.0 {
            return out;
        }
        let mut best = [(f64::INFINITY, [0.0; 3], [0.0; 3]); MAX_NEARBY];
        for j in (0..self.n()).filter(|&j| j != i) {
            let rel = self.bodies.pos[j] - pos;
            let r = rel.norm();
            if r < range && r < best[MAX_NEARBY - 1].0 {
                let mut k = MAX_NEARBY - 1;
                while k > 0 && best[k - 1].0 > r {
                    best[k] = best[k - 1];
                    k -= 1;
                }
                best[k] = (r, rel.into(), (self.bodies.vel[j] - vel).into());
            }
        }
        for (r, rel, rv) in best {
            if r.is_finite() {
                out.rel[out.n as usize] = rel;
                out.rel_vel[out.n as usize] = rv;
                out.n += 1;
            }
        }
        out
    }

    /// Shares agent `i` receives this tick over the current phase's graph (appended to `out`).
    pub fn deliver(&mut self, i: usize, out: &mut Vec<ShareMsg>) {
        let p = self.phase().min(self.scn.phase_topologies.len() - 1);
        let topo = &self.scn.phase_topologies[p];
        self.links.deliver(self.tick, i, topo, out);
    }
}
