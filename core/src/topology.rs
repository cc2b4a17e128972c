//! Communication graph files (`topologies/*.toml`): nodes, directed edges j→i with weights
//! a_ij, pinning gains g_i; the Laplacian L = D − A and its spectrum (dissertation §4.2.2,
//! Table 4.5).

use std::collections::{BTreeMap, HashMap, HashSet, VecDeque};
use std::path::{Path, PathBuf};

use nalgebra::DMatrix;
use serde::Deserialize;

use crate::error::FileError;
use crate::locate::line_of;
use crate::msg::MAX_AGENTS;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTopology {
    name: Option<String>,
    #[serde(default)]
    undirected: bool,
    nodes: Vec<String>,
    #[serde(default)]
    pinned: BTreeMap<String, f64>,
    #[serde(default)]
    edges: Vec<RawEdge>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawEdge {
    from: String,
    to: String,
    weight: Option<f64>,
}

/// A validated communication graph.
#[derive(Debug, Clone, PartialEq)]
pub struct Topology {
    pub name: String,
    pub file: PathBuf,
    pub undirected: bool,
    /// Agent ids in file order; an agent's index is its position here.
    pub nodes: Vec<String>,
    /// Pinning gain g_i per node (0 when not pinned).
    pub pin: Vec<f64>,
    /// In-neighbours of each node: `(j, a_ij)`, sorted by j, meaning i hears j.
    pub in_nbrs: Vec<Vec<(usize, f64)>>,
}

/// Spectral summary printed by `skein check`.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Spectrum {
    /// Laplacian eigenvalues, ascending by real part (real parts).
    pub eigenvalues: Vec<f64>,
    /// Imaginary parts, all zero for an undirected graph.
    pub imag: Vec<f64>,
    /// Algebraic connectivity λ2 (real part).
    pub fiedler: f64,
    /// VolG = Σ d_i.
    pub vol: f64,
    pub reachable: bool,
    /// Smallest eigenvalue of L + G (real part): the pinned convergence rate.
    pub lambda_min_lg: f64,
}

impl Topology {
    /// Read and validate a topology file.
    pub fn load(path: &Path) -> Result<Self, FileError> {
        let src = crate::locate::read_source(path)?;
        Self::parse(&src, path)
    }

