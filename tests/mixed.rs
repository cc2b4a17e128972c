//! One world, mixed kinds (issue 10): the airship holds station while four F450s fly a
//! consensus formation that follows it as a graph node. Distributed (7 processes over zenoh)
//! equals in-process bit for bit, the run passes its criteria, and a malformed `[nodes]`
//! section is refused naming the file, line and field.

mod common;

use common::{heavy_lock, read_summary, TempDir};

const SCN: &str = "scenarios/demo/airship-formation.toml";

#[test]
fn airship_and_multirotors_fly_in_one_world() {
    let _g = heavy_lock();
    let (a, _b, ma) = common::distributed_equals_inproc(SCN, "mixed");
    // Both kinds wrote their columns: the airship's mission columns and the F450s' rotors.
    let hdr = ma.lines().next().unwrap();
    assert!(
        hdr.contains("ship.mode") && hdr.contains("uav4.rpm_mean"),
        "{hdr}"
    );
    let s = read_summary(a.path());
    let c = s["criteria"].as_table().unwrap();
    for k in [
        "station_keeping",
        "final_formation_error",
        "no_collision",
        "all_airborne",
    ] {
        assert_eq!(c[k]["pass"].as_bool(), Some(true), "{k}: {}", c[k]);
    }
    // The formation is judged on the F450s only: the airship's nose is 5 m from its CG.
    let f = s["metrics"]["final_formation_error"].as_float().unwrap();
    assert!(f < 0.2, "final formation error {f}");
}

#[test]
fn bad_nodes_sections_are_located() {
    let d = TempDir::new("mixed-bad");
    for (from, to, field) in [
        (
            "[nodes.ship]\nkind = \"airship\"",
            "[nodes.boat]\nkind = \"airship\"",
            "nodes.boat",
        ),
        (
            "[nodes.ship]\nkind = \"airship\"",
            "[nodes.ship]\nkind = \"airship\"\n[nodes.uav1]\nkind = \"airship\"",
            "nodes",
        ),
        (
            "[nodes.ship]\nkind = \"airship\"",
            "[nodes.ship]\nkind = \"blimp\"",
            ":26: field `kind`", // a wrong type is serde's error: the line and the key
        ),
        ("hold = true ", "hold = false ", "airship.mission.waypoints"),
    ] {
        let p = common::scenario_variant(&d, SCN, "bad.toml", &[(from, to)]);
        common::assert_check_fails(&p, field);
    }
}

/// Docking: the airship releases its two docked F450s at 20 s and 30 s (its flight software
/// asks; the world carries it out at the tick boundary); each recovers to a hover, and the run
/// passes its recovery, drop and host-attitude criteria, distributed equal to in-process.
#[test]
fn airdrop2_releases_and_both_recover() {
    let _g = heavy_lock();
    let (a, _b, _) = common::distributed_equals_inproc("scenarios/demo/airdrop2.toml", "drop");
    let ev = std::fs::read_to_string(a.join("events.log")).unwrap();
    for (g, t) in [("uav1", "t=20.000"), ("uav2", "t=30.000")] {
        assert!(
            ev.lines()
                .any(|l| l.starts_with(t) && l.contains(&format!("released {g} from ship"))),
            "{g} released at {t}:\n{ev}"
        );
    }
    let s = read_summary(a.path());
    let m = s["metrics"].as_table().unwrap();
    for g in ["uav1", "uav2"] {
        let r = m[&format!("release_{g}_recovery_s")].as_float().unwrap();
        let dz = m[&format!("release_{g}_altitude_loss_m")]
            .as_float()
            .unwrap();
        println!("{g}: recovered in {r:.2} s, lost {dz:.3} m");
        assert!(r.is_finite() && r > 0.0, "{g} recovery {r}");
        // It did fall before its rotors caught it.
        assert!(dz > 0.01, "{g} altitude loss {dz}");
    }
}

/// The mixed demo: three kinds of agent (airship, free F450s, an F450 carrying a payload on a
/// 10-link cable integrated by the VI) in one world; distributed equals in-process and every
/// criterion passes.
#[test]
fn mixed_three_kinds_pass() {
    let _g = heavy_lock();
    let (a, _b, _) = common::distributed_equals_inproc("scenarios/demo/mixed.toml", "mixed3");
    let procs = std::fs::read_to_string(a.join("processes.toml")).unwrap();
    for k in [
        "# ship: airship\n",
        "# uav1: multirotor\n",
        "# load: multirotor, carrying a payload on a cable\n",
    ] {
        assert!(procs.contains(k), "processes.toml lists {k:?}:\n{procs}");
    }
    let s = read_summary(a.path());
    let m = s["metrics"].as_table().unwrap();
    let swing = m["load_payload_swing_max_deg"].as_float().unwrap();
    assert!(swing > 0.0 && swing < 3.0, "payload swing {swing}°");
}

/// The cable team's vehicle is an ordinary agent: a scheduled kill is detected, a scheduled
/// restart rejoins, and it recovers its slot with its payload (distributed, with the leader
/// and a recording the real rerun CLI reads). Lockstep: the restarted process joined
/// 50–60 ms of sim time after its restart (loaded machine, two busy loops beside it), so
/// its start-up costs it little held command.
#[test]
fn cable_vehicle_killed_and_restarted() {
    let _g = heavy_lock();
    let d = TempDir::new("mixed-fault");
    let p = common::scenario_variant(
        &d,
        "scenarios/demo/mixed.toml",
        "fault.toml",
        &[
            ("on_agent_loss = \"motors_off\"", "on_agent_loss = \"hold_last\""),
            (
                "[airship.mission]",
                "[[faults]]\nat = 40.0\nkill = \"load\"\n\n[[faults]]\nat = 40.5\nrestart = \"load\"\n\n[airship.mission]",
            ),
        ],
    );
    let out = d.join("run");
    let o = common::run(
        &[
            "run",
            &p.display().to_string(),
            "--no-plots",
            "--duration",
            "60",
            "--out",
            &out.display().to_string(),
        ],
        std::time::Duration::from_secs(120),
    );
    assert!(matches!(o.code, Some(0) | Some(1)), "{}", o.describe());
    let ev = std::fs::read_to_string(out.join("events.log")).unwrap();
    let at = |what: &str| {
        ev.lines()
            .find(|l| l.contains(what))
            .unwrap_or_else(|| panic!("no {what:?} in events.log:\n{ev}"))
            .to_string()
    };
    at("agent_lost load");
    let joined = ev
        .lines()
        .filter(|l| l.contains("agent_joined load"))
        .count();
    assert_eq!(
        joined, 2,
        "load joined at the start and after its restart:\n{ev}"
    );
    // Back in its slot 19.5 s after the restart, within the formation's own 0.1 m bound
    // (0.011 m measured). Lockstep, not paced: on a loaded 2-core machine a paced run starves
    // flight software of CPU, and the slung-load vehicle, holding stale commands, flipped
    // before the fault came (its cable's VI then diverged), which says nothing of a restart.
    let s = read_summary(&out);
    let e = s["metrics"]["final_formation_error"].as_float().unwrap();
    assert!(e < 0.1, "recovered its slot: final formation error {e} m");
    let (_, chunks, _) = common::rrd_stats(&out.join("recording.rrd"));
    assert!(chunks > 0, "recording.rrd: num_chunks = {chunks}");
}
