//! `skein plot <run>`: PNG time-series figures from `metrics.csv`, one per quantity with every
//! agent overlaid (like the dissertation's Fig. 4.14–4.27), with phase changes marked.
//! Text uses an embedded DejaVu Sans, so no system fonts are needed.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Once;

use anyhow::{bail, Context, Result};
use plotters::prelude::*;
use skein_core::summary::Summary;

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

pub(crate) const COLORS: [RGBColor; 8] = [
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
    panel(
        &root,
        title,
        ylabel,
        t,
        series,
        phases,
        series.len() > 1,
        24,
    )?;
    root.present()?;
    Ok(())
}

/// One time-series panel on `area`. A series named `leader` is black; one whose name ends in
/// ` (true)` is drawn thin and pale in the colour of the series before it.
#[allow(clippy::too_many_arguments)]
fn panel<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    ylabel: &str,
    t: &[f64],
    series: &[(String, &[f64])],
    phases: &[f64],
    legend: bool,
    title_size: u32,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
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
    let mut c = ChartBuilder::on(root)
        .caption(title, ("sans-serif", title_size))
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
    let mut k = 0;
    for (name, s) in series {
        let truth = name.ends_with(" (true)");
        if !truth && name != "leader" {
            k += 1;
        }
        let base = if name == "leader" {
            BLACK
        } else {
            COLORS[(k.max(1) - 1) % COLORS.len()]
        };
        let style = if truth {
            base.mix(0.45).stroke_width(1)
        } else {
            base.stroke_width(2)
        };
        let drawn = c.draw_series(LineSeries::new(
            t.iter()
                .zip(s.iter())
                .filter(|(_, v)| v.is_finite())
                .map(|(a, b)| (*a, *b)),
            style,
        ))?;
        if !truth {
            drawn
                .label(name.clone())
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], style));
        }
    }
    if legend {
        c.configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .position(SeriesLabelPosition::UpperRight)
            .draw()?;
    }
    Ok(())
}

/// Agents in column order (`uav1`, `uav2`, …), from the `<id>.x` columns.
fn agent_ids(m: &Metrics) -> Vec<String> {
    m.columns
        .iter()
        .filter_map(|c| c.strip_suffix(".x"))
        .filter(|id| *id != "leader")
        .map(str::to_string)
        .collect()
}

/// Dissertation Fig. 4.14 layout: rows position, velocity, acceleration command; columns
/// North, East, Down; every agent overlaid, the leader in black, phase changes marked.
fn states_figure(m: &Metrics, t: &[f64], phases: &[f64], path: &Path) -> Result<bool> {
    let ids = agent_ids(m);
    if ids.is_empty() || m.col(&format!("{}.acc_x", ids[0])).is_none() {
        return Ok(false);
    }
    let root = BitMapBackend::new(path, (1800, 1200)).into_drawing_area();
    root.fill(&WHITE)?;
    let cells = root.split_evenly((3, 3));
    let rows = [
        ("position", ["x", "y", "z"], "m", true),
        ("velocity", ["vx", "vy", "vz"], "m/s", true),
        (
            "acceleration command",
            ["acc_x", "acc_y", "acc_z"],
            "m/s²",
            false,
        ),
    ];
    let axes = ["North", "East", "Down"];
    for (r, (what, cols, unit, leader)) in rows.iter().enumerate() {
        for a in 0..3 {
            let mut s: Vec<(String, &[f64])> = ids
                .iter()
                .filter_map(|id| m.col(&format!("{id}.{}", cols[a])).map(|v| (id.clone(), v)))
                .collect();
            if *leader && r == 0 {
                if let Some(l) = m.col(&format!("leader.{}", cols[a])) {
                    s.push(("leader".into(), l));
                }
            }
            panel(
                &cells[r * 3 + a],
                &format!("{what}, {}", axes[a]),
                unit,
                t,
                &s,
                phases,
                r == 0 && a == 0,
                18,
            )?;
        }
    }
    root.present()?;
    Ok(true)
}

