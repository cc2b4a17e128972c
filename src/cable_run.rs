//! `skein run` for cable scenarios (`kind = "cable"`): the N-link cable against the catenary,
//! and the open-loop slung-load systems under the Lie-group VI and RK4 side by side.
//!
//! Vehicles stay agents. `skein run` on a dynamic cable scenario launches, as for the
//! multirotors, a world process (`skein world`, which integrates the whole coupled
//! vehicles–cables–payload system and owns the clock, here in this module's [`run_dynamic`])
//! and one agent process per vehicle (`skein agent --id uavN`, running
//! `skein_agent::cable::CableFlight`), in lockstep over zenoh on 127.0.0.1 (the world hosts
//! the router on a free port). Every control tick (`control_dt`, default 10 ms = 10 physics
//! substeps at h = 1 ms) the world sends each agent a `CableStateMsg` — its own state plus what
//! it senses of the cable (direction of its last link, payload attachment point relative to
//! it) — and takes back a `CableCmdMsg` (thrust and moment), held over the tick's substeps.
//!
//! VI and RK4 side by side: the world steps both integrator copies each tick; the state
//! message carries the agent's view in each copy and the agent answers with one command per
//! copy (the open-loop law gives the same one to both), so the copies differ only in the
//! integrator.
//!
//! Faults as for multirotors: an agent whose liveliness token vanishes is `agent_lost` (the
//! world stops waiting for it and holds its last command), one that misses `agent_timeout`
//! is `agent_hung`; agents exit when the world's token vanishes. `--inproc` calls the same
//! `CableFlight` from the same loop with no zenoh, so its `metrics.csv` is bit-identical.
//! The catenary has no vehicles and stays world-only in this process.
//!
//! Outputs follow the other runs: `metrics.csv`, `summary.toml` (metrics and criteria),
//! `events.log`, `recording.rrd`, `plots/` and (distributed) `processes.toml` and `logs/`.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use skein_agent::cable::CableFlight;
use skein_core::math::{Vec3, GRAVITY};
use skein_core::msg::{
    CableCmdMsg, CableSensed, CableStateMsg, EndReason, MAX_COPIES, WIRE_VERSION,
};
use skein_core::scenario_cable::{CableModel, CableScenario};
use skein_world::cable_process::CableBus;
use skein_world::cable_world::{build, from_wire, to_wire, CableWorld};
use skein_world::dynamics::cable;
use skein_world::dynamics::catenary::Catenary;
use skein_world::dynamics::slung;
use skein_world::integrators::lie_vi::{CableIntegrator, ViSettings};
use skein_world::viz_cable::CableViz;

use crate::launcher::RunArgs;

fn load(path: &Path, duration: Option<f64>) -> Result<CableScenario> {
    let mut scn = CableScenario::load(path)?;
    if let Some(d) = duration {
        scn.raw.duration = d;
    }
    check_criteria(&scn)?;
    Ok(scn)
}

/// Run a cable scenario; returns the exit code (0 pass, 1 a criterion failed).
pub fn run(a: &RunArgs) -> Result<u8> {
    let scn = load(&a.scenario, a.duration)?;
    let out = a.out.clone().unwrap_or_else(|| {
        PathBuf::from("runs").join(format!("{}-{}", scn.raw.name, crate::launcher::now_stamp()))
    });
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let rrd = (!a.no_recording && scn.raw.recording.rerun).then(|| out.join("recording.rrd"));
    let t0 = Instant::now();
    if scn.model != CableModel::Catenary && !a.inproc {
        if a.secure || a.realtime.is_some() {
            anyhow::bail!("cable runs support neither --secure nor --realtime yet");
        }
        println!(
            "skein run {} ({:?}, distributed: world + {} agent processes, open loop): {} s at h = {} s, control_dt = {} s, with {:?} -> {}",
            scn.raw.name,
            scn.model,
            scn.vehicle_ids().len(),
            scn.raw.duration,
            scn.raw.h,
            scn.raw.control_dt,
            scn.raw.integrators,
            out.display()
        );
        return distributed(a, &scn, &out, t0);
    }
    let mut res = match scn.model {
        CableModel::Catenary => {
            println!(
                "skein run {} (catenary, world-only) -> {}",
                scn.raw.name,
                out.display()
            );
            run_catenary(&scn, &out, rrd.as_deref())?
        }
        _ => {
            println!(
                "skein run {} ({:?}, in-process, open loop): {} s at h = {} s, control_dt = {} s, with {:?} -> {}",
                scn.raw.name,
                scn.model,
                scn.raw.duration,
                scn.raw.h,
                scn.raw.control_dt,
                scn.raw.integrators,
                out.display()
            );
            let fsw = (0..scn.vehicle_ids().len())
                .map(|i| CableFlight::new(&scn, i))
                .collect::<Result<Vec<_>, _>>()?;
            run_dynamic(&scn, &out, rrd.as_deref(), &mut Agents::InProc(fsw))?
        }
    };
    res.metrics
        .insert("wall_time_s".into(), t0.elapsed().as_secs_f64());
    let code = write_summary(&scn, &out, &res)?;
    plots(a, &out);
    print_summary(&scn, &res, code, t0.elapsed().as_secs_f64(), &out);
    Ok(code)
}

