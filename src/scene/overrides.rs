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
