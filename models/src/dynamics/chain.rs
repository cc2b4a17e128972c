//! Shared core of every cable model: a base (fixed point, point payload or rigid payload) with
//! any number of N-link cables hanging off it, each ending in a lumped mass (a multi-rotor, or
//! nothing for a bare cable with a forced end).
//!
//! Frames: world NED (gravity `+g e3`), payload body frame FRD, `R` body→world. Cable `c`
//! starts at the base point `x + R r_c` and link `j` (0-based from the base) has unit vector
//! `q_j` ∈ S², length `l`, a lumped mass `m_l` at its centre and angular velocity `ω_j ⊥ q_j`;
//! the cable's end mass (the multi-rotor, eq. 2.12) sits at `x + R r_c + Σ_j l q_j`.
//!
//! The mass terms are those of the dissertation (0-based `j`, `n` links per cable):
//!   M0_j  = l (m_l (n − j − ½) + m_Q)                                  eq. 2.1, 2.19
//!   M_jj  = l² (m_l (n − j − ¾) + m_Q),  M_ij = l² (m_l (n − max − ½) + m_Q)
//!   M00   = m_P + Σ_c (n m_l + m_Q)
//! and the continuous equations of motion take the matrix form `A u̇ = d` of eq. 2.4
//! (single vehicle eq. 2.19–2.20, point payload eq. 2.25–2.29, rigid payload eq. 2.31–2.36),
//! with `u = (ω_links…, v, Ω)`. `A` is symmetric positive definite and block-arrow shaped
//! (cables couple only through the base), so it is factored by a profile Cholesky with the base
//! ordered last: no fill-in, cost linear in the number of cables.
//!
//! Multi-rotor attitudes are decoupled (cables attach at the CG, eq. 2.21) and integrate on
//! their own.

use nalgebra::{DMatrix, DVector};
use skein_core::math::{e3, hat, Mat3, Vec3, GRAVITY};

/// What the cables hang from.
#[derive(Debug, Clone)]
pub enum Base {
    /// A fixed support at `origin` (world, m): the bare N-link cable of eq. 2.1–2.5.
    Fixed { origin: Vec3 },
    /// A point payload of `mass` kg (eq. 2.19, 2.25).
    Point { mass: f64 },
    /// A rigid payload of `mass` kg and body-frame `inertia` kg m² about its CG (eq. 2.31).
    Rigid { mass: f64, inertia: Mat3 },
}

/// One cable and what hangs at its far end.
#[derive(Debug, Clone)]
pub struct CableSpec {
    /// Attachment on the base, body frame, m (zero for a point payload).
    pub attach: Vec3,
    /// Number of links `n` (≥ 1).
    pub links: usize,
    /// Link length `l`, m.
    pub link_length: f64,
    /// Lumped mass per link `m_l`, kg.
    pub link_mass: f64,
    /// End mass `m_Q`, kg (0 for a bare cable end).
    pub end_mass: f64,
    /// End body inertia (multi-rotor `J_Q`, kg m²), when the end is a vehicle.
    pub end_inertia: Option<Mat3>,
    /// Viscous damping between adjacent links, N m s/rad: the torque −c (ω_j − ω_{j−1}) on
    /// link j, and its opposite on link j − 1 (a real cable's internal friction; 0 keeps the
    /// chain conservative, as the §2.2.3 studies need). The VI takes it explicitly, from the
    /// step's starting rates.
    pub joint_damping: f64,
}

/// Inputs held over a step, one per cable end.
#[derive(Debug, Clone, Copy, Default)]
pub struct EndInput {
    /// Force applied at the cable end, world frame, N (a forced end or an extra load).
    pub force: Vec3,
    /// Vehicle thrust, N, along `−R_Q e3`.
    pub thrust: f64,
    /// Vehicle torque, body frame, N m.
    pub torque: Vec3,
}

/// Flat state layout. Base slots are always present (unused ones stay constant):
/// `x 0..3, v 3..6, R 6..15 (column-major), Ω 15..18`, then per link `q, ω` (6 each),
/// then per cable end `R_Q (9), ω_Q (3)`.
pub const BASE_SLOTS: usize = 18;

/// What vehicle `c` would sense of its own state and of the load: the world publishes this to
/// the vehicle's agent (own state plus the cable direction and the payload attachment point
/// relative to the vehicle).
#[derive(Debug, Clone, Copy)]
pub struct VehicleSense {
    /// Vehicle position, world NED, m.
    pub position: Vec3,
    /// Vehicle velocity, world NED, m/s.
    pub velocity: Vec3,
    /// Vehicle attitude, body→world.
    pub attitude: Mat3,
    /// Body rate, body frame, rad/s.
    pub rate: Vec3,
    /// Unit direction from the vehicle along its last cable link (towards the load), world.
    pub cable_direction: Vec3,
    /// Payload attachment point relative to the vehicle, world, m.
    pub attachment_relative: Vec3,
}

/// Scratch for joint positions.
pub type JointBuf = Vec<Vec3>;

/// Diagnostics of one state.
#[derive(Debug, Clone, Copy, Default)]
pub struct Diagnostics {
    /// Total energy, J: kinetic + gravity + potential of the (constant) end forces.
    pub energy: f64,
    /// Total linear momentum, kg m/s.
    pub momentum: Vec3,
    /// max_j |‖q_j‖ − 1|.
    pub q_norm_err: f64,
    /// max_j |q_j · ω_j| / max(1, |ω_j|): the no-twist constraint.
    pub twist_err: f64,
    /// max ‖RᵀR − I‖_F over the payload and the vehicles.
    pub orth_err: f64,
}

