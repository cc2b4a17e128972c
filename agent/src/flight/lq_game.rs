//! The LQ differential game's hover stabiliser (dissertation §3.1.1, `flight = "lq_game"`):
//! one multi-rotor with a point payload on an n-link cable. At start-up it linearises its own
//! model of itself, its cable and its payload about hover (`slung_linear.rs`, for the
//! feedback case of `[lq_game]`), integrates the Riccati equation (3.10) back from
//! P(t_f) = Q_f with the weights of §3.1.1.3.1, and keeps the gains K(t); each tick it forms
//! the error state s from what it senses and applies f_B = f_Bd + δf_B, τ = δτ with
//! [δf_B, δτ] = −K(t) s (eq. 3.11), through the rotor allocation. The hover point is where it
//! starts.

use nalgebra::DVector;
use skein_core::math::{Mat3, Quat, UnitQuat, Vec3, GRAVITY};
use skein_core::msg::{Actuation, CmdMsg, ShareMsg, StateMsg, WIRE_VERSION};
use skein_core::scenario::Scenario;
use skein_core::SkeinError;
use skein_models::dynamics::slung_linear::{
    dissertation_weights, hover_error_state, hover_linearisation, links_from_payload_order,
    payload_direction, Feedback, SlungParams,
};
use skein_models::linear::{solve_dre_gains, GainSchedule};

use crate::control::allocation::Allocator;

pub struct LqGameFlight {
    pub index: usize,
    fb: Feedback,
    gains: GainSchedule,
    f_bd: f64,
    alloc: Allocator,
    hover: Option<Vec3>,
    s: DVector<f64>,
    du: DVector<f64>,
    links: Vec<(Vec3, Vec3)>,
}

impl LqGameFlight {
    pub fn new(scn: &Scenario, index: usize) -> Result<Self, SkeinError> {
        let spec = scn
            .raw
            .lq_game
            .as_ref()
            .ok_or_else(|| SkeinError::Other("lq_game needs [lq_game]".into()))?;
        let team = super::cable_team(scn, index, "lq_game")?;
        let fb = match spec.feedback.as_str() {
            "none" => Feedback::None,
            "virtual" => Feedback::Virtual,
            _ => Feedback::Full,
        };
        // Its own model: its `[flight_vehicle]`, the team's cable and payload.
        let p = &scn.flight_vehicle;
        let t = &team.spec;
        let sp = SlungParams {
            m_q: p.mass,
            j_q: Mat3::from_fn(|r, c| p.inertia[r][c]),
            n: t.links,
            l: t.length / t.links as f64,
            m_i: t.link_mass,
            m_p: t.payload.mass,
            g: GRAVITY,
        };
        let lin = hover_linearisation(&sp, fb);
        let (q, qf, r_q, r_w, _, _) = dissertation_weights(&sp, fb);
        let gains = solve_dre_gains(
            &lin.a,
            &lin.b_q,
            lin.b_w.as_ref(),
            &q,
            &r_q,
            r_w.as_ref(),
            spec.gamma,
            &qf,
            spec.tf,
            scn.raw.time.control_dt,
        )
        .map_err(|e| SkeinError::Other(format!("[lq_game] {}: {e}", spec.feedback)))?;
        let ns = fb.state_dim(t.links);
        Ok(Self {
            index,
            fb,
            gains,
            f_bd: sp.hover_thrust(),
            alloc: Allocator::new(p),
            hover: None,
            s: DVector::zeros(ns),
            du: DVector::zeros(4),
            links: Vec::with_capacity(t.links),
        })
    }

    pub fn update(&mut self, st: &StateMsg) -> (CmdMsg, ShareMsg) {
        let s = &st.sensed;
        let share = ShareMsg::new(st.tick, self.index as u16, s.pos, s.vel);
        let x = Vec3::from(s.pos);
        let v = Vec3::from(s.vel);
        let x_qd = *self.hover.get_or_insert(x);
        let r = *UnitQuat::new_normalize(Quat::new(s.quat[0], s.quat[1], s.quat[2], s.quat[3]))
            .to_rotation_matrix()
            .matrix();
        let w = Vec3::from(s.omega);
        let pdir = st.cable.as_ref().and_then(|c| {
            payload_direction(x, v, Vec3::from(c.payload_pos), Vec3::from(c.payload_vel))
        });
        self.links.clear();
        if let Some(ch) = &st.chain {
            self.links.extend(links_from_payload_order(
                (0..ch.n as usize).map(|j| (Vec3::from(ch.q[j]), Vec3::from(ch.w[j]))),
            ));
        }
        let sensed = hover_error_state(self.fb, x, v, &r, w, &self.links, pdir, x_qd, &mut self.s);
        let act = match sensed {
            Ok(()) => {
                // δu = −K(t) s, into the buffer (no allocation per tick).
                let k = gain_at_grid(&self.gains, st.t);
                self.du.gemv(-1.0, k, &self.s, 0.0);
                let du = &self.du;
                let f = (self.f_bd + du[0]).max(0.0);
                let m = Vec3::new(du[1], du[2], du[3]);
                let (rpm, _) = self.alloc.rotor_speeds(f, &m, false);
                Actuation::Rotors(rpm)
            }
            // What it feeds back is missing (no cable sensed): hold the hover thrust.
            Err(_) => {
                Actuation::Rotors(self.alloc.rotor_speeds(self.f_bd, &Vec3::zeros(), false).0)
            }
        };
        let cmd = CmdMsg {
            version: WIRE_VERSION,
            tick: st.tick,
            agent: self.index as u16,
            act,
            share,
            report: skein_core::msg::Report {
                e_x: (x - x_qd).into(),
                e_v: v.into(),
                e_r: [self.s[6], self.s[7], self.s[8]],
                ..Default::default()
            },
            request: skein_core::msg::Request::None,
            tag: 0,
        };
        (cmd, share)
    }
}

/// K at the grid time at or before `t` (the gains grow steeply in the last instants before
/// t_f; past t_f the last interior gain holds).
fn gain_at_grid(g: &GainSchedule, t: f64) -> &nalgebra::DMatrix<f64> {
    let last = g.k.len().saturating_sub(2);
    let i = (((t - g.t0) / g.dt).floor().max(0.0) as usize).min(last);
    &g.k[i]
}

super::state_only_flight!(LqGameFlight);
