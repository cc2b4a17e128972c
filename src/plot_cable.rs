//! Cable plots: for a run with a cable team, the VI-vs-RK4 energy, momentum and constraint
//! figures (like Fig. 2.22 and 2.26, every integrator copy overlaid); for the catenary
//! analysis, the N-link shapes and tensions against the analytical catenary (Fig. 2.6).

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{bail, Result};
use plotters::prelude::*;

use crate::plot::{register_font, Metrics};

/// Lower and upper envelopes over at most `buckets` buckets, so long runs plot quickly
/// without aliasing the energy oscillation away: (bucket times, per column (lo, hi)).
fn envelope(t: &[f64], cols: &[&[f64]], buckets: usize) -> (Vec<f64>, Vec<Band>) {
    let n = t.len();
    let per = n.div_ceil(buckets.max(1)).max(1);
    let mut tt = Vec::new();
    let mut out = vec![(Vec::new(), Vec::new()); cols.len()];
    for start in (0..n).step_by(per) {
        let end = (start + per).min(n);
        tt.push(0.5 * (t[start] + t[end - 1]));
        for (k, c) in cols.iter().enumerate() {
            let fin = c[start..end].iter().copied().filter(|v| v.is_finite());
            let lo = fin.clone().fold(f64::INFINITY, f64::min);
            let hi = fin.fold(f64::NEG_INFINITY, f64::max);
            let (lo, hi) = if lo.is_finite() {
                (lo, hi)
            } else {
                (f64::NAN, f64::NAN)
            };
            out[k].0.push(lo);
            out[k].1.push(hi);
        }
    }
    (tt, out)
}

/// Lower and upper envelope of one series.
type Band = (Vec<f64>, Vec<f64>);

/// A band chart: each series drawn as its lower and upper envelope in one colour.
fn band_chart(
    path: &Path,
    title: &str,
    ylabel: &str,
    t: &[f64],
    series: &[(String, &Band)],
) -> Result<()> {
    let root = BitMapBackend::new(path, (1200, 600)).into_drawing_area();
    root.fill(&WHITE)?;
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (_, (a, b)) in series {
        for &v in a.iter().chain(b.iter()).filter(|v| v.is_finite()) {
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    if !lo.is_finite() {
        (lo, hi) = (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-12 * hi.abs().max(lo.abs()).max(1e-300));
    let t1 = t.last().copied().unwrap_or(1.0).max(1e-3);
    let mut c = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 24))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(80)
        .build_cartesian_2d(0.0..t1, (lo - pad)..(hi + pad))?;
    c.configure_mesh()
        .x_desc("t [s]")
        .y_desc(ylabel)
        .label_style(("sans-serif", 14))
        .draw()?;
    let colors = [RGBColor(230, 25, 75), RGBColor(60, 160, 75)];
    for (k, (name, (a, b))) in series.iter().enumerate() {
        let col = colors[k % colors.len()];
        for e in [a, b] {
            c.draw_series(LineSeries::new(
                t.iter()
                    .zip(e.iter())
                    .filter(|(_, v)| v.is_finite())
                    .map(|(x, y)| (*x, *y)),
                col.stroke_width(1),
            ))?;
        }
        c.draw_series(std::iter::empty::<PathElement<(f64, f64)>>())?
            .label(name.clone())
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], col.stroke_width(2)));
    }
    c.configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 13))
        .position(SeriesLabelPosition::UpperLeft)
        .draw()?;
    root.present()?;
    Ok(())
}

/// The team figures of a run's `metrics.csv` into `dir` (none without a cable team).
pub fn team_plots(m: &Metrics, dir: &Path) -> Result<usize> {
    let Some(t) = m.col("t") else {
        bail!("metrics.csv has no `t` column")
    };
    let integs: Vec<&str> = ["vi", "rk4"]
        .into_iter()
        .filter(|n| m.col(&format!("{n}_q_norm_err")).is_some())
        .collect();
    if integs.is_empty() {
        return Ok(0);
    }
    let figs = [
        (
            "energy_rel",
            "relative total-energy error (E - E0)/(m g L)",
            "",
        ),
        ("momentum_x", "linear momentum change, x", "kg m/s"),
        ("momentum_y", "linear momentum change, y", "kg m/s"),
        ("momentum_z", "linear momentum change, z", "kg m/s"),
        ("q_norm_err", "max |‖q‖ − 1| over the links", ""),
        ("orth_err", "max ‖RᵀR − I‖", ""),
        ("payload_z", "payload z (NED, down +)", "m"),
    ];
    let mut count = 0;
    for (q, title, unit) in figs {
        let cols: Vec<&[f64]> = integs
            .iter()
            .filter_map(|n| m.col(&format!("{n}_{q}")))
            .collect();
        if cols.len() != integs.len() {
            continue;
        }
        let (tt, mut env) = envelope(t, &cols, 1500);
        // The errors span many decades: constraint errors on a log scale, the rest scaled by
        // a power of ten so the axis labels stay readable.
        let log = matches!(q, "q_norm_err" | "orth_err");
        let label = if log {
            for (a, b) in &mut env {
                for v in a.iter_mut().chain(b.iter_mut()) {
                    *v = v.abs().max(1e-17).log10();
                }
            }
            "log10".to_string()
        } else {
            let m = env
                .iter()
                .flat_map(|(a, b)| a.iter().chain(b.iter()))
                .filter(|v| v.is_finite())
                .fold(0.0f64, |a, v| a.max(v.abs()));
            let k = if m > 0.0 { m.log10().floor() as i32 } else { 0 };
            if k < 0 {
                let sc = 10f64.powi(-k);
                for (a, b) in &mut env {
                    for v in a.iter_mut().chain(b.iter_mut()) {
                        *v *= sc;
                    }
                }
                format!("x 1e{k} {unit}")
            } else {
                unit.to_string()
            }
        };
        let series: Vec<(String, &Band)> = integs
            .iter()
            .zip(&env)
            .map(|(n, c)| (n.to_uppercase(), c))
            .collect();
        band_chart(&dir.join(format!("{q}.png")), title, &label, &tt, &series)?;
        count += 1;
    }
    Ok(count)
}