/// The coupled system with its precomputed mass terms.
#[derive(Debug, Clone)]
pub struct CableSystem {
    pub base: Base,
    pub cables: Vec<CableSpec>,
    /// Gravitational acceleration, m/s².
    pub gravity: f64,
    pub(crate) link_off: Vec<usize>,
    pub(crate) n_links: usize,
    /// Base generalised-velocity size: 0, 3 or 6.
    pub(crate) nb: usize,
    pub(crate) dim: usize,
    /// Per cable: n m_l + m_Q.
    pub(crate) cable_mass: Vec<f64>,
    /// Per cable: M0_j.
    pub(crate) m0: Vec<Vec<f64>>,
    /// Per cable: M_ij, row-major n×n.
    pub(crate) mm: Vec<Vec<f64>>,
    pub(crate) m00: f64,
    /// Rotational block J_P + Σ_c mc r̂_cᵀ r̂_c (constant).
    pub(crate) a_rot: Mat3,
    pub(crate) j_p: Mat3,
    pub(crate) j_q_inv: Vec<Mat3>,
    /// First non-zero column of each row of `A` (profile Cholesky).
    pub(crate) env: Vec<usize>,
    /// The solve's row order: row r of every cable in turn, then the base rows (consecutive
    /// rows independent, so they overlap in the pipeline).
    pub(crate) order: Vec<usize>,
}

/// Reusable buffers for one model (allocated once, reused every step).
#[derive(Debug, Clone)]
pub struct Workspace {
    pub a: DMatrix<f64>,
    pub d: DVector<f64>,
    pub(crate) acc: Vec<Vec3>,
}

#[derive(Debug, thiserror::Error)]
pub enum ChainError {
    #[error("mass matrix not positive definite at row {0} (state left the manifold?)")]
    NotPositiveDefinite(usize),
    #[error("invalid model: {0}")]
    Invalid(String),
}

impl CableSystem {
    /// Builds the model and its constant mass terms.
    pub fn new(base: Base, cables: Vec<CableSpec>, gravity: f64) -> Result<Self, ChainError> {
        if cables.is_empty() {
            return Err(ChainError::Invalid("no cables".into()));
        }
        for (i, c) in cables.iter().enumerate() {
            if c.links == 0 || c.link_length <= 0.0 || c.link_mass <= 0.0 || c.end_mass < 0.0 {
                return Err(ChainError::Invalid(format!(
                    "cable {i}: need links ≥ 1, link length > 0, link mass > 0, end mass ≥ 0"
                )));
            }
        }
        let mut link_off = Vec::with_capacity(cables.len());
        let mut n_links = 0;
        for c in &cables {
            link_off.push(n_links);
            n_links += c.links;
        }
        let nb = match base {
            Base::Fixed { .. } => 0,
            Base::Point { .. } => 3,
            Base::Rigid { .. } => 6,
        };
        let dim = 3 * n_links + nb;
        let mut cable_mass = Vec::new();
        let mut m0 = Vec::new();
        let mut mm = Vec::new();
        for c in &cables {
            let (n, l, ml, mq) = (c.links, c.link_length, c.link_mass, c.end_mass);
            cable_mass.push(n as f64 * ml + mq);
            m0.push(
                (0..n)
                    .map(|j| l * (ml * (n as f64 - j as f64 - 0.5) + mq))
                    .collect(),
            );
            let mut m = vec![0.0; n * n];
            for i in 0..n {
                for j in 0..n {
                    let a = i.max(j) as f64;
                    let k = if i == j { 0.75 } else { 0.5 };
                    m[i * n + j] = l * l * (ml * (n as f64 - a - k) + mq);
                }
            }
            mm.push(m);
        }
        let (m_p, j_p) = match base {
            Base::Fixed { .. } => (0.0, Mat3::zeros()),
            Base::Point { mass } => (mass, Mat3::zeros()),
            Base::Rigid { mass, inertia } => (mass, inertia),
        };
        let m00 = m_p + cable_mass.iter().sum::<f64>();
        let mut a_rot = j_p;
        for (c, mc) in cables.iter().zip(&cable_mass) {
            let rh = hat(&c.attach);
            a_rot += rh.transpose() * rh * *mc;
        }
        let j_q_inv = cables
            .iter()
            .map(|c| {
                c.end_inertia
                    .and_then(|j| j.try_inverse())
                    .unwrap_or_else(Mat3::zeros)
            })
            .collect();
        let mut env = vec![0; dim];
        for (c, spec) in cables.iter().enumerate() {
            for r in 0..3 * spec.links {
                env[3 * link_off[c] + r] = 3 * link_off[c];
            }
        }
        let mut order = Vec::with_capacity(dim);
        let longest = cables.iter().map(|c| 3 * c.links).max().unwrap_or(0);
        for r in 0..longest {
            for (c, spec) in cables.iter().enumerate() {
                if r < 3 * spec.links {
                    order.push(3 * link_off[c] + r);
                }
            }
        }
        order.extend(3 * n_links..dim);
        Ok(Self {
            base,
            cables,
            gravity,
            link_off,
            n_links,
            nb,
            dim,
            cable_mass,
            m0,
            mm,
            m00,
            a_rot,
            j_p,
            j_q_inv,
            env,
            order,
        })
    }

