//! Dryden turbulence, the low-altitude model of MIL-F-8785C (MIL-HDBK-1797 §3.7): seeded white
//! noise through the rational shaping filters at the nominal airspeed V, over a steady mean.
//!
//! Frame: u along the mean flight direction (`heading`, horizontal), v to its right, w down,
//! so (u, v, w) is a right-handed triad in NED. The field is uniform in space (the frozen-field
//! approximation: every vehicle sees the same gust at time t, fair for a swarm spanning far
//! less than L_u).
//!
//! Discretisation: exact. u is first order, x_{k+1} = a x_k + σ √(1 − a²) ξ, a = e^{−dt/T};
//! v and w are ẋ = A x + B n with A's double pole at −1/T, n white of intensity π (so the
//! one-sided PSD in rad/s is |H(jω)|², integrating to σ²), sampled as x_{k+1} = Φ x_k + w_k,
//! Φ = e^{A dt}, w_k ~ N(0, Q_d), Q_d = P∞ − Φ P∞ Φᵀ in closed form, started from P∞. The
//! samples then have the continuous process's statistics at any dt: variance σ² and the
//! Dryden PSD folded at Nyquist.
//!
//! `velocity(&self, …)` must be a pure function of t (and identical in the in-process and
//! distributed runs), so the series is drawn once at construction every `dt` over the run and
//! interpolated linearly; `acceleration` is that interpolation's slope.

use std::f64::consts::PI;

use nalgebra::{Matrix2, RowVector2, Vector2};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use skein_core::math::Vec3;

use super::Wind;

pub const FT: f64 = 0.3048;
pub const KNOT: f64 = 1852.0 / 3600.0;
/// The gust's ChaCha stream, apart from the sensors' (agent + 1, 1_000_000 + agent).
pub const STREAM: u64 = 0x5749_4E44;

/// MIL-F-8785C turbulence intensity: the wind speed at 20 ft, W20.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Intensity {
    Light,
    Moderate,
    Severe,
}

impl Intensity {
    /// W20, m/s (15, 30, 45 kt).
    pub fn w20(self) -> f64 {
        KNOT * match self {
            Self::Light => 15.0,
            Self::Moderate => 30.0,
            Self::Severe => 45.0,
        }
    }
}

/// What a Dryden field needs: gust intensities and scales along (u, v, w), the filters' V.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DrydenParams {
    /// σ_u, σ_v, σ_w, m/s.
    pub sigma: [f64; 3],
    /// L_u, L_v, L_w, m.
    pub length: [f64; 3],
    /// Nominal airspeed V, m/s.
    pub airspeed: f64,
    /// Direction of the u axis, rad from North toward East.
    pub heading: f64,
}

impl DrydenParams {
    /// Low-altitude scales at altitude `h` (m): L_w = h, L_u = L_v = h/(0.177 + 0.000823 h)^1.2
    /// with h in ft.
    pub fn low_altitude_lengths(h: f64) -> [f64; 3] {
        let hf = h / FT;
        let lu = hf / (0.177 + 0.000823 * hf).powf(1.2) * FT;
        [lu, lu, h]
    }

    /// Low-altitude intensities: σ_w = 0.1 W20, σ_u = σ_v = σ_w/(0.177 + 0.000823 h)^0.4.
    pub fn low_altitude_sigmas(h: f64, w20: f64) -> [f64; 3] {
        let hf = h / FT;
        let sw = 0.1 * w20;
        let su = sw / (0.177 + 0.000823 * hf).powf(0.4);
        [su, su, sw]
    }

    /// The MIL-F-8785C low-altitude model at `altitude` (m).
    pub fn low_altitude(altitude: f64, intensity: Intensity, airspeed: f64, heading: f64) -> Self {
        Self {
            sigma: Self::low_altitude_sigmas(altitude, intensity.w20()),
            length: Self::low_altitude_lengths(altitude),
            airspeed,
            heading,
        }
    }
}

/// Parameters a Dryden field cannot be built from.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DrydenError {
    #[error("{field} must be {what}, got {value}")]
    Invalid {
        field: &'static str,
        what: &'static str,
        value: f64,
    },
}

/// u: exact first-order Gauss–Markov.
#[derive(Debug, Clone, Copy)]
struct First {
    a: f64,
    b: f64,
}