/// ESO estimate d̂ (bold) against the true aerodynamic disturbance the world applied (pale),
/// per axis, every agent.
fn eso_figure(m: &Metrics, t: &[f64], phases: &[f64], path: &Path) -> Result<bool> {
    let ids = agent_ids(m);
    let has = |id: &String| {
        m.col(&format!("{id}.dhat_x"))
            .is_some_and(|v| v.iter().any(|x| *x != 0.0))
    };
    if ids.is_empty() || !ids.iter().any(has) {
        return Ok(false);
    }
    let root = BitMapBackend::new(path, (1600, 1200)).into_drawing_area();
    root.fill(&WHITE)?;
    let cells = root.split_evenly((3, 1));
    for (a, axis) in ["x", "y", "z"].iter().enumerate() {
        let mut s: Vec<(String, &[f64])> = Vec::new();
        for id in &ids {
            if let (Some(d), Some(tr)) = (
                m.col(&format!("{id}.dhat_{axis}")),
                m.col(&format!("{id}.dtrue_{axis}")),
            ) {
                s.push((id.clone(), d));
                s.push((format!("{id} (true)"), tr));
            }
        }
        panel(
            &cells[a],
            &format!(
                "ESO estimate d̂ (bold) vs true disturbance (pale), {}",
                ["North", "East", "Down"][a]
            ),
            "m/s²",
            t,
            &s,
            phases,
            a == 0,
            18,
        )?;
    }
    root.present()?;
    Ok(true)
}

