//! The trim study of §3.2.1.3: the sweeps over airspeed, yaw rate and climb rate (Fig. 3.11,
//! 3.14, 3.17), and at each trim point the open-loop eigenvalues of the longitudinal and
//! lateral linearisations with the closed-loop ones of an LQR design (Fig. 3.12–3.13,
//! 3.15–3.16, 3.18–3.19).
//!
//! The closed loop is the flight software's choice (its weights and actuator lags), so it comes
//! in as the two solved CAREs; `skein inspect airship --trim` prints, writes and plots.

use nalgebra::{Complex, DMatrix, SMatrix};

use super::linearize::linearize;
use super::model::Airship;
use super::trim::{TrimDemand, TrimPoint};
use crate::linear::care::Care;

/// One sweep of a scheduling variable, the others held.
#[derive(Debug, Clone)]
pub struct TrimSweep {
    /// Short name (file names, CSV).
    pub name: &'static str,
    /// Axis label, with the unit of `x`.
    pub label: &'static str,
    /// The scheduling variable's values, in the label's unit.
    pub x: Vec<f64>,
    /// The flight condition at each `x`.
    pub demands: Vec<TrimDemand>,
}

/// `n` evenly spaced values from `a` to `b`.
fn lin(a: f64, b: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|k| a + (b - a) * k as f64 / (n - 1) as f64)
        .collect()
}

/// The dissertation's three sweeps: airspeed 3–15 m/s in level flight, yaw rate ±10 deg/s and
/// climb rate ±3 m/s at 10 m/s.
pub fn standard_sweeps() -> Vec<TrimSweep> {
    let v = lin(3.0, 15.0, 25);
    let r = lin(-10.0, 10.0, 21);
    let c = lin(-3.0, 3.0, 25);
    vec![
        TrimSweep {
            name: "airspeed",
            label: "airspeed [m/s]",
            demands: v.iter().map(|&v| TrimDemand::level(v)).collect(),
            x: v,
        },
        TrimSweep {
            name: "yaw_rate",
            label: "yaw rate [deg/s] at 10 m/s",
            demands: r
                .iter()
                .map(|&r| TrimDemand {
                    airspeed: 10.0,
                    yaw_rate: r.to_radians(),
                    climb_rate: 0.0,
                })
                .collect(),
            x: r,
        },
        TrimSweep {
            name: "climb_rate",
            label: "climb rate dz/dt [m/s] at 10 m/s (negative climbs)",
            demands: c
                .iter()
                .map(|&c| TrimDemand {
                    airspeed: 10.0,
                    yaw_rate: 0.0,
                    climb_rate: c,
                })
                .collect(),
            x: c,
        },
    ]
}

/// A pole as (real part 1/s, imaginary part rad/s).
pub type Pole = (f64, f64);

/// Open- and closed-loop poles of the two subsystems at one trim point.
#[derive(Debug, Clone, PartialEq)]
pub struct Poles {
    pub lon_open: Vec<Pole>,
    pub lat_open: Vec<Pole>,
    pub lon_closed: Vec<Pole>,
    pub lat_closed: Vec<Pole>,
}

impl Poles {
    /// Open loop from the linearisation of `model` at `t`; closed loop from the design's two
    /// CAREs (longitudinal, lateral) at the same point.
    pub fn at(model: &Airship, t: &TrimPoint, lon: &Care, lat: &Care) -> Self {
        let lin = linearize(model, t);
        Self {
            lon_open: eigenvalues(&to_dynamic(&lin.longitudinal().0)),
            lat_open: eigenvalues(&to_dynamic(&lin.lateral().0)),
            lon_closed: poles_of(&lon.closed_loop_eigs),
            lat_closed: poles_of(&lat.closed_loop_eigs),
        }
    }

    /// The four sets in the order longitudinal open, lateral open, longitudinal closed,
    /// lateral closed.
    pub fn panels(&self) -> [&[Pole]; 4] {
        [
            &self.lon_open,
            &self.lat_open,
            &self.lon_closed,
            &self.lat_closed,
        ]
    }
}

