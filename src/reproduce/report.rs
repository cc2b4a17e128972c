//! `REPRODUCTION.md`: the verdict line, the claims table, the topology study, every
//! criterion of every run against what it measured (with the scenario file's reason for a
//! limit far from it), the figure gallery and the runs.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;
use std::process::Command;

use anyhow::Result;
use skein_core::summary::{criterion_reasons, Op, Summary};

use super::claims::ClaimsFile;
use super::jobs::Done;
use super::judge::{tally, ClaimRow, Verdict};

/// What the report is written from.
pub struct Ctx<'a> {
    pub cf: &'a ClaimsFile,
    pub root: &'a Path,
    pub mode: &'a str,
    pub jobs_n: usize,
    pub rows: &'a [ClaimRow],
    pub results: &'a BTreeMap<String, Done>,
    pub summaries: &'a BTreeMap<String, Summary>,
    pub durations: &'a BTreeMap<String, f64>,
    pub study_md: &'a str,
    pub wall_s: f64,
}

/// The report folder, and the figures the report shows (copied into it).
pub struct Report<'a> {
    pub out: &'a Path,
    pub figures: Vec<String>,
}

/// A figure under the report folder, copied into `figures/` (so the report's folder holds
/// every image it shows, without the run folders); its path relative to the report.
fn figure(out: &Path, rel: &str) -> Option<String> {
    let src = out.join(rel);
    if !src.is_file() {
        return None;
    }
    if rel.starts_with("figures/") {
        return Some(rel.to_string());
    }
    let flat = rel
        .trim_start_matches("runs/")
        .replace("/plots/", "--")
        .replace('/', "--");
    let dst = out.join("figures").join(&flat);
    std::fs::copy(&src, &dst).ok()?;
    Some(format!("figures/{flat}"))
}

fn fmt(v: f64) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    let a = v.abs();
    if a != 0.0 && !(1e-3..1e5).contains(&a) {
        format!("{v:.3e}")
    } else if a >= 100.0 {
        format!("{v:.1}")
    } else {
        format!("{v:.4}")
    }
}

fn cell(s: &str) -> String {
    s.replace('|', "\\|").replace('\n', " ")
}

