//! Where an error is: the line of a key or of a byte offset in the scene's text, and a readable message for
//! what serde reported (with a suggestion for a misspelt key).

/// serde_path_to_error reports the path of the table that holds an unknown field; name the field itself and
/// add a suggestion when one is close.
pub fn explain_serde(path: &str, message: &str) -> (String, String) {
    let path = if path == "." { String::new() } else { path.to_owned() };
    if let Some(rest) = message.strip_prefix("unknown field `") {
        let field = rest.split('`').next().unwrap_or("");
        let expected: Vec<&str> = rest.split('`').skip(2).step_by(2).filter(|s| !s.is_empty()).collect();
        let key = if path.is_empty() || path == field || path.ends_with(&format!(".{field}")) {
            if path.is_empty() {
                field.to_owned()
            } else {
                path.clone()
            }
        } else {
            format!("{path}.{field}")
        };
        let best = expected.iter().map(|c| (edit_distance(field, c), *c)).min();
        let mut msg = format!("unknown key `{field}`");
        if let Some((d, c)) = best {
            if d <= 2 || d * 3 <= field.len() {
                msg.push_str(&format!(" (did you mean `{c}`?)"));
            }
        }
        if !expected.is_empty() {
            msg.push_str(&format!("; allowed here: {}", expected.join(", ")));
        }
        return (key, msg);
    }
    if let Some(rest) = message.strip_prefix("missing field `") {
        let field = rest.split('`').next().unwrap_or("");
        let key = if path.is_empty() { field.to_owned() } else { format!("{path}.{field}") };
        return (key, "required key is missing".to_owned());
    }
    (path, message.to_owned())
}

/// Levenshtein distance, for "did you mean".
pub fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = vec![i + 1; b.len() + 1];
        for (j, cb) in b.iter().enumerate() {
            cur[j + 1] = (prev[j] + usize::from(ca != *cb)).min(prev[j + 1] + 1).min(cur[j] + 1);
        }
        prev = cur;
    }
    prev[b.len()]
}

/// 1-based line of a byte offset (an offset past the end, or inside a multi-byte character, counts the
/// lines before it: bytes are counted, so no slice can fall inside a character).
pub fn line_of_offset(source: &str, offset: usize) -> usize {
    let bytes = source.as_bytes();
    bytes[..offset.min(bytes.len())].iter().filter(|&&b| b == b'\n').count() + 1
}

/// The line where a dotted key path (`fixers[1].keyframes[0].time`, `cloth.mesh.grid.cells`) is written, if
/// it is in the file at all (keys set by default or by `--set` are not).
pub fn line_of_key(source: &str, key: &str) -> Option<usize> {
    use toml_edit::{ImDocument, Item, Table, Value};
    let doc = ImDocument::parse(source).ok()?;
    let mut segs: Vec<(String, Option<usize>)> = Vec::new();
    for part in key.split('.') {
        if part.is_empty() {
            continue;
        }
        match part.split_once('[') {
            Some((name, idx)) => segs.push((name.to_owned(), idx.trim_end_matches(']').parse().ok())),
            None => segs.push((part.to_owned(), None)),
        }
    }
    enum Node<'a> {
        Item(&'a Item),
        Value(&'a Value),
        /// An entry of an array of tables (`[[fixers]]`).
        Table(&'a Table),
    }
    let mut node = Node::Item(doc.as_item());
    let mut span = None;
    for (name, idx) in &segs {
        let next = match node {
            Node::Item(Item::Table(t)) | Node::Table(t) => {
                t.get_key_value(name).map(|(k, v)| (k.span(), Node::Item(v)))
            }
            Node::Item(Item::Value(Value::InlineTable(t))) | Node::Value(Value::InlineTable(t)) => {
                t.get_key_value(name).map(|(k, v)| (k.span(), Node::Item(v)))
            }
            _ => None,
        };
        let (key_span, child) = next?;
        span = key_span.or(span);
        node = child;
        if let Some(i) = idx {
            node = match node {
                Node::Item(Item::ArrayOfTables(a)) => {
                    let t = a.get(*i)?;
                    span = t.span().or(span);
                    Node::Table(t)
                }
                Node::Item(Item::Value(Value::Array(a))) | Node::Value(Value::Array(a)) => {
                    let v = a.get(*i)?;
                    span = v.span().or(span);
                    Node::Value(v)
                }
                _ => return span.map(|s| line_of_offset(source, s.start)),
            };
        }
    }
    span.map(|s| line_of_offset(source, s.start))
}
