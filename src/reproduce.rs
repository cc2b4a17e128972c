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

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::Args;
use serde::Deserialize;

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

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ClaimsFile {
    #[serde(default)]
    runs: Vec<RunSpec>,
    #[serde(default)]
    batches: Vec<BatchSpec>,
    #[serde(default)]
    studies: Vec<StudySpec>,
    #[serde(default)]
    claims: Vec<Claim>,
    #[serde(default)]
    figures: Vec<FigureSpec>,
    /// Runs drawn together after they ran (`skein plot <first> <others…>`).
    #[serde(default)]
    overlays: Vec<Overlay>,
    /// Shipped `.toml` files under `scenarios/` that are not runs, with why.
    #[serde(default)]
    not_runs: BTreeMap<String, String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RunSpec {
    name: String,
    scenario: PathBuf,
    /// Flight time with --quick, s.
    quick_duration: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct BatchSpec {
    name: String,
    scenario: PathBuf,
    /// Runs (default: the scenario's `[batch] runs`).
    runs: Option<usize>,
    quick_runs: usize,
    quick_duration: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct StudySpec {
    name: String,
    /// One scenario per case; the case is named by the file's stem.
    scenarios: Vec<PathBuf>,
    seeds: u64,
    quick_seeds: u64,
    quick_duration: f64,
    /// What the study shows, written for the last full report (rendered under its table).
    #[serde(default)]
    conclusion: String,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Claim {
    id: String,
    section: String,
    #[serde(default)]
    figure: String,
    /// What the dissertation says.
    says: String,
    /// The condition on the runs' metrics that the claim means.
    holds: String,
    /// Why Skein disagrees, shown when the condition fails.
    #[serde(default)]
    reason: String,
    /// How the condition reads the claim, shown in the row.
    #[serde(default)]
    note: String,
    /// A figure, relative to the report folder (`runs/<run>/plots/<file>.png`).
    #[serde(default)]
    plot: String,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Overlay {
    runs: Vec<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FigureSpec {
    number: String,
    caption: String,
    /// What the dissertation's figure shows.
    shows: String,
    /// Skein's figure, relative to the report folder.
    png: String,
}

/// One process to run: `skein <args>` into `dir`.
struct Job {
    name: String,
    args: Vec<String>,
    dir: PathBuf,
    /// Relative cost, to start the longest first.
    cost: f64,
}

struct Done {
    code: Option<i32>,
    wall_s: f64,
    skipped: bool,
}

pub fn run(a: ReproduceArgs) -> Result<u8> {
    let t0 = Instant::now();
    let src = std::fs::read_to_string(&a.claims)
        .with_context(|| format!("reading the claims file {}", a.claims.display()))?;
    let cf: ClaimsFile = toml::from_str(&src)
        .map_err(|e| anyhow::anyhow!("{}: {}", a.claims.display(), e.to_string().trim_end()))?;
    // Paths in the claims file are relative to the repository root: two levels above it.
    let root = a
        .claims
        .parent()
        .and_then(Path::parent)
        .and_then(Path::parent)
        .map(Path::to_path_buf)
        .unwrap_or_default();
    let root = if root.as_os_str().is_empty() {
        PathBuf::from(".")
    } else {
        root
    };
    check_coverage(&cf, &root)?;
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

    // Every scenario is loaded first: bad input stops the command before anything runs.
    let mut jobs = Vec::new();
    let mut durations = BTreeMap::new();
    for r in &cf.runs {
        let path = root.join(&r.scenario);
        let dir = runs_dir.join(&r.name);
        let mut args = vec![
            "run".to_string(),
            path.display().to_string(),
            "--out".into(),
            dir.display().to_string(),
        ];
        if !a.recordings {
            args.push("--no-recording".into());
        }
        use skein_core::scenario_analysis::ScenarioFile;
        // An analysis (the catenary) has no clock: it runs whole.
        let cost = match ScenarioFile::load(&path)? {
            ScenarioFile::Analysis(_) => 1.0,
            ScenarioFile::Run(scn) => {
                let dur = if a.quick {
                    r.quick_duration.min(scn.raw.duration)
                } else {
                    scn.raw.duration
                };
                durations.insert(r.name.clone(), dur);
                args.extend(["--duration".into(), format!("{dur}")]);
                dur * (scn.n_agents() as f64 + 1.0) / scn.raw.time.control_dt
            }
        };
        jobs.push(Job {
            name: r.name.clone(),
            args,
            dir,
            cost,
        });
    }
    for s in &cf.studies {
        let seeds = if a.quick { s.quick_seeds } else { s.seeds };
        for p in &s.scenarios {
            let path = root.join(p);
            let scn = skein_core::scenario::Scenario::load(&path)?;
            let case = stem(p);
            let dur = if a.quick {
                s.quick_duration.min(scn.raw.duration)
            } else {
                scn.raw.duration
            };
            for seed in 1..=seeds {
                let dir = runs_dir
                    .join(&s.name)
                    .join(&case)
                    .join(format!("seed-{seed}"));
                // In-process: bit-identical to the distributed run in lockstep (tested), and
                // these are many short runs of one kind.
                let mut args = vec![
                    "run".to_string(),
                    path.display().to_string(),
                    "--inproc".into(),
                    "--seed".into(),
                    seed.to_string(),
                    "--duration".into(),
                    format!("{dur}"),
                    "--out".into(),
                    dir.display().to_string(),
                    "--no-recording".into(),
                ];
                if seed > 1 {
                    args.push("--no-plots".into());
                }
                jobs.push(Job {
                    name: format!("{}/{case}/seed-{seed}", s.name),
                    args,
                    dir,
                    cost: dur * 9.0 / scn.raw.time.control_dt / 3.0,
                });
            }
        }
    }
    jobs.sort_by(|x, y| y.cost.total_cmp(&x.cost));
    let mut batch_jobs = Vec::new();
    for b in &cf.batches {
        let path = root.join(&b.scenario);
        skein_core::scenario::Scenario::load(&path)?;
        let dir = runs_dir.join(&b.name);
        let mut args = vec![
            "batch".to_string(),
            path.display().to_string(),
            "--jobs".into(),
            jobs_n.to_string(),
            "--out".into(),
            dir.display().to_string(),
        ];
        let runs = if a.quick { Some(b.quick_runs) } else { b.runs };
        if let Some(n) = runs {
            args.extend(["--runs".into(), n.to_string()]);
        }
        if let Some(d) = b.quick_duration.filter(|_| a.quick) {
            args.extend(["--duration".into(), format!("{d}")]);
        }
        batch_jobs.push(Job {
            name: b.name.clone(),
            args,
            dir,
            cost: 0.0,
        });
    }

    // Every claim reads runs that exist.
    let mut names: Vec<&str> = cf.runs.iter().map(|r| r.name.as_str()).collect();
    names.extend(cf.batches.iter().map(|b| b.name.as_str()));
    names.extend(cf.studies.iter().map(|s| s.name.as_str()));
    for c in &cf.claims {
        for r in claim_runs(&c.holds) {
            if !names.contains(&r.as_str()) {
                bail!(
                    "{}: claim {:?} reads run {r:?}, which the file does not run",
                    a.claims.display(),
                    c.id
                );
            }
        }
    }
    for o in &cf.overlays {
        if let Some(r) = o.runs.iter().find(|r| !names.contains(&r.as_str())) {
            bail!("{}: overlay of unknown run {r:?}", a.claims.display());
        }
    }
    let n_total = jobs.len() + batch_jobs.len();
    if a.dry_run {
        for j in jobs.iter().chain(&batch_jobs) {
            println!("{}: skein {}", j.name, j.args.join(" "));
        }
        println!(
            "{} runs, {} claims, {} figures: the claims file is consistent",
            n_total,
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
        jobs.len() - cf.runs.len(),
        batch_jobs.len(),
        out.display()
    );
    let bar = indicatif::ProgressBar::new(n_total as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:40} {pos}/{len} runs  {elapsed_precise} elapsed  {wide_msg}",
        )
        .expect("template"),
    );
    let exe = std::env::current_exe().context("locating the skein binary")?;
    let results: Mutex<BTreeMap<String, Done>> = Mutex::new(BTreeMap::new());
    let running: Mutex<Vec<String>> = Mutex::new(Vec::new());
    let next = AtomicUsize::new(0);
    let run_one = |j: &Job| -> Result<Done> {
        // How the run ended, kept beside it for --resume: `<mode> <exit code> <wall s>`.
        let stamp = j.dir.join("reproduce.done");
        if a.resume && j.dir.join("summary.toml").is_file() {
            let kept = std::fs::read_to_string(&stamp).unwrap_or_default();
            let f: Vec<&str> = kept.split_whitespace().collect();
            if let [m, code, wall] = f[..] {
                if m == mode {
                    return Ok(Done {
                        code: code.parse().ok(),
                        wall_s: wall.parse().unwrap_or(0.0),
                        skipped: true,
                    });
                }
            }
        }
        if j.dir.exists() {
            std::fs::remove_dir_all(&j.dir)
                .with_context(|| format!("clearing {}", j.dir.display()))?;
        }
        if let Some(p) = j.dir.parent() {
            std::fs::create_dir_all(p)?;
        }
        let log_path = j.dir.with_extension("log");
        let log = std::fs::File::create(&log_path)
            .with_context(|| format!("creating {}", log_path.display()))?;
        let t = Instant::now();
        let status = Command::new(&exe)
            .args(&j.args)
            .stdin(Stdio::null())
            .stdout(log.try_clone()?)
            .stderr(log)
            .status()
            .with_context(|| format!("starting {}", j.name))?;
        let wall_s = t.elapsed().as_secs_f64();
        if j.dir.is_dir() {
            let code = status.code().map_or("crashed".into(), |c| c.to_string());
            std::fs::write(&stamp, format!("{mode} {code} {wall_s:.3}\n"))?;
        }
        Ok(Done {
            code: status.code(),
            wall_s,
            skipped: false,
        })
    };
    let worker = |list: &[Job], next: &AtomicUsize| loop {
        let k = next.fetch_add(1, Ordering::SeqCst);
        let Some(j) = list.get(k) else { break };
        {
            let mut r = running.lock().unwrap();
            r.push(j.name.clone());
            bar.set_message(r.join(", "));
        }
        let d = run_one(j).unwrap_or_else(|e| {
            bar.println(format!("{}: {e:#}", j.name));
            Done {
                code: None,
                wall_s: 0.0,
                skipped: false,
            }
        });
        if !matches!(d.code, Some(0) | Some(1)) {
            bar.println(format!(
                "{}: exit {:?} (see {})",
                j.name,
                d.code,
                j.dir.with_extension("log").display()
            ));
        }
        results.lock().unwrap().insert(j.name.clone(), d);
        {
            let mut r = running.lock().unwrap();
            r.retain(|n| n != &j.name);
            bar.set_message(r.join(", "));
        }
        bar.inc(1);
    };
    std::thread::scope(|s| {
        for _ in 0..jobs_n {
            s.spawn(|| worker(&jobs, &next));
        }
    });
    // A batch parallelises itself over the cores: one at a time, after the pool.
    let next_b = AtomicUsize::new(0);
    worker(&batch_jobs, &next_b);
    bar.finish_and_clear();
    let results = results.into_inner().unwrap();
    for o in &cf.overlays {
        let dirs: Vec<PathBuf> = o.runs.iter().map(|r| runs_dir.join(r)).collect();
        if dirs.iter().all(|d| d.join("metrics.csv").is_file()) {
            let log = std::fs::File::create(runs_dir.join(format!("overlay-{}.log", o.runs[0])))?;
            let st = Command::new(&exe)
                .arg("plot")
                .args(&dirs)
                .stdout(log.try_clone()?)
                .stderr(log)
                .status()?;
            if !st.success() {
                println!("overlay {:?}: skein plot failed ({st})", o.runs);
            }
        }
    }

    // Metrics of every run, the studies' aggregates, then the claims.
    let mut summaries: BTreeMap<String, Summary> = BTreeMap::new();
    for j in jobs.iter().chain(&batch_jobs) {
        if let Ok(s) = Summary::load(&j.dir.join("summary.toml")) {
            summaries.insert(j.name.clone(), s);
        }
    }
    let mut study_md = String::new();
    for s in &cf.studies {
        let (sum, md) = study(s, &summaries, &out)?;
        sum.write(&runs_dir.join(&s.name).join("summary.toml"))?;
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
        durations: &durations,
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

/// The runs a condition reads (`run:metric` terms).
fn claim_runs(holds: &str) -> Vec<String> {
    holds
        .split(|c: char| c.is_whitespace() || "<>=*&".contains(c))
        .filter_map(|t| t.split_once(':').map(|x| x.0.to_string()))
        .collect()
}

fn stem(p: &Path) -> String {
    p.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// Every shipped scenario is run (or listed as not a run, with why).
fn check_coverage(cf: &ClaimsFile, root: &Path) -> Result<()> {
    let mut listed: Vec<PathBuf> = cf.runs.iter().map(|r| r.scenario.clone()).collect();
    listed.extend(cf.batches.iter().map(|b| b.scenario.clone()));
    listed.extend(cf.studies.iter().flat_map(|s| s.scenarios.iter().cloned()));
    let mut missing = Vec::new();
    let dir = root.join("scenarios");
    for f in toml_files(&dir)? {
        let rel = f.strip_prefix(root).unwrap_or(&f).to_path_buf();
        let key = rel.display().to_string();
        if !listed.contains(&rel) && !cf.not_runs.contains_key(&key) {
            missing.push(key);
        }
    }
    if !missing.is_empty() {
        bail!(
            "the claims file runs no [[runs]], [[batches]] or [[studies]] entry for {missing:?} \
             (list a file that is not a scenario under [not_runs] with why)"
        );
    }
    Ok(())
}

fn toml_files(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut v = Vec::new();
    for e in std::fs::read_dir(dir).with_context(|| format!("reading {}", dir.display()))? {
        let p = e?.path();
        if p.is_dir() {
            v.extend(toml_files(&p)?);
        } else if p.extension().is_some_and(|x| x == "toml") {
            v.push(p);
        }
    }
    v.sort();
    Ok(v)
}

/// A run's `summary.toml`: its metrics and criteria.
#[derive(Default)]
struct Summary {
    metrics: BTreeMap<String, f64>,
    /// (name, value, limit, pass)
    criteria: Vec<(String, f64, f64, bool)>,
}

impl Summary {
    fn load(path: &Path) -> Result<Self> {
        let s = std::fs::read_to_string(path)?;
        let v: toml::Table = toml::from_str(&s).with_context(|| path.display().to_string())?;
        let num = |x: &toml::Value| x.as_float().or_else(|| x.as_integer().map(|i| i as f64));
        let mut out = Summary::default();
        if let Some(m) = v.get("metrics").and_then(|m| m.as_table()) {
            for (k, x) in m {
                if let Some(f) = num(x) {
                    out.metrics.insert(k.clone(), f);
                }
            }
        }
        if let Some(c) = v.get("criteria").and_then(|m| m.as_table()) {
            for (k, x) in c {
                let g = |f: &str| x.get(f).and_then(num).unwrap_or(f64::NAN);
                let pass = x.get("pass").and_then(|p| p.as_bool()).unwrap_or(false);
                out.criteria.push((k.clone(), g("value"), g("limit"), pass));
            }
        }
        Ok(out)
    }

    fn write(&self, path: &Path) -> Result<()> {
        let mut s = String::from("[metrics]\n");
        for (k, v) in &self.metrics {
            let _ = writeln!(s, "{k} = {}", skein_world::outputs::toml_f64(*v));
        }
        if let Some(p) = path.parent() {
            std::fs::create_dir_all(p)?;
        }
        std::fs::write(path, s).with_context(|| path.display().to_string())
    }
}

// ---------------------------------------------------------------------------------------------
// Claims: `holds` is `term op term [op term …] [&& …]`, a term a number, `run:metric` or a
// product of them (`2 * run:metric`).

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Verdict {
    Agrees,
    Disagrees,
    NoData,
}

struct ClaimRow {
    verdict: Verdict,
    /// (reference, value) of every metric the condition read.
    values: Vec<(String, f64)>,
    error: Option<String>,
}

/// How many rows agree, disagree and lack data.
fn tally(rows: &[ClaimRow]) -> (usize, usize, usize) {
    let count = |v: Verdict| rows.iter().filter(|r| r.verdict == v).count();
    (
        count(Verdict::Agrees),
        count(Verdict::Disagrees),
        count(Verdict::NoData),
    )
}

fn judge(c: &Claim, sums: &BTreeMap<String, Summary>) -> ClaimRow {
    let mut values = Vec::new();
    let mut error = None;
    let mut all = true;
    let mut nodata = false;
    for cond in c.holds.split("&&") {
        match eval_chain(cond, sums, &mut values) {
            Ok(Some(ok)) => all &= ok,
            Ok(None) => nodata = true,
            Err(e) => {
                error = Some(format!("{e:#}"));
                nodata = true;
            }
        }
    }
    ClaimRow {
        verdict: if nodata {
            Verdict::NoData
        } else if all {
            Verdict::Agrees
        } else {
            Verdict::Disagrees
        },
        values,
        error,
    }
}

/// One chained comparison; None when a metric had no data.
fn eval_chain(
    s: &str,
    sums: &BTreeMap<String, Summary>,
    values: &mut Vec<(String, f64)>,
) -> Result<Option<bool>> {
    let mut terms = Vec::new();
    let mut ops = Vec::new();
    let mut rest = s.trim();
    loop {
        let pos = ["<=", ">=", "<", ">"]
            .iter()
            .filter_map(|op| rest.find(op).map(|p| (p, *op)))
            .min_by_key(|(p, op)| (*p, std::cmp::Reverse(op.len())));
        match pos {
            Some((p, op)) => {
                terms.push(rest[..p].trim().to_string());
                ops.push(op);
                rest = &rest[p + op.len()..];
            }
            None => {
                terms.push(rest.trim().to_string());
                break;
            }
        }
    }
    if ops.is_empty() {
        bail!("{s:?}: no comparison");
    }
    let mut vals = Vec::new();
    for t in &terms {
        let mut v = 1.0;
        for f in t.split('*') {
            let f = f.trim();
            if let Ok(x) = f.parse::<f64>() {
                v *= x;
                continue;
            }
            let (run, metric) = f
                .split_once(':')
                .with_context(|| format!("{f:?}: a number or run:metric"))?;
            let x = sums
                .get(run)
                .and_then(|s| s.metrics.get(metric))
                .copied()
                .unwrap_or(f64::NAN);
            if !values.iter().any(|(n, _)| n == f) {
                values.push((f.to_string(), x));
            }
            v *= x;
        }
        vals.push(v);
    }
    if vals.iter().any(|v| !v.is_finite()) {
        return Ok(None);
    }
    Ok(Some(ops.iter().enumerate().all(|(k, op)| {
        let (a, b) = (vals[k], vals[k + 1]);
        match *op {
            "<" => a < b,
            "<=" => a <= b,
            ">" => a > b,
            _ => a >= b,
        }
    })))
}

// ---------------------------------------------------------------------------------------------
// The topology study: per case, the settle time and ∫e_max over its seeds, against the graph's
// λ_min(L+G), Fiedler value and VolG.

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

fn study(s: &StudySpec, sums: &BTreeMap<String, Summary>, out: &Path) -> Result<(Summary, String)> {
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
            let get = |suffix: &str| {
                sum.metrics
                    .iter()
                    .find(|(k, _)| k.starts_with("phase0_") && k.ends_with(suffix))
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
            m.metrics.insert(format!("{}_{k}", c.name), v);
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
        m.metrics.insert(format!("tau_settle_{k}"), ts);
        m.metrics.insert(format!("tau_iae_{k}"), ti);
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

// ---------------------------------------------------------------------------------------------
// The report.

struct Ctx<'a> {
    cf: &'a ClaimsFile,
    root: &'a Path,
    mode: &'a str,
    jobs_n: usize,
    rows: &'a [ClaimRow],
    results: &'a BTreeMap<String, Done>,
    summaries: &'a BTreeMap<String, Summary>,
    durations: &'a BTreeMap<String, f64>,
    study_md: &'a str,
    wall_s: f64,
}

struct Report<'a> {
    out: &'a Path,
    figures: Vec<String>,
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

/// A criterion's direction and the reason written next to it in the scenario file: the
/// comment on its line, the comment lines right above it and the indented comment lines
/// right below (continuations).
fn criterion_note(text: &[&str], name: &str) -> (Option<&'static str>, String) {
    // `name = …`, or a dotted key ending in it (`criteria.name = …` in a `[batch]` table).
    let Some(i) = text.iter().position(|l| {
        let t = l.trim_start();
        !t.starts_with('#')
            && t.split_once('=').is_some_and(|(k, _)| {
                let k = k.trim();
                k == name || k.rsplit_once('.').is_some_and(|(_, last)| last == name)
            })
    }) else {
        return (None, String::new());
    };
    let line = text[i];
    let dir = if line.contains("max =") || line.contains("max=") {
        Some("max")
    } else if line.contains("min =") || line.contains("min=") {
        Some("min")
    } else {
        None
    };
    let mut parts = Vec::new();
    let mut k = i;
    let mut above = Vec::new();
    while k > 0 && text[k - 1].starts_with('#') {
        k -= 1;
        above.push(text[k].trim_start().trim_start_matches('#').trim());
    }
    above.reverse();
    parts.extend(above);
    if let Some(p) = line.find('#') {
        parts.push(line[p + 1..].trim());
    }
    let mut k = i + 1;
    while k < text.len() && text[k].starts_with(' ') && text[k].trim_start().starts_with('#') {
        parts.push(text[k].trim_start().trim_start_matches('#').trim());
        k += 1;
    }
    (dir, parts.join(" "))
}

impl Report<'_> {
    fn write(&mut self, c: &Ctx) -> Result<String> {
        let mut md = String::new();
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
        // Claims.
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
        self.criteria(c, &mut md)?;
        // Gallery.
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
        // Runs.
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
            row(
                &mut md,
                &r.name,
                format!("`{}`", r.scenario.display()),
                flight,
            );
        }
        for b in &c.cf.batches {
            let label = format!("`{}` (batch)", b.scenario.display());
            row(&mut md, &b.name, label, "—".into());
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
        Ok(md)
    }

    fn criteria(&self, c: &Ctx, md: &mut String) -> Result<()> {
        let mut rows = String::new();
        let (mut n, mut loose, mut loose_reasoned) = (0, 0, 0);
        let mut unreasoned = Vec::new();
        let scenarios: Vec<(&String, &PathBuf)> =
            c.cf.runs
                .iter()
                .map(|r| (&r.name, &r.scenario))
                .chain(c.cf.batches.iter().map(|b| (&b.name, &b.scenario)))
                .collect();
        for (name, scn) in scenarios {
            let Some(sum) = c.summaries.get(name) else {
                continue;
            };
            let text = std::fs::read_to_string(c.root.join(scn)).unwrap_or_default();
            let lines: Vec<&str> = text.lines().collect();
            for (crit, v, l, pass) in &sum.criteria {
                n += 1;
                let (dir, reason) = criterion_note(&lines, crit);
                let ratio = l / v;
                // How far the limit is from what was measured, ≥ 1 for a pass either way.
                let slack = match dir {
                    _ if !(*v > 0.0 && *l > 0.0) => f64::NAN,
                    Some("min") => v / l,
                    Some(_) => l / v,
                    None => (l / v).max(v / l),
                };
                let is_loose = *pass && slack > 3.0;
                let flag = if is_loose {
                    loose += 1;
                    if reason.is_empty() {
                        unreasoned.push(format!("{name}: {crit}"));
                        "**> 3×, no reason**".to_string()
                    } else {
                        loose_reasoned += 1;
                        "> 3×".to_string()
                    }
                } else if !pass {
                    "**fails**".into()
                } else {
                    String::new()
                };
                let _ = writeln!(
                    rows,
                    "| {name} | {crit} | {} | {} {} | {} | {} | {} |",
                    fmt(*v),
                    dir.unwrap_or(""),
                    fmt(*l),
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
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sums() -> BTreeMap<String, Summary> {
        let mut a = Summary::default();
        a.metrics.insert("x".into(), 1.0);
        a.metrics.insert("y".into(), 2.0);
        a.metrics.insert("n".into(), f64::NAN);
        BTreeMap::from([("a".to_string(), a)])
    }

    #[test]
    fn chained_conditions_read_the_runs_metrics() {
        let s = sums();
        let c = |h: &str| Claim {
            id: "t".into(),
            section: String::new(),
            figure: String::new(),
            says: String::new(),
            holds: h.into(),
            reason: String::new(),
            note: String::new(),
            plot: String::new(),
        };
        assert_eq!(judge(&c("a:x < a:y"), &s).verdict, Verdict::Agrees);
        assert_eq!(judge(&c("a:y < a:x"), &s).verdict, Verdict::Disagrees);
        assert_eq!(judge(&c("0 < a:x < a:y <= 2"), &s).verdict, Verdict::Agrees);
        assert_eq!(
            judge(&c("2 * a:x >= a:y && a:x > 0.5"), &s).verdict,
            Verdict::Agrees
        );
        assert_eq!(
            judge(&c("a:x < 0.5 && a:y > 1"), &s).verdict,
            Verdict::Disagrees
        );
        // A metric without data, or a run that wrote none, is no data, never a pass.
        assert_eq!(judge(&c("a:n < 1"), &s).verdict, Verdict::NoData);
        assert_eq!(judge(&c("b:x < 1"), &s).verdict, Verdict::NoData);
        assert_eq!(judge(&c("a:x"), &s).verdict, Verdict::NoData);
    }

    #[test]
    fn kendall_tau_counts_concordant_pairs() {
        assert_eq!(kendall(&[1.0, 2.0, 3.0], &[10.0, 20.0, 30.0]), 1.0);
        assert_eq!(kendall(&[1.0, 2.0, 3.0], &[3.0, 2.0, 1.0]), -1.0);
        assert!((kendall(&[1.0, 2.0, 3.0], &[1.0, 3.0, 2.0]) - 1.0 / 3.0).abs() < 1e-12);
    }

    #[test]
    fn a_criterion_reason_is_the_comment_around_it() {
        let text = "[criteria]\n# above one\n# above two\nfoo = { metric = \"m\", max = 1.0 }  # trailing\n   # continued\nbar = { metric = \"b\", min = 2.0 }\n";
        let lines: Vec<&str> = text.lines().collect();
        let (d, r) = criterion_note(&lines, "foo");
        assert_eq!(d, Some("max"));
        assert_eq!(r, "above one above two trailing continued");
        let (d, r) = criterion_note(&lines, "bar");
        assert_eq!(d, Some("min"));
        assert_eq!(r, "");
        assert_eq!(criterion_note(&lines, "ba").0, None);
        let dotted = ["# why", "criteria.baz = { metric = \"z\", max = 3 }"];
        assert_eq!(
            criterion_note(&dotted, "baz"),
            (Some("max"), "why".to_string())
        );
    }
}
