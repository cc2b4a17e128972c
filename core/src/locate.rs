//! Locate a dotted TOML field path (`a.b[2].c`) to a 1-based line, for error messages.

use toml_edit::{ImDocument, Item, Value};

/// Line of `path` in `src`, or of the nearest existing ancestor. `None` for an unparsable file.
pub fn line_of(src: &str, path: &str) -> Option<usize> {
    let doc = ImDocument::parse(src).ok()?;
    let mut best = None;
    let mut item: Option<&Item> = Some(doc.as_item());
    let mut value: Option<&Value> = None;
    for seg in segments(path) {
        match seg {
            Seg::Key(k) => {
                if let Some(v) = value {
                    value = v.as_inline_table().and_then(|t| t.get(k));
                    if let Some(v) = value {
                        best = v.span().or(best.take());
                    } else {
                        break;
                    }
                } else if let Some(it) = item {
                    let next = it.as_table_like().and_then(|t| {
                        let (key, it) = t.get_key_value(k)?;
                        best = key.span().or(best.take());
                        Some(it)
                    });
                    match next {
                        Some(Item::Value(v)) => {
                            value = Some(v);
                            item = None;
                        }
                        Some(other) => {
                            best = other.span().or(best.take());
                            item = Some(other);
                        }
                        None => break,
                    }
                }
            }
            Seg::Index(i) => {
                if let Some(v) = value {
                    value = v.as_array().and_then(|a| a.get(i));
                    match value {
                        Some(v) => best = v.span().or(best.take()),
                        None => break,
                    }
                } else if let Some(Item::ArrayOfTables(a)) = item {
                    match a.get(i) {
                        Some(t) => {
                            best = t.span().or(best.take());
                            item = None;
                            // Continue into the table as an item.
                            return finish_in_table(src, t, path, i, best);
                        }
                        None => break,
                    }
                } else {
                    break;
                }
            }
        }
    }
    best.map(|s| offset_to_line(src, s.start))
}

fn finish_in_table(
    src: &str,
    t: &toml_edit::Table,
    path: &str,
    index: usize,
    best: Option<std::ops::Range<usize>>,
) -> Option<usize> {
    // Remaining path after the array index.
    let marker = format!("[{index}]");
    let rest = path
        .split_once(&marker)
        .map(|(_, r)| r.trim_start_matches('.'));
    let mut best = best;
    if let Some(rest) = rest {
        if let Some(first) = rest.split(['.', '[']).next().filter(|s| !s.is_empty()) {
            if let Some((k, _)) = t.get_key_value(first) {
                best = k.span().or(best.take());
            }
        }
    }
    best.map(|s| offset_to_line(src, s.start))
}

enum Seg<'a> {
    Key(&'a str),
    Index(usize),
}

fn segments(path: &str) -> Vec<Seg<'_>> {
    let mut out = Vec::new();
    for part in path.split('.') {
        let mut rest = part;
        if let Some(b) = rest.find('[') {
            let (k, idx) = rest.split_at(b);
            if !k.is_empty() {
                out.push(Seg::Key(k));
            }
            rest = idx;
            for chunk in rest.split('[').filter(|c| !c.is_empty()) {
                if let Ok(i) = chunk.trim_end_matches(']').parse() {
                    out.push(Seg::Index(i));
                }
            }
        } else if !rest.is_empty() {
            out.push(Seg::Key(rest));
        }
    }
    out
}

/// 1-based line of a byte offset.
pub fn offset_to_line(src: &str, offset: usize) -> usize {
    src[..offset.min(src.len())]
        .bytes()
        .filter(|&b| b == b'\n')
        .count()
        + 1
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_nested_fields() {
        let src = "name = \"x\"\n\n[vehicle]\nkind = \"multirotor\"\nmass = -1.0\n\n[[faults]]\nat = 1.0\n\n[[faults]]\nat = 2.0\nkill = \"uav3\"\nedges = [\n  { from = \"a\", to = \"b\" },\n  { from = \"b\", to = \"c\" },\n]\n";
        assert_eq!(line_of(src, "vehicle.mass"), Some(5));
        assert_eq!(line_of(src, "faults[1].kill"), Some(12));
        assert_eq!(line_of(src, "name"), Some(1));
        assert_eq!(line_of(src, "vehicle.nope"), Some(3));
    }
}