fn plots(a: &RunArgs, out: &Path) {
    if !a.no_plots {
        match crate::plot_cable::run(out) {
            Ok(n) => println!("wrote {n} plots to {}", out.join("plots").display()),
            Err(e) => eprintln!("plots: {e:#}"),
        }
    }
}

/// `skein run` of a dynamic cable scenario as separate processes: the world and one agent
/// per vehicle, as children; then the plots and the summary from the world's summary.toml.
fn distributed(a: &RunArgs, scn: &CableScenario, out: &Path, t0: Instant) -> Result<u8> {
    use crate::launcher::{free_port, spawn_env, wait_port, write_processes, Proc};
    let exe = std::env::current_exe().context("locating the skein binary")?;
    let logs = out.join("logs");
    std::fs::create_dir_all(&logs)?;
    let scen = a.scenario.display().to_string();
    let run_id = format!(
        "{}-{}-{}",
        scn.raw.name,
        crate::launcher::now_stamp(),
        std::process::id()
    );
    let (world_net, peer_net, port) = match &a.zenoh_connect {
        Some(ep) => (
            vec!["--zenoh-connect".to_string(), ep.clone()],
            vec!["--zenoh-connect".to_string(), ep.clone()],
            None,
        ),
        None => {
            let port = free_port()?;
            let ep = format!("tcp/127.0.0.1:{port}");
            (
                vec!["--zenoh-listen".into(), ep.clone(), "--lowlatency".into()],
                vec!["--zenoh-connect".into(), ep, "--lowlatency".into()],
                Some(port),
            )
        }
    };
    let mut wargs: Vec<String> = vec![
        "world".into(),
        "--scenario".into(),
        scen.clone(),
        "--run-id".into(),
        run_id.clone(),
        "--out".into(),
        out.display().to_string(),
    ];
    wargs.extend(world_net);
    if let Some(d) = a.duration {
        wargs.extend(["--duration".into(), d.to_string()]);
    }
    if a.no_recording {
        wargs.push("--no-recording".into());
    }
    let mut procs = vec![Proc {
        id: "world".into(),
        child: spawn_env(&exe, &wargs, &logs.join("world.log"), &[])?,
    }];
    let ptoml = out.join("processes.toml");
    write_processes(&ptoml, &procs, None)?;
    if let Some(port) = port {
        if let Err(e) = wait_port(port, &mut procs[0].child, Duration::from_secs(30)) {
            for p in &mut procs {
                let _ = p.child.kill();
                let _ = p.child.wait();
            }
            return Err(e);
        }
    }
    for id in scn.vehicle_ids() {
        let mut aargs: Vec<String> = vec![
            "agent".into(),
            "--id".into(),
            id.clone(),
            "--scenario".into(),
            scen.clone(),
            "--run-id".into(),
            run_id.clone(),
        ];
        aargs.extend(peer_net.iter().cloned());
        procs.push(Proc {
            child: spawn_env(&exe, &aargs, &logs.join(format!("{id}.log")), &[])?,
            id,
        });
    }
    write_processes(&ptoml, &procs, None)?;
    println!("processes ({}):", ptoml.display());
    for p in &procs {
        print!("  {}={}", p.id, p.child.id());
    }
    println!();
    let status = procs[0].child.wait()?;
    // Agents exit on the world's end message or on losing its token.
    let t1 = Instant::now();
    let mut bad = Vec::new();
    for p in procs.iter_mut().skip(1) {
        loop {
            match p.child.try_wait()? {
                Some(st) => {
                    if st.code() != Some(0) {
                        bad.push(format!("{}:{:?}", p.id, st.code()));
                    }
                    break;
                }
                None if t1.elapsed() > Duration::from_secs(5) => {
                    let _ = p.child.kill();
                    let _ = p.child.wait();
                    bad.push(format!("{}:killed", p.id));
                    eprintln!("{} did not exit after the world; killed", p.id);
                    break;
                }
                None => std::thread::sleep(Duration::from_millis(10)),
            }
        }
    }
    if !bad.is_empty() {
        eprintln!("processes that did not finish cleanly: {}", bad.join(" "));
    }
    let path = out.join("summary.toml");
    let Ok(text) = std::fs::read_to_string(&path) else {
        eprintln!(
            "world exited with {:?} without a summary; see {}",
            status.code(),
            logs.join("world.log").display()
        );
        return Ok(1);
    };
    let t: toml::Table = text
        .parse()
        .with_context(|| format!("parsing {}", path.display()))?;
    let mut res = RunResult::default();
    if let Some(m) = t.get("metrics").and_then(|m| m.as_table()) {
        for (k, v) in m {
            if let Some(f) = v.as_float() {
                res.metrics.insert(k.clone(), f);
            }
        }
    }
    let all = t
        .get("criteria")
        .and_then(|c| c.as_table())
        .is_some_and(|c| {
            c.values()
                .all(|v| v.get("pass").and_then(|p| p.as_bool()) == Some(true))
        });
    let code = if all && matches!(status.code(), Some(0)) {
        0
    } else {
        1
    };
    plots(a, out);
    print_summary(scn, &res, code, t0.elapsed().as_secs_f64(), out);
    Ok(code)
}

