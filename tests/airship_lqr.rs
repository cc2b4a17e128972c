//! The gain-scheduled LQR autopilot (dissertation §3.2.1): the shipped patrol and survey pass,
//! distributed equals in-process, the yaw-rate slew mitigates the sharp roll after waypoint
//! switches, bad autopilot input is caught, and the NDI-against-LQR table over five
//! conditions (calm, steady wind, Dryden turbulence, model mismatch, both), which this test
//! prints and whose claims it checks.

mod common;

use common::{metric, read_summary, run_inproc, scenario_variant, TempDir};

const PATROL: &str = "scenarios/airship/lqr-patrol.toml";
const SURVEY: &str = "scenarios/airship/lqr-survey.toml";

const CALM_WIND: &str = "velocity = [0.0, 0.0, 0.0]";
const WIND: &str = "velocity = [-4.0, 0.0, 0.0]";
const TURB: &str = "velocity = [0.0, 0.0, 0.0]\n\n[wind.turbulence]\nmodel = \"dryden\"\nintensity = \"moderate\"\naltitude = 100.0\nairspeed = 10.0";
/// The controller's model off the truth: +15 % added mass, +10 % buoyancy volume, −20 % fin
/// lift slope. Its trims need a narrower grid: at 6 m/s, or 8 m/s in a turn or a climb, the
/// airship it believes 4.3 kg light does not trim.
const MISMATCH: &str = "[airship.flight_model]\nadded_mass_scale = 1.15\nvolume = 38.5\nfin_lift_scale = 0.8\n\n[airship.lqr]\nairspeeds = [8.0, 10.0, 12.0, 15.0]\nyaw_rates_deg = [-6.0, -3.0, 0.0, 3.0, 6.0]\nclimb_rates = [-1.5, -0.75, 0.0, 0.75, 1.5]";

#[test]
fn lqr_patrol_and_survey_pass() {
    let dir = TempDir::new("lqr-missions");
    for (scn, steps) in [(PATROL, 6.0), (SURVEY, 4.0)] {
        let out = dir.join(scn.rsplit('/').next().unwrap());
        let o = run_inproc(&common::root().join(scn), &out, None);
        assert_eq!(o.code, Some(0), "{scn}: {}", o.describe());
        let s = read_summary(&out);
        assert_eq!(metric(&s, "autopilot_steps_completed"), steps, "{scn}");
        assert!(metric(&s, "max_waypoint_miss_m") < 30.0, "{scn}");
        assert!(metric(&s, "max_step_airspeed_error_mps") < 0.1, "{scn}");
    }
}

#[test]
fn lqr_distributed_equals_inprocess() {
    let dir = TempDir::new("lqr-dist");
    // 60 s: the acceleration, the trim schedule sweeping 6 -> 10 m/s, and the climb's start.
    let scn = scenario_variant(
        &dir,
        PATROL,
        "patrol60.toml",
        &[
            ("duration = 620.0", "duration = 60.0"),
            // Not reached in 60 s: without data these fail.
            ("steps_completed = ", "# steps_completed = "),
            ("altitude_reached = ", "# altitude_reached = "),
            ("waypoints_passed = ", "# waypoints_passed = "),
            ("airspeed_reached = ", "# airspeed_reached = "),
        ],
    );
    common::distributed_equals_inproc(&scn.display().to_string(), "lqr60");
}

#[test]
fn yaw_slew_limit_softens_the_roll_after_waypoint_switches() {
    let dir = TempDir::new("lqr-slew");
    let off = scenario_variant(
        &dir,
        SURVEY,
        "survey-off.toml",
        &[("yaw_accel_max_deg = 1.0", "yaw_accel_max_deg = 0.0")],
    );
    let run = |p: &std::path::Path, tag: &str| {
        let out = dir.join(tag);
        let o = run_inproc(p, &out, None);
        assert_eq!(o.code, Some(0), "{tag}: {}", o.describe());
        read_summary(&out)
    };
    let a = run(&off, "off");
    let b = run(&common::root().join(SURVEY), "on");
    let (pa, pb) = (
        metric(&a, "max_roll_rate_dps"),
        metric(&b, "max_roll_rate_dps"),
    );
    eprintln!(
        "survey peak roll rate: {pa:.2} deg/s unmitigated, {pb:.2} deg/s with the slew limit"
    );
    assert!(
        pb < 0.5 * pa,
        "the slew limit must at least halve the peak roll rate: {pa} -> {pb}"
    );
}