    /// Default gravity.
    pub fn standard_gravity() -> f64 {
        GRAVITY
    }

    /// Generalised-velocity dimension (size of `A`).
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Total number of links.
    pub fn n_links(&self) -> usize {
        self.n_links
    }

    /// Flat state length.
    pub fn state_len(&self) -> usize {
        BASE_SLOTS + 6 * self.n_links + 12 * self.cables.len()
    }

    /// Total mass, kg.
    pub fn total_mass(&self) -> f64 {
        self.m00
    }

    /// Fresh workspace.
    pub fn workspace(&self) -> Workspace {
        Workspace {
            a: DMatrix::zeros(self.dim, self.dim),
            d: DVector::zeros(self.dim),
            acc: vec![Vec3::zeros(); self.n_links],
        }
    }

    // ---- state access ----

    pub fn link_q(&self, s: &DVector<f64>, g: usize) -> Vec3 {
        v3(s, BASE_SLOTS + 6 * g)
    }
    pub fn link_w(&self, s: &DVector<f64>, g: usize) -> Vec3 {
        v3(s, BASE_SLOTS + 6 * g + 3)
    }
    pub fn base_x(&self, s: &DVector<f64>) -> Vec3 {
        match self.base {
            Base::Fixed { origin } => origin,
            _ => v3(s, 0),
        }
    }
    pub fn base_v(&self, s: &DVector<f64>) -> Vec3 {
        match self.base {
            Base::Fixed { .. } => Vec3::zeros(),
            _ => v3(s, 3),
        }
    }
    pub fn base_r(&self, s: &DVector<f64>) -> Mat3 {
        m3(s, 6)
    }
    pub fn base_w(&self, s: &DVector<f64>) -> Vec3 {
        v3(s, 15)
    }
    pub(crate) fn quad_off(&self, c: usize) -> usize {
        BASE_SLOTS + 6 * self.n_links + 12 * c
    }
    pub fn quad_r(&self, s: &DVector<f64>, c: usize) -> Mat3 {
        m3(s, self.quad_off(c))
    }
    pub fn quad_w(&self, s: &DVector<f64>, c: usize) -> Vec3 {
        v3(s, self.quad_off(c) + 9)
    }

    /// A state with the base at `x` (at rest, R = I), every cable straight along `dirs[c]`
    /// and every vehicle level.
    pub fn straight_state(&self, x: Vec3, dirs: &[Vec3]) -> DVector<f64> {
        let mut s = DVector::zeros(self.state_len());
        put3(&mut s, 0, &x);
        put_m3(&mut s, 6, &Mat3::identity());
        for (c, spec) in self.cables.iter().enumerate() {
            let d = dirs[c].normalize();
            for j in 0..spec.links {
                put3(&mut s, BASE_SLOTS + 6 * (self.link_off[c] + j), &d);
            }
            put_m3(&mut s, self.quad_off(c), &Mat3::identity());
        }
        s
    }

    /// Set link `g`'s angular velocity (world frame; its component along the link is dropped:
    /// the links carry no twist).
    pub fn set_link_rate(&self, s: &mut DVector<f64>, g: usize, w: &Vec3) {
        let q = self.link_q(s, g);
        put3(s, BASE_SLOTS + 6 * g + 3, &(w - q * w.dot(&q)));
    }

    /// World force at cable `c`'s end.
    pub fn end_force(&self, s: &DVector<f64>, c: usize, u: &EndInput) -> Vec3 {
        let f = u.force;
        if u.thrust != 0.0 {
            f - self.quad_r(s, c) * e3() * u.thrust
        } else {
            f
        }
    }

    /// Calls `f(mass, position, velocity)` for every lumped mass (payload, link centres, ends).
    pub fn for_each_mass(&self, s: &DVector<f64>, mut f: impl FnMut(f64, Vec3, Vec3)) {
        let x = self.base_x(s);
        let v = self.base_v(s);
        let r = self.base_r(s);
        let w = self.base_w(s);
        match self.base {
            Base::Fixed { .. } => {}
            Base::Point { mass } | Base::Rigid { mass, .. } => f(mass, x, v),
        }
        for (c, spec) in self.cables.iter().enumerate() {
            let (mut p, mut pv) = self.attach_point(c, x, v, &r, &w);
            let l = spec.link_length;
            for j in 0..spec.links {
                let g = self.link_off[c] + j;
                let q = self.link_q(s, g);
                let qd = self.link_w(s, g).cross(&q);
                f(spec.link_mass, p + q * (0.5 * l), pv + qd * (0.5 * l));
                p += q * l;
                pv += qd * l;
            }
            if spec.end_mass > 0.0 {
                f(spec.end_mass, p, pv);
            }
        }
    }

    fn attach_point(&self, c: usize, x: Vec3, v: Vec3, r: &Mat3, w: &Vec3) -> (Vec3, Vec3) {
        match self.base {
            Base::Rigid { .. } => {
                let ra = self.cables[c].attach;
                (x + r * ra, v + r * w.cross(&ra))
            }
            _ => (x, v),
        }
    }

    /// Position of cable `c`'s end (the vehicle), world, m.
    pub fn end_position(&self, s: &DVector<f64>, c: usize) -> Vec3 {
        let (mut p, _) = self.attach_point(
            c,
            self.base_x(s),
            Vec3::zeros(),
            &self.base_r(s),
            &Vec3::zeros(),
        );
        let spec = &self.cables[c];
        for j in 0..spec.links {
            p += self.link_q(s, self.link_off[c] + j) * spec.link_length;
        }
        p
    }

