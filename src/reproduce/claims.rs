//! The claims file (`docs/reproduction/claims.toml`): what `skein reproduce` runs (runs,
//! batches, topology studies), what it claims about them, which figures it shows; and the
//! checks made before anything runs (every shipped scenario covered, every claim and overlay
//! reading a run the file makes).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use serde::Deserialize;

use super::judge::claim_runs;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClaimsFile {
    #[serde(default)]
    pub runs: Vec<RunSpec>,
    #[serde(default)]
    pub batches: Vec<BatchSpec>,
    #[serde(default)]
    pub studies: Vec<StudySpec>,
    #[serde(default)]
    pub claims: Vec<Claim>,
    #[serde(default)]
    pub figures: Vec<FigureSpec>,
    /// Runs drawn together after they ran (`skein plot <first> <others…>`).
    #[serde(default)]
    pub overlays: Vec<Overlay>,
    /// Shipped `.toml` files under `scenarios/` that are not runs, with why.
    #[serde(default)]
    pub not_runs: BTreeMap<String, String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSpec {
    pub name: String,
    pub scenario: PathBuf,
    /// Flight time with --quick, s.
    pub quick_duration: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BatchSpec {
    pub name: String,
    pub scenario: PathBuf,
    /// Runs (default: the scenario's `[batch] runs`).
    pub runs: Option<usize>,
    pub quick_runs: usize,
    pub quick_duration: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudySpec {
    pub name: String,
    /// One scenario per case; the case is named by the file's stem.
    pub scenarios: Vec<PathBuf>,
    pub seeds: u64,
    pub quick_seeds: u64,
    pub quick_duration: f64,
    /// What the study shows, written for the last full report (rendered under its table).
    #[serde(default)]
    pub conclusion: String,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Claim {
    pub id: String,
    pub section: String,
    #[serde(default)]
    pub figure: String,
    /// What the dissertation says.
    pub says: String,
    /// The condition on the runs' metrics that the claim means.
    pub holds: String,
    /// Why Skein disagrees, shown when the condition fails.
    #[serde(default)]
    pub reason: String,
    /// How the condition reads the claim, shown in the row.
    #[serde(default)]
    pub note: String,
    /// A figure, relative to the report folder (`runs/<run>/plots/<file>.png`).
    #[serde(default)]
    pub plot: String,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Overlay {
    pub runs: Vec<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FigureSpec {
    pub number: String,
    pub caption: String,
    /// What the dissertation's figure shows.
    pub shows: String,
    /// Skein's figure, relative to the report folder.
    pub png: String,
}

/// The claims file at `path` and the repository root its paths are relative to (two levels
/// above it).
pub fn load(path: &Path) -> Result<(ClaimsFile, PathBuf)> {
    let src = std::fs::read_to_string(path)
        .with_context(|| format!("reading the claims file {}", path.display()))?;
    let cf: ClaimsFile = toml::from_str(&src)
        .map_err(|e| anyhow::anyhow!("{}: {}", path.display(), e.to_string().trim_end()))?;
    let root = path
        .parent()
        .and_then(Path::parent)
        .and_then(Path::parent)
        .map(Path::to_path_buf)
        .unwrap_or_default();
    let root = if root.as_os_str().is_empty() {
        PathBuf::from(".")
    } else {
        root
    };
    Ok((cf, root))
}

/// Every claim and overlay reads runs that the file makes (`path` names it in errors).
pub fn check_references(cf: &ClaimsFile, path: &Path) -> Result<()> {
    let mut names: Vec<&str> = cf.runs.iter().map(|r| r.name.as_str()).collect();
    names.extend(cf.batches.iter().map(|b| b.name.as_str()));
    names.extend(cf.studies.iter().map(|s| s.name.as_str()));
    for c in &cf.claims {
        for r in claim_runs(&c.holds) {
            if !names.contains(&r.as_str()) {
                bail!(
                    "{}: claim {:?} reads run {r:?}, which the file does not run",
                    path.display(),
                    c.id
                );
            }
        }
    }
    for o in &cf.overlays {
        if let Some(r) = o.runs.iter().find(|r| !names.contains(&r.as_str())) {
            bail!("{}: overlay of unknown run {r:?}", path.display());
        }
    }
    Ok(())
}

/// Every shipped scenario is run (or listed as not a run, with why).
pub fn check_coverage(cf: &ClaimsFile, root: &Path) -> Result<()> {
    let mut listed: Vec<PathBuf> = cf.runs.iter().map(|r| r.scenario.clone()).collect();
    listed.extend(cf.batches.iter().map(|b| b.scenario.clone()));
    listed.extend(cf.studies.iter().flat_map(|s| s.scenarios.iter().cloned()));
    let mut missing = Vec::new();
    let dir = root.join("scenarios");
    for f in toml_files(&dir)? {
        let rel = f.strip_prefix(root).unwrap_or(&f).to_path_buf();
        let key = rel.display().to_string();
        if !listed.contains(&rel) && !cf.not_runs.contains_key(&key) {
            missing.push(key);
        }
    }
    if !missing.is_empty() {
        bail!(
            "the claims file runs no [[runs]], [[batches]] or [[studies]] entry for {missing:?} \
             (list a file that is not a scenario under [not_runs] with why)"
        );
    }
    Ok(())
}

fn toml_files(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut v = Vec::new();
    for e in std::fs::read_dir(dir).with_context(|| format!("reading {}", dir.display()))? {
        let p = e?.path();
        if p.is_dir() {
            v.extend(toml_files(&p)?);
        } else if p.extension().is_some_and(|x| x == "toml") {
            v.push(p);
        }
    }
    v.sort();
    Ok(v)
}
