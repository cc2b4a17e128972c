//! `summary.toml`, the one schema of a finished run's (or batch's, or study's) results: its
//! metrics in the order they were produced, every criterion judged on them, the per-phase
//! table of a formation run. The world, the analysis runner, `skein batch` and
//! `skein reproduce` write it through [`Summary::write`]; the launcher, the benches, the plots,
//! the soak, the reproduction and the tests read it through [`Summary::read`].
//!
//! On disk: top-level `scenario`, `analysis`, `ticks`, `pass`; `[metrics]` (a dotted name such
//! as `uav1.rotor_rms_mean_rpm` is a dotted key); `[criteria]`, one inline table per criterion
//! (`metric`, `value`, `op`, `limit`, `pass`, `reason`); `[[phases]]`. Files written before
//! `metric`, `op` and `reason` existed read with those empty.

use std::collections::{BTreeMap, HashSet};
use std::fmt::Write as _;
use std::path::Path;

use toml_edit::{ImDocument, Item, TableLike, Value};

use crate::locate::offset_to_line;
use crate::scenario::RuleSpec;
use crate::{FileError, SkeinError};

/// Which side of its limit a criterion's metric must stay on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Op {
    /// `value <= limit`.
    Max,
    /// `value >= limit`.
    Min,
}

impl Op {
    pub fn as_str(self) -> &'static str {
        match self {
            Op::Max => "max",
            Op::Min => "min",
        }
    }
    /// The comparison as printed next to a value (`<=`, `>=`).
    pub fn symbol(self) -> &'static str {
        match self {
            Op::Max => "<=",
            Op::Min => ">=",
        }
    }
}

/// One judged criterion.
#[derive(Debug, Clone, PartialEq)]
pub struct Criterion {
    pub name: String,
    /// The metric it reads; empty in files written before the key existed.
    pub metric: String,
    /// None for a criterion that is not a comparison (an integrator's failure, whose value is
    /// the time it failed) and in files written before the key existed.
    pub op: Option<Op>,
    pub limit: f64,
    /// NaN when the metric produced no data.
    pub value: f64,
    pub pass: bool,
    /// Why the limit is what it is: the comments around the criterion in the scenario file.
    pub reason: Option<String>,
}

/// One `[[phases]]` row: a formation phase's graph and its settle metrics.
#[derive(Debug, Clone, PartialEq)]
pub struct Phase {
    pub index: usize,
    pub start_s: f64,
    pub formation: String,
    pub topology: String,
    /// `lambda_min_lg`, `fiedler`, `settle_s`, …: those the phase produced, in order.
    pub values: Vec<(String, f64)>,
}

impl Phase {
    pub fn get(&self, k: &str) -> Option<f64> {
        self.values.iter().find(|(n, _)| n == k).map(|(_, v)| *v)
    }
}

/// A `summary.toml`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Summary {
    /// The scenario's `name`.
    pub scenario: Option<String>,
    /// The kind of an analysis run (`"catenary"`); None for a flight.
    pub analysis: Option<String>,
    /// Control ticks flown.
    pub ticks: Option<u64>,
    pub metrics: Vec<(String, f64)>,
    pub criteria: Vec<Criterion>,
    pub phases: Vec<Phase>,
}

impl Summary {
    /// A summary of these metrics, with no criteria yet.
    pub fn new(metrics: Vec<(String, f64)>) -> Self {
        Self {
            metrics,
            ..Self::default()
        }
    }

    /// A metric's value; None when the run did not produce it.
    pub fn metric(&self, k: &str) -> Option<f64> {
        self.metrics.iter().find(|(n, _)| n == k).map(|(_, v)| *v)
    }

    /// Set a metric: in place when the summary has it, else after the others.
    pub fn set_metric(&mut self, k: &str, v: f64) {
        match self.metrics.iter_mut().find(|(n, _)| n == k) {
            Some(m) => m.1 = v,
            None => self.metrics.push((k.to_string(), v)),
        }
    }

    /// A criterion by name.
    pub fn criterion(&self, name: &str) -> Option<&Criterion> {
        self.criteria.iter().find(|c| c.name == name)
    }

