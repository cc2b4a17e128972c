//! Suspended-payload control, one carrier's share of it (dissertation §3.1.2, eq. 3.14–3.17,
//! and §4.1.2, eq. 4.1–4.4). Each carrier runs the whole chain on what it senses itself:
//!
//! 1. the payload wrench law (eq. 3.14; §4.1.2.1): `f_Pd`, `τ_Pd` from the desired trajectory;
//! 2. the min-norm tension distribution over the carriers still flying (eq. 4.1), with the
//!    rank check of Remark 4.1.2 (a rigid payload needs three non-collinear attachments);
//! 3. the cable end condition: the catenary's far end for the desired tension μ_r (Method 1,
//!    §4.1.2.3), or a straight link along μ_r (Methods 2 and 3) → the carrier's place x_Qd;
//! 4. the virtual rigid link from the attachment point to the carrier, its direction and rate
//!    from critically damped filters (§4.1.2.4, eq. 3.15);
//! 5. cable attitude control (eq. 3.16–3.17, 4.2–4.3);
//! 6. the carrier's desired thrust vector (eq. 4.4), which the SE(3) attitude loop flies.
//!
//! With one carrier and a point payload the chain is §3.1.2's (a_r = 0, no moment).
//!
//! Sign convention: q is the unit vector from the attachment point to the carrier, as the text
//! defines it. Eq. 4.2–4.3 are printed for q pointing from the carrier down to the payload
//! (Ref. [13]); with q up the odd terms change sign: the restoring force is
//! `+M_Q L q̂ (K_q e_q + K_ω e_ω)` (as eq. 3.16 prints it) and the centripetal one
//! `−(m_Q + m_L/2) L |ω|² q` (the carrier swings about the attachment, so it needs an
//! acceleration toward it).
//!
//! The model is the carrier's own (its `[flight_vehicle]` mass, the team's cable and payload
//! as the scenario gives them), never the world's.

use nalgebra::{Matrix6, Vector6};
use skein_core::math::{e3, hat, vee, Mat3, Vec3};
use skein_core::scenario_payload::{PayloadControlSpec, PayloadMethod, PayloadRef};
use skein_models::dynamics::catenary::Catenary;

use crate::estimation::virtual_link::CriticalFilter3;

/// ΛΛᵀ's Cholesky factor (eq. 4.1); None when Λ is rank-deficient.
type Gram = Option<nalgebra::Cholesky<f64, nalgebra::U6>>;

/// What the carrier knows of the system it is part of.
#[derive(Debug, Clone)]
pub struct CarrierModel {
    /// Its own mass m_Q, kg.
    pub m_q: f64,
    /// One cable's mass m_L, kg, and length L, m.
    pub m_l: f64,
    pub length: f64,
    /// Payload mass m_P, kg, and body inertia J_P (None: a point payload).
    pub m_p: f64,
    pub j_p: Option<Mat3>,
    /// Every carrier's attachment point ρ_r in the payload body frame, m (zero for a point).
    pub attach: Vec<Vec3>,
    pub g: f64,
}

/// The payload as a carrier senses it.
#[derive(Debug, Clone, Copy)]
pub struct PayloadState {
    pub x: Vec3,
    pub v: Vec3,
    /// Body → world.
    pub r: Mat3,
    /// Body rate, body frame.
    pub w: Vec3,
}

/// One tick's internal signals (for the report and the recording).
#[derive(Debug, Clone, Copy, Default)]
pub struct PayloadSignals {
    /// Desired force and moment on the payload (world; body), N, N m.
    pub f_p: Vec3,
    pub tau_p: Vec3,
    /// This carrier's desired tension at the payload, world, N.
    pub mu: Vec3,
    /// Its desired place and velocity, and its errors from them.
    pub x_qd: Vec3,
    pub v_qd: Vec3,
    pub e_x: Vec3,
    pub e_v: Vec3,
    /// The virtual link's direction (attachment → carrier), its desired one and its rate.
    pub q: Vec3,
    pub q_d: Vec3,
    pub w_vir: Vec3,
    /// The desired thrust vector f_Qd of eq. 4.4, world, N.
    pub f_d: Vec3,
    /// The distribution had full rank (false: the moment was dropped).
    pub full_rank: bool,
}

