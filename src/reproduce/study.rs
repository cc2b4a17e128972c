//! The topology study's statistics: per case (one graph), the settle time and ∫e_max dt over
//! its seeds against the graph's λ_min(L+G), Fiedler value and VolG; Kendall's τ between each
//! measure and the speed; the study's table, figure and summary.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use anyhow::Result;
use skein_core::summary::Summary;

use super::claims::StudySpec;
use super::stem;

struct Case {
    name: String,
    settle: Vec<f64>,
    iae: Vec<f64>,
    lambda: f64,
    fiedler: f64,
    vol: f64,
}

fn mean_sd(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let m = v.iter().sum::<f64>() / n;
    let var = if v.len() > 1 {
        v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)
    } else {
        0.0
    };
    (m, var.sqrt())
}

/// Kendall's τ between two sequences (ties count neither way).
fn kendall(a: &[f64], b: &[f64]) -> f64 {
    let (mut c, mut d) = (0.0, 0.0);
    for i in 0..a.len() {
        for j in i + 1..a.len() {
            let s = (a[i] - a[j]) * (b[i] - b[j]);
            if s > 0.0 {
                c += 1.0;
            } else if s < 0.0 {
                d += 1.0;
            }
        }
    }
    let n = a.len() as f64;
    (c - d) / (n * (n - 1.0) / 2.0)
}

