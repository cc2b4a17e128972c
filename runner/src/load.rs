//! A scenario file as every entry point loads it: `skein run`, the processes, the batch and
//! the Python extension. Beyond the file checks of `skein_core`: an analysis file is not a
//! run, a duration override, and an autopilot mission must start where the airship trims.

use skein_core::scenario::Scenario;
use skein_core::SkeinError;

/// Load the run scenario at `path`, with `duration` (s) overriding the file's.
pub fn load(path: &std::path::Path, duration: Option<f64>) -> Result<Scenario, SkeinError> {
    use skein_core::scenario_analysis::ScenarioFile;
    let fail = |m: String| Err(SkeinError::Other(m));
    let mut scn = match ScenarioFile::load(path)? {
        ScenarioFile::Run(s) => *s,
        ScenarioFile::Analysis(_) => {
            return fail(format!(
                "{}: an analysis has no world or agents; run it with `skein run`",
                path.display()
            ))
        }
    };
    if let Some(d) = duration {
        if !(d > 0.0 && d.is_finite()) {
            return fail(format!("--duration must be > 0, got {d}"));
        }
        scn.raw.duration = d;
        scn.ticks = (d / scn.raw.time.control_dt).round() as u64;
    }
    // An autopilot mission starts trimmed: a start the world's airship cannot trim at is the
    // file's error, before any process starts.
    if let Some(a) = &scn.raw.airship {
        if let Some(ap) = &a.autopilot {
            use skein_world::airship::{trimmed_state, Airship, AirshipParams};
            let model = Airship::new(AirshipParams::from_spec(&a.model), false)
                .map_err(|e| SkeinError::Other(e.to_string()))?;
            if let Err(e) = trimmed_state(&model, [0.0, 0.0, -50.0], 0.0, ap.initial_airspeed) {
                return fail(format!(
                    "{}: airship.autopilot.initial_airspeed = {} m/s: the airship cannot trim \
                     there: {e}",
                    path.display(),
                    ap.initial_airspeed
                ));
            }
        }
    }
    Ok(scn)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hover8() -> std::path::PathBuf {
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/demo/hover8.toml")
    }

    /// A duration override sets the tick count; a non-positive one is refused by name.
    #[test]
    fn duration_overrides_the_file() {
        let scn = load(&hover8(), Some(2.0)).unwrap();
        assert_eq!(scn.raw.duration, 2.0);
        assert_eq!(scn.ticks, (2.0 / scn.raw.time.control_dt).round() as u64);
        let e = load(&hover8(), Some(0.0)).unwrap_err().to_string();
        assert!(e.contains("--duration must be > 0"), "{e}");
    }
}
