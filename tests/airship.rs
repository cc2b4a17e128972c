//! Airship (issue 6): the hull coefficients against the dissertation's table, the 0.25 kg
//! heavy trim, and the NDI missions end to end — distributed equals in-process bit for bit,
//! and the calm and wind missions pass their criteria.

mod common;

use std::time::Duration;

use common::{heavy_lock, read_summary, run, TempDir};
use skein_world::airship::geometry::RHO_AIR;
use skein_world::airship::{Airship, AirshipParams, HullCoefficients};

fn reference() -> toml::Table {
    let p = common::root().join("tests/data/airship.toml");
    let src = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    toml::from_str(&src).expect("reference parses")
}

#[test]
fn coefficients_match_the_reference_within_tolerance() {
    let r = reference();
    let d = r["derived"].as_table().unwrap();
    let tol = d["tolerance_rel"].as_float().unwrap();
    let p = AirshipParams::default();
    let c = HullCoefficients::from_geometry(&p);
    for (name, v) in c.named() {
        let want = d[name].as_float().unwrap();
        let rel = ((v - want) / want).abs();
        assert!(rel <= tol, "{name}: {v} vs {want} (rel {rel:.4} > {tol})");
    }
    let g = r["geometry"].as_table().unwrap();
    for (k, v) in [
        ("hull_length", p.length),
        ("a1", p.a1),
        ("a2", p.a2),
        ("b", p.b),
        ("hull_volume", p.volume),
        ("lh", p.lh),
        ("lgz", p.lgz),
    ] {
        assert_eq!(v, g[k].as_float().unwrap(), "{k}");
    }
    let m = r["mass"].as_table().unwrap();
    assert!((p.mass - m["total_mass"].as_float().unwrap()).abs() < 1e-9);
    let a = r["actuators"].as_table().unwrap();
    assert_eq!(p.tau_motor, a["motor_time_constant"].as_float().unwrap());
    assert_eq!(p.tau_fin, a["fin_time_constant"].as_float().unwrap());
}

/// Buoyancy ρVg with V = 35 m³ against the 43.125 kg weight: 0.25 kg heavy; the hover
/// allocation asks the motors for exactly that, upward.
#[test]
fn trim_is_a_quarter_kilo_heavy() {
    let p = AirshipParams::default();
    assert!((p.mass - RHO_AIR * p.volume - 0.25).abs() < 1e-12);
    let model = Airship::new(p, false).unwrap();
    let x = model.rest_state([0.0, 0.0, -30.0], 0.0);
    let v = Airship::view(&x);
    let g = model.gravity_wrench(&v.q);
    assert!((g[2] - 0.25 * skein_core::math::GRAVITY).abs() < 1e-9);
    // Zero acceleration demanded at rest: µ = −h.
    let h = skein_agent::flight::airship::ndi::drift(&model, &v.q, &v.v_rel, &v.omega, &[0.0; 4]);
    let alloc = skein_agent::flight::airship::allocation::Allocator::new(&model).unwrap();
    let nu = alloc.motors(&(-h));
    let up: f64 = (4..8).map(|k| nu[k]).sum();
    let fwd: f64 = (0..4).map(|k| nu[k]).sum();
    assert!(
        (up - 0.25 * skein_core::math::GRAVITY).abs() < 1e-6,
        "vertical thrust {up}"
    );
    assert!(fwd.abs() < 1e-9);
}

fn mission(name: &str, out: &TempDir, duration: Option<&str>, inproc: bool) -> common::Out {
    scenario(&format!("ndi-mission-{name}"), out, duration, inproc)
}

fn scenario(name: &str, out: &TempDir, duration: Option<&str>, inproc: bool) -> common::Out {
    let scn = format!("scenarios/airship/{name}.toml");
    let out = out.path().display().to_string();
    let mut args = vec!["run", &scn, "--no-plots", "--no-recording", "--out", &out];
    if let Some(d) = duration {
        args.extend(["--duration", d]);
    }
    if inproc {
        args.push("--inproc");
    }
    run(&args, Duration::from_secs(120))
}

/// The take-off in wind, as separate processes over zenoh and in one process: identical
/// metrics.csv, byte for byte.
#[test]
fn take_off_distributed_equals_inproc() {
    let _g = heavy_lock();
    let (a, b) = (TempDir::new("as-dist"), TempDir::new("as-inproc"));
    let oa = mission("wind", &a, Some("40"), false);
    let ob = mission("wind", &b, Some("40"), true);
    assert!(!oa.timed_out && !ob.timed_out, "{}", oa.describe());
    assert!(!oa.stderr.contains("panicked"), "{}", oa.describe());
    let ma = std::fs::read_to_string(a.join("metrics.csv")).expect("distributed metrics");
    let mb = std::fs::read_to_string(b.join("metrics.csv")).expect("inproc metrics");
    assert_eq!(ma.lines().count(), 2001, "header + 2000 ticks");
    assert!(ma == mb, "distributed and in-process metrics differ");
    // It climbed to the 25 m take-off altitude.
    let last = ma.lines().last().unwrap();
    let hdr: Vec<&str> = ma.lines().next().unwrap().split(',').collect();
    let col = hdr.iter().position(|h| *h == "airship1.alt").unwrap();
    let alt: f64 = last.split(',').nth(col).unwrap().parse().unwrap();
    assert!((alt - 25.0).abs() < 1.5, "altitude {alt}");
}