    /// Joint positions of cable `c` from the base (n + 1 points), world, m.
    pub fn joints(&self, s: &DVector<f64>, c: usize, out: &mut Vec<Vec3>) {
        out.clear();
        let (mut p, _) = self.attach_point(
            c,
            self.base_x(s),
            Vec3::zeros(),
            &self.base_r(s),
            &Vec3::zeros(),
        );
        out.push(p);
        let spec = &self.cables[c];
        for j in 0..spec.links {
            p += self.link_q(s, self.link_off[c] + j) * spec.link_length;
            out.push(p);
        }
    }

    /// Global index of cable `c`'s last link (the one at its vehicle).
    /// The joint-damping torque on link `j` of cable `c` (⟂ its q), N m: the generalised force
    /// both integrators add to gravity's.
    pub fn damping_torque(&self, s: &DVector<f64>, c: usize, j: usize) -> Vec3 {
        let spec = &self.cables[c];
        let k = spec.joint_damping;
        if k == 0.0 {
            return Vec3::zeros();
        }
        let g = self.link_off[c] + j;
        let w = self.link_w(s, g);
        let mut t = Vec3::zeros();
        if j > 0 {
            t -= k * (w - self.link_w(s, g - 1));
        }
        if j + 1 < spec.links {
            t += k * (self.link_w(s, g + 1) - w);
        }
        let q = self.link_q(s, g);
        t - q * q.dot(&t)
    }

    /// Global index of cable `c`'s first link (at the base).
    pub fn first_link(&self, c: usize) -> usize {
        self.link_off[c]
    }

    pub fn last_link(&self, c: usize) -> usize {
        self.link_off[c] + self.cables[c].links - 1
    }

    /// The sensed view of vehicle `c` (see [`VehicleSense`]).
    pub fn vehicle_sense(&self, s: &DVector<f64>, c: usize) -> VehicleSense {
        let x = self.base_x(s);
        let v = self.base_v(s);
        let r = self.base_r(s);
        let w = self.base_w(s);
        let (mut p, mut pv) = self.attach_point(c, x, v, &r, &w);
        let attach = p;
        let spec = &self.cables[c];
        let mut last = Vec3::z();
        for j in 0..spec.links {
            let g = self.link_off[c] + j;
            let q = self.link_q(s, g);
            p += q * spec.link_length;
            pv += self.link_w(s, g).cross(&q) * spec.link_length;
            last = q;
        }
        VehicleSense {
            position: p,
            velocity: pv,
            attitude: self.quad_r(s, c),
            rate: self.quad_w(s, c),
            cable_direction: -last,
            attachment_relative: attach - p,
        }
    }

    /// Energy, momentum and constraint residuals. The end forces are treated as constant
    /// (their potential is `−f·x_end`), which holds for the open-loop vertical thrust.
    pub fn diagnostics(&self, s: &DVector<f64>, u: &[EndInput]) -> Diagnostics {
        let g = self.gravity;
        let mut ke = 0.0;
        let mut pe = 0.0;
        let mut mom = Vec3::zeros();
        self.for_each_mass(s, |m, x, v| {
            ke += 0.5 * m * v.norm_squared();
            pe -= m * g * x.z;
            mom += v * m;
        });
        if matches!(self.base, Base::Rigid { .. }) {
            let w = self.base_w(s);
            ke += 0.5 * w.dot(&(self.j_p * w));
        }
        let mut orth = orth_err(&self.base_r(s));
        for (c, spec) in self.cables.iter().enumerate() {
            if let Some(j) = spec.end_inertia {
                let w = self.quad_w(s, c);
                ke += 0.5 * w.dot(&(j * w));
                orth = orth.max(orth_err(&self.quad_r(s, c)));
            }
            pe -= self.end_force(s, c, &u[c]).dot(&self.end_position(s, c));
        }
        let mut qn = 0.0f64;
        let mut tw = 0.0f64;
        for gi in 0..self.n_links {
            let q = self.link_q(s, gi);
            let w = self.link_w(s, gi);
            qn = qn.max((q.norm() - 1.0).abs());
            tw = tw.max(q.dot(&w).abs() / w.norm().max(1.0));
        }
        Diagnostics {
            energy: ke + pe,
            momentum: mom,
            q_norm_err: qn,
            twist_err: tw,
            orth_err: orth,
        }
    }

    /// Assembles `A` (and `d` when `with_rhs`) of `A u̇ = d` at state `s` (eq. 2.4, 2.19–2.20,
    /// 2.25–2.29, 2.31–2.36).
    pub fn assemble(&self, s: &DVector<f64>, u: &[EndInput], ws: &mut Workspace, with_rhs: bool) {
        self.assemble_parts(s, u, ws, true, with_rhs);
    }

