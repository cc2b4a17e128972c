//! Formation flight (dissertation §4.2, scenarios 10 and 11): the shipped s1/s2 cases meet
//! their criteria; the ESO removes most of the wind offset; the per-phase report carries each
//! graph's λ_min(L+G) and Fiedler value; a distributed run with direct shares, whose agents
//! re-subscribe at every topology switch, equals the in-process run bit for bit.

mod common;

use std::path::Path;
use std::time::Duration;

use common::{heavy_lock, read_summary, root, run, TempDir};

fn inproc(scn: &Path, out: &TempDir) -> (common::Out, toml::Table) {
    let o = run(
        &[
            "run",
            &scn.display().to_string(),
            "--inproc",
            "--no-plots",
            "--no-recording",
            "--out",
            &out.path().display().to_string(),
        ],
        Duration::from_secs(300),
    );
    let s = read_summary(out.path());
    (o, s)
}

/// The `[[phases]]` rows of a summary.
fn phases(s: &toml::Table) -> Vec<toml::Table> {
    s.get("phases")
        .and_then(|p| p.as_array())
        .expect("summary has [[phases]]")
        .iter()
        .map(|p| p.as_table().unwrap().clone())
        .collect()
}

fn f(p: &toml::Table, k: &str) -> f64 {
    p.get(k)
        .and_then(|v| v.as_float())
        .unwrap_or_else(|| panic!("phase row has no {k}: {p}"))
}

/// s1 (full graph): c2 (wind, no ESO) and c3 (wind, ESO) both pass their criteria, and c3's
/// steady offset in every phase after take-off is under 20% of c2's smallest one; the ESO
/// tracks the true drag within 10%; every transition settles.
#[test]
fn s1_eso_removes_most_of_the_wind_offset() {
    let _g = heavy_lock();
    let dir = root().join("scenarios/formation");
    let (o2, s2) = inproc(&dir.join("s1-c2.toml"), &TempDir::new("s1c2"));
    assert_eq!(o2.code, Some(0), "s1-c2 criteria\n{}", o2.describe());
    let (o3, s3) = inproc(&dir.join("s1-c3.toml"), &TempDir::new("s1c3"));
    assert_eq!(o3.code, Some(0), "s1-c3 criteria\n{}", o3.describe());
    let (p2, p3) = (phases(&s2), phases(&s3));
    assert_eq!(p2.len(), 5);
    let c2_min = p2[1..]
        .iter()
        .map(|p| f(p, "steady_offset_m"))
        .fold(f64::INFINITY, f64::min);
    // Without the ESO the wind's drag and rotor lift leave metres of offset.
    assert!(c2_min > 5.0, "s1-c2 offset only {c2_min} m");
    for p in &p3[1..] {
        let off = f(p, "steady_offset_m");
        assert!(off <= 0.2 * c2_min, "c3 {off} m vs c2 {c2_min} m: {p}");
        assert!(f(p, "eso_rel_error") <= 0.10, "ESO error: {p}");
        assert!(f(p, "settle_s").is_finite(), "never settled: {p}");
    }
}

/// s2: each phase reports its own graph's spectrum (pinned at g₁ = d₁): the line is the
/// slowest graph, and its settle time is the longest of the transitions.
#[test]
fn s2_reports_settle_time_per_topology_with_its_spectrum() {
    let _g = heavy_lock();
    let dir = root().join("scenarios/formation");
    let out = TempDir::new("s2c1");
    let (o, s) = inproc(&dir.join("s2-c1.toml"), &out);
    assert_eq!(o.code, Some(0), "s2-c1 criteria\n{}", o.describe());
    let p = phases(&s);
    let graphs: Vec<&str> = p
        .iter()
        .map(|r| r.get("topology").unwrap().as_str().unwrap())
        .collect();
    assert_eq!(graphs, ["line", "square", "circle", "triangle", "line"]);
    // λ_min(L+G) with uav1 pinned at its in-degree, and the Laplacian's Fiedler value
    // (Table 4.5).
    let expect = [
        ("line", 0.0341, 0.1522),
        ("square", 0.1211, 1.2679),
        ("circle", 0.0997, 0.5858),
        ("triangle", 0.1189, 1.1338),
    ];
    for r in &p {
        let name = r.get("topology").unwrap().as_str().unwrap();
        let (_, lmin, fiedler) = expect.iter().find(|e| e.0 == name).unwrap();
        assert!((f(r, "lambda_min_lg") - lmin).abs() < 1e-3, "{r}");
        assert!((f(r, "fiedler") - fiedler).abs() < 1e-3, "{r}");
    }
    let settle: Vec<f64> = p[1..].iter().map(|r| f(r, "settle_s")).collect();
    let line = settle[3];
    assert!(
        settle[..3].iter().all(|&s| s < line),
        "the line should settle slowest: {settle:?}"
    );
}

