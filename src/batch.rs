//! `skein batch`: a Monte Carlo over seeds of one scenario (§4.1.3.3.2), in-process and
//! parallel over the cores, and `skein batch merge` of shards run elsewhere.
//!
//! Run k's seed is derived from the batch seed and k alone ([`run_seed`]), so any run can be
//! re-run by itself (`skein run … --inproc --seed S`) bit for bit, and `--shard i/n` (every n-th
//! run, from the i-th) spreads a batch over a Slurm array or a Kubernetes indexed job. Each run
//! writes its sampled series to `runs/run-<k>.csv` (shortest round-trip floats); the envelopes
//! (mean, σ, mean ± 3σ, min, max against time) and the batch metrics are computed from those
//! files in run order, the same code for one machine and for a merge, so a merge of shards is
//! bit-identical to the one-machine batch.
//!
//! Channels (payload runs): the payload's position, velocity and attitude errors (x_P − x_Pd,
//! v_P − v_Pd, roll/pitch/yaw of R_dᵀR_P), its horizontal error magnitude, and each carrier's
//! rotor RMS (Fig. 4.10–4.11).

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::{Args, Subcommand};
use skein_core::math::Vec3;
use skein_core::scenario::Scenario;

use crate::inproc::InProc;

#[derive(Args, Debug)]
pub struct BatchArgs {
    #[command(subcommand)]
    pub merge: Option<BatchCmd>,
    /// The scenario (with a `[batch]` section, or defaults: 1000 runs, 0.1 s samples).
    pub scenario: Option<PathBuf>,
    /// Number of runs (default: `[batch] runs`).
    #[arg(long)]
    pub runs: Option<usize>,
    /// Worker threads (default: the cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Run only runs k with k mod n = i (`i/n`, 0 ≤ i < n).
    #[arg(long)]
    pub shard: Option<String>,
    /// Batch folder (default runs/<scenario>-batch).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Batch seed (default: the scenario's).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Override each run's duration, s.
    #[arg(long)]
    pub duration: Option<f64>,
}

#[derive(Subcommand, Debug)]
pub enum BatchCmd {
    /// Combine shard folders into one batch: the same envelopes as one machine's.
    Merge {
        /// Shard folders (each with its batch.toml and runs/).
        dirs: Vec<PathBuf>,
        #[arg(long)]
        out: PathBuf,
    },
}