impl First {
    fn new(sigma: f64, t: f64, dt: f64) -> Self {
        let a = (-dt / t).exp();
        // 1 − a² without cancellation.
        let b = sigma * (-(-2.0 * dt / t).exp_m1()).sqrt();
        Self { a, b }
    }
}

/// v or w: H(s) = σ √(T/π) (1 + √3 T s)/(1 + T s)², T = L/V, as y = C x with
/// A = [[0, 1], [−1/T², −2/T]], B = [0, 1]ᵀ, exactly discretised.
#[derive(Debug, Clone, Copy)]
struct Second {
    phi: Matrix2<f64>,
    /// Cholesky factors of Q_d and of P∞ (the initial state's covariance).
    l: Matrix2<f64>,
    p0: Vector2<f64>,
    c: RowVector2<f64>,
}

/// 1 − e^{−b}(1 + b + b²/2), the Poisson tail P(N ≥ 3; b), without cancellation at small b.
fn tail3(b: f64) -> f64 {
    if b < 0.5 {
        let (mut term, mut sum) = (b * b * b / 6.0, 0.0_f64);
        let mut n = 3.0;
        while term > 1e-18 * sum.max(1e-300) {
            sum += term;
            n += 1.0;
            term *= b / n;
        }
        (-b).exp() * sum
    } else {
        1.0 - (-b).exp() * (1.0 + b + 0.5 * b * b)
    }
}

impl Second {
    /// The stationary covariance, Φ and Q_d: P∞ = (π/4) diag(T³, T); with a = dt/T, b = 2a,
    /// Φ = e^{−a} [[1 + a, dt], [−a/T, 1 − a]] and Q_d = P∞ − Φ P∞ Φᵀ expanded.
    fn matrices(t: f64, dt: f64) -> (Matrix2<f64>, Matrix2<f64>, Matrix2<f64>) {
        let (p1, p2) = (PI * t.powi(3) / 4.0, PI * t / 4.0);
        let a = dt / t;
        let e = (-a).exp();
        let phi = Matrix2::new(1.0 + a, dt, -a / t, 1.0 - a) * e;
        let b = 2.0 * a;
        let q11 = p1 * tail3(b);
        let q12 = 2.0 * a * a * e * e * p1 / t;
        let q22 = p2 * (-(-b).exp_m1() + (-b).exp() * (b - 0.5 * b * b));
        (
            Matrix2::new(p1, 0.0, 0.0, p2),
            phi,
            Matrix2::new(q11, q12, q12, q22),
        )
    }

    fn new(sigma: f64, t: f64, dt: f64) -> Self {
        let (p, phi, q) = Self::matrices(t, dt);
        let l11 = q[(0, 0)].sqrt();
        let l21 = q[(1, 0)] / l11;
        let l22 = (q[(1, 1)] - l21 * l21).max(0.0).sqrt();
        let k = sigma * (t / PI).sqrt();
        Self {
            phi,
            l: Matrix2::new(l11, 0.0, l21, l22),
            p0: Vector2::new(p[(0, 0)].sqrt(), p[(1, 1)].sqrt()),
            c: RowVector2::new(k / (t * t), k * 3f64.sqrt() / t),
        }
    }
}

/// A steady mean plus Dryden gusts, drawn over [0, duration] every `dt` at construction.
#[derive(Debug, Clone)]
pub struct Dryden {
    mean: Vec3,
    params: DrydenParams,
    dt: f64,
    /// The gust, NED, at t = k dt.
    gust: Vec<Vec3>,
}

