//! Airship flight software (§3.2.2): take-off/landing guidance (eq. 3.33–3.35) and L1 waypoint
//! tracking (eq. 3.36–3.38) → NDI of ζ = [u w p q r] (eq. 3.19–3.24) → control allocation
//! (pseudo-inverse in hover, daisy chain in forward flight, §3.2.2.2), with TECS (§3.2.2.3)
//! when the motor tilt is locked forward. With `[airship.autopilot]`, the Table 3.2 modes
//! (`autopilot.rs`) drive either that NDI or the gain-scheduled LQR (`lqr.rs`, §3.2.1).
//! [`AirshipFlight::update`] is the one code path of
//! both the agent process and the in-process runner: own sensed state in, command out.

pub mod allocation;
pub mod autopilot;
pub mod guidance;
pub mod l1;
pub mod lqr;
pub mod ndi;
pub mod tecs;

use nalgebra::Vector2;
use skein_core::math::{Quat, UnitQuat, Vec3};
use skein_core::msg::{Actuation, AirshipAct, CmdMsg, Report, ShareMsg, StateMsg, WIRE_VERSION};
use skein_core::scenario::Scenario;
use skein_core::scenario_airship::AirshipSpec;
use skein_core::SkeinError;
use skein_models::airship::{Airship, AirshipParams};

use allocation::{fin_share, Allocator};
use guidance::{HoverCmd, HoverLimits};
use ndi::{Ndi, Vec5};

/// The flight software's model of its airship with its docked guests, and its allocator.
fn own_model(
    params: &AirshipParams,
    guests: &[(usize, Vec3, bool)],
    guest: (f64, skein_core::math::Mat3),
) -> Result<(Airship, Allocator), SkeinError> {
    let mut p = *params;
    for (_, r, docked) in guests {
        if *docked {
            p = p.with_guest(guest.0, &guest.1, r, 0.0);
        }
    }
    let model = Airship::new(p, false)
        .map_err(|e| SkeinError::Other(format!("airship flight model: {e}")))?;
    let alloc = Allocator::new(&model).map_err(|e| SkeinError::Other(e.to_string()))?;
    Ok((model, alloc))
}

/// Guidance mode (reported with every command).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Mode {
    TakeOff = 0,
    Waypoints = 1,
    Landing = 2,
    Landed = 3,
    /// Holding over the last waypoint (`mission.loiter`).
    Loiter = 4,
}

/// Time constant of the wind estimate's low-pass filter, s.
const WIND_TAU: f64 = 2.0;
/// Minimum descent rate in the final descent, m/s.
const MIN_SINK: f64 = 0.25;
/// TECS airspeed reference ramp, m/s²: from the airspeed at the lock to the leg's airspeed.
const TECS_ACCEL: f64 = 0.5;
/// Touch-down: the nose within this of its resting height, m.
const TOUCHDOWN: f64 = 0.1;

/// Internal signals of one update, for logging.
#[derive(Debug, Clone, Copy, Default)]
pub struct AirshipSignals {
    pub zeta_c: [f64; 5],
    pub zeta_d: [f64; 5],
    pub mu: [f64; 5],
    pub wind: [f64; 3],
    pub cross_track: f64,
    pub fin_share: f64,
}

pub struct AirshipFlight {
    pub index: usize,
    model: Airship,
    /// Its own parameter set, without guests.
    params: AirshipParams,
    /// Docked guests: (agent, CG in the body frame, still docked).
    guests: Vec<(usize, Vec3, bool)>,
    /// A guest's mass and inertia (the scenario's multi-rotor).
    guest: (f64, skein_core::math::Mat3),
    /// Releases still to ask for: (guest, time).
    releases: Vec<(usize, f64)>,
    spec: AirshipSpec,
    dt: f64,
    ndi: Ndi,
    alloc: Allocator,
    tecs: tecs::Tecs,
    pub mode: Mode,
    pub leg: usize,
    /// Resting CG position at the start, NED.
    start: Option<Vec3>,
    descending: bool,
    wind: Option<Vec3>,
    /// Altitude reference above the start, m: ramps at `climb_max` to the leg's altitude.
    alt_ref: Option<f64>,
    /// TECS airspeed reference, m/s (None while TECS is off).
    v_ref: Option<f64>,
    /// The flight software's model of its actuators: thrust, tilt, fin (first order).
    act: [f64; 12],
    cmd: [f64; 12],
    pub signals: AirshipSignals,
    /// The last leader state heard (relay).
    last_leader: Option<skein_core::msg::LeaderMsg>,
    /// Per phase: its own formation slot offset Δ_0i (relay: its share is x0 + Δ_0i).
    offsets: Vec<Vec3>,
    /// Its navigation filter, when it flies on on-board sensors (the air data stays the
    /// probe's).
    eskf: Option<crate::estimation::eskf::Eskf>,
    /// Table 3.2's modes (with `[airship.autopilot]`) and the LQR (`control.law = "lqr"`).
    autopilot: Option<autopilot::Autopilot>,
    lqr: Option<lqr::Lqr>,
    /// The reported mode while the autopilot flies.
    ap_mode: Option<u8>,
}

