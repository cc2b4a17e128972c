//! Terrain: the ground's height under a horizontal position, flat or a height field read from
//! a file. NED throughout: `ground_z` is the ground's z (so −height), and a body penetrates
//! where its z exceeds it. Contact uses the vertical normal; slopes matter through the height
//! only (gentle terrain, as a search area is).
//!
//! Height-field file (TOML):
//! ```toml
//! origin = [0.0, 0.0]     # NED x, y of sample (0, 0), m
//! spacing = 5.0           # m between samples, both axes
//! heights = [[0.0, 0.5], [1.0, 2.0]]   # rows along x, columns along y, m above z = 0
//! ```
//! Between samples the height is bilinear; outside the grid it is the nearest edge's.

use std::path::Path;

use serde::Deserialize;

/// A file or parameter the terrain cannot be built from.
#[derive(Debug, thiserror::Error)]
pub enum TerrainError {
    #[error("{path}: {msg}")]
    File { path: String, msg: String },
}

/// The ground surface.
#[derive(Debug, Clone, PartialEq)]
pub enum Terrain {
    /// A level ground at `height` m above z = 0.
    Flat {
        height: f64,
    },
    HeightField(HeightField),
}

impl Default for Terrain {
    fn default() -> Self {
        Terrain::Flat { height: 0.0 }
    }
}

impl Terrain {
    /// Ground z (NED, m) under (x, y).
    #[inline]
    pub fn ground_z(&self, x: f64, y: f64) -> f64 {
        match self {
            Terrain::Flat { height } => -height,
            Terrain::HeightField(h) => -h.height(x, y),
        }
    }

    /// Height of a point at NED z above the ground under (x, y), m.
    #[inline]
    pub fn height_above(&self, x: f64, y: f64, z: f64) -> f64 {
        self.ground_z(x, y) - z
    }
}

/// A regular grid of heights.
#[derive(Debug, Clone, PartialEq)]
pub struct HeightField {
    origin: [f64; 2],
    spacing: f64,
    nx: usize,
    ny: usize,
    /// Row-major, `nx × ny`.
    h: Vec<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct HeightFieldFile {
    origin: [f64; 2],
    spacing: f64,
    heights: Vec<Vec<f64>>,
}

impl HeightField {
    /// A grid with rows along x and columns along y.
    pub fn new(origin: [f64; 2], spacing: f64, rows: &[Vec<f64>]) -> Result<Self, String> {
        if !(spacing.is_finite() && spacing > 0.0) {
            return Err(format!("spacing must be positive, got {spacing}"));
        }
        if origin.iter().any(|v| !v.is_finite()) {
            return Err("origin must be finite".into());
        }
        let nx = rows.len();
        let ny = rows.first().map_or(0, Vec::len);
        if nx < 2 || ny < 2 {
            return Err(format!("heights must be at least 2 × 2, got {nx} × {ny}"));
        }
        let mut h = Vec::with_capacity(nx * ny);
        for (i, r) in rows.iter().enumerate() {
            if r.len() != ny {
                return Err(format!(
                    "heights row {i} has {} values, row 0 has {ny}",
                    r.len()
                ));
            }
            if let Some(j) = r.iter().position(|v| !v.is_finite()) {
                return Err(format!("heights[{i}][{j}] is not finite"));
            }
            h.extend_from_slice(r);
        }
        Ok(Self {
            origin,
            spacing,
            nx,
            ny,
            h,
        })
    }

    /// From a scenario's loaded `[world] terrain` grid.
    pub fn from_grid(g: &skein_core::scenario::TerrainGrid) -> Result<Self, String> {
        Self::new(g.origin, g.spacing, &g.heights)
    }

    /// Read a height-field file; errors name the file and what is wrong with it.
    pub fn from_file(path: &Path) -> Result<Self, TerrainError> {
        let err = |msg: String| TerrainError::File {
            path: path.display().to_string(),
            msg,
        };
        let text = std::fs::read_to_string(path).map_err(|e| err(e.to_string()))?;
        let f: HeightFieldFile = toml::from_str(&text).map_err(|e| err(e.to_string()))?;
        Self::new(f.origin, f.spacing, &f.heights).map_err(err)
    }

    /// Bilinear height at (x, y), clamped to the grid's edges, m.
    pub fn height(&self, x: f64, y: f64) -> f64 {
        let gx = ((x - self.origin[0]) / self.spacing).clamp(0.0, (self.nx - 1) as f64);
        let gy = ((y - self.origin[1]) / self.spacing).clamp(0.0, (self.ny - 1) as f64);
        let (i, j) = (
            (gx as usize).min(self.nx - 2),
            (gy as usize).min(self.ny - 2),
        );
        let (fx, fy) = (gx - i as f64, gy - j as f64);
        let at = |a: usize, b: usize| self.h[a * self.ny + b];
        let h0 = at(i, j) * (1.0 - fy) + at(i, j + 1) * fy;
        let h1 = at(i + 1, j) * (1.0 - fy) + at(i + 1, j + 1) * fy;
        h0 * (1.0 - fx) + h1 * fx
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flat_ground_is_at_its_height() {
        let t = Terrain::Flat { height: 2.0 };
        assert_eq!(t.ground_z(10.0, -3.0), -2.0);
        assert_eq!(t.height_above(0.0, 0.0, -12.0), 10.0);
        assert_eq!(Terrain::default().ground_z(1.0, 1.0), 0.0);
    }

    #[test]
    fn height_field_is_bilinear_and_exact_at_samples() {
        let rows = vec![vec![0.0, 1.0, 2.0], vec![4.0, 5.0, 6.0]];
        let h = HeightField::new([10.0, 20.0], 5.0, &rows).unwrap();
        for (i, r) in rows.iter().enumerate() {
            for (j, v) in r.iter().enumerate() {
                assert_eq!(h.height(10.0 + 5.0 * i as f64, 20.0 + 5.0 * j as f64), *v);
            }
        }
        // Midway between all four of the first cell's corners: their mean.
        assert!((h.height(12.5, 22.5) - 2.5).abs() < 1e-12);
        // A plane (h = 4 gx + gy) is reproduced exactly anywhere inside.
        assert!((h.height(11.0, 27.0) - (4.0 * 0.2 + 1.4)).abs() < 1e-12);
        // Outside the grid: the nearest edge.
        assert_eq!(h.height(-100.0, 20.0), 0.0);
        assert_eq!(h.height(100.0, 100.0), 6.0);
    }

    #[test]
    fn bad_height_fields_are_errors() {
        assert!(HeightField::new([0.0, 0.0], 0.0, &[vec![0.0; 2], vec![0.0; 2]]).is_err());
        assert!(HeightField::new([0.0, 0.0], 1.0, &[vec![0.0; 2]]).is_err());
        assert!(HeightField::new([0.0, 0.0], 1.0, &[vec![0.0; 2], vec![0.0; 3]]).is_err());
        let e = HeightField::new([0.0, 0.0], 1.0, &[vec![0.0, f64::NAN], vec![0.0; 2]]);
        assert!(e.unwrap_err().contains("heights[0][1]"));
        let dir = std::env::temp_dir().join(format!("skein-terrain-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("bad.toml");
        std::fs::write(
            &p,
            "origin = [0.0, 0.0]\nspacing = -1.0\nheights = [[0.0, 0.0], [0.0, 0.0]]\n",
        )
        .unwrap();
        let msg = HeightField::from_file(&p).unwrap_err().to_string();
        assert!(msg.contains("bad.toml") && msg.contains("spacing"), "{msg}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
