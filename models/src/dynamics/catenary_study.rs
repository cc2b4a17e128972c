//! The catenary study of dissertation §2.1.1.1 (Fig. 2.6): the N-link cable's static
//! equilibrium between two fixed supports (each link along the tension at its centre) against
//! the closed-form catenary (eq. 2.6–2.7) at equal arc length, the end tensions against
//! T = w0 a cosh((x − x0)/a), and how both errors shrink as N grows. It also checks that the
//! static shape is an equilibrium of the dynamic model (eq. 2.4).
//!
//! The study computes; `skein run` on an analysis file writes, records and plots what it finds.

use skein_core::math::Vec3;

use super::cable::{self, StaticError, StaticShape};
use super::catenary::{Catenary, CatenaryError};
use super::chain::ChainError;

/// What the N-link side of a comparison can fail on.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    #[error(transparent)]
    Static(#[from] StaticError),
    #[error(transparent)]
    Chain(#[from] ChainError),
}

/// One cable between two fixed supports.
#[derive(Debug, Clone, Copy)]
pub struct StudyCase {
    /// First support, world NED, m.
    pub start: Vec3,
    /// Second support, world NED, m.
    pub end: Vec3,
    /// Cable length, m.
    pub length: f64,
    /// Cable mass, kg.
    pub mass: f64,
    /// Gravitational acceleration, m/s².
    pub gravity: f64,
}

/// One joint of an N-link shape beside the catenary's point at the same arc length.
#[derive(Debug, Clone, Copy)]
pub struct JointComparison {
    /// Arc length from the start, m.
    pub arc: f64,
    /// The joint, world, m.
    pub nlink: Vec3,
    /// The catenary's point at `arc`, world, m.
    pub catenary: Vec3,
    /// Tension at the joint in the N-link model, N: the support force at the two ends, the
    /// mean of the adjacent links' centre tensions in between.
    pub tension_nlink: f64,
    /// The catenary's tension at `arc`, N.
    pub tension_catenary: f64,
}

/// The N-link shape for one N against the catenary.
#[derive(Debug, Clone)]
pub struct LinkComparison {
    /// Number of links N.
    pub links: usize,
    /// The N-link static equilibrium.
    pub shape: StaticShape,
    /// Every joint, from the start (N + 1).
    pub joints: Vec<JointComparison>,
    /// Largest joint distance from the catenary at equal arc length, m.
    pub shape_err: f64,
    /// Relative error of the start support's tension.
    pub tension_err_start: f64,
    /// Relative error of the end support's tension.
    pub tension_err_end: f64,
    /// Largest acceleration of the dynamic model at rest in the shape, the far end forced by
    /// the support (zero for a true equilibrium).
    pub equilibrium_residual: f64,
}

impl LinkComparison {
    /// The worse of the two end tensions' relative errors.
    pub fn tension_err(&self) -> f64 {
        self.tension_err_start.max(self.tension_err_end)
    }
}

impl StudyCase {
    /// Weight per unit length w0, N/m.
    pub fn w0(&self) -> f64 {
        self.mass * self.gravity / self.length
    }

    /// The closed-form catenary between the supports (eq. 2.6–2.7).
    pub fn catenary(&self) -> Result<Catenary, CatenaryError> {
        Catenary::between(self.start, self.end, self.length, self.w0())
    }

    /// The `n`-link equilibrium against `cat` (this case's [`Self::catenary`]).
    pub fn compare(&self, cat: &Catenary, n: usize) -> Result<LinkComparison, StudyError> {
        let (a, b) = (self.start, self.end);
        let (t1, t2) = cat.end_tensions();
        let sh = cable::static_between(a, b, n, self.length, self.mass, self.gravity)?;
        // The shape is an equilibrium of the dynamic model (eq. 2.4 with the far end forced by
        // the support): report the residual acceleration.
        let sys = cable::nlink(a, n, self.length, self.mass, self.gravity)?;
        let s = sh.state(&sys, a);
        let equilibrium_residual = sh.equilibrium_residual(&sys, &s, &mut sys.workspace())?;
        let l = self.length / n as f64;
        let mut shape_err: f64 = 0.0;
        let mut joints = Vec::with_capacity(n + 1);
        for (j, p) in sh.joints.iter().enumerate() {
            let arc = l * j as f64;
            let c = cat.point_at_arc(arc);
            shape_err = shape_err.max((p - c).norm());
            let tension_nlink = if j == 0 {
                sh.start_force.norm()
            } else if j == n {
                sh.end_force.norm()
            } else {
                0.5 * (sh.link_tension[j - 1] + sh.link_tension[j])
            };
            joints.push(JointComparison {
                arc,
                nlink: *p,
                catenary: c,
                tension_nlink,
                tension_catenary: cat.tension_at_arc(arc),
            });
        }
        let tension_err_start = (sh.start_force.norm() - t1).abs() / t1;
        let tension_err_end = (sh.end_force.norm() - t2).abs() / t2;
        Ok(LinkComparison {
            links: n,
            shape: sh,
            joints,
            shape_err,
            tension_err_start,
            tension_err_end,
            equilibrium_residual,
        })
    }
}

/// The study's verdict over every case, fed one comparison at a time in each case's order of N.
#[derive(Debug, Clone, Copy)]
pub struct Convergence {
    /// Smallest ratio of one N's shape error to the next N's (how fast it shrinks).
    pub shape_ratio_min: f64,
    /// Smallest ratio of one N's end-tension error to the next N's.
    pub tension_ratio_min: f64,
    /// Worst shape error relative to the length, at each case's last (largest) N.
    pub shape_err_rel_at_max_n: f64,
    /// Worst end-tension error at each case's last N.
    pub tension_err_at_max_n: f64,
    /// Largest equilibrium residual of any shape, m/s² or rad/s².
    pub equilibrium_residual: f64,
    prev: Option<(f64, f64)>,
}

impl Default for Convergence {
    fn default() -> Self {
        Self {
            shape_ratio_min: f64::INFINITY,
            tension_ratio_min: f64::INFINITY,
            shape_err_rel_at_max_n: 0.0,
            tension_err_at_max_n: 0.0,
            equilibrium_residual: 0.0,
            prev: None,
        }
    }
}

impl Convergence {
    /// A new case: its first N has no predecessor to shrink from.
    pub fn start_case(&mut self) {
        self.prev = None;
    }

    /// The next comparison of the current case (of cable `length`); `last` for its largest N.
    pub fn add(&mut self, c: &LinkComparison, length: f64, last: bool) {
        self.equilibrium_residual = self.equilibrium_residual.max(c.equilibrium_residual);
        let (shape, tens) = (c.shape_err, c.tension_err());
        if let Some((ps, pt)) = self.prev {
            self.shape_ratio_min = self.shape_ratio_min.min(ps / shape);
            self.tension_ratio_min = self.tension_ratio_min.min(pt / tens);
        }
        self.prev = Some((shape, tens));
        if last {
            self.shape_err_rel_at_max_n = self.shape_err_rel_at_max_n.max(shape / length);
            self.tension_err_at_max_n = self.tension_err_at_max_n.max(tens);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn level() -> StudyCase {
        StudyCase {
            start: Vec3::zeros(),
            end: Vec3::new(1.5, 0.0, 0.0),
            length: 2.0,
            mass: 0.2,
            gravity: 9.81,
        }
    }

    #[test]
    fn nlink_shape_approaches_the_closed_form_as_n_grows() {
        let case = level();
        let cat = case.catenary().unwrap();
        let mut conv = Convergence::default();
        let ns = [10, 20, 40];
        let mut errs = Vec::new();
        for (k, &n) in ns.iter().enumerate() {
            let c = case.compare(&cat, n).unwrap();
            assert_eq!(c.joints.len(), n + 1);
            // The ends are the supports, for both curves.
            assert!((c.joints[0].nlink - case.start).norm() < 1e-12);
            assert!((c.joints[n].nlink - case.end).norm() < 1e-9);
            assert!((c.joints[n].arc - case.length).abs() < 1e-12);
            assert!(c.equilibrium_residual < 1e-8, "{}", c.equilibrium_residual);
            conv.add(&c, case.length, k + 1 == ns.len());
            errs.push((c.shape_err, c.tension_err()));
        }
        // O(1/N²): doubling N cuts both errors by about four.
        for w in errs.windows(2) {
            assert!(w[0].0 / w[1].0 > 3.0, "{errs:?}");
            assert!(w[0].1 / w[1].1 > 3.0, "{errs:?}");
        }
        assert!(conv.shape_ratio_min > 3.0 && conv.tension_ratio_min > 3.0);
        assert_eq!(conv.shape_err_rel_at_max_n, errs[2].0 / case.length);
        assert!(conv.shape_err_rel_at_max_n < 1e-3);
        assert!(conv.tension_err_at_max_n < 2e-3);
    }

    #[test]
    fn end_tensions_are_the_closed_forms() {
        let case = level();
        let cat = case.catenary().unwrap();
        let c = case.compare(&cat, 40).unwrap();
        let (t1, t2) = cat.end_tensions();
        // Level supports: both ends carry T = w0 a cosh(span / 2a), and the catenary's own
        // tension at the ends is that.
        let closed = case.w0() * cat.a * (0.75 / cat.a).cosh();
        assert!((t1 - closed).abs() < 1e-9 * closed, "{t1} vs {closed}");
        assert!((t2 - closed).abs() < 1e-9 * closed);
        assert!((c.joints[0].tension_catenary - t1).abs() < 1e-9 * t1);
        assert!((c.joints[40].tension_catenary - t2).abs() < 1e-9 * t2);
        assert!(c.tension_err_start < 1e-3 && c.tension_err_end < 1e-3);
        assert_eq!(c.tension_err(), c.tension_err_start.max(c.tension_err_end));
    }

    #[test]
    fn a_cable_too_short_for_its_supports_fails() {
        let case = StudyCase {
            length: 1.0,
            ..level()
        };
        assert!(case.catenary().is_err());
        let cat = level().catenary().unwrap();
        assert!(matches!(
            case.compare(&cat, 10),
            Err(StudyError::Static(StaticError::TooShort))
        ));
    }
}