    /// Every criterion passed (true with none).
    pub fn pass(&self) -> bool {
        self.criteria.iter().all(|c| c.pass)
    }

    /// Judge `rules` on the metrics and append them, in the rules' order, with the reason of
    /// each found in `reasons`. A metric that produced no data (absent or NaN) fails its
    /// criterion, whichever its direction.
    pub fn judge(
        &mut self,
        rules: &BTreeMap<String, RuleSpec>,
        reasons: &BTreeMap<String, String>,
    ) {
        for (name, r) in rules {
            let value = self.metric(&r.metric).unwrap_or(f64::NAN);
            let (limit, pass) = r.judge(value);
            let op = match (r.max, r.min) {
                (Some(_), _) => Some(Op::Max),
                (_, Some(_)) => Some(Op::Min),
                _ => None,
            };
            self.criteria.push(Criterion {
                name: name.clone(),
                metric: r.metric.clone(),
                op,
                limit,
                value,
                pass,
                reason: reasons.get(name).cloned(),
            });
        }
    }

    /// The file's text.
    pub fn to_toml(&self) -> String {
        let mut s = String::new();
        if let Some(n) = &self.scenario {
            let _ = writeln!(s, "scenario = {}", toml_str(n));
        }
        if let Some(a) = &self.analysis {
            let _ = writeln!(s, "analysis = {}", toml_str(a));
        }
        if let Some(t) = self.ticks {
            let _ = writeln!(s, "ticks = {t}");
        }
        let _ = writeln!(s, "pass = {}\n\n[metrics]", self.pass());
        let names: HashSet<&str> = self.metrics.iter().map(|(k, _)| k.as_str()).collect();
        for (k, v) in &self.metrics {
            // `a.b` beside a metric `a` would make `a` both a number and a table.
            let clash = k.match_indices('.').any(|(p, _)| names.contains(&k[..p]));
            let key = if clash { toml_str(k) } else { toml_key(k) };
            let _ = writeln!(s, "{key} = {}", toml_f64(*v));
        }
        s.push_str("\n[criteria]\n");
        for c in &self.criteria {
            let _ = write!(
                s,
                "{} = {{ metric = {}, value = {}",
                toml_name(&c.name),
                toml_str(&c.metric),
                toml_f64(c.value)
            );
            if let Some(op) = c.op {
                let _ = write!(s, ", op = \"{}\"", op.as_str());
            }
            let _ = write!(s, ", limit = {}, pass = {}", toml_f64(c.limit), c.pass);
            if let Some(r) = &c.reason {
                let _ = write!(s, ", reason = {}", toml_str(r));
            }
            s.push_str(" }\n");
        }
        for p in &self.phases {
            let _ = write!(
                s,
                "\n[[phases]]\nindex = {}\nstart_s = {}\nformation = {}\ntopology = {}\n",
                p.index,
                toml_f64(p.start_s),
                toml_str(&p.formation),
                toml_str(&p.topology)
            );
            for (k, v) in &p.values {
                let _ = writeln!(s, "{} = {}", toml_name(k), toml_f64(*v));
            }
        }
        s
    }

    /// Write `path` (its folder must exist).
    pub fn write(&self, path: &Path) -> Result<(), SkeinError> {
        std::fs::write(path, self.to_toml())
            .map_err(|e| SkeinError::Other(format!("{}: {e}", path.display())))
    }

    /// Read `path`; an error names the file, the line and the field.
    pub fn read(path: &Path) -> Result<Self, FileError> {
        let src = crate::locate::read_source(path)?;
        Self::parse(&src, path)
    }