/// Run k's seed: SplitMix64 of the batch seed and k (independent streams per run).
pub fn run_seed(batch_seed: u64, k: usize) -> u64 {
    let mut z = batch_seed ^ (k as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

fn parse_shard(s: &str) -> Result<(usize, usize)> {
    let (i, n) = s
        .split_once('/')
        .with_context(|| format!("--shard {s:?}: expected i/n"))?;
    let (i, n): (usize, usize) = (i.trim().parse()?, n.trim().parse()?);
    if n == 0 || i >= n {
        bail!("--shard {s}: need 0 <= i < n");
    }
    Ok((i, n))
}

/// Column names of a run's series.
fn channels(scn: &Scenario) -> Vec<String> {
    let mut c: Vec<String> = [
        "ex", "ey", "ez", "evx", "evy", "evz", "roll", "pitch", "yaw", "eh",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    if let Some(t) = scn.cable_teams.first() {
        for &i in &t.agents {
            c.push(format!("{}.rotor_rms", scn.topology.nodes[i]));
        }
    }
    c
}

/// One run, sampled every `every` ticks: rows of (t, channels…). `ok` is false when the
/// physics failed (the remaining samples are absent).
fn one_run(scn: &Scenario, seed: u64, every: u64) -> Result<(Vec<Vec<f64>>, bool)> {
    let pc = scn
        .raw
        .payload_control
        .as_ref()
        .context("skein batch samples a [payload_control] run (the payload's tracking)")?;
    let mut sim = InProc::new(scn, seed)?;
    // The batch samples no tensions (they are outputs, not sensed): a tenth of a coop4 tick.
    sim.world.tensions = false;
    let mut rows = Vec::with_capacity((scn.ticks / every + 1) as usize);
    let mut ok = true;
    while !sim.world.done() {
        let tick = sim.world.tick;
        sim.tick(|w| {
            if tick % every != 0 {
                return;
            }
            let t = w.t();
            let team = w.cable_team(0);
            if !team.copies[0].alive {
                ok = false;
                return;
            }
            let s = &team.copies[0].s;
            let d = pc.trajectory.sample(t);
            let e = team.sys.base_x(s) - d.x;
            let ev = team.sys.base_v(s) - d.v;
            let r = team.sys.base_r(s);
            let rd = *nalgebra::Rotation3::from_axis_angle(&Vec3::z_axis(), d.yaw).matrix();
            let (ro, pi, ya) =
                nalgebra::Rotation3::from_matrix_unchecked(rd.transpose() * r).euler_angles();
            let mut row = vec![
                t,
                e.x,
                e.y,
                e.z,
                ev.x,
                ev.y,
                ev.z,
                ro,
                pi,
                ya,
                e.xy().norm(),
            ];
            for rpm in &team.copies[0].rpm {
                row.push((rpm.norm_squared() / 4.0).sqrt());
            }
            rows.push(row);
        });
        if !ok {
            break;
        }
    }
    Ok((rows, ok))
}

fn write_run(path: &Path, header: &str, rows: &[Vec<f64>], ok: bool, seed: u64) -> Result<()> {
    let mut s = String::with_capacity(rows.len() * 200);
    // Re-run it alone: `skein run <scenario> --inproc --seed <seed>`.
    let _ = writeln!(s, "# ok={ok} seed={seed}");
    let _ = writeln!(s, "{header}");
    for r in rows {
        for (j, v) in r.iter().enumerate() {
            if j > 0 {
                s.push(',');
            }
            // Shortest round-trip representation: reading it back gives the same bits.
            let _ = write!(s, "{v:?}");
        }
        s.push('\n');
    }
    std::fs::write(path, s).with_context(|| format!("writing {}", path.display()))
}

struct RunSeries {
    ok: bool,
    header: Vec<String>,
    rows: Vec<Vec<f64>>,
}

fn read_run(path: &Path) -> Result<RunSeries> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut lines = text.lines();
    let ok = lines.next().is_some_and(|l| l.starts_with("# ok=true"));
    let header = lines
        .next()
        .context("no header")?
        .split(',')
        .map(str::to_string)
        .collect();
    let mut rows = Vec::new();
    for (n, l) in lines.enumerate() {
        let r: Result<Vec<f64>, _> = l.split(',').map(str::parse::<f64>).collect();
        rows.push(r.with_context(|| format!("{}:{}: bad number", path.display(), n + 3))?);
    }
    Ok(RunSeries { ok, header, rows })
}

/// `batch.toml`: what a batch (or shard) folder holds.
#[derive(serde::Serialize, serde::Deserialize, Debug, Clone)]
struct BatchInfo {
    scenario: String,
    batch_seed: u64,
    runs: usize,
    shard: usize,
    shards: usize,
    duration: f64,
    sample_dt: f64,
}

pub fn run(a: BatchArgs) -> Result<u8> {
    if let Some(BatchCmd::Merge { dirs, out }) = a.merge {
        return merge(&dirs, &out);
    }
    let path = a.scenario.context("skein batch <scenario>")?;
    let scn = crate::procs::load(&path, a.duration)?;
    let spec = scn.raw.batch.clone();
    let runs = a.runs.or(spec.as_ref().map(|b| b.runs)).unwrap_or(1000);
    let sample_dt = spec.as_ref().map_or(0.1, |b| b.sample_dt);
    let every = ((sample_dt / scn.raw.time.control_dt).round() as u64).max(1);
    let (shard, shards) = match &a.shard {
        Some(s) => parse_shard(s)?,
        None => (0, 1),
    };
    let batch_seed = a.seed.unwrap_or(scn.raw.seed);
    let out = a
        .out
        .unwrap_or_else(|| PathBuf::from(format!("runs/{}-batch", scn.raw.name)));
    std::fs::create_dir_all(out.join("runs"))?;
    let info = BatchInfo {
        scenario: path.display().to_string(),
        batch_seed,
        runs,
        shard,
        shards,
        duration: scn.raw.duration,
        sample_dt: every as f64 * scn.raw.time.control_dt,
    };
    std::fs::write(out.join("batch.toml"), toml::to_string(&info)?)?;
    let mine: Vec<usize> = (0..runs).filter(|k| k % shards == shard).collect();
    let jobs = a
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .max(1);
    let header = std::iter::once("t".to_string())
        .chain(channels(&scn))
        .collect::<Vec<_>>()
        .join(",");
    let bar = indicatif::ProgressBar::new(mine.len() as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:40} {pos}/{len} runs  {elapsed_precise} elapsed, ETA {eta_precise}",
        )
        .expect("template"),
    );
    let next = AtomicUsize::new(0);
    let errors: Mutex<Vec<String>> = Mutex::new(Vec::new());
    let started = Instant::now();
    std::thread::scope(|s| {
        for _ in 0..jobs.min(mine.len().max(1)) {
            s.spawn(|| loop {
                let j = next.fetch_add(1, Ordering::Relaxed);
                let Some(&k) = mine.get(j) else { break };
                let seed = run_seed(batch_seed, k);
                let r = one_run(&scn, seed, every).and_then(|(rows, ok)| {
                    write_run(
                        &out.join("runs").join(format!("run-{k:05}.csv")),
                        &header,
                        &rows,
                        ok,
                        seed,
                    )
                });
                if let Err(e) = r {
                    errors.lock().expect("lock").push(format!("run {k}: {e:#}"));
                }
                bar.inc(1);
            });
        }
    });
    bar.finish();
    let wall = started.elapsed().as_secs_f64();
    if let Some(e) = errors.lock().expect("lock").first() {
        bail!("{e}");
    }
    println!(
        "{} runs of {} s in {:.1} s: {:.1} runs per minute on {jobs} jobs",
        mine.len(),
        scn.raw.duration,
        wall,
        mine.len() as f64 / wall * 60.0
    );
    if shards > 1 {
        println!(
            "shard {shard}/{shards} written to {}; combine with `skein batch merge <dirs> --out DIR`",
            out.display()
        );
        return Ok(0);
    }
    summarise(&scn, &out, runs, Some(wall))
}