    /// `A` when `with_matrix`, `d` when `with_rhs`.
    fn assemble_parts(
        &self,
        s: &DVector<f64>,
        u: &[EndInput],
        ws: &mut Workspace,
        with_matrix: bool,
        with_rhs: bool,
    ) {
        let a = &mut ws.a;
        let d = &mut ws.d;
        d.as_mut_slice().fill(0.0);
        let ge3 = e3() * self.gravity;
        let r = self.base_r(s);
        let w = self.base_w(s);
        let rigid = matches!(self.base, Base::Rigid { .. });
        let tb = 3 * self.n_links; // base translational row

        // No fill of the whole matrix: every entry the factor overwrites is written below (the
        // links' diagonal blocks in full, the base block after zeroing it, since it is summed
        // into); the blocks between cables are never written by anyone and stay zero from
        // [`Self::workspace`]. The fill was a fifth of this function.
        if with_matrix {
            for c in tb..self.dim {
                a.as_mut_slice()[c * self.dim + tb..(c + 1) * self.dim].fill(0.0);
            }
        }
        let rb = tb + 3; // base rotational row
        for gi in 0..self.n_links {
            let q = self.link_q(s, gi);
            let om = self.link_w(s, gi);
            ws.acc[gi] = om.cross(&om.cross(&q));
        }
        let mut d_t = Vec3::zeros();
        let mut d_r = Vec3::zeros();
        for (c, spec) in self.cables.iter().enumerate() {
            let n = spec.links;
            let off = self.link_off[c];
            let l = spec.link_length;
            let mc = self.cable_mass[c];
            let m0 = &self.m0[c];
            let mm = &self.mm[c];
            let f_end = self.end_force(s, c, &u[c]);
            let ra = spec.attach;
            let rra = r * hat(&ra);
            let cent = if rigid {
                r * w.cross(&w.cross(&ra))
            } else {
                Vec3::zeros()
            };
            let mut sum_m0a = Vec3::zeros();
            for j in 0..n {
                let gj = off + j;
                let qj = self.link_q(s, gj);
                let qh = hat(&qj);
                let row = 3 * gj;
                if with_matrix {
                    // Diagonal block, regularised along q_j so that q_j · ω̇_j = 0 (eq. 2.4).
                    for rr in 0..3 {
                        for cc in 0..3 {
                            a[(row + rr, row + cc)] = if rr == cc { mm[j * n + j] } else { 0.0 };
                        }
                    }
                    for i in 0..j {
                        let gi = off + i;
                        let qi = self.link_q(s, gi);
                        // −M_ji q̂_j q̂_i = −M_ji (q_i q_jᵀ − (q_j·q_i) I)
                        let blk =
                            (qi * qj.transpose() - Mat3::identity() * qj.dot(&qi)) * -mm[j * n + i];
                        let col = 3 * gi;
                        for rr in 0..3 {
                            for cc in 0..3 {
                                a[(row + rr, col + cc)] = blk[(rr, cc)];
                                a[(col + cc, row + rr)] = blk[(rr, cc)];
                            }
                        }
                    }
                    if self.nb >= 3 {
                        let blk = qh * m0[j];
                        for rr in 0..3 {
                            for cc in 0..3 {
                                a[(row + rr, tb + cc)] = blk[(rr, cc)];
                                a[(tb + cc, row + rr)] = blk[(rr, cc)];
                            }
                        }
                    }
                    if rigid {
                        let blk = qh * rra * -m0[j];
                        for rr in 0..3 {
                            for cc in 0..3 {
                                a[(row + rr, rb + cc)] = blk[(rr, cc)];
                                a[(rb + cc, row + rr)] = blk[(rr, cc)];
                            }
                        }
                    }
                }
                if with_rhs {
                    let mut sum = Vec3::zeros();
                    for i in 0..n {
                        if i != j {
                            sum += ws.acc[off + i] * mm[j * n + i];
                        }
                    }
                    let rhs = qj.cross(&(ge3 * m0[j] + f_end * l - cent * m0[j] - sum))
                        + self.damping_torque(s, c, j);
                    d[row] = rhs.x;
                    d[row + 1] = rhs.y;
                    d[row + 2] = rhs.z;
                    sum_m0a += ws.acc[gj] * m0[j];
                }
            }
            if with_matrix && rigid {
                let blk = rra * -mc;
                for rr in 0..3 {
                    for cc in 0..3 {
                        a[(tb + rr, rb + cc)] += blk[(rr, cc)];
                        a[(rb + cc, tb + rr)] += blk[(rr, cc)];
                    }
                }
            }
            if with_rhs {
                let fc = ge3 * mc + f_end - cent * mc - sum_m0a;
                d_t += fc;
                if rigid {
                    d_r += ra.cross(&(r.transpose() * fc));
                }
            }
        }
        if self.nb >= 3 {
            if with_matrix {
                for k in 0..3 {
                    a[(tb + k, tb + k)] = self.m00;
                }
            }
            if with_rhs {
                d_t += ge3 * (self.m00 - self.cable_mass.iter().sum::<f64>());
                for k in 0..3 {
                    d[tb + k] = d_t[k];
                }
            }
        }
        if rigid {
            if with_matrix {
                for rr in 0..3 {
                    for cc in 0..3 {
                        a[(rb + rr, rb + cc)] = self.a_rot[(rr, cc)];
                    }
                }
            }
            if with_rhs {
                d_r -= w.cross(&(self.j_p * w));
                for k in 0..3 {
                    d[rb + k] = d_r[k];
                }
            }
        }
    }