    /// Parse a summary's text (`path` names it in errors).
    pub fn parse(src: &str, path: &Path) -> Result<Self, FileError> {
        let doc = ImDocument::parse(src).map_err(|e| FileError {
            file: path.to_path_buf(),
            line: e.span().map(|s| offset_to_line(src, s.start)),
            field: "-".into(),
            message: e.message().trim_end().to_string(),
        })?;
        let r = Reader { src, path };
        let mut out = Summary::default();
        for (k, item) in doc.as_table().iter() {
            match k {
                "scenario" => out.scenario = Some(r.string(item, k)?),
                "analysis" => out.analysis = Some(r.string(item, k)?),
                "ticks" => {
                    let t = item
                        .as_integer()
                        .filter(|t| *t >= 0)
                        .ok_or_else(|| r.err(item, k, "a tick count, ≥ 0"))?;
                    out.ticks = Some(t as u64);
                }
                // Derived from the criteria; checked for its type only.
                "pass" => {
                    item.as_bool()
                        .ok_or_else(|| r.err(item, k, "true or false"))?;
                }
                "metrics" => {
                    let t = r.table(item, k)?;
                    out.metrics = r.numbers(t, k)?;
                }
                "criteria" => {
                    let t = r.table(item, k)?;
                    for (name, c) in t.iter() {
                        out.criteria.push(r.criterion(name, c)?);
                    }
                }
                "phases" => {
                    let a = item
                        .as_array_of_tables()
                        .ok_or_else(|| r.err(item, k, "an array of tables ([[phases]])"))?;
                    for (i, t) in a.iter().enumerate() {
                        out.phases.push(r.phase(t, &format!("phases[{i}]"))?);
                    }
                }
                _ => return Err(r.err(item, k, "unknown key")),
            }
        }
        Ok(out)
    }
}

/// Field readers that locate their errors in the source.
struct Reader<'a> {
    src: &'a str,
    path: &'a Path,
}

impl Reader<'_> {
    fn err(&self, item: &Item, field: &str, what: &str) -> FileError {
        FileError {
            file: self.path.to_path_buf(),
            line: span_of(item).map(|s| offset_to_line(self.src, s.start)),
            field: field.to_string(),
            message: what.to_string(),
        }
    }

    fn string(&self, item: &Item, field: &str) -> Result<String, FileError> {
        item.as_str()
            .map(str::to_owned)
            .ok_or_else(|| self.err(item, field, "a string"))
    }

    fn number(&self, item: &Item, field: &str) -> Result<f64, FileError> {
        item.as_float()
            .or_else(|| item.as_integer().map(|i| i as f64))
            .ok_or_else(|| self.err(item, field, "a number"))
    }

    fn table<'t>(&self, item: &'t Item, field: &str) -> Result<&'t dyn TableLike, FileError> {
        item.as_table_like()
            .ok_or_else(|| self.err(item, field, "a table"))
    }

    /// Every number under a table, dotted names flattened (`uav1.rpm`), in file order.
    fn numbers(&self, t: &dyn TableLike, field: &str) -> Result<Vec<(String, f64)>, FileError> {
        let mut found = Vec::new();
        self.collect(t, "", field, &mut found)?;
        found.sort_by_key(|(at, _, _)| *at);
        Ok(found.into_iter().map(|(_, k, v)| (k, v)).collect())
    }

    fn collect(
        &self,
        t: &dyn TableLike,
        prefix: &str,
        field: &str,
        out: &mut Vec<(usize, String, f64)>,
    ) -> Result<(), FileError> {
        for (k, item) in t.iter() {
            let name = format!("{prefix}{k}");
            if let Some(sub) = item.as_table_like() {
                self.collect(sub, &format!("{name}."), field, out)?;
            } else {
                let v = self.number(item, &format!("{field}.{name}"))?;
                out.push((span_of(item).map_or(usize::MAX, |s| s.start), name, v));
            }
        }
        Ok(())
    }

    fn criterion(&self, name: &str, item: &Item) -> Result<Criterion, FileError> {
        let field = format!("criteria.{name}");
        let t = self.table(item, &field)?;
        let mut c = Criterion {
            name: name.to_string(),
            metric: String::new(),
            op: None,
            limit: f64::NAN,
            value: f64::NAN,
            pass: false,
            reason: None,
        };
        let (mut has_value, mut has_pass) = (false, false);
        for (k, v) in t.iter() {
            let f = format!("{field}.{k}");
            match k {
                "metric" => c.metric = self.string(v, &f)?,
                "value" => {
                    c.value = self.number(v, &f)?;
                    has_value = true;
                }
                "limit" => c.limit = self.number(v, &f)?,
                "pass" => {
                    c.pass = v
                        .as_bool()
                        .ok_or_else(|| self.err(v, &f, "true or false"))?;
                    has_pass = true;
                }
                "op" => {
                    c.op = Some(match v.as_str() {
                        Some("max") => Op::Max,
                        Some("min") => Op::Min,
                        _ => return Err(self.err(v, &f, "\"max\" or \"min\"")),
                    })
                }
                "reason" => c.reason = Some(self.string(v, &f)?),
                _ => return Err(self.err(v, &f, "unknown key")),
            }
        }
        if !(has_value && has_pass) {
            let missing = if has_value { "pass" } else { "value" };
            return Err(self.err(item, &field, &format!("no `{missing}`")));
        }
        Ok(c)
    }

    fn phase(&self, t: &toml_edit::Table, field: &str) -> Result<Phase, FileError> {
        let item = |k: &str| {
            t.get(k).ok_or_else(|| FileError {
                file: self.path.to_path_buf(),
                line: t.span().map(|s| offset_to_line(self.src, s.start)),
                field: format!("{field}.{k}"),
                message: "missing".into(),
            })
        };
        let f = |k: &str| format!("{field}.{k}");
        let index = item("index")?;
        let index = index
            .as_integer()
            .filter(|i| *i >= 0)
            .ok_or_else(|| self.err(index, &f("index"), "a phase index, ≥ 0"))?;
        let mut values = Vec::new();
        for (k, v) in t.iter() {
            if !matches!(k, "index" | "start_s" | "formation" | "topology") {
                values.push((k.to_string(), self.number(v, &f(k))?));
            }
        }
        Ok(Phase {
            index: index as usize,
            start_s: self.number(item("start_s")?, &f("start_s"))?,
            formation: self.string(item("formation")?, &f("formation"))?,
            topology: self.string(item("topology")?, &f("topology"))?,
            values,
        })
    }
}