/// One study from its seeds' summaries (`<study>/<case>/seed-<k>`): its summary (per-case
/// means, spreads and graph measures, the τs) and its Markdown section with its figure.
pub fn study(
    s: &StudySpec,
    sums: &BTreeMap<String, Summary>,
    out: &Path,
) -> Result<(Summary, String)> {
    let mut cases = Vec::new();
    for p in &s.scenarios {
        let case = stem(p);
        let mut c = Case {
            name: case.clone(),
            settle: Vec::new(),
            iae: Vec::new(),
            lambda: f64::NAN,
            fiedler: f64::NAN,
            vol: f64::NAN,
        };
        let prefix = format!("{}/{case}/seed-", s.name);
        for sum in sums
            .iter()
            .filter(|(n, _)| n.starts_with(&prefix))
            .map(|(_, v)| v)
        {
            // The first such name in sorted order, should the phase have more than one.
            let get = |suffix: &str| {
                sum.metrics
                    .iter()
                    .filter(|(k, _)| k.starts_with("phase0_") && k.ends_with(suffix))
                    .min_by(|a, b| a.0.cmp(&b.0))
                    .map(|(_, v)| *v)
            };
            // A seed that never settled has no settle time (NaN): its case's mean is NaN, and a
            // claim on it has no data.
            c.settle.push(get("_settle_s").unwrap_or(f64::NAN));
            c.iae.push(get("_iae_max_ms").unwrap_or(f64::NAN));
            c.lambda = get("_lambda_min_lg").unwrap_or(f64::NAN);
            c.fiedler = get("_fiedler").unwrap_or(f64::NAN);
            c.vol = get("_vol").unwrap_or(f64::NAN);
        }
        cases.push(c);
    }
    let mut m = Summary::default();
    let mut md = format!(
        "\n### `{}`: {}\n\n",
        s.name,
        s.scenarios
            .iter()
            .map(|p| format!("`{}`", p.display()))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let _ = writeln!(
        md,
        "| graph | λ_min(L+G) | Fiedler λ₂ | VolG | settle, s (mean ± sd) | ∫e_max dt, m s (mean ± sd) | seeds |\n|---|---|---|---|---|---|---|"
    );
    let mut settle_means = Vec::new();
    let mut iae_means = Vec::new();
    for c in &cases {
        let (sm, ss) = mean_sd(&c.settle);
        let (im, is) = mean_sd(&c.iae);
        settle_means.push(sm);
        iae_means.push(im);
        for (k, v) in [
            ("settle_mean_s", sm),
            ("settle_sd_s", ss),
            (
                "settle_max_s",
                c.settle.iter().copied().fold(f64::NAN, f64::max),
            ),
            ("iae_mean_ms", im),
            ("iae_sd_ms", is),
            ("lambda_min_lg", c.lambda),
            ("fiedler", c.fiedler),
            ("vol", c.vol),
            ("seeds", c.settle.len() as f64),
        ] {
            m.set_metric(&format!("{}_{k}", c.name), v);
        }
        let _ = writeln!(
            md,
            "| {} | {:.4} | {:.4} | {:.0} | {:.1} ± {:.1} | {:.1} ± {:.1} | {} |",
            c.name,
            c.lambda,
            c.fiedler,
            c.vol,
            sm,
            ss,
            im,
            is,
            c.settle.len()
        );
    }
    // Rank agreement of the speed (−settle, −∫e) with each measure: τ = 1 when the measure
    // orders the graphs exactly as their convergence does.
    let neg = |v: &[f64]| v.iter().map(|x| -x).collect::<Vec<_>>();
    let measures: [(&str, Vec<f64>); 3] = [
        ("lambda", cases.iter().map(|c| c.lambda).collect()),
        ("fiedler", cases.iter().map(|c| c.fiedler).collect()),
        ("vol", cases.iter().map(|c| c.vol).collect()),
    ];
    let _ = writeln!(
        md,
        "\nKendall's τ between each measure and the speed (τ = 1: the measure orders the graphs as their convergence does):\n\n| measure | τ, settle time | τ, ∫e_max dt |\n|---|---|---|"
    );
    for (k, v) in &measures {
        let ts = kendall(v, &neg(&settle_means));
        let ti = kendall(v, &neg(&iae_means));
        m.set_metric(&format!("tau_settle_{k}"), ts);
        m.set_metric(&format!("tau_iae_{k}"), ti);
        let label = match *k {
            "lambda" => "λ_min(L+G)",
            "fiedler" => "Fiedler λ₂",
            _ => "VolG",
        };
        let _ = writeln!(md, "| {label} | {ts:.2} | {ti:.2} |");
    }
    let mut order: Vec<(f64, &str)> = settle_means
        .iter()
        .zip(&cases)
        .map(|(s, c)| (*s, c.name.as_str()))
        .collect();
    order.sort_by(|a, b| a.0.total_cmp(&b.0));
    let _ = writeln!(
        md,
        "\nMeasured order, fastest first (mean settle time): {}.",
        order
            .iter()
            .map(|(_, n)| *n)
            .collect::<Vec<_>>()
            .join(" < ")
    );
    if !s.conclusion.is_empty() {
        let _ = writeln!(md, "\n{}", s.conclusion.trim());
    }
    let fig = out.join("figures").join(format!("{}.png", s.name));
    std::fs::create_dir_all(out.join("figures"))?;
    let title = format!(
        "{}: settle time and ∫e_max dt per seed (dots) against each graph measure",
        s.name
    );
    if let Err(e) = study_plot(&cases, &title, &fig) {
        tracing::warn!("study plot: {e:#}");
    } else {
        let _ = writeln!(md, "\n![{}](figures/{}.png)", s.name, s.name);
    }
    Ok((m, md))
}

fn study_plot(cases: &[Case], title: &str, path: &Path) -> Result<()> {
    use plotters::prelude::*;
    crate::plot::register_font();
    let root = BitMapBackend::new(path, (1500, 940)).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(title, ("sans-serif", 22))?;
    let panels = root.split_evenly((2, 3));
    type X = fn(&Case) -> f64;
    type Y = fn(&Case) -> Vec<f64>;
    let xs: [(&str, X); 3] = [
        ("λ_min(L+G)", |c| c.lambda),
        ("Fiedler value λ₂", |c| c.fiedler),
        ("VolG", |c| c.vol),
    ];
    let ys: [(&str, Y); 2] = [
        ("settle time, s", |c| c.settle.clone()),
        ("∫ e_max dt, m s", |c| c.iae.clone()),
    ];
    for (row, (ylabel, yf)) in ys.iter().enumerate() {
        for (col, (xlabel, xf)) in xs.iter().enumerate() {
            let area = &panels[row * 3 + col];
            let pts: Vec<(f64, f64, &str)> = cases
                .iter()
                .flat_map(|c| {
                    let x = xf(c);
                    yf(c).into_iter().map(move |y| (x, y, c.name.as_str()))
                })
                .filter(|p| p.0.is_finite() && p.1.is_finite() && p.0 > 0.0)
                .collect();
            if pts.is_empty() {
                continue;
            }
            let (x0, x1) = pts
                .iter()
                .fold((f64::INFINITY, 0.0f64), |a, p| (a.0.min(p.0), a.1.max(p.0)));
            let y1 = pts.iter().map(|p| p.1).fold(0.0, f64::max) * 1.15;
            let mut ch = ChartBuilder::on(area)
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(60)
                .build_cartesian_2d((x0 * 0.7..x1 * 1.4).log_scale(), 0.0..y1.max(1e-9))?;
            ch.configure_mesh()
                .x_label_formatter(&|x| {
                    if *x >= 10.0 {
                        format!("{x:.0}")
                    } else if *x >= 1.0 {
                        format!("{x:.1}")
                    } else {
                        format!("{x:.2}")
                    }
                })
                .x_desc(*xlabel)
                .y_desc(*ylabel)
                .label_style(("sans-serif", 14))
                .draw()?;
            ch.draw_series(
                pts.iter()
                    .map(|p| Circle::new((p.0, p.1), 4, BLUE.mix(0.6).filled())),
            )?;
            for c in cases {
                let x = xf(c);
                let (m, _) = mean_sd(&yf(c));
                if x.is_finite() && m.is_finite() && x > 0.0 {
                    ch.draw_series(std::iter::once(Text::new(
                        c.name.clone(),
                        (x * 1.05, m),
                        ("sans-serif", 14),
                    )))?;
                }
            }
        }
    }
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kendall_tau_counts_concordant_pairs() {
        assert_eq!(kendall(&[1.0, 2.0, 3.0], &[10.0, 20.0, 30.0]), 1.0);
        assert_eq!(kendall(&[1.0, 2.0, 3.0], &[3.0, 2.0, 1.0]), -1.0);
        assert!((kendall(&[1.0, 2.0, 3.0], &[1.0, 3.0, 2.0]) - 1.0 / 3.0).abs() < 1e-12);
    }
}