impl AirshipFlight {
    /// `None` unless the scenario flies an airship; an error when its own model cannot be
    /// built or allocated.
    pub fn new(scn: &Scenario, index: usize) -> Result<Option<Self>, SkeinError> {
        let Some(spec) = scn.raw.airship.clone() else {
            return Ok(None);
        };
        if spec.control.tecs && spec.control.fin_bandwidth <= 0.0 {
            tracing::warn!(
                "airship.control.tecs = true without fin_bandwidth: with the tilt locked the fins \
                 alone hold the Munk-unstable pitch, and through the bare 1 s fin servo they \
                 cannot (it diverges); set fin_bandwidth (tecs-cruise.toml uses 5 rad/s)"
            );
        }
        // The flight software's own model, from its own parameter set: `[airship.flight_model]`,
        // or the world's `[airship.model]` when it knows its vehicle. Never the world's object.
        let params = AirshipParams::from_spec(spec.flight_model.as_ref().unwrap_or(&spec.model));
        // The vehicles docked on it are part of its own model until it releases them.
        let guests: Vec<(usize, Vec3, bool)> = scn
            .docks
            .iter()
            .filter(|d| d.1 == index)
            .map(|&(g, _, r)| (g, Vec3::from(r), true))
            .collect();
        let releases: Vec<(usize, f64)> = spec
            .mission
            .release
            .iter()
            .filter_map(|r| {
                let g = scn.topology.nodes.iter().position(|n| *n == r.guest)?;
                Some((g, r.at))
            })
            .collect();
        let guest = (
            scn.vehicle.mass,
            skein_core::math::Mat3::from_fn(|r, c| scn.vehicle.inertia[r][c]),
        );
        let (model, alloc) = own_model(&params, &guests, guest)?;
        let lqr = match scn.raw.control.law.as_str() {
            "lqr" => Some(lqr::Lqr::new(&model, &spec.lqr)?),
            _ => None,
        };
        let autopilot = spec.autopilot.as_ref().map(autopilot::Autopilot::new);
        // Its actuator model starts where an autopilot mission starts: its own trim.
        let start_act = match &spec.autopilot {
            Some(a) => {
                let d = skein_models::airship::trim::TrimDemand {
                    airspeed: a.initial_airspeed,
                    yaw_rate: 0.0,
                    climb_rate: 0.0,
                };
                let t = skein_models::airship::trim::trim(&model, &d, None).map_err(|e| {
                    SkeinError::Other(format!(
                        "airship flight model: no trim at initial_airspeed = {} m/s: {e}",
                        a.initial_airspeed
                    ))
                })?;
                skein_models::airship::mixer::mix(&model.p, &t.eta)
            }
            None => [0.0; 12],
        };
        let c = &spec.control;
        Ok(Some(Self {
            autopilot,
            lqr,
            ap_mode: None,
            index,
            ndi: {
                let mut n = Ndi::new(c.k_zeta, c.omega_zeta);
                n.k_i = Vec5::from(c.k_i_zeta);
                n
            },
            alloc,
            tecs: tecs::Tecs {
                mass: model.p.mass,
                k_t: c.k_t,
                k_d: c.k_d,
                gamma_max: 0.15,
            },
            model,
            params,
            guests,
            guest,
            releases,
            dt: scn.raw.time.control_dt,
            spec,
            mode: Mode::TakeOff,
            leg: 0,
            start: None,
            descending: false,
            wind: None,
            alt_ref: None,
            v_ref: None,
            act: start_act,
            cmd: start_act,
            signals: AirshipSignals::default(),
            last_leader: None,
            offsets: (0..scn.phases.len())
                .map(|k| scn.offsets_ned(k)[index])
                .collect(),
            eskf: scn.raw.sensing.sensors().then(|| {
                crate::estimation::eskf::Eskf::new(
                    skein_models::sensors::SensorModel::for_grade(&scn.raw.sensing.gnss),
                    scn.raw.time.control_dt,
                )
            }),
        }))
    }

