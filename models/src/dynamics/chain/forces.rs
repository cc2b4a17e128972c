//! What drives a [`CableSystem`]: the force at each cable end, the joints' damping torque,
//! the continuous state derivative for RK4, and the forces the links carry.

use nalgebra::{DMatrix, DVector};
use skein_core::math::{e3, hat, Vec3};

use super::layout::{put3, put_m3, v3};
use super::{CableSystem, ChainError, EndInput, Workspace, BASE_SLOTS};

impl CableSystem {
    /// World force at cable `c`'s end.
    pub fn end_force(&self, s: &DVector<f64>, c: usize, u: &EndInput) -> Vec3 {
        let f = u.force;
        if u.thrust != 0.0 {
            f - self.quad_r(s, c) * e3() * u.thrust
        } else {
            f
        }
    }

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
}
