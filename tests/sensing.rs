//! On-board sensors and the estimator (`[sensing] model = "sensors"`): hover8 on RTK and on
//! SBAS GNSS passes with a consistent filter, and the distributed run equals the in-process
//! one bit for bit with the new sensors.

mod common;

use common::{heavy_lock, metric, read_summary};

#[test]
fn hover8_on_sensors_distributed_equals_inproc_and_the_filter_is_consistent() {
    let _g = heavy_lock();
    for scn in [
        "scenarios/demo/hover8-rtk.toml",
        "scenarios/demo/hover8-gnss.toml",
    ] {
        let (a, _b, _) = common::distributed_equals_inproc(scn, "sensors");
        let s = read_summary(a.path());
        let inside = metric(&s, "nees_inside_95_fraction");
        assert!(inside >= 0.9, "{scn}: NEES inside its 95% bounds {inside}");
        assert!(metric(&s, "min_final_altitude_all") > 8.0);
        // The agents saw measurements, never the truth: their estimate has an error.
        assert!(metric(&s, "estimate_pos_rms_m") > 0.0);
    }
}

/// Zero-mean noise does not sag the formation: with the shipped truth+white noise hover8's
/// lowest vehicle ends within 2 cm of its 10 m slot. The mechanism, shown by switching the
/// acceleration command's low-pass off: the noise then costs over 5 cm of altitude.
#[test]
fn zero_mean_noise_does_not_sag_the_hover() {
    let _g = heavy_lock();
    let d = common::TempDir::new("noise-bias");
    let o = common::run_inproc(
        &common::root().join("scenarios/demo/hover8.toml"),
        d.path(),
        None,
    );
    assert_eq!(o.code, Some(0), "{}", o.describe());
    let alt = metric(&read_summary(d.path()), "min_final_altitude");
    assert!(10.0 - alt < 0.02, "filtered: sag {:.3} m", 10.0 - alt);
    let p = common::scenario_variant(
        &d,
        "scenarios/demo/hover8.toml",
        "unfiltered.toml",
        &[("[control]\n", "[control]\nacc_filter_tau = 0.0\n")],
    );
    let u = common::TempDir::new("noise-bias-off");
    let _ = common::run_inproc(&p, u.path(), None);
    let alt_u = metric(&read_summary(u.path()), "min_final_altitude");
    assert!(10.0 - alt_u > 0.05, "unfiltered: sag {:.3} m", 10.0 - alt_u);
}
