//! Laplacian spectra: the shipped 8-agent topologies against dissertation Table 4.5, an
//! independent cyclic-Jacobi eigen-solver on random weighted graphs, closed forms for paths,
//! cycles and complete graphs, and the trace identity for directed graphs (SPEC §2, §9).

#![allow(clippy::needless_range_loop)] // Jacobi sweeps read clearer with indices.

mod common;

use std::path::PathBuf;
use std::sync::mpsc;
use std::time::Duration;

use common::{run, TempDir};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use skein_core::topology::{Spectrum, Topology};

const REFERENCE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/tests/data/laplacian-spectra.toml"
);
const SHIPPED: [&str; 5] = ["line", "circle", "triangle", "square", "full"];

fn topo_path(name: &str) -> PathBuf {
    common::root()
        .join("topologies")
        .join(format!("{name}.toml"))
}

fn reference() -> toml::Table {
    let text = std::fs::read_to_string(REFERENCE).expect("read reference spectra");
    text.parse().expect("parse reference spectra")
}

fn ref_entry(r: &toml::Table, name: &str) -> (Vec<f64>, f64) {
    let t = r[name]
        .as_table()
        .unwrap_or_else(|| panic!("[{name}] in reference"));
    let num = |v: &toml::Value| v.as_float().or(v.as_integer().map(|i| i as f64)).unwrap();
    let ev = t["eigenvalues"]
        .as_array()
        .unwrap()
        .iter()
        .map(num)
        .collect();
    (ev, num(&t["vol"]))
}

fn assert_close(what: &str, got: &[f64], want: &[f64], tol: f64) {
    assert_eq!(got.len(), want.len(), "{what}: {got:?} vs {want:?}");
    for (k, (a, b)) in got.iter().zip(want).enumerate() {
        assert!(
            (a - b).abs() < tol,
            "{what}: eigenvalue {k}: got {a}, want {b} (tol {tol})\n got {got:?}\nwant {want:?}"
        );
    }
}

/// `Topology::spectrum`, failing instead of hanging when the eigen-solver does not converge.
fn spectrum_bounded(t: &Topology) -> Spectrum {
    let (tx, rx) = mpsc::channel();
    let t2 = t.clone();
    std::thread::spawn(move || {
        let _ = tx.send(t2.spectrum());
    });
    rx.recv_timeout(Duration::from_secs(10))
        .unwrap_or_else(|_| {
            panic!(
                "Topology::spectrum did not return within 10 s for {}",
                t.name
            )
        })
}