    /// Parse and validate topology text; `path` is used in errors.
    pub fn parse(src: &str, path: &Path) -> Result<Self, FileError> {
        let err = |field: &str, message: String| FileError {
            file: path.to_path_buf(),
            line: line_of(src, field),
            field: field.to_string(),
            message,
        };
        if src.trim().is_empty() {
            return Err(err("nodes", "file is empty".into()));
        }
        let raw: RawTopology = toml::from_str(src).map_err(|e| toml_error(path, src, &e))?;
        if raw.nodes.is_empty() {
            return Err(err("nodes", "no nodes".into()));
        }
        if raw.nodes.len() > MAX_AGENTS {
            return Err(err("nodes", format!("at most {MAX_AGENTS} nodes")));
        }
        let mut index = HashMap::new();
        for (i, n) in raw.nodes.iter().enumerate() {
            if n.is_empty()
                || !n
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
            {
                return Err(err(
                    &format!("nodes[{i}]"),
                    format!("bad node id {n:?}: use [A-Za-z0-9_-]"),
                ));
            }
            if n == "leader" || n == "world" {
                return Err(err(
                    &format!("nodes[{i}]"),
                    format!("node id {n:?} is reserved"),
                ));
            }
            if index.insert(n.as_str(), i).is_some() {
                return Err(err(&format!("nodes[{i}]"), format!("duplicate node {n:?}")));
            }
        }
        let n = raw.nodes.len();
        let mut pin = vec![0.0; n];
        for (id, g) in &raw.pinned {
            let field = format!("pinned.{id}");
            let Some(&i) = index.get(id.as_str()) else {
                return Err(err(&field, format!("unknown node {id:?}")));
            };
            if !g.is_finite() || *g <= 0.0 {
                return Err(err(
                    &field,
                    format!("pinning gain must be finite and > 0, got {g}"),
                ));
            }
            pin[i] = *g;
        }
        if pin.iter().all(|&g| g == 0.0) {
            return Err(err(
                "pinned",
                "no pinned node: at least one node must hear the leader".into(),
            ));
        }
        let mut in_nbrs: Vec<Vec<(usize, f64)>> = vec![Vec::new(); n];
        let mut seen = HashSet::new();
        for (k, e) in raw.edges.iter().enumerate() {
            let f = |s: &str| format!("edges[{k}].{s}");
            let Some(&j) = index.get(e.from.as_str()) else {
                return Err(err(&f("from"), format!("unknown node {:?}", e.from)));
            };
            let Some(&i) = index.get(e.to.as_str()) else {
                return Err(err(&f("to"), format!("unknown node {:?}", e.to)));
            };
            if i == j {
                return Err(err(&f("to"), format!("self-loop on {:?}", e.to)));
            }
            let w = e.weight.unwrap_or(1.0);
            if !w.is_finite() || w <= 0.0 {
                return Err(err(
                    &f("weight"),
                    format!("weight must be finite and > 0, got {w}"),
                ));
            }
            let mut add = |i: usize, j: usize| -> Result<(), FileError> {
                if !seen.insert((i, j)) {
                    return Err(err(
                        &f("to"),
                        format!("duplicate edge {} -> {}", raw.nodes[j], raw.nodes[i]),
                    ));
                }
                in_nbrs[i].push((j, w));
                Ok(())
            };
            add(i, j)?;
            if raw.undirected {
                add(j, i)?;
            }
        }
        for l in &mut in_nbrs {
            l.sort_by_key(|&(j, _)| j);
        }
        let topo = Topology {
            name: raw.name.unwrap_or_else(|| {
                path.file_stem()
                    .map_or("topology".into(), |s| s.to_string_lossy().into_owned())
            }),
            file: path.to_path_buf(),
            undirected: raw.undirected,
            nodes: raw.nodes,
            pin,
            in_nbrs,
        };
        if let Some(i) = topo.unreachable().first() {
            let id = &topo.nodes[*i];
            return Err(err(
                "edges",
                format!(
                    "node {id:?} cannot be reached from the leader (no path from a pinned node)"
                ),
            ));
        }
        Ok(topo)
    }

    /// The same graph on other labels: agent i takes the place of node `slot[i]`, so agent i
    /// hears agent j when node `slot[i]` hears node `slot[j]`. The spectrum is unchanged.
    pub fn relabelled(&self, slot: &[usize]) -> Self {
        let n = self.len();
        let mut agent_at = vec![0; n];
        for (i, &s) in slot.iter().enumerate() {
            agent_at[s] = i;
        }
        let mut t = self.clone();
        for (i, &si) in slot.iter().enumerate() {
            let mut l: Vec<(usize, f64)> = self.in_nbrs[si]
                .iter()
                .map(|&(sj, w)| (agent_at[sj], w))
                .collect();
            l.sort_by_key(|&(j, _)| j);
            t.in_nbrs[i] = l;
            t.pin[i] = self.pin[si];
        }
        t
    }

