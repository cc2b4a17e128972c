//! The gain-scheduled LQR autopilot inner loop (dissertation §3.2.1.2–3.2.1.3): at
//! construction, from the flight software's own model, trim every node of the (airspeed, yaw
//! rate, climb rate) grid, linearise, split into the longitudinal (u, w, θ, q) and lateral
//! (v, φ, p, r) systems and solve one CARE each (K = R⁻¹BᵀP); in flight, interpolate the trims
//! and gains linearly at the demanded scheduling point and fly η̄ = η̄₀ − K (ξ − ξ₀) in the
//! normalised inputs, mixed to the 12 actuators.
//!
//! One departure: each design model carries the first-order actuators of Remark 3.2.5 as
//! states (the inputs' lags, 0.2 s motors and 1 s fins, from the agent's own parameters), fed
//! back from the flight software's model of its actuators. Designed on the rigid body alone,
//! as printed, the loop limit-cycles in pitch through the 1 s fins against the Munk-unstable
//! pole (+0.5 /s at 10 m/s): ±0.04 rad/s at a 3 s period, 58 actuator reversals a minute.

use nalgebra::{DMatrix, SMatrix};
use skein_core::scenario_autopilot::LqrSpec;
use skein_core::SkeinError;
use skein_models::airship::linearize::{linearize, LAT_INPUTS, LAT_STATES, LON_INPUTS, LON_STATES};
use skein_models::airship::mixer::mix;
use skein_models::airship::trim::{sweep, TrimDemand, TrimPoint};
use skein_models::airship::Airship;
use skein_models::linear::care::{solve_care, Care};
use skein_models::linear::LinearError;

use super::autopilot::Demand;

/// Gains on (rigid-body states, actuator states, integrals): 4 + 5 + 2 lon (climb rate and
/// airspeed), 4 + 4 + 1 lat (yaw rate); the integral columns are zero without `k_i`.
type KLon = SMatrix<f64, 5, 11>;
type KLat = SMatrix<f64, 4, 9>;

/// Append integral states ż_i = C x (C on the first states) to a design model.
fn integrate(a: &DMatrix<f64>, b: &DMatrix<f64>, c: &[Vec<f64>]) -> (DMatrix<f64>, DMatrix<f64>) {
    let (n, m, k) = (a.nrows(), b.ncols(), c.len());
    let mut aa = DMatrix::zeros(n + k, n + k);
    let mut bb = DMatrix::zeros(n + k, m);
    aa.view_mut((0, 0), (n, n)).copy_from(a);
    bb.view_mut((0, 0), (n, m)).copy_from(b);
    for (r, row) in c.iter().enumerate() {
        for (j, v) in row.iter().enumerate() {
            aa[(n + r, j)] = *v;
        }
    }
    (aa, bb)
}

/// The design model with its inputs' first-order lags τ as states: ẋ = A x + B a,
/// ȧ = (u − a)/τ.
fn augment(a: &DMatrix<f64>, b: &DMatrix<f64>, tau: &[f64]) -> (DMatrix<f64>, DMatrix<f64>) {
    let (n, m) = (a.nrows(), b.ncols());
    let mut aa = DMatrix::zeros(n + m, n + m);
    let mut bb = DMatrix::zeros(n + m, m);
    aa.view_mut((0, 0), (n, n)).copy_from(a);
    aa.view_mut((0, n), (n, m)).copy_from(b);
    for (k, t) in tau.iter().enumerate() {
        aa[(n + k, n + k)] = -1.0 / t;
        bb[(n + k, k)] = 1.0 / t;
    }
    (aa, bb)
}

/// The lag of each normalised input: motors (thrust, tilt) or fins.
fn lag_of(p: &skein_models::airship::AirshipParams, k: usize) -> f64 {
    if k >= skein_models::airship::mixer::DELTA_A {
        p.tau_fin
    } else {
        p.tau_motor
    }
}

