//! `skein run` on an analysis file (`[analysis]`): studies with no vehicles and no clock,
//! run in this process with a run's outputs (`metrics.csv`, `events.log`, `summary.toml` with
//! metrics and `[criteria]`, `recording.rrd`, `plots/`).
//!
//! The catenary (dissertation §2.1.1.1, Fig. 2.6): for each case and N the N-link static
//! equilibrium (each link along the tension at its centre) is compared with eq. 2.6–2.7 at
//! equal arc length, and the end tensions with T = w0 a cosh((x − x0)/a).

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{Context, Result};
use skein_core::math::GRAVITY;
use skein_core::scenario_analysis::Analysis;
use skein_core::summary::{criterion_reasons, Op, Summary};
use skein_world::dynamics::cable;
use skein_world::dynamics::catenary::Catenary;
use skein_world::outputs::EventLog;
use skein_world::viz_cable::StaticRecording;

use crate::launcher::RunArgs;

pub fn run(an: &Analysis, a: &RunArgs) -> Result<u8> {
    let name = &an.raw.name;
    let out = a.out.clone().unwrap_or_else(|| {
        PathBuf::from("runs").join(format!("{name}-{}", crate::launcher::now_stamp()))
    });
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    println!(
        "skein run {name} (analysis: catenary, in this process) -> {}",
        out.display()
    );
    let t0 = std::time::Instant::now();
    let rec = (!a.no_recording && an.raw.recording.rerun)
        .then(|| StaticRecording::create(&out.join("recording.rrd"), name))
        .transpose()?;
    let mut events = EventLog::create(&out.join("events.log"))?;
    let mut metrics: Vec<(String, f64)> = Vec::new();
    let csv = catenary(an, rec.as_ref(), &mut metrics, &mut events)?;
    std::fs::write(out.join("metrics.csv"), csv)
        .with_context(|| format!("writing {}", out.join("metrics.csv").display()))?;
    events.flush();
    if let Some(e) = events.error() {
        anyhow::bail!("outputs incomplete: {e}");
    }
    if let Some(r) = rec {
        r.finish()?;
    }
    metrics.push(("wall_time_s".into(), t0.elapsed().as_secs_f64()));
    // The criteria, in the generic form: a metric that was not produced fails.
    let mut sum = Summary::new(metrics);
    sum.scenario = Some(name.clone());
    sum.analysis = Some("catenary".into());
    let reasons = std::fs::read_to_string(&an.path)
        .map(|src| criterion_reasons(&src, &["criteria"]))
        .unwrap_or_default();
    sum.judge(&an.raw.criteria.rules, &reasons);
    println!("criteria:");
    for c in &sum.criteria {
        println!(
            "  [{}] {:<24} {:<30} {:.4e} {} {:.4e}",
            if c.pass { "PASS" } else { "FAIL" },
            c.name,
            c.metric,
            c.value,
            c.op.map_or("?", Op::symbol),
            c.limit
        );
    }
    let pass = sum.pass();
    sum.write(&out.join("summary.toml"))?;
    if !a.no_plots {
        match crate::plot_cable::catenary(&out) {
            Ok(n) => println!("wrote {n} plots to {}", out.join("plots").display()),
            Err(e) => eprintln!("plots: {e:#}"),
        }
    }
    println!("result: {}", if pass { "PASS" } else { "FAIL" });
    Ok(if pass { 0 } else { 1 })
}

/// Every case and N: the CSV rows (one per joint) and the metrics.
fn catenary(
    an: &Analysis,
    rec: Option<&StaticRecording>,
    metrics: &mut Vec<(String, f64)>,
    events: &mut EventLog,
) -> Result<String> {
    let g = an.raw.analysis.gravity.unwrap_or(GRAVITY);
    let mut csv = String::from(
        "case,links,joint,arc_s,x,y,z,cat_x,cat_y,cat_z,tension_nlink,tension_catenary\n",
    );
    let mut shape_ratio_min = f64::INFINITY;
    let mut tension_ratio_min = f64::INFINITY;
    let (mut last_shape, mut last_tension, mut eq_res) = (0.0f64, 0.0f64, 0.0f64);
    for (ci, case) in an.raw.analysis.catenary.iter().enumerate() {
        let (a, b) = (case.start.into(), case.end.into());
        let w0 = case.mass * g / case.length;
        let cat = Catenary::between(a, b, case.length, w0)
            .map_err(|e| an.error(&format!("analysis.catenary[{ci}]"), e.to_string()))?;
        let (t1, t2) = cat.end_tensions();
        metrics.push((format!("case{ci}_catenary_a"), cat.a));
        metrics.push((format!("case{ci}_catenary_t_start"), t1));
        metrics.push((format!("case{ci}_catenary_t_end"), t2));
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
            metrics.push((format!("case{ci}_n{n}_shape_err_m"), shape));
            metrics.push((format!("case{ci}_n{n}_shape_err_rel"), shape / case.length));
            metrics.push((format!("case{ci}_n{n}_end_tension_err_rel"), tens));
            println!("  case {ci} N = {n:>3}: shape error {shape:.3e} m, end tension error {te1:.3e} / {te2:.3e} (start/end, relative)");
            if let Some((ps, pt)) = prev {
                shape_ratio_min = shape_ratio_min.min(ps / shape);
                tension_ratio_min = tension_ratio_min.min(pt / tens);
            }
            prev = Some((shape, tens));
            if k + 1 == case.links.len() {
                last_shape = last_shape.max(shape / case.length);
                last_tension = last_tension.max(tens);
            }
            if let Some(r) = rec {
                r.log_static_cable(ci, n, &sh.joints, &sh.link_tension, &cat)?;
            }
            events.write(
                0.0,
                &format!(
                    "catenary_case {ci} links {n} shape_err {shape:.3e} tension_err {tens:.3e}"
                ),
            );
        }
    }
    metrics.push(("shape_err_shrink_ratio_min".into(), shape_ratio_min));
    metrics.push(("tension_err_shrink_ratio_min".into(), tension_ratio_min));
    metrics.push(("shape_err_rel_at_max_n".into(), last_shape));
    metrics.push(("end_tension_err_rel_at_max_n".into(), last_tension));
    metrics.push(("nlink_equilibrium_residual".into(), eq_res));
    Ok(csv)
}
