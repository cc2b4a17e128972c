//! Suspended-payload tracking metrics (`[payload_control]` runs; §3.1.2, §4.1.3.2), measured
//! on the world's truth every tick (the errors as `tracking.rs` defines them for the batch
//! too), judged after the catch-up:
//! - the payload's horizontal and vertical position error from its desired trajectory (RMS and
//!   worst) and its configuration error Ψ_P = ½ tr(I − R_dᵀR) (rigid payloads);
//! - per carrier: its cable's RMS(ω) = √(1/n Σ‖ω_i‖²) and its rotor RMS(Ω) = √(¼ Σ Ω_i²)
//!   (time means, and the rotor RMS's spread as a smoothness measure), and its own position
//!   and attitude errors as its flight software reports them;
//! - the virtual link's deviation from the quasi-static catenary for the feed-forward
//!   tension (the swing the trajectory does not ask for);
//! - after the first carrier is lost: the payload's peak error and the time until it stays
//!   within `recovery_band`.

use std::fmt::Write as _;

use skein_core::math::{e3, Vec3};
use skein_core::scenario::FlightKind;
use skein_core::scenario_payload::PayloadControlSpec;

use super::tracking::{rotor_rms, PayloadTracking};
use super::{Events, Metric, Row};
use crate::dynamics::catenary::Catenary;
use crate::sim::{AgentStatus, WorldCore};

#[derive(Debug, Clone, Default)]
struct Acc {
    sum: f64,
    sq: f64,
    max: f64,
    n: u64,
}

impl Acc {
    fn add(&mut self, x: f64) {
        self.sum += x;
        self.sq += x * x;
        self.max = self.max.max(x);
        self.n += 1;
    }
    fn rms(&self) -> f64 {
        if self.n == 0 {
            f64::NAN
        } else {
            (self.sq / self.n as f64).sqrt()
        }
    }
    fn mean(&self) -> f64 {
        if self.n == 0 {
            f64::NAN
        } else {
            self.sum / self.n as f64
        }
    }
    fn std(&self) -> f64 {
        let m = self.mean();
        (self.sq / self.n.max(1) as f64 - m * m).max(0.0).sqrt()
    }
    fn max(&self) -> f64 {
        if self.n == 0 {
            f64::NAN
        } else {
            self.max
        }
    }
}

pub struct PayloadMetrics {
    spec: PayloadControlSpec,
    team: usize,
    eh: Acc,
    ev: Acc,
    psi: Acc,
    swing: Acc,
    cable_w: Vec<Acc>,
    rotor: Vec<Acc>,
    ex: Vec<Acc>,
    er: Vec<Acc>,
    lost_at: Option<f64>,
    /// The scenario kills or stops one of the carriers: from the first loss on, the fault
    /// metrics judge the run and the tracking metrics stop. A loss nobody scheduled (a
    /// process killed by hand, a crash) is not excused: the tracking metrics go on.
    loss_scheduled: bool,
    fault_peak: f64,
    last_out: Option<f64>,
    /// This tick's values, for the CSV row.
    row: (Vec3, f64, f64, f64),
}

impl PayloadMetrics {
    /// For a world whose carriers fly `[payload_control]`.
    pub fn new(world: &WorldCore) -> Option<Self> {
        let spec = world.scn.raw.payload_control.clone()?;
        let team = world.cable_teams().position(|t| {
            t.agents
                .iter()
                .all(|&i| world.scn.flights[i] == FlightKind::Carrier)
        })?;
        let m = world.cable_team(team).agents.len();
        let ids: Vec<&String> = world
            .cable_team(team)
            .agents
            .iter()
            .map(|&i| &world.scn.topology.nodes[i])
            .collect();
        let loss_scheduled = world
            .scn
            .raw
            .faults
            .iter()
            .any(|f| f.kill.iter().chain(&f.stop).any(|who| ids.contains(&who)));
        Some(Self {
            spec,
            team,
            eh: Acc::default(),
            ev: Acc::default(),
            psi: Acc::default(),
            swing: Acc::default(),
            cable_w: vec![Acc::default(); m],
            rotor: vec![Acc::default(); m],
            ex: vec![Acc::default(); m],
            er: vec![Acc::default(); m],
            lost_at: None,
            loss_scheduled,
            fault_peak: 0.0,
            last_out: None,
            row: (Vec3::zeros(), 0.0, 0.0, 0.0),
        })
    }
}

impl Metric for PayloadMetrics {
    fn header(&self, world: &WorldCore, h: &mut Row) {
        h.tail
            .push_str(",payload_xd,payload_yd,payload_zd,payload_err_h,payload_err_v,payload_psi");
        for &i in &world.cable_team(self.team).agents {
            let id = &world.scn.topology.nodes[i];
            let _ = write!(h.tail, ",{id}.cable_rms_w,{id}.rotor_rms");
        }
    }

