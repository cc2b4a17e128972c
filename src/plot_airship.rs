//! Airship figures for `skein plot`: the Fig. 3.36-style top view comparing two runs (calm
//! against wind) with heading markers, and the Fig. 3.37-style states (body velocities, Euler
//! angles, body rates) and inputs (motor thrusts, tilts, fin deflections) with the take-off and
//! landing mode changes marked.

use std::path::Path;

use anyhow::Result;
use plotters::prelude::*;

use crate::plot::{register_font, Metrics, COLORS};

/// Plot a run: airship runs get the airship figures, others (and mixed worlds) the generic
/// ones.
pub fn run_any(run_dir: &Path, others: &[std::path::PathBuf]) -> Result<usize> {
    let m = Metrics::load(&run_dir.join("metrics.csv"))?;
    let other = others.first().map(|p| p.as_path());
    let Some(id) = airship_id(&m) else {
        let n = crate::plot::run(run_dir)?;
        return Ok(n + crate::plot::compare(run_dir, others)?);
    };
    register_font();
    let dir = run_dir.join("plots");
    std::fs::create_dir_all(&dir)?;
    let mut runs = vec![(label(run_dir), m)];
    if let Some(o) = other {
        runs.push((label(o), Metrics::load(&o.join("metrics.csv"))?));
    }
    let name = if runs.len() > 1 {
        "trajectory_compare.png"
    } else {
        "trajectory.png"
    };
    trajectory(&runs, &id, &dir.join(name))?;
    states_inputs(&runs[0].1, &id, &dir.join("states_inputs.png"))?;
    // A world with multi-rotors as well gets their figures too.
    let vehicles = runs[0]
        .1
        .columns
        .iter()
        .filter(|c| c.ends_with(".x"))
        .count();
    let more = if vehicles > 1 {
        crate::plot::run(run_dir)?
    } else {
        0
    };
    Ok(2 + more)
}

fn label(p: &Path) -> String {
    p.file_name()
        .map_or("run".into(), |s| s.to_string_lossy().into_owned())
}

fn airship_id(m: &Metrics) -> Option<String> {
    m.columns
        .iter()
        .find_map(|c| c.strip_suffix(".mode").map(str::to_string))
}

fn range(vals: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = vals
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |a, v| {
            (a.0.min(v), a.1.max(v))
        });
    if lo.is_finite() {
        let pad = ((hi - lo) * 0.05).max(1e-3);
        (lo - pad, hi + pad)
    } else {
        (0.0, 1.0)
    }
}

/// One run's north, east, yaw and time columns.
type Track = (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>);