impl Dryden {
    /// `seed` is the scenario's; the noise is drawn on its own stream (`STREAM`). The series
    /// holds duration/dt + 1 samples (24 bytes each); past its end the last sample holds.
    pub fn new(
        mean: Vec3,
        params: DrydenParams,
        seed: u64,
        dt: f64,
        duration: f64,
    ) -> Result<Self, DrydenError> {
        let bad = |field, what, value| Err(DrydenError::Invalid { field, what, value });
        for (k, f) in ["sigma_u", "sigma_v", "sigma_w"].into_iter().enumerate() {
            if !(params.sigma[k] >= 0.0 && params.sigma[k].is_finite()) {
                return bad(f, ">= 0", params.sigma[k]);
            }
        }
        for (k, f) in ["length_u", "length_v", "length_w"].into_iter().enumerate() {
            if !(params.length[k] > 0.0 && params.length[k].is_finite()) {
                return bad(f, "> 0", params.length[k]);
            }
        }
        if !(params.airspeed > 0.0 && params.airspeed.is_finite()) {
            return bad("airspeed", "> 0", params.airspeed);
        }
        if !params.heading.is_finite() {
            return bad("heading", "finite", params.heading);
        }
        if !(dt > 0.0 && dt.is_finite()) {
            return bad("dt", "> 0", dt);
        }
        if !(duration >= 0.0 && duration.is_finite()) {
            return bad("duration", ">= 0", duration);
        }
        let v = params.airspeed;
        let [su, sv, sw] = params.sigma;
        let [lu, lv, lw] = params.length;
        let fu = First::new(su, lu / v, dt);
        let fv = Second::new(sv, lv / v, dt);
        let fw = Second::new(sw, lw / v, dt);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(STREAM);
        let mut n = || -> f64 { StandardNormal.sample(&mut rng) };
        // Stationary from the first sample: no transient.
        let mut xu = su * n();
        let mut xv = fv.p0.component_mul(&Vector2::new(n(), n()));
        let mut xw = fw.p0.component_mul(&Vector2::new(n(), n()));
        let [ex, ey, ez] = axes(params.heading);
        let count = (duration / dt).ceil() as usize + 1;
        let mut gust = Vec::with_capacity(count);
        for _ in 0..count {
            gust.push(ex * xu + ey * (fv.c * xv)[0] + ez * (fw.c * xw)[0]);
            xu = fu.a * xu + fu.b * n();
            xv = fv.phi * xv + fv.l * Vector2::new(n(), n());
            xw = fw.phi * xw + fw.l * Vector2::new(n(), n());
        }
        Ok(Self {
            mean,
            params,
            dt,
            gust,
        })
    }

    /// Steady, uniform mean wind, NED.
    pub fn mean(&self) -> Vec3 {
        self.mean
    }

    pub fn params(&self) -> &DrydenParams {
        &self.params
    }

    /// The sample step, s.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The gust samples, NED, at t = k dt.
    pub fn gust(&self) -> &[Vec3] {
        &self.gust
    }

    /// The u, v, w unit vectors in NED.
    pub fn axes(&self) -> [Vec3; 3] {
        axes(self.params.heading)
    }

    /// Segment k and the fraction into it at t; `None` outside [0, end) (the end sample
    /// holds). A t within a relative 1e-9 of a sample point is on it: the physics steps land
    /// on sample points up to rounding, and the slope must be the segment ahead.
    fn locate(&self, t: f64) -> Option<(usize, f64)> {
        let s = t / self.dt;
        let r = s.round();
        let s = if (s - r).abs() < 1e-9 * r.max(1.0) {
            r
        } else {
            s
        };
        if s.is_nan() || s < 0.0 {
            return None;
        }
        let k = s.floor();
        ((k as usize) + 1 < self.gust.len()).then_some((k as usize, s - k))
    }
}

/// u along the heading, v to its right, w down.
fn axes(heading: f64) -> [Vec3; 3] {
    let (s, c) = heading.sin_cos();
    [Vec3::new(c, s, 0.0), Vec3::new(-s, c, 0.0), Vec3::z()]
}

impl Wind for Dryden {
    fn velocity(&self, t: f64, _pos: &Vec3) -> Vec3 {
        match self.locate(t) {
            Some((k, f)) => self.mean + self.gust[k] + (self.gust[k + 1] - self.gust[k]) * f,
            None if t <= 0.0 => self.mean + self.gust[0],
            None => self.mean + self.gust[self.gust.len() - 1],
        }
    }