/// Both full missions pass (in-process: the same code path as the distributed run above).
#[test]
fn calm_and_wind_missions_pass() {
    for name in ["calm", "wind"] {
        let d = TempDir::new(&format!("as-{name}"));
        let o = mission(name, &d, None, true);
        assert_eq!(o.code, Some(0), "{name}: {}", o.describe());
        let s = read_summary(d.path());
        let crit = s["criteria"].as_table().unwrap();
        for k in [
            "leg_cross_track_rms",
            "altitude_hold",
            "landing_distance",
            "touchdown_speed",
        ] {
            assert_eq!(crit[k]["pass"].as_bool(), Some(true), "{name} {k}");
        }
        assert_eq!(crit.contains_key("heading_into_wind"), name == "wind");
    }
}

/// TECS with the motor tilt locked forward (§3.2.2.3): the cruise scenario passes every
/// criterion, distributed equals in-process byte for byte, and on the cruise legs every motor
/// points along body x; its wind twin passes too.
#[test]
fn tecs_cruise_flies_with_the_tilt_locked() {
    let _g = heavy_lock();
    let (a, b) = (TempDir::new("tecs-dist"), TempDir::new("tecs-inproc"));
    let oa = scenario("tecs-cruise", &a, None, false);
    let ob = scenario("tecs-cruise", &b, None, true);
    assert_eq!(oa.code, Some(0), "{}", oa.describe());
    assert_eq!(ob.code, Some(0), "{}", ob.describe());
    let ma = std::fs::read_to_string(a.join("metrics.csv")).expect("distributed metrics");
    let mb = std::fs::read_to_string(b.join("metrics.csv")).expect("inproc metrics");
    assert!(ma == mb, "distributed and in-process metrics differ");
    let s = read_summary(a.path());
    let crit = s["criteria"].as_table().unwrap();
    for k in [
        "leg_cross_track_rms",
        "altitude_hold",
        "airspeed_hold",
        "landing_distance",
        "touchdown_speed",
    ] {
        assert_eq!(crit[k]["pass"].as_bool(), Some(true), "{k}");
    }
    let hdr: Vec<&str> = ma.lines().next().unwrap().split(',').collect();
    let col = |n: &str| hdr.iter().position(|h| *h == n).unwrap();
    let (mode, leg) = (col("airship1.mode"), col("airship1.leg"));
    let tilts: Vec<usize> = ["fl", "fr", "bl", "br"]
        .iter()
        .map(|m| col(&format!("airship1.tilt_{m}")))
        .collect();
    let mut cruise = 0;
    for line in ma.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        // Waypoint mode on legs 1-4 (leg 0 still turns the tilt down from the take-off).
        if f[mode] == "1" && matches!(f[leg], "1" | "2" | "3" | "4") {
            cruise += 1;
            for &c in &tilts {
                let t: f64 = f[c].parse().unwrap();
                assert!(t.abs() < 1e-3, "tilt {t} on a cruise leg");
            }
        }
    }
    assert!(cruise > 10_000, "{cruise} cruise ticks");
    // The wind twin (4 m/s from North to South), in-process.
    let w = TempDir::new("tecs-wind");
    let o = scenario("tecs-cruise-wind", &w, None, true);
    assert_eq!(o.code, Some(0), "{}", o.describe());
    let s = read_summary(w.path());
    let crit = s["criteria"].as_table().unwrap();
    for k in [
        "leg_cross_track_rms",
        "altitude_hold",
        "airspeed_hold",
        "landing_distance",
        "touchdown_speed",
        "heading_into_wind",
    ] {
        assert_eq!(crit[k]["pass"].as_bool(), Some(true), "wind {k}");
    }
}

