//! `skein inspect airship --trim`: the trim curves of §3.2.1.3 (Fig. 3.11, 3.14, 3.17) over
//! airspeed, yaw rate and climb rate, and the open- and closed-loop eigenvalues of the
//! longitudinal and lateral systems along each sweep (Fig. 3.12–3.13, 3.15–3.16, 3.18–3.19),
//! printed, written as CSV and plotted. The closed loop is the flight software's design (the
//! rigid body with its actuators' lags, agent `lqr.rs`) with the LQR weights of `--scenario`
//! (its `[airship.lqr]`, and its `[airship.flight_model]` as the model), or the defaults.
//! The sweeps and the poles are `skein_models::airship::poles`; this module prints, writes
//! and plots them.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use plotters::prelude::*;
use skein_agent::flight::airship::lqr::design;
use skein_core::scenario_autopilot::LqrSpec;
use skein_world::airship::poles::{max_real, standard_sweeps, Poles};
use skein_world::airship::trim::sweep;
use skein_world::airship::{Airship, AirshipParams};

use crate::plot::{register_font, COLORS};

/// Names of η̄ (§3.2.1.1).
const ETA: [&str; 9] = [
    "tau_M", "tau_DLR", "tau_DFB", "mu_M", "mu_DLR", "mu_DFB", "delta_a", "delta_e", "delta_r",
];

pub fn run(scenario: Option<&Path>, out: &Path) -> Result<u8> {
    let (params, lqr) = match scenario {
        Some(p) => {
            let scn = crate::procs::load(p, None)?;
            let a = scn
                .raw
                .airship
                .clone()
                .with_context(|| format!("{}: no [airship] section", p.display()))?;
            (
                AirshipParams::from_spec(a.flight_model.as_ref().unwrap_or(&a.model)),
                a.lqr,
            )
        }
        None => (AirshipParams::default(), LqrSpec::default()),
    };
    let model = Airship::new(params, false)?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    register_font();
    let mut csv = String::from(
        "sweep,x,airspeed,yaw_rate_deg,climb_rate,alpha_deg,beta_deg,phi_deg,theta_deg",
    );
    for n in ETA {
        let _ = write!(csv, ",{n}");
    }
    csv.push_str(",residual,lon_open_max_re,lat_open_max_re,lon_closed_max_re,lat_closed_max_re\n");
    for s in standard_sweeps() {
        println!("trim over {} ({} points):", s.label, s.x.len());
        println!(
            "  {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {:>8} {:>8} {:>8} {:>8}",
            "x", "alpha", "beta", "phi", "theta", "tau_M", "tau_DLR", "d_a", "d_e", "d_r"
        );
        let mut xs = Vec::new();
        let mut curves: Vec<Vec<f64>> = vec![Vec::new(); 4 + 9];
        let mut pl: Vec<(f64, Poles)> = Vec::new();
        for (x, r) in s.x.iter().zip(sweep(&model, &s.demands)) {
            let t = match r {
                Ok(t) => t,
                Err(e) => {
                    println!("  {x:>7.2}  no trim: {e}");
                    continue;
                }
            };
            let deg = f64::to_degrees;
            println!(
                "  {:>7.2} {:>7.2} {:>7.2} {:>7.2} {:>7.2} {:>7.3} {:>8.4} {:>8.4} {:>8.4} {:>8.4}",
                x,
                deg(t.alpha),
                deg(t.beta),
                deg(t.xi[6]),
                deg(t.xi[7]),
                t.eta[0],
                t.eta[1],
                t.eta[6],
                t.eta[7],
                t.eta[8]
            );
            xs.push(*x);
            for (k, v) in [t.alpha, t.beta, t.xi[6], t.xi[7]].iter().enumerate() {
                curves[k].push(deg(*v));
            }
            for k in 0..9 {
                curves[4 + k].push(t.eta[k]);
            }
            // The closed loop is the flight software's own design at this point.
            let d = design(&model, &t, &lqr)
                .with_context(|| format!("{} = {x}: LQR design", s.name))?;
            let p = Poles::at(&model, &t, &d.lon, &d.lat);
            let _ = write!(
                csv,
                "{},{x},{},{},{},{},{},{},{}",
                s.name,
                t.demand.airspeed,
                deg(t.demand.yaw_rate),
                t.demand.climb_rate,
                deg(t.alpha),
                deg(t.beta),
                deg(t.xi[6]),
                deg(t.xi[7])
            );
            for e in t.eta {
                let _ = write!(csv, ",{e}");
            }
            let _ = writeln!(
                csv,
                ",{},{},{},{},{}",
                t.residual,
                max_real(&p.lon_open),
                max_real(&p.lat_open),
                max_real(&p.lon_closed),
                max_real(&p.lat_closed)
            );
            pl.push((*x, p));
        }
        let names: Vec<&str> = ["alpha [deg]", "beta [deg]", "phi [deg]", "theta [deg]"]
            .into_iter()
            .chain(ETA)
            .collect();
        trim_figure(
            &out.join(format!("trim_{}.png", s.name)),
            s.label,
            &xs,
            &names,
            &curves,
        )?;
        eig_figure(&out.join(format!("eig_{}.png", s.name)), s.label, &pl)?;
    }
    let path = out.join("trim.csv");
    std::fs::write(&path, csv).with_context(|| format!("writing {}", path.display()))?;
    println!("wrote trim.csv and 6 plots to {}", out.display());
    Ok(0)
}

