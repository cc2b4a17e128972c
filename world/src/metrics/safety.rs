//! Terrain safety: each vehicle's clearance above the terrain, logged every row, and the
//! terrain collisions. A vehicle counts as airborne once it has been 1 m above the terrain;
//! an airborne vehicle that touches it again (a multi-rotor within 5 cm, the airship's gear
//! below it outside its landing) has collided, unless its agent was lost (it fell) or it is
//! docked.

use std::fmt::Write as _;

use super::{Events, Metric, Row};
use crate::sim::{AgentStatus, WorldCore};

/// Airborne above this clearance, m.
const AIRBORNE: f64 = 1.0;
/// A multi-rotor this close to the terrain touches it, m.
const CONTACT: f64 = 0.05;

pub struct Safety {
    airborne: Vec<bool>,
    touching: Vec<bool>,
    min_clearance: Vec<f64>,
    collisions: Vec<u64>,
}

impl Safety {
    pub fn new(world: &WorldCore) -> Self {
        let n = world.n();
        Self {
            airborne: vec![false; n],
            touching: vec![false; n],
            min_clearance: vec![f64::NAN; n],
            collisions: vec![0; n],
        }
    }

    fn clearance(world: &WorldCore, i: usize) -> (f64, bool) {
        let x = world.body(i).pos;
        let terrain = &world.model.terrain;
        let agl = terrain.height_above(x[0], x[1], x[2]);
        match (world.airship(), world.is_airship(i)) {
            (Some(f), true) => {
                // The airship's clearance is its lowest gear point's.
                let v = crate::airship::Airship::view(f.state(i));
                let gear = f
                    .model
                    .p
                    .gear
                    .iter()
                    .map(|g| {
                        let p = v.pos + v.q * g;
                        terrain.height_above(p.x, p.y, p.z)
                    })
                    .fold(f64::INFINITY, f64::min);
                // Landing (modes 2, 3) ends on the ground on purpose.
                (gear, gear < 0.0 && f.mode(i).0 < 2)
            }
            _ => (agl, agl < CONTACT),
        }
    }

    pub fn record(
        &mut self,
        world: &WorldCore,
        line: Option<&mut String>,
        events: &mut Vec<(f64, String)>,
    ) {
        let mut line = line;
        for i in 0..world.n() {
            let (agl, touch) = Self::clearance(world, i);
            if let Some(l) = line.as_deref_mut() {
                let _ = write!(l, ",{agl}");
            }
            if world.is_docked(i) || world.status[i] == AgentStatus::Lost {
                // A restarted vehicle takes off again from where it lies.
                self.airborne[i] = false;
                self.touching[i] = false;
                continue;
            }
            if agl >= AIRBORNE {
                self.airborne[i] = true;
            }
            if !self.airborne[i] {
                continue;
            }
            let m = &mut self.min_clearance[i];
            *m = if m.is_nan() { agl } else { m.min(agl) };
            if touch && !self.touching[i] {
                self.collisions[i] += 1;
                let id = &world.scn.topology.nodes[i];
                events.push((world.t(), format!("terrain_collision {id} agl {agl:.3}")));
            }
            self.touching[i] = touch;
        }
    }

    /// Vehicle `i` has struck the terrain since the start (the rule above).
    pub fn struck(&self, i: usize) -> bool {
        self.collisions[i] > 0
    }
}

impl Metric for Safety {
    fn header(&self, world: &WorldCore, h: &mut Row) {
        for id in &world.scn.topology.nodes {
            let _ = write!(h.tail, ",{id}.agl");
        }
    }

    fn record(&mut self, world: &WorldCore, row: Option<&mut Row>, events: &mut Events) {
        Safety::record(self, world, row.map(|r| &mut r.tail), events);
    }

    /// Per vehicle and over all: the smallest clearance while airborne (NaN when none flew)
    /// and the collision count.
    fn finish(&mut self, world: &WorldCore, _events: &mut Events) -> Vec<(String, f64)> {
        let mut m = Vec::new();
        let mut worst = f64::NAN;
        for (i, id) in world.scn.topology.nodes.iter().enumerate() {
            let c = self.min_clearance[i];
            if !c.is_nan() {
                m.push((format!("{id}_min_clearance_m"), c));
                worst = if worst.is_nan() { c } else { worst.min(c) };
            }
        }
        m.push(("min_terrain_clearance_m".into(), worst));
        m.push((
            "terrain_collisions".into(),
            self.collisions.iter().sum::<u64>() as f64,
        ));
        m
    }
}