    /// In-place profile Cholesky `A = L Lᵀ`, by 3×3 blocks (every link, the base's translation
    /// and its rotation are three rows). `A` is symmetric, so its column `i` in nalgebra's
    /// column-major storage is also its row `i`; row `i` of `L` overwrites it (entries
    /// `env[i]..=i`), and the diagonal holds `1/L_ii`. The blocks' products are unrolled
    /// fixed-size arithmetic, and the cables' blocks are computed side by side, cable after
    /// cable, so that their independent chains overlap in the pipeline. Only [`Self::solve`]
    /// reads the factor.
    pub fn factor(&self, a: &mut DMatrix<f64>) -> Result<(), ChainError> {
        let n = self.dim;
        let d = a.as_mut_slice();
        let longest = self.cables.iter().map(|c| c.links).max().unwrap_or(0);
        for r in 0..longest {
            for k in 0..=r {
                for (c, spec) in self.cables.iter().enumerate() {
                    if r >= spec.links {
                        continue;
                    }
                    let o = self.link_off[c];
                    block_entry(d, n, o + r, o + k, o)?;
                }
            }
        }
        // The base's blocks couple to every cable: their columns interleave the same way.
        let nl = self.n_links;
        for bi in nl..self.dim / 3 {
            for r in 0..longest {
                for (c, spec) in self.cables.iter().enumerate() {
                    if r < spec.links {
                        let o = self.link_off[c];
                        block_entry(d, n, bi, o + r, o)?;
                    }
                }
            }
            for kb in nl..=bi {
                block_entry(d, n, bi, kb, 0)?;
            }
        }
        Ok(())
    }

    /// Solves `L Lᵀ x = b` in place with the factor from [`Self::factor`].
    pub fn solve(&self, l: &DMatrix<f64>, b: &mut DVector<f64>) {
        let n = self.dim;
        let l = l.as_slice();
        let b = b.as_mut_slice();
        for &i in &self.order {
            let ei = self.env[i];
            let row = &l[i * n..i * n + n];
            let (lo, hi) = b.split_at_mut(i);
            hi[0] = (hi[0] - dot(&row[ei..i], &lo[ei..i])) * row[i];
        }
        for &i in self.order.iter().rev() {
            let ei = self.env[i];
            let row = &l[i * n..i * n + n];
            let (lo, hi) = b.split_at_mut(i);
            hi[0] *= row[i];
            let x = hi[0];
            for (bk, lk) in lo[ei..].iter_mut().zip(&row[ei..i]) {
                *bk -= lk * x;
            }
        }
    }

    /// In-place profile LU without pivoting (`A = L U`, unit `L` below the diagonal) for the
    /// non-symmetric Newton Jacobian, which shares `A`'s block-arrow pattern.
    pub fn lu_factor(&self, a: &mut DMatrix<f64>) -> Result<(), ChainError> {
        let n = self.dim;
        for k in 0..n {
            for j in k..n {
                if self.env[j] > k {
                    continue;
                }
                let mut sum = a[(k, j)];
                for p in self.env[k].max(self.env[j])..k {
                    sum -= a[(k, p)] * a[(p, j)];
                }
                a[(k, j)] = sum;
            }
            let piv = a[(k, k)];
            if piv.abs() < 1e-300 || !piv.is_finite() {
                return Err(ChainError::NotPositiveDefinite(k));
            }
            for i in k + 1..n {
                if self.env[i] > k {
                    continue;
                }
                let mut sum = a[(i, k)];
                for p in self.env[i].max(self.env[k])..k {
                    sum -= a[(i, p)] * a[(p, k)];
                }
                a[(i, k)] = sum / piv;
            }
        }
        Ok(())
    }

    /// Solves with the factor from [`Self::lu_factor`], in place.
    pub fn lu_solve(&self, lu: &DMatrix<f64>, b: &mut DVector<f64>) {
        let n = self.dim;
        for i in 0..n {
            let mut sum = b[i];
            for p in self.env[i]..i {
                sum -= lu[(i, p)] * b[p];
            }
            b[i] = sum;
        }
        for i in (0..n).rev() {
            let mut sum = b[i];
            for j in i + 1..n {
                if self.env[j] <= i {
                    sum -= lu[(i, j)] * b[j];
                }
            }
            b[i] = sum / lu[(i, i)];
        }
    }

    /// Continuous-time state derivative (for RK4). `out` must have `state_len()` entries.
    pub fn deriv(
        &self,
        s: &DVector<f64>,
        u: &[EndInput],
        ws: &mut Workspace,
        out: &mut DVector<f64>,
    ) -> Result<(), ChainError> {
        self.assemble(s, u, ws, true);
        self.factor(&mut ws.a)?;
        self.solve(&ws.a, &mut ws.d);
        self.write_deriv(s, u, &ws.d, out);
        Ok(())
    }

    /// [`Self::deriv`] with `A(q)` at `s` already factored in `l` ([`Self::factor`]): only the
    /// right-hand side is assembled.
    pub fn deriv_factored(
        &self,
        s: &DVector<f64>,
        u: &[EndInput],
        l: &DMatrix<f64>,
        ws: &mut Workspace,
        out: &mut DVector<f64>,
    ) {
        self.assemble_parts(s, u, ws, false, true);
        self.solve(l, &mut ws.d);
        self.write_deriv(s, u, &ws.d, out);
    }