    fn record(&mut self, world: &WorldCore, row: Option<&mut Row>, _events: &mut Events) {
        let line = row.map(|r| &mut r.tail);
        let t = world.t();
        let team = &world.cable_team(self.team);
        let sys = &team.sys;
        let s = &team.copies[0].s;
        let d = self.spec.trajectory.sample(t);
        let x = sys.base_x(s);
        let r = sys.base_r(s);
        let tr = PayloadTracking::new(sys, s, &d);
        let e = tr.e_x;
        let (eh, ev) = (tr.err_h(), tr.err_v());
        let rigid = matches!(sys.base, crate::dynamics::chain::Base::Rigid { .. });
        let psi = if rigid { tr.psi() } else { 0.0 };
        let judged = t >= self.spec.catch_up;
        let m = team.agents.len();
        let mut cw = [0.0; skein_core::msg::MAX_AGENTS];
        let mut rr = [0.0; skein_core::msg::MAX_AGENTS];
        // The feed-forward tension each cable carries: the payload's trajectory force shared
        // equally (eq. 4.1's min-norm split of a pure force over a centred layout).
        let m_p = match sys.base {
            crate::dynamics::chain::Base::Point { mass } => mass,
            crate::dynamics::chain::Base::Rigid { mass, .. } => mass,
            crate::dynamics::chain::Base::Fixed { .. } => 0.0,
        };
        let mu_ff = m_p * (d.a - sys.gravity * e3()) / m as f64;
        for c in 0..m {
            let spec = &sys.cables[c];
            let first = sys.first_link(c);
            let w2: f64 = (first..=sys.last_link(c))
                .map(|g| sys.link_w(s, g).norm_squared())
                .sum();
            cw[c] = (w2 / spec.links as f64).sqrt();
            let rpm = team.copies[0].rpm[c];
            rr[c] = rotor_rms(&rpm);
            let i = team.agents[c];
            if world.status[i] == AgentStatus::Lost {
                continue;
            }
            if judged && (self.lost_at.is_none() || !self.loss_scheduled) {
                self.cable_w[c].add(cw[c]);
                self.rotor[c].add(rr[c]);
                self.ex[c].add(Vec3::from(world.reports[i].e_x).norm());
                self.er[c].add(Vec3::from(world.reports[i].e_r).norm());
                let att = x + r * spec.attach;
                let chord = sys.end_position(s, c) - att;
                let l = spec.links as f64 * spec.link_length;
                let w0 = spec.link_mass / spec.link_length * sys.gravity;
                let ff = Catenary::far_end_offset(mu_ff, l, w0);
                let cosang = (chord.dot(&ff) / (chord.norm() * ff.norm())).clamp(-1.0, 1.0);
                self.swing.add(cosang.acos().to_degrees());
            }
        }
        if self.lost_at.is_none()
            && team
                .agents
                .iter()
                .any(|&i| world.status[i] == AgentStatus::Lost)
        {
            self.lost_at = Some(t);
        }
        if judged && (self.lost_at.is_none() || !self.loss_scheduled) {
            self.eh.add(eh);
            self.ev.add(ev);
            if rigid {
                self.psi.add(psi);
            }
        }
        if let Some(t0) = self.lost_at {
            let en = e.norm();
            self.fault_peak = self.fault_peak.max(en);
            if en > self.spec.recovery_band {
                self.last_out = Some(t - t0);
            }
        }
        self.row = (d.x, eh, ev, psi);
        if let Some(l) = line {
            let (xd, eh, ev, psi) = self.row;
            let _ = write!(
                l,
                ",{:.6},{:.6},{:.6},{eh:.6},{ev:.6},{psi:.6e}",
                xd.x, xd.y, xd.z
            );
            for c in 0..m {
                let _ = write!(l, ",{:.5},{:.2}", cw[c], rr[c]);
            }
        }
    }

    fn finish(&mut self, world: &WorldCore, _events: &mut Events) -> Vec<(String, f64)> {
        let team = &world.cable_team(self.team);
        let mut m = vec![
            ("payload_err_h_rms_m".to_string(), self.eh.rms()),
            ("payload_err_h_max_m".into(), self.eh.max()),
            ("payload_err_v_rms_m".into(), self.ev.rms()),
            ("payload_err_v_max_m".into(), self.ev.max()),
            ("payload_swing_dev_max_deg".into(), self.swing.max()),
        ];
        if matches!(team.sys.base, crate::dynamics::chain::Base::Rigid { .. }) {
            m.push(("payload_psi_max".into(), self.psi.max()));
            m.push(("payload_psi_mean".into(), self.psi.mean()));
        }
        let (mut wsum, mut wmax, mut n) = (0.0, f64::NAN, 0.0);
        for (c, &i) in team.agents.iter().enumerate() {
            let id = &world.scn.topology.nodes[i];
            let w = self.cable_w[c].mean();
            m.push((format!("{id}.cable_rms_w_mean"), w));
            m.push((format!("{id}.rotor_rms_mean_rpm"), self.rotor[c].mean()));
            m.push((format!("{id}.rotor_rms_std_rpm"), self.rotor[c].std()));
            m.push((format!("{id}.pos_err_rms_m"), self.ex[c].rms()));
            m.push((format!("{id}.att_err_rms_rad"), self.er[c].rms()));
            if w.is_finite() {
                wsum += w;
                n += 1.0;
                wmax = if wmax.is_nan() { w } else { wmax.max(w) };
            }
        }
        m.push((
            "cable_rms_w_mean".into(),
            if n > 0.0 { wsum / n } else { f64::NAN },
        ));
        m.push(("cable_rms_w_worst".into(), wmax));
        if let Some(t0) = self.lost_at {
            m.push(("carrier_lost_at_s".into(), t0));
            m.push(("fault_peak_err_m".into(), self.fault_peak));
            m.push(("fault_recovery_s".into(), self.last_out.unwrap_or(0.0)));
            // Still outside the band at the end: never recovered (no data is no pass).
            let end_out = self
                .last_out
                .is_some_and(|lo| lo + t0 >= world.t() - 2.0 * world.scn.raw.time.control_dt);
            if end_out {
                m.retain(|(k, _)| k != "fault_recovery_s");
                m.push(("fault_recovery_s".into(), f64::NAN));
            }
        }
        m
    }
}