    /// Ask for the next due release (one per tick) and fly without that guest from now on.
    fn release_due(&mut self, t: f64) -> Result<skein_core::msg::Request, SkeinError> {
        let Some(k) = self.releases.iter().position(|&(_, at)| t >= at) else {
            return Ok(skein_core::msg::Request::None);
        };
        let (g, _) = self.releases.remove(k);
        if !self.spec.control.mass_schedule {
            // The loaded model flies on.
            return Ok(skein_core::msg::Request::Release(g as u16));
        }
        for d in self.guests.iter_mut().filter(|d| d.0 == g) {
            d.2 = false;
        }
        let (model, alloc) = own_model(&self.params, &self.guests, self.guest)?;
        self.tecs.mass = model.p.mass;
        self.model = model;
        self.alloc = alloc;
        Ok(skein_core::msg::Request::Release(g as u16))
    }

    fn limits(&self) -> HoverLimits {
        let c = &self.spec.control;
        HoverLimits {
            u_max: c.u_hmax,
            w_max: c.w_hmax,
            yaw_rate_max: c.yaw_rate_hmax,
            d0: c.approach_distance,
            speed: c.approach_speed,
        }
    }

    fn waypoint(&self, k: usize) -> Vector2<f64> {
        let w = self.spec.mission.waypoints[k];
        Vector2::new(w[0], w[1])
    }

    /// The NDI inner loop (eq. 3.24) and the allocation for a commanded ζ_c = [u w p q r].
    fn ndi_out(
        &mut self,
        q: &UnitQuat,
        v_air: &Vec3,
        omega: &Vec3,
        zeta_c: Vec5,
        tecs_fx: Option<f64>,
    ) -> [f64; 12] {
        let c = &self.spec.control;
        let (v_air, omega) = (*v_air, *omega);
        let mut out = [0.0; 12];
        let zeta = Vec5::new(v_air.x, v_air.z, omega.x, omega.y, omega.z);
        let (zd, zd_dot) = self.ndi.filter(&zeta_c, &zeta, self.dt);
        let fins_now = [self.act[8], self.act[9], self.act[10], self.act[11]];
        let h = ndi::drift(&self.model, q, &v_air, &omega, &fins_now);
        let mut mu = self.ndi.law(&zd, &zd_dot, &h, &zeta);
        self.ndi.integrate(&zd, &zeta, self.dt);
        if let Some(fx) = tecs_fx {
            // TECS owns the forward force (eq. 3.31): the net x force it asks for, less
            // what the uncontrolled forces already give.
            mu[0] = fx / self.model.m[(0, 0)] - h[0];
        }
        let sigma = fin_share(v_air.norm(), c.hover_speed, c.forward_speed);
        let mu_tau = Vec3::new(mu[2], mu[3], mu[4]);
        let mut fins = self
            .alloc
            .fins(&self.model, &fins_now, &v_air, &omega, &mu_tau, sigma);
        if c.fin_bandwidth > 0.0 {
            // Fin servo compensation: command past the allocated deflection so the 1 s
            // first-order servo reaches it with the time constant 1/λ.
            let lead = self.model.p.tau_fin * c.fin_bandwidth;
            let lim = self.model.p.fin_max;
            for (d, now) in fins.iter_mut().zip(&fins_now) {
                *d = (now + lead * (*d - now)).clamp(-lim, lim);
            }
        }
        let nu = if tecs_fx.is_some() {
            self.alloc.motors_locked(&mu)
        } else {
            self.alloc.motors(&mu)
        };
        let tilt_prev = [self.cmd[4], self.cmd[5], self.cmd[6], self.cmd[7]];
        let tilt_now = [self.act[4], self.act[5], self.act[6], self.act[7]];
        let (f, th) = self
            .alloc
            .motor_commands(&nu, &tilt_prev, &tilt_now, tecs_fx.is_some());
        out[..4].copy_from_slice(&f);
        out[4..8].copy_from_slice(&th);
        out[8..].copy_from_slice(&fins);
        self.signals.zeta_c = zeta_c.into();
        self.signals.zeta_d = zd.into();
        self.signals.mu = mu.into();
        self.signals.fin_share = sigma;
        out
    }