/// `skein world` on a dynamic cable scenario: the world process of a distributed cable run.
pub fn world_process(a: &crate::procs::WorldCmd) -> Result<u8> {
    let scn = load(&a.scenario, a.duration)?;
    if scn.model == CableModel::Catenary {
        anyhow::bail!("the catenary has no vehicles: run it with `skein run`");
    }
    if a.realtime.is_some() || a.keys.is_some() || a.secure_dict.is_some() || a.connect.is_some() {
        anyhow::bail!(
            "a cable world supports none of --realtime, --keys, --secure-dict, --connect yet"
        );
    }
    let run_id = a.net.run_id.clone().unwrap_or_else(|| scn.raw.name.clone());
    let out = &a.out;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let rrd = (!a.no_recording && scn.raw.recording.rerun).then(|| out.join("recording.rrd"));
    let t0 = Instant::now();
    let cfg = crate::procs::bus_config(&a.net, true)?;
    let ids = scn.vehicle_ids();
    let mut bus = CableBus::open(
        &cfg,
        &run_id,
        &ids,
        Duration::from_secs_f64(scn.raw.agent_timeout),
    )?;
    bus.wait_agents(Duration::from_secs(30))?;
    tracing::info!(
        agents = ids.len(),
        startup_ms = t0.elapsed().as_millis() as u64,
        "all agents up; running"
    );
    println!("all agents up; running");
    let mut agents = Agents::Bus(Box::new(bus));
    let ticks = (scn.raw.duration / scn.raw.h).round() as u64 / scn.substeps();
    let res = run_dynamic(&scn, out, rrd.as_deref(), &mut agents);
    if let Agents::Bus(b) = agents {
        b.finish(
            ticks,
            if res.is_ok() {
                EndReason::Finished
            } else {
                EndReason::Aborted
            },
        );
    }
    let mut res = res?;
    res.metrics
        .insert("wall_time_s".into(), t0.elapsed().as_secs_f64());
    let code = write_summary(&scn, out, &res)?;
    print_summary(&scn, &res, code, t0.elapsed().as_secs_f64(), out);
    Ok(code)
}

/// One-screen summary with enough digits for the small numbers these runs report.
fn print_summary(scn: &CableScenario, res: &RunResult, code: u8, wall: f64, out: &Path) {
    println!("\n== summary ({}) ==", out.join("summary.toml").display());
    for (k, v) in &res.metrics {
        if !k.starts_with("case") {
            println!("  {k:<34} {v:.4e}");
        }
    }
    println!("criteria:");
    for (name, c) in &scn.raw.criteria {
        let v = res.metrics.get(&c.metric).copied().unwrap_or(f64::NAN);
        let (lim, pass, op) = match (c.max, c.min) {
            (Some(m), _) => (m, v <= m, "<="),
            (_, Some(m)) => (m, v >= m, ">="),
            _ => (f64::NAN, false, "?"),
        };
        println!(
            "  [{}] {name:<28} {:<30} {v:.4e} {op} {lim:.4e}",
            if pass { "PASS" } else { "FAIL" },
            c.metric
        );
    }
    println!(
        "wall time {wall:.1} s; outputs: metrics.csv summary.toml events.log recording.rrd plots/"
    );
    println!("result: {}", if code == 0 { "PASS" } else { "FAIL" });
}

/// Every metric a run of this scenario reports (criteria are checked against it up front).
fn metric_names(scn: &CableScenario) -> Vec<String> {
    let mut v: Vec<String> = Vec::new();
    if scn.model == CableModel::Catenary {
        for (ci, c) in scn.raw.catenary.iter().enumerate() {
            for k in ["catenary_a", "catenary_t_start", "catenary_t_end"] {
                v.push(format!("case{ci}_{k}"));
            }
            for n in &c.links {
                for k in ["shape_err_m", "shape_err_rel", "end_tension_err_rel"] {
                    v.push(format!("case{ci}_n{n}_{k}"));
                }
            }
        }
        for k in [
            "shape_err_shrink_ratio_min",
            "tension_err_shrink_ratio_min",
            "shape_err_rel_at_max_n",
            "end_tension_err_rel_at_max_n",
            "nlink_equilibrium_residual",
        ] {
            v.push(k.into());
        }
    } else {
        for n in &scn.raw.integrators {
            for k in [
                "energy_drift_rel",
                "energy_err_first_tenth",
                "energy_err_last_tenth",
                "energy_growth",
                "momentum_drift_rel",
                "q_norm_err_max",
                "orth_err_max",
                "twist_err_max",
                "diverged",
                "divergence_time_s",
                "failed",
                "time_q_norm_exceeded_s",
                "time_energy_exceeded_s",
                "time_payload_drift_exceeded_s",
                "payload_horizontal_max_m",
                "us_per_step",
                "realtime_factor",
            ] {
                v.push(format!("{n}_{k}"));
            }
            if n == "vi" {
                for k in [
                    "vi_newton_iters_max",
                    "vi_newton_iters_mean",
                    "vi_exact_newton_steps",
                ] {
                    v.push(k.into());
                }
            }
        }
        if scn.raw.integrators.iter().any(|n| n == "vi")
            && scn.raw.integrators.iter().any(|n| n == "rk4")
        {
            for k in [
                "rk4_over_vi_energy_drift",
                "rk4_over_vi_q_norm_err",
                "rk4_over_vi_momentum_drift",
            ] {
                v.push(k.into());
            }
        }
        for k in [
            "control_ticks",
            "commands_held",
            "commands_rejected",
            "run_realtime_factor",
        ] {
            v.push(k.into());
        }
    }
    v.push("wall_time_s".into());
    v
}