#[test]
fn lqr_needs_the_autopilot_and_unknown_modes_are_errors() {
    let dir = TempDir::new("lqr-bad");
    let p = scenario_variant(
        &dir,
        "scenarios/airship/ndi-mission-calm.toml",
        "ndi-as-lqr.toml",
        &[("law = \"ndi\"", "law = \"lqr\"")],
    );
    common::assert_check_fails(&p, "control.law");
    let p = scenario_variant(
        &dir,
        PATROL,
        "bad-mode.toml",
        &[("mode = \"loiter\"", "mode = \"orbit\"")],
    );
    let o = run_inproc(&p, &dir.join("bad-mode"), Some("1"));
    assert_ne!(o.code, Some(0));
    assert!(o.stderr.contains("orbit"), "{}", o.stderr);
    // A start the airship cannot trim at is the file's error.
    let p = scenario_variant(
        &dir,
        PATROL,
        "fast.toml",
        &[("initial_airspeed = 6.0", "initial_airspeed = 40.0")],
    );
    let o = run_inproc(&p, &dir.join("fast"), Some("1"));
    assert_ne!(o.code, Some(0));
    assert!(
        o.stderr.contains("airship.autopilot.initial_airspeed"),
        "{}",
        o.stderr
    );
    // A grid the agent's own model cannot trim: distributed, the launcher reports the agent's
    // error at once instead of waiting out the world's startup timeout.
    let p = scenario_variant(
        &dir,
        PATROL,
        "bad-grid.toml",
        &[(
            "r_lat = [1.0, 1.0, 1.0, 1.0]",
            "r_lat = [1.0, 1.0, 1.0, 1.0]\nclimb_rates = [-3.0, 0.0, 3.0]",
        )],
    );
    let (ps, out) = (
        p.display().to_string(),
        dir.join("bad-grid").display().to_string(),
    );
    let t0 = std::time::Instant::now();
    let o = common::run(
        &["run", &ps, "--no-plots", "--no-recording", "--out", &out],
        std::time::Duration::from_secs(50),
    );
    assert_ne!(o.code, Some(0), "{}", o.describe());
    assert!(
        o.stderr.contains("airship1 exited during startup") && o.stderr.contains("do not trim"),
        "{}",
        o.stderr
    );
    assert!(t0.elapsed().as_secs_f64() < 20.0, "{:?}", t0.elapsed());
    // A mission cut short: its unflown steps have no data, so their criteria fail.
    let out = dir.join("short");
    let o = run_inproc(&common::root().join(PATROL), &out, Some("30"));
    assert_eq!(o.code, Some(1), "{}", o.describe());
    let s = read_summary(&out);
    assert!(metric(&s, "max_step_altitude_error_m").is_nan());
    assert!(metric(&s, "max_waypoint_miss_m").is_nan());
}

/// One row of the table.
struct Row {
    law: &'static str,
    cond: &'static str,
    steps: f64,
    xtrack: f64,
    alt_rms: f64,
    effort: f64,
    sat: f64,
    settle: f64,
    reversals: f64,
}