/// The chain for carrier `me`.
pub struct PayloadLaw {
    pub model: CarrierModel,
    pub me: usize,
    spec: PayloadControlSpec,
    /// The virtual link, filtered for its direction and rate (§4.1.2.4).
    q_f: CriticalFilter3,
    /// The payload's sensed velocity, filtered for its acceleration.
    v_f: CriticalFilter3,
    /// ΛΛᵀ's factor for the roster it was built for (eq. 4.1).
    gram: Option<(Vec<bool>, Gram)>,
    /// J_P⁻¹ of the carrier's payload model.
    j_p_inv: Mat3,
    dt: f64,
}

impl PayloadLaw {
    pub fn new(model: CarrierModel, me: usize, spec: &PayloadControlSpec, dt: f64) -> Self {
        let w = spec.filter_omega;
        let j_p_inv = model
            .j_p
            .and_then(|j| j.try_inverse())
            .unwrap_or_else(Mat3::zeros);
        Self {
            gram: None,
            j_p_inv,
            model,
            me,
            spec: spec.clone(),
            q_f: CriticalFilter3::new(w),
            v_f: CriticalFilter3::new(spec.accel_filter_omega),
            dt,
        }
    }

    /// Eq. 3.14 and §4.1.2.1: the force (world) and moment (body) the payload needs.
    pub fn payload_wrench(&self, p: &PayloadState, d: &PayloadRef) -> (Vec3, Vec3) {
        let s = &self.spec;
        let (m, g) = (self.model.m_p, self.model.g);
        let e_x = p.x - d.x;
        let e_v = p.v - d.v;
        let f = -Vec3::from(s.k_x_p).component_mul(&e_x) - Vec3::from(s.k_v_p).component_mul(&e_v)
            + m * (d.a - g * e3());
        let Some(j) = self.model.j_p else {
            return (f, Vec3::zeros());
        };
        // Heading only: R_d = R_z(ψ), ω_d = ψ̇ e3 in the desired body frame.
        let r_d = *nalgebra::Rotation3::from_axis_angle(&Vec3::z_axis(), d.yaw).matrix();
        let w_d = Vec3::new(0.0, 0.0, d.yaw_rate);
        let dw_d = Vec3::new(0.0, 0.0, d.yaw_acc);
        let rt_rd = p.r.transpose() * r_d;
        let e_r = 0.5 * vee(&(r_d.transpose() * p.r - p.r.transpose() * r_d));
        let e_w = p.w - rt_rd * w_d;
        // The standard geometric law (Lee et al.); §4.1.2.1 prints the feed-forward's sign
        // and its ω_P the other way round.
        let tau = -Vec3::from(s.k_r_p).component_mul(&e_r)
            - Vec3::from(s.k_w_p).component_mul(&e_w)
            + p.w.cross(&(j * p.w))
            - j * (hat(&p.w) * rt_rd * w_d - rt_rd * dw_d);
        (f, tau)
    }