/// Top view (East right, North up) of every run, with an airship-shaped marker (a hull
/// outline along the heading) every 20 s.
fn trajectory(runs: &[(String, Metrics)], id: &str, path: &Path) -> Result<()> {
    let col = |m: &Metrics, q: &str| m.col(&format!("{id}.{q}")).unwrap_or(&[]).to_vec();
    let all: Vec<Track> = runs
        .iter()
        .map(|(_, m)| {
            (
                col(m, "x"),
                col(m, "y"),
                col(m, "yaw"),
                m.col("t").unwrap_or(&[]).to_vec(),
            )
        })
        .collect();
    let (x0, x1) = range(all.iter().flat_map(|r| r.0.iter().copied()));
    let (y0, y1) = range(all.iter().flat_map(|r| r.1.iter().copied()));
    // Equal scales: square the box.
    let span = (x1 - x0).max(y1 - y0) * 0.55;
    let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    let root = BitMapBackend::new(path, (1000, 1000)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut c = ChartBuilder::on(&root)
        .caption(
            "airship trajectory, top view (North up)",
            ("sans-serif", 22),
        )
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d((cy - span)..(cy + span), (cx - span)..(cx + span))?;
    c.configure_mesh()
        .x_desc("East [m]")
        .y_desc("North [m]")
        .label_style(("sans-serif", 14))
        .draw()?;
    for (k, ((name, _), (x, y, yaw, t))) in runs.iter().zip(&all).enumerate() {
        let colr = [RGBColor(0, 90, 200), RGBColor(220, 30, 30)][k % 2];
        c.draw_series(LineSeries::new(
            x.iter()
                .zip(y)
                .filter(|(a, b)| a.is_finite() && b.is_finite())
                .map(|(a, b)| (*b, *a)),
            colr.stroke_width(2),
        ))?
        .label(name.clone())
        .legend(move |(px, py)| PathElement::new([(px, py), (px + 18, py)], colr.stroke_width(2)));
        // Hull markers (drawn 4x: 42 m long), nose at the body origin, every 20 s.
        let mut next = 0.0;
        for i in 0..x.len() {
            if t[i] < next || !x[i].is_finite() {
                continue;
            }
            next = t[i] + 20.0;
            let (s, co) = yaw[i].sin_cos();
            let pt = |a: f64, b: f64| (y[i] + a * s + b * co, x[i] + a * co - b * s);
            let outline: Vec<(f64, f64)> = (0..=24)
                .map(|j| {
                    let th = std::f64::consts::TAU * j as f64 / 24.0;
                    pt(4.0 * (-5.2 + 5.2 * th.cos()), 4.0 * 1.4 * th.sin())
                })
                .collect();
            c.draw_series(std::iter::once(PathElement::new(
                outline,
                colr.stroke_width(1),
            )))?;
        }
    }
    c.configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .draw()?;
    root.present()?;
    Ok(())
}

/// Fig. 3.37: states on the left, inputs on the right.
fn states_inputs(m: &Metrics, id: &str, path: &Path) -> Result<()> {
    let t = m.col("t").unwrap_or(&[]);
    let mode = m.col(&format!("{id}.mode")).unwrap_or(&[]);
    let marks: Vec<f64> = (1..mode.len())
        .filter(|&k| mode[k] != mode[k - 1])
        .map(|k| t[k])
        .collect();
    let panels: [(&str, &str, [&str; 4]); 6] = [
        ("body air velocity", "m/s", ["u", "v", "w", ""]),
        ("motor thrust", "N", ["f_fl", "f_fr", "f_bl", "f_br"]),
        ("Euler angles", "rad", ["roll", "pitch", "yaw", ""]),
        (
            "motor tilt",
            "rad",
            ["tilt_fl", "tilt_fr", "tilt_bl", "tilt_br"],
        ),
        ("body rates", "rad/s", ["p", "q", "r", ""]),
        (
            "fin deflection",
            "rad",
            ["fin_tl", "fin_tr", "fin_bl", "fin_br"],
        ),
    ];
    let root = BitMapBackend::new(path, (1600, 1200)).into_drawing_area();
    root.fill(&WHITE)?;
    let areas = root.split_evenly((3, 2));
    let t1 = t.last().copied().unwrap_or(1.0).max(1e-3);
    for (area, (title, unit, qs)) in areas.iter().zip(panels) {
        let series: Vec<(&str, &[f64])> = qs
            .iter()
            .filter(|q| !q.is_empty())
            .filter_map(|q| m.col(&format!("{id}.{q}")).map(|c| (*q, c)))
            .collect();
        let (lo, hi) = range(series.iter().flat_map(|s| s.1.iter().copied()));
        let mut c = ChartBuilder::on(area)
            .caption(title, ("sans-serif", 20))
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(55)
            .build_cartesian_2d(0.0..t1, lo..hi)?;
        c.configure_mesh()
            .x_desc("t [s]")
            .y_desc(unit)
            .label_style(("sans-serif", 12))
            .draw()?;
        for &p in &marks {
            c.draw_series(DashedLineSeries::new(
                [(p, lo), (p, hi)],
                4,
                4,
                BLACK.mix(0.5).into(),
            ))?;
        }
        for (k, (name, s)) in series.iter().enumerate() {
            let colr = COLORS[k % COLORS.len()];
            c.draw_series(LineSeries::new(
                t.iter()
                    .zip(s.iter())
                    .filter(|(_, v)| v.is_finite())
                    .map(|(a, b)| (*a, *b)),
                colr.stroke_width(2),
            ))?
            .label(*name)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], colr.stroke_width(2)));
        }
        c.configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 12))
            .position(SeriesLabelPosition::UpperRight)
            .draw()?;
    }
    root.present()?;
    Ok(())
}