/// The catenary analysis's figures from its `metrics.csv`, into `run_dir/plots`.
pub fn catenary(run_dir: &Path) -> Result<usize> {
    register_font();
    let dir = run_dir.join("plots");
    std::fs::create_dir_all(&dir)?;
    let m = Metrics::load(&run_dir.join("metrics.csv"))?;
    catenary_plots(&m, &dir)
}

fn catenary_plots(m: &Metrics, dir: &Path) -> Result<usize> {
    let col = |n: &str| m.col(n).unwrap_or(&[]);
    let (case, links, x, y, z) = (col("case"), col("links"), col("x"), col("y"), col("z"));
    let (cx, cy, cz) = (col("cat_x"), col("cat_y"), col("cat_z"));
    let (s, tn, tc) = (col("arc_s"), col("tension_nlink"), col("tension_catenary"));
    // case → N → rows
    let mut groups: BTreeMap<i64, BTreeMap<i64, Vec<usize>>> = BTreeMap::new();
    for i in 0..case.len() {
        groups
            .entry(case[i] as i64)
            .or_default()
            .entry(links[i] as i64)
            .or_default()
            .push(i);
    }
    let colors = [
        RGBColor(230, 25, 75),
        RGBColor(60, 180, 75),
        RGBColor(0, 130, 200),
        RGBColor(145, 30, 180),
    ];
    let mut count = 0;
    for (ci, by_n) in &groups {
        let first = by_n.values().next().map(|v| v[0]).unwrap_or(0);
        let (x0, y0) = (x[first], y[first]);
        let horiz = |i: usize, px: f64, py: f64| {
            let _ = i;
            ((px - x0).powi(2) + (py - y0).powi(2)).sqrt()
        };
        for (kind, fname) in [
            ("shape", format!("catenary_shape_case{ci}.png")),
            ("tension", format!("catenary_tension_case{ci}.png")),
        ] {
            let path = dir.join(fname);
            let root = BitMapBackend::new(&path, (1000, 700)).into_drawing_area();
            root.fill(&WHITE)?;
            let pts = |rows: &[usize], analytic: bool| -> Vec<(f64, f64)> {
                rows.iter()
                    .map(|&i| match (kind, analytic) {
                        ("shape", false) => (horiz(i, x[i], y[i]), -z[i]),
                        ("shape", true) => (horiz(i, cx[i], cy[i]), -cz[i]),
                        (_, false) => (s[i], tn[i]),
                        (_, true) => (s[i], tc[i]),
                    })
                    .collect()
            };
            let mut all: Vec<(f64, f64)> = Vec::new();
            for rows in by_n.values() {
                all.extend(pts(rows, false));
                all.extend(pts(rows, true));
            }
            let (xl, xh) = all.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, p| {
                (a.0.min(p.0), a.1.max(p.0))
            });
            let (yl, yh) = all.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, p| {
                (a.0.min(p.1), a.1.max(p.1))
            });
            let pad = 0.05 * (yh - yl).max(1e-6);
            let mut c = ChartBuilder::on(&root)
                .caption(
                    if kind == "shape" {
                        format!("case {ci}: N-link static shape vs catenary")
                    } else {
                        format!("case {ci}: tension along the cable")
                    },
                    ("sans-serif", 24),
                )
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(70)
                .build_cartesian_2d(xl..xh.max(xl + 1e-6), (yl - pad)..(yh + pad))?;
            c.configure_mesh()
                .x_desc(if kind == "shape" {
                    "horizontal distance [m]"
                } else {
                    "arc length [m]"
                })
                .y_desc(if kind == "shape" {
                    "height [m]"
                } else {
                    "tension [N]"
                })
                .label_style(("sans-serif", 14))
                .draw()?;
            let last = by_n.values().last().cloned().unwrap_or_default();
            c.draw_series(LineSeries::new(pts(&last, true), BLACK.stroke_width(1)))?
                .label("catenary")
                .legend(|(x, y)| PathElement::new([(x, y), (x + 18, y)], BLACK));
            for (k, (n, rows)) in by_n.iter().enumerate() {
                let col = colors[k % colors.len()];
                c.draw_series(
                    pts(rows, false)
                        .into_iter()
                        .map(|p| Circle::new(p, 3, col.filled())),
                )?
                .label(format!("N = {n}"))
                .legend(move |(x, y)| Circle::new((x + 9, y), 3, col.filled()));
            }
            c.configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .label_font(("sans-serif", 13))
                .position(SeriesLabelPosition::UpperRight)
                .draw()?;
            root.present()?;
            count += 1;
        }
    }
    Ok(count)
}
