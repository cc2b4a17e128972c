//! Search and rescue (scenario 12): the airship carries, air-drops and relays the leader to 8
//! F450s that fly a formation over terrain. In-process for the mission and the mass-schedule
//! comparison; distributed for the faults (the launcher carries them out on real processes).

mod common;

use std::time::Duration;

use common::{heavy_lock, metric, read_summary, TempDir};

const SAR: &str = "scenarios/mission/search-and-rescue.toml";

fn events(dir: &std::path::Path) -> String {
    std::fs::read_to_string(dir.join("events.log")).expect("events.log")
}

/// The mission passes; every F450 is released by the airship's request and recovers; the
/// graph in force is logged; and scheduling the airship's model on the attached mass is what
/// keeps it steady through the releases: flying the loaded model after them, the airship
/// oscillates more and tilts further.
#[test]
fn search_and_rescue_passes_and_the_mass_schedule_steadies_the_airship() {
    let _g = heavy_lock();
    let d = TempDir::new("sar");
    let o = common::run_inproc(&common::root().join(SAR), d.path(), None);
    assert_eq!(o.code, Some(0), "{}", o.describe());
    let s = read_summary(d.path());
    let ev = events(d.path());
    for k in 1..=8 {
        assert!(
            ev.contains(&format!("released uav{k} from ship")),
            "uav{k}:\n{ev}"
        );
        assert!(metric(&s, &format!("release_uav{k}_recovery_s")) > 0.0);
    }
    // Live connectivity: λ_min(L+G) of the graph in force never 0 once all were flying.
    assert!(
        metric(&s, "lambda_min_lg_min") > 0.1,
        "{}",
        metric(&s, "lambda_min_lg_min")
    );
    assert!(!ev.contains("leader_path_lost"), "{ev}");
    let m = common::Metrics::read(d.path());
    assert!(m.column("lambda2").iter().skip(1).all(|v| v.is_finite()));
    assert!(
        m.column("uav1.agl").iter().all(|v| *v > 0.0),
        "clearance logged"
    );
    let sched = metric(&s, "host_rate_rms_max_deg_s");
    let tilt = metric(&s, "host_attitude_excursion_max_deg");

    let p = common::scenario_variant(
        &d,
        SAR,
        "unscheduled.toml",
        &[("k_d = 1.0\n", "k_d = 1.0\nmass_schedule = false\n")],
    );
    let u = TempDir::new("sar-unscheduled");
    let ou = common::run_inproc(&p, u.path(), None);
    assert!(matches!(ou.code, Some(0 | 1)), "{}", ou.describe());
    let su = read_summary(u.path());
    let unsched = metric(&su, "host_rate_rms_max_deg_s");
    let tilt_u = metric(&su, "host_attitude_excursion_max_deg");
    assert!(
        unsched > 1.5 * sched && tilt_u > 2.0 * tilt,
        "scheduled {sched:.2}°/s {tilt:.1}°, unscheduled {unsched:.2}°/s {tilt_u:.1}°"
    );
}

/// The airship's agent killed over the site: every F450 loses its only path to the leader
/// (logged), keeps formation on the relayed estimate, and the recording is readable.
#[test]
fn airship_lost_followers_keep_formation_on_the_last_estimate() {
    let _g = heavy_lock();
    let d = TempDir::new("sar-ship-lost");
    let o = common::run(
        &[
            "run",
            "scenarios/mission/search-and-rescue-airship-lost.toml",
            "--no-plots",
            "--out",
            &d.path().display().to_string(),
        ],
        Duration::from_secs(600),
    );
    assert_eq!(o.code, Some(0), "{}", o.describe());
    let ev = events(d.path());
    assert!(ev.contains("agent_lost ship"), "{ev}");
    for k in 1..=8 {
        assert!(
            ev.contains(&format!("leader_path_lost uav{k}")),
            "uav{k}:\n{ev}"
        );
    }
    let s = read_summary(d.path());
    assert!(metric(&s, "final_formation_error") < 0.3);
    let (_, chunks, _) = common::rrd_stats(&d.join("recording.rrd"));
    assert!(chunks > 0, "recording.rrd: num_chunks = {chunks}");
}

/// Two F450s killed in the ring phase and one restarted: the rest re-form, the restarted one
/// takes off again and rejoins, and the run passes its adjusted criteria.
#[test]
fn two_f450s_killed_one_restarted_the_rest_reform() {
    let _g = heavy_lock();
    let d = TempDir::new("sar-fault");
    let o = common::run(
        &[
            "run",
            "scenarios/mission/search-and-rescue-fault.toml",
            "--no-plots",
            "--no-recording",
            "--out",
            &d.path().display().to_string(),
        ],
        Duration::from_secs(600),
    );
    assert_eq!(o.code, Some(0), "{}", o.describe());
    let ev = events(d.path());
    assert!(
        ev.contains("agent_lost uav3") && ev.contains("agent_lost uav6"),
        "{ev}"
    );
    let joined = ev
        .lines()
        .filter(|l| l.contains("agent_joined uav3"))
        .count();
    assert_eq!(
        joined, 2,
        "uav3 joined at the start and after its restart:\n{ev}"
    );
    let s = read_summary(d.path());
    assert_eq!(metric(&s, "agents_alive"), 8.0);
}