    pub fn len(&self) -> usize {
        self.nodes.len()
    }
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }
    pub fn index_of(&self, id: &str) -> Option<usize> {
        self.nodes.iter().position(|n| n == id)
    }

    /// Nodes not reachable from any pinned node along j→i edges.
    pub fn unreachable(&self) -> Vec<usize> {
        let n = self.len();
        let mut out_nbrs = vec![Vec::new(); n];
        for (i, l) in self.in_nbrs.iter().enumerate() {
            for &(j, _) in l {
                out_nbrs[j].push(i);
            }
        }
        let mut seen = vec![false; n];
        let mut q: VecDeque<usize> = (0..n).filter(|&i| self.pin[i] > 0.0).collect();
        for &i in &q {
            seen[i] = true;
        }
        while let Some(j) = q.pop_front() {
            for &i in &out_nbrs[j] {
                if !seen[i] {
                    seen[i] = true;
                    q.push_back(i);
                }
            }
        }
        (0..n).filter(|&i| !seen[i]).collect()
    }

    /// Adjacency A with A[i][j] = a_ij (i hears j).
    pub fn adjacency(&self) -> DMatrix<f64> {
        let n = self.len();
        let mut a = DMatrix::zeros(n, n);
        for (i, l) in self.in_nbrs.iter().enumerate() {
            for &(j, w) in l {
                a[(i, j)] = w;
            }
        }
        a
    }

    /// Laplacian L = D − A with D the in-degrees.
    pub fn laplacian(&self) -> DMatrix<f64> {
        let a = self.adjacency();
        let d = DMatrix::from_diagonal(&nalgebra::DVector::from_iterator(
            self.len(),
            a.row_iter().map(|r| r.sum()),
        ));
        d - a
    }

    /// L + G with G = diag(g_i).
    pub fn laplacian_pinned(&self) -> DMatrix<f64> {
        let mut m = self.laplacian();
        for i in 0..self.len() {
            m[(i, i)] += self.pin[i];
        }
        m
    }

    pub fn spectrum(&self) -> Spectrum {
        let (re, im) = eigenvalues(&self.laplacian());
        let (re_lg, _) = eigenvalues(&self.laplacian_pinned());
        Spectrum {
            fiedler: re.get(1).copied().unwrap_or(0.0),
            vol: self.in_nbrs.iter().flatten().map(|&(_, w)| w).sum(),
            reachable: self.unreachable().is_empty(),
            lambda_min_lg: re_lg.first().copied().unwrap_or(0.0),
            eigenvalues: re,
            imag: im,
        }
    }
}

/// Eigenvalues of a real square matrix, sorted ascending by real part: `(re, im)`.
/// Symmetric matrices use the symmetric solver; others the real Schur form.
pub fn eigenvalues(m: &DMatrix<f64>) -> (Vec<f64>, Vec<f64>) {
    let symmetric = (m - m.transpose()).amax() < 1e-12;
    let mut ev: Vec<(f64, f64)> = if symmetric {
        m.clone()
            .symmetric_eigen()
            .eigenvalues
            .iter()
            .map(|&x| (x, 0.0))
            .collect()
    } else {
        // Capped iterations: nalgebra's default Schur loop can stall on repeated spectra.
        match nalgebra::Schur::try_new(m.clone(), 1e-14, 100_000) {
            Some(s) => s
                .complex_eigenvalues()
                .iter()
                .map(|c| (c.re, c.im))
                .collect(),
            None => vec![(f64::NAN, f64::NAN); m.nrows()],
        }
    };
    ev.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    // Clean −0 and rounding dust so printing is stable.
    let clean = |x: f64| if x.abs() < 1e-12 { 0.0 } else { x };
    (
        ev.iter().map(|e| clean(e.0)).collect(),
        ev.iter().map(|e| clean(e.1)).collect(),
    )
}

/// Turn a toml/serde error into a located [`FileError`].
pub fn toml_error(path: &Path, src: &str, e: &toml::de::Error) -> FileError {
    let line = e
        .span()
        .map(|s| crate::locate::offset_to_line(src, s.start));
    let msg = e.message().to_string();
    // serde messages name the field for missing/unknown ones; otherwise take the key on that line.
    let field = field_from_message(&msg)
        .or_else(|| e.span().and_then(|s| key_before(src, s.start)))
        .or_else(|| line.and_then(|l| key_on_line(src, l)))
        .unwrap_or_else(|| "-".into());
    // An empty key (`"" = 1`) is named as written.
    let field = if field.is_empty() {
        "\"\"".into()
    } else {
        field
    };
    FileError {
        file: path.to_path_buf(),
        line,
        field,
        message: msg,
    }
}