/// Direct shares with topology switches: each agent subscribes to its next phase's
/// in-neighbours before the switch and drops the old ones after it. The distributed run must
/// neither stall at a switch nor differ from the in-process run by a single bit.
#[test]
fn switching_topologies_with_direct_shares_match_inproc() {
    let _g = heavy_lock();
    let src = std::fs::read_to_string(root().join("scenarios/formation/s2-c3.toml")).unwrap();
    let topo = root().join("topologies").display().to_string();
    // Switch every 3 s so the short run crosses all four graphs.
    let mut text = src
        .replace("../../topologies", &topo)
        .replace("duration = 900.0", "duration = 16.0")
        .replace("csv_every = 10", "csv_every = 1")
        .replace("at = 150.0\n", "at = 3.0\n")
        .replace("at = 300.0\n", "at = 6.0\n")
        .replace("at = 450.0\n", "at = 9.0\n")
        .replace("at = 600.0\n", "at = 12.0\n");
    text = text.replace(
        "[recording]",
        "[network]\nshares = \"direct\"\n\n[recording]",
    );
    assert!(text.contains("at = 12.0") && text.contains("shares = \"direct\""));
    let tmp = TempDir::new("switch");
    let scn = tmp.write("switch.toml", &text);
    let (a, b) = (TempDir::new("sw-dist"), TempDir::new("sw-inproc"));
    let args = |out: &TempDir| {
        vec![
            "run".to_string(),
            scn.display().to_string(),
            "--no-plots".into(),
            "--no-recording".into(),
            "--out".into(),
            out.path().display().to_string(),
        ]
    };
    let da = args(&a);
    let mut cmd = common::skein(&da.iter().map(String::as_str).collect::<Vec<_>>());
    cmd.env("RUST_LOG", "warn,skein_agent::process=info");
    let o = common::wait(cmd.spawn().expect("spawn skein"), Duration::from_secs(120));
    // Criteria are for the full-length run; here only completion and equality matter.
    assert!(
        o.code == Some(0) || o.code == Some(1),
        "distributed run\n{}",
        o.describe()
    );
    let mut db = args(&b);
    db.push("--inproc".into());
    let o2 = run(
        &db.iter().map(String::as_str).collect::<Vec<_>>(),
        Duration::from_secs(60),
    );
    assert!(
        o2.code == Some(0) || o2.code == Some(1),
        "{}",
        o2.describe()
    );
    let ma = std::fs::read_to_string(a.join("metrics.csv")).unwrap();
    let mb = std::fs::read_to_string(b.join("metrics.csv")).unwrap();
    assert_eq!(ma.lines().count(), 1601, "every tick ran");
    assert!(ma == mb, "distributed and in-process metrics differ");
    // Every agent changed its subscriptions at run time: ahead of the switches (adding the next
    // graph's neighbours) and after them (dropping the old ones).
    let mut total = 0;
    for i in 1..=8 {
        let log = std::fs::read_to_string(a.join(format!("logs/uav{i}.log"))).unwrap_or_default();
        let n = log.matches("share subscriptions changed").count();
        assert!(n >= 3, "uav{i} re-subscribed {n} times\n{log}");
        total += n;
    }
    assert!(total >= 40, "{total} re-subscriptions in all");
    let s = read_summary(a.path());
    assert_eq!(common::metric(&s, "ticks"), 1600.0);
    assert_eq!(common::metric(&s, "late_commands"), 0.0);
}

