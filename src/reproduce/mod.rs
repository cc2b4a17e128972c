//! `skein reproduce`: every shipped scenario, the Monte Carlo batch and the topology study, run
//! to full length in parallel over the cores, judged against the dissertation's claims
//! (`docs/reproduction/claims.toml`) and written up as `REPRODUCTION.md` with its figures.
//!
//! What is run and what is claimed is data, not code: the claims file lists the runs, and each
//! claim is a condition on their `summary.toml` metrics (`run:metric`, chained comparisons
//! joined by `&&`). The report keeps the rows where Skein disagrees, with the reason the claims
//! file gives. Every criterion of every run is listed with its limit, its value and their
//! ratio; a limit looser than 3× what was measured shows the reason written next to it in the
//! scenario file, or is flagged as having none.
//!
//! `claims` holds the claims file's schema and checks, `jobs` plans and runs the processes,
//! `judge` the claims' comparison language, `study` the topology study's statistics, `report`
//! the Markdown; this module runs them in that order.

mod claims;
mod jobs;
mod judge;
mod report;
mod study;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Args;
use skein_core::summary::Summary;

use judge::{judge, tally, ClaimRow};
use report::{Ctx, Report};

#[derive(Args, Debug)]
pub struct ReproduceArgs {
    /// Runs at once (default: the cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Shortened runs (each run's `quick_duration`, fewer seeds and batch runs): a few minutes,
    /// to check the pipeline; its rows are judged on the short runs.
    #[arg(long)]
    pub quick: bool,
    /// Report folder (default: `reproduction/`, or `reproduction-quick/` with --quick).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// The claims file: runs, claims and figures.
    #[arg(long, default_value = "docs/reproduction/claims.toml")]
    pub claims: PathBuf,
    /// Keep the runs of an earlier call in the same folder and mode that finished; run the rest.
    #[arg(long)]
    pub resume: bool,
    /// Also write each run's rerun recording (large: off by default).
    #[arg(long)]
    pub recordings: bool,
    /// Check the claims file (every shipped scenario covered, every scenario loads, every
    /// claim reads a run that exists) and list what would run; run nothing.
    #[arg(long)]
    pub dry_run: bool,
}

pub fn run(a: ReproduceArgs) -> Result<u8> {
    let t0 = Instant::now();
    let (cf, root) = claims::load(&a.claims)?;
    claims::check_coverage(&cf, &root)?;
    let out = a.out.clone().unwrap_or_else(|| {
        PathBuf::from(if a.quick {
            "reproduction-quick"
        } else {
            "reproduction"
        })
    });
    let runs_dir = out.join("runs");
    let jobs_n = a
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .max(1);
    let mode = if a.quick { "quick" } else { "full" };
    let plan = jobs::plan(&cf, &root, &runs_dir, &a, jobs_n)?;
    claims::check_references(&cf, &a.claims)?;
    if a.dry_run {
        for j in plan.jobs.iter().chain(&plan.batches) {
            println!("{}: skein {}", j.name, j.args.join(" "));
        }
        println!(
            "{} runs, {} claims, {} figures: the claims file is consistent",
            plan.count(),
            cf.claims.len(),
            cf.figures.len()
        );
        return Ok(0);
    }
    std::fs::create_dir_all(&runs_dir)
        .with_context(|| format!("creating {}", runs_dir.display()))?;
    println!(
        "skein reproduce ({mode}): {} runs, {} study runs, {} batch(es) on {jobs_n} jobs into {}",
        cf.runs.len(),
        plan.jobs.len() - cf.runs.len(),
        plan.batches.len(),
        out.display()
    );
    let exe = std::env::current_exe().context("locating the skein binary")?;
    let results = jobs::execute(&plan, &exe, mode, a.resume, jobs_n);
    jobs::plot_overlays(&cf, &runs_dir, &exe)?;

    // Metrics of every run, the studies' aggregates, then the claims.
    let mut summaries: BTreeMap<String, Summary> = BTreeMap::new();
    for j in plan.jobs.iter().chain(&plan.batches) {
        match Summary::read(&j.dir.join("summary.toml")) {
            Ok(s) => {
                summaries.insert(j.name.clone(), s);
            }
            // A run that wrote none is already reported by its exit; one that does not read
            // is said here.
            Err(e) if j.dir.join("summary.toml").is_file() => println!("{e}"),
            Err(_) => {}
        }
    }
    let mut study_md = String::new();
    for s in &cf.studies {
        let (sum, md) = study::study(s, &summaries, &out)?;
        let dir = runs_dir.join(&s.name);
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        sum.write(&dir.join("summary.toml"))?;
        summaries.insert(s.name.clone(), sum);
        study_md.push_str(&md);
    }
    let rows: Vec<ClaimRow> = cf.claims.iter().map(|c| judge(c, &summaries)).collect();
    std::fs::create_dir_all(out.join("figures"))?;
    std::fs::copy(&a.claims, out.join("claims.toml"))
        .with_context(|| format!("copying {} into {}", a.claims.display(), out.display()))?;
    let mut report = Report {
        out: &out,
        figures: Vec::new(),
    };
    let md = report.write(&Ctx {
        cf: &cf,
        root: &root,
        mode,
        jobs_n,
        rows: &rows,
        results: &results,
        summaries: &summaries,
        durations: &plan.durations,
        study_md: &study_md,
        wall_s: t0.elapsed().as_secs_f64(),
    })?;
    let path = out.join("REPRODUCTION.md");
    std::fs::write(&path, md).with_context(|| format!("writing {}", path.display()))?;
    let (agree, disagree, nodata) = tally(&rows);
    let failed: Vec<&String> = results
        .iter()
        .filter(|(_, d)| !matches!(d.code, Some(0) | Some(1)))
        .map(|(n, _)| n)
        .collect();
    println!(
        "claims: {} — {agree} agree, {disagree} disagree, {nodata} without data",
        rows.len()
    );
    if !failed.is_empty() {
        println!("runs that did not finish: {failed:?}");
    }
    println!(
        "wrote {} ({:.0} s)",
        path.display(),
        t0.elapsed().as_secs_f64()
    );
    // The report is the product: a claim without data or a run that crashed is a failure of
    // the reproduction; a disagreement is a finding.
    // Short runs may leave a claim without data (a phase never reached): only --quick
    // excuses that.
    Ok(u8::from((nodata > 0 && !a.quick) || !failed.is_empty()))
}

/// A path's file stem (a study's case name).
fn stem(p: &Path) -> String {
    p.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default()
}