/// A grid of panels, one per trim quantity, against the scheduling variable.
fn trim_figure(
    path: &PathBuf,
    xlabel: &str,
    x: &[f64],
    names: &[&str],
    curves: &[Vec<f64>],
) -> Result<()> {
    let root = BitMapBackend::new(path, (1600, 1000)).into_drawing_area();
    root.fill(&WHITE)?;
    let (lo_x, hi_x) = span(x.iter().copied());
    for (area, (name, y)) in root
        .split_evenly((4, 4))
        .iter()
        .zip(names.iter().zip(curves))
    {
        let (lo, hi) = span(y.iter().copied());
        let mut c = ChartBuilder::on(area)
            .caption(*name, ("sans-serif", 16))
            .margin(6)
            .x_label_area_size(28)
            .y_label_area_size(52)
            .build_cartesian_2d(lo_x..hi_x, lo..hi)?;
        c.configure_mesh()
            .x_desc(xlabel)
            .label_style(("sans-serif", 11))
            .draw()?;
        c.draw_series(LineSeries::new(
            x.iter().copied().zip(y.iter().copied()),
            COLORS[3].stroke_width(2),
        ))?;
        c.draw_series(
            x.iter()
                .zip(y)
                .map(|(a, b)| Circle::new((*a, *b), 3, COLORS[3].filled())),
        )?;
    }
    root.present()?;
    Ok(())
}

/// Four root-locus panels (lon/lat, open/closed); marker size falls as the variable grows.
fn eig_figure(path: &PathBuf, xlabel: &str, pl: &[(f64, Poles)]) -> Result<()> {
    let root = BitMapBackend::new(path, (1400, 1000)).into_drawing_area();
    root.fill(&WHITE)?;
    let titles = [
        "longitudinal, open loop",
        "lateral, open loop",
        "longitudinal, LQR closed loop",
        "lateral, LQR closed loop",
    ];
    let n = pl.len().max(2) as f64;
    for (k, area) in root.split_evenly((2, 2)).iter().enumerate() {
        let pts: Vec<(f64, f64, usize)> = pl
            .iter()
            .enumerate()
            .flat_map(|(i, (_, p))| p.panels()[k].iter().map(move |z| (z.0, z.1, i)))
            .collect();
        let (lo, hi) = span(pts.iter().map(|p| p.0).chain([0.0]));
        let (li, hi_i) = span(pts.iter().map(|p| p.1).chain([0.0]));
        let mut c = ChartBuilder::on(area)
            .caption(
                format!("{} (large marker: first {xlabel})", titles[k]),
                ("sans-serif", 15),
            )
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(52)
            .build_cartesian_2d(lo..hi, li..hi_i)?;
        c.configure_mesh()
            .x_desc("real [1/s]")
            .y_desc("imag [rad/s]")
            .label_style(("sans-serif", 11))
            .draw()?;
        c.draw_series(LineSeries::new(
            [(0.0, li), (0.0, hi_i)],
            BLACK.stroke_width(1),
        ))?;
        c.draw_series(pts.iter().map(|&(re, im, i)| {
            let size = (9.0 - 7.0 * i as f64 / (n - 1.0)).round() as i32;
            let col = if i == 0 { BLACK } else { COLORS[0] };
            Cross::new((re, im), size, col.stroke_width(2))
        }))?;
    }
    root.present()?;
    Ok(())
}

/// Padded (min, max) of finite values.
fn span(v: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for x in v.filter(|x| x.is_finite()) {
        lo = lo.min(x);
        hi = hi.max(x);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.08).max(1e-3);
    (lo - pad, hi + pad)
}