    /// Cholesky of ΛΛᵀ = [[m I, Σ ρ̂ᵀ], [Σ ρ̂, Σ ρ̂ ρ̂ᵀ]] over the carriers in `alive`, or None
    /// when Λ is rank-deficient (Remark 4.1.2: a relative floor on the smallest eigenvalue
    /// also tells near-collinear attachments).
    fn factor_gram(&self, alive: &[bool]) -> Gram {
        let m = alive.iter().filter(|a| **a).count() as f64;
        let mut s1 = Mat3::zeros();
        let mut s2 = Mat3::zeros();
        for (rho, _) in self.model.attach.iter().zip(alive).filter(|(_, a)| **a) {
            let h = hat(rho);
            s1 += h;
            s2 += h * h.transpose();
        }
        let mut ll = Matrix6::zeros();
        ll.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(Mat3::identity() * m));
        ll.fixed_view_mut::<3, 3>(0, 3).copy_from(&s1.transpose());
        ll.fixed_view_mut::<3, 3>(3, 0).copy_from(&s1);
        ll.fixed_view_mut::<3, 3>(3, 3).copy_from(&s2);
        let eig = ll.symmetric_eigenvalues();
        if eig.min() <= 1e-9 * eig.max() {
            return None;
        }
        ll.cholesky()
    }

    /// Eq. 4.1: the min-norm tensions (world) for `f` (world) and `tau` (body) over the
    /// carriers in `alive`; this carrier's share and whether Λ had full rank. A point payload
    /// (or a rank-deficient Λ) shares the force alone, equally.
    pub fn distribute(
        &mut self,
        p: &PayloadState,
        f: &Vec3,
        tau: &Vec3,
        alive: &[bool],
    ) -> (Vec3, bool) {
        let m = alive.iter().filter(|a| **a).count().max(1) as f64;
        let equal = f / m;
        if self.model.j_p.is_none() {
            return (equal, true);
        }
        // ΛΛᵀ depends only on which carriers fly (ρ is fixed in the body frame): factor it
        // when the roster changes, not every tick.
        if self
            .gram
            .as_ref()
            .is_none_or(|(who, _)| who.as_slice() != alive)
        {
            self.gram = Some((alive.to_vec(), self.factor_gram(alive)));
        }
        let Some((_, Some(ch))) = &self.gram else {
            return (equal, false);
        };
        let mut b = Vector6::zeros();
        b.fixed_rows_mut::<3>(0).copy_from(&(p.r.transpose() * f));
        b.fixed_rows_mut::<3>(3).copy_from(tau);
        let lam = ch.solve(&b);
        let rho = &self.model.attach[self.me];
        // Carrier r's block of Λᵀ is [I, ρ̂_rᵀ].
        let mu_body = lam.fixed_rows::<3>(0) + hat(rho).transpose() * lam.fixed_rows::<3>(3);
        (p.r * mu_body, true)
    }

    /// §4.1.2.3: where the carrier belongs, relative to its attachment point, for tension μ.
    pub fn end_offset(&self, mu: &Vec3) -> Vec3 {
        let l = self.model.length;
        match self.spec.method {
            PayloadMethod::Catenary => {
                Catenary::far_end_offset(*mu, l, self.model.m_l * self.model.g / l)
            }
            PayloadMethod::RigidLink | PayloadMethod::ForceOnly => {
                if mu.norm() > 0.0 {
                    mu.normalize() * l
                } else {
                    -e3() * l
                }
            }
        }
    }

    /// The rate of the offset for a tension changing at `dmu`: its Jacobian times `dmu`, in
    /// closed form for the straight link and the catenary.
    pub fn end_offset_rate(&self, mu: &Vec3, dmu: &Vec3) -> Vec3 {
        let n = mu.norm();
        if n == 0.0 {
            return Vec3::zeros();
        }
        match self.spec.method {
            PayloadMethod::Catenary => {
                let (l, w0) = (
                    self.model.length,
                    self.model.m_l * self.model.g / self.model.length,
                );
                Catenary::far_end_offset_rate(*mu, *dmu, l, w0)
            }
            _ => {
                let u = mu / n;
                self.model.length * (dmu - u * u.dot(dmu)) / n
            }
        }
    }

    /// One tick: the carrier's desired thrust vector f_Qd (world, N; the thrust the rotors
    /// must produce is −f_Qd·R e3) from its own position and velocity, the payload and the
    /// desired trajectory, with `alive` the carriers still flying.
    pub fn update(
        &mut self,
        x_q: &Vec3,
        v_q: &Vec3,
        p: &PayloadState,
        d: &PayloadRef,
        alive: &[bool],
    ) -> PayloadSignals {
        let (f_p, tau_p) = self.payload_wrench(p, d);
        let (mu, full_rank) = self.distribute(p, &f_p, &tau_p, alive);
        let md = &self.model;
        let (g, l) = (md.g, md.length);
        let mq_tot = md.m_q + md.m_l;
        let rho = md.attach[self.me];
        let x_att = p.x + p.r * rho;
        let offset = self.end_offset(&mu);
        let x_qd = x_att + offset;
        // The tension's rate, from the payload's acceleration (its sensed velocity through a
        // fast filter): the offset's rate enters v_Qd and carries most of the damping of the
        // payload's motion, so it must not lag (a 0.1 s lag lets the swing grow).
        let s = &self.spec;
        let e_v_p = p.v - d.v;
        let (_, a_p) = self.v_f.update(&p.v, self.dt);
        let df_p = -Vec3::from(s.k_x_p).component_mul(&e_v_p)
            - Vec3::from(s.k_v_p).component_mul(&(a_p - d.a))
            + md.m_p * d.j;
        let n_alive = alive.iter().filter(|a| **a).count().max(1) as f64;
        let d_off = self.end_offset_rate(&mu, &(df_p / n_alive));
        let v_qd = p.v + p.r * p.w.cross(&rho) + d_off;
        // The virtual link (measured, filtered: §4.1.2.4) and its desired direction and rate.
        let rel = x_q - x_att;
        let q_meas = if rel.norm() > 1e-6 {
            rel.normalize()
        } else {
            -e3()
        };
        let (qf, dqf) = self.q_f.update(&q_meas, self.dt);
        let (q, dq) = unit_and_rate(&qf, &dqf);
        let (q_d, dq_d) = unit_and_rate(&offset, &d_off);
        let w_vir = q.cross(&dq);
        let w_d = q_d.cross(&dq_d);
        // Acceleration of the attachment point from the payload's rotation (§4.1.2.5).
        let a_r = match md.j_p {
            Some(j) => {
                let wh = hat(&p.w);
                p.r * (wh * wh * rho + hat(&rho) * self.j_p_inv * (wh * (j * p.w)))
            }
            None => Vec3::zeros(),
        };
        let qh = hat(&q);
        let e_q = q_d.cross(&q);
        let e_w = w_vir + qh * qh * w_d;
        // Eq. 3.16 / 4.2 (q toward the carrier; see the header) and eq. 3.17 / 4.3.
        let f_perp =
            mq_tot * l * qh * (s.k_q * e_q + s.k_w * e_w) + mq_tot * (a_r - q * q.dot(&a_r));
        let f_par =
            -(md.m_q + 0.5 * md.m_l) * l * w_vir.norm_squared() * q + mq_tot * q * q.dot(&a_r);
        let t_d = mu - md.m_l * g * e3();
        let e_x = x_q - x_qd;
        let e_v = v_q - v_qd;
        let f_d = match s.method {
            PayloadMethod::ForceOnly => t_d + f_perp + f_par - md.m_q * g * e3(),
            _ => t_d + f_perp + f_par - s.k_x_q * e_x - s.k_v_q * e_v + md.m_q * (d.a - g * e3()),
        };
        PayloadSignals {
            f_p,
            tau_p,
            mu,
            x_qd,
            v_qd,
            e_x,
            e_v,
            q,
            q_d,
            w_vir,
            f_d,
            full_rank,
        }
    }
}

