//! Swing-attenuation metrics of the LQ differential game (§3.1.1.3.2) for a team of one
//! vehicle with a slung point payload, every tick:
//! - C_ξ(t) = √(1/n Σ‖ξ_i‖²), ξ_i = q̂_id q_i with q_id the hanging direction: the RMS of the
//!   links' attitude errors, and its integral ∫C_ξ dt;
//! - C_Ω(t) = √(¼ Σ Ω_i²), the rotors' RMS speed, and ∫|Ω̄ − C_Ω| dt, the effort beyond the
//!   hover speed Ω̄ (rpm s);
//! - the vehicle's worst distance from its start (the hover point).

use std::fmt::Write as _;

use skein_core::math::{e3, Vec3};

use super::{Events, Metric, Row};
use crate::sim::WorldCore;

pub struct SwingMetrics {
    team: usize,
    hover_rpm: f64,
    x0: Vec3,
    c_xi: f64,
    int_xi: f64,
    int_om: f64,
    drift: f64,
    c_xi0: f64,
    dt: f64,
}

impl SwingMetrics {
    /// For a world with `[lq_game]` (a single-vehicle team).
    pub fn new(world: &WorldCore) -> Option<Self> {
        world.scn.raw.lq_game.as_ref()?;
        let team = world.cable_teams().position(|t| t.agents.len() == 1)?;
        let t = &world.cable_team(team);
        let k_f = world.scn.vehicle.k_f;
        let hover_rpm = (t.sys.total_mass() * t.sys.gravity / (4.0 * k_f)).sqrt();
        let mut m = Self {
            team,
            hover_rpm,
            x0: t.sense(0).position,
            c_xi: 0.0,
            int_xi: 0.0,
            int_om: 0.0,
            drift: 0.0,
            c_xi0: 0.0,
            dt: world.scn.raw.time.control_dt,
        };
        m.c_xi0 = m.c_xi_of(world);
        Some(m)
    }

    fn c_xi_of(&self, world: &WorldCore) -> f64 {
        let t = &world.cable_team(self.team);
        let s = &t.copies[0].s;
        let n = t.sys.cables[0].links;
        let first = t.sys.first_link(0);
        // Chain links point up (towards the vehicle); hanging, q_d = −e3: ξ = (−e3) × q.
        let sum: f64 = (first..first + n)
            .map(|g| (-e3()).cross(&t.sys.link_q(s, g)).norm_squared())
            .sum();
        (sum / n as f64).sqrt()
    }
}

impl Metric for SwingMetrics {
    fn header(&self, _world: &WorldCore, h: &mut Row) {
        h.tail.push_str(",c_xi,c_omega_rpm");
    }

    fn record(&mut self, world: &WorldCore, row: Option<&mut Row>, _events: &mut Events) {
        let t = &world.cable_team(self.team);
        self.c_xi = self.c_xi_of(world);
        let rpm = t.copies[0].rpm[0];
        let c_om = (rpm.norm_squared() / 4.0).sqrt();
        self.int_xi += self.c_xi * self.dt;
        self.int_om += (self.hover_rpm - c_om).abs() * self.dt;
        self.drift = self.drift.max((t.sense(0).position - self.x0).norm());
        if let Some(r) = row {
            let _ = write!(r.tail, ",{:.6e},{c_om:.3}", self.c_xi);
        }
    }

    fn finish(&mut self, _world: &WorldCore, _events: &mut Events) -> Vec<(String, f64)> {
        vec![
            ("c_xi_start".into(), self.c_xi0),
            ("c_xi_final".into(), self.c_xi),
            ("c_xi_final_over_start".into(), self.c_xi / self.c_xi0),
            ("c_xi_integral_s".into(), self.int_xi),
            ("c_omega_extra_integral_rpm_s".into(), self.int_om),
            ("hover_rpm".into(), self.hover_rpm),
            ("vehicle_drift_max_m".into(), self.drift),
        ]
    }
}