fn check_criteria(scn: &CableScenario) -> Result<()> {
    let names = metric_names(scn);
    for (name, c) in &scn.raw.criteria {
        if !names.contains(&c.metric) {
            return Err(scn
                .error(
                    &format!("criteria.{name}.metric"),
                    format!(
                        "unknown metric {:?}; this scenario reports: {}",
                        c.metric,
                        names.join(", ")
                    ),
                )
                .into());
        }
    }
    Ok(())
}

#[derive(Default)]
struct RunResult {
    metrics: BTreeMap<String, f64>,
    info: BTreeMap<String, String>,
}

fn write_summary(scn: &CableScenario, out: &Path, res: &RunResult) -> Result<u8> {
    let mut s = String::new();
    writeln!(s, "# skein cable run: {}", scn.raw.name)?;
    writeln!(s, "scenario = {:?}", scn.path.display().to_string())?;
    writeln!(s, "\n[info]")?;
    for (k, v) in &res.info {
        writeln!(s, "{k} = {v:?}")?;
    }
    writeln!(s, "\n[metrics]")?;
    for (k, v) in &res.metrics {
        writeln!(s, "{k} = {}", toml_f(*v))?;
    }
    writeln!(s, "\n[criteria]")?;
    let mut all = true;
    for (name, c) in &scn.raw.criteria {
        let Some(&value) = res.metrics.get(&c.metric) else {
            return Err(scn
                .error(
                    &format!("criteria.{name}.metric"),
                    format!(
                        "unknown metric {:?}; this run produces: {}",
                        c.metric,
                        res.metrics.keys().cloned().collect::<Vec<_>>().join(", ")
                    ),
                )
                .into());
        };
        let (limit, pass) = match (c.max, c.min) {
            (Some(m), _) => (m, value <= m),
            (_, Some(m)) => (m, value >= m),
            _ => unreachable!("validated"),
        };
        all &= pass;
        writeln!(
            s,
            "{name} = {{ metric = {:?}, value = {}, limit = {}, kind = {:?}, pass = {pass} }}",
            c.metric,
            toml_f(value),
            toml_f(limit),
            if c.max.is_some() { "max" } else { "min" }
        )?;
    }
    std::fs::write(out.join("summary.toml"), s)?;
    Ok(if all { 0 } else { 1 })
}

fn toml_f(v: f64) -> String {
    if v.is_finite() {
        format!("{v:e}")
    } else if v.is_nan() {
        "nan".into()
    } else if v > 0.0 {
        "inf".into()
    } else {
        "-inf".into()
    }
}

fn arr(a: [f64; 3]) -> Vec3 {
    Vec3::new(a[0], a[1], a[2])
}

// ---------------------------------------------------------------- catenary (Fig. 2.6)

fn run_catenary(scn: &CableScenario, out: &Path, rrd: Option<&Path>) -> Result<RunResult> {
    let g = scn.raw.gravity.unwrap_or(GRAVITY);
    let mut res = RunResult::default();
    let mut csv = String::from(
        "case,links,joint,arc_s,x,y,z,cat_x,cat_y,cat_z,tension_nlink,tension_catenary\n",
    );
    let mut events = String::new();
    let mut viz = rrd.map(|p| CableViz::new(p, &scn.raw.name)).transpose()?;
    let mut shape_ratio_min = f64::INFINITY;
    let mut tension_ratio_min = f64::INFINITY;
    let mut last_shape: f64 = 0.0;
    let mut last_tension: f64 = 0.0;
    let mut eq_res: f64 = 0.0;
    for (ci, case) in scn.raw.catenary.iter().enumerate() {
        let (a, b) = (arr(case.start), arr(case.end));
        let w0 = case.mass * g / case.length;
        let cat = Catenary::between(a, b, case.length, w0)
            .map_err(|e| scn.error(&format!("catenary[{ci}]"), e.to_string()))?;
        let (t1, t2) = cat.end_tensions();
        res.metrics.insert(format!("case{ci}_catenary_a"), cat.a);
        res.metrics.insert(format!("case{ci}_catenary_t_start"), t1);
        res.metrics.insert(format!("case{ci}_catenary_t_end"), t2);
        let mut prev: Option<(f64, f64)> = None;
        for (k, &n) in case.links.iter().enumerate() {
            let sh = cable::static_between(a, b, n, case.length, case.mass, g)
                .with_context(|| format!("case {ci}, N = {n}"))?;
            // The shape is an equilibrium of the dynamic model (eq. 2.4 with the far end
            // forced by the support): report the residual acceleration.
            let sys = cable::nlink(a, n, case.length, case.mass, g)?;
            let s = sh.state(&sys, a);
            eq_res = eq_res.max(sh.equilibrium_residual(&sys, &s, &mut sys.workspace())?);
            let l = case.length / n as f64;
            let mut shape: f64 = 0.0;
            for (j, p) in sh.joints.iter().enumerate() {
                let sarc = l * j as f64;
                let c = cat.point_at_arc(sarc);
                shape = shape.max((p - c).norm());
                let tn = if j == 0 {
                    sh.start_force.norm()
                } else if j == n {
                    sh.end_force.norm()
                } else {
                    0.5 * (sh.link_tension[j - 1] + sh.link_tension[j])
                };
                writeln!(
                    csv,
                    "{ci},{n},{j},{sarc:.6},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{tn:.9},{:.9}",
                    p.x,
                    p.y,
                    p.z,
                    c.x,
                    c.y,
                    c.z,
                    cat.tension_at_arc(sarc)
                )?;
            }
            let te1 = (sh.start_force.norm() - t1).abs() / t1;
            let te2 = (sh.end_force.norm() - t2).abs() / t2;
            let tens = te1.max(te2);
            res.metrics
                .insert(format!("case{ci}_n{n}_shape_err_m"), shape);
            res.metrics
                .insert(format!("case{ci}_n{n}_shape_err_rel"), shape / case.length);
            res.metrics
                .insert(format!("case{ci}_n{n}_end_tension_err_rel"), tens);
            println!(
                "  case {ci} N = {n:>3}: shape error {shape:.3e} m, end tension error {:.3e} / {:.3e} (start/end, relative)",
                te1, te2
            );
            if let Some((ps, pt)) = prev {
                shape_ratio_min = shape_ratio_min.min(ps / shape);
                tension_ratio_min = tension_ratio_min.min(pt / tens);
            }
            prev = Some((shape, tens));
            if k + 1 == case.links.len() {
                last_shape = last_shape.max(shape / case.length);
                last_tension = last_tension.max(tens);
            }
            if let Some(v) = viz.as_mut() {
                v.log_static_cable(ci, n, &sh.joints, &sh.link_tension, &cat)?;
            }
            writeln!(events, "t=0 wall_ms={} catenary_case {ci} links {n} shape_err {shape:.3e} tension_err {tens:.3e}", wall_ms())?;
        }
    }
    res.metrics
        .insert("shape_err_shrink_ratio_min".into(), shape_ratio_min);
    res.metrics
        .insert("tension_err_shrink_ratio_min".into(), tension_ratio_min);
    res.metrics
        .insert("shape_err_rel_at_max_n".into(), last_shape);
    res.metrics
        .insert("end_tension_err_rel_at_max_n".into(), last_tension);
    res.metrics
        .insert("nlink_equilibrium_residual".into(), eq_res);
    res.info.insert("kind".into(), "catenary".into());
    res.info.insert(
        "method".into(),
        "N-link static equilibrium (each link along the tension at its centre, Newton on the start tension) vs analytical catenary eq. 2.6-2.7; errors at the joints at equal arc length".into(),
    );
    std::fs::write(out.join("metrics.csv"), csv)?;
    std::fs::write(out.join("events.log"), events)?;
    if let Some(v) = viz {
        v.finish();
    }
    Ok(res)
}