/// The unit vector along a filtered `y` and its rate, from the filter's derivative `dy`.
fn unit_and_rate(y: &Vec3, dy: &Vec3) -> (Vec3, Vec3) {
    let n = y.norm().max(1e-9);
    let q = y / n;
    (q, (dy - q * q.dot(dy)) / n)
}

#[cfg(test)]
mod tests {
    use super::*;
    use skein_core::math::GRAVITY;
    use skein_core::scenario_payload::{HeadingLaw, PayloadTrajectory};

    fn spec(method: PayloadMethod) -> PayloadControlSpec {
        PayloadControlSpec {
            method,
            trajectory: PayloadTrajectory {
                center: [0.0; 3],
                radius: [0.0; 3],
                omega: [0.0; 3],
                heading: HeadingLaw::Fixed,
            },
            catch_up: 0.0,
            k_x_q: 5.0,
            k_v_q: 4.0,
            k_q: 0.1,
            k_w: 0.05,
            k_x_p: [6.0, 6.0, 10.0],
            k_v_p: [5.0; 3],
            k_r_p: [0.2, 0.2, 0.4],
            k_w_p: [0.2, 0.2, 0.4],
            filter_omega: 20.0,
            accel_filter_omega: 200.0,
            yaw_deg: 0.0,
            lost_after: 0.05,
            recovery_band: 0.1,
        }
    }