/// 3-D trajectories (North, East, Up), like the dissertation's Fig. 4.15.
fn trajectories_3d(m: &Metrics, path: &Path) -> Result<bool> {
    let mut ids = agent_ids(m);
    if m.col("leader.x").is_some() {
        ids.push("leader".into());
    }
    let mut paths = Vec::new();
    for id in &ids {
        if let (Some(x), Some(y), Some(z)) = (
            m.col(&format!("{id}.x")),
            m.col(&format!("{id}.y")),
            m.col(&format!("{id}.z")),
        ) {
            paths.push((id.clone(), x, y, z));
        }
    }
    if paths.is_empty() {
        return Ok(false);
    }
    let range = |axis: usize, neg: bool| {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for p in &paths {
            let col = [p.1, p.2, p.3][axis];
            for &v in col.iter().filter(|v| v.is_finite()) {
                let v = if neg { -v } else { v };
                lo = lo.min(v);
                hi = hi.max(v);
            }
        }
        (lo - 1.0)..(hi + 1.0)
    };
    let (xr, yr, zr) = (range(0, false), range(1, false), range(2, true));
    let root = BitMapBackend::new(path, (1400, 1000)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut c = ChartBuilder::on(&root)
        .caption("trajectories (North, East, Up)", ("sans-serif", 22))
        .margin(20)
        .build_cartesian_3d(yr, zr, xr)?;
    c.with_projection(|mut p| {
        p.pitch = 0.35;
        p.yaw = 0.6;
        p.scale = 0.85;
        p.into_matrix()
    });
    c.configure_axes().label_style(("sans-serif", 13)).draw()?;
    for (k, (name, x, y, z)) in paths.iter().enumerate() {
        let col = if name == "leader" || name == "payload desired" {
            BLACK
        } else {
            COLORS[k % COLORS.len()]
        };
        c.draw_series(LineSeries::new(
            x.iter()
                .zip(y.iter())
                .zip(z.iter())
                .filter(|((a, b), c)| a.is_finite() && b.is_finite() && c.is_finite())
                .step_by(5)
                .map(|((a, b), c)| (*b, -*c, *a)),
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

/// Write every plot; returns how many files were written.
pub fn run(run_dir: &Path) -> Result<usize> {
    // A run folder without a readable summary (a run still going, a crashed world) is
    // plotted as a flight.
    let analysis = Summary::read(&run_dir.join("summary.toml"))
        .is_ok_and(|s| s.analysis.as_deref() == Some("catenary"));
    if analysis {
        return crate::plot_cable::catenary(run_dir);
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
                // Integrator-copy columns (`vi_…`, `rk4_…`) get the cable figures below.
                let copy = c.starts_with("vi_") || c.starts_with("rk4_");
                if !matches!(c.as_str(), "tick" | "t" | "phase")
                    && !c.starts_with("leader.")
                    && !copy
                {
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
    if trajectories_3d(&m, &dir.join("trajectories_3d.png"))? {
        count += 1;
    }
    if states_figure(&m, t, &phases, &dir.join("formation_states.png"))? {
        count += 1;
    }
    if eso_figure(&m, t, &phases, &dir.join("eso.png"))? {
        count += 1;
    }
    count += crate::plot_cable::team_plots(&m, &dir)?;
    // A suspended payload against its desired trajectory, per axis (Fig. 4.6).
    for ax in ["x", "y", "z"] {
        if let (Some(a), Some(d)) = (
            m.col(&format!("vi_payload_{ax}")),
            m.col(&format!("payload_{ax}d")),
        ) {
            chart(
                &dir.join(format!("payload_tracking_{ax}.png")),
                &format!("payload {ax} and its desired trajectory (NED)"),
                "m",
                t,
                &[("payload".into(), a), ("desired".into(), d)],
                &phases,
            )?;
            count += 1;
        }
    }
    Ok(count)
}

/// Runs overlaid, one figure per quantity they share (like Fig. 3.3–3.6 for the LQ cases
/// and Fig. 4.6–4.9 for the coop4 methods): the swing and effort metrics, the payload's
/// errors, and each vehicle's cable RMS(ω) and rotor RMS, each run in its own colour.
pub fn compare(run_dir: &Path, others: &[std::path::PathBuf]) -> Result<usize> {
    if others.is_empty() {
        return Ok(0);
    }
    register_font();
    let dirs: Vec<&Path> = std::iter::once(run_dir)
        .chain(others.iter().map(|p| p.as_path()))
        .collect();
    let runs: Vec<(String, Metrics)> = dirs
        .iter()
        .map(|d| {
            let name = d
                .file_name()
                .map_or("run".into(), |s| s.to_string_lossy().into_owned());
            Metrics::load(&d.join("metrics.csv")).map(|m| (name, m))
        })
        .collect::<Result<_>>()?;
    let dir = run_dir.join("plots");
    std::fs::create_dir_all(&dir)?;
    let mut cols: Vec<String> = [
        "c_xi",
        "c_omega_rpm",
        "payload_err_h",
        "payload_err_v",
        "payload_psi",
        "formation_error_max",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    for c in &runs[0].1.columns {
        if c.ends_with(".cable_rms_w") || c.ends_with(".rotor_rms") || c.ends_with(".roll") {
            cols.push(c.clone());
        }
    }
    let mut count = 0;
    for c in &cols {
        if !runs.iter().all(|(_, m)| m.col(c).is_some()) {
            continue;
        }
        // The runs share a time base only if they were sampled alike: plot each on its own t.
        let file = dir.join(format!("compare_{}.png", c.replace('.', "_")));
        let root = BitMapBackend::new(&file, (1200, 600)).into_drawing_area();
        root.fill(&WHITE)?;
        let (mut t0, mut t1, mut y0, mut y1) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for (_, m) in &runs {
            let (Some(t), Some(y)) = (m.col("t"), m.col(c)) else {
                continue;
            };
            for (a, b) in t
                .iter()
                .zip(y)
                .filter(|(a, b)| a.is_finite() && b.is_finite())
            {
                t0 = t0.min(*a);
                t1 = t1.max(*a);
                y0 = y0.min(*b);
                y1 = y1.max(*b);
            }
        }
        if t1.partial_cmp(&t0) != Some(std::cmp::Ordering::Greater) || !y0.is_finite() {
            continue;
        }
        let pad = 0.05 * (y1 - y0).max(1e-12);
        let mut ch = ChartBuilder::on(&root)
            .caption(
                format!(
                    "{c}: {}",
                    runs.iter()
                        .map(|r| r.0.as_str())
                        .collect::<Vec<_>>()
                        .join(" vs ")
                ),
                ("sans-serif", 20),
            )
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(70)
            .build_cartesian_2d(t0..t1, (y0 - pad)..(y1 + pad))?;
        ch.configure_mesh()
            .x_desc("t [s]")
            .label_style(("sans-serif", 14))
            .draw()?;
        for (k, (name, m)) in runs.iter().enumerate() {
            let (Some(t), Some(y)) = (m.col("t"), m.col(c)) else {
                continue;
            };
            let col = COLORS[k % COLORS.len()];
            ch.draw_series(LineSeries::new(
                t.iter()
                    .zip(y)
                    .filter(|(a, b)| a.is_finite() && b.is_finite())
                    .map(|(a, b)| (*a, *b)),
                col.stroke_width(2),
            ))?
            .label(name.clone())
            .legend(move |(px, py)| {
                PathElement::new([(px, py), (px + 18, py)], col.stroke_width(2))
            });
        }
        ch.configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .draw()?;
        root.present()?;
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
    // A suspended payload: its path and the desired one (Fig. 3.9, 4.5).
    for (name, xc, yc) in [
        ("payload", "vi_payload_x", "vi_payload_y"),
        ("payload desired", "payload_xd", "payload_yd"),
    ] {
        if let (Some(x), Some(y)) = (m.col(xc), m.col(yc)) {
            paths.push((name.to_string(), x, y));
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
        let col = if name == "leader" || name == "payload desired" {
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
