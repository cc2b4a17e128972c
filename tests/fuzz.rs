//! Seeded mutation fuzzing of everything Skein reads from outside: every wire decoder, and the
//! scenario and topology parsers through random mutations of the shipped files.
//!
//! - A decoder never panics. What it accepts re-encodes canonically: decode(encode(decode(x)))
//!   gives the same bytes again.
//! - A parser never panics, and every rejected file gets an error naming that file, a line
//!   inside it and a field.
//!
//! `SKEIN_FUZZ_CASES=N` sets the cases per target (CI runs the defaults below, a few seconds;
//! the closing note reports a run of 10⁶ per target), `SKEIN_FUZZ_SEED` the seed. A failure
//! prints the seed, the case and the input, so it replays alone.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};

use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::de::DeserializeOwned;
use serde::Serialize;
use skein_core::msg::*;
use skein_core::scenario::TerrainGrid;
use skein_core::scenario_analysis::ScenarioFile;
use skein_core::topology::Topology;
use skein_core::FileError;

fn cases(default: u64) -> u64 {
    std::env::var("SKEIN_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn seed() -> u64 {
    std::env::var("SKEIN_FUZZ_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0x5eed)
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

// ------------------------------------------------------------------------------- wire

/// Byte-level mutations of a valid encoding: flip, set, insert, delete, truncate, extend.
fn mutate_bytes(r: &mut ChaCha8Rng, v: &mut Vec<u8>) {
    for _ in 0..r.random_range(1..=4) {
        let n = v.len();
        match r.random_range(0..7) {
            0 if n > 0 => {
                let i = r.random_range(0..n);
                v[i] ^= 1 << r.random_range(0..8);
            }
            1 if n > 0 => {
                let i = r.random_range(0..n);
                v[i] = [0, 1, 0x7f, 0x80, 0xff][r.random_range(0..5)];
            }
            2 => {
                let i = r.random_range(0..=n);
                let b = r.random();
                v.insert(i, b);
            }
            3 if n > 0 => {
                v.remove(r.random_range(0..n));
            }
            4 => v.truncate(r.random_range(0..=n)),
            5 => {
                let k = r.random_range(1..16);
                v.extend((0..k).map(|_| r.random::<u8>()));
            }
            _ => {
                // A run of 0xff: postcard varints that never end.
                let i = r.random_range(0..=n);
                for _ in 0..r.random_range(1..12) {
                    v.insert(i, 0xff);
                }
            }
        }
    }
}

fn enc<T: Serialize>(m: &T) -> Vec<u8> {
    let mut buf = vec![0u8; MAX_MSG];
    encode(m, &mut buf).expect("encode").to_vec()
}

/// Fuzz one message type from its valid samples (and from noise).
fn fuzz_decoder<T: Serialize + DeserializeOwned>(name: &str, samples: &[T], n: u64) {
    let mut r = ChaCha8Rng::seed_from_u64(seed() ^ name.len() as u64);
    let seeds: Vec<Vec<u8>> = samples.iter().map(enc).collect();
    let mut accepted = 0u64;
    for case in 0..n {
        let mut v = if case % 8 == 7 {
            // Pure noise, with the right version byte half of the time.
            let mut v = vec![0u8; r.random_range(0..96)];
            r.fill_bytes(&mut v);
            if r.random() && !v.is_empty() {
                v[0] = WIRE_VERSION;
            }
            v
        } else {
            seeds[r.random_range(0..seeds.len())].clone()
        };
        mutate_bytes(&mut r, &mut v);
        let got = catch_unwind(AssertUnwindSafe(|| decode::<T>(&v)));
        let Ok(res) = got else {
            panic!(
                "{name}: decode panicked; seed {} case {case} input {v:?}",
                seed()
            );
        };
        if let Ok(m) = res {
            accepted += 1;
            let once = enc(&m);
            let twice = enc(&decode::<T>(&once).unwrap_or_else(|e| {
                panic!("{name}: its own re-encoding fails to decode ({e}); case {case} input {v:?}")
            }));
            assert_eq!(
                once, twice,
                "{name}: re-encoding is not canonical; case {case}"
            );
        }
    }
    eprintln!("{name}: {n} cases, {accepted} decoded");
}

fn leader() -> LeaderMsg {
    LeaderMsg {
        version: WIRE_VERSION,
        tick: 12,
        t: 0.12,
        pos: [1.0, -2.0, -10.0],
        vel: [2.0, 0.0, 0.0],
        acc: [0.0; 3],
        yaw: 0.3,
        phase: 1,
    }
}

fn share() -> ShareMsg {
    ShareMsg::new(11, 3, [1.0, 2.0, -10.0], [0.5, 0.0, 0.1])
}

fn states() -> Vec<StateMsg> {
    let mut c = AgentSet::default();
    c.insert(0);
    c.insert(5);
    let base = StateMsg {
        version: WIRE_VERSION,
        tick: 12,
        t: 0.12,
        phase: 0,
        leader_ok: true,
        contributed: c,
        sensed: RigidSensed {
            pos: [1.0, 2.0, -3.0],
            quat: [1.0, 0.0, 0.0, 0.0],
            ..Default::default()
        },
        leader: None,
        n_shares: 0,
        nearby: Nearby::default(),
        docked: false,
        agl: 10.0,
        cable: None,
        sensors: None,
        chain: None,
    };
    vec![
        base,
        StateMsg {
            leader: Some(leader()),
            n_shares: 2,
            nearby: Nearby {
                n: 1,
                rel: [[1.0, 0.0, 0.0]; MAX_NEARBY],
                rel_vel: [[0.0; 3]; MAX_NEARBY],
            },
            cable: Some(CableObs {
                direction: [0.0, 0.0, 1.0],
                rate: [0.0; 3],
                attachment: [0.0, 0.0, 1.0],
                payload_pos: [0.0, 0.0, -9.0],
                payload_vel: [0.0; 3],
                payload_quat: [1.0, 0.0, 0.0, 0.0],
                payload_rate: [0.0; 3],
            }),
            sensors: Some(SensorObs {
                gnss: Some(GnssFix::default()),
                ..Default::default()
            }),
            chain: Some(ChainObs {
                n: 3,
                q: [[0.0, 0.0, 1.0]; MAX_LINKS],
                w: [[0.0; 3]; MAX_LINKS],
            }),
            ..base
        },
    ]
}

fn cmds() -> Vec<CmdMsg> {
    let base = CmdMsg {
        version: WIRE_VERSION,
        tick: 12,
        agent: 2,
        act: Actuation::Rotors([5000.0; 4]),
        share: share(),
        report: Report::default(),
        request: Request::None,
        tag: 0xdead_beef,
    };
    vec![
        base,
        CmdMsg {
            act: Actuation::Airship(AirshipAct {
                act: [0.1; 12],
                mode: 2,
                leg: 1,
            }),
            request: Request::Release(4),
            ..base
        },
        CmdMsg {
            act: Actuation::Thrust([15.0, 0.0, 0.1, 0.0]),
            ..base
        },
    ]
}

#[test]
fn wire_decoders_never_panic() {
    let n = cases(20_000);
    fuzz_decoder("CmdMsg", &cmds(), n);
    fuzz_decoder("ShareMsg", &[share()], n);
    fuzz_decoder("LeaderMsg", &[leader()], n);
    fuzz_decoder(
        "ClockMsg",
        &[ClockMsg {
            version: WIRE_VERSION,
            want: 9,
        }],
        n,
    );
    fuzz_decoder(
        "EndMsg",
        &[EndMsg {
            version: WIRE_VERSION,
            tick: 9,
            reason: EndReason::Aborted,
        }],
        n,
    );
    fuzz_decoder(
        "EventMsg",
        &[EventMsg {
            version: WIRE_VERSION,
            agent: 1,
            other: 2,
            wall_ms: 1_700_000_000_000,
            kind: LinkEvent::EdgeDropped,
        }],
        n,
    );
    fuzz_decoder(
        "FaultMsg",
        &[FaultMsg {
            version: WIRE_VERSION,
            wall_ms: 1_700_000_000_000,
            kind: FaultKind::Restart,
            target: FAULT_TARGET_LEADER,
        }],
        n,
    );
    fuzz_decoder("StateMsg", &states(), n);
}

/// State frames: a header and its appended shares, as the world relays them.
#[test]
fn state_frame_decoder_never_panics() {
    let n = cases(20_000);
    let mut r = ChaCha8Rng::seed_from_u64(seed() ^ 0xf7a3e);
    let mut buf = vec![0u8; MAX_MSG];
    let frames: Vec<Vec<u8>> = states()
        .iter()
        .map(|h| {
            let shares = vec![share(); h.n_shares as usize];
            let k = encode_frame(h, &shares, &mut buf).expect("encode frame");
            buf[..k].to_vec()
        })
        .collect();
    let mut out = Vec::new();
    let mut accepted = 0;
    for case in 0..n {
        let mut v = frames[r.random_range(0..frames.len())].clone();
        mutate_bytes(&mut r, &mut v);
        match catch_unwind(AssertUnwindSafe(|| decode_frame(&v, &mut out))) {
            Err(_) => panic!(
                "decode_frame panicked; seed {} case {case} input {v:?}",
                seed()
            ),
            Ok(Ok(h)) => {
                accepted += 1;
                assert_eq!(
                    out.len(),
                    h.n_shares as usize,
                    "case {case}: shares as announced"
                );
                let k = encode_frame(&h, &out, &mut buf).expect("re-encode");
                let mut again = Vec::new();
                let h2 = decode_frame(&buf[..k], &mut again).expect("own frame decodes");
                assert_eq!(enc(&h2), enc(&h), "case {case}");
                assert_eq!(again.len(), out.len(), "case {case}");
            }
            Ok(Err(_)) => {}
        }
    }
    eprintln!("state frames: {n} cases, {accepted} decoded");
}

// ------------------------------------------------------------------------------- files

/// Values a hostile or careless file could hold.
const BAD_VALUES: &[&str] = &[
    "nan",
    "inf",
    "-inf",
    "-1",
    "0",
    "-0.0",
    "1e400",
    "1e-320",
    "99999999999999999999",
    "-9223372036854775809",
    "\"\"",
    "\"x\"",
    "[]",
    "[[]]",
    "{}",
    "true",
    "1970-01-01",
    "[1, \"a\"]",
    "0x10",
    "+1",
    "1_000",
    "[1e309, 0]",
];

/// Text-level mutations that keep (mostly) TOML's shape, so the schema checks are reached:
/// a value replaced by a bad one, a line dropped, duplicated or swapped, a key renamed, a
/// table header broken, stray characters, a truncation.
fn mutate_text(r: &mut ChaCha8Rng, src: &str) -> String {
    let mut lines: Vec<String> = src.lines().map(str::to_string).collect();
    for _ in 0..r.random_range(1..=3) {
        if lines.is_empty() {
            lines.push(String::new());
        }
        let i = r.random_range(0..lines.len());
        match r.random_range(0..9) {
            0..=2 => {
                // Replace the value after `=` (or an element of an array) with a bad one.
                let l = &lines[i];
                if let Some(eq) = l.find('=') {
                    let bad = BAD_VALUES[r.random_range(0..BAD_VALUES.len())];
                    let tail = &l[eq + 1..];
                    let new = match tail.find(',') {
                        // In an inline table or array: replace the first element only.
                        Some(c) if r.random() => format!("{} {bad}{}", &l[..=eq], &tail[c..]),
                        _ => format!("{} {bad}", &l[..=eq]),
                    };
                    lines[i] = new;
                }
            }
            3 => {
                lines.remove(i);
            }
            4 => {
                let l = lines[i].clone();
                lines.insert(i, l);
            }
            5 => {
                let j = r.random_range(0..lines.len());
                lines.swap(i, j);
            }
            6 => {
                // Rename a key: change one of its characters.
                let l = &lines[i];
                if let Some(eq) = l.find('=').filter(|&e| e > 0) {
                    let k = r.random_range(0..eq);
                    if l.is_char_boundary(k) && l.is_char_boundary(k + 1) {
                        let c = ['x', '_', '.', ' ', '"', '1'][r.random_range(0..6)];
                        lines[i] = format!("{}{c}{}", &l[..k], &l[k + 1..]);
                    }
                }
            }
            7 => {
                let junk = [
                    "[",
                    "]",
                    "[[x]]",
                    "=",
                    "\"",
                    "'''",
                    "#",
                    "\u{1F680}",
                    "\t",
                    "\\",
                ];
                let j = junk[r.random_range(0..junk.len())];
                let l = &lines[i];
                let mut k = r.random_range(0..=l.len());
                while !l.is_char_boundary(k) {
                    k -= 1;
                }
                lines[i] = format!("{}{j}{}", &l[..k], &l[k..]);
            }
            _ => {
                lines.truncate(i + 1);
                let l = &lines[i];
                let mut k = r.random_range(0..=l.len());
                while !l.is_char_boundary(k) {
                    k -= 1;
                }
                lines[i] = l[..k].to_string();
            }
        }
    }
    let mut s = lines.join("\n");
    s.push('\n');
    s
}

fn toml_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .collect();
    v.sort();
    for p in v {
        if p.is_dir() {
            toml_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "toml") {
            out.push(p);
        }
    }
}

/// The error names the file, a line within it, and a field.
fn check_error(e: &FileError, path: &Path, src: &str, what: &str) {
    let n_lines = src.lines().count().max(1);
    assert_eq!(e.file, path, "{what}: the error names the file: {e}");
    let line = e
        .line
        .unwrap_or_else(|| panic!("{what}: the error has no line: {e}\n--- input ---\n{src}"));
    assert!(
        (1..=n_lines + 1).contains(&line),
        "{what}: line {line} outside the file's {n_lines}: {e}\n--- input ---\n{src}"
    );
    assert!(
        !e.field.is_empty(),
        "{what}: the error names no field: {e}\n--- input ---\n{src}"
    );
}

fn fuzz_files(files: &[PathBuf], per_file: u64, parse: impl Fn(&str, &Path) -> Option<FileError>) {
    let mut r = ChaCha8Rng::seed_from_u64(seed());
    let (mut rejected, mut total) = (0u64, 0u64);
    for path in files {
        let src = std::fs::read_to_string(path).expect("read shipped file");
        if let Some(e) = parse(&src, path) {
            panic!("{} does not parse as shipped: {e}", path.display());
        }
        for case in 0..per_file {
            let m = mutate_text(&mut r, &src);
            let what = format!("{} (seed {} case {case})", path.display(), seed());
            match catch_unwind(AssertUnwindSafe(|| parse(&m, path))) {
                Err(_) => panic!("{what}: the parser panicked on\n{m}"),
                Ok(Some(e)) => {
                    rejected += 1;
                    check_error(&e, path, &m, &what);
                }
                Ok(None) => {}
            }
            total += 1;
        }
    }
    eprintln!(
        "{} files, {total} mutations, {rejected} rejected with file:line:field",
        files.len()
    );
}

/// The shipped scenarios and, apart, the terrain height fields that live beside them.
fn scenario_and_terrain_files() -> (Vec<PathBuf>, Vec<PathBuf>) {
    let mut files = Vec::new();
    toml_files(&root().join("scenarios"), &mut files);
    let is_terrain = |p: &PathBuf| {
        std::fs::read_to_string(p).is_ok_and(|s| {
            s.parse::<toml::Table>()
                .is_ok_and(|t| t.contains_key("heights"))
        })
    };
    let (terrain, scenarios): (Vec<PathBuf>, Vec<PathBuf>) =
        files.into_iter().partition(is_terrain);
    assert!(
        scenarios.len() >= 30,
        "the shipped scenarios: {}",
        scenarios.len()
    );
    assert!(!terrain.is_empty(), "a shipped terrain file");
    (scenarios, terrain)
}

#[test]
fn scenario_parser_never_panics_and_locates_errors() {
    let (scenarios, _) = scenario_and_terrain_files();
    fuzz_files(&scenarios, cases(150), |src, path| {
        ScenarioFile::parse(src, path).err()
    });
}

#[test]
fn terrain_parser_never_panics_and_locates_errors() {
    let (_, terrain) = scenario_and_terrain_files();
    fuzz_files(&terrain, cases(1500), |src, path| {
        TerrainGrid::parse(src, path).err()
    });
}

#[test]
fn topology_parser_never_panics_and_locates_errors() {
    let mut files = Vec::new();
    toml_files(&root().join("topologies"), &mut files);
    assert!(files.len() >= 10, "the shipped topologies: {}", files.len());
    let per_file = cases(1500);
    fuzz_files(&files, per_file, |src, path| {
        Topology::parse(src, path).err()
    });
}