/// `skein check` accepts both missions; a bad airship section is refused with the file, line
/// and field, exit 2, before anything runs.
#[test]
fn airship_scenarios_check_and_bad_input_is_located() {
    for name in [
        "ndi-mission-calm",
        "ndi-mission-wind",
        "tecs-cruise",
        "tecs-cruise-wind",
    ] {
        let o = run(
            &["check", &format!("scenarios/airship/{name}.toml")],
            Duration::from_secs(30),
        );
        assert_eq!(o.code, Some(0), "{}", o.describe());
    }
    let src =
        std::fs::read_to_string(common::root().join("scenarios/airship/ndi-mission-calm.toml"))
            .unwrap();
    let d = TempDir::new("as-bad");
    // The topology path is relative to the scenario: point it back at the repository.
    let topo = common::root().join("topologies/single.toml");
    let base = src.replace(
        "file = \"../../topologies/single.toml\"",
        &format!("file = {:?}", topo.display().to_string()),
    );
    for (from, to, field) in [
        (
            "  [400.0, 0.0, 10.0],",
            "  [400.0, 0.0, -10.0],",
            "airship.mission.waypoints",
        ),
        (
            "takeoff_altitude = 25.0",
            "takeoff_altitude = 0.0",
            "airship.mission.takeoff_altitude",
        ),
        ("law = \"ndi\"", "law = \"consensus\"", "control.law"),
        ("k_d = 1.0", "k_d = 0.1", "airship.control.k_d"),
        (
            "takeoff_altitude = 25.0",
            "takeoff_altitude = 25.0\naltitudes = [25.0, 30.0]",
            "airship.mission.altitudes",
        ),
        (
            "k_d = 1.0",
            "k_d = 1.0\nfin_bandwidth = -1.0",
            "airship.control.fin_bandwidth",
        ),
        (
            "[airship.control]",
            "[airship.flight_model]\nmass = -43.0\n\n[airship.control]",
            "airship.flight_model.mass",
        ),
        (
            "[airship.control]",
            "[airship.model]\nvolume = 0.0\n\n[airship.control]",
            "airship.model.volume",
        ),
    ] {
        assert!(base.contains(from), "{from}");
        let p = d.write("bad.toml", &base.replacen(from, to, 1));
        common::assert_check_fails(&p, field);
    }
}

/// The flight software builds its model from its own parameter set, not the world's object:
/// believing the hull 1% larger than it is (0.35 m³, 4.2 N of buoyancy it does not have), the
/// NDI's trim is wrong and the take-off flies differently, while the world, the same in both
/// runs, moves the airship its own way. Giving the world the same change too (a known
/// vehicle) flies the same as the matched default, within the hover trim it then finds.
#[test]
fn flight_model_mismatch_changes_the_flight_not_the_world() {
    let _g = heavy_lock();
    let d = TempDir::new("as-mismatch");
    let fly = |tag: &str, extra: &str| -> (String, toml::Table) {
        let edit = format!("{extra}\n[airship.control]");
        let p = common::scenario_variant(
            &d,
            "scenarios/airship/ndi-mission-calm.toml",
            &format!("{tag}.toml"),
            &[("[airship.control]", &edit)],
        );
        let out = d.join(tag);
        let o = common::run_inproc(&p, &out, Some("60"));
        assert!(
            matches!(o.code, Some(0) | Some(1)),
            "{tag}: {}",
            o.describe()
        );
        let csv = std::fs::read_to_string(out.join("metrics.csv")).expect("metrics.csv");
        (csv, read_summary(&out))
    };
    let alt_at_end = |csv: &str| -> f64 {
        let hdr: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
        let col = hdr.iter().position(|h| *h == "airship1.alt").unwrap();
        csv.lines()
            .last()
            .unwrap()
            .split(',')
            .nth(col)
            .unwrap()
            .parse()
            .unwrap()
    };
    let (matched, _) = fly("matched", "");
    let (wrong, _) = fly("wrong", "[airship.flight_model]\nvolume = 35.35\n");
    let (known, _) = fly(
        "known",
        "[airship.model]\nvolume = 35.35\n[airship.flight_model]\nvolume = 35.35\n",
    );
    assert_ne!(
        matched, wrong,
        "a mismatched flight model must change the flight"
    );
    assert_ne!(matched, known, "a different world must change the flight");
    let (a_m, a_w, a_k) = (alt_at_end(&matched), alt_at_end(&wrong), alt_at_end(&known));
    println!("altitude at 60 s: matched {a_m:.3} m, mismatched {a_w:.3} m, known {a_k:.3} m");
    // Every run still reaches the 25 m take-off altitude (the NDI's error feedback absorbs a
    // 4 N trim error), but the mismatched one holds it worse than the two that know their
    // vehicle. Measured: matched 25.004 m, known 25.001 m, mismatched 24.736 m (it believes
    // itself lighter than it is and settles 0.26 m low, the proportional-only altitude loop's
    // steady error for that trim error).
    for a in [a_m, a_w, a_k] {
        assert!((a - 25.0).abs() < 2.0, "altitude {a}");
    }
    assert!(
        (a_w - 25.0).abs() > (a_m - 25.0).abs() && (a_w - 25.0).abs() > (a_k - 25.0).abs(),
        "mismatch {a_w} vs matched {a_m} / known {a_k}"
    );
}