#[test]
fn shipped_topologies_match_table_4_5() {
    let r = reference();
    for name in SHIPPED {
        let t = Topology::load(&topo_path(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(t.len(), 8, "{name}: 8 nodes");
        assert!(t.undirected, "{name}: undirected");
        assert_eq!(t.pin[0], 1.0, "{name}: uav1 pinned");
        assert!(
            t.pin[1..].iter().all(|&g| g == 0.0),
            "{name}: only uav1 pinned"
        );
        let (want, vol) = ref_entry(&r, name);
        let s = spectrum_bounded(&t);
        assert_close(name, &s.eigenvalues, &want, 5e-5);
        assert!(s.imag.iter().all(|&x| x == 0.0), "{name}: real spectrum");
        assert!((s.vol - vol).abs() < 5e-5, "{name}: vol {} vs {vol}", s.vol);
        assert!((s.fiedler - want[1]).abs() < 5e-5, "{name}: fiedler");
        assert!(s.reachable, "{name}: reachable");
    }
}

#[test]
fn check_json_reports_spectrum() {
    let r = reference();
    for name in SHIPPED {
        let rel = format!("topologies/{name}.toml");
        let o = run(&["check", &rel, "--json"], Duration::from_secs(20));
        assert_eq!(
            o.code,
            Some(0),
            "skein check {rel} --json: {}",
            o.describe()
        );
        let line = o
            .stdout
            .lines()
            .find(|l| l.trim_start().starts_with('{'))
            .unwrap_or_else(|| panic!("no JSON object in stdout: {}", o.describe()));
        let v: serde_json::Value = serde_json::from_str(line).expect("valid JSON");
        let (want, vol) = ref_entry(&r, name);
        let ev: Vec<f64> = v["eigenvalues"]
            .as_array()
            .expect("eigenvalues array")
            .iter()
            .map(|x| x.as_f64().expect("number"))
            .collect();
        assert_close(&format!("{name} (json)"), &ev, &want, 5e-5);
        assert!(
            (v["fiedler"].as_f64().unwrap() - want[1]).abs() < 5e-5,
            "{name} fiedler"
        );
        assert!(
            (v["vol"].as_f64().unwrap() - vol).abs() < 5e-5,
            "{name} vol"
        );
        assert_eq!(
            v["reachable"],
            serde_json::Value::Bool(true),
            "{name} reachable"
        );
    }
}

#[test]
fn check_text_output_for_topology() {
    let o = run(&["check", "topologies/line.toml"], Duration::from_secs(20));
    assert_eq!(o.code, Some(0), "{}", o.describe());
    for needle in [
        "eigenvalues: [0.0000, 0.1522, 0.5858",
        "fiedler",
        "VolG: 14",
        "reachable from leader: true",
    ] {
        assert!(
            o.stdout.contains(needle),
            "missing {needle:?} in\n{}",
            o.stdout
        );
    }
}

// ---------------------------------------------------------------- independent solver

/// Cyclic Jacobi eigenvalue algorithm for a real symmetric matrix; eigenvalues ascending.
fn jacobi_eigenvalues(m: &[Vec<f64>]) -> Vec<f64> {
    let n = m.len();
    let mut a: Vec<Vec<f64>> = m.to_vec();
    for i in 0..n {
        for j in 0..n {
            assert!(
                (a[i][j] - a[j][i]).abs() < 1e-12,
                "jacobi needs a symmetric matrix"
            );
        }
    }
    let off = |a: &Vec<Vec<f64>>| -> f64 {
        let mut s = 0.0;
        for i in 0..n {
            for j in 0..n {
                if i != j {
                    s += a[i][j] * a[i][j];
                }
            }
        }
        s.sqrt()
    };
    let scale = a
        .iter()
        .flatten()
        .map(|x| x.abs())
        .fold(0.0, f64::max)
        .max(1.0);
    for _sweep in 0..100 {
        if off(&a) < 1e-15 * scale {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                let apq = a[p][q];
                if apq.abs() < 1e-300 {
                    continue;
                }
                // Rotation that zeroes a[p][q] (Golub & Van Loan, Alg. 8.4.1).
                let theta = (a[q][q] - a[p][p]) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..n {
                    let (akp, akq) = (a[k][p], a[k][q]);
                    a[k][p] = c * akp - s * akq;
                    a[k][q] = s * akp + c * akq;
                }
                for k in 0..n {
                    let (apk, aqk) = (a[p][k], a[q][k]);
                    a[p][k] = c * apk - s * aqk;
                    a[q][k] = s * apk + c * aqk;
                }
            }
        }
    }
    assert!(off(&a) < 1e-12 * scale, "jacobi did not converge");
    let mut ev: Vec<f64> = (0..n).map(|i| a[i][i]).collect();
    ev.sort_by(f64::total_cmp);
    ev
}

#[test]
fn jacobi_self_test() {
    // [[2,1],[1,2]] has eigenvalues 1 and 3; diag stays put.
    assert_close(
        "2x2",
        &jacobi_eigenvalues(&[vec![2.0, 1.0], vec![1.0, 2.0]]),
        &[1.0, 3.0],
        1e-14,
    );
    let d = vec![
        vec![3.0, 0.0, 0.0],
        vec![0.0, -1.0, 0.0],
        vec![0.0, 0.0, 2.0],
    ];
    assert_close("diag", &jacobi_eigenvalues(&d), &[-1.0, 2.0, 3.0], 1e-14);
}

/// An edge j → i (i hears j) with weight.
struct Edge {
    from: usize,
    to: usize,
    w: f64,
}

fn node(i: usize) -> String {
    format!("n{i}")
}

/// Topology TOML in the schema of `topologies/full.toml`; weights printed round-trip exact.
fn topo_toml(name: &str, n: usize, undirected: bool, pinned: &[usize], edges: &[Edge]) -> String {
    let nodes: Vec<String> = (0..n).map(|i| format!("\"{}\"", node(i))).collect();
    let pins: Vec<String> = pinned
        .iter()
        .map(|&i| format!("{} = 1.0", node(i)))
        .collect();
    let mut s = format!(
        "name = \"{name}\"\nundirected = {undirected}\nnodes = [{}]\npinned = {{ {} }}\nedges = [\n",
        nodes.join(", "),
        pins.join(", ")
    );
    for e in edges {
        s.push_str(&format!(
            "  {{ from = \"{}\", to = \"{}\", weight = {:?} }},\n",
            node(e.from),
            node(e.to),
            e.w
        ));
    }
    s.push_str("]\n");
    s
}

fn load_written(dir: &TempDir, name: &str, text: &str) -> Topology {
    let p = dir.write(&format!("{name}.toml"), text);
    Topology::load(&p).unwrap_or_else(|e| panic!("{name}: {e}\n{text}"))
}

/// Laplacian built by hand from the edge list (undirected: each edge both ways).
fn laplacian(n: usize, undirected: bool, edges: &[Edge]) -> Vec<Vec<f64>> {
    let mut l = vec![vec![0.0; n]; n];
    let mut add = |i: usize, j: usize, w: f64| {
        l[i][j] -= w;
        l[i][i] += w;
    };
    for e in edges {
        add(e.to, e.from, e.w);
        if undirected {
            add(e.from, e.to, e.w);
        }
    }
    l
}

/// Random connected undirected weighted graph: a random spanning tree plus extra edges.
fn random_graph(rng: &mut ChaCha8Rng, n: usize, p_extra: f64) -> Vec<Edge> {
    let mut edges = Vec::new();
    let mut has = std::collections::HashSet::new();
    for i in 1..n {
        let j = rng.random_range(0..i);
        has.insert((j.min(i), j.max(i)));
        edges.push(Edge {
            from: j,
            to: i,
            w: rng.random_range(0.1..5.0),
        });
    }
    for i in 0..n {
        for j in i + 1..n {
            if !has.contains(&(i, j)) && rng.random_bool(p_extra) {
                // Random orientation in the file: undirected = true makes it symmetric anyway.
                let (from, to) = if rng.random_bool(0.5) { (i, j) } else { (j, i) };
                edges.push(Edge {
                    from,
                    to,
                    w: rng.random_range(0.1..5.0),
                });
            }
        }
    }
    edges
}

#[test]
fn random_weighted_graphs_match_jacobi() {
    let dir = TempDir::new("spectra-random");
    let cases = [
        (1u64, 2usize, 0.0),
        (2, 5, 0.5),
        (3, 8, 0.3),
        (4, 12, 0.4),
        (5, 17, 0.2),
        (6, 25, 0.6),
        (7, 40, 0.1),
    ];
    for (seed, n, p) in cases {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let edges = random_graph(&mut rng, n, p);
        let pin = rng.random_range(0..n);
        let name = format!("random{seed}");
        let t = load_written(&dir, &name, &topo_toml(&name, n, true, &[pin], &edges));
        let s = spectrum_bounded(&t);
        let want = jacobi_eigenvalues(&laplacian(n, true, &edges));
        assert_close(&name, &s.eigenvalues, &want, 1e-9);
        let vol: f64 = 2.0 * edges.iter().map(|e| e.w).sum::<f64>();
        assert!((s.vol - vol).abs() < 1e-9, "{name}: vol {} vs {vol}", s.vol);
        assert!(s.eigenvalues[0].abs() < 1e-9, "{name}: λ1 = 0");
        assert!(s.fiedler > 1e-9, "{name}: connected, so λ2 > 0");
        assert!((s.fiedler - want[1]).abs() < 1e-9, "{name}: fiedler");
        // L + G is positive definite for a connected pinned graph.
        let mut lg = laplacian(n, true, &edges);
        lg[pin][pin] += 1.0;
        let want_lg = jacobi_eigenvalues(&lg);
        assert!(
            (s.lambda_min_lg - want_lg[0]).abs() < 1e-9,
            "{name}: λmin(L+G) {} vs {}",
            s.lambda_min_lg,
            want_lg[0]
        );
        assert!(s.lambda_min_lg > 0.0, "{name}: L+G positive definite");
    }
}

#[test]
fn closed_forms_path_cycle_complete() {
    use std::f64::consts::PI;
    let dir = TempDir::new("spectra-closed");
    for n in [5usize, 12] {
        let nf = n as f64;
        let unit = |from, to| Edge { from, to, w: 1.0 };

        let path: Vec<Edge> = (1..n).map(|i| unit(i - 1, i)).collect();
        let mut want: Vec<f64> = (0..n)
            .map(|k| 2.0 - 2.0 * (PI * k as f64 / nf).cos())
            .collect();
        want.sort_by(f64::total_cmp);
        let t = load_written(
            &dir,
            &format!("path{n}"),
            &topo_toml("path", n, true, &[0], &path),
        );
        let s = spectrum_bounded(&t);
        assert_close(&format!("P{n}"), &s.eigenvalues, &want, 1e-9);
        assert!((s.vol - 2.0 * (nf - 1.0)).abs() < 1e-12);

        let cycle: Vec<Edge> = (0..n).map(|i| unit(i, (i + 1) % n)).collect();
        let mut want: Vec<f64> = (0..n)
            .map(|k| 2.0 - 2.0 * (2.0 * PI * k as f64 / nf).cos())
            .collect();
        want.sort_by(f64::total_cmp);
        let t = load_written(
            &dir,
            &format!("cycle{n}"),
            &topo_toml("cycle", n, true, &[0], &cycle),
        );
        let s = spectrum_bounded(&t);
        assert_close(&format!("C{n}"), &s.eigenvalues, &want, 1e-9);
        assert!((s.vol - 2.0 * nf).abs() < 1e-12);

        let complete: Vec<Edge> = (0..n)
            .flat_map(|i| (i + 1..n).map(move |j| unit(i, j)))
            .collect();
        let mut want = vec![nf; n];
        want[0] = 0.0;
        let t = load_written(
            &dir,
            &format!("complete{n}"),
            &topo_toml("complete", n, true, &[0], &complete),
        );
        let s = spectrum_bounded(&t);
        assert_close(&format!("K{n}"), &s.eigenvalues, &want, 1e-9);
        assert!((s.vol - nf * (nf - 1.0)).abs() < 1e-12);
    }
}

fn trace(l: &[Vec<f64>]) -> f64 {
    (0..l.len()).map(|i| l[i][i]).sum()
}

fn assert_trace_identity(name: &str, t: &Topology, n: usize, edges: &[Edge]) -> Spectrum {
    let s = spectrum_bounded(t);
    let l = laplacian(n, false, edges);
    let tr = trace(&l);
    let vol: f64 = edges.iter().map(|e| e.w).sum();
    assert!((tr - vol).abs() < 1e-12);
    assert!(
        (s.vol - vol).abs() < 1e-9,
        "{name}: vol {} vs Σw {vol}",
        s.vol
    );
    let sum: f64 = s.eigenvalues.iter().sum();
    assert!(
        (sum - tr).abs() < 1e-8,
        "{name}: Σ Re λ = {sum}, trace(L) = {tr}"
    );
    let isum: f64 = s.imag.iter().sum();
    assert!(
        isum.abs() < 1e-8,
        "{name}: imaginary parts come in conjugate pairs, Σ = {isum}"
    );
    assert!(
        s.eigenvalues.iter().any(|x| x.abs() < 1e-9),
        "{name}: L has eigenvalue 0: {:?}",
        s.eigenvalues
    );
    let mut sorted = s.eigenvalues.clone();
    sorted.sort_by(f64::total_cmp);
    assert_eq!(sorted, s.eigenvalues, "{name}: ascending by real part");
    s
}

#[test]
fn directed_graphs_trace_identity() {
    let dir = TempDir::new("spectra-directed");
    // Random directed weighted graphs, reachable from node 0 (a random out-tree from 0).
    for seed in [11u64, 12, 13] {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let n = rng.random_range(4..10);
        let mut edges = Vec::new();
        let mut has = std::collections::HashSet::new();
        for i in 1..n {
            let j = rng.random_range(0..i);
            has.insert((j, i));
            edges.push(Edge {
                from: j,
                to: i,
                w: rng.random_range(0.2..3.0),
            });
        }
        for i in 0..n {
            for j in 0..n {
                if i != j && !has.contains(&(i, j)) && rng.random_bool(0.3) {
                    edges.push(Edge {
                        from: i,
                        to: j,
                        w: rng.random_range(0.2..3.0),
                    });
                }
            }
        }
        let name = format!("directed{seed}");
        let t = load_written(&dir, &name, &topo_toml(&name, n, false, &[0], &edges));
        assert!(!t.undirected);
        assert_trace_identity(&name, &t, n, &edges);
    }
    // Directed cycle 0→1→…→5→0: eigenvalues 1 − e^{2πik/n}, complex, distinct.
    let n = 6;
    let cycle: Vec<Edge> = (0..n)
        .map(|i| Edge {
            from: i,
            to: (i + 1) % n,
            w: 1.0,
        })
        .collect();
    let t = load_written(&dir, "dcycle", &topo_toml("dcycle", n, false, &[0], &cycle));
    let s = assert_trace_identity("dcycle", &t, n, &cycle);
    let mut re: Vec<f64> = (0..n)
        .map(|k| 1.0 - (2.0 * std::f64::consts::PI * k as f64 / n as f64).cos())
        .collect();
    re.sort_by(f64::total_cmp);
    assert_close("directed C6 (real parts)", &s.eigenvalues, &re, 1e-9);
    assert!(
        s.imag.iter().any(|x| x.abs() > 0.5),
        "directed C6 has complex eigenvalues"
    );
}

#[test]
fn directed_tree_with_repeated_eigenvalues() {
    // Out-star from the pinned hub and a directed path: L is triangular in a suitable order,
    // so its eigenvalues are the in-degrees (0 and 1 repeated), and L is defective. This is
    // the case a non-symmetric QR iteration finds hardest.
    let dir = TempDir::new("spectra-defective");
    let n = 6;
    let star: Vec<Edge> = (1..n)
        .map(|i| Edge {
            from: 0,
            to: i,
            w: 1.0,
        })
        .collect();
    let t = load_written(&dir, "dstar", &topo_toml("dstar", n, false, &[0], &star));
    let s = assert_trace_identity("dstar", &t, n, &star);
    assert_close(
        "directed star",
        &s.eigenvalues,
        &[0.0, 1.0, 1.0, 1.0, 1.0, 1.0],
        1e-6,
    );
    let path: Vec<Edge> = (1..n)
        .map(|i| Edge {
            from: i - 1,
            to: i,
            w: 2.0,
        })
        .collect();
    let t = load_written(&dir, "dpath", &topo_toml("dpath", n, false, &[0], &path));
    let s = assert_trace_identity("dpath", &t, n, &path);
    // Defective (a single Jordan block for eigenvalue 2): the computed eigenvalues are only
    // accurate to about eps^(1/5), so compare loosely.
    assert_close(
        "directed path",
        &s.eigenvalues,
        &[0.0, 2.0, 2.0, 2.0, 2.0, 2.0],
        1e-2,
    );
}

/// The spectrum is a property of the graph, not of the file: shuffling the edge list and
/// writing every undirected edge in the other orientation must not change it.
#[test]
fn spectrum_independent_of_edge_order() {
    let dir = TempDir::new("spectra-order");
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    let n = 10;
    let mut edges = random_graph(&mut rng, n, 0.4);
    let a = load_written(&dir, "a", &topo_toml("a", n, true, &[3], &edges));
    edges.reverse();
    for e in &mut edges {
        std::mem::swap(&mut e.from, &mut e.to);
    }
    let b = load_written(&dir, "b", &topo_toml("b", n, true, &[3], &edges));
    assert_close(
        "reordered",
        &spectrum_bounded(&b).eigenvalues,
        &spectrum_bounded(&a).eigenvalues,
        1e-12,
    );
    assert_eq!(a.in_nbrs, b.in_nbrs, "same in-neighbour lists");
}

/// `skein check <scenario> --json` prints, per topology, the eigenvalues of H* (eq. 4.10).
/// With H* = [[0, I], [−k_x (L+G), −k_v (L+G)]] they are the roots of
/// s² + k_v μ s + k_x μ = 0 for every eigenvalue μ of L + G (Jacobi here), and for a pinned
/// undirected graph they are all in the open left half-plane.
#[test]
fn check_scenario_hstar_for_every_shipped_topology() {
    let src = std::fs::read_to_string(common::root().join("scenarios/demo/hover8.toml")).unwrap();
    let scn: toml::Table = src.parse().unwrap();
    let kx = scn["control"]["k_x"].as_float().unwrap();
    let kv = scn["control"]["k_v"].as_float().unwrap();
    let rel = "file = \"../../topologies/full.toml\"";
    assert!(src.contains(rel));
    let dir = TempDir::new("spectra-hstar");
    let mut failures = Vec::new();
    for name in SHIPPED {
        let tp = topo_path(name);
        let p = dir.write(
            &format!("hover8-{name}.toml"),
            &src.replace(rel, &format!("file = \"{}\"", tp.display())),
        );
        let o = run(
            &["check", &p.display().to_string(), "--json"],
            Duration::from_secs(10),
        );
        if o.code != Some(0) {
            failures.push(format!("{name}: {}", o.describe()));
            continue;
        }
        let line = o
            .stdout
            .lines()
            .find(|l| l.starts_with('{'))
            .expect("JSON line");
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        assert_eq!(v["valid"], serde_json::Value::Bool(true), "{name}: {line}");
        let t = &v["topologies"][0];
        assert_eq!(t["hurwitz"], serde_json::Value::Bool(true), "{name}");
        let got: Vec<(f64, f64)> = t["hstar"]
            .as_array()
            .unwrap()
            .iter()
            .map(|e| (e[0].as_f64().unwrap(), e[1].as_f64().unwrap()))
            .collect();
        let topo = Topology::load(&tp).unwrap();
        let lg: Vec<Vec<f64>> = {
            let m = topo.laplacian_pinned();
            (0..m.nrows())
                .map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect())
                .collect()
        };
        let mut want: Vec<(f64, f64)> = Vec::new();
        for mu in jacobi_eigenvalues(&lg) {
            let (b, c) = (kv * mu, kx * mu);
            let disc = b * b - 4.0 * c;
            if disc < 0.0 {
                want.push((-b / 2.0, (-disc).sqrt() / 2.0));
                want.push((-b / 2.0, -(-disc).sqrt() / 2.0));
            } else {
                want.push(((-b - disc.sqrt()) / 2.0, 0.0));
                want.push(((-b + disc.sqrt()) / 2.0, 0.0));
            }
        }
        assert_eq!(got.len(), want.len(), "{name}: H* is 2n x 2n");
        let key = |v: &mut Vec<(f64, f64)>| {
            v.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)))
        };
        key(&mut want);
        // Compare as multisets with a tolerance: match each wanted root to a distinct got root.
        let mut used = vec![false; got.len()];
        for w in &want {
            let k = (0..got.len())
                .filter(|&k| !used[k])
                .min_by(|&a, &b| {
                    let d = |g: (f64, f64)| (g.0 - w.0).hypot(g.1 - w.1);
                    d(got[a]).total_cmp(&d(got[b]))
                })
                .unwrap();
            let d = (got[k].0 - w.0).hypot(got[k].1 - w.1);
            assert!(
                d < 1e-6,
                "{name}: H* root {w:?} not found (nearest {:?})\n got {got:?}",
                got[k]
            );
            used[k] = true;
        }
        let max_re = t["hstar_max_re"].as_f64().unwrap();
        assert!(
            max_re < 0.0
                && (max_re - want.iter().map(|w| w.0).fold(f64::MIN, f64::max)).abs() < 1e-6
        );
    }
    assert!(
        failures.is_empty(),
        "skein check on a valid scenario failed:\n{}",
        failures.join("\n")
    );
}