fn field_from_message(msg: &str) -> Option<String> {
    for pat in ["missing field `", "unknown field `", "duplicate key `"] {
        if let Some(rest) = msg.split(pat).nth(1) {
            return rest.split('`').next().map(str::to_string);
        }
    }
    None
}

/// The key whose value starts at or after `offset` on the same line: the text before the
/// last `=` preceding it, after any `{`, `,` or `[`.
fn key_before(src: &str, offset: usize) -> Option<String> {
    let offset = offset.min(src.len());
    let start = src[..offset].rfind('\n').map_or(0, |p| p + 1);
    let head = &src[start..offset];
    let eq = head.rfind('=')?;
    let key = head[..eq].rsplit(['{', ',', '[']).next()?.trim();
    (!key.is_empty() && !key.contains(char::is_whitespace))
        .then(|| key.trim_matches('"').to_string())
}

fn key_on_line(src: &str, line: usize) -> Option<String> {
    let l = src.lines().nth(line.checked_sub(1)?)?;
    let key = l
        .split('=')
        .next()?
        .trim()
        .trim_start_matches('[')
        .trim_end_matches(']')
        .trim();
    (!key.is_empty()).then(|| key.to_string())
}

/// Eigenvalues of H* (eq. 4.10) for L + G, as `(re, im)` pairs.
///
/// H* = [[0, I], [−k_x M, −k_v M]] with M = L + G is block-triangularised by M's eigenvectors,
/// so each eigenvalue μ of M gives the two roots of s² + k_v μ s + k_x μ = 0 (complex μ for
/// directed graphs). This is exact and avoids an iterative 2N×2N eigen-solve, which stalls on
/// the highly repeated spectra of graphs such as K8.
pub fn hstar_eigenvalues(lg: &DMatrix<f64>, k_x: f64, k_v: f64) -> Vec<(f64, f64)> {
    use nalgebra::Complex;
    let (re, im) = eigenvalues(lg);
    let mut ev = Vec::with_capacity(2 * re.len());
    for (r, i) in re.iter().zip(&im) {
        let mu = Complex::new(*r, *i);
        let b = mu * k_v;
        let c = mu * k_x;
        let disc = (b * b - c * 4.0).sqrt();
        for s in [(-b - disc) * 0.5, (-b + disc) * 0.5] {
            ev.push((s.re, s.im));
        }
    }
    ev.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    ev
}

impl Topology {
    /// The slowest decay rate of H* (eq. 4.10) on this graph with gains k_x, k_v: the
    /// smallest −Re(s) over its eigenvalues, 1/s. The formation's error decays no faster than
    /// e^(−σ t), so c/σ is the time its slowest mode needs to shrink by e^c.
    pub fn slowest_decay(&self, k_x: f64, k_v: f64) -> f64 {
        hstar_eigenvalues(&self.laplacian_pinned(), k_x, k_v)
            .iter()
            .map(|&(re, _)| -re)
            .fold(f64::INFINITY, f64::min)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relabelling_keeps_the_spectrum_and_moves_edges() {
        let src = "nodes = [\"a\", \"b\", \"c\", \"d\"]\npinned = { a = 1.0 }\nundirected = true\nedges = [ { from = \"a\", to = \"b\" }, { from = \"b\", to = \"c\" }, { from = \"c\", to = \"d\" } ]\n";
        let t = Topology::parse(src, Path::new("p4.toml")).unwrap();
        let r = t.relabelled(&[0, 3, 1, 2]);
        let (a, b) = (t.spectrum(), r.spectrum());
        for (x, y) in a.eigenvalues.iter().zip(&b.eigenvalues) {
            assert!((x - y).abs() < 1e-12);
        }
        // Agent 1 now sits at node d (slot 3), whose only neighbour is node c = agent 3.
        assert_eq!(r.in_nbrs[1], vec![(3, 1.0)]);
        assert_eq!(r.pin[0], 1.0);
    }
}
