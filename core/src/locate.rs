//! Locate a dotted TOML field path (`a.b[2].c`) to a 1-based line, for error messages; read
//! a source file and find its first non-finite number, for every file schema.

use toml_edit::{ImDocument, Item, Value};

/// Line of `path` in `src`, or of the nearest existing ancestor, or line 1 when not even its
/// top-level table is in the file (a missing field is the whole file's). `None` for an
/// unparsable file.
pub fn line_of(src: &str, path: &str) -> Option<usize> {
    let doc = ImDocument::parse(src).ok()?;
    let mut best: Option<std::ops::Range<usize>> = None;
    let mut node = Node::Item(doc.as_item());
    for seg in segments(path) {
        let next = match (node, seg) {
            (Node::Item(Item::ArrayOfTables(a)), Seg::Index(i)) => a.get(i).map(Node::Table),
            (Node::Item(Item::Table(t)), Seg::Key(k)) | (Node::Table(t), Seg::Key(k)) => {
                t.get_key_value(k).map(|(key, it)| {
                    best = key.span().or(best.take());
                    Node::Item(it)
                })
            }
            (Node::Item(Item::Value(v)), seg) | (Node::Value(v), seg) => match seg {
                Seg::Key(k) => v.as_inline_table().and_then(|t| t.get(k)).map(Node::Value),
                Seg::Index(i) => v.as_array().and_then(|a| a.get(i)).map(Node::Value),
            },
            _ => None,
        };
        let Some(n) = next else { break };
        if let Some(sp) = n.span() {
            // Keys give the better line for tables; values for inline items.
            if !matches!(n, Node::Item(Item::Table(_))) || best.is_none() {
                best = Some(sp);
            }
        }
        node = n;
    }
    Some(best.map_or(1, |s| offset_to_line(src, s.start)))
}

#[derive(Clone, Copy)]
enum Node<'a> {
    Item(&'a Item),
    Table(&'a toml_edit::Table),
    Value(&'a Value),
}

impl Node<'_> {
    fn span(&self) -> Option<std::ops::Range<usize>> {
        match *self {
            Node::Item(Item::Value(v)) | Node::Value(v) => v.span(),
            Node::Item(i) => i.span(),
            Node::Table(t) => t.span(),
        }
    }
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

/// The text of a file to parse, or a [`FileError`] naming it.
pub fn read_source(path: &std::path::Path) -> Result<String, crate::FileError> {
    std::fs::read_to_string(path).map_err(|e| crate::FileError {
        file: path.to_path_buf(),
        line: None,
        field: "-".into(),
        message: format!("cannot read file: {e}"),
    })
}

/// Dotted path of the first NaN or infinite float in a TOML value.
pub fn first_non_finite(v: &toml::Value, path: String) -> Option<String> {
    match v {
        toml::Value::Float(f) if !f.is_finite() => Some(path),
        toml::Value::Table(t) => t.iter().find_map(|(k, v)| {
            let p = if path.is_empty() {
                k.clone()
            } else {
                format!("{path}.{k}")
            };
            first_non_finite(v, p)
        }),
        toml::Value::Array(a) => a
            .iter()
            .enumerate()
            .find_map(|(i, v)| first_non_finite(v, format!("{path}[{i}]"))),
        _ => None,
    }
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
