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
