//! The claims' comparison language: `holds` is `term op term [op term …] [&& …]`, a term a
//! number, `run:metric` or a product of them (`2 * run:metric`), judged on the runs'
//! summaries. A metric without data (absent, NaN, a run that wrote no summary) makes the claim
//! "no data", never a pass.

use std::collections::BTreeMap;

use anyhow::{bail, Context, Result};
use skein_core::summary::Summary;

use super::claims::Claim;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    Agrees,
    Disagrees,
    NoData,
}

pub struct ClaimRow {
    pub verdict: Verdict,
    /// (reference, value) of every metric the condition read.
    pub values: Vec<(String, f64)>,
    pub error: Option<String>,
}

/// How many rows agree, disagree and lack data.
pub fn tally(rows: &[ClaimRow]) -> (usize, usize, usize) {
    let count = |v: Verdict| rows.iter().filter(|r| r.verdict == v).count();
    (
        count(Verdict::Agrees),
        count(Verdict::Disagrees),
        count(Verdict::NoData),
    )
}

/// A claim against the summaries: agrees when every chained comparison holds.
pub fn judge(c: &Claim, sums: &BTreeMap<String, Summary>) -> ClaimRow {
    let mut values = Vec::new();
    let mut error = None;
    let mut all = true;
    let mut nodata = false;
    for cond in c.holds.split("&&") {
        match eval_chain(cond, sums, &mut values) {
            Ok(Some(ok)) => all &= ok,
            Ok(None) => nodata = true,
            Err(e) => {
                error = Some(format!("{e:#}"));
                nodata = true;
            }
        }
    }
    ClaimRow {
        verdict: if nodata {
            Verdict::NoData
        } else if all {
            Verdict::Agrees
        } else {
            Verdict::Disagrees
        },
        values,
        error,
    }
}

/// One chained comparison; None when a metric had no data.
fn eval_chain(
    s: &str,
    sums: &BTreeMap<String, Summary>,
    values: &mut Vec<(String, f64)>,
) -> Result<Option<bool>> {
    let mut terms = Vec::new();
    let mut ops = Vec::new();
    let mut rest = s.trim();
    loop {
        let pos = ["<=", ">=", "<", ">"]
            .iter()
            .filter_map(|op| rest.find(op).map(|p| (p, *op)))
            .min_by_key(|(p, op)| (*p, std::cmp::Reverse(op.len())));
        match pos {
            Some((p, op)) => {
                terms.push(rest[..p].trim().to_string());
                ops.push(op);
                rest = &rest[p + op.len()..];
            }
            None => {
                terms.push(rest.trim().to_string());
                break;
            }
        }
    }
    if ops.is_empty() {
        bail!("{s:?}: no comparison");
    }
    let mut vals = Vec::new();
    for t in &terms {
        let mut v = 1.0;
        for f in t.split('*') {
            let f = f.trim();
            if let Ok(x) = f.parse::<f64>() {
                v *= x;
                continue;
            }
            let (run, metric) = f
                .split_once(':')
                .with_context(|| format!("{f:?}: a number or run:metric"))?;
            let x = sums
                .get(run)
                .and_then(|s| s.metric(metric))
                .unwrap_or(f64::NAN);
            if !values.iter().any(|(n, _)| n == f) {
                values.push((f.to_string(), x));
            }
            v *= x;
        }
        vals.push(v);
    }
    if vals.iter().any(|v| !v.is_finite()) {
        return Ok(None);
    }
    Ok(Some(ops.iter().enumerate().all(|(k, op)| {
        let (a, b) = (vals[k], vals[k + 1]);
        match *op {
            "<" => a < b,
            "<=" => a <= b,
            ">" => a > b,
            _ => a >= b,
        }
    })))
}

/// The runs a condition reads (`run:metric` terms).
pub fn claim_runs(holds: &str) -> Vec<String> {
    holds
        .split(|c: char| c.is_whitespace() || "<>=*&".contains(c))
        .filter_map(|t| t.split_once(':').map(|x| x.0.to_string()))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sums() -> BTreeMap<String, Summary> {
        let a = Summary::new(vec![
            ("x".into(), 1.0),
            ("y".into(), 2.0),
            ("n".into(), f64::NAN),
        ]);
        BTreeMap::from([("a".to_string(), a)])
    }

    #[test]
    fn chained_conditions_read_the_runs_metrics() {
        let s = sums();
        let c = |h: &str| Claim {
            id: "t".into(),
            section: String::new(),
            figure: String::new(),
            says: String::new(),
            holds: h.into(),
            reason: String::new(),
            note: String::new(),
            plot: String::new(),
        };
        assert_eq!(judge(&c("a:x < a:y"), &s).verdict, Verdict::Agrees);
        assert_eq!(judge(&c("a:y < a:x"), &s).verdict, Verdict::Disagrees);
        assert_eq!(judge(&c("0 < a:x < a:y <= 2"), &s).verdict, Verdict::Agrees);
        assert_eq!(
            judge(&c("2 * a:x >= a:y && a:x > 0.5"), &s).verdict,
            Verdict::Agrees
        );
        assert_eq!(
            judge(&c("a:x < 0.5 && a:y > 1"), &s).verdict,
            Verdict::Disagrees
        );
        // A metric without data, or a run that wrote none, is no data, never a pass.
        assert_eq!(judge(&c("a:n < 1"), &s).verdict, Verdict::NoData);
        assert_eq!(judge(&c("b:x < 1"), &s).verdict, Verdict::NoData);
        assert_eq!(judge(&c("a:x"), &s).verdict, Verdict::NoData);
        assert_eq!(claim_runs("2 * a:x >= b:y&&c:z<1"), ["a", "b", "c"]);
    }
}