fn merge(dirs: &[PathBuf], out: &Path) -> Result<u8> {
    if dirs.is_empty() {
        bail!("skein batch merge: no shard folders");
    }
    let mut infos = Vec::new();
    for d in dirs {
        let p = d.join("batch.toml");
        let t = std::fs::read_to_string(&p).with_context(|| format!("reading {}", p.display()))?;
        infos.push(toml::from_str::<BatchInfo>(&t).with_context(|| p.display().to_string())?);
    }
    let first = infos[0].clone();
    for (d, i) in dirs.iter().zip(&infos) {
        if i.batch_seed != first.batch_seed
            || i.runs != first.runs
            || i.shards != first.shards
            || i.scenario != first.scenario
        {
            bail!(
                "{}: not a shard of the same batch as {}",
                d.display(),
                dirs[0].display()
            );
        }
    }
    std::fs::create_dir_all(out.join("runs"))?;
    for d in dirs {
        for e in std::fs::read_dir(d.join("runs"))? {
            let e = e?;
            std::fs::copy(e.path(), out.join("runs").join(e.file_name()))?;
        }
    }
    let info = BatchInfo {
        shard: 0,
        shards: 1,
        ..first.clone()
    };
    std::fs::write(out.join("batch.toml"), toml::to_string(&info)?)?;
    let scn = crate::procs::load(Path::new(&first.scenario), Some(first.duration))?;
    summarise(&scn, out, first.runs, None)
}

