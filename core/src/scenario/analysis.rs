//! The analysis section of the scenario schema: a file with `[analysis]` describes a study
//! that needs no vehicles and no clock, such as the N-link cable against the analytical
//! catenary (dissertation §2.1.1.1, Fig. 2.6). `skein run` runs it in the `skein` process and
//! writes the same outputs as a run. [`ScenarioFile::load`] reads either kind of file; every
//! error names the file, the line and the field.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::{RuleSpec, Scenario};
use crate::error::FileError;
use crate::locate::line_of;
use crate::topology::toml_error;

/// A scenario file: a run (world, agents, leader) or an analysis.
#[derive(Debug, Clone)]
pub enum ScenarioFile {
    Run(Box<Scenario>),
    Analysis(Analysis),
}

impl ScenarioFile {
    /// Load a file of the one schema: an `[analysis]` section makes it an analysis.
    pub fn load(path: &Path) -> Result<Self, FileError> {
        let src = crate::locate::read_source(path)?;
        Self::parse(&src, path)
    }

    /// [`ScenarioFile::load`] of `src` as if read from `path` (which relative references
    /// resolve against).
    pub fn parse(src: &str, path: &Path) -> Result<Self, FileError> {
        let is_analysis = src
            .parse::<toml::Table>()
            .is_ok_and(|t| t.contains_key("analysis"));
        Ok(if is_analysis {
            Self::Analysis(Analysis::parse(src, path)?)
        } else {
            Self::Run(Box::new(Scenario::parse(src, path)?))
        })
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawAnalysis {
    pub name: String,
    #[serde(default)]
    pub description: String,
    pub analysis: AnalysisSpec,
    #[serde(default)]
    pub recording: AnalysisRecording,
    #[serde(default)]
    pub criteria: AnalysisCriteria,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AnalysisSpec {
    /// Gravity, m/s² (default standard gravity).
    pub gravity: Option<f64>,
    /// Cables between two fixed supports, each compared with the catenary.
    pub catenary: Vec<CatenaryCase>,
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
pub struct AnalysisRecording {
    #[serde(default = "yes")]
    pub rerun: bool,
}

impl Default for AnalysisRecording {
    fn default() -> Self {
        Self { rerun: true }
    }
}

fn yes() -> bool {
    true
}

/// `[criteria]`, as for a run: `name = { metric = "…", max | min = … }`.
#[derive(Debug, Clone, Default, Deserialize)]
pub struct AnalysisCriteria {
    #[serde(flatten)]
    pub rules: BTreeMap<String, RuleSpec>,
}

/// A validated analysis file.
#[derive(Debug, Clone)]
pub struct Analysis {
    pub raw: RawAnalysis,
    pub path: PathBuf,
    src: String,
}

impl Analysis {
    /// An error on `field` of this file.
    pub fn error(&self, field: &str, message: String) -> FileError {
        FileError {
            file: self.path.clone(),
            line: line_of(&self.src, field),
            field: field.to_string(),
            message,
        }
    }

    pub fn parse(src: &str, path: &Path) -> Result<Self, FileError> {
        let value: toml::Value = toml::from_str(src).map_err(|e| toml_error(path, src, &e))?;
        if let Some(field) = crate::locate::first_non_finite(&value, String::new()) {
            return Err(FileError {
                file: path.to_path_buf(),
                line: line_of(src, &field),
                field,
                message: "NaN or infinite number".into(),
            });
        }
        let raw: RawAnalysis = toml::from_str(src).map_err(|e| toml_error(path, src, &e))?;
        let a = Self {
            raw,
            path: path.to_path_buf(),
            src: src.to_string(),
        };
        let pos = |field: &str, v: f64| {
            if v > 0.0 {
                Ok(())
            } else {
                Err(a.error(field, format!("must be > 0, got {v}")))
            }
        };
        if let Some(g) = a.raw.analysis.gravity {
            pos("analysis.gravity", g)?;
        }
        if a.raw.analysis.catenary.is_empty() {
            return Err(a.error("analysis.catenary", "list at least one case".into()));
        }
        for (i, c) in a.raw.analysis.catenary.iter().enumerate() {
            let f = |x: &str| format!("analysis.catenary[{i}].{x}");
            pos(&f("length"), c.length)?;
            pos(&f("mass"), c.mass)?;
            if c.links.is_empty() || c.links.contains(&0) {
                return Err(a.error(&f("links"), "need link counts ≥ 1".into()));
            }
            let d: f64 = (0..3)
                .map(|k| (c.end[k] - c.start[k]).powi(2))
                .sum::<f64>()
                .sqrt();
            if d >= c.length {
                return Err(a.error(
                    &f("length"),
                    format!(
                        "length {} m cannot span the {d:.4} m between start and end",
                        c.length
                    ),
                ));
            }
        }
        for (k, c) in &a.raw.criteria.rules {
            if c.max.is_none() == c.min.is_none() {
                return Err(a.error(
                    &format!("criteria.{k}"),
                    "give exactly one of `max` or `min`".into(),
                ));
            }
        }
        Ok(a)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_name_line_and_field() {
        let src = "name = \"x\"\n\n[[analysis.catenary]]\nstart = [0.0, 0.0, 0.0]\nend = [1.0, 0.0, 0.0]\nlength = 0.5\nmass = 0.1\nlinks = [10]\n";
        let e = Analysis::parse(src, Path::new("a.toml")).unwrap_err();
        assert_eq!(e.field, "analysis.catenary[0].length");
        assert_eq!(e.line, Some(6));
        let src = "name = \"x\"\nbogus = 1\n[analysis]\ncatenary = []\n";
        let e = Analysis::parse(src, Path::new("a.toml")).unwrap_err();
        assert_eq!(e.field, "bogus");
    }
}