    fn acceleration(&self, t: f64, _pos: &Vec3) -> Vec3 {
        match self.locate(t) {
            Some((k, _)) => (self.gust[k + 1] - self.gust[k]) / self.dt,
            None => Vec3::zeros(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix4;

    /// In-place radix-2 FFT, n a power of two.
    fn fft(re: &mut [f64], im: &mut [f64]) {
        let n = re.len();
        let mut j = 0;
        for i in 1..n {
            let mut bit = n >> 1;
            while j & bit != 0 {
                j ^= bit;
                bit >>= 1;
            }
            j |= bit;
            if i < j {
                re.swap(i, j);
                im.swap(i, j);
            }
        }
        let mut len = 2;
        while len <= n {
            let (wi, wr) = (-2.0 * PI / len as f64).sin_cos();
            for start in (0..n).step_by(len) {
                let (mut cr, mut ci) = (1.0, 0.0);
                for k in 0..len / 2 {
                    let (a, b) = (start + k, start + k + len / 2);
                    let tr = re[b] * cr - im[b] * ci;
                    let ti = re[b] * ci + im[b] * cr;
                    re[b] = re[a] - tr;
                    im[b] = im[a] - ti;
                    re[a] += tr;
                    im[a] += ti;
                    (cr, ci) = (cr * wr - ci * wi, cr * wi + ci * wr);
                }
            }
            len <<= 1;
        }
    }

    /// One-sided PSD in rad/s (∫₀^∞ Φ dω = variance): Hann-windowed segments of n samples,
    /// not overlapping, averaged (Welch).
    fn welch(x: &[f64], n: usize, dt: f64) -> Vec<f64> {
        let w: Vec<f64> = (0..n)
            .map(|i| 0.5 - 0.5 * (2.0 * PI * i as f64 / n as f64).cos())
            .collect();
        let s2: f64 = w.iter().map(|v| v * v).sum();
        let segs = x.len() / n;
        let mut psd = vec![0.0; n / 2];
        let (mut re, mut im) = (vec![0.0; n], vec![0.0; n]);
        for s in 0..segs {
            for i in 0..n {
                re[i] = x[s * n + i] * w[i];
                im[i] = 0.0;
            }
            fft(&mut re, &mut im);
            for k in 0..n / 2 {
                psd[k] += re[k] * re[k] + im[k] * im[k];
            }
        }
        psd.iter()
            .map(|p| p * dt / (PI * s2 * segs as f64))
            .collect()
    }

    /// The Dryden PSDs: first order (u), and second order with a zero (v, w).
    fn phi(axis: usize, w: f64, s: f64, l: f64, v: f64) -> f64 {
        let x = (l * w / v).powi(2);
        if axis == 0 {
            s * s * 2.0 * l / (PI * v) / (1.0 + x)
        } else {
            s * s * l / (PI * v) * (1.0 + 3.0 * x) / (1.0 + x).powi(2)
        }
    }

    /// The PSD of the samples: the continuous one folded at Nyquist.
    fn folded(f: impl Fn(f64) -> f64, w: f64, dt: f64) -> f64 {
        let ws = 2.0 * PI / dt;
        (-2000..=2000).map(|m| f((w + m as f64 * ws).abs())).sum()
    }

    #[test]
    fn fft_matches_the_dft() {
        let n = 16;
        let x: Vec<f64> = (0..n).map(|i| ((i * 7 + 3) % 11) as f64 - 5.0).collect();
        let (mut re, mut im) = (x.clone(), vec![0.0; n]);
        fft(&mut re, &mut im);
        for k in 0..n {
            let (mut r, mut i) = (0.0, 0.0);
            for (j, v) in x.iter().enumerate() {
                let a = -2.0 * PI * (j * k) as f64 / n as f64;
                r += v * a.cos();
                i += v * a.sin();
            }
            assert!(
                (re[k] - r).abs() < 1e-9 && (im[k] - i).abs() < 1e-9,
                "bin {k}"
            );
        }
    }

    /// 2²¹ samples (256 segments of 8192, 41 T_u each) against the analytic spectra in four
    /// bands per axis, and the variances against σ². Tolerances are 4 standard errors: a
    /// Hann periodogram averaged over K segments and M bins has a relative standard error of
    /// √(1.94/(K M)) (adjacent bins correlate by 4/9, next-but-one by 1/36), the sample
    /// variance √(2 ∫ρ² dτ / T_total) ≤ √(2 T / T_total).
    #[test]
    fn dryden_wind_matches_the_analytic_spectra_and_variances() {
        let p = DrydenParams {
            sigma: [1.5, 1.2, 0.8],
            length: [100.0, 60.0, 25.0],
            airspeed: 50.0,
            heading: 30f64.to_radians(),
        };
        let (dt, n, segs) = (0.02, 8192, 256);
        let total = n * segs;
        let d = Dryden::new(Vec3::new(3.0, -1.0, 0.5), p, 7, dt, total as f64 * dt).unwrap();
        assert!(d.gust().len() >= total);
        let ax = d.axes();
        let dw = 2.0 * PI / (n as f64 * dt);
        for (c, name) in ["u", "v", "w"].into_iter().enumerate() {
            let x: Vec<f64> = d.gust()[..total].iter().map(|g| g.dot(&ax[c])).collect();
            let (s, l, v) = (p.sigma[c], p.length[c], p.airspeed);
            let t = l / v;
            let var = x.iter().map(|y| y * y).sum::<f64>() / total as f64;
            let rel = var / (s * s) - 1.0;
            let tol = 4.0 * (2.0 * t / (total as f64 * dt)).sqrt();
            eprintln!(
                "{name}: variance {var:.4} vs σ² {:.4}: {rel:+.4} (tol {tol:.4})",
                s * s
            );
            assert!(rel.abs() < tol, "{name} variance {var} vs {}", s * s);
            let psd = welch(&x, n, dt);
            for (lo, hi) in [(0.3, 1.0), (1.0, 3.0), (3.0, 10.0), (10.0, 30.0)] {
                let bins: Vec<usize> = (1..n / 2)
                    .filter(|&k| (lo..hi).contains(&(k as f64 * dw * t)))
                    .collect();
                let m = bins.len() as f64;
                let est = bins.iter().map(|&k| psd[k]).sum::<f64>() / m;
                let exact = bins
                    .iter()
                    .map(|&k| folded(|w| phi(c, w, s, l, v), k as f64 * dw, dt))
                    .sum::<f64>()
                    / m;
                let rel = est / exact - 1.0;
                let tol = 4.0 * (1.94 / (segs as f64 * m)).sqrt();
                eprintln!(
                    "{name}: ωT in [{lo}, {hi}) ({m} bins): PSD {est:.4e} vs {exact:.4e}: \
                     {rel:+.4} (tol {tol:.4})"
                );
                assert!(rel.abs() < tol, "{name} band [{lo}, {hi}): {rel}");
            }
        }
    }

    /// The exact discretisation keeps P∞ stationary, so the discrete variance is σ² at any
    /// dt/T; Φ and Q_d agree with Van Loan's matrix exponential.
    #[test]
    fn dryden_wind_discrete_variance_is_sigma_squared_at_any_step() {
        let (t, s) = (2.0, 1.3);
        for ratio in [1e-5, 1e-3, 0.1, 1.0, 10.0] {
            let dt = ratio * t;
            let f = First::new(s, t, dt);
            assert!(((f.a * f.a * s * s + f.b * f.b) / (s * s) - 1.0).abs() < 1e-12);
            let g = Second::new(s, t, dt);
            let (p, phi, q) = Second::matrices(t, dt);
            let a = Matrix2::new(0.0, 1.0, -1.0 / (t * t), -2.0 / t);
            let bqb = Matrix2::new(0.0, 0.0, 0.0, PI);
            let lyap = a * p + p * a.transpose() + bqb;
            assert!(lyap.amax() < 1e-12 * p.amax(), "Lyapunov {lyap}");
            assert!(((g.c * p * g.c.transpose())[0] / (s * s) - 1.0).abs() < 1e-12);
            let pd = phi * p * phi.transpose() + g.l * g.l.transpose();
            for (x, y) in pd.iter().zip(p.iter()) {
                assert!(
                    (x - y).abs() <= 1e-12 * p.amax(),
                    "dt/T {ratio}: {pd} vs {p}"
                );
            }
            let var = (g.c * pd * g.c.transpose())[0];
            assert!((var / (s * s) - 1.0).abs() < 1e-12, "dt/T {ratio}: {var}");
            if ratio >= 1e-3 {
                // Van Loan: exp([[−A, BπBᵀ], [0, Aᵀ]] dt) = [[·, E12], [0, Φᵀ]], Q_d = Φ E12.
                let mut m = Matrix4::zeros();
                m.fixed_view_mut::<2, 2>(0, 0).copy_from(&(-a * dt));
                m.fixed_view_mut::<2, 2>(0, 2).copy_from(&(bqb * dt));
                m.fixed_view_mut::<2, 2>(2, 2)
                    .copy_from(&(a.transpose() * dt));
                let e = m.exp();
                let phi_vl = e.fixed_view::<2, 2>(2, 2).transpose();
                let q_vl = phi_vl * e.fixed_view::<2, 2>(0, 2);
                assert!((phi_vl - phi).amax() < 1e-12, "Φ at dt/T {ratio}");
                for (x, y) in q.iter().zip(q_vl.iter()) {
                    // Van Loan loses the small entries at large dt/T (e^{+A dt} blocks).
                    let tol = 1e-8 * y.abs() + 1e-10 * p.amax();
                    assert!((x - y).abs() < tol, "Q_d at dt/T {ratio}: {x} vs {y}");
                }
            }
        }
    }

    #[test]
    fn dryden_wind_is_deterministic_per_seed() {
        let p = DrydenParams::low_altitude(50.0, Intensity::Light, 10.0, 0.3);
        let mk = |seed| Dryden::new(Vec3::zeros(), p, seed, 0.01, 100.0).unwrap();
        let (a, b, c) = (mk(1), mk(1), mk(2));
        assert_eq!(a.gust(), b.gust());
        let same = a
            .gust()
            .iter()
            .zip(c.gust())
            .filter(|(x, y)| x == y)
            .count();
        assert_eq!(same, 0);
    }

    #[test]
    fn dryden_wind_interpolates_linearly_and_its_slope_is_the_acceleration() {
        let p = DrydenParams::low_altitude(50.0, Intensity::Moderate, 10.0, 0.0);
        let (dt, mean, o) = (0.01, Vec3::new(2.0, 1.0, 0.0), Vec3::zeros());
        let d = Dryden::new(mean, p, 3, dt, 10.0).unwrap();
        let g = d.gust();
        // Times as the world makes them: tick × control_dt + substep × dt.
        let mut t_sum = 0.0;
        for k in 0..g.len() - 1 {
            let slope = (g[k + 1] - g[k]) / dt;
            for t in [
                k as f64 * dt,
                t_sum,
                (k / 10) as f64 * 0.1 + (k % 10) as f64 * dt,
            ] {
                assert_eq!(d.velocity(t, &o), mean + g[k], "k {k} t {t}");
                assert_eq!(d.acceleration(t, &o), slope, "k {k} t {t}");
            }
            let mid = d.velocity((k as f64 + 0.5) * dt, &o);
            assert!((mid - mean - (g[k] + g[k + 1]) / 2.0).amax() < 1e-12);
            assert_eq!(d.acceleration((k as f64 + 0.5) * dt, &o), slope);
            t_sum += dt;
        }
        // Past the end the last sample holds.
        assert_eq!(d.velocity(20.0, &o), mean + g[g.len() - 1]);
        assert_eq!(d.acceleration(20.0, &o), Vec3::zeros());
        assert_eq!(
            super::super::Steady(mean).acceleration(1.0, &o),
            Vec3::zeros()
        );
    }

    #[test]
    fn dryden_wind_low_altitude_scales_and_axes() {
        // At 1000 ft the low-altitude model meets the isotropic one.
        let h = 1000.0 * FT;
        let l = DrydenParams::low_altitude_lengths(h);
        let s = DrydenParams::low_altitude_sigmas(h, Intensity::Severe.w20());
        assert!(l.iter().all(|x| (x - h).abs() < 1e-9));
        assert!((s[0] - s[2]).abs() < 1e-12 && (s[2] - 4.5 * KNOT).abs() < 1e-12);
        // 100 ft, moderate (computed by hand): L_u = 505.169 ft, σ_u = 3 kt × 1.715849.
        let l = DrydenParams::low_altitude_lengths(100.0 * FT);
        let s = DrydenParams::low_altitude_sigmas(100.0 * FT, Intensity::Moderate.w20());
        assert!((l[0] / FT - 505.1693).abs() < 1e-3 && (l[2] / FT - 100.0).abs() < 1e-9);
        assert!((s[0] - 2.648127).abs() < 1e-6 && (s[2] - 3.0 * KNOT).abs() < 1e-12);
        // u along the heading, v to its right, w down.
        let p = DrydenParams::low_altitude(50.0, Intensity::Light, 10.0, 90f64.to_radians());
        let d = Dryden::new(Vec3::zeros(), p, 1, 0.1, 1.0).unwrap();
        let [u, v, w] = d.axes();
        assert!((u - Vec3::y()).amax() < 1e-12 && (v + Vec3::x()).amax() < 1e-12);
        assert_eq!(u.cross(&v), w);
        let bad = DrydenParams { airspeed: 0.0, ..p };
        let e = Dryden::new(Vec3::zeros(), bad, 1, 0.1, 1.0).unwrap_err();
        assert!(
            matches!(
                e,
                DrydenError::Invalid {
                    field: "airspeed",
                    ..
                }
            ),
            "{e}"
        );
    }
}