/// Envelopes and batch metrics from `runs/` in run order; `summary.toml`, `envelopes.csv`,
/// the plots; exit 0 when every batch criterion passes.
fn summarise(scn: &Scenario, out: &Path, runs: usize, wall: Option<f64>) -> Result<u8> {
    let mut series = Vec::with_capacity(runs);
    for k in 0..runs {
        let p = out.join("runs").join(format!("run-{k:05}.csv"));
        if !p.exists() {
            bail!("{}: run {k} missing (a shard not merged?)", p.display());
        }
        series.push(read_run(&p)?);
    }
    let header = series[0].header.clone();
    let nch = header.len() - 1;
    let n_t = series.iter().map(|s| s.rows.len()).max().unwrap_or(0);
    let failed = series.iter().filter(|s| !s.ok).count();
    let good: Vec<&RunSeries> = series
        .iter()
        .filter(|s| s.ok && s.rows.len() == n_t)
        .collect();
    // Per sample and channel: mean and population σ over the good runs, in run order.
    let mut env = String::from("t");
    for h in &header[1..] {
        let _ = write!(env, ",{h}_mean,{h}_std,{h}_lo3,{h}_hi3,{h}_min,{h}_max");
    }
    env.push('\n');
    let catch_up = scn.raw.payload_control.as_ref().map_or(0.0, |p| p.catch_up);
    let idx = |name: &str| header.iter().position(|h| h == name).map(|i| i - 1);
    let (ih, iz) = (idx("eh"), idx("ez"));
    let (mut h3, mut v3, mut hmean_max) = (f64::NAN, f64::NAN, f64::NAN);
    let nmax = |a: f64, b: f64| if a.is_nan() { b } else { a.max(b) };
    let mut means = vec![vec![0.0; nch]; n_t];
    let mut stds = vec![vec![0.0; nch]; n_t];
    for j in 0..n_t {
        let t = good.first().map_or(f64::NAN, |s| s.rows[j][0]);
        let _ = write!(env, "{t:?}");
        for c in 0..nch {
            let n = good.len() as f64;
            let mean = good.iter().map(|s| s.rows[j][c + 1]).sum::<f64>() / n;
            let var = good
                .iter()
                .map(|s| (s.rows[j][c + 1] - mean).powi(2))
                .sum::<f64>()
                / n;
            let sd = var.sqrt();
            let lo = good
                .iter()
                .map(|s| s.rows[j][c + 1])
                .fold(f64::INFINITY, f64::min);
            let hi = good
                .iter()
                .map(|s| s.rows[j][c + 1])
                .fold(f64::NEG_INFINITY, f64::max);
            means[j][c] = mean;
            stds[j][c] = sd;
            let _ = write!(
                env,
                ",{mean:?},{sd:?},{:?},{:?},{lo:?},{hi:?}",
                mean - 3.0 * sd,
                mean + 3.0 * sd
            );
        }
        env.push('\n');
        if t >= catch_up {
            if let Some(c) = ih {
                h3 = nmax(h3, means[j][c] + 3.0 * stds[j][c]);
                hmean_max = nmax(hmean_max, means[j][c]);
            }
            if let Some(c) = iz {
                v3 = nmax(v3, means[j][c].abs() + 3.0 * stds[j][c]);
            }
        }
    }
    std::fs::write(out.join("envelopes.csv"), env)?;
    let metrics: Vec<(String, f64)> = vec![
        ("runs".into(), runs as f64),
        ("runs_failed".into(), failed as f64),
        ("payload_err_h_3sigma_max_m".into(), h3),
        ("payload_err_h_mean_max_m".into(), hmean_max),
        ("payload_err_v_3sigma_max_m".into(), v3),
    ];
    // The wall time is this machine's, not the batch's: it goes beside the summary, which a
    // merge reproduces byte for byte.
    if let Some(w) = wall {
        std::fs::write(
            out.join("timing.toml"),
            format!(
                "wall_time_s = {}\nruns_per_minute = {}\n",
                skein_world::outputs::toml_f64(w),
                skein_world::outputs::toml_f64(runs as f64 / w * 60.0)
            ),
        )?;
    }
    let mut s = String::from("[metrics]\n");
    for (k, v) in &metrics {
        let _ = writeln!(s, "{k} = {}", skein_world::outputs::toml_f64(*v));
    }
    let mut pass = true;
    s.push_str("\n[criteria]\n");
    println!("batch metrics:");
    for (k, v) in &metrics {
        println!("  {k:32} {v:.4}");
    }
    println!("criteria:");
    if let Some(b) = &scn.raw.batch {
        for (name, rule) in &b.criteria {
            let v = metrics
                .iter()
                .find(|(k, _)| *k == rule.metric)
                .map_or(f64::NAN, |(_, v)| *v);
            let (limit, ok) = rule.judge(v);
            pass &= ok;
            let _ = writeln!(
                s,
                "{name} = {{ metric = {:?}, value = {}, limit = {}, pass = {ok} }}",
                rule.metric,
                skein_world::outputs::toml_f64(v),
                skein_world::outputs::toml_f64(limit)
            );
            println!(
                "  [{}] {name:28} value {v:.4} limit {limit:.4}",
                if ok { "PASS" } else { "FAIL" }
            );
        }
    }
    let mut f = std::fs::File::create(out.join("summary.toml"))?;
    f.write_all(s.as_bytes())?;
    if let Err(e) = plot_envelopes(out, &header, &means, &stds, &good) {
        tracing::warn!("batch plots: {e:#}");
    }
    println!(
        "outputs: {} (summary.toml, envelopes.csv, plots/, runs/)",
        out.display()
    );
    println!("result: {}", if pass { "PASS" } else { "FAIL" });
    Ok(if pass { 0 } else { 1 })
}