#[test]
fn ndi_against_lqr_in_five_conditions() {
    let dir = TempDir::new("ndi-vs-lqr");
    // The NDI flies the same autopilot mission with the inner-loop gains of ndi-mission-calm.
    let ndi_gains = {
        let src =
            std::fs::read_to_string(common::root().join("scenarios/airship/ndi-mission-calm.toml"))
                .unwrap();
        let start = src.find("[airship.control]").unwrap();
        let end = src[start..].find("\n\n").map_or(src.len(), |e| start + e);
        src[start..end].to_string()
    };
    let mut rows = Vec::new();
    for law in ["ndi", "ndi + integral", "lqr", "lqr + LQI"] {
        for cond in [
            "calm",
            "wind 4 m/s",
            "Dryden moderate",
            "mismatch",
            "turbulence + mismatch",
        ] {
            // The fixes tried for the mismatch: integral states in the LQR design, an
            // integral of the NDI's tracking error.
            if law.contains('+') && !cond.contains("mismatch") {
                continue;
            }
            let mut edits: Vec<(&str, String)> = Vec::new();
            if law == "lqr + LQI" {
                edits.push((
                    "r_lat = [1.0, 1.0, 1.0, 1.0]",
                    "r_lat = [1.0, 1.0, 1.0, 1.0]\nk_i = 0.01".into(),
                ));
            }
            if law.starts_with("ndi") {
                edits.push(("law = \"lqr\"", "law = \"ndi\"".into()));
                edits.push((
                    "[airship.autopilot]",
                    format!("{ndi_gains}\n\n[airship.autopilot]"),
                ));
            }
            if law == "ndi + integral" {
                edits.push((
                    "omega_zeta = [0.4, 0.8, 2.0, 2.0, 1.5]",
                    "omega_zeta = [0.4, 0.8, 2.0, 2.0, 1.5]\nk_i_zeta = [0.1, 0.2, 0.5, 0.5, 0.3]"
                        .into(),
                ));
            }
            match cond {
                "wind 4 m/s" => edits.push((CALM_WIND, WIND.into())),
                "Dryden moderate" => edits.push((CALM_WIND, TURB.into())),
                "mismatch" => edits.push(("[airship.lqr]", MISMATCH.into())),
                "turbulence + mismatch" => {
                    edits.push((CALM_WIND, TURB.into()));
                    edits.push(("[airship.lqr]", MISMATCH.into()));
                }
                _ => {}
            }
            let scn_edits: Vec<(&str, &str)> =
                edits.iter().map(|(a, b)| (*a, b.as_str())).collect();
            let name = format!(
                "{}-{}.toml",
                law.replace([' ', '+'], "_"),
                cond.replace([' ', '+', '/'], "_")
            );
            let p = scenario_variant(&dir, PATROL, &name, &scn_edits);
            let out = dir.join(name.replace(".toml", ""));
            let o = run_inproc(&p, &out, None);
            assert!(
                matches!(o.code, Some(0) | Some(1)),
                "{name}: {}",
                o.describe()
            );
            let s = read_summary(&out);
            rows.push(Row {
                law,
                cond,
                steps: metric(&s, "autopilot_steps_completed"),
                xtrack: metric(&s, "mission_xtrack_rms_m"),
                alt_rms: metric(&s, "mission_altitude_rms_m"),
                effort: metric(&s, "control_effort"),
                sat: metric(&s, "saturation_time_s"),
                settle: metric(&s, "max_settle_s"),
                reversals: metric(&s, "max_actuator_reversals_per_min"),
            });
        }
    }
    eprintln!("\n| inner loop | condition | steps done / 6 | cross-track RMS m | altitude RMS m | effort | saturated s | worst settle s | reversals /min |");
    eprintln!("|---|---|---|---|---|---|---|---|---|");
    for r in &rows {
        eprintln!(
            "| {} | {} | {:.0} | {:.1} | {:.2} | {:.0} | {:.1} | {:.1} | {:.1} |",
            r.law, r.cond, r.steps, r.xtrack, r.alt_rms, r.effort, r.sat, r.settle, r.reversals
        );
    }
    let get = |law: &str, cond: &str| {
        rows.iter()
            .find(|r| r.law == law && r.cond == cond)
            .unwrap()
    };
    // Claims the table makes (each can fail):
    // both fly the whole calm and windy mission;
    for law in ["ndi", "lqr"] {
        for cond in ["calm", "wind 4 m/s"] {
            assert_eq!(get(law, cond).steps, 6.0, "{law} {cond}");
        }
    }
    // the LQR uses less effort than the NDI in calm air, and its actuators do not cycle;
    assert!(get("lqr", "calm").effort < get("ndi", "calm").effort);
    assert!(get("lqr", "calm").reversals < 6.0);
    // the LQR finishes the mission in moderate turbulence;
    assert_eq!(get("lqr", "Dryden moderate").steps, 6.0);
    // the mismatch defeats both as designed (the model believes the airship 4.3 kg light)...
    assert!(get("ndi", "mismatch").steps < 6.0);
    assert!(get("lqr", "mismatch").steps < 6.0);
    // ...and the LQR with integral states flies it to the end, holding its altitude.
    let fix = get("lqr + LQI", "mismatch");
    assert_eq!(fix.steps, 6.0);
    assert!(fix.alt_rms < 1.0, "LQI altitude RMS {}", fix.alt_rms);
    // The NDI's integral gets further than the printed NDI and saturates less.
    let ndi_fix = get("ndi + integral", "mismatch");
    assert!(ndi_fix.steps > get("ndi", "mismatch").steps);
    assert!(ndi_fix.sat < get("ndi", "mismatch").sat);
}
