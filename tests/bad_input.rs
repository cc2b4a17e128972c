//! Bad input: `skein check` and `skein run` reject broken topology and scenario files with exit
//! code 2, naming the file, the line and the field (SPEC §9), without panicking and before any
//! process starts.

mod common;

use std::path::Path;
use std::time::Duration;

use common::{run, TempDir};

const T: Duration = Duration::from_secs(30);

/// What the error must point at: a line and the field's last path segment. Several
/// alternatives are accepted where more than one location is defensible.
struct Want {
    /// (line, leaf field name) alternatives; empty = the line may be unknown (`?`).
    at: Vec<(usize, &'static str)>,
    /// A word the message must contain (lower-case match), if any.
    says: Option<&'static str>,
}

fn at(line: usize, field: &'static str) -> Want {
    Want {
        at: vec![(line, field)],
        says: None,
    }
}

/// 1-based number of the first line whose trimmed text starts with `prefix`.
fn line_no(text: &str, prefix: &str) -> usize {
    text.lines()
        .position(|l| l.trim_start().starts_with(prefix))
        .unwrap_or_else(|| panic!("no line starting with {prefix:?} in\n{text}"))
        + 1
}

/// The `field `…`` part of the error message.
fn field_of(stderr: &str) -> Option<&str> {
    let rest = stderr.split("field `").nth(1)?;
    rest.split('`').next()
}

/// `field` is `leaf` or a dotted path ending in it; a trailing `[i]` index is ignored
/// (`wind.velocity[1]` matches `velocity`).
fn field_matches(field: &str, leaf: &str) -> bool {
    let f = field.split('[').next().unwrap_or(field);
    let f = if field.ends_with(']') { f } else { field };
    f == leaf || f.ends_with(&format!(".{leaf}"))
}

fn assert_rejected(cmd: &str, path: &Path, o: &common::Out, want: &Want) {
    let p = path.display().to_string();
    let ctx = || format!("`skein {cmd} {p}`: {}", o.describe());
    assert!(!o.timed_out, "timed out: {}", ctx());
    assert_eq!(o.code, Some(2), "exit code: {}", ctx());
    assert!(!o.stderr.contains("panicked"), "panicked: {}", ctx());
    assert!(!o.stderr.contains("RUST_BACKTRACE"), "panicked: {}", ctx());
    assert!(
        o.stderr.contains(&p),
        "stderr does not name the file: {}",
        ctx()
    );
    if let Some(word) = want.says {
        assert!(
            o.stderr.to_lowercase().contains(word),
            "stderr does not say {word:?}: {}",
            ctx()
        );
    }
    if want.at.is_empty() {
        return;
    }
    let field = field_of(&o.stderr).unwrap_or_else(|| panic!("no field named: {}", ctx()));
    let ok = want.at.iter().any(|&(line, leaf)| {
        o.stderr.contains(&format!("{p}:{line}:")) && field_matches(field, leaf)
    });
    assert!(
        ok,
        "expected one of {:?} as `{p}:<line>:` + field, got field `{field}`: {}",
        want.at,
        ctx()
    );
}

fn check_rejects(path: &Path, want: &Want) {
    let o = run(&["check", &path.display().to_string()], T);
    assert_rejected("check", path, &o, want);
}

fn run_rejects(path: &Path, want: &Want) {
    let out = TempDir::new("badrun-out");
    let o = run(
        &[
            "run",
            &path.display().to_string(),
            "--inproc",
            "--no-plots",
            "--no-recording",
            "--out",
            &out.path().display().to_string(),
        ],
        T,
    );
    assert_rejected("run", path, &o, want);
    for f in ["summary.toml", "metrics.csv", "processes.toml"] {
        assert!(!out.join(f).exists(), "run wrote {f} for a bad input");
    }
}

// ------------------------------------------------------------------ topology files

fn topo(dir: &TempDir, name: &str, text: &str) -> std::path::PathBuf {
    dir.write(&format!("{name}.toml"), text)
}

const HEAD: &str =
    "name = \"bad\"\nundirected = true\nnodes = [\"a\", \"b\", \"c\"]\npinned = { a = 1.0 }\n";

#[test]
fn topology_unknown_node_in_edge() {
    let d = TempDir::new("bad-topo");
    let text = format!("{HEAD}edges = [\n  {{ from = \"a\", to = \"b\" }},\n  {{ from = \"b\", to = \"zz\" }},\n]\n");
    let p = topo(&d, "unknown_node", &text);
    check_rejects(
        &p,
        &Want {
            says: Some("zz"),
            ..at(7, "to")
        },
    );
    let text = format!("{HEAD}edges = [\n  {{ from = \"a\", to = \"b\" }},\n  {{ from = \"qq\", to = \"c\" }},\n]\n");
    let p = topo(&d, "unknown_from", &text);
    check_rejects(
        &p,
        &Want {
            says: Some("qq"),
            ..at(7, "from")
        },
    );
}

#[test]
fn topology_self_loop() {
    let d = TempDir::new("bad-topo");
    let text = format!("{HEAD}edges = [\n  {{ from = \"a\", to = \"b\" }},\n  {{ from = \"b\", to = \"c\" }},\n  {{ from = \"c\", to = \"c\" }},\n]\n");
    let p = topo(&d, "self_loop", &text);
    check_rejects(
        &p,
        &Want {
            says: Some("self"),
            at: vec![(8, "to"), (8, "from")],
        },
    );
}

#[test]
fn topology_duplicate_edge() {
    let d = TempDir::new("bad-topo");
    // Directed: the same edge twice.
    let text = "name = \"bad\"\nundirected = false\nnodes = [\"a\", \"b\", \"c\"]\npinned = { a = 1.0 }\nedges = [\n  { from = \"a\", to = \"b\" },\n  { from = \"b\", to = \"c\" },\n  { from = \"a\", to = \"b\", weight = 2.0 },\n]\n";
    let p = topo(&d, "dup_directed", text);
    check_rejects(
        &p,
        &Want {
            says: Some("duplicate"),
            at: vec![(8, "to"), (8, "from")],
        },
    );
    // Directed: a->b and b->a are two different edges, so this one is valid.
    let ok = text.replace(
        "{ from = \"a\", to = \"b\", weight = 2.0 }",
        "{ from = \"b\", to = \"a\" }",
    );
    let p = topo(&d, "both_ways_directed", &ok);
    let o = run(&["check", &p.display().to_string()], T);
    assert_eq!(
        o.code,
        Some(0),
        "a->b plus b->a is fine when directed: {}",
        o.describe()
    );
    // Undirected: b->a duplicates a->b.
    let text = format!("{HEAD}edges = [\n  {{ from = \"a\", to = \"b\" }},\n  {{ from = \"b\", to = \"c\" }},\n  {{ from = \"b\", to = \"a\" }},\n]\n");
    let p = topo(&d, "dup_undirected", &text);
    check_rejects(
        &p,
        &Want {
            says: Some("duplicate"),
            at: vec![(8, "to"), (8, "from")],
        },
    );
}

#[test]
fn topology_bad_weight() {
    let d = TempDir::new("bad-topo");
    for (name, w) in [
        ("neg_weight", "-2.0"),
        ("zero_weight", "0.0"),
        ("nan_weight", "nan"),
        ("inf_weight", "inf"),
    ] {
        let text = format!("{HEAD}edges = [\n  {{ from = \"a\", to = \"b\" }},\n  {{ from = \"b\", to = \"c\", weight = {w} }},\n]\n");
        let p = topo(&d, name, &text);
        check_rejects(&p, &at(7, "weight"));
    }
    // A negative pinning gain is just as wrong.
    let text = "name = \"bad\"\nundirected = true\nnodes = [\"a\", \"b\"]\npinned = { a = -1.0 }\nedges = [ { from = \"a\", to = \"b\" } ]\n";
    check_rejects(&topo(&d, "neg_pin", text), &at(4, "a"));
}

#[test]
fn topology_no_pinned_node() {
    let d = TempDir::new("bad-topo");
    let text = "name = \"bad\"\nundirected = true\nnodes = [\"a\", \"b\"]\npinned = {}\nedges = [ { from = \"a\", to = \"b\" } ]\n";
    check_rejects(
        &topo(&d, "pinned_empty", text),
        &Want {
            says: Some("pinned"),
            ..at(4, "pinned")
        },
    );
    // Without a `pinned` key there is no line to point at; file and field must still be named.
    let text = "name = \"bad\"\nundirected = true\nnodes = [\"a\", \"b\"]\nedges = [ { from = \"a\", to = \"b\" } ]\n";
    let p = topo(&d, "pinned_absent", text);
    let o = run(&["check", &p.display().to_string()], T);
    assert_rejected(
        "check",
        &p,
        &o,
        &Want {
            at: vec![],
            says: Some("pinned"),
        },
    );
    assert_eq!(field_of(&o.stderr), Some("pinned"), "{}", o.describe());
}

#[test]
fn topology_unreachable_node() {
    let d = TempDir::new("bad-topo");
    // Directed: c talks to b but nobody talks to c, and c is not pinned.
    let text = "name = \"bad\"\nundirected = false\nnodes = [\"a\", \"b\", \"c\"]\npinned = { a = 1.0 }\nedges = [\n  { from = \"a\", to = \"b\" },\n  { from = \"c\", to = \"b\" },\n]\n";
    // Either the edge list or the unreachable node's entry is a fair place to point at.
    check_rejects(
        &topo(&d, "unreachable", text),
        &Want {
            says: Some("\"c\""),
            at: vec![(5, "edges"), (3, "nodes")],
        },
    );
    // Undirected but disconnected.
    let text = "name = \"bad\"\nundirected = true\nnodes = [\"a\", \"b\", \"c\", \"d\"]\npinned = { a = 1.0 }\nedges = [\n  { from = \"a\", to = \"b\" },\n  { from = \"c\", to = \"d\" },\n]\n";
    check_rejects(
        &topo(&d, "disconnected", text),
        &Want {
            says: Some("reach"),
            at: vec![(5, "edges"), (3, "nodes")],
        },
    );
}

#[test]
fn topology_wrong_type_and_syntax() {
    let d = TempDir::new("bad-topo");
    let text = "name = \"bad\"\nnodes = 3\npinned = { a = 1.0 }\n";
    check_rejects(&topo(&d, "nodes_int", text), &at(2, "nodes"));
    let text = format!("{HEAD}colour = \"red\"\nedges = []\n");
    check_rejects(&topo(&d, "unknown_key", &text), &at(5, "colour"));
    // Unclosed array: the parser notices on line 2 or at the start of line 3.
    let text = "name = \"bad\"\nnodes = [\"a\", \"b\"\npinned = { a = 1.0 }\n";
    let o = run(
        &["check", &topo(&d, "syntax", text).display().to_string()],
        T,
    );
    let p = d.join("syntax.toml").display().to_string();
    assert_eq!(o.code, Some(2), "{}", o.describe());
    assert!(
        o.stderr.contains(&format!("{p}:2:")) || o.stderr.contains(&format!("{p}:3:")),
        "syntax error located: {}",
        o.describe()
    );
}

/// A type error inside an inline table must name the key (`edges[0].weight`), not the text
/// before the first `=` on the line.
#[test]
fn topology_wrong_type_inside_inline_table() {
    let d = TempDir::new("bad-topo");
    let text =
        format!("{HEAD}edges = [\n  {{ from = \"a\", to = \"b\", weight = \"heavy\" }},\n]\n");
    check_rejects(&topo(&d, "weight_str", &text), &at(6, "weight"));
}

#[test]
fn topology_empty_and_missing_file() {
    let d = TempDir::new("bad-topo");
    for (name, text) in [("empty", ""), ("blank", "\n  \n")] {
        let p = topo(&d, name, text);
        check_rejects(
            &p,
            &Want {
                at: vec![],
                says: Some("empty"),
            },
        );
        run_rejects(
            &p,
            &Want {
                at: vec![],
                says: Some("empty"),
            },
        );
    }
    // Only a comment: not empty, but every required field is missing.
    let p = topo(&d, "comment_only", "# only a comment\n");
    check_rejects(
        &p,
        &Want {
            at: vec![],
            says: Some("missing"),
        },
    );
    run_rejects(
        &p,
        &Want {
            at: vec![],
            says: Some("missing"),
        },
    );
    let missing = d.join("does-not-exist.toml");
    check_rejects(
        &missing,
        &Want {
            at: vec![],
            says: None,
        },
    );
    run_rejects(
        &missing,
        &Want {
            at: vec![],
            says: None,
        },
    );
}

// ------------------------------------------------------------------ scenario files

/// hover8.toml with its topology path made absolute, so the copy works from a temp dir.
fn hover8() -> String {
    let src = std::fs::read_to_string(common::root().join("scenarios/demo/hover8.toml"))
        .expect("read hover8");
    let full = common::root().join("topologies/full.toml");
    let rel = "file = \"../../topologies/full.toml\"";
    assert!(src.contains(rel), "hover8.toml no longer has {rel}");
    src.replace(rel, &format!("file = \"{}\"", full.display()))
}

/// Replace the first line starting with `prefix` by `new`: (text, line of the new line).
fn replace_line(text: &str, prefix: &str, new: &str) -> (String, usize) {
    let n = line_no(text, prefix);
    let out: Vec<&str> = text
        .lines()
        .enumerate()
        .map(|(i, l)| if i + 1 == n { new } else { l })
        .collect();
    (out.join("\n") + "\n", n)
}

/// Insert `new` after the first line starting with `prefix`: (text, line of the new line).
fn insert_after(text: &str, prefix: &str, new: &str) -> (String, usize) {
    let n = line_no(text, prefix);
    let mut out: Vec<&str> = text.lines().collect();
    out.insert(n, new);
    (out.join("\n") + "\n", n + 1)
}

fn scenario_rejected(name: &str, text: &str, want: Want) {
    let d = TempDir::new("bad-scn");
    let p = d.write(&format!("{name}.toml"), text);
    check_rejects(&p, &want);
    run_rejects(&p, &want);
}

#[test]
fn scenario_baseline_copy_is_valid() {
    // The mutations below must be the only thing wrong: the unmodified copy loads.
    let d = TempDir::new("scn-ok");
    let p = d.write("hover8.toml", &hover8());
    skein_core::scenario::Scenario::load(&p).unwrap_or_else(|e| panic!("baseline copy: {e}"));
}

#[test]
fn scenario_unknown_vehicle_kind() {
    let (t, l) = replace_line(&hover8(), "kind =", "kind = \"blimp\"");
    scenario_rejected(
        "blimp",
        &t,
        Want {
            says: Some("blimp"),
            ..at(l, "kind")
        },
    );
}

#[test]
fn scenario_non_positive_mass() {
    let (t, l) = insert_after(&hover8(), "params =", "mass = -1.0");
    scenario_rejected("neg_mass", &t, at(l, "mass"));
    let (t, l) = insert_after(&hover8(), "params =", "mass = 0.0");
    scenario_rejected("zero_mass", &t, at(l, "mass"));
}

#[test]
fn scenario_zero_physics_dt() {
    let (t, l) = replace_line(&hover8(), "physics_dt =", "physics_dt = 0.0");
    scenario_rejected("zero_physics_dt", &t, at(l, "physics_dt"));
    let (t, l) = replace_line(&hover8(), "control_dt =", "control_dt = -0.01");
    scenario_rejected("neg_control_dt", &t, at(l, "control_dt"));
}

#[test]
fn scenario_control_dt_not_multiple_of_physics_dt() {
    let base = hover8();
    let cl = line_no(&base, "control_dt =");
    let (t, l) = replace_line(&base, "physics_dt =", "physics_dt = 0.003");
    scenario_rejected(
        "not_multiple",
        &t,
        Want {
            at: vec![(l, "physics_dt"), (cl, "control_dt")],
            says: None,
        },
    );
    // physics_dt larger than control_dt: fewer than one step per tick.
    let (t, l) = replace_line(&base, "physics_dt =", "physics_dt = 0.02");
    scenario_rejected(
        "physics_gt_control",
        &t,
        Want {
            at: vec![(l, "physics_dt"), (cl, "control_dt")],
            says: None,
        },
    );
}

#[test]
fn scenario_nan_value() {
    let (t, l) = replace_line(&hover8(), "k_x =", "k_x = nan");
    scenario_rejected(
        "nan_kx",
        &t,
        Want {
            says: Some("nan"),
            ..at(l, "k_x")
        },
    );
    let (t, l) = replace_line(&hover8(), "velocity = [", "velocity = [0.0, inf, 0.0]");
    scenario_rejected("inf_wind", &t, at(l, "velocity"));
}

#[test]
fn scenario_wrong_type() {
    let (t, l) = replace_line(&hover8(), "duration =", "duration = \"long\"");
    scenario_rejected("duration_str", &t, at(l, "duration"));
    let (t, l) = replace_line(&hover8(), "origin =", "origin = [0.0, 0.0]");
    scenario_rejected("origin_short", &t, at(l, "origin"));
}

#[test]
fn scenario_unknown_field() {
    let (t, l) = insert_after(&hover8(), "[initial]", "bogus_field = 1");
    scenario_rejected(
        "unknown_field",
        &t,
        Want {
            says: Some("bogus_field"),
            ..at(l, "bogus_field")
        },
    );
    let (t, l) = insert_after(&hover8(), "seed =", "bogus_top = true");
    scenario_rejected(
        "unknown_top",
        &t,
        Want {
            says: Some("bogus_top"),
            ..at(l, "bogus_top")
        },
    );
}

#[test]
fn scenario_missing_topology_file() {
    let (t, l) = replace_line(&hover8(), "file =", "file = \"no/such/topology.toml\"");
    scenario_rejected(
        "no_topology",
        &t,
        Want {
            says: Some("no/such/topology.toml"),
            ..at(l, "file")
        },
    );
}

#[test]
fn scenario_with_bad_topology_names_the_topology_file() {
    let d = TempDir::new("bad-scn-topo");
    let tp = d.write(
        "loop.toml",
        "name = \"loop\"\nundirected = true\nnodes = [\"a\", \"b\"]\npinned = { a = 1.0 }\nedges = [\n  { from = \"a\", to = \"a\" },\n]\n",
    );
    let (t, _) = replace_line(&hover8(), "file =", &format!("file = \"{}\"", tp.display()));
    let sp = d.write("scn.toml", &t);
    for cmd in ["check", "run"] {
        let o = if cmd == "check" {
            run(&["check", &sp.display().to_string()], T)
        } else {
            let out = d.join("out");
            run(
                &[
                    "run",
                    &sp.display().to_string(),
                    "--inproc",
                    "--no-plots",
                    "--no-recording",
                    "--out",
                    &out.display().to_string(),
                ],
                T,
            )
        };
        assert_rejected(cmd, &tp, &o, &at(6, "to"));
    }
}

#[test]
fn scenario_empty_file() {
    for (name, text) in [("empty", ""), ("whitespace", " \n\n")] {
        scenario_rejected(
            name,
            text,
            Want {
                at: vec![],
                says: Some("empty"),
            },
        );
    }
    scenario_rejected(
        "comment_only",
        "# nothing here\n",
        Want {
            at: vec![],
            says: Some("missing"),
        },
    );
}

#[test]
fn run_rejects_bad_duration_override() {
    let d = TempDir::new("bad-dur");
    let p = d.write("hover8.toml", &hover8());
    for dur in ["0", "-5", "nan"] {
        let arg = format!("--duration={dur}");
        let out = d.join(format!("out{dur}"));
        let o = run(
            &[
                "run",
                &p.display().to_string(),
                "--inproc",
                "--no-plots",
                "--no-recording",
                &arg,
                "--out",
                &out.display().to_string(),
            ],
            T,
        );
        assert!(
            matches!(o.code, Some(1) | Some(2)),
            "--duration {dur}: {}",
            o.describe()
        );
        assert!(!o.stderr.contains("panicked"), "{}", o.describe());
        assert!(o.stderr.contains("duration"), "{}", o.describe());
        assert!(
            !out.join("summary.toml").exists(),
            "--duration {dur} ran anyway"
        );
    }
}

/// The flight-software limits and output options added for formation flight are validated
/// like every other field: file, line and field named, exit 2.
#[test]
fn scenario_limits_out_of_range() {
    for (name, field, value) in [
        ("tilt_zero", "tilt_max_deg", "0.0"),
        ("tilt_90", "tilt_max_deg", "90.0"),
        ("thrust_min_zero", "thrust_min_g", "0.0"),
        ("thrust_min_big", "thrust_min_g", "1.5"),
        ("k_avoid_neg", "k_avoid", "-1.0"),
        ("avoid_radius_neg", "avoid_radius", "-0.5"),
    ] {
        let (t, l) = insert_after(&hover8(), "law =", &format!("{field} = {value}"));
        scenario_rejected(name, &t, at(l, field));
    }
    let (t, l) = insert_after(&hover8(), "[criteria]", "settle_fraction = 1.0");
    scenario_rejected("settle_fraction", &t, at(l, "settle_fraction"));
    let (t, l) = insert_after(&hover8(), "[recording]", "csv_every = 0");
    scenario_rejected("csv_every", &t, at(l, "csv_every"));
}