/// One grid node: trim state and input, and the two gains.
#[derive(Debug, Clone, Copy)]
pub struct Node {
    pub xi0: [f64; 12],
    pub eta0: [f64; 9],
    pub k_lon: KLon,
    pub k_lat: KLat,
}

/// One node's design: its trim and gains, and the two CAREs (with their closed-loop poles).
pub struct Design {
    pub node: Node,
    pub lon: Care,
    pub lat: Care,
}

/// The design at trim point `t` of `model`: linearise, add the actuators' lags (and, with
/// `k_i`, the LQI integral states), and solve the longitudinal and lateral CAREs.
pub fn design(model: &Airship, t: &TrimPoint, spec: &LqrSpec) -> Result<Design, LinearError> {
    let lqi = spec.k_i > 0.0;
    let weights = |q: &[f64], m: usize, k: usize| {
        let mut d = q.to_vec();
        d.resize(q.len() + m, 0.0);
        if lqi {
            d.resize(q.len() + m + k, spec.k_i);
        }
        diag(&d)
    };
    let lags = |idx: &[usize]| -> Vec<f64> { idx.iter().map(|&k| lag_of(&model.p, k)).collect() };
    let lin = linearize(model, t);
    let (a_lon, b_lon) = lin.longitudinal();
    let (a_lat, b_lat) = lin.lateral();
    let (u0, w0, phi0, th0) = (t.xi[3], t.xi[5], t.xi[6], t.xi[7]);
    let (q0, r0, v0) = (t.xi[10], t.xi[11], t.demand.airspeed);
    let (aa, bb) = augment(&to_d(&a_lon), &to_d(&b_lon), &lags(&LON_INPUTS));
    // LQI: ż ≈ −u sin θ + w cos θ and V ≈ (u u0 + w w0)/V0 about the trim.
    let (aa, bb) = if lqi {
        integrate(
            &aa,
            &bb,
            &[
                vec![-th0.sin(), th0.cos(), -u0 * th0.cos() - w0 * th0.sin()],
                vec![u0 / v0, w0 / v0],
            ],
        )
    } else {
        (aa, bb)
    };
    let lon = solve_care(&aa, &bb, &weights(&spec.q_lon, 5, 2), &diag(&spec.r_lon))?;
    let (aa, bb) = augment(&to_d(&a_lat), &to_d(&b_lat), &lags(&LAT_INPUTS));
    // LQI: ψ̇ = (q sin φ + r cos φ)/cos θ about the trim.
    let (aa, bb) = if lqi {
        integrate(
            &aa,
            &bb,
            &[vec![
                0.0,
                (q0 * phi0.cos() - r0 * phi0.sin()) / th0.cos(),
                0.0,
                phi0.cos() / th0.cos(),
            ]],
        )
    } else {
        (aa, bb)
    };
    let lat = solve_care(&aa, &bb, &weights(&spec.q_lat, 4, 1), &diag(&spec.r_lat))?;
    let node = Node {
        xi0: t.xi,
        eta0: t.eta,
        // Without LQI the integral columns stay zero.
        k_lon: KLon::from_fn(|a, b| lon.k.get((a, b)).copied().unwrap_or(0.0)),
        k_lat: KLat::from_fn(|a, b| lat.k.get((a, b)).copied().unwrap_or(0.0)),
    };
    Ok(Design { node, lon, lat })
}

/// The measured state the loop feeds back.
#[derive(Debug, Clone, Copy)]
pub struct LqrState {
    /// Air-relative body velocity, m/s; Euler angles φ, θ; body rates; all SI.
    pub uvw: [f64; 3],
    pub phi: f64,
    pub theta: f64,
    pub pqr: [f64; 3],
    pub airspeed: f64,
    /// ż NED and ψ̇, for the integral action.
    pub climb_rate: f64,
    pub yaw_rate: f64,
}