    /// The Table 4.1 team: four carriers at the corners of a 1 m plate.
    fn plate(me: usize, method: PayloadMethod) -> PayloadLaw {
        let attach = [(0.5, 0.5), (-0.5, 0.5), (-0.5, -0.5), (0.5, -0.5)]
            .iter()
            .map(|&(x, y)| Vec3::new(x, y, 0.0))
            .collect();
        let model = CarrierModel {
            m_q: 1.2,
            m_l: 0.2,
            length: 2.0,
            m_p: 1.0,
            j_p: Some(Mat3::from_diagonal(&Vec3::new(8.35e-2, 8.35e-2, 16.67e-2))),
            attach,
            g: GRAVITY,
        };
        PayloadLaw::new(model, me, &spec(method), 1e-3)
    }

    fn at_rest(r: Mat3) -> PayloadState {
        PayloadState {
            x: Vec3::zeros(),
            v: Vec3::zeros(),
            r,
            w: Vec3::zeros(),
        }
    }

    /// The four min-norm tensions realise the commanded wrench exactly (eq. 4.1), for any
    /// payload attitude, and with one carrier lost the other three still do (rank 6).
    #[test]
    fn tensions_realise_the_wrench_with_four_and_with_three() {
        let r = *nalgebra::Rotation3::from_euler_angles(0.1, -0.2, 0.7).matrix();
        let p = at_rest(r);
        let f = Vec3::new(1.0, -2.0, -10.0);
        let tau = Vec3::new(0.3, -0.1, 0.2);
        for alive in [[true; 4], [true, false, true, true]] {
            let mut fs = Vec3::zeros();
            let mut ts = Vec3::zeros();
            for me in (0..4).filter(|&k| alive[k]) {
                let mut law = plate(me, PayloadMethod::Catenary);
                let (mu, ok) = law.distribute(&p, &f, &tau, &alive);
                assert!(ok);
                fs += mu;
                ts += law.model.attach[me].cross(&(r.transpose() * mu));
            }
            assert!((fs - f).norm() < 1e-12, "force {fs} vs {f}");
            assert!((ts - tau).norm() < 1e-12, "moment {ts} vs {tau}");
        }
        // Two carriers left (collinear attachments): Λ is rank-deficient.
        let mut law = plate(0, PayloadMethod::Catenary);
        let (_, ok) = law.distribute(&p, &f, &tau, &[true, false, true, false]);
        assert!(!ok);
    }

    /// At the hanging equilibrium every carrier holds its share of the weight: the desired
    /// thrust is (m_Q + m_L + m_P/4) g up, the cables vertical, and no cable-attitude force.
    #[test]
    fn hover_equilibrium_thrust_is_the_weight_share() {
        for method in [
            PayloadMethod::Catenary,
            PayloadMethod::RigidLink,
            PayloadMethod::ForceOnly,
        ] {
            let mut law = plate(2, method);
            let p = at_rest(Mat3::identity());
            let x_q = p.x + law.model.attach[2] - 2.0 * e3();
            let d = PayloadRef::default();
            let mut s = PayloadSignals::default();
            for _ in 0..50 {
                s = law.update(&x_q, &Vec3::zeros(), &p, &d, &[true; 4]);
            }
            let w = (1.2 + 0.2 + 0.25) * GRAVITY;
            assert!((s.f_d + w * e3()).norm() < 1e-9, "{method:?}: {}", s.f_d);
            assert!((s.x_qd - x_q).norm() < 1e-12);
            assert!((s.q - (-e3())).norm() < 1e-12);
        }
    }

    /// The restoring force turns the virtual link toward its desired direction, and the
    /// damping force opposes the link's swing.
    #[test]
    fn cable_attitude_force_restores_and_damps() {
        let mut law = plate(0, PayloadMethod::Catenary);
        let p = at_rest(Mat3::identity());
        let att = law.model.attach[0];
        // The carrier 0.2 m East of its place above the corner: the link leans East.
        let x_q = att - 2.0 * e3() + Vec3::new(0.0, 0.2, 0.0);
        let mut s = PayloadSignals::default();
        for _ in 0..200 {
            s = law.update(&x_q, &Vec3::zeros(), &p, &PayloadRef::default(), &[true; 4]);
        }
        assert!(s.f_d.y < 0.0, "pushed back West: {}", s.f_d);
    }

