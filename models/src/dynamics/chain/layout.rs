//! The flat state of a [`CableSystem`] and its accessors: base, link and vehicle slots, the
//! joint and end positions walked from the base, and what a vehicle senses of them.

use nalgebra::DVector;
use skein_core::math::{Mat3, Vec3};

use super::{Base, CableSystem, VehicleSense};

/// Flat state layout. Base slots are always present (unused ones stay constant):
/// `x 0..3, v 3..6, R 6..15 (column-major), Ω 15..18`, then per link `q, ω` (6 each),
/// then per cable end `R_Q (9), ω_Q (3)`.
pub const BASE_SLOTS: usize = 18;

impl CableSystem {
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

    /// Global index of cable `c`'s first link (at the base).
    pub fn first_link(&self, c: usize) -> usize {
        self.link_off[c]
    }

    /// Global index of cable `c`'s last link (the one at its vehicle).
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
