//! `skein run` on an analysis file (`[analysis]`): studies with no vehicles and no clock,
//! run in this process with a run's outputs (`metrics.csv`, `events.log`, `summary.toml` with
//! metrics and `[criteria]`, `recording.rrd`, `plots/`).
//!
//! The catenary (dissertation §2.1.1.1, Fig. 2.6): for each case and N the N-link static
//! equilibrium (each link along the tension at its centre) is compared with eq. 2.6–2.7 at
//! equal arc length, and the end tensions with T = w0 a cosh((x − x0)/a). The study itself is
//! `skein_models::dynamics::catenary_study`; this module reads the file, writes the outputs
//! and judges the criteria.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{Context, Result};
use skein_core::math::GRAVITY;
use skein_core::scenario_analysis::Analysis;
use skein_core::summary::{criterion_reasons, Op, Summary};
use skein_world::dynamics::catenary_study::{Convergence, StudyCase};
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

/// Every case and N (the study in `skein_world::dynamics::catenary_study`): the CSV rows (one
/// per joint), the metrics, the events and the recording.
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
    let mut conv = Convergence::default();
    for (ci, case) in an.raw.analysis.catenary.iter().enumerate() {
        let study = StudyCase {
            start: case.start.into(),
            end: case.end.into(),
            length: case.length,
            mass: case.mass,
            gravity: g,
        };
        let cat = study
            .catenary()
            .map_err(|e| an.error(&format!("analysis.catenary[{ci}]"), e.to_string()))?;
        let (t1, t2) = cat.end_tensions();
        metrics.push((format!("case{ci}_catenary_a"), cat.a));
        metrics.push((format!("case{ci}_catenary_t_start"), t1));
        metrics.push((format!("case{ci}_catenary_t_end"), t2));
        conv.start_case();
        for (k, &n) in case.links.iter().enumerate() {
            let c = study
                .compare(&cat, n)
                .with_context(|| format!("case {ci}, N = {n}"))?;
            for (j, p) in c.joints.iter().enumerate() {
                writeln!(
                    csv,
                    "{ci},{n},{j},{:.6},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9}",
                    p.arc,
                    p.nlink.x,
                    p.nlink.y,
                    p.nlink.z,
                    p.catenary.x,
                    p.catenary.y,
                    p.catenary.z,
                    p.tension_nlink,
                    p.tension_catenary
                )?;
            }
            let (shape, tens) = (c.shape_err, c.tension_err());
            let (te1, te2) = (c.tension_err_start, c.tension_err_end);
            metrics.push((format!("case{ci}_n{n}_shape_err_m"), shape));
            metrics.push((format!("case{ci}_n{n}_shape_err_rel"), shape / case.length));
            metrics.push((format!("case{ci}_n{n}_end_tension_err_rel"), tens));
            println!("  case {ci} N = {n:>3}: shape error {shape:.3e} m, end tension error {te1:.3e} / {te2:.3e} (start/end, relative)");
            conv.add(&c, case.length, k + 1 == case.links.len());
            if let Some(r) = rec {
                r.log_static_cable(ci, n, &c.shape.joints, &c.shape.link_tension, &cat)?;
            }
            events.write(
                0.0,
                &format!(
                    "catenary_case {ci} links {n} shape_err {shape:.3e} tension_err {tens:.3e}"
                ),
            );
        }
    }
    metrics.push(("shape_err_shrink_ratio_min".into(), conv.shape_ratio_min));
    metrics.push((
        "tension_err_shrink_ratio_min".into(),
        conv.tension_ratio_min,
    ));
    metrics.push(("shape_err_rel_at_max_n".into(), conv.shape_err_rel_at_max_n));
    metrics.push((
        "end_tension_err_rel_at_max_n".into(),
        conv.tension_err_at_max_n,
    ));
    metrics.push((
        "nlink_equilibrium_residual".into(),
        conv.equilibrium_residual,
    ));
    Ok(csv)
}