    /// §3.1.2 on an ideal plant: a point carrier whose force follows f_Qd through a first-order
    /// lag (its attitude loop), a massless rigid 1 m link and a 0.3 kg point payload, flying the
    /// ∞ of §3.1.2.1. Worst payload error after the 5 s catch-up, m.
    fn ideal_pendulum_worst(k_x_p: f64, k_v_p: f64, lag: f64) -> f64 {
        let (mq, mp, l, g) = (1.2, 0.3, 1.0, GRAVITY);
        let mut sp = spec(PayloadMethod::RigidLink);
        sp.k_x_p = [k_x_p; 3];
        sp.k_v_p = [k_v_p; 3];
        sp.k_x_q = 5.0;
        sp.k_v_q = 8.0;
        sp.k_q = 1.0;
        sp.k_w = 0.5;
        sp.accel_filter_omega = 200.0;
        let tr = PayloadTrajectory {
            center: [0.0; 3],
            radius: [1.0, -2.0, 0.0],
            omega: [0.2 * std::f64::consts::PI, 0.1 * std::f64::consts::PI, 0.0],
            heading: HeadingLaw::Fixed,
        };
        let model = CarrierModel {
            m_q: mq,
            m_l: 1e-9,
            length: l,
            m_p: mp,
            j_p: None,
            attach: vec![Vec3::zeros()],
            g,
        };
        let dt = 1e-3;
        let mut law = PayloadLaw::new(model, 0, &sp, dt);
        // State: payload x, v; link q (payload → carrier), its rate dq.
        let (mut x, mut v) = (Vec3::zeros(), Vec3::zeros());
        let (mut q, mut dq) = (-e3(), Vec3::zeros());
        let mut worst: f64 = 0.0;
        let mut fl = -(mq + mp) * g * e3();
        for k in 0..20_000 {
            let t = k as f64 * dt;
            let d = tr.sample(t);
            let p = PayloadState {
                x,
                v,
                r: Mat3::identity(),
                w: Vec3::zeros(),
            };
            let s = law.update(&(x + l * q), &(v + l * dq), &p, &d, &[true]);
            // Carrier: mq (ẍ + l q̈) = f + mq g e3 − T q; payload: mp ẍ = mp g e3 + T q, with
            // q̈ = −|q̇|² q + α (α ⟂ q): eliminate T and α along q.
            fl += dt / lag * (s.f_d - fl);
            let f = fl;
            let ge = g * e3();
            // Perpendicular: mq l α = (f + mq ge)⊥ − mq ẍ⊥ and ẍ⊥ = ge⊥ (T acts along q).
            let perp = |u: Vec3| u - q * q.dot(&u);
            let alpha = (perp(f + mq * ge) - mq * perp(ge)) / (mq * l);
            // Along q: T from both equations.
            let tt = (q.dot(&(f + mq * ge)) - mq * q.dot(&ge) + mq * l * dq.norm_squared()) * mp
                / (mq + mp);
            let a = ge + tt * q / mp;
            let ddq = alpha - dq.norm_squared() * q;
            v += dt * a;
            x += dt * v;
            dq += dt * ddq;
            q = (q + dt * dq).normalize();
            dq -= q * q.dot(&dq);
            if t > 5.0 {
                worst = worst.max((x - d.x).norm());
            }
            if !worst.is_finite() || worst > 1e3 {
                return f64::INFINITY;
            }
        }
        worst
    }

    /// The printed gains (K_xP 9, K_vP 1) track with a 10 ms actuator lag and diverge with
    /// 50 ms, about the SE(3) loop's; the shipped ones (3, 2) track with 50 ms and survive 100.
    #[test]
    fn payload_gains_against_actuator_lag() {
        let printed_fast = ideal_pendulum_worst(9.0, 1.0, 0.01);
        let printed_slow = ideal_pendulum_worst(9.0, 1.0, 0.05);
        let shipped = ideal_pendulum_worst(3.0, 2.0, 0.05);
        let shipped_slower = ideal_pendulum_worst(3.0, 2.0, 0.1);
        eprintln!("worst error: printed {printed_fast} m (10 ms), {printed_slow} m (50 ms); shipped {shipped} m (50 ms), {shipped_slower} m (100 ms)");
        assert!(printed_fast < 0.15);
        assert!(printed_slow > 1.0);
        assert!(shipped < 0.05);
        assert!(shipped_slower < 0.3);
    }
}