    /// One control tick; `leader` is the virtual leader when this node is pinned and heard it
    /// (used only as a relay).
    pub fn update(
        &mut self,
        st: &StateMsg,
        leader: Option<&skein_core::msg::LeaderMsg>,
    ) -> (CmdMsg, ShareMsg) {
        if let Some(l) = leader {
            self.last_leader = Some(*l);
        }
        let est;
        let st = match (&mut self.eskf, &st.sensors) {
            (Some(f), Some(o)) => {
                let mut sensed = f.step(o);
                sensed.air_vel = st.sensed.air_vel;
                est = StateMsg { sensed, ..*st };
                &est
            }
            _ => st,
        };
        // The model without a guest always builds (it did with it), so this cannot fail.
        let request = self
            .release_due(st.t)
            .unwrap_or(skein_core::msg::Request::None);
        let s = &st.sensed;
        let q = UnitQuat::new_normalize(Quat::new(s.quat[0], s.quat[1], s.quat[2], s.quat[3]));
        let omega = Vec3::from(s.omega);
        // Guidance flies the CG (over the gear), about which the airship yaws; the sensed
        // state is the nose (the body origin).
        let r_cg = self.model.p.r_cg;
        let pos = Vec3::from(s.pos) + q * r_cg;
        let vel_nose = Vec3::from(s.vel);
        let vel = vel_nose + q * omega.cross(&r_cg);
        let v_air = Vec3::from(s.air_vel);
        let start = *self.start.get_or_insert(pos);
        // Wind estimate: ground velocity minus air velocity, low-passed.
        let w_now = vel_nose - q * v_air;
        let a = 1.0 - (-self.dt / WIND_TAU).exp();
        let wind = match self.wind {
            Some(w) => w + (w_now - w) * a,
            None => w_now,
        };
        self.wind = Some(wind);
        let wind_b = q.inverse_transform_vector(&wind);
        let (roll, pitch, yaw) = q.euler_angles();
        let c = self.spec.control.clone();
        let m = &self.spec.mission;
        // Altitude reference: the leg's altitude, reached by a ramp at climb_max (take-off
        // climbs to the take-off altitude by its own guidance).
        let leg_alt = match self.mode {
            Mode::TakeOff => m.takeoff_altitude,
            _ => m.leg_altitude(self.leg),
        };
        let prev_ref = self.alt_ref.unwrap_or(m.takeoff_altitude);
        let step = c.climb_max * self.dt;
        let alt_ref = prev_ref + (leg_alt - prev_ref).clamp(-step, step);
        let alt_rate = (alt_ref - prev_ref) / self.dt;
        self.alt_ref = Some(alt_ref);
        let cruise_z = start.z - alt_ref;
        let n_wp = m.waypoints.len();

        let out;
        if self.autopilot.is_some() {
            let yaw_rate = (omega.y * roll.sin() + omega.z * roll.cos()) / pitch.cos();
            let nav = autopilot::Nav {
                t: st.t,
                pos,
                vel,
                airspeed: v_air.norm(),
                yaw,
                yaw_rate,
            };
            let ap = self.autopilot.as_mut().expect("checked");
            let d = ap.update(&nav, self.dt);
            self.ap_mode = Some(
                skein_core::scenario_autopilot::MODE_BASE.saturating_add(d.step.min(200) as u8),
            );
            self.leg = d.leg;
            self.signals.zeta_c = [d.airspeed, d.climb_rate, 0.0, 0.0, d.yaw_rate];
            out = match self.lqr.as_mut() {
                Some(l) => {
                    let x = lqr::LqrState {
                        uvw: v_air.into(),
                        phi: roll,
                        theta: pitch,
                        pqr: omega.into(),
                        airspeed: v_air.norm(),
                        climb_rate: vel.z,
                        yaw_rate,
                    };
                    let cmd = l.update(&self.model, &d, &x, self.dt);
                    self.signals.zeta_d = [d.airspeed, d.climb_rate, 0.0, 0.0, d.yaw_rate];
                    cmd
                }
                None => {
                    // The same demand through the NDI: u = V, zero roll, r = ψ̇, and the climb
                    // flown along the body axis (w = 0, pitch to the path angle, as the trims
                    // fly it; a level climb at 10 m/s saturates the motors' tilt and thrust).
                    let gamma = (-d.climb_rate / d.airspeed.max(1.0))
                        .clamp(-0.5, 0.5)
                        .asin();
                    let zeta_c = Vec5::new(
                        d.airspeed,
                        0.0,
                        -c.k_att * roll,
                        c.k_att * (gamma - pitch),
                        d.yaw_rate,
                    );
                    self.ndi_out(&q, &v_air, &omega, zeta_c, None)
                }
            };
        } else {
            // Guidance → commanded [u, w, r] and the pitch target.
            let mut pitch_c = 0.0;
            let mut tecs_fx = None;
            let hover_to = |me: &Self, target: Vec3| -> HoverCmd {
                guidance::hover(
                    &q.inverse_transform_vector(&(target - pos)),
                    &wind_b,
                    &me.limits(),
                )
            };
            let (u_c, w_c, r_c) = match self.mode {
                Mode::TakeOff => {
                    let target = Vec3::new(start.x, start.y, cruise_z);
                    let h = hover_to(self, target);
                    let horiz = Vector2::new(pos.x - start.x, pos.y - start.y).norm();
                    if !m.hold && (pos.z - cruise_z).abs() < 1.0 && horiz < m.acceptance_radius {
                        self.mode = Mode::Waypoints;
                    }
                    (h.u, h.w, h.yaw_rate)
                }
                Mode::Waypoints => {
                    let a = if self.leg == 0 {
                        Vector2::new(start.x, start.y)
                    } else {
                        self.waypoint(self.leg - 1)
                    };
                    let b = self.waypoint(self.leg);
                    let p = Vector2::new(pos.x, pos.y);
                    let v = Vector2::new(vel.x, vel.y);
                    let o = l1::track(&a, &b, &p, &v, yaw, c.l1, c.k_l);
                    self.signals.cross_track = o.d;
                    // Airspeed: the leg's, raised so the ground speed along the leg stays at least
                    // `min_ground_speed` whatever the wind: V_a = √((V_g − W_∥)² + W_⊥²).
                    let e = (b - a) / o.length;
                    let w2 = Vector2::new(wind.x, wind.y);
                    let (w_par, w_perp) = (w2.dot(&e), l1::cross(&w2, &e));
                    let need = ((c.min_ground_speed - w_par).powi(2) + w_perp * w_perp).sqrt();
                    let speed = m.waypoints[self.leg][2].max(need);
                    let last = self.leg + 1 == n_wp;
                    let switch = if last {
                        c.approach_distance
                    } else {
                        m.acceptance_radius
                    };
                    if o.along >= o.length - switch {
                        if last && m.loiter {
                            self.mode = Mode::Loiter;
                        } else if last {
                            self.mode = Mode::Landing;
                        } else {
                            self.leg += 1;
                        }
                    }
                    // Altitude: PD on the cruise altitude (Remark 3.2.8).
                    let zdot = (c.k_alt * (cruise_z - pos.z) - 0.5 * c.k_alt * vel.z)
                        .clamp(-c.climb_max, c.climb_max);
                    let w = zdot - wind_b.z;
                    // TECS with the tilt locked forward on the cruise legs; the landing approach
                    // (the last leg) slows to hover speeds, where only the free tilt controls.
                    if c.tecs && !last {
                        let vt = v_air.norm();
                        let alpha = v_air.z.atan2(v_air.x.max(0.1));
                        let beta = (v_air.y / vt.max(0.1)).clamp(-1.0, 1.0).asin();
                        // Airspeed reference: a ramp from the airspeed at the lock (ḣ-like
                        // feed-forward V̇_d), so the hover-to-cruise acceleration does not
                        // saturate the thrust while the fins are still weak.
                        let v0 = self.v_ref.unwrap_or(vt);
                        let dv = TECS_ACCEL * self.dt;
                        let v_ref = v0 + (speed - v0).clamp(-dv, dv);
                        let v_rate = (v_ref - v0) / self.dt;
                        self.v_ref = Some(v_ref);
                        let out = self.tecs.update(
                            -pos.z + start.z,
                            -vel.z,
                            vt,
                            alt_ref,
                            alt_rate,
                            v_ref,
                            v_rate,
                            alpha,
                            beta,
                            0.0,
                            0.0,
                        );
                        pitch_c = out.gamma;
                        tecs_fx = Some(out.fx);
                    }
                    (speed, w, o.yaw_rate.clamp(-c.yaw_rate_max, c.yaw_rate_max))
                }
                Mode::Loiter => {
                    let b = self.waypoint(n_wp - 1);
                    let h = hover_to(self, Vec3::new(b.x, b.y, cruise_z));
                    (h.u, h.w, h.yaw_rate)
                }
                Mode::Landing | Mode::Landed => {
                    let b = self.waypoint(n_wp - 1);
                    let horiz = Vector2::new(b.x - pos.x, b.y - pos.y).norm();
                    if horiz < m.descent_radius {
                        self.descending = true;
                    } else if horiz > 3.0 * m.descent_radius {
                        self.descending = false;
                    }
                    let z = if self.descending { start.z } else { cruise_z };
                    let mut h = hover_to(self, Vec3::new(b.x, b.y, z));
                    if self.descending {
                        h.w = h.w.max(MIN_SINK);
                    }
                    // After touch-down the loop keeps running with the sink command, so the motors
                    // hold the airship down and level (in wind the bare hull tips over: Munk's
                    // moment outgrows the pendulum's).
                    if self.descending && pos.z > start.z - TOUCHDOWN {
                        self.mode = Mode::Landed;
                    }
                    (h.u, h.w, h.yaw_rate)
                }
            };

            let zeta_c = Vec5::new(u_c, w_c, -c.k_att * roll, c.k_att * (pitch_c - pitch), r_c);
            out = self.ndi_out(&q, &v_air, &omega, zeta_c, tecs_fx);
        }
        self.signals.wind = wind.into();
        // Advance the actuator model one tick (exact first order, limits as the world's).
        let p = &self.model.p;
        for (k, (a, o)) in self.act.iter_mut().zip(&out).enumerate() {
            let (lim, tau) = match k {
                0..=3 => (p.thrust_max, p.tau_motor),
                4..=7 => (p.tilt_max, p.tau_motor),
                _ => (p.fin_max, p.tau_fin),
            };
            let g = 1.0 - (-self.dt / tau).exp();
            *a += (o.clamp(-lim, lim) - *a) * g;
        }
        self.cmd = out;
        // Its share is the CG, the point it flies and that neighbours can follow; as a relay,
        // its slot by its leader estimate, x0 + Δ_0i, dead-reckoned while the leader is
        // silent (the CG until it first heard the leader).
        let (sp, sv) = match (self.spec.mission.relay_leader, self.last_leader) {
            (true, Some(l)) => {
                let dt = st.t - l.t;
                let v = Vec3::from(l.vel);
                let off = self.offsets[(st.phase as usize).min(self.offsets.len() - 1)];
                (Vec3::from(l.pos) + v * dt + off, v)
            }
            _ => (pos, vel),
        };
        let share = ShareMsg::new(st.tick, self.index as u16, sp.into(), sv.into());
        let cmd = CmdMsg {
            version: WIRE_VERSION,
            tick: st.tick,
            agent: self.index as u16,
            act: Actuation::Airship(AirshipAct {
                act: out,
                mode: self.ap_mode.unwrap_or(self.mode as u8),
                leg: self.leg.min(255) as u8,
            }),
            share,
            // The shared report fields, airship meaning: acc_cmd = ζ_d's [u, w, r], d_hat =
            // the wind estimate (NED), e_x[0] = the L1 cross-track error.
            report: Report {
                acc_cmd: [
                    self.signals.zeta_d[0],
                    self.signals.zeta_d[1],
                    self.signals.zeta_d[4],
                ],
                d_hat: wind.into(),
                e_x: [self.signals.cross_track, 0.0, 0.0],
                e_v: [0.0; 3],
                e_r: [0.0; 3],
                est: match &self.eskf {
                    Some(_) => [
                        s.pos[0], s.pos[1], s.pos[2], vel_nose.x, vel_nose.y, vel_nose.z,
                    ],
                    None => [0.0; 6],
                },
                est_var: self.eskf.as_ref().map_or([0.0; 6], |f| f.pv_var()),
            },
            request,
            tag: 0,
        };
        (cmd, share)
    }
}
