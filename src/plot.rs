//! `skein plot <run>`: PNG time-series figures from `metrics.csv`, one per quantity with every
//! agent overlaid (like the dissertation's Fig. 4.14–4.27), with phase changes marked.
//! Text uses an embedded DejaVu Sans, so no system fonts are needed.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Once;

use anyhow::{bail, Context, Result};
use plotters::prelude::*;

static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

pub(crate) fn register_font() {
    REGISTER.call_once(|| {
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// Parsed `metrics.csv`: column name → values.
pub struct Metrics {
    pub columns: Vec<String>,
    pub data: Vec<Vec<f64>>,
}

impl Metrics {
    pub fn load(path: &Path) -> Result<Self> {
        let text =
            std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        let mut lines = text.lines();
        let header = lines
            .next()
            .with_context(|| format!("{} is empty", path.display()))?;
        let columns: Vec<String> = header.split(',').map(str::to_string).collect();
        let mut data = vec![Vec::new(); columns.len()];
        for (n, line) in lines.enumerate() {
            let vals: Vec<&str> = line.split(',').collect();
            if vals.len() != columns.len() {
                // A run killed mid-write can leave a partial last line: stop there.
                tracing::warn!(
                    "{}:{}: {} fields, expected {}; ignoring the rest",
                    path.display(),
                    n + 2,
                    vals.len(),
                    columns.len()
                );
                break;
            }
            for (c, v) in vals.iter().enumerate() {
                data[c].push(v.parse().unwrap_or(f64::NAN));
            }
        }
        Ok(Self { columns, data })
    }

    pub fn col(&self, name: &str) -> Option<&[f64]> {
        self.columns
            .iter()
            .position(|c| c == name)
            .map(|i| self.data[i].as_slice())
    }
}

const COLORS: [RGBColor; 8] = [
    RGBColor(230, 25, 75),
    RGBColor(60, 180, 75),
    RGBColor(200, 170, 0),
    RGBColor(0, 130, 200),
    RGBColor(245, 130, 48),
    RGBColor(145, 30, 180),
    RGBColor(0, 160, 160),
    RGBColor(240, 50, 230),
];

fn chart(
    path: &Path,
    title: &str,
    ylabel: &str,
    t: &[f64],
    series: &[(String, &[f64])],
    phases: &[f64],
) -> Result<()> {
    let root = BitMapBackend::new(path, (1200, 600)).into_drawing_area();
    root.fill(&WHITE)?;
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (_, s) in series {
        for &v in s.iter().filter(|v| v.is_finite()) {
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    if !lo.is_finite() {
        lo = 0.0;
        hi = 1.0;
    }
    let pad = ((hi - lo) * 0.05).max(1e-3);
    let t1 = t.last().copied().unwrap_or(1.0).max(1e-3);
    let mut c = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 24))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..t1, (lo - pad)..(hi + pad))?;
    c.configure_mesh()
        .x_desc("t [s]")
        .y_desc(ylabel)
        .label_style(("sans-serif", 14))
        .draw()?;
    for &p in phases {
        c.draw_series(LineSeries::new(
            [(p, lo - pad), (p, hi + pad)],
            BLACK.mix(0.3),
        ))?;
    }
    for (k, (name, s)) in series.iter().enumerate() {
        let col = if name == "leader" {
            BLACK
        } else {
            COLORS[k % COLORS.len()]
        };
        c.draw_series(LineSeries::new(
            t.iter()
                .zip(s.iter())
                .filter(|(_, v)| v.is_finite())
                .map(|(a, b)| (*a, *b)),
            col.stroke_width(2),
        ))?
        .label(name.clone())
        .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], col.stroke_width(2)));
    }
    if series.len() > 1 {
        c.configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .position(SeriesLabelPosition::UpperRight)
            .draw()?;
    }
    root.present()?;
    Ok(())
}

