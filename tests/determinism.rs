//! Determinism: a lockstep distributed run (world, leader and 8 agents as processes over
//! zenoh) and the in-process run produce byte-identical metrics for the same seed; a
//! different seed gives different (seeded) sensor noise.

mod common;

use std::time::Duration;

use common::{heavy_lock, run, Out, TempDir};

const SCN: &str = "scenarios/demo/hover8.toml";

fn hover8(out: &TempDir, seed: u64, inproc: bool) -> Out {
    let seed = seed.to_string();
    let out = out.path().display().to_string();
    let mut args = vec![
        "run",
        SCN,
        "--duration",
        "8",
        "--seed",
        &seed,
        "--no-plots",
        "--no-recording",
        "--out",
        &out,
    ];
    if inproc {
        args.push("--inproc");
    }
    run(&args, Duration::from_secs(60))
}

fn metrics(dir: &TempDir, o: &Out) -> String {
    std::fs::read_to_string(dir.join("metrics.csv")).unwrap_or_else(|e| {
        panic!(
            "metrics.csv in {}: {e}\n{}",
            dir.path().display(),
            o.describe()
        )
    })
}

#[test]
fn distributed_equals_inproc() {
    let _g = heavy_lock();
    let (a, b) = (TempDir::new("det-dist"), TempDir::new("det-inproc"));
    let oa = hover8(&a, 7, false);
    let ob = hover8(&b, 7, true);
    assert!(
        !oa.timed_out,
        "distributed run timed out: {}",
        oa.describe()
    );
    assert!(!ob.timed_out, "in-process run timed out: {}", ob.describe());
    assert!(
        matches!(oa.code, Some(0) | Some(1)),
        "distributed: {}",
        oa.describe()
    );
    assert_eq!(
        oa.code,
        ob.code,
        "same exit code\ndistributed: {}\ninproc: {}",
        oa.describe(),
        ob.describe()
    );
    assert!(!oa.stderr.contains("panicked") && !ob.stderr.contains("panicked"));

    let (ma, mb) = (metrics(&a, &oa), metrics(&b, &ob));
    assert_eq!(ma.lines().count(), 801, "header + 800 ticks (distributed)");
    assert_eq!(mb.lines().count(), 801, "header + 800 ticks (inproc)");
    if ma != mb {
        let (k, (la, lb)) = ma
            .lines()
            .zip(mb.lines())
            .enumerate()
            .find(|(_, (x, y))| x != y)
            .expect("differing line");
        panic!(
            "metrics.csv differ first at line {}:\ndistributed: {la}\ninproc:      {lb}",
            k + 1
        );
    }
    // Ticks are 0..800 in order, with t = tick * 0.01.
    for (k, line) in ma.lines().skip(1).enumerate() {
        let mut f = line.split(',');
        assert_eq!(
            f.next(),
            Some(k.to_string().as_str()),
            "tick column, row {k}"
        );
        let t: f64 = f.next().unwrap().parse().unwrap();
        assert!((t - k as f64 * 0.01).abs() < 1e-9, "t column, row {k}: {t}");
    }

    // The summaries agree on every simulated metric (wall-clock ones aside).
    let sum = |d: &TempDir| -> toml::Table { common::read_summary(d.path()) };
    let (sa, sb) = (sum(&a), sum(&b));
    let (ta, tb) = (
        sa["metrics"].as_table().unwrap(),
        sb["metrics"].as_table().unwrap(),
    );
    for (k, v) in ta {
        if k.contains("wall") || k.contains("realtime") {
            continue;
        }
        // Bitwise, so that NaN (a phase that never settled) equals NaN.
        let bits = |v: &toml::Value| v.as_float().map(f64::to_bits).ok_or_else(|| v.to_string());
        let other = tb
            .get(k)
            .unwrap_or_else(|| panic!("summary metric {k} missing"));
        assert_eq!(bits(v), bits(other), "summary metric {k}");
    }
    // Same for criteria values; the tables are otherwise compared as text.
    assert_eq!(
        sa.get("criteria").map(|c| c.to_string()),
        sb.get("criteria").map(|c| c.to_string()),
        "criteria"
    );
    // Distributed runs wrote their process table and every agent joined.
    let procs = common::read_processes(&a.join("processes.toml")).expect("processes.toml");
    assert_eq!(procs.len(), 10, "{procs:?}");
}

#[test]
fn seed_changes_noise_and_repeats_exactly() {
    let _g = heavy_lock();
    let (a, b, c) = (
        TempDir::new("det-s7"),
        TempDir::new("det-s8"),
        TempDir::new("det-s7b"),
    );
    let (oa, ob, oc) = (
        hover8(&a, 7, true),
        hover8(&b, 8, true),
        hover8(&c, 7, true),
    );
    for o in [&oa, &ob, &oc] {
        assert!(matches!(o.code, Some(0) | Some(1)), "{}", o.describe());
    }
    let (ma, mb, mc) = (metrics(&a, &oa), metrics(&b, &ob), metrics(&c, &oc));
    assert_eq!(ma, mc, "same seed, same metrics");
    assert_ne!(
        ma, mb,
        "seeds 7 and 8 gave identical metrics: noise is not seeded"
    );
    assert_eq!(ma.lines().next(), mb.lines().next(), "same header");
    // Tick 0 is the initial state, identical across seeds; the noise shows up afterwards.
    let row = |m: &str, k: usize| m.lines().nth(k + 1).unwrap().to_string();
    let first_diff = (0..800).find(|&k| row(&ma, k) != row(&mb, k)).unwrap();
    assert!(first_diff < 50, "seeds diverge only at tick {first_diff}");
}

/// Degraded links (20% loss, 2 ticks of extra delay on every edge, drawn from the seed) give
/// the same trajectories distributed and in-process, and lose about 20% of the deliveries.
#[test]
fn lossy_links_are_deterministic() {
    let _g = heavy_lock();
    let dir = TempDir::new("lossy");
    let src = std::fs::read_to_string(common::root().join(SCN)).unwrap();
    let topo = common::root().join("topologies/full.toml");
    let text = src
        .replace("../../topologies/full.toml", topo.to_str().unwrap())
        .replace(
            "[formation]",
            "[network]\nloss = 0.2\ndelay = 2\n\n[formation]",
        );
    let scn = dir.write("lossy.toml", &text);
    let go = |name: &str, inproc: bool| {
        let out = dir.join(name);
        let mut args = vec![
            "run",
            scn.to_str().unwrap(),
            "--duration",
            "6",
            "--no-plots",
            "--no-recording",
        ];
        args.extend(["--out", out.to_str().unwrap()]);
        if inproc {
            args.push("--inproc");
        }
        let o = run(&args, Duration::from_secs(60));
        assert!(!o.timed_out, "{}", o.describe());
        out
    };
    let (a, b) = (go("dist", false), go("inproc", true));
    let ma = std::fs::read_to_string(a.join("metrics.csv")).unwrap();
    let mb = std::fs::read_to_string(b.join("metrics.csv")).unwrap();
    assert!(ma == mb, "lossy distributed and in-process metrics differ");
    let s = common::read_summary(&a);
    let lost = s["metrics"]["shares_lost"].as_float().unwrap();
    // 600 ticks, 56 directed edges, the first 3 ticks carry nothing yet.
    let offered = (600.0 - 3.0) * 56.0;
    let frac = lost / offered;
    assert!((0.18..0.22).contains(&frac), "lost fraction {frac}");
}