impl Report<'_> {
    /// The whole report, in Markdown; figures it shows are copied into `figures/`.
    pub fn write(&mut self, c: &Ctx) -> Result<String> {
        let mut md = String::new();
        intro(c, &mut md);
        self.claims(c, &mut md);
        if !c.study_md.is_empty() {
            let _ = writeln!(
                md,
                "\n## Topology-convergence study (Fig. 4.21, SPEC §5.11)\n\n\
                 The same circle of 8 F450s, the same gains and the same hovering leader under each \
                 of the five graphs held fixed; each vehicle starts a set distance from its slot in a \
                 direction drawn from the seed, the same draw under every graph (`scenarios/topology/`: \
                 the linear regime, 0.5 m and no saturation; scenario 2's saturated errors, 2 m). \
                 Settle time: the worst agent's error stays within the band of its steady value \
                 from then on; ∫e_max dt: the worst agent's error integrated over the run.\n"
            );
            md.push_str(c.study_md);
        }
        Self::criteria(c, &mut md);
        self.gallery(c, &mut md);
        runs(c, &mut md);
        Ok(md)
    }

    /// One row per claim: what the dissertation says, what Skein measured, the verdict.
    fn claims(&self, c: &Ctx, md: &mut String) {
        let _ = writeln!(
            md,
            "## Claims\n\n| # | section | figure | the dissertation says | Skein measured | agrees | figure | run |\n|---|---|---|---|---|---|---|---|"
        );
        for (k, (cl, r)) in c.cf.claims.iter().zip(c.rows).enumerate() {
            let measured = {
                let mut s = r
                    .values
                    .iter()
                    .map(|(n, v)| format!("`{n}` = {}", fmt(*v)))
                    .collect::<Vec<_>>()
                    .join("<br>");
                let _ = write!(s, "<br>*holds if* `{}`", cl.holds.trim());
                if !cl.note.is_empty() {
                    let _ = write!(s, "<br>{}", cl.note);
                }
                s
            };
            let verdict = match r.verdict {
                Verdict::Agrees => "**yes**".to_string(),
                Verdict::Disagrees => format!(
                    "**no** — {}",
                    if cl.reason.is_empty() {
                        "(no reason recorded)"
                    } else {
                        &cl.reason
                    }
                ),
                Verdict::NoData => format!(
                    "**no data**{}",
                    r.error
                        .as_ref()
                        .map(|e| format!(" ({e})"))
                        .unwrap_or_default()
                ),
            };
            let fig = (!cl.plot.is_empty())
                .then(|| figure(self.out, &cl.plot))
                .flatten()
                .map(|p| format!("[png]({p})"))
                .unwrap_or_default();
            let runs: Vec<String> = {
                let mut v: Vec<String> = r
                    .values
                    .iter()
                    .filter_map(|(n, _)| n.split_once(':').map(|x| x.0.to_string()))
                    .collect();
                let mut seen = Vec::new();
                v.retain(|n| {
                    let new = !seen.contains(n);
                    if new {
                        seen.push(n.clone());
                    }
                    new
                });
                v.iter().map(|n| format!("[{n}](runs/{n}/)")).collect()
            };
            let _ = writeln!(
                md,
                "| {} `{}` | {} | {} | {} | {} | {} | {} | {} |",
                k + 1,
                cl.id,
                cell(&cl.section),
                cell(&cl.figure),
                cell(&cl.says),
                cell(&measured),
                cell(&verdict),
                fig,
                runs.join(" ")
            );
        }
    }

    /// The dissertation's figures next to Skein's.
    fn gallery(&mut self, c: &Ctx, md: &mut String) {
        let _ = writeln!(
            md,
            "\n## Figures\n\nThe dissertation's figures cannot be reproduced here as images (its text is all \
             this repository has); each entry gives its number, its caption and what it shows, \
             next to Skein's figure of the same quantity.\n"
        );
        for f in &c.cf.figures {
            let img = figure(self.out, &f.png);
            let _ = writeln!(
                md,
                "### {} — {}\n\n*Dissertation:* {}\n\n{}\n",
                f.number,
                f.caption,
                f.shows,
                img.as_ref()
                    .map(|p| format!("![{}]({p})", f.number))
                    .unwrap_or_else(|| format!("*(Skein's figure `{}` was not written)*", f.png))
            );
            self.figures.extend(img);
        }
    }

    /// Every criterion of every run against what it measured; a limit more than 3× from the
    /// value shows its reason or is flagged as having none.
    fn criteria(c: &Ctx, md: &mut String) {
        let mut rows = String::new();
        let (mut n, mut loose, mut loose_reasoned) = (0, 0, 0);
        let mut unreasoned = Vec::new();
        let run_table: &[&str] = &["criteria"];
        let batch_table: &[&str] = &["batch", "criteria"];
        let sources =
            c.cf.runs
                .iter()
                .map(|r| (&r.name, &r.scenario, run_table))
                .chain(
                    c.cf.batches
                        .iter()
                        .map(|b| (&b.name, &b.scenario, batch_table)),
                );
        for (name, scn, table) in sources {
            let Some(sum) = c.summaries.get(name) else {
                continue;
            };
            // A summary written before criteria carried their reasons (a run kept by
            // --resume): the scenario file's, found the same way.
            let mut from_file: Option<BTreeMap<String, String>> = None;
            for cr in &sum.criteria {
                n += 1;
                let reason = cr.reason.clone().unwrap_or_else(|| {
                    from_file
                        .get_or_insert_with(|| {
                            std::fs::read_to_string(c.root.join(scn))
                                .map(|src| criterion_reasons(&src, table))
                                .unwrap_or_default()
                        })
                        .get(&cr.name)
                        .cloned()
                        .unwrap_or_default()
                });
                let (v, l, crit) = (cr.value, cr.limit, &cr.name);
                let ratio = l / v;
                // How far the limit is from what was measured, ≥ 1 for a pass either way.
                let slack = match cr.op {
                    _ if !(v > 0.0 && l > 0.0) => f64::NAN,
                    Some(Op::Min) => v / l,
                    Some(Op::Max) => l / v,
                    None => (l / v).max(v / l),
                };
                let is_loose = cr.pass && slack > 3.0;
                let flag = if is_loose {
                    loose += 1;
                    if reason.is_empty() {
                        unreasoned.push(format!("{name}: {crit}"));
                        "**> 3×, no reason**".to_string()
                    } else {
                        loose_reasoned += 1;
                        "> 3×".to_string()
                    }
                } else if !cr.pass {
                    "**fails**".into()
                } else {
                    String::new()
                };
                let _ = writeln!(
                    rows,
                    "| {name} | {crit} | {} | {} {} | {} | {} | {} |",
                    fmt(v),
                    cr.op.map_or("", Op::as_str),
                    fmt(l),
                    if ratio.is_finite() {
                        fmt(ratio)
                    } else {
                        "—".into()
                    },
                    flag,
                    if is_loose {
                        cell(&reason)
                    } else {
                        String::new()
                    }
                );
            }
        }
        let _ = writeln!(
            md,
            "\n## Criteria against what was measured\n\n\
             {n} criteria. {loose} have a limit more than 3× from the measured value (limit / value for a \
             maximum, value / limit for a minimum; criteria at zero, such as counts that must stay 0 and \
             margins that must stay ≥ 0, have no ratio); {loose_reasoned} of them give their reason in \
             the scenario file (shown), {} do not{}.\n",
            loose - loose_reasoned,
            if unreasoned.is_empty() {
                String::new()
            } else {
                format!(": {}", unreasoned.join(", "))
            }
        );
        let _ = writeln!(
            md,
            "<details><summary>every criterion</summary>\n\n| run | criterion | value | limit | limit / value | | the scenario file's reason (> 3× only) |\n|---|---|---|---|---|---|---|\n{rows}\n</details>"
        );
    }
}

