//! The bare N-link flexible cable (dissertation §2.1.1, eq. 2.1–2.5): `n` identical inelastic
//! links on (S²)ⁿ with lumped masses at their centres, supported at one end, the other end
//! forced (eq. 2.2–2.4) or fixed (eq. 2.5, the multiplier λ being the end tension).
//!
//! The dynamics are those of [`CableSystem`] with a fixed base; this module adds the
//! constructor, the static shape between two fixed points (the steady state of eq. 2.5 that
//! Fig. 2.6 compares with the catenary) and the constrained (fixed-end) accelerations.

use nalgebra::DVector;
use skein_core::math::{e3, hat, Mat3, Vec3};

use super::catenary::Catenary;
use super::chain::{Base, CableSpec, CableSystem, ChainError, EndInput, Workspace};

/// An `n`-link cable of total `length` m and `mass` kg hanging from `origin`.
pub fn nlink(
    origin: Vec3,
    n: usize,
    length: f64,
    mass: f64,
    gravity: f64,
) -> Result<CableSystem, ChainError> {
    CableSystem::new(
        Base::Fixed { origin },
        vec![CableSpec {
            attach: Vec3::zeros(),
            links: n,
            link_length: length / n as f64,
            link_mass: mass / n as f64,
            end_mass: 0.0,
            end_inertia: None,
            joint_damping: 0.0,
        }],
        gravity,
    )
}

/// Static equilibrium of the N-link cable between two fixed points.
#[derive(Debug, Clone)]
pub struct StaticShape {
    /// Link unit vectors.
    pub q: Vec<Vec3>,
    /// Joint positions (n + 1), world.
    pub joints: Vec<Vec3>,
    /// Force the cable exerts on the support at the start, world, N.
    pub start_force: Vec3,
    /// Force the end support exerts on the cable (= λ of eq. 2.5), world, N.
    pub end_force: Vec3,
    /// Tension at each link centre, N.
    pub link_tension: Vec<f64>,
}

impl StaticShape {
    /// The N-link model's state (`sys` from [`nlink`] starting at `a`) at rest in this shape.
    pub fn state(&self, sys: &CableSystem, a: Vec3) -> DVector<f64> {
        let mut s = sys.straight_state(a, &[Vec3::z()]);
        for (g, q) in self.q.iter().enumerate() {
            let o = super::chain::BASE_SLOTS + 6 * g;
            s[o] = q.x;
            s[o + 1] = q.y;
            s[o + 2] = q.z;
        }
        s
    }

    /// Largest acceleration of the dynamic model (eq. 2.4) at rest in state `s` of this shape,
    /// with the far end forced by the support: zero for a true equilibrium.
    pub fn equilibrium_residual(
        &self,
        sys: &CableSystem,
        s: &DVector<f64>,
        ws: &mut Workspace,
    ) -> Result<f64, ChainError> {
        let mut ds = DVector::zeros(sys.state_len());
        let u = [EndInput {
            force: self.end_force,
            ..EndInput::default()
        }];
        sys.deriv(s, &u, ws, &mut ds)?;
        Ok(ds.amax())
    }
}

#[derive(Debug, thiserror::Error)]
pub enum StaticError {
    #[error("static shape solve did not converge (residual {0:.3e} m)")]
    NoConvergence(f64),
    #[error("cable length cannot span the end points")]
    TooShort,
}

