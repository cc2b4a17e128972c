//! `[world]`: what the world does with a lost agent, ground contact, and the terrain
//! height-field file (its own schema, [`TerrainGrid`]).

use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::Ctx;
use crate::error::FileError;
use crate::locate::line_of;
use crate::topology::toml_error;

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LossPolicy {
    #[default]
    MotorsOff,
    HoldLast,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldSpec {
    #[serde(default)]
    pub on_agent_loss: LossPolicy,
    /// Ground contact (flat at z = 0 NED unless `terrain` is given).
    #[serde(default = "yes")]
    pub ground: bool,
    /// A height-field file (relative to the scenario): the ground's height over a grid (see
    /// [`TerrainGrid`]).
    #[serde(default)]
    pub terrain: Option<PathBuf>,
}

/// A height-field file: `origin = [x, y]` (NED m of sample (0, 0)), `spacing` (m), and
/// `heights` (rows along x, columns along y, m above z = 0); bilinear in between.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TerrainGrid {
    pub origin: [f64; 2],
    pub spacing: f64,
    pub heights: Vec<Vec<f64>>,
}

impl TerrainGrid {
    /// Lowest and highest height, m.
    pub fn height_range(&self) -> (f64, f64) {
        self.heights
            .iter()
            .flatten()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |a, &h| {
                (a.0.min(h), a.1.max(h))
            })
    }

    /// Read and validate a height-field file; errors name the file, line and field.
    pub fn load(path: &Path) -> Result<Self, FileError> {
        let src = crate::locate::read_source(path)?;
        Self::parse(&src, path)
    }

    /// [`TerrainGrid::load`] of `src` as if read from `path`.
    pub fn parse(src: &str, path: &Path) -> Result<Self, FileError> {
        let g: Self = toml::from_str(src).map_err(|e| toml_error(path, src, &e))?;
        let err = |field: &str, message: String| FileError {
            file: path.to_path_buf(),
            line: line_of(src, field),
            field: field.to_string(),
            message,
        };
        if let Some(k) = g.origin.iter().position(|v| !v.is_finite()) {
            return Err(err("origin", format!("origin[{k}] is not finite")));
        }
        if !(g.spacing.is_finite() && g.spacing > 0.0) {
            return Err(err("spacing", format!("must be > 0, got {}", g.spacing)));
        }
        let ny = g.heights.first().map_or(0, Vec::len);
        if g.heights.len() < 2 || ny < 2 {
            return Err(err("heights", "need at least 2 × 2 samples".into()));
        }
        for (i, r) in g.heights.iter().enumerate() {
            if r.len() != ny {
                return Err(err(
                    "heights",
                    format!("row {i} has {} values, row 0 has {ny}", r.len()),
                ));
            }
            if let Some(j) = r.iter().position(|v| !v.is_finite()) {
                return Err(err("heights", format!("heights[{i}][{j}] is not finite")));
            }
        }
        Ok(g)
    }
}

impl Default for WorldSpec {
    fn default() -> Self {
        Self {
            on_agent_loss: LossPolicy::MotorsOff,
            ground: true,
            terrain: None,
        }
    }
}

fn yes() -> bool {
    true
}

impl WorldSpec {
    /// `terrain`, loaded and checked (relative to the scenario).
    pub(super) fn load_terrain(&self, cx: &Ctx) -> Result<Option<TerrainGrid>, FileError> {
        let Some(rel) = &self.terrain else {
            return Ok(None);
        };
        let p = cx.dir().join(rel);
        if !p.is_file() {
            return Err(cx.err(
                "world.terrain",
                format!("terrain file {} not found (or not a file)", p.display()),
            ));
        }
        Ok(Some(TerrainGrid::load(&p)?))
    }
}