pub struct Lqr {
    v: Vec<f64>,
    r: Vec<f64>,
    c: Vec<f64>,
    nodes: Vec<Node>,
    /// Integrals of the climb-rate, airspeed and yaw-rate errors (LQI states), m, m, rad.
    integ: [f64; 3],
    lqi: bool,
    /// The flight software's model of the actuators, in η̄ (first order, as the design).
    eta_act: Option<[f64; 9]>,
    lags: [f64; 9],
}

fn to_d<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> DMatrix<f64> {
    DMatrix::from_fn(R, C, |a, b| m[(a, b)])
}

fn diag(w: &[f64]) -> DMatrix<f64> {
    DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(w))
}

/// Index and weight of `x` between grid points (clamped into the grid).
fn bracket(g: &[f64], x: f64) -> (usize, f64) {
    if g.len() == 1 || x <= g[0] {
        return (0, 0.0);
    }
    let last = g.len() - 1;
    if x >= g[last] {
        return (last - 1, 1.0);
    }
    let i = g.windows(2).position(|w| x < w[1]).unwrap_or(last - 1);
    (i, (x - g[i]) / (g[i + 1] - g[i]))
}

impl Lqr {
    /// Trim, linearise and solve at every node of the grid for `model` (the flight
    /// software's own). Any node that does not trim, or whose CARE fails, is an error naming it.
    pub fn new(model: &Airship, spec: &LqrSpec) -> Result<Self, SkeinError> {
        let r: Vec<f64> = spec.yaw_rates_deg.iter().map(|d| d.to_radians()).collect();
        let (nv, nr, nc) = (spec.airspeeds.len(), r.len(), spec.climb_rates.len());
        let mut nodes = vec![None; nv * nr * nc];
        let mut failed = Vec::new();
        for (j, &yr) in r.iter().enumerate() {
            for (k, &cr) in spec.climb_rates.iter().enumerate() {
                let demands: Vec<TrimDemand> = spec
                    .airspeeds
                    .iter()
                    .map(|&v| TrimDemand {
                        airspeed: v,
                        yaw_rate: yr,
                        climb_rate: cr,
                    })
                    .collect();
                for (i, t) in sweep(model, &demands).into_iter().enumerate() {
                    let name = format!(
                        "airship.lqr: node V = {} m/s, yaw rate = {} deg/s, climb rate = {} m/s",
                        spec.airspeeds[i], spec.yaw_rates_deg[j], cr
                    );
                    let t = match t {
                        Ok(t) => t,
                        Err(e) => {
                            failed.push(format!("{name}: {e}"));
                            continue;
                        }
                    };
                    let d = design(model, &t, spec)
                        .map_err(|e| SkeinError::Other(format!("{name}: CARE: {e}")))?;
                    nodes[(i * nr + j) * nc + k] = Some(d.node);
                }
            }
        }
        if !failed.is_empty() {
            return Err(SkeinError::Other(format!(
                "{} of {} grid nodes do not trim (narrow the grid):\n  {}",
                failed.len(),
                nodes.len(),
                failed.join("\n  ")
            )));
        }
        Ok(Self {
            v: spec.airspeeds.clone(),
            r,
            c: spec.climb_rates.clone(),
            nodes: nodes
                .into_iter()
                .map(|n| n.expect("every node set"))
                .collect(),
            integ: [0.0; 3],
            lqi: spec.k_i > 0.0,
            eta_act: None,
            lags: std::array::from_fn(|k| lag_of(&model.p, k)),
        })
    }

    /// The trim and gains at a scheduling point, trilinear between the grid nodes.
    pub fn interpolate(&self, v: f64, r: f64, c: f64) -> Node {
        let (iv, fv) = bracket(&self.v, v);
        let (ir, fr) = bracket(&self.r, r);
        let (ic, fc) = bracket(&self.c, c);
        let (nr, nc) = (self.r.len(), self.c.len());
        let mut out = Node {
            xi0: [0.0; 12],
            eta0: [0.0; 9],
            k_lon: KLon::zeros(),
            k_lat: KLat::zeros(),
        };
        for (dv, wv) in [(0, 1.0 - fv), (1, fv)] {
            for (dr, wr) in [(0, 1.0 - fr), (1, fr)] {
                for (dc, wc) in [(0, 1.0 - fc), (1, fc)] {
                    let w = wv * wr * wc;
                    if w == 0.0 {
                        continue;
                    }
                    let n = &self.nodes[((iv + dv) * nr + ir + dr) * nc + ic + dc];
                    for (o, x) in out.xi0.iter_mut().zip(&n.xi0) {
                        *o += w * x;
                    }
                    for (o, x) in out.eta0.iter_mut().zip(&n.eta0) {
                        *o += w * x;
                    }
                    out.k_lon += n.k_lon * w;
                    out.k_lat += n.k_lat * w;
                }
            }
        }
        out
    }