/// `metrics.csv` of a cable run, written as the run goes: rows are appended in memory and
/// drained to disk every 0.5 s, at the end, and on every other exit path (drop), so a crash
/// leaves what was recorded up to half a second before it. A write error fails the run at
/// `finish`. (`events.log` is the world's `EventLog`, flushed with it.)
struct Streamed {
    path: PathBuf,
    file: std::io::BufWriter<std::fs::File>,
    buf: String,
    last: Instant,
    error: Option<std::io::Error>,
}

impl Streamed {
    fn create(path: PathBuf, first: String) -> Result<Self> {
        let file =
            std::fs::File::create(&path).with_context(|| format!("creating {}", path.display()))?;
        Ok(Self {
            path,
            file: std::io::BufWriter::new(file),
            buf: first,
            last: Instant::now(),
            error: None,
        })
    }
    fn push(&mut self, c: char) {
        self.buf.push(c);
    }
    fn push_str(&mut self, s: &str) {
        self.buf.push_str(s);
    }
    fn drain(&mut self) {
        use std::io::Write as _;
        let r = self
            .file
            .write_all(self.buf.as_bytes())
            .and_then(|()| self.file.flush());
        self.buf.clear();
        self.last = Instant::now();
        if let (Err(e), None) = (r, &self.error) {
            self.error = Some(e);
        }
    }
    /// Drain when the flush period has passed; `true` when it did.
    fn tick(&mut self) -> bool {
        let due = self.last.elapsed() >= Duration::from_millis(500);
        if due {
            self.drain();
        }
        due
    }
    fn finish(mut self) -> Result<()> {
        self.drain();
        match self.error.take() {
            Some(e) => Err(anyhow::anyhow!(
                "outputs incomplete: {}: {e}",
                self.path.display()
            )),
            None => Ok(()),
        }
    }
}

impl std::fmt::Write for Streamed {
    fn write_str(&mut self, s: &str) -> std::fmt::Result {
        self.buf.push_str(s);
        Ok(())
    }
}

impl Drop for Streamed {
    fn drop(&mut self) {
        if !self.buf.is_empty() {
            self.drain();
        }
    }
}

fn wall_ms() -> u128 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_millis())
        .unwrap_or(0)
}

// ---------------------------------------------------------------- dynamics (Fig. 2.22–2.26)

/// Where each vehicle's command comes from: its agent's flight software called in this
/// process, or its agent process over zenoh. The runner's loop is the same for both.
pub(crate) enum Agents {
    InProc(Vec<CableFlight>),
    Bus(Box<CableBus>),
}

impl Agents {
    fn exchange(
        &mut self,
        tick: u64,
        states: &[CableStateMsg],
        cmds: &mut [Option<CableCmdMsg>],
        events: &mut Vec<(u128, String)>,
    ) {
        match self {
            Agents::InProc(fsw) => {
                for ((f, st), c) in fsw.iter_mut().zip(states).zip(cmds.iter_mut()) {
                    *c = Some(f.update(st));
                }
            }
            Agents::Bus(b) => b.exchange(tick, states, cmds, events),
        }
    }

