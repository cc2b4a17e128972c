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
//!
//! The files follow the model's parts: `layout.rs` the flat state and its accessors, `mass.rs`
//! the mass matrix `A` (assembled with its right-hand side) and its profile factorisations,
//! `forces.rs` the end forces, joint damping, the state derivative and the link tensions.

use nalgebra::{DMatrix, DVector};
use skein_core::math::{hat, Mat3, Vec3, GRAVITY};

mod forces;
mod layout;
mod mass;

pub use layout::BASE_SLOTS;
pub(crate) use layout::{m3, put3, put_m3, v3};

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
}

fn orth_err(r: &Mat3) -> f64 {
    (r.transpose() * r - Mat3::identity()).norm()
}