/// The largest real part (−∞ for none): negative when the set is stable.
pub fn max_real(p: &[Pole]) -> f64 {
    p.iter().map(|z| z.0).fold(f64::NEG_INFINITY, f64::max)
}

/// Eigenvalues of a square matrix.
pub fn eigenvalues(a: &DMatrix<f64>) -> Vec<Pole> {
    poles_of(a.clone().complex_eigenvalues().as_slice())
}

fn poles_of(e: &[Complex<f64>]) -> Vec<Pole> {
    e.iter().map(|z| (z.re, z.im)).collect()
}

fn to_dynamic<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> DMatrix<f64> {
    DMatrix::from_fn(R, C, |a, b| m[(a, b)])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::airship::trim::trim;
    use crate::airship::AirshipParams;
    use crate::linear::care::solve_care;

    #[test]
    fn sweeps_span_the_dissertation_ranges() {
        let s = standard_sweeps();
        let names: Vec<_> = s.iter().map(|s| s.name).collect();
        assert_eq!(names, ["airspeed", "yaw_rate", "climb_rate"]);
        for w in &s {
            assert_eq!(w.x.len(), w.demands.len());
        }
        assert_eq!(
            (s[0].x[0], *s[0].x.last().unwrap(), s[0].x.len()),
            (3.0, 15.0, 25)
        );
        assert_eq!(s[0].demands[24], TrimDemand::level(15.0));
        assert_eq!(s[1].x.len(), 21);
        assert!((s[1].demands[0].yaw_rate + 10f64.to_radians()).abs() < 1e-15);
        assert_eq!(s[1].demands[10].yaw_rate, 0.0);
        assert_eq!(s[2].demands[0].climb_rate, -3.0);
        assert!(s[1..]
            .iter()
            .all(|w| w.demands.iter().all(|d| d.airspeed == 10.0)));
    }

    #[test]
    fn an_lqr_closes_a_stable_loop_at_a_level_trim() {
        let model = Airship::new(AirshipParams::default(), false).unwrap();
        let t = trim(&model, &TrimDemand::level(10.0), None).unwrap();
        let lin = linearize(&model, &t);
        let (al, bl) = lin.longitudinal();
        let (aa, ba) = lin.lateral();
        let lon = solve_care(
            &to_dynamic(&al),
            &to_dynamic(&bl),
            &DMatrix::identity(4, 4),
            &DMatrix::identity(5, 5),
        )
        .unwrap();
        let lat = solve_care(
            &to_dynamic(&aa),
            &to_dynamic(&ba),
            &DMatrix::identity(4, 4),
            &DMatrix::identity(4, 4),
        )
        .unwrap();
        let p = Poles::at(&model, &t, &lon, &lat);
        for set in p.panels() {
            assert_eq!(set.len(), 4);
        }
        assert!(max_real(&p.lon_closed) < 0.0, "{:?}", p.lon_closed);
        assert!(max_real(&p.lat_closed) < 0.0, "{:?}", p.lat_closed);
        // The open loop is the linearisation's own spectrum: its trace is the poles' sum.
        let sum: f64 = p.lon_open.iter().map(|z| z.0).sum();
        assert!((sum - al.trace()).abs() < 1e-9 * al.trace().abs().max(1.0));
        let im: f64 = p.lat_open.iter().map(|z| z.1).sum();
        assert!(im.abs() < 1e-9, "complex poles come in conjugate pairs");
    }

    #[test]
    fn max_real_picks_the_rightmost_pole() {
        assert_eq!(max_real(&[(-2.0, 1.0), (-0.5, -3.0), (-1.0, 0.0)]), -0.5);
        assert_eq!(max_real(&[]), f64::NEG_INFINITY);
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -4.0, 0.0]);
        let mut e = eigenvalues(&a);
        e.sort_by(|x, y| x.1.total_cmp(&y.1));
        assert!((e[0].0).abs() < 1e-12 && (e[0].1 + 2.0).abs() < 1e-12);
        assert!((e[1].1 - 2.0).abs() < 1e-12);
    }
}