/// Write every plot; returns how many files were written.
pub fn run(run_dir: &Path) -> Result<usize> {
    if crate::plot_cable::is_cable_run(run_dir) {
        return crate::plot_cable::run(run_dir);
    }
    register_font();
    let m = Metrics::load(&run_dir.join("metrics.csv"))?;
    let Some(t) = m.col("t") else {
        bail!("metrics.csv has no `t` column")
    };
    let dir = run_dir.join("plots");
    std::fs::create_dir_all(&dir)?;
    let phases: Vec<f64> = m
        .col("phase")
        .map(|p| {
            (1..p.len())
                .filter(|&k| p[k] != p[k - 1])
                .map(|k| t[k])
                .collect()
        })
        .unwrap_or_default();
    // Group per-agent columns `<id>.<quantity>` by quantity.
    let mut groups: BTreeMap<String, Vec<(String, &[f64])>> = BTreeMap::new();
    let mut singles = Vec::new();
    for (i, c) in m.columns.iter().enumerate() {
        match c.split_once('.') {
            Some((id, q)) if id != "leader" => groups
                .entry(q.to_string())
                .or_default()
                .push((id.to_string(), &m.data[i])),
            _ => {
                if !matches!(c.as_str(), "tick" | "t" | "phase") && !c.starts_with("leader.") {
                    singles.push((c.clone(), &m.data[i][..]));
                }
            }
        }
    }
    let mut count = 0;
    let unit = |q: &str| match q {
        "x" | "y" | "z" | "formation_error" => "m",
        "vx" | "vy" | "vz" => "m/s",
        "roll" | "pitch" | "yaw" => "rad",
        "rpm_mean" => "rpm",
        _ => "",
    };
    for (q, series) in &groups {
        let mut s = series.clone();
        if q == "x" || q == "y" || q == "z" {
            if let Some(l) = m.col(&format!("leader.{q}")) {
                s.push(("leader".into(), l));
            }
        }
        chart(
            &dir.join(format!("{q}.png")),
            &format!("{q} per agent (NED)"),
            unit(q),
            t,
            &s,
            &phases,
        )?;
        count += 1;
    }
    for (name, s) in singles {
        let u = if name.contains("error") || name.contains("altitude") {
            "m"
        } else {
            ""
        };
        chart(
            &dir.join(format!("{name}.png")),
            &name,
            u,
            t,
            &[(name.clone(), s)],
            &phases,
        )?;
        count += 1;
    }
    if trajectories(&m, &dir.join("trajectories_xy.png"))? {
        count += 1;
    }
    Ok(count)
}

/// Top view of every vehicle's path (East right, North up), with the leader, like the
/// dissertation's 3-D trajectory figures seen from above.
fn trajectories(m: &Metrics, path: &Path) -> Result<bool> {
    let mut paths: Vec<(String, &[f64], &[f64])> = Vec::new();
    for c in &m.columns {
        if let Some(id) = c.strip_suffix(".x") {
            if let (Some(x), Some(y)) = (m.col(c), m.col(&format!("{id}.y"))) {
                paths.push((id.to_string(), x, y));
            }
        }
    }
    if paths.is_empty() {
        return Ok(false);
    }
    let finite = |v: &[f64]| {
        v.iter()
            .copied()
            .filter(|a| a.is_finite())
            .collect::<Vec<_>>()
    };
    let all_x: Vec<f64> = paths.iter().flat_map(|p| finite(p.1)).collect();
    let all_y: Vec<f64> = paths.iter().flat_map(|p| finite(p.2)).collect();
    let (x0, x1) = all_x
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |a, &v| {
            (a.0.min(v), a.1.max(v))
        });
    let (y0, y1) = all_y
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |a, &v| {
            (a.0.min(v), a.1.max(v))
        });
    let pad = 1.0;
    let root = BitMapBackend::new(path, (1000, 1000)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut c = ChartBuilder::on(&root)
        .caption(
            "trajectories, top view (NED: North up, East right)",
            ("sans-serif", 22),
        )
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d((y0 - pad)..(y1 + pad), (x0 - pad)..(x1 + pad))?;
    c.configure_mesh()
        .x_desc("East y [m]")
        .y_desc("North x [m]")
        .label_style(("sans-serif", 14))
        .draw()?;
    for (k, (name, x, y)) in paths.iter().enumerate() {
        let col = if name == "leader" {
            BLACK
        } else {
            COLORS[k % COLORS.len()]
        };
        c.draw_series(LineSeries::new(
            x.iter()
                .zip(y.iter())
                .filter(|(a, b)| a.is_finite() && b.is_finite())
                .map(|(a, b)| (*b, *a)),
            col.stroke_width(2),
        ))?
        .label(name.clone())
        .legend(move |(px, py)| PathElement::new([(px, py), (px + 18, py)], col.stroke_width(2)));
    }
    c.configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 13))
        .draw()?;
    root.present()?;
    Ok(true)
}