    /// The state derivative from the accelerations `d` of `A u̇ = d`.
    fn write_deriv(
        &self,
        s: &DVector<f64>,
        u: &[EndInput],
        d: &DVector<f64>,
        out: &mut DVector<f64>,
    ) {
        out.as_mut_slice().fill(0.0);
        let tb = 3 * self.n_links;
        if self.nb >= 3 {
            put3(out, 0, &self.base_v(s));
            put3(out, 3, &v3(d, tb));
        }
        if self.nb == 6 {
            let r = self.base_r(s);
            put_m3(out, 6, &(r * hat(&self.base_w(s))));
            put3(out, 15, &v3(d, tb + 3));
        }
        for gi in 0..self.n_links {
            let q = self.link_q(s, gi);
            put3(out, BASE_SLOTS + 6 * gi, &self.link_w(s, gi).cross(&q));
            put3(out, BASE_SLOTS + 6 * gi + 3, &v3(d, 3 * gi));
        }
        for (c, spec) in self.cables.iter().enumerate() {
            if let Some(j) = spec.end_inertia {
                let o = self.quad_off(c);
                let rq = self.quad_r(s, c);
                let wq = self.quad_w(s, c);
                put_m3(out, o, &(rq * hat(&wq)));
                put3(
                    out,
                    o + 9,
                    &(self.j_q_inv[c] * (u[c].torque - wq.cross(&(j * wq)))),
                );
            }
        }
    }

    /// Magnitude of the force a link carries at its centre (global link order), N: the mean
    /// of its two joint forces' norms. On ball joints with the link mass at the centre it
    /// includes the transverse shear; [`Self::link_axial_tensions`] is the tension.
    pub fn link_tensions(
        &self,
        s: &DVector<f64>,
        u: &[EndInput],
        ws: &mut Workspace,
        sd: &mut DVector<f64>,
        out: &mut Vec<f64>,
    ) -> Result<(), ChainError> {
        self.link_forces(s, u, None, ws, sd, out, false)
    }

    /// Axial tension at every link centre (global link order), N: the joint forces' mean
    /// component along the link, positive when it pulls its ends together.
    pub fn link_axial_tensions(
        &self,
        s: &DVector<f64>,
        u: &[EndInput],
        ws: &mut Workspace,
        sd: &mut DVector<f64>,
        out: &mut Vec<f64>,
    ) -> Result<(), ChainError> {
        self.link_forces(s, u, None, ws, sd, out, true)
    }

    /// [`Self::link_axial_tensions`] with `A(q)` at `s` already factored in `l` (the VI's
    /// factor of the step it just took: half the cost).
    pub fn link_axial_tensions_factored(
        &self,
        s: &DVector<f64>,
        u: &[EndInput],
        l: &DMatrix<f64>,
        ws: &mut Workspace,
        sd: &mut DVector<f64>,
        out: &mut Vec<f64>,
    ) {
        // Infallible: only the factorisation can fail.
        let _ = self.link_forces(s, u, Some(l), ws, sd, out, true);
    }

    /// The link forces from the accelerations of the continuous model: walking each cable
    /// from its end mass back to the base, the force carried across a joint is what the part
    /// beyond it needs, `F_j = F_{j+1} + m (a − g e3)`.
    #[allow(clippy::too_many_arguments)]
    fn link_forces(
        &self,
        s: &DVector<f64>,
        u: &[EndInput],
        factored: Option<&DMatrix<f64>>,
        ws: &mut Workspace,
        sd: &mut DVector<f64>,
        out: &mut Vec<f64>,
        axial: bool,
    ) -> Result<(), ChainError> {
        match factored {
            Some(l) => self.deriv_factored(s, u, l, ws, sd),
            None => self.deriv(s, u, ws, sd)?,
        }
        out.clear();
        out.resize(self.n_links, 0.0);
        let ge3 = e3() * self.gravity;
        let r = self.base_r(s);
        let w = self.base_w(s);
        let a_base = if self.nb >= 3 {
            v3(sd, 3)
        } else {
            Vec3::zeros()
        };
        let alpha = if self.nb == 6 {
            v3(sd, 15)
        } else {
            Vec3::zeros()
        };
        for (c, spec) in self.cables.iter().enumerate() {
            let l = spec.link_length;
            let ra = spec.attach;
            let mut acc = a_base;
            if self.nb == 6 {
                acc += r * (alpha.cross(&ra) + w.cross(&w.cross(&ra)));
            }
            // Forward pass: joint accelerations; store link-centre accelerations in ws.acc.
            for j in 0..spec.links {
                let g = self.link_off[c] + j;
                let q = self.link_q(s, g);
                let om = self.link_w(s, g);
                let qdd = v3(sd, BASE_SLOTS + 6 * g + 3).cross(&q) + om.cross(&om.cross(&q));
                ws.acc[g] = acc + qdd * (0.5 * l);
                acc += qdd * l;
            }
            let f_end = self.end_force(s, c, &u[c]);
            let mut f = (acc - ge3) * spec.end_mass - f_end;
            for j in (0..spec.links).rev() {
                let g = self.link_off[c] + j;
                let f_lo = f + (ws.acc[g] - ge3) * spec.link_mass;
                out[g] = if axial {
                    // q points from the base's end of the link to the vehicle's: the force on
                    // the part beyond pulls it back along −q.
                    -0.5 * (f + f_lo).dot(&self.link_q(s, g))
                } else {
                    0.5 * (f.norm() + f_lo.norm())
                };
                f = f_lo;
            }
        }
        Ok(())
    }

    /// Generalised momentum `p = A u` at the state (continuous Legendre transform, eq. 2.22–2.23).
    pub fn momentum_of(&self, s: &DVector<f64>, ws: &mut Workspace, p: &mut DVector<f64>) {
        let dummy = vec![EndInput::default(); self.cables.len()];
        self.assemble(s, &dummy, ws, false);
        let uvec = self.velocity_vector(s);
        ws.a.mul_to(&uvec, p);
    }

