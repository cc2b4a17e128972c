//! `skein bench --cable`: µs per 1 ms physics step of the Lie-group VI and of RK4 for the
//! Table 4.1 rigid-payload system (4 vehicles, 5 links) and the single vehicle with 1, 10, 20
//! and 40 links, the VI/RK4 ratios and the real-time factor on one core (SPEC §8). Each case
//! steps its own open-loop trajectory; the best of three timed batches is reported.

use std::fmt::Write as _;
use std::time::Instant;

use anyhow::Result;
use nalgebra::DVector;
use skein_core::math::GRAVITY;
use skein_world::dynamics::chain::CableSystem;
use skein_world::dynamics::{coop_rigid, slung};
use skein_world::integrators::lie_vi::{
    rk4_cable_step, vi_step, Rk4Workspace, ViSettings, ViWorkspace,
};

/// Step used for a case: 1 ms, except 0.1 ms for 20 and 0.05 ms for 40 links on the single vehicle, where
/// the lumped-mass chain's zig-zag mode (link centres still, joints alternating; its only
/// inertia is the end masses) is too stiff for either integrator at 1 ms.
pub fn step_for(links: usize) -> f64 {
    match links {
        0..=19 => 1e-3,
        20..=39 => 1e-4,
        _ => 5e-5,
    }
}

fn time_case(sys: &CableSystem, s0: &DVector<f64>, steps: usize, h: f64) -> Result<(f64, f64)> {
    let u = slung::hover_inputs(sys);
    let set = ViSettings::default();
    let mut s = s0.clone();
    let mut vw = ViWorkspace::new(sys);
    let mut best_vi = f64::INFINITY;
    for _ in 0..3 {
        let t0 = Instant::now();
        for _ in 0..steps {
            vi_step(sys, &mut s, &u, &u, h, &set, &mut vw)?;
        }
        best_vi = best_vi.min(t0.elapsed().as_secs_f64() / steps as f64);
    }
    let mut s = s0.clone();
    let mut rw = Rk4Workspace::new(sys);
    let mut best_rk = f64::INFINITY;
    for _ in 0..3 {
        let t0 = Instant::now();
        for _ in 0..steps {
            rk4_cable_step(sys, &mut s, &u, h, &mut rw)?;
        }
        best_rk = best_rk.min(t0.elapsed().as_secs_f64() / steps as f64);
    }
    Ok((best_vi * 1e6, best_rk * 1e6))
}

pub fn run(steps: usize) -> Result<u8> {
    let mut cases: Vec<(String, CableSystem, DVector<f64>, f64)> = Vec::new();
    let (sys, s) = coop_rigid::table_4_1(GRAVITY);
    cases.push((
        "4 vehicles x 5 links, rigid plate (Table 4.1)".into(),
        sys,
        s,
        1e-3,
    ));
    for n in [1, 10, 20, 40] {
        let (sys, s) = slung::dissertation_single(n, GRAVITY);
        cases.push((format!("single vehicle, {n} links"), sys, s, step_for(n)));
    }
    let mut report = String::new();
    writeln!(report, "cable physics, one core, best of 3 x {steps} steps")?;
    writeln!(
        report,
        "{:<46} {:>5} {:>7} {:>10} {:>10} {:>9} {:>9} {:>9}",
        "system", "dim", "h [ms]", "VI us", "RK4 us", "RK4/VI", "VI xRT", "RK4 xRT"
    )?;
    let mut rigid_vi_rt = 0.0;
    for (name, sys, s, h) in &cases {
        let (vi, rk) = time_case(sys, s, steps, *h)?;
        let (rt_vi, rt_rk) = (1e6 * h / vi, 1e6 * h / rk);
        if rigid_vi_rt == 0.0 {
            rigid_vi_rt = rt_vi;
        }
        writeln!(
            report,
            "{name:<46} {:>5} {:>7} {vi:>10.2} {rk:>10.2} {:>9.2} {rt_vi:>9.1} {rt_rk:>9.1}",
            sys.dim(),
            h * 1e3,
            rk / vi
        )?;
    }
    writeln!(
        report,
        "target: 4-vehicle rigid-payload VI at h = 1 ms >= 20x real time: {:.1}x ({})",
        rigid_vi_rt,
        if rigid_vi_rt >= 20.0 {
            "met"
        } else {
            "NOT met"
        }
    )?;
    print!("{report}");
    Ok(if rigid_vi_rt >= 20.0 { 0 } else { 1 })
}