    fn label(&self) -> &'static str {
        match self {
            Agents::InProc(_) => "in-process",
            Agents::Bus(_) => "distributed",
        }
    }
}

struct Track {
    name: &'static str,
    integ: CableIntegrator,
    world: CableWorld,
    alive: bool,
    /// Hard failure (integrator error or blow-up): integration stopped.
    failed_at: Option<f64>,
    /// First crossing of a divergence threshold (integration continues).
    diverged_at: Option<f64>,
    t_q_exceeded: Option<f64>,
    t_e_exceeded: Option<f64>,
    t_drift_exceeded: Option<f64>,
    drift_max: f64,
    step_secs: f64,
    steps: u64,
    e_max: f64,
    e_first: f64,
    e_last: f64,
    p_max: f64,
    q_max: f64,
    orth_max: f64,
    twist_max: f64,
    iters_max: usize,
    iters_sum: u64,
}

fn run_dynamic(
    scn: &CableScenario,
    out: &Path,
    rrd: Option<&Path>,
    agents: &mut Agents,
) -> Result<RunResult> {
    let r = &scn.raw;
    let (sys, s0) = build(scn)?;
    let u = slung::hover_inputs(&sys);
    let h = r.h;
    let n_steps = (r.duration / h).round() as u64;
    let every = ((r.sample_dt / h).round() as u64).max(1);
    let frame_every = ((r.recording.frame_dt / h).round() as u64).max(1);
    let set = ViSettings {
        tol: r.vi.tol,
        max_iter: r.vi.max_iter,
    };
    let d0 = sys.diagnostics(&s0, &u);
    let cable_len = r.cable.as_ref().map_or(1.0, |c| c.length);
    let e_scale = sys.total_mass() * sys.gravity * cable_len;
    let p_scale = sys.total_mass() * (sys.gravity * cable_len).sqrt();
    let mut tracks: Vec<Track> = r
        .integrators
        .iter()
        .map(|n| {
            let (name, integ) = if n == "vi" {
                ("vi", CableIntegrator::Vi)
            } else {
                ("rk4", CableIntegrator::Rk4)
            };
            Track {
                name,
                integ,
                world: CableWorld::new(sys.clone(), s0.clone(), integ, h, set),
                alive: true,
                failed_at: None,
                diverged_at: None,
                t_q_exceeded: None,
                t_e_exceeded: None,
                t_drift_exceeded: None,
                drift_max: 0.0,
                step_secs: 0.0,
                steps: 0,
                e_max: 0.0,
                e_first: 0.0,
                e_last: 0.0,
                p_max: 0.0,
                q_max: 0.0,
                orth_max: 0.0,
                twist_max: 0.0,
                iters_max: 0,
                iters_sum: 0,
            }
        })
        .collect();
    let mut header = String::from("t");
    for tr in &tracks {
        for col in [
            "energy_rel",
            "momentum_x",
            "momentum_y",
            "momentum_z",
            "q_norm_err",
            "orth_err",
            "payload_x",
            "payload_y",
            "payload_z",
            "vehicle1_x",
            "vehicle1_y",
            "vehicle1_z",
        ] {
            write!(header, ",{}_{col}", tr.name)?;
        }
    }
    header.push('\n');
    let mut csv = Streamed::create(out.join("metrics.csv"), header)?;
    let mut events = skein_world::outputs::EventLog::create(&out.join("events.log"))?;
    let mut viz = rrd.map(|p| CableViz::new(p, &r.name)).transpose()?;
    let (f_lo, f_hi) = (0.1 * r.duration, 0.9 * r.duration);
    let x0 = sys.base_x(&s0);
    let progress_every = (n_steps / 10).max(1);
    let nv = scn.vehicle_ids().len();
    let sub = scn.substeps();
    let blank = CableStateMsg {
        version: WIRE_VERSION,
        tick: 0,
        t: 0.0,
        agent: 0,
        n_copies: tracks.len() as u8,
        copies: [CableSensed::default(); MAX_COPIES],
    };
    let mut states = vec![blank; nv];
    let mut cmds: Vec<Option<CableCmdMsg>> = vec![None; nv];
    let mut net_events: Vec<(u128, String)> = Vec::new();
    let (mut held, mut rejected, mut ticks) = (0u64, 0u64, 0u64);
    let wall0 = Instant::now();
    for k in 1..=n_steps {
        let t = k as f64 * h;
        if (k - 1) % sub == 0 {
            // Control tick: every vehicle's agent gets its own sensed view in each copy and
            // answers with a command per copy, held over the tick's physics substeps.
            let tick = (k - 1) / sub;
            let tk = (k - 1) as f64 * h;
            for (c, st) in states.iter_mut().enumerate() {
                st.tick = tick;
                st.t = tk;
                st.agent = c as u16;
                for (j, tr) in tracks.iter().enumerate() {
                    st.copies[j] = if tr.alive {
                        to_wire(&tr.world.sense(c))
                    } else {
                        CableSensed::default()
                    };
                }
            }
            agents.exchange(tick, &states, &mut cmds, &mut net_events);
            ticks += 1;
            for (wall, text) in net_events.drain(..) {
                events.write_at(tk, wall, &text);
                println!("  t = {tk:.2} s: {text}");
            }
            for (c, cmd) in cmds.iter().enumerate() {
                let Some(m) = cmd else {
                    // Lost or hung: the world holds its last command.
                    held += 1;
                    continue;
                };
                for (j, tr) in tracks.iter_mut().enumerate().filter(|(_, t)| t.alive) {
                    let ok = j < m.n_copies as usize && tr.world.command(c, from_wire(&m.acts[j]));
                    if !ok {
                        rejected += 1;
                        events.write(
                            tk,
                            &format!(
                                "command_rejected uav{} {} not_finite_or_missing",
                                c + 1,
                                tr.name
                            ),
                        );
                    }
                }
            }
        }
        for tr in tracks.iter_mut().filter(|t| t.alive) {
            let t0 = Instant::now();
            let step = tr.world.step().map(|it| {
                tr.iters_max = tr.iters_max.max(it);
                tr.iters_sum += it as u64;
            });
            tr.step_secs += t0.elapsed().as_secs_f64();
            tr.steps += 1;
            if let Err(e) = step {
                tr.alive = false;
                tr.failed_at = Some(t);
                tr.diverged_at.get_or_insert(t);
                events.write(t, &format!("integrator_failed {} {e}", tr.name));
                tracing::warn!("{} failed at t = {t:.3} s: {e}", tr.name);
            }
        }
        if k % every == 0 || k == n_steps {
            write!(csv, "{t:.4}")?;
            for tr in tracks.iter_mut() {
                if !tr.alive && tr.failed_at.is_some_and(|td| td < t) {
                    csv.push_str(",nan,nan,nan,nan,nan,nan,nan,nan,nan,nan,nan,nan");
                    continue;
                }
                let d = sys.diagnostics(tr.world.state(), tr.world.commands());
                let e = (d.energy - d0.energy) / e_scale;
                let dp = (d.momentum - d0.momentum).norm() / p_scale;
                tr.e_max = tr.e_max.max(e.abs());
                if t <= f_lo {
                    tr.e_first = tr.e_first.max(e.abs());
                }
                if t >= f_hi {
                    tr.e_last = tr.e_last.max(e.abs());
                }
                tr.p_max = tr.p_max.max(dp);
                tr.q_max = tr.q_max.max(d.q_norm_err);
                tr.orth_max = tr.orth_max.max(d.orth_err);
                tr.twist_max = tr.twist_max.max(d.twist_err);
                let xp = sys.base_x(tr.world.state());
                let xq = sys.end_position(tr.world.state(), 0);
                write!(
                    csv,
                    ",{e:.6e},{:.6e},{:.6e},{:.6e},{:.3e},{:.3e},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6}",
                    d.momentum.x - d0.momentum.x,
                    d.momentum.y - d0.momentum.y,
                    d.momentum.z - d0.momentum.z,
                    d.q_norm_err,
                    d.orth_err,
                    xp.x,
                    xp.y,
                    xp.z,
                    xq.x,
                    xq.y,
                    xq.z
                )?;
                let drift = (xp - x0).xy().norm();
                tr.drift_max = tr.drift_max.max(drift);
                let mut newly = Vec::new();
                if tr.t_q_exceeded.is_none() && d.q_norm_err > r.divergence.q_norm {
                    tr.t_q_exceeded = Some(t);
                    newly.push(format!(
                        "q_norm_err {:.3e} > {:.1e}",
                        d.q_norm_err, r.divergence.q_norm
                    ));
                }
                if tr.t_e_exceeded.is_none() && (e.is_nan() || e.abs() > r.divergence.energy_rel) {
                    tr.t_e_exceeded = Some(t);
                    newly.push(format!(
                        "energy_rel {e:.3e} > {:.1e}",
                        r.divergence.energy_rel
                    ));
                }
                if let Some(lim) = r.divergence.payload_horizontal {
                    if tr.t_drift_exceeded.is_none() && drift > lim {
                        tr.t_drift_exceeded = Some(t);
                        newly.push(format!("payload_horizontal {drift:.3e} m > {lim} m"));
                    }
                }
                for why in &newly {
                    events.write(t, &format!("diverged {} {why}", tr.name));
                    println!("  {} at t = {t:.2} s: {why}", tr.name);
                }
                if !newly.is_empty() {
                    tr.diverged_at.get_or_insert(t);
                }
                // Blown up: stop integrating this copy.
                if tr.alive && (!e.is_finite() || d.q_norm_err > 0.1) {
                    tr.alive = false;
                    tr.failed_at = Some(t);
                    events.write(t, &format!("blown_up {}", tr.name));
                }
            }
            csv.push('\n');
            if csv.tick() {
                events.flush();
            }
        }
        if k % frame_every == 0 {
            if let Some(v) = viz.as_mut() {
                for tr in tracks.iter().filter(|t| t.alive) {
                    v.log_system(tr.name, t, &sys, tr.world.state(), tr.world.commands())?;
                    let d = sys.diagnostics(tr.world.state(), tr.world.commands());
                    v.log_scalars(tr.name, t, (d.energy - d0.energy) / e_scale, d.q_norm_err)?;
                }
            }
        }
        if k % progress_every == 0 {
            let parts: Vec<String> = tracks
                .iter()
                .map(|tr| {
                    format!(
                        "{} dE {:.2e}{}",
                        tr.name,
                        tr.e_max,
                        if tr.alive { "" } else { " (diverged)" }
                    )
                })
                .collect();
            println!(
                "  t = {t:>7.1} s ({:>3.0}%, wall {:.0} s): {}",
                100.0 * k as f64 / n_steps as f64,
                wall0.elapsed().as_secs_f64(),
                parts.join(", ")
            );
        }
    }
    let loop_wall = wall0.elapsed().as_secs_f64();
    let mut res = RunResult::default();
    res.metrics.insert("control_ticks".into(), ticks as f64);
    res.metrics.insert("commands_held".into(), held as f64);
    res.metrics
        .insert("commands_rejected".into(), rejected as f64);
    res.metrics.insert(
        "run_realtime_factor".into(),
        (n_steps as f64 * h) / loop_wall.max(1e-12),
    );
    for tr in &tracks {
        let n = tr.name;
        let m = &mut res.metrics;
        m.insert(format!("{n}_energy_drift_rel"), tr.e_max);
        m.insert(format!("{n}_energy_err_first_tenth"), tr.e_first);
        m.insert(format!("{n}_energy_err_last_tenth"), tr.e_last);
        m.insert(
            format!("{n}_energy_growth"),
            if tr.e_first > 0.0 {
                tr.e_last / tr.e_first
            } else {
                f64::NAN
            },
        );
        m.insert(format!("{n}_momentum_drift_rel"), tr.p_max);
        m.insert(format!("{n}_q_norm_err_max"), tr.q_max);
        m.insert(format!("{n}_orth_err_max"), tr.orth_max);
        m.insert(format!("{n}_twist_err_max"), tr.twist_max);
        m.insert(
            format!("{n}_diverged"),
            if tr.diverged_at.is_some() { 1.0 } else { 0.0 },
        );
        m.insert(
            format!("{n}_divergence_time_s"),
            tr.diverged_at.unwrap_or(r.duration),
        );
        m.insert(
            format!("{n}_failed"),
            if tr.failed_at.is_some() { 1.0 } else { 0.0 },
        );
        for (key, v) in [
            ("time_q_norm_exceeded_s", tr.t_q_exceeded),
            ("time_energy_exceeded_s", tr.t_e_exceeded),
            ("time_payload_drift_exceeded_s", tr.t_drift_exceeded),
        ] {
            m.insert(format!("{n}_{key}"), v.unwrap_or(r.duration));
        }
        m.insert(format!("{n}_payload_horizontal_max_m"), tr.drift_max);
        m.insert(
            format!("{n}_us_per_step"),
            1e6 * tr.step_secs / tr.steps.max(1) as f64,
        );
        m.insert(
            format!("{n}_realtime_factor"),
            (tr.steps as f64 * h) / tr.step_secs.max(1e-12),
        );
        if tr.integ == CableIntegrator::Vi {
            m.insert("vi_newton_iters_max".into(), tr.iters_max as f64);
            m.insert(
                "vi_newton_iters_mean".into(),
                tr.iters_sum as f64 / tr.steps.max(1) as f64,
            );
            m.insert(
                "vi_exact_newton_steps".into(),
                tr.world.exact_newton_steps() as f64,
            );
        }
    }
    if let (Some(vi), Some(rk)) = (
        res.metrics.get("vi_energy_drift_rel").copied(),
        res.metrics.get("rk4_energy_drift_rel").copied(),
    ) {
        res.metrics
            .insert("rk4_over_vi_energy_drift".into(), rk / vi.max(1e-300));
    }
    if let (Some(vi), Some(rk)) = (
        res.metrics.get("vi_q_norm_err_max").copied(),
        res.metrics.get("rk4_q_norm_err_max").copied(),
    ) {
        res.metrics
            .insert("rk4_over_vi_q_norm_err".into(), rk / vi.max(1e-300));
    }
    if let (Some(vi), Some(rk)) = (
        res.metrics.get("vi_momentum_drift_rel").copied(),
        res.metrics.get("rk4_momentum_drift_rel").copied(),
    ) {
        res.metrics
            .insert("rk4_over_vi_momentum_drift".into(), rk / vi.max(1e-300));
    }
    res.info.insert("kind".into(), "dynamics".into());
    res.info.insert(
        "energy_scale".into(),
        format!("energy errors are |E(t) - E(0)| / (m_total g L_cable) = {e_scale:.4} J; E includes the potential -f.x of the constant vertical thrust"),
    );
    res.info.insert(
        "momentum_scale".into(),
        format!(
            "momentum drift is |p(t) - p(0)| / (m_total sqrt(g L_cable)) = {p_scale:.4} kg m/s"
        ),
    );
    res.info.insert(
        "divergence".into(),
        format!(
            "a copy counts as diverged (and keeps running) at the first time |q|-1 > {}, the energy error > {} or the payload's horizontal drift > {:?} m; it stops only on an integrator error or |q|-1 > 0.1",
            r.divergence.q_norm, r.divergence.energy_rel, r.divergence.payload_horizontal
        ),
    );
    res.info.insert(
        "execution".into(),
        format!(
            "{}: each vehicle's agent (open loop: vertical thrust = its share of the total weight) gets its sensed view every control_dt = {} s and answers with one command per integrator copy; the world holds it over {sub} physics substeps",
            agents.label(),
            r.control_dt
        ),
    );
    csv.finish()?;
    events.flush();
    if let Some(e) = events.error() {
        anyhow::bail!("outputs incomplete: {e}");
    }
    if let Some(v) = viz {
        v.finish();
    }
    Ok(res)
}