/// Equilibrium of `n` links of length `length/n` and weight `mass g / n` between `a` and `b`.
/// Each link is a two-force-plus-weight bar, so it lies along the tension at its centre,
/// `T_j = T0 − (j + ½) m g e3`; Newton on the three components of `T0` closes
/// `Σ l q_j = b − a` (analytic Jacobian `Σ l (I − q qᵀ)/|T_j|`).
pub fn static_between(
    a: Vec3,
    b: Vec3,
    n: usize,
    length: f64,
    mass: f64,
    gravity: f64,
) -> Result<StaticShape, StaticError> {
    if (b - a).norm() >= length {
        return Err(StaticError::TooShort);
    }
    let l = length / n as f64;
    let wl = mass / n as f64 * gravity;
    let mut t0 = match Catenary::between(a, b, length, mass * gravity / length) {
        Ok(c) => c.end1_force(),
        Err(_) => -e3() * (mass * gravity) + (b - a) * 0.1,
    };
    let target = b - a;
    let mut res = f64::INFINITY;
    for _ in 0..100 {
        let mut sum = Vec3::zeros();
        let mut jac = Mat3::zeros();
        for j in 0..n {
            let t = t0 - e3() * ((j as f64 + 0.5) * wl);
            let tn = t.norm();
            let q = t / tn;
            sum += q * l;
            jac += (Mat3::identity() - q * q.transpose()) * (l / tn);
        }
        let r = sum - target;
        res = r.norm();
        if res < 1e-13 * length {
            let mut q = Vec::with_capacity(n);
            let mut joints = vec![a];
            let mut tens = Vec::with_capacity(n);
            let mut p = a;
            for j in 0..n {
                let t = t0 - e3() * ((j as f64 + 0.5) * wl);
                tens.push(t.norm());
                q.push(t.normalize());
                p += t.normalize() * l;
                joints.push(p);
            }
            return Ok(StaticShape {
                q,
                joints,
                start_force: t0,
                end_force: t0 - e3() * (n as f64 * wl),
                link_tension: tens,
            });
        }
        let Some(step) = jac.lu().solve(&r) else {
            break;
        };
        // Damped update keeps T0 from crossing zero tension.
        let mut alpha = 1.0;
        while alpha > 1e-4 && (t0 - step * alpha).norm() < 1e-12 {
            alpha *= 0.5;
        }
        t0 -= step * alpha;
    }
    Err(StaticError::NoConvergence(res))
}

/// Accelerations of the cable with its end held fixed (eq. 2.5): solves
/// `A ω̇ = d + B λ` with `Σ l q̈_j = −2ζω_c ġ − ω_c² g` (Baumgarte-stabilised), and returns λ,
/// the force the end support exerts on the cable. `ws.d` holds ω̇ on return.
pub fn fixed_end_accel(
    sys: &CableSystem,
    s: &DVector<f64>,
    x_end: Vec3,
    baumgarte: (f64, f64),
    ws: &mut Workspace,
) -> Result<Vec3, ChainError> {
    let n = sys.n_links();
    let l = sys.cables[0].link_length;
    let u0 = [EndInput::default()];
    sys.assemble(s, &u0, ws, true);
    sys.factor(&mut ws.a)?;
    // Column k of B: link rows get l q̂_j e_k.
    let mut cols: [DVector<f64>; 3] = std::array::from_fn(|_| DVector::zeros(sys.dim()));
    for (k, col) in cols.iter_mut().enumerate() {
        let ek = Vec3::ith(k, 1.0);
        for j in 0..n {
            let v = sys.link_q(s, j).cross(&ek) * l;
            col[3 * j] = v.x;
            col[3 * j + 1] = v.y;
            col[3 * j + 2] = v.z;
        }
        sys.solve(&ws.a, col);
    }
    sys.solve(&ws.a, &mut ws.d);
    // Constraint acceleration: Σ l (ω̇_j × q_j + ω_j × (ω_j × q_j)).
    let mut c0 = Vec3::zeros();
    let mut cm = Mat3::zeros();
    let mut gpos = -x_end + sys.base_x(s);
    let mut gvel = Vec3::zeros();
    for j in 0..n {
        let q = sys.link_q(s, j);
        let w = sys.link_w(s, j);
        let qh = hat(&q);
        let wd0 = Vec3::new(ws.d[3 * j], ws.d[3 * j + 1], ws.d[3 * j + 2]);
        c0 += (wd0.cross(&q) + w.cross(&w.cross(&q))) * l;
        for (k, col) in cols.iter().enumerate() {
            let wk = Vec3::new(col[3 * j], col[3 * j + 1], col[3 * j + 2]);
            let v = -(qh * wk) * l;
            cm.set_column(k, &(cm.column(k) + v));
        }
        gpos += q * l;
        gvel += w.cross(&q) * l;
    }
    let (zeta, wc) = baumgarte;
    let target = -(gvel * (2.0 * zeta * wc)) - gpos * (wc * wc);
    let lam = cm
        .lu()
        .solve(&(target - c0))
        .ok_or(ChainError::NotPositiveDefinite(0))?;
    for (j, dj) in ws.d.iter_mut().enumerate().take(3 * n) {
        *dj += cols[0][j] * lam.x + cols[1][j] * lam.y + cols[2][j] * lam.z;
    }
    Ok(lam)
}
