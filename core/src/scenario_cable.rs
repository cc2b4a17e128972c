//! Cable scenario files (`scenarios/cable/*.toml`, top-level `kind = "cable"`): the N-link
//! cable against the catenary, and the open-loop slung-load systems integrated by the Lie-group
//! variational integrator and RK4 side by side (dissertation §2.1.1–2.1.3, §2.2.3).
//!
//! `CableScenario::load` validates everything before anything runs; every error names the
//! file, the line and the field.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize;

use crate::error::FileError;
use crate::locate::line_of;
use crate::topology::toml_error;

/// True when the file's top-level `kind` is `"cable"`.
pub fn is_cable_file(path: &Path) -> bool {
    std::fs::read_to_string(path)
        .ok()
        .and_then(|s| s.parse::<toml::Table>().ok())
        .is_some_and(|t| t.get("kind").and_then(|k| k.as_str()) == Some("cable"))
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawCableScenario {
    /// Must be `"cable"`.
    pub kind: String,
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// `catenary`, `slung`, `coop_point` or `coop_rigid`.
    pub model: String,
    /// Simulated duration, s (dynamic models).
    #[serde(default)]
    pub duration: f64,
    /// Physics step h, s (dynamic models).
    #[serde(default)]
    pub h: f64,
    /// Integrators run side by side: any of `vi`, `rk4`.
    #[serde(default)]
    pub integrators: Vec<String>,
    /// Time between metrics rows, s (default 0.01).
    #[serde(default = "default_sample")]
    pub sample_dt: f64,
    /// Control tick, s (default 0.01): each vehicle's agent gets its sensed view and answers
    /// once per tick; the world holds the command over the tick's `control_dt / h` physics
    /// substeps. A whole multiple of `h`.
    #[serde(default = "default_sample")]
    pub control_dt: f64,
    /// Lockstep: how long the world waits for an agent's command before holding the last one
    /// and no longer waiting for it, s (default 2).
    #[serde(default = "default_agent_timeout")]
    pub agent_timeout: f64,
    /// Gravity, m/s² (default standard gravity).
    pub gravity: Option<f64>,
    #[serde(default)]
    pub vi: ViSpec,
    #[serde(default)]
    pub catenary: Vec<CatenaryCase>,
    pub vehicles: Option<VehiclesSpec>,
    pub cable: Option<CableRaw>,
    pub payload: Option<PayloadSpec>,
    pub initial: Option<InitialSpec>,
    #[serde(default)]
    pub divergence: DivergenceSpec,
    #[serde(default)]
    pub recording: CableRecording,
    /// `name = { metric = "...", max = x }` or `{ metric = "...", min = x }`.
    #[serde(default)]
    pub criteria: BTreeMap<String, CriterionSpec>,
}

fn default_sample() -> f64 {
    0.01
}
fn default_agent_timeout() -> f64 {
    2.0
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ViSpec {
    /// Relative Newton tolerance (default 1e-12).
    #[serde(default = "default_tol")]
    pub tol: f64,
    /// Newton iteration cap (default 25).
    #[serde(default = "default_iter")]
    pub max_iter: usize,
}

impl Default for ViSpec {
    fn default() -> Self {
        Self {
            tol: default_tol(),
            max_iter: default_iter(),
        }
    }
}

fn default_tol() -> f64 {
    1e-12
}
fn default_iter() -> usize {
    25
}

/// One boundary-value case: a cable between two fixed points.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CatenaryCase {
    /// Start support, NED, m.
    pub start: [f64; 3],
    /// End support, NED, m.
    pub end: [f64; 3],
    /// Cable length, m.
    pub length: f64,
    /// Cable mass, kg.
    pub mass: f64,
    /// Link counts N to compare.
    pub links: Vec<usize>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehiclesSpec {
    /// Number of multi-rotors m.
    pub count: usize,
    /// m_Q, kg.
    pub mass: f64,
    /// Principal inertia diag(J_Q), kg m².
    pub inertia: [f64; 3],
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CableRaw {
    /// Links per cable n.
    pub links: usize,
    /// Cable length, m.
    pub length: f64,
    /// Mass per link m_i, kg.
    pub link_mass: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PayloadSpec {
    /// m_P, kg.
    pub mass: f64,
    /// Principal inertia diag(J_P), kg m² (rigid payload only).
    pub inertia: Option<[f64; 3]>,
    /// Plate side, m (rigid payload; cables at the corners).
    pub side: Option<f64>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialSpec {
    /// Cable elevation above the horizontal, degrees.
    pub elevation_deg: f64,
    /// Payload position, NED, m.
    #[serde(default)]
    pub payload_position: [f64; 3],
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DivergenceSpec {
    /// A run counts as diverged once max |‖q‖ − 1| exceeds this (it keeps running).
    #[serde(default = "default_qdiv")]
    pub q_norm: f64,
    /// … or once the relative energy error exceeds this.
    #[serde(default = "default_ediv")]
    pub energy_rel: f64,
    /// … or once the payload has moved this far horizontally from its start, m (for the
    /// symmetric cooperative case, whose payload can only move vertically).
    pub payload_horizontal: Option<f64>,
}

impl Default for DivergenceSpec {
    fn default() -> Self {
        Self {
            q_norm: default_qdiv(),
            energy_rel: default_ediv(),
            payload_horizontal: None,
        }
    }
}

fn default_qdiv() -> f64 {
    1e-5
}
fn default_ediv() -> f64 {
    1e-2
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CableRecording {
    /// Write recording.rrd.
    #[serde(default = "yes")]
    pub rerun: bool,
    /// Time between logged frames, s.
    #[serde(default = "default_frame")]
    pub frame_dt: f64,
}

impl Default for CableRecording {
    fn default() -> Self {
        Self {
            rerun: true,
            frame_dt: default_frame(),
        }
    }
}

fn yes() -> bool {
    true
}
fn default_frame() -> f64 {
    0.05
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CriterionSpec {
    pub metric: String,
    pub max: Option<f64>,
    pub min: Option<f64>,
}

/// The model kinds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CableModel {
    Catenary,
    Slung,
    CoopPoint,
    CoopRigid,
}

/// A validated cable scenario.
#[derive(Debug, Clone)]
pub struct CableScenario {
    pub raw: RawCableScenario,
    pub model: CableModel,
    pub path: std::path::PathBuf,
    src: String,
}

impl CableScenario {
    pub fn load(path: &Path) -> Result<Self, FileError> {
        let src = crate::locate::read_source(path)?;
        Self::parse(&src, path)
    }

    /// Vehicle ids (`uav1`, `uav2`, …): one agent process each; none for the catenary.
    pub fn vehicle_ids(&self) -> Vec<String> {
        if self.model == CableModel::Catenary {
            return Vec::new();
        }
        let n = self.raw.vehicles.as_ref().map_or(0, |v| v.count);
        (1..=n).map(|i| format!("uav{i}")).collect()
    }

    /// Physics substeps per control tick.
    pub fn substeps(&self) -> u64 {
        ((self.raw.control_dt / self.raw.h).round() as u64).max(1)
    }

    /// A located error for `field`.
    pub fn error(&self, field: &str, message: String) -> FileError {
        FileError {
            file: self.path.clone(),
            line: line_of(&self.src, field),
            field: field.to_string(),
            message,
        }
    }

    pub fn parse(src: &str, path: &Path) -> Result<Self, FileError> {
        let err = |field: &str, message: String| FileError {
            file: path.to_path_buf(),
            line: line_of(src, field),
            field: field.to_string(),
            message,
        };
        let value: toml::Value = toml::from_str(src).map_err(|e| toml_error(path, src, &e))?;
        if let Some(field) = crate::locate::first_non_finite(&value, String::new()) {
            return Err(err(&field, "NaN or infinite number".into()));
        }
        let raw: RawCableScenario = toml::from_str(src).map_err(|e| toml_error(path, src, &e))?;
        if raw.kind != "cable" {
            return Err(err(
                "kind",
                format!("expected \"cable\", got {:?}", raw.kind),
            ));
        }
        let pos = |field: &str, v: f64| -> Result<(), FileError> {
            if v > 0.0 {
                Ok(())
            } else {
                Err(err(field, format!("must be > 0, got {v}")))
            }
        };
        let model = match raw.model.as_str() {
            "catenary" => CableModel::Catenary,
            "slung" => CableModel::Slung,
            "coop_point" => CableModel::CoopPoint,
            "coop_rigid" => CableModel::CoopRigid,
            other => {
                return Err(err(
                    "model",
                    format!(
                        "unknown model {other:?}; known: catenary, slung, coop_point, coop_rigid"
                    ),
                ))
            }
        };
        pos("sample_dt", raw.sample_dt)?;
        if let Some(g) = raw.gravity {
            pos("gravity", g)?;
        }
        if model == CableModel::Catenary {
            if raw.catenary.is_empty() {
                return Err(err(
                    "catenary",
                    "a catenary scenario needs [[catenary]] cases".into(),
                ));
            }
            for (i, c) in raw.catenary.iter().enumerate() {
                pos(&format!("catenary[{i}].length"), c.length)?;
                pos(&format!("catenary[{i}].mass"), c.mass)?;
                if c.links.is_empty() || c.links.contains(&0) {
                    return Err(err(
                        &format!("catenary[{i}].links"),
                        "need link counts ≥ 1".into(),
                    ));
                }
                let d: f64 = (0..3)
                    .map(|k| (c.end[k] - c.start[k]).powi(2))
                    .sum::<f64>()
                    .sqrt();
                if d >= c.length {
                    return Err(err(
                        &format!("catenary[{i}].length"),
                        format!(
                            "length {} m cannot span the {d:.4} m between start and end",
                            c.length
                        ),
                    ));
                }
            }
        } else {
            pos("duration", raw.duration)?;
            pos("h", raw.h)?;
            if raw.integrators.is_empty() {
                return Err(err(
                    "integrators",
                    "list at least one of \"vi\", \"rk4\"".into(),
                ));
            }
            for (i, name) in raw.integrators.iter().enumerate() {
                if name != "vi" && name != "rk4" {
                    return Err(err(
                        &format!("integrators[{i}]"),
                        format!("unknown integrator {name:?}; known: vi, rk4"),
                    ));
                }
            }
            pos("control_dt", raw.control_dt)?;
            pos("agent_timeout", raw.agent_timeout)?;
            let sub = raw.control_dt / raw.h;
            if sub.round() < 1.0 || (sub - sub.round()).abs() > 1e-6 * sub {
                return Err(err(
                    "control_dt",
                    format!(
                        "must be a whole multiple of h = {} s, got {} s",
                        raw.h, raw.control_dt
                    ),
                ));
            }
            pos("vi.tol", raw.vi.tol)?;
            if raw.vi.max_iter == 0 {
                return Err(err("vi.max_iter", "must be ≥ 1".into()));
            }
            let Some(v) = &raw.vehicles else {
                return Err(err("vehicles", "missing [vehicles]".into()));
            };
            if v.count == 0 || (model == CableModel::Slung && v.count != 1) {
                return Err(err(
                    "vehicles.count",
                    "slung needs 1 vehicle, the others ≥ 1".into(),
                ));
            }
            pos("vehicles.mass", v.mass)?;
            for (k, jk) in v.inertia.iter().enumerate() {
                pos(&format!("vehicles.inertia[{k}]"), *jk)?;
            }
            let Some(c) = &raw.cable else {
                return Err(err("cable", "missing [cable]".into()));
            };
            if c.links == 0 {
                return Err(err("cable.links", "must be ≥ 1".into()));
            }
            pos("cable.length", c.length)?;
            pos("cable.link_mass", c.link_mass)?;
            let Some(p) = &raw.payload else {
                return Err(err("payload", "missing [payload]".into()));
            };
            pos("payload.mass", p.mass)?;
            if model == CableModel::CoopRigid {
                let Some(j) = p.inertia else {
                    return Err(err(
                        "payload.inertia",
                        "a rigid payload needs its inertia".into(),
                    ));
                };
                for (k, jk) in j.iter().enumerate() {
                    pos(&format!("payload.inertia[{k}]"), *jk)?;
                }
                pos("payload.side", p.side.unwrap_or(0.0))?;
            }
            if raw.initial.is_none() {
                return Err(err("initial", "missing [initial]".into()));
            }
            pos("divergence.q_norm", raw.divergence.q_norm)?;
            pos("divergence.energy_rel", raw.divergence.energy_rel)?;
            if let Some(d) = raw.divergence.payload_horizontal {
                pos("divergence.payload_horizontal", d)?;
            }
            pos("recording.frame_dt", raw.recording.frame_dt)?;
        }
        for (k, c) in &raw.criteria {
            if c.max.is_none() == c.min.is_none() {
                return Err(err(
                    &format!("criteria.{k}"),
                    "give exactly one of `max` or `min`".into(),
                ));
            }
        }
        Ok(Self {
            raw,
            model,
            path: path.to_path_buf(),
            src: src.to_string(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_name_line_and_field() {
        let src = "kind = \"cable\"\nname = \"x\"\nmodel = \"slung\"\nduration = 1.0\nh = 0.001\nintegrators = [\"vi\", \"euler\"]\n";
        let e = CableScenario::parse(src, Path::new("a.toml")).unwrap_err();
        assert_eq!(e.field, "integrators[1]");
        assert_eq!(e.line, Some(6));
        let src = "kind = \"cable\"\nname = \"x\"\nmodel = \"catenary\"\n\n[[catenary]]\nstart = [0.0, 0.0, 0.0]\nend = [1.0, 0.0, 0.0]\nlength = 0.5\nmass = 0.1\nlinks = [10]\n";
        let e = CableScenario::parse(src, Path::new("a.toml")).unwrap_err();
        assert_eq!(e.field, "catenary[0].length");
        assert_eq!(e.line, Some(8));
        let src = "kind = \"cable\"\nname = \"x\"\nmodel = \"catenary\"\nbogus = 1\n";
        let e = CableScenario::parse(src, Path::new("a.toml")).unwrap_err();
        assert_eq!(e.field, "bogus");
    }
}