fn span_of(item: &Item) -> Option<std::ops::Range<usize>> {
    match item {
        Item::Value(v) => v.span(),
        other => other.span(),
    }
}

/// The comments that give each criterion's reason, by criterion name, for the rules of the
/// table at `table` (`["criteria"]` for a run, `["batch", "criteria"]` for a batch): the
/// comment lines right above its line, the comment on it, and the indented comment lines right
/// below (continuations). The criterion is found in the parsed document, so a key of the same
/// name in another table is not it. Criteria without comments are left out; a file that does
/// not parse gives none.
pub fn criterion_reasons(src: &str, table: &[&str]) -> BTreeMap<String, String> {
    let mut out = BTreeMap::new();
    let Ok(doc) = ImDocument::parse(src) else {
        return out;
    };
    let mut t: &dyn TableLike = doc.as_table();
    for seg in table {
        match t.get(seg).and_then(Item::as_table_like) {
            Some(sub) => t = sub,
            None => return out,
        }
    }
    let lines: Vec<&str> = src.lines().collect();
    for (name, item) in t.iter() {
        // Only rules: `[criteria]` also holds the settle parameters.
        if item.as_table_like().and_then(|r| r.get("metric")).is_none() {
            continue;
        }
        let Some(at) = t.key(name).and_then(|k| k.span()) else {
            continue;
        };
        let reason = comments_around(&lines, offset_to_line(src, at.start) - 1);
        if !reason.is_empty() {
            out.insert(name.to_string(), reason);
        }
    }
    out
}

/// The comments around line `i` (0-based) of `lines`, joined by spaces.
fn comments_around(lines: &[&str], i: usize) -> String {
    let mut parts = Vec::new();
    let mut k = i;
    while k > 0 && lines[k - 1].starts_with('#') {
        k -= 1;
    }
    parts.extend(lines[k..i].iter().map(|l| comment_text(l)));
    let line = lines[i];
    if let Some(p) = comment_start(line) {
        parts.push(line[p + 1..].trim());
    }
    let mut k = i + 1;
    while k < lines.len() && lines[k].starts_with(' ') && lines[k].trim_start().starts_with('#') {
        parts.push(comment_text(lines[k]));
        k += 1;
    }
    parts.join(" ")
}

fn comment_text(line: &str) -> &str {
    line.trim_start().trim_start_matches('#').trim()
}

