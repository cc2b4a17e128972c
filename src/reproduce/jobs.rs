//! The jobs of `skein reproduce`: one `skein run` or `skein batch` process per run, study
//! seed and batch, planned from the claims file (every scenario loaded first, so bad input
//! stops the command before anything runs), run the longest first on a pool of threads (the
//! batches after it, one at a time: each parallelises itself), each kept beside its run for
//! `--resume`; then the overlay plots.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use anyhow::{Context, Result};
use skein_core::scenario::Scenario;
use skein_core::scenario_analysis::ScenarioFile;

use super::claims::ClaimsFile;
use super::{stem, ReproduceArgs};

/// One process to run: `skein <args>` into `dir`.
pub struct Job {
    pub name: String,
    pub args: Vec<String>,
    pub dir: PathBuf,
    /// Relative cost, to start the longest first.
    pub cost: f64,
}

/// How a job ended.
pub struct Done {
    pub code: Option<i32>,
    pub wall_s: f64,
    /// Kept from an earlier call (`--resume`).
    pub skipped: bool,
}

/// What the claims file runs.
pub struct Plan {
    /// Runs and study seeds, the longest first.
    pub jobs: Vec<Job>,
    pub batches: Vec<Job>,
    /// Each run's flight time, s (an analysis has none).
    pub durations: BTreeMap<String, f64>,
}

impl Plan {
    pub fn count(&self) -> usize {
        self.jobs.len() + self.batches.len()
    }
}

/// The jobs of the claims file into `runs_dir`, every scenario loaded.
pub fn plan(
    cf: &ClaimsFile,
    root: &Path,
    runs_dir: &Path,
    a: &ReproduceArgs,
    jobs_n: usize,
) -> Result<Plan> {
    let mut p = Plan {
        jobs: Vec::new(),
        batches: Vec::new(),
        durations: BTreeMap::new(),
    };
    plan_runs(cf, root, runs_dir, a, &mut p)?;
    plan_studies(cf, root, runs_dir, a, &mut p)?;
    p.jobs.sort_by(|x, y| y.cost.total_cmp(&x.cost));
    plan_batches(cf, root, runs_dir, a, jobs_n, &mut p)?;
    Ok(p)
}

fn plan_runs(
    cf: &ClaimsFile,
    root: &Path,
    runs_dir: &Path,
    a: &ReproduceArgs,
    p: &mut Plan,
) -> Result<()> {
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
        // An analysis (the catenary) has no clock: it runs whole.
        let cost = match ScenarioFile::load(&path)? {
            ScenarioFile::Analysis(_) => 1.0,
            ScenarioFile::Run(scn) => {
                let dur = if a.quick {
                    r.quick_duration.min(scn.raw.duration)
                } else {
                    scn.raw.duration
                };
                p.durations.insert(r.name.clone(), dur);
                args.extend(["--duration".into(), format!("{dur}")]);
                dur * (scn.n_agents() as f64 + 1.0) / scn.raw.time.control_dt
            }
        };
        p.jobs.push(Job {
            name: r.name.clone(),
            args,
            dir,
            cost,
        });
    }
    Ok(())
}

fn plan_studies(
    cf: &ClaimsFile,
    root: &Path,
    runs_dir: &Path,
    a: &ReproduceArgs,
    p: &mut Plan,
) -> Result<()> {
    for s in &cf.studies {
        let seeds = if a.quick { s.quick_seeds } else { s.seeds };
        for file in &s.scenarios {
            let path = root.join(file);
            let scn = Scenario::load(&path)?;
            let case = stem(file);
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
                p.jobs.push(Job {
                    name: format!("{}/{case}/seed-{seed}", s.name),
                    args,
                    dir,
                    cost: dur * 9.0 / scn.raw.time.control_dt / 3.0,
                });
            }
        }
    }
    Ok(())
}

fn plan_batches(
    cf: &ClaimsFile,
    root: &Path,
    runs_dir: &Path,
    a: &ReproduceArgs,
    jobs_n: usize,
    p: &mut Plan,
) -> Result<()> {
    for b in &cf.batches {
        let path = root.join(&b.scenario);
        Scenario::load(&path)?;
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
        p.batches.push(Job {
            name: b.name.clone(),
            args,
            dir,
            cost: 0.0,
        });
    }
    Ok(())
}

/// One job: its process, its log beside its folder, its stamp for `--resume`.
fn run_one(j: &Job, exe: &Path, mode: &str, resume: bool) -> Result<Done> {
    // How the run ended, kept beside it for --resume: `<mode> <exit code> <wall s>`.
    let stamp = j.dir.join("reproduce.done");
    if resume && j.dir.join("summary.toml").is_file() {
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
        std::fs::remove_dir_all(&j.dir).with_context(|| format!("clearing {}", j.dir.display()))?;
    }
    if let Some(p) = j.dir.parent() {
        std::fs::create_dir_all(p)?;
    }
    let log_path = j.dir.with_extension("log");
    let log = std::fs::File::create(&log_path)
        .with_context(|| format!("creating {}", log_path.display()))?;
    let t = Instant::now();
    let status = Command::new(exe)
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
}

/// Every job of the plan, `jobs_n` at a time, with a progress bar; how each ended, by name.
pub fn execute(
    plan: &Plan,
    exe: &Path,
    mode: &str,
    resume: bool,
    jobs_n: usize,
) -> BTreeMap<String, Done> {
    let bar = indicatif::ProgressBar::new(plan.count() as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:40} {pos}/{len} runs  {elapsed_precise} elapsed  {wide_msg}",
        )
        .expect("template"),
    );
    let results: Mutex<BTreeMap<String, Done>> = Mutex::new(BTreeMap::new());
    let running: Mutex<Vec<String>> = Mutex::new(Vec::new());
    let next = AtomicUsize::new(0);
    let worker = |list: &[Job], next: &AtomicUsize| loop {
        let k = next.fetch_add(1, Ordering::SeqCst);
        let Some(j) = list.get(k) else { break };
        {
            let mut r = running.lock().unwrap();
            r.push(j.name.clone());
            bar.set_message(r.join(", "));
        }
        let d = run_one(j, exe, mode, resume).unwrap_or_else(|e| {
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
            s.spawn(|| worker(&plan.jobs, &next));
        }
    });
    // A batch parallelises itself over the cores: one at a time, after the pool.
    let next_b = AtomicUsize::new(0);
    worker(&plan.batches, &next_b);
    bar.finish_and_clear();
    results.into_inner().unwrap()
}

/// The overlays whose runs all wrote metrics: `skein plot <runs…>`, logged beside them.
pub fn plot_overlays(cf: &ClaimsFile, runs_dir: &Path, exe: &Path) -> Result<()> {
    for o in &cf.overlays {
        let dirs: Vec<PathBuf> = o.runs.iter().map(|r| runs_dir.join(r)).collect();
        if dirs.iter().all(|d| d.join("metrics.csv").is_file()) {
            let log = std::fs::File::create(runs_dir.join(format!("overlay-{}.log", o.runs[0])))?;
            let st = Command::new(exe)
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
    Ok(())
}
