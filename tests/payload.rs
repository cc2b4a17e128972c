//! Suspended-payload control as a distributed system (issue 11): the catenary-guided single
//! carrier of §3.1.2 passes its tracking criteria, its distributed lockstep run equals the
//! in-process one bit for bit, a carrier senses its payload with its own noise, and bad
//! `[payload_control]` input is a file:line:field error.

mod common;

use common::{assert_check_fails, metric, read_summary, run_inproc, scenario_variant, TempDir};

const INF: &str = "scenarios/slung/catenary-infinity.toml";

/// The whole 40 s ∞ in-process: every criterion passes, and the numbers are the physics'
/// (the payload well inside the dissertation's 2 cm, the rotors near the hover speed of the
/// 1.6 kg system, √(1.6 g / (4 k_F)) = 6262 rpm).
#[test]
fn catenary_infinity_tracks_within_its_criteria() {
    let dir = TempDir::new("payload-inf");
    let scn = scenario_variant(&dir, INF, "inf.toml", &[]);
    let out = run_inproc(&scn, &dir.join("out"), None);
    assert_eq!(out.code, Some(0), "{}", out.describe());
    let t = read_summary(&dir.join("out"));
    let h = metric(&t, "payload_err_h_rms_m");
    let v = metric(&t, "payload_err_v_rms_m");
    println!("payload error RMS: {h:.4} m horizontal, {v:.4} m vertical");
    assert!(h > 0.0 && h < 0.011);
    let rpm = t["metrics"]["uav1"]["rotor_rms_mean_rpm"]
        .as_float()
        .unwrap();
    assert!((rpm - 6262.0).abs() < 200.0, "rotor RMS {rpm} rpm");
}

/// Distributed == in-process, bit for bit, over 3 s (3000 lockstep ticks at 1 kHz).
#[test]
fn catenary_infinity_distributed_equals_inproc() {
    let dir = TempDir::new("payload-bit");
    // Judged from 1 s: still in the catch-up, so the tracking bounds are opened.
    let scn = scenario_variant(
        &dir,
        INF,
        "short.toml",
        &[
            ("duration = 40.0", "duration = 3.0"),
            ("catch_up = 5.0", "catch_up = 1.0"),
            ("max = 0.02 }", "max = 1.0 }"),
            ("max = 0.011 }", "max = 1.0 }"),
            ("max = 0.027 }", "max = 1.0 }"),
            ("max = 0.013 }", "max = 1.0 }"),
            ("max = 3.0 }", "max = 90.0 }"),
        ],
    );
    common::distributed_equals_inproc(scn.to_str().unwrap(), "payload-bit");
}

/// With Table 4.4's payload noise the carrier flies on what it senses: the run changes, and
/// still tracks within a few centimetres (5 cm of position noise on the payload).
#[test]
fn payload_noise_reaches_the_carrier() {
    let dir = TempDir::new("payload-noise");
    let scn = scenario_variant(
        &dir,
        INF,
        "noisy.toml",
        &[(
            "[leader]",
            "[noise]\nposition = 0.02\nvelocity = 0.01\nattitude = 0.0017\nrate = 0.0009\n\
             payload_position = 0.05\npayload_velocity = 0.01\n\n[leader]",
        )],
    );
    let out = run_inproc(&scn, &dir.join("out"), Some("20"));
    let t = read_summary(&dir.join("out"));
    let h = metric(&t, "payload_err_h_rms_m");
    println!("noisy payload error RMS {h:.4} m (exit {:?})", out.code);
    assert!(h.is_finite() && h > 0.0055 && h < 0.1, "{h}");
}

/// A carrier needs `[payload_control]`, and its values are checked.
#[test]
fn bad_payload_control_is_a_file_error() {
    let dir = TempDir::new("payload-bad");
    let p = scenario_variant(&dir, INF, "neg.toml", &[("k_x_q = 5.0", "k_x_q = -5.0")]);
    assert_check_fails(&p, "payload_control.k_x_q");
    let src = std::fs::read_to_string(&p).unwrap();
    let a = src.find("[payload_control]").unwrap();
    let b = src.find("[leader]").unwrap();
    let none = dir.write("none.toml", &format!("{}{}", &src[..a], &src[b..]));
    assert_check_fails(&none, "nodes.uav1.flight");
}