/// A criterion whose metric produced no data fails instead of passing with 0: hover8 has no
/// ESO (so no ESO error is ever measured) and one phase (so no transition can settle).
#[test]
fn a_criterion_without_data_fails() {
    let _g = heavy_lock();
    let d = TempDir::new("no-data");
    let p = common::scenario_variant(
        &d,
        "scenarios/demo/hover8.toml",
        "nodata.toml",
        &[(
            "[criteria]\n",
            "[criteria]\neso_tracks_disturbance = { metric = \"eso_rel_error_max\", max = 0.1 }\n\
             settle_time_constants = 4.0\n\
             transition_settles = { metric = \"settle_margin_min_s\", min = 0.0 }\n\
             nothing = { metric = \"no_such_metric\", max = 1.0 }\n\
             alive = { metric = \"agents_alive\", min = 8.0 }\n",
        )],
    );
    let out = TempDir::new("no-data-run");
    let o = common::run_inproc(&p, out.path(), Some("5"));
    assert_eq!(o.code, Some(1), "{}", o.describe());
    let s = read_summary(out.path());
    let c = s["criteria"].as_table().unwrap();
    // The generic form: a rule on a metric that does not exist fails; a `min` rule passes.
    assert_eq!(c["alive"]["pass"].as_bool(), Some(true), "{}", c["alive"]);
    for k in ["eso_tracks_disturbance", "transition_settles", "nothing"] {
        assert_eq!(c[k]["pass"].as_bool(), Some(false), "{k}: {}", c[k]);
        assert!(c[k]["value"].as_float().unwrap().is_nan(), "{k}: {}", c[k]);
    }
}

/// A generic rule needs exactly one of `max` and `min`.
#[test]
fn a_rule_with_both_limits_is_bad_input() {
    let d = TempDir::new("bad-rule");
    let p = common::scenario_variant(
        &d,
        "scenarios/demo/hover8.toml",
        "bad.toml",
        &[(
            "[criteria]\n",
            "[criteria]\nr = { metric = \"ticks\", max = 1.0, min = 0.0 }\n",
        )],
    );
    common::assert_check_fails(&p, "criteria.r");
}

/// The multi-rotor flight software builds its SE(3) and allocation from its own parameter set
/// (`[flight_vehicle]`), not the world's: believing itself 10% heavier than it is, each F450
/// over-thrusts by Δ = 0.1 g at zero error. Only the pinned agent hears the leader, so the
/// whole formation rises until k_x (L + G) δ = Δ 1: δ = Δ/k_x (L + G)⁻¹ 1, computed here from
/// the graph. The matched run holds its slot. Both judged at the end of hover8 (hovering).
#[test]
fn multirotor_flight_model_mismatch() {
    let _g = heavy_lock();
    let d = TempDir::new("mr-mismatch");
    let fly = |tag: &str, extra: &str| -> (f64, std::path::PathBuf) {
        let edit = format!("{extra}[initial]");
        let p = common::scenario_variant(
            &d,
            "scenarios/demo/hover8.toml",
            &format!("{tag}.toml"),
            &[("[initial]", &edit)],
        );
        let out = d.join(tag);
        let o = common::run_inproc(&p, &out, None);
        assert!(
            matches!(o.code, Some(0) | Some(1)),
            "{tag}: {}",
            o.describe()
        );
        let m = common::Metrics::read(&out);
        let (z, l) = (m.column("uav5.z"), m.column("leader.z"));
        (z.last().unwrap() - l.last().unwrap(), p)
    };
    let (matched, _) = fly("matched", "");
    let (heavy, p) = fly("heavy", "[flight_vehicle]\nmass = 1.65\n\n");
    let scn = skein_core::scenario::Scenario::load(&p).unwrap();
    let lg = scn.phase_topologies[0].laplacian_pinned();
    let x = lg
        .lu()
        .solve(&nalgebra::DVector::from_element(scn.n_agents(), 1.0))
        .unwrap();
    let predicted = -(0.1 * skein_core::math::GRAVITY / scn.raw.control.k_x) * x[4];
    println!("uav5 height error at the end: matched {matched:.3} m, believing 1.65 kg {heavy:.3} m (predicted {predicted:.3} m)");
    assert!(matched.abs() < 0.2, "matched {matched}");
    // NED: above the slot is negative z. The linear prediction ignores the rotor drag terms.
    assert!(
        (heavy - predicted).abs() < 0.15 * predicted.abs(),
        "mismatch {heavy} vs {predicted}"
    );
}
