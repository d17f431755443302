//! `--set key.path=value` overrides, applied to the parsed TOML before it is checked, so an overridden
//! value gets the same checks and messages as one written in the file.

/// Applies `key.path=value` to the table; the value is TOML (`800`, `[1, 2, 3]`, `"rk4"`), or a bare string.
/// A numeric part indexes a list (`fixers.0.center`). Returns the key path.
pub fn apply_override(root: &mut toml::Table, text: &str) -> Result<String, String> {
    let (key, raw) = text
        .split_once('=')
        .ok_or_else(|| format!("--set {text}: expected key.path=value, e.g. --set cloth.stiffness=800"))?;
    let key = key.trim();
    let value: toml::Value = match toml::from_str::<toml::Table>(&format!("v = {}", raw.trim())) {
        Ok(mut t) => t.remove("v").unwrap_or(toml::Value::String(raw.trim().into())),
        Err(_) => toml::Value::String(raw.trim().to_owned()),
    };
    let parts: Vec<&str> = key.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(format!("--set {text}: the key path `{key}` has an empty part"));
    }
    let mut node = root;
    let mut i = 0;
    loop {
        let part = parts[i];
        if i + 1 == parts.len() {
            node.insert(part.to_owned(), value);
            return Ok(key.to_owned());
        }
        if !node.contains_key(part) && parts[i + 1].parse::<usize>().is_ok() {
            return Err(format!(
                "--set {text}: the scene has no `{}` list to index; add the entry to the file first",
                parts[..=i].join(".")
            ));
        }
        let entry = node.entry(part.to_owned()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
        let entry = match entry {
            toml::Value::Array(arr) => {
                let idx: usize = parts[i + 1]
                    .parse()
                    .map_err(|_| format!("--set {text}: `{part}` is a list; give an index, e.g. {part}.0"))?;
                let len = arr.len();
                i += 1;
                let item = arr.get_mut(idx).ok_or_else(|| {
                    let entries = if len == 1 { "entry" } else { "entries" };
                    format!("--set {text}: `{part}` has {len} {entries}, index {idx} is out of range")
                })?;
                if i + 1 == parts.len() {
                    *item = value;
                    return Ok(key.to_owned());
                }
                item
            }
            other => other,
        };
        match entry {
            toml::Value::Table(t) => node = t,
            _ => return Err(format!("--set {text}: `{}` is a value, not a table", parts[..=i].join("."))),
        }
        i += 1;
    }
}

/// An error `message` from loading a scene with `extra` overrides after the `--set` list, with `option` (e.g.
/// `--vary`) named as the source of what `extra` wrote instead of `--set`: `(from --set KEY)`, `--set KEY=V:`
/// and `KEY: --set names a key` become `(from --vary KEY=V)`, `--vary KEY=V:` and `KEY: --vary names a key`.
pub fn rename_source(message: &str, extra: &[String], option: &str) -> String {
    extra.iter().fold(message.to_owned(), |m, o| {
        let key = o.split_once('=').map_or(o.as_str(), |(k, _)| k).trim();
        m.replace(&format!("(from --set {key})"), &format!("(from {option} {o})"))
            .replace(&format!("--set {o}:"), &format!("{option} {o}:"))
            .replace(&format!("{key}: --set names a key"), &format!("{key}: {option} names a key"))
    })
}

/// Splits a `--vary` value list (`100,400`, `[0,0,2],[0,0,6]`, `"a,b",rk4`) at its top-level commas: commas
/// inside brackets, braces or quoted strings do not split. Each value is trimmed; an empty list gives no
/// values, and an empty item gives an empty value (the caller says which). Unbalanced brackets or an
/// unclosed quote are an error.
pub fn split_values(list: &str) -> Result<Vec<String>, String> {
    let mut out = Vec::new();
    if list.trim().is_empty() {
        return Ok(out);
    }
    let mut depth: Vec<char> = Vec::new();
    let mut quote: Option<char> = None;
    let mut escaped = false;
    let mut item = String::new();
    for c in list.chars() {
        match quote {
            Some(q) => {
                if escaped {
                    escaped = false;
                } else if c == '\\' && q == '"' {
                    escaped = true;
                } else if c == q {
                    quote = None;
                }
            }
            None => match c {
                '"' | '\'' => quote = Some(c),
                '[' => depth.push(']'),
                '{' => depth.push('}'),
                ']' | '}' if depth.pop() != Some(c) => {
                    return Err(format!("`{c}` without its opening bracket"));
                }
                ',' if depth.is_empty() => {
                    out.push(item.trim().to_owned());
                    item.clear();
                    continue;
                }
                _ => {}
            },
        }
        item.push(c);
    }
    if quote.is_some() {
        return Err("a quoted string is unclosed".into());
    }
    if let Some(close) = depth.last() {
        return Err(format!("a bracket is unclosed (expected `{close}`)"));
    }
    out.push(item.trim().to_owned());
    Ok(out)
}
