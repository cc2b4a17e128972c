//! Refactors change no trajectory: seven shipped scenarios, seed 1, in-process, against their
//! column hashes from before the body-table redesign (`tests/data/trajectories/*.toml`,
//! written by `scripts/trajectory-fixture`). A column the new code no longer writes (a stream
//! for a role its body lacks) is allowed to go; every vehicle's position, velocity and
//! attitude columns must stay, and every column that stays must be byte-identical.

mod common;

use std::time::Duration;

use common::TempDir;

/// FNV-1a 64, as the fixture script computes it.
fn fnv1a(data: &[u8]) -> u64 {
    let mut h: u64 = 0xCBF2_9CE4_8422_2325;
    for &b in data {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01B3);
    }
    h
}

/// A vehicle state column: `<id>.x`, `.vx`, `.roll`, … (the ones no role drops).
fn is_state_column(c: &str) -> bool {
    const STATE: [&str; 9] = ["x", "y", "z", "vx", "vy", "vz", "roll", "pitch", "yaw"];
    c.rsplit_once('.')
        .is_some_and(|(_, s)| STATE.contains(&s) && !c.starts_with("leader"))
}

fn check(name: &str) {
    let p = common::root().join(format!("tests/data/trajectories/{name}.toml"));
    let fx: toml::Table = std::fs::read_to_string(&p)
        .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
        .parse()
        .unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    let scenario = fx["scenario"].as_str().unwrap();
    let duration = fx["duration"].as_float().unwrap().to_string();
    let out = TempDir::new(&format!("traj-{name}"));
    let o = common::run(
        &[
            "run",
            "--inproc",
            "--seed",
            "1",
            "--duration",
            &duration,
            "--no-plots",
            "--no-recording",
            "--out",
            out.path().to_str().unwrap(),
            scenario,
        ],
        Duration::from_secs(600),
    );
    assert!(!o.timed_out, "{name}: timed out\n{}", o.describe());
    let text = std::fs::read_to_string(out.join("metrics.csv")).expect("metrics.csv");
    let mut lines: Vec<&str> = text.split('\n').collect();
    if lines.last() == Some(&"") {
        lines.pop();
    }
    let header: Vec<&str> = lines[0].split(',').collect();
    let rows: Vec<Vec<&str>> = lines[1..].iter().map(|l| l.split(',').collect()).collect();
    assert_eq!(
        rows.len() as i64,
        fx["rows"].as_integer().unwrap(),
        "{name}: row count"
    );
    let mut changed = Vec::new();
    let mut states = 0;
    for (col, want) in fx["columns"].as_table().unwrap() {
        let Some(k) = header.iter().position(|h| h == col) else {
            assert!(
                !is_state_column(col),
                "{name}: state column {col} is gone from metrics.csv"
            );
            continue;
        };
        states += usize::from(is_state_column(col));
        let joined: Vec<&str> = rows.iter().map(|r| r[k]).collect();
        let got = format!("{:016x}", fnv1a(joined.join("\n").as_bytes()));
        if got != want.as_str().unwrap() {
            changed.push(col.clone());
        }
    }
    assert!(states > 0, "{name}: no vehicle state column compared");
    assert!(
        changed.is_empty(),
        "{name}: {} columns changed: {changed:?}",
        changed.len()
    );
}

#[test]
fn hover8() {
    check("hover8");
}
#[test]
fn hover8_gnss() {
    check("hover8-gnss");
}
#[test]
fn s2_c3_lossy() {
    check("s2-c3-lossy");
}
#[test]
fn ndi_mission_calm() {
    check("ndi-mission-calm");
}
#[test]
fn lqr_patrol() {
    check("lqr-patrol");
}
#[test]
fn search_and_rescue() {
    check("search-and-rescue");
}
#[test]
fn vi_rigid4() {
    check("vi-rigid4");
}