    /// The generalised velocity `u = (ω…, v, Ω)` read from the state.
    pub fn velocity_vector(&self, s: &DVector<f64>) -> DVector<f64> {
        let mut u = DVector::zeros(self.dim);
        for gi in 0..self.n_links {
            put3(&mut u, 3 * gi, &self.link_w(s, gi));
        }
        let tb = 3 * self.n_links;
        if self.nb >= 3 {
            put3(&mut u, tb, &self.base_v(s));
        }
        if self.nb == 6 {
            put3(&mut u, tb + 3, &self.base_w(s));
        }
        u
    }
}

/// The 3×3 block (row block `bi`, column block `kb`) of the row-stored factor.
#[inline(always)]
fn load_block(d: &[f64], n: usize, bi: usize, kb: usize) -> Mat3 {
    let (r0, c0) = (3 * bi, 3 * kb);
    let at = |r: usize, c: usize| d[(r0 + r) * n + c0 + c];
    Mat3::new(
        at(0, 0),
        at(0, 1),
        at(0, 2),
        at(1, 0),
        at(1, 1),
        at(1, 2),
        at(2, 0),
        at(2, 1),
        at(2, 2),
    )
}

#[inline(always)]
fn store_block(d: &mut [f64], n: usize, bi: usize, kb: usize, m: &Mat3) {
    let (r0, c0) = (3 * bi, 3 * kb);
    for r in 0..3 {
        for c in 0..3 {
            d[(r0 + r) * n + c0 + c] = m[(r, c)];
        }
    }
}

/// Block `L_{bi,kb}` of the factor, from the blocks left of it from block column `kb0` on
/// (`kb == bi`: the diagonal block, its own 3×3 Cholesky with `1/L_ii` on its diagonal).
#[inline(always)]
fn block_entry(
    d: &mut [f64],
    n: usize,
    bi: usize,
    kb: usize,
    kb0: usize,
) -> Result<(), ChainError> {
    let mut s = load_block(d, n, bi, kb);
    for jb in kb0..kb {
        s -= load_block(d, n, bi, jb) * load_block(d, n, kb, jb).transpose();
    }
    if kb < bi {
        // X L_kkᵀ = S, row by row (forward substitution with L_kk's inverse diagonal).
        let l = load_block(d, n, kb, kb);
        let mut x = Mat3::zeros();
        for r in 0..3 {
            let x0 = s[(r, 0)] * l[(0, 0)];
            let x1 = (s[(r, 1)] - l[(1, 0)] * x0) * l[(1, 1)];
            let x2 = (s[(r, 2)] - l[(2, 0)] * x0 - l[(2, 1)] * x1) * l[(2, 2)];
            x[(r, 0)] = x0;
            x[(r, 1)] = x1;
            x[(r, 2)] = x2;
        }
        store_block(d, n, bi, kb, &x);
    } else {
        let bad = |k: usize| ChainError::NotPositiveDefinite(3 * bi + k);
        let p0 = s[(0, 0)];
        if p0 <= 0.0 || !p0.is_finite() {
            return Err(bad(0));
        }
        let i00 = 1.0 / p0.sqrt();
        let l10 = s[(1, 0)] * i00;
        let l20 = s[(2, 0)] * i00;
        let p1 = s[(1, 1)] - l10 * l10;
        if p1 <= 0.0 || !p1.is_finite() {
            return Err(bad(1));
        }
        let i11 = 1.0 / p1.sqrt();
        let l21 = (s[(2, 1)] - l20 * l10) * i11;
        let p2 = s[(2, 2)] - l20 * l20 - l21 * l21;
        if p2 <= 0.0 || !p2.is_finite() {
            return Err(bad(2));
        }
        let i22 = 1.0 / p2.sqrt();
        let r0 = 3 * bi;
        d[r0 * n + r0] = i00;
        d[(r0 + 1) * n + r0] = l10;
        d[(r0 + 1) * n + r0 + 1] = i11;
        d[(r0 + 2) * n + r0] = l20;
        d[(r0 + 2) * n + r0 + 1] = l21;
        d[(r0 + 2) * n + r0 + 2] = i22;
    }
    Ok(())
}

/// Inner product with four partial sums (one sum's dependent chain bounds a short dot).
#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        acc[0] += x[0] * y[0];
        acc[1] += x[1] * y[1];
        acc[2] += x[2] * y[2];
        acc[3] += x[3] * y[3];
    }
    let mut s = (acc[0] + acc[2]) + (acc[1] + acc[3]);
    for (x, y) in ra.iter().zip(rb) {
        s += x * y;
    }
    s
}

fn orth_err(r: &Mat3) -> f64 {
    (r.transpose() * r - Mat3::identity()).norm()
}

#[inline]
pub(crate) fn v3(s: &DVector<f64>, o: usize) -> Vec3 {
    Vec3::new(s[o], s[o + 1], s[o + 2])
}

#[inline]
pub(crate) fn put3(s: &mut DVector<f64>, o: usize, v: &Vec3) {
    s[o] = v.x;
    s[o + 1] = v.y;
    s[o + 2] = v.z;
}

#[inline]
pub(crate) fn m3(s: &DVector<f64>, o: usize) -> Mat3 {
    Mat3::from_column_slice(&s.as_slice()[o..o + 9])
}

#[inline]
pub(crate) fn put_m3(s: &mut DVector<f64>, o: usize, m: &Mat3) {
    s.as_mut_slice()[o..o + 9].copy_from_slice(m.as_slice());
}
