//! What a body records follows its roles (issue 29 item 11), read back from the real
//! recording with the rerun CLI (`rerun rrd print -vvv`) and from metrics.csv: the airship of
//! ndi-mission-calm flies no formation slot and has no rotors, so it has no formation-error
//! and no rotor-speed stream or column; coop4-method1's carriers fly the payload's path (no
//! formation error) with rotors (rotor speeds).

mod common;

use std::time::Duration;

use common::TempDir;

/// A short in-process run of `scenario` with its recording; returns the recording's entity
/// paths and the metrics.csv header.
fn run(scenario: &str, tag: &str) -> (Vec<String>, Vec<String>) {
    let out = TempDir::new(tag);
    let scn = common::root().join(scenario).display().to_string();
    let o = common::run(
        &[
            "run",
            &scn,
            "--inproc",
            "--seed",
            "1",
            "--duration",
            "1",
            "--no-plots",
            "--out",
            out.path().to_str().unwrap(),
        ],
        Duration::from_secs(300),
    );
    assert!(!o.timed_out, "{scenario}: {}", o.describe());
    let rrd = out.join("recording.rrd");
    assert!(rrd.is_file(), "{scenario}: no recording\n{}", o.describe());
    let p = std::process::Command::new(common::rerun_cli())
        .args(["rrd", "print", "-vvv"])
        .arg(&rrd)
        .env("RUST_LOG", "warn")
        .output()
        .expect("run rerun rrd print");
    let text = String::from_utf8_lossy(&p.stdout).into_owned();
    assert!(
        p.status.success(),
        "rerun rrd print failed: {}",
        String::from_utf8_lossy(&p.stderr)
    );
    let mut paths: Vec<String> = text
        .split("entity_path: ")
        .skip(1)
        .filter_map(|s| s.split_whitespace().next())
        .map(str::to_string)
        .collect();
    paths.sort();
    paths.dedup();
    let csv = std::fs::read_to_string(out.join("metrics.csv")).expect("metrics.csv");
    let header = csv
        .lines()
        .next()
        .unwrap_or_default()
        .split(',')
        .map(str::to_string)
        .collect();
    (paths, header)
}

fn has(v: &[String], s: &str) -> bool {
    v.iter().any(|p| p == s)
}

#[test]
fn airship_has_no_formation_or_rotor_streams() {
    let (paths, header) = run("scenarios/airship/ndi-mission-calm.toml", "roles-ndi");
    // The recording does carry the airship's own streams: the check reads a real one.
    assert!(has(&paths, "/plots/altitude/airship1"), "{paths:?}");
    assert!(has(&paths, "/world/vehicles/airship1/hull"), "{paths:?}");
    for gone in [
        "/plots/formation_error/airship1",
        "/plots/rotor_rpm/airship1",
    ] {
        assert!(!has(&paths, gone), "{gone} in the recording: {paths:?}");
    }
    assert!(has(&header, "airship1.x") && has(&header, "airship1.mode"));
    for gone in [
        "airship1.formation_error",
        "airship1.rpm_mean",
        "formation_error_max",
    ] {
        assert!(!has(&header, gone), "{gone} in metrics.csv");
    }
}

#[test]
fn carriers_have_rotors_but_no_formation_error() {
    let (paths, header) = run("scenarios/payload/coop4-method1.toml", "roles-coop4");
    for id in ["uav1", "uav2", "uav3", "uav4"] {
        assert!(has(&paths, &format!("/plots/rotor_rpm/{id}")), "{paths:?}");
        assert!(
            !has(&paths, &format!("/plots/formation_error/{id}")),
            "{paths:?}"
        );
        assert!(has(&header, &format!("{id}.rpm_mean")));
        assert!(!has(&header, &format!("{id}.formation_error")));
    }
}

/// The positive control: hover8's multi-rotors fly formation slots and have rotors.
#[test]
fn formation_multirotors_keep_both() {
    let (paths, header) = run("scenarios/demo/hover8.toml", "roles-hover8");
    assert!(has(&paths, "/plots/formation_error/uav1"), "{paths:?}");
    assert!(has(&paths, "/plots/rotor_rpm/uav1"), "{paths:?}");
    assert!(has(&header, "uav1.formation_error") && has(&header, "formation_error_max"));
}