    /// One tick: the 12 actuator commands for the demand.
    pub fn update(&mut self, model: &Airship, d: &Demand, x: &LqrState, dt: f64) -> [f64; 12] {
        let n = self.interpolate(d.airspeed, d.yaw_rate, d.climb_rate);
        if self.lqi {
            // Bounded (anti-windup): 25 m of altitude, 25 m of along-track distance, 0.5 rad.
            let e = [
                x.climb_rate - d.climb_rate,
                x.airspeed - d.airspeed,
                x.yaw_rate - d.yaw_rate,
            ];
            let lim = [25.0, 25.0, 0.5];
            for k in 0..3 {
                self.integ[k] = (self.integ[k] + e[k] * dt).clamp(-lim[k], lim[k]);
            }
        }
        let xi = [
            0.0, 0.0, 0.0, x.uvw[0], x.uvw[1], x.uvw[2], x.phi, x.theta, 0.0, x.pqr[0], x.pqr[1],
            x.pqr[2],
        ];
        let act = *self.eta_act.get_or_insert(n.eta0);
        let dlon = SMatrix::<f64, 11, 1>::from_fn(|a, _| match a {
            0..=3 => xi[LON_STATES[a]] - n.xi0[LON_STATES[a]],
            4..=8 => act[LON_INPUTS[a - 4]] - n.eta0[LON_INPUTS[a - 4]],
            _ => self.integ[a - 9],
        });
        let dlat = SMatrix::<f64, 9, 1>::from_fn(|a, _| match a {
            0..=3 => xi[LAT_STATES[a]] - n.xi0[LAT_STATES[a]],
            4..=7 => act[LAT_INPUTS[a - 4]] - n.eta0[LAT_INPUTS[a - 4]],
            _ => self.integ[2],
        });
        let ulon = -(n.k_lon * dlon);
        let ulat = -(n.k_lat * dlat);
        let mut eta = n.eta0;
        for (a, &k) in LON_INPUTS.iter().enumerate() {
            eta[k] += ulon[a];
        }
        for (a, &k) in LAT_INPUTS.iter().enumerate() {
            eta[k] += ulat[a];
        }
        // Advance the actuator model one tick (exact first order).
        let mut next = act;
        for (k, a) in next.iter_mut().enumerate() {
            *a += (eta[k] - *a) * (1.0 - (-dt / self.lags[k]).exp());
        }
        self.eta_act = Some(next);
        let mut cmd = mix(&model.p, &eta);
        let p = &model.p;
        for (k, c) in cmd.iter_mut().enumerate() {
            *c = match k {
                0..=3 => c.clamp(-p.thrust_max, p.thrust_max),
                4..=7 => c.clamp(-p.tilt_max, p.tilt_max),
                _ => c.clamp(-p.fin_max, p.fin_max),
            };
        }
        cmd
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bracket_clamps_and_interpolates() {
        let g = [6.0, 8.0, 10.0];
        assert_eq!(bracket(&g, 5.0), (0, 0.0));
        assert_eq!(bracket(&g, 11.0), (1, 1.0));
        let (i, f) = bracket(&g, 9.0);
        assert_eq!(i, 1);
        assert!((f - 0.5).abs() < 1e-12);
        assert_eq!(bracket(&[3.0], 9.0), (0, 0.0));
    }
}