/// Mean and ±3σ against time (Fig. 4.10–4.11): position, velocity and attitude errors, and
/// the rotor RMS per carrier.
fn plot_envelopes(
    out: &Path,
    header: &[String],
    means: &[Vec<f64>],
    stds: &[Vec<f64>],
    good: &[&RunSeries],
) -> Result<()> {
    use plotters::prelude::*;
    crate::plot::register_font();
    let dir = out.join("plots");
    std::fs::create_dir_all(&dir)?;
    let t: Vec<f64> = good
        .first()
        .map(|s| s.rows.iter().map(|r| r[0]).collect())
        .unwrap_or_default();
    if t.is_empty() {
        return Ok(());
    }
    let groups: Vec<(&str, Vec<&str>, &str)> = vec![
        ("position_error", vec!["ex", "ey", "ez"], "m"),
        ("velocity_error", vec!["evx", "evy", "evz"], "m/s"),
        ("attitude_error", vec!["roll", "pitch", "yaw"], "rad"),
    ];
    let rotors: Vec<String> = header
        .iter()
        .filter(|h| h.ends_with(".rotor_rms"))
        .cloned()
        .collect();
    let mut all = groups;
    let rot_refs: Vec<&str> = rotors.iter().map(String::as_str).collect();
    all.push(("rotor_rms", rot_refs, "rpm"));
    for (name, chans, unit) in all {
        let file = dir.join(format!("montecarlo_{name}.png"));
        let root = BitMapBackend::new(&file, (1000, 260 * chans.len() as u32)).into_drawing_area();
        root.fill(&WHITE)?;
        let areas = root.split_evenly((chans.len(), 1));
        for (area, ch) in areas.iter().zip(&chans) {
            let c = header.iter().position(|h| h == ch).context("channel")? - 1;
            let lo: Vec<f64> = (0..t.len())
                .map(|j| means[j][c] - 3.0 * stds[j][c])
                .collect();
            let hi: Vec<f64> = (0..t.len())
                .map(|j| means[j][c] + 3.0 * stds[j][c])
                .collect();
            let (ymin, ymax) = lo
                .iter()
                .chain(&hi)
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                    (a.min(v), b.max(v))
                });
            let pad = 0.05 * (ymax - ymin).max(1e-9);
            let mut chart = ChartBuilder::on(area)
                .caption(
                    format!("{ch} ({unit}): mean and ±3σ over {} runs", good.len()),
                    ("sans-serif", 16),
                )
                .margin(8)
                .x_label_area_size(28)
                .y_label_area_size(60)
                .build_cartesian_2d(t[0]..*t.last().unwrap(), (ymin - pad)..(ymax + pad))?;
            chart.configure_mesh().x_desc("t (s)").draw()?;
            chart.draw_series(LineSeries::new(
                t.iter().enumerate().map(|(j, &x)| (x, means[j][c])),
                &BLUE,
            ))?;
            for b in [&lo, &hi] {
                chart.draw_series(LineSeries::new(
                    t.iter().zip(b.iter()).map(|(&x, &y)| (x, y)),
                    &RED,
                ))?;
            }
        }
        root.present()?;
    }
    Ok(())
}
