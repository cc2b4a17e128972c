//! Golden trajectories: hover8 and ndi-mission-calm, run in lockstep (in-process), must stay
//! bit-identical to the recorded trajectories, on the columns both versions write. Both were
//! recorded before the one-world redesign (issue 10), which kept them; hover8 was re-recorded
//! once, on purpose, for the acceleration command's low-pass (`control.acc_filter_tau`,
//! issue 19), which removes the sag zero-mean noise caused. The golden files hold every `DECIMATE`-th row in full precision
//! (Rust's shortest round-trip formatting, so equal text is equal bits) and an FNV-1a checksum
//! over the same columns of every row, so a change anywhere in the run is caught and the
//! sampled rows show where it starts.
//!
//! Re-record only when the physics or a controller changes on purpose:
//! `SKEIN_BLESS=1 cargo test --release --test golden`, and say why in the commit.

mod common;

use std::path::PathBuf;
use std::time::Duration;

use common::{heavy_lock, run, TempDir};

const DECIMATE: usize = 100;

struct Case {
    name: &'static str,
    scenario: &'static str,
    /// Column suffixes compared per vehicle (`<id>.<suffix>`).
    columns: &'static [&'static str],
}

const HOVER8: Case = Case {
    name: "hover8",
    scenario: "scenarios/demo/hover8.toml",
    columns: &[
        "x", "y", "z", "vx", "vy", "vz", "roll", "pitch", "yaw", "rpm_mean",
    ],
};

const NDI_CALM: Case = Case {
    name: "ndi-mission-calm",
    scenario: "scenarios/airship/ndi-mission-calm.toml",
    columns: &["x", "y", "z", "vx", "vy", "vz", "roll", "pitch", "yaw"],
};

fn golden_path(name: &str) -> PathBuf {
    common::root()
        .join("tests/data/golden")
        .join(format!("{name}.csv"))
}

fn fnv1a(h: &mut u64, s: &str) {
    for b in s.bytes().chain([b',']) {
        *h ^= u64::from(b);
        *h = h.wrapping_mul(0x0100_0000_01b3);
    }
}

/// The compared columns of a run's `metrics.csv`: (header, sampled rows, checksum of all rows).
fn extract(csv: &str, case: &Case) -> (Vec<String>, Vec<Vec<String>>, u64, usize) {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines
        .next()
        .expect("metrics.csv header")
        .split(',')
        .collect();
    let mut cols = vec![0usize, 1]; // tick, t
    let mut names = vec!["tick".to_string(), "t".to_string()];
    for (k, h) in header.iter().enumerate() {
        if let Some((_, suffix)) = h.split_once('.') {
            if case.columns.contains(&suffix) && !h.starts_with("leader.") {
                cols.push(k);
                names.push((*h).to_string());
            }
        }
    }
    assert!(
        names.len() > 2,
        "{}: no vehicle columns in {header:?}",
        case.name
    );
    let mut rows = Vec::new();
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    let mut n = 0;
    for (r, line) in lines.enumerate() {
        let f: Vec<&str> = line.split(',').collect();
        let picked: Vec<String> = cols.iter().map(|&k| f[k].to_string()).collect();
        for v in &picked {
            fnv1a(&mut h, v);
        }
        if r % DECIMATE == 0 {
            rows.push(picked);
        }
        n += 1;
    }
    (names, rows, h, n)
}

fn check(case: &Case) {
    let _g = heavy_lock();
    let dir = TempDir::new(&format!("golden-{}", case.name));
    let o = dir.path().display().to_string();
    let out = run(
        &[
            "run",
            case.scenario,
            "--inproc",
            "--no-plots",
            "--no-recording",
            "--out",
            &o,
        ],
        Duration::from_secs(600),
    );
    assert!(
        matches!(out.code, Some(0)),
        "{} failed: {}",
        case.name,
        out.describe()
    );
    let csv = std::fs::read_to_string(dir.join("metrics.csv")).expect("metrics.csv");
    let (names, rows, sum, n) = extract(&csv, case);
    let mut text = format!("# rows={n} fnv1a={sum:016x}\n{}\n", names.join(","));
    for r in &rows {
        text.push_str(&r.join(","));
        text.push('\n');
    }
    let path = golden_path(case.name);
    if std::env::var_os("SKEIN_BLESS").is_some() {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, &text).unwrap();
        println!("blessed {}", path.display());
        return;
    }
    let want = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{}: {e} (SKEIN_BLESS=1 records it)", path.display()));
    let mut wl = want.lines();
    let (wsum, got_sum) = (wl.next().unwrap_or_default(), text.lines().next().unwrap());
    let wh: Vec<&str> = wl.next().unwrap_or_default().split(',').collect();
    // Compare on the columns both versions write, in the golden file's order.
    let idx: Vec<usize> = wh
        .iter()
        .map(|c| {
            names
                .iter()
                .position(|n| n == c)
                .unwrap_or_else(|| panic!("{}: column {c} is gone", case.name))
        })
        .collect();
    for (r, (w, g)) in wl.zip(&rows).enumerate() {
        let w: Vec<&str> = w.split(',').collect();
        for (k, &j) in idx.iter().enumerate() {
            assert_eq!(
                w[k],
                g[j],
                "{}: row {} ({}), column {}: golden {} vs now {}",
                case.name,
                r * DECIMATE,
                g[1],
                wh[k],
                w[k],
                g[j]
            );
        }
    }
    if wh.len() == names.len() {
        assert_eq!(wsum, got_sum, "{}: checksum over every row", case.name);
    }
}

#[test]
fn hover8_matches_golden() {
    check(&HOVER8);
}

#[test]
fn ndi_mission_calm_matches_golden() {
    check(&NDI_CALM);
}