/// The runs: scenario, flight time, exit code, wall time; the study runs in one line.
fn runs(c: &Ctx, md: &mut String) {
    let _ = writeln!(
        md,
        "\n## Runs\n\n| run | scenario | flight s | exit | wall s |\n|---|---|---|---|---|"
    );
    let row = |md: &mut String, name: &str, scenario: String, flight: String| {
        let d = c.results.get(name);
        let _ = writeln!(
            md,
            "| [{name}](runs/{name}/) | {scenario} | {flight} | {} | {} |",
            d.map_or("—".into(), |d| match d.code {
                Some(k) => k.to_string(),
                None => "crashed".into(),
            }),
            d.map_or("—".into(), |d| format!("{:.1}", d.wall_s)),
        );
    };
    for r in &c.cf.runs {
        let flight = c.durations.get(&r.name).map_or("—".into(), |v| fmt(*v));
        row(md, &r.name, format!("`{}`", r.scenario.display()), flight);
    }
    for b in &c.cf.batches {
        let label = format!("`{}` (batch)", b.scenario.display());
        row(md, &b.name, label, "—".into());
    }
    let study_runs = c
        .results
        .iter()
        .filter(|(n, _)| n.contains("/seed-"))
        .collect::<Vec<_>>();
    if !study_runs.is_empty() {
        let wall: f64 = study_runs.iter().map(|(_, d)| d.wall_s).sum();
        let bad = study_runs
            .iter()
            .filter(|(_, d)| !matches!(d.code, Some(0) | Some(1)))
            .count();
        let _ = writeln!(
            md,
            "\nStudy runs: {} ({} did not finish), {:.0} s of wall time in all.",
            study_runs.len(),
            bad,
            wall
        );
    }
}

/// The title, the provenance, the verdict line.
fn intro(c: &Ctx, md: &mut String) {
    let rev = Command::new("git")
        .args(["rev-parse", "--short", "HEAD"])
        .current_dir(c.root)
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_else(|| "unknown".into());
    let (agree, dis, nod) = tally(c.rows);
    let _ = writeln!(
        md,
        "# Reproduction report\n\nWritten by `skein reproduce{}` from commit `{rev}`, {} jobs, in {:.1} min. \
         Every shipped scenario ran {}; the claims, the runs and the figures are listed in \
         [`claims.toml`](claims.toml).\n",
        if c.mode == "quick" { " --quick" } else { "" },
        c.jobs_n,
        c.wall_s / 60.0,
        if c.mode == "quick" {
            "**shortened** (`--quick`: a check of the pipeline; rows judged on short runs may disagree or lack data for that reason alone)"
        } else {
            "to its full length"
        }
    );
    let kept = c.results.values().filter(|d| d.skipped).count();
    let busy: f64 = c.results.values().map(|d| d.wall_s).sum();
    let _ = writeln!(
        md,
        "The runs' wall times add up to {:.0} min ({} jobs at a time){}.\n",
        busy / 60.0,
        c.jobs_n,
        if kept > 0 {
            format!(
                "; {kept} of the {} runs were kept from an earlier call in the same mode (`--resume`), the others ran in this one",
                c.results.len()
            )
        } else {
            String::new()
        }
    );
    let _ = writeln!(
        md,
        "**{} claims: {agree} agree, {dis} disagree, {nod} without data.**\n",
        c.rows.len()
    );
}