/// Where a line's comment starts: the first `#` outside a string.
fn comment_start(line: &str) -> Option<usize> {
    let mut quote: Option<char> = None;
    let mut escaped = false;
    for (p, ch) in line.char_indices() {
        match (quote, ch) {
            (Some('"'), '\\') if !escaped => {
                escaped = true;
                continue;
            }
            (Some(q), c) if c == q && !escaped => quote = None,
            (None, '"' | '\'') => quote = Some(ch),
            (None, '#') => return Some(p),
            _ => {}
        }
        escaped = false;
    }
    None
}

/// A number as TOML: integral values keep a `.0` (they stay floats), NaN and infinities are
/// TOML's `nan`/`inf`, and a huge integral value takes an exponent (its digits would read as
/// an integer out of range).
pub fn toml_f64(v: f64) -> String {
    if v.is_nan() {
        "nan".into()
    } else if v.is_infinite() {
        if v > 0.0 { "inf" } else { "-inf" }.into()
    } else if v.fract() == 0.0 && v.abs() < 1e15 {
        format!("{v:.1}")
    } else if v.fract() == 0.0 {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

fn toml_str(s: &str) -> String {
    Value::from(s).to_string().trim().to_string()
}

fn is_bare(s: &str) -> bool {
    !s.is_empty()
        && s.bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
}

/// A metric name as a key: bare segments joined by dots as they are (so `uav1.rpm` is a
/// dotted key, `[metrics] uav1 = { rpm = … }` to a plain TOML reader), anything else quoted.
fn toml_key(k: &str) -> String {
    if k.split('.').all(is_bare) {
        k.to_string()
    } else {
        toml_str(k)
    }
}

/// A one-segment key: bare when it can be, else quoted (a dot stays part of the name).
fn toml_name(k: &str) -> String {
    if is_bare(k) {
        k.to_string()
    } else {
        toml_str(k)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rule(metric: &str, max: Option<f64>, min: Option<f64>) -> RuleSpec {
        RuleSpec {
            metric: metric.into(),
            max,
            min,
        }
    }

    fn judged(metrics: &[(&str, f64)], rules: &[(&str, RuleSpec)]) -> Summary {
        let mut s = Summary::new(metrics.iter().map(|(k, v)| (k.to_string(), *v)).collect());
        let rules: BTreeMap<String, RuleSpec> = rules
            .iter()
            .map(|(k, r)| (k.to_string(), r.clone()))
            .collect();
        s.judge(&rules, &BTreeMap::new());
        s
    }

    #[test]
    fn write_then_read_gives_the_same_summary() {
        let mut s = Summary::new(vec![
            ("ticks".into(), 300.0),
            ("phase1_line_settle_s".into(), 12.25),
            ("uav1.rotor_rms_mean_rpm".into(), 5012.5),
            ("a".into(), 1.0),
            ("a.b".into(), 2.0),
            ("no_data".into(), f64::NAN),
            ("huge".into(), 3e20),
            ("tiny".into(), -1.5e-12),
            ("up".into(), f64::INFINITY),
            ("odd key".into(), 4.0),
        ]);
        s.scenario = Some("hover \"8\"".into());
        s.ticks = Some(300);
        let reasons = BTreeMap::from([("alive".to_string(), "every \"one\" # flies".to_string())]);
        let rules = BTreeMap::from([
            ("alive".to_string(), rule("ticks", None, Some(1.0))),
            ("dotted.name".to_string(), rule("no_data", Some(1.0), None)),
        ]);
        s.judge(&rules, &reasons);
        s.criteria.push(Criterion {
            name: "vi_integrator_ok".into(),
            metric: "vi_integrator_ok".into(),
            op: None,
            limit: 0.0,
            value: 7.5,
            pass: false,
            reason: None,
        });
        s.phases.push(Phase {
            index: 1,
            start_s: 20.0,
            formation: "line".into(),
            topology: "chain".into(),
            values: vec![("fiedler".into(), 0.25), ("settle_s".into(), f64::NAN)],
        });
        let text = s.to_toml();
        let back = Summary::parse(&text, Path::new("summary.toml")).expect(&text);
        // NaN ≠ NaN: compare the text the two write.
        assert_eq!(back.to_toml(), text);
        assert_eq!(back.metrics.len(), s.metrics.len());
        for ((k, v), (k2, v2)) in s.metrics.iter().zip(&back.metrics) {
            assert_eq!(k, k2, "metrics keep their order");
            assert_eq!(v.to_bits(), v2.to_bits(), "{k}");
        }
        assert_eq!(back.scenario, s.scenario);
        assert_eq!(back.ticks, Some(300));
        assert_eq!(
            back.criteria[0].reason.as_deref(),
            Some("every \"one\" # flies")
        );
        assert_eq!(back.criteria[0].op, Some(Op::Min));
        assert_eq!(back.criteria[1].name, "dotted.name");
        assert!(!back.criteria[1].pass);
        assert_eq!(back.criteria[2], s.criteria[2]);
        assert_eq!(back.phases[0].get("fiedler"), Some(0.25));
        let mut again = back.clone();
        again.set_metric("ticks", 301.0);
        again.set_metric("new", 1.0);
        assert_eq!(again.metrics[0], ("ticks".to_string(), 301.0));
        assert_eq!(again.metrics.last().unwrap().0, "new");
        assert!(!back.pass());
        // A plain TOML reader sees the dotted metric as a table, as before.
        let t: toml::Table = text.parse().unwrap();
        assert_eq!(
            t["metrics"]["uav1"]["rotor_rms_mean_rpm"].as_float(),
            Some(5012.5)
        );
        assert_eq!(t["pass"].as_bool(), Some(false));
        assert_eq!(t["criteria"]["alive"]["metric"].as_str(), Some("ticks"));
    }

    #[test]
    fn a_metric_without_data_fails_its_criterion() {
        let s = judged(
            &[("x", f64::NAN)],
            &[
                ("absent_max", rule("nope", Some(1.0), None)),
                ("absent_min", rule("nope", None, Some(1.0))),
                ("nan_max", rule("x", Some(1.0), None)),
                ("nan_min", rule("x", None, Some(-1.0))),
                ("no_limit", rule("x", None, None)),
            ],
        );
        assert_eq!(s.criteria.len(), 5);
        for c in &s.criteria {
            assert!(!c.pass, "{} passes", c.name);
            assert!(c.value.is_nan());
        }
        let c = s.criterion("no_limit").unwrap();
        assert!(c.op.is_none() && c.limit.is_nan());
        assert!(!s.pass());
    }

    #[test]
    fn each_op_judges_its_side_of_the_limit() {
        let s = judged(
            &[("x", 2.0)],
            &[
                ("max_at", rule("x", Some(2.0), None)),
                ("max_over", rule("x", Some(1.9), None)),
                ("min_at", rule("x", None, Some(2.0))),
                ("min_under", rule("x", None, Some(2.1))),
            ],
        );
        let pass = |n: &str| s.criterion(n).unwrap().pass;
        assert!(pass("max_at") && pass("min_at"));
        assert!(!pass("max_over") && !pass("min_under"));
        assert_eq!(s.criterion("max_at").unwrap().op, Some(Op::Max));
        assert_eq!(s.criterion("min_under").unwrap().limit, 2.1);
        assert!(judged(&[("x", 2.0)], &[("a", rule("x", Some(3.0), None))]).pass());
        assert!(judged(&[], &[]).pass(), "no criteria: nothing failed");
    }

    #[test]
    fn the_reason_is_the_criterions_own_not_a_same_named_key_elsewhere() {
        let src = include_str!("../../scenarios/payload/coop4-method1.toml");
        let r = criterion_reasons(src, &["criteria"]);
        // `[noise] payload_attitude` comes first in the file; the criterion is the one in
        // `[criteria]`.
        assert_eq!(
            r["payload_attitude"],
            "2x the worst configuration error: Psi_P = 0.0068 is a 6.7 deg heading error."
        );
        assert!(!r.contains_key("commands_rejected"), "{r:?}");
        let src = include_str!("../../scenarios/payload/coop4-montecarlo.toml");
        let b = criterion_reasons(src, &["batch", "criteria"]);
        assert!(b["vertical_3sigma"].starts_with("the dissertation's own 13 cm"));
        assert!(b["vertical_3sigma_skein"].starts_with("Measured over the 1000 runs"));
        assert!(
            !b.contains_key("payload_attitude"),
            "a run criterion, not a batch one"
        );
    }

    #[test]
    fn a_reason_is_the_comments_above_on_and_below_its_line() {
        let src = "[criteria]\nsettle_band = 0.3  # not a rule\n# above one\n# above two\nfoo = { metric = \"m#1\", max = 1.0 }  # trailing\n   # continued\nbar = { metric = \"b\", min = 2.0 }\n\n[other]\n# why\nbaz = { metric = \"z\", max = 3 }\n";
        let r = criterion_reasons(src, &["criteria"]);
        assert_eq!(r["foo"], "above one above two trailing continued");
        assert!(
            !r.contains_key("bar") && !r.contains_key("settle_band"),
            "{r:?}"
        );
        assert_eq!(criterion_reasons(src, &["other"])["baz"], "why");
        assert!(
            !r.contains_key("ba") && !r.contains_key("fo"),
            "whole names only"
        );
        assert!(criterion_reasons(src, &["nope"]).is_empty());
        let dotted = "[batch]\nruns = 3\n# why\ncriteria.baz = { metric = \"z\", max = 3 }\n";
        assert_eq!(
            criterion_reasons(dotted, &["batch", "criteria"])["baz"],
            "why"
        );
        assert!(criterion_reasons("not = [toml", &["criteria"]).is_empty());
    }

    #[test]
    fn reads_the_files_written_before_metric_and_op() {
        // The world's criteria had no `metric`; a batch's summary had no `pass`.
        let old = "scenario = \"hover8\"\nticks = 10\npass = true\n\n[metrics]\nticks = 10.0\nx = 3\n\n[criteria]\nalive = { value = 8.0, limit = 8.0, pass = true }\n";
        let s = Summary::parse(old, Path::new("old.toml")).unwrap();
        assert_eq!(s.metric("x"), Some(3.0));
        let c = s.criterion("alive").unwrap();
        assert!(c.pass && c.metric.is_empty() && c.op.is_none());
        let mc = include_str!("../../docs/payload/montecarlo-summary.toml");
        let s = Summary::parse(mc, Path::new("montecarlo-summary.toml")).unwrap();
        assert_eq!(s.metric("runs"), Some(1000.0));
        assert_eq!(s.criteria.len(), 4);
        assert!(s.pass());
    }

    #[test]
    fn errors_name_the_file_the_line_and_the_field() {
        let p = Path::new("runs/x/summary.toml");
        let bad = |src: &str| Summary::parse(src, p).unwrap_err();
        let e = bad("pass = true\n\n[metrics]\nx = 1.0\ny = \"one\"\n");
        assert_eq!((e.line, e.field.as_str()), (Some(5), "metrics.y"));
        assert!(e.to_string().starts_with("runs/x/summary.toml:5:"), "{e}");
        let e = bad("[criteria]\na = { value = 1.0, limit = 2.0 }\n");
        assert_eq!((e.line, e.field.as_str()), (Some(2), "criteria.a"));
        let e = bad("[criteria]\na = { value = 1.0, limit = 2.0, pass = true, op = \"<\" }\n");
        assert_eq!(e.field, "criteria.a.op");
        let e = bad("pass = true\nwhat = 1\n");
        assert_eq!((e.line, e.field.as_str()), (Some(2), "what"));
        let e = bad("[metrics]\nx = \n");
        assert_eq!(e.line, Some(2));
        let e = Summary::read(Path::new("/nonexistent/summary.toml")).unwrap_err();
        assert!(e.to_string().contains("/nonexistent/summary.toml"), "{e}");
    }

    #[test]
    fn numbers_write_as_toml_floats() {
        assert_eq!(toml_f64(2.0), "2.0");
        assert_eq!(toml_f64(0.1), "0.1");
        assert_eq!(toml_f64(f64::NAN), "nan");
        assert_eq!(toml_f64(f64::NEG_INFINITY), "-inf");
        for v in [3e20, -1e300, 1e15, 123456789012345.0] {
            let t: toml::Table = format!("v = {}", toml_f64(v)).parse().unwrap();
            assert_eq!(t["v"].as_float(), Some(v), "{}", toml_f64(v));
        }
    }
}
