//! `skein check`: validate a topology or a scenario; print Laplacian spectra (Table 4.5) and,
//! for scenarios, the eigenvalues of H* (eq. 4.10) for each topology used, rejecting gains
//! that are not Hurwitz.

use std::path::Path;

use anyhow::Result;
use skein_agent::guidance::consensus::hstar_eigenvalues;

use skein_core::topology::Topology;

fn is_scenario(path: &Path) -> bool {
    std::fs::read_to_string(path)
        .ok()
        .and_then(|s| s.parse::<toml::Table>().ok())
        .is_some_and(|t| {
            t.contains_key("vehicle")
                || t.contains_key("time")
                || t.contains_key("duration")
                || t.contains_key("analysis")
        })
}

pub fn print_topology(t: &Topology, json: bool) {
    let s = t.spectrum();
    if json {
        println!(
            "{}",
            serde_json::json!({
                "name": t.name,
                "eigenvalues": s.eigenvalues,
                "fiedler": s.fiedler,
                "vol": s.vol,
                "reachable": s.reachable,
                "lambda_min_lg": s.lambda_min_lg,
            })
        );
        return;
    }
    let edges: usize = t.in_nbrs.iter().map(Vec::len).sum();
    println!(
        "topology {} ({}): {} nodes, {} directed edges",
        t.name,
        t.file.display(),
        t.len(),
        edges
    );
    let l = t.laplacian();
    println!("Laplacian L = D - A:");
    for r in 0..l.nrows() {
        let row: Vec<String> = (0..l.ncols())
            .map(|c| format!("{:5.1}", l[(r, c)]))
            .collect();
        println!("  {:>8} [{}]", t.nodes[r], row.join(" "));
    }
    let ev: Vec<String> = s
        .eigenvalues
        .iter()
        .zip(&s.imag)
        .map(|(re, im)| {
            if *im == 0.0 {
                format!("{re:.4}")
            } else {
                format!("{re:.4}{im:+.4}i")
            }
        })
        .collect();
    println!("eigenvalues: [{}]", ev.join(", "));
    println!("fiedler (lambda2): {:.4}", s.fiedler);
    println!("VolG: {}", s.vol);
    println!("lambda_min(L+G): {:.4}", s.lambda_min_lg);
    println!("reachable from leader: {}", s.reachable);
}

pub fn run(path: &Path, json: bool) -> Result<u8> {
    if !path.exists() {
        return Err(skein_core::FileError {
            file: path.to_path_buf(),
            line: None,
            field: "-".into(),
            message: "file not found".into(),
        }
        .into());
    }
    let is_terrain = std::fs::read_to_string(path)
        .ok()
        .and_then(|s| s.parse::<toml::Table>().ok())
        .is_some_and(|t| t.contains_key("heights"));
    if is_terrain {
        let g = skein_core::scenario::TerrainGrid::load(path)?;
        let (lo, hi) = g.height_range();
        println!(
            "terrain {}: valid, {} x {} points every {} m, heights {lo:.2} … {hi:.2} m",
            path.display(),
            g.heights.len(),
            g.heights[0].len(),
            g.spacing
        );
        return Ok(0);
    }
    if !is_scenario(path) {
        let t = Topology::load(path)?;
        print_topology(&t, json);
        return Ok(0);
    }
    let scn = match skein_core::scenario_analysis::ScenarioFile::load(path)? {
        skein_core::scenario_analysis::ScenarioFile::Run(s) => *s,
        skein_core::scenario_analysis::ScenarioFile::Analysis(a) => {
            let n = a.raw.analysis.catenary.len();
            println!("analysis {}: valid ({n} catenary cases)", a.raw.name);
            return Ok(0);
        }
    };
    let consensus = (0..scn.n_agents()).any(|i| {
        scn.kinds[i] == skein_core::scenario::VehicleKind::Multirotor
            && scn.flights[i] == skein_core::scenario::FlightKind::Default
    });
    if !consensus {
        // No consensus gains to check: the airship flies its own mission, an open-loop cable
        // vehicle its constant thrust.
        if json {
            println!(
                "{}",
                serde_json::json!({ "scenario": scn.raw.name, "valid": true })
            );
        } else {
            println!(
                "scenario {} ({}): no consensus flown, {} ticks of {} s, {} physics substeps: valid",
                scn.raw.name,
                path.display(),
                scn.ticks,
                scn.raw.time.control_dt,
                scn.substeps
            );
        }
        return Ok(0);
    }
    let (kx, kv) = (scn.raw.control.k_x, scn.raw.control.k_v);
    let mut ok = true;
    let mut out = Vec::new();
    for (name, t) in scn.topologies() {
        let ev = hstar_eigenvalues(&t.laplacian_pinned(), kx, kv);
        let max_re = ev.iter().map(|e| e.0).fold(f64::NEG_INFINITY, f64::max);
        let hurwitz = max_re < 0.0;
        ok &= hurwitz;
        out.push((name, t, ev, max_re, hurwitz));
    }
    if json {
        let v: Vec<_> = out
            .iter()
            .map(|(name, t, ev, max_re, h)| {
                let s = t.spectrum();
                serde_json::json!({
                    "topology": name, "eigenvalues": s.eigenvalues, "fiedler": s.fiedler, "vol": s.vol,
                    "reachable": s.reachable, "lambda_min_lg": s.lambda_min_lg,
                    "hstar": ev.iter().map(|e| [e.0, e.1]).collect::<Vec<_>>(), "hstar_max_re": max_re, "hurwitz": h,
                })
            })
            .collect();
        println!(
            "{}",
            serde_json::json!({ "scenario": scn.raw.name, "valid": ok, "topologies": v })
        );
    } else {
        println!(
            "scenario {} ({}): {} agents, {} ticks of {} s, {} physics substeps, k_x = {kx}, k_v = {kv}",
            scn.raw.name,
            path.display(),
            scn.n_agents(),
            scn.ticks,
            scn.raw.time.control_dt,
            scn.substeps
        );
        for (_, t, ev, max_re, h) in &out {
            print_topology(t, false);
            let list: Vec<String> = ev
                .iter()
                .map(|e| format!("{:.4}{:+.4}i", e.0, e.1))
                .collect();
            println!("H* eigenvalues (eq. 4.10): [{}]", list.join(", "));
            println!(
                "H* max real part: {max_re:.4} -> {}",
                if *h { "Hurwitz" } else { "NOT Hurwitz" }
            );
            println!();
        }
    }
    if !ok {
        let line = std::fs::read_to_string(path)
            .ok()
            .and_then(|s| skein_core::locate::line_of(&s, "control.k_x"));
        return Err(skein_core::FileError {
            file: path.to_path_buf(),
            line,
            field: "control.k_x".into(),
            message: format!(
                "gains k_x = {kx}, k_v = {kv} do not make H* Hurwitz for every topology"
            ),
        }
        .into());
    }
    Ok(0)
}
