//! The scene reference of docs/scenes.md, generated from the schema and checked, so the docs and the code
//! cannot disagree.
//!
//! `schema.rs` is the one place a key is written down: its name, its type and its doc comment (meaning, unit,
//! default). The tests here read that source, check it against what serde itself accepts (the field names
//! the derived `Deserialize` of each table asks for), write the reference tables from it, and compare them
//! with the block between the markers in docs/scenes.md. A key added to, renamed in or removed from the
//! schema fails the test until the docs are regenerated:
//!
//! ```text
//! DRAPE_UPDATE_DOCS=1 cargo test --release --lib scene::reference
//! ```
//!
//! Every default a doc comment gives as a literal, "(default `X`)", is checked too: a scene with the key
//! set to X checks into the same [`super::Scene`] as the scene without it.

use super::keys::accepted;
use super::schema;
use std::path::{Path, PathBuf};

/// One key of a table, as `schema.rs` writes it.
#[derive(Debug)]
struct Key {
    /// The field's name, which is the key's.
    name: String,
    /// The field's Rust type, as written.
    ty: String,
    /// Its doc comment, lines joined.
    doc: String,
}

/// One table of the file format: a struct of `schema.rs`.
#[derive(Debug)]
struct Table {
    /// The struct's name.
    name: String,
    /// Its doc comment, lines joined.
    doc: String,
    /// Its fields, in source order.
    keys: Vec<Key>,
}

const SCHEMA: &str = include_str!("schema.rs");
const BEGIN: &str =
    "<!-- BEGIN the scene reference, generated from src/scene/schema.rs by `cargo test --release --lib \
                     scene::reference` (DRAPE_UPDATE_DOCS=1 rewrites it) -->";
const END: &str = "<!-- END the scene reference -->";

/// The `pub struct`s of the schema's source, with their fields and doc comments.
fn tables(source: &str) -> Vec<Table> {
    let mut out = Vec::new();
    let mut doc: Vec<String> = Vec::new();
    let mut open: Option<Table> = None;
    for line in source.lines() {
        let t = line.trim();
        if let Some(text) = t.strip_prefix("///") {
            doc.push(text.strip_prefix(' ').unwrap_or(text).to_owned());
        } else if t.starts_with("#[") {
            // Attributes sit between a doc comment and its item.
        } else if let Some(name) = t.strip_prefix("pub struct ").and_then(|r| r.strip_suffix(" {")) {
            open = Some(Table { name: name.to_owned(), doc: doc.join(" "), keys: Vec::new() });
            doc.clear();
        } else if let (Some(table), Some(field)) = (open.as_mut(), t.strip_prefix("pub ")) {
            let (name, ty) = field.split_once(": ").expect("a field `pub name: Type,`");
            let ty = ty.strip_suffix(',').unwrap_or(ty);
            table.keys.push(Key { name: name.to_owned(), ty: ty.to_owned(), doc: doc.join(" ") });
            doc.clear();
        } else if line == "}" && open.is_some() {
            out.extend(open.take());
        } else {
            doc.clear();
        }
    }
    out
}

/// The keys serde accepts in the table of the schema's struct `name`; `None` for a struct not listed here.
fn accepted_by(name: &str) -> Option<Vec<&'static str>> {
    Some(match name {
        "SceneFile" => accepted::<schema::SceneFile>(),
        "SimulationSection" => accepted::<schema::SimulationSection>(),
        "ClothSection" => accepted::<schema::ClothSection>(),
        "MeshSection" => accepted::<schema::MeshSection>(),
        "GridSection" => accepted::<schema::GridSection>(),
        "DiscSection" => accepted::<schema::DiscSection>(),
        "FixerSection" => accepted::<schema::FixerSection>(),
        "PoseKey" => accepted::<schema::PoseKey>(),
        "WindSection" => accepted::<schema::WindSection>(),
        "WindKeySection" => accepted::<schema::WindKeySection>(),
        "ColliderSection" => accepted::<schema::ColliderSection>(),
        "SelfCollisionSection" => accepted::<schema::SelfCollisionSection>(),
        "MeasureSection" => accepted::<schema::MeasureSection>(),
        _ => return None,
    })
}

/// `Option<T>`, `Vec<T>`, `Box<T>` -> `T`, once.
fn unwrapped(ty: &str) -> (&str, Option<&str>) {
    for wrapper in ["Option", "Vec", "Box"] {
        if let Some(inner) =
            ty.strip_prefix(wrapper).and_then(|r| r.strip_prefix('<')).and_then(|r| r.strip_suffix('>'))
        {
            return (inner, Some(wrapper));
        }
    }
    (ty, None)
}

/// The table a key's value is, when it is one: the struct its type holds.
fn table_in<'a>(ty: &'a str, all: &[Table]) -> Option<&'a str> {
    let (inner, _) = unwrapped(ty);
    // `cloth` is one table or several; each is a `ClothSection` (schema::ClothTables).
    let inner = if inner == "ClothTables" { "ClothSection" } else { inner };
    all.iter().any(|t| t.name == inner).then_some(inner)
}

/// How a value of type `ty` is written in TOML.
fn written(ty: &str, all: &[Table]) -> String {
    if ty == "ClothTables" {
        return "a table, or several (`[[cloth]]`)".into();
    }
    if ty == "Substeps" {
        return "an integer, or `\"auto\"`".into();
    }
    let (inner, wrapper) = unwrapped(ty);
    if table_in(ty, all).is_some() {
        return if wrapper == Some("Vec") { "tables" } else { "a table" }.into();
    }
    if wrapper == Some("Option") {
        return written(inner, all);
    }
    let scalar = |t: &str| match t {
        "f64" => Some(("a number", "numbers")),
        "i64" => Some(("an integer", "integers")),
        "u8" => Some(("an integer 0 to 255", "integers 0 to 255")),
        "bool" => Some(("true or false", "true or false")),
        "String" => Some(("text", "texts")),
        _ => None,
    };
    if let Some((one, _)) = scalar(inner) {
        return one.into();
    }
    if let Some((t, n)) = inner.strip_prefix('[').and_then(|r| r.strip_suffix(']')).and_then(|r| r.split_once("; ")) {
        if let Some((_, many)) = scalar(t) {
            return format!("{n} {many}");
        }
    }
    panic!("docs/scenes.md: say how a value of type `{ty}` is written (scene::reference::written)")
}

/// One cell of a Markdown table.
fn cell(text: &str) -> String {
    text.replace('|', "\\|").replace("[`", "`").replace("`]", "`")
}

/// Every table of the file, depth first from the top: (its dotted path, "" for the top, its struct).
fn sections(all: &[Table]) -> Vec<(String, &Table)> {
    fn walk<'a>(path: String, table: &'a Table, all: &'a [Table], out: &mut Vec<(String, &'a Table)>) {
        out.push((path.clone(), table));
        for key in &table.keys {
            if let Some(inner) = table_in(&key.ty, all) {
                let child = all.iter().find(|t| t.name == inner).unwrap();
                let path = if path.is_empty() { key.name.clone() } else { format!("{path}.{}", key.name) };
                walk(path, child, all, out);
            }
        }
    }
    let top = all.iter().find(|t| t.name == "SceneFile").expect("schema.rs has SceneFile");
    let mut out = Vec::new();
    walk(String::new(), top, all, &mut out);
    out
}

/// The reference block of docs/scenes.md, markers included.
fn reference(all: &[Table]) -> String {
    let mut md = format!("{BEGIN}\n");
    for (path, table) in sections(all) {
        let title = if path.is_empty() { "The top level".to_owned() } else { format!("`{path}`") };
        md +=
            &format!("\n### {title}\n\n{}\n\n| key | value | meaning |\n|-----|-------|---------|\n", cell(&table.doc));
        for key in &table.keys {
            md += &format!("| `{}` | {} | {} |\n", key.name, written(&key.ty, all), cell(&key.doc));
        }
    }
    md + &format!("\n{END}")
}

fn docs_file() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/scenes.md")
}

#[test]
fn the_schema_source_names_the_keys_serde_accepts() {
    let all = tables(SCHEMA);
    assert!(all.len() >= 10, "read {} tables from schema.rs: {all:?}", all.len());
    let reached: Vec<&str> = sections(&all).iter().map(|(_, t)| t.name.as_str()).collect();
    for table in &all {
        let serde = accepted_by(&table.name).unwrap_or_else(|| {
            panic!("schema.rs has a new struct `{}`: list it in scene::reference::accepted_by", table.name)
        });
        let source: Vec<&str> = table.keys.iter().map(|k| k.name.as_str()).collect();
        assert_eq!(source, serde, "{}: the fields read from schema.rs are not the keys serde accepts", table.name);
        assert!(reached.contains(&table.name.as_str()), "{} is not reached from SceneFile", table.name);
        for key in &table.keys {
            assert!(
                !key.doc.is_empty(),
                "{}.{}: a key needs a doc comment (meaning, unit, default)",
                table.name,
                key.name
            );
        }
    }
}

#[test]
fn the_scene_reference_in_the_docs_is_the_schemas() {
    let generated = reference(&tables(SCHEMA));
    let path = docs_file();
    let docs = std::fs::read_to_string(&path).unwrap();
    let (start, end) = match (docs.find(BEGIN), docs.find(END)) {
        (Some(s), Some(e)) if s < e => (s, e + END.len()),
        _ => panic!("{}: no block between the markers\n{BEGIN}\n{END}", path.display()),
    };
    if std::env::var_os("DRAPE_UPDATE_DOCS").is_some() {
        std::fs::write(&path, format!("{}{generated}{}", &docs[..start], &docs[end..])).unwrap();
        return;
    }
    assert!(
        docs[start..end] == generated,
        "docs/scenes.md's scene reference is not what src/scene/schema.rs says. If the schema changed on purpose, \
         regenerate it with\n  DRAPE_UPDATE_DOCS=1 cargo test --release --lib scene::reference\nThe reference now:\n\
         {generated}"
    );
}

/// The shortest scene with every table: each key's default is checked inside it.
const EVERY_TABLE: &str = r#"
[cloth]
mesh = { grid = { size = [1.0, 1.0], cells = [4, 4] } }
[[fixers]]
center = [-0.5, 0.0, 0.0]
half_extents = [0.1, 0.1, 0.6]
[wind]
velocity = [0.0, 0.0, 1.0]
[[colliders]]
shape = "sphere"
center = [0.0, -2.0, 0.0]
radius = 0.5
[self_collision]
thickness = 0.1
"#;

/// The scene as checked, without the text it came from.
fn checked(overrides: &[String]) -> String {
    let mut scene = super::Scene::parse(EVERY_TABLE, "every.toml", Path::new("."), "every", overrides)
        .unwrap_or_else(|e| panic!("{overrides:?}: {e}"));
    scene.source.clear();
    scene.resolved.clear();
    scene.overrides.clear();
    format!("{scene:?}")
}

#[test]
fn every_documented_default_is_the_default() {
    let all = tables(SCHEMA);
    let plain = checked(&[]);
    let mut tried = Vec::new();
    for (path, table) in sections(&all) {
        for key in &table.keys {
            let Some(value) = key.doc.split("(default `").nth(1).and_then(|r| r.split('`').next()) else {
                continue;
            };
            // A key of an array of tables is set in its first entry; keyframes have no defaults.
            let path = path.replace("fixers", "fixers.0").replace("colliders", "colliders.0");
            let set =
                if path.is_empty() { format!("{}={value}", key.name) } else { format!("{path}.{}={value}", key.name) };
            assert_eq!(
                checked(std::slice::from_ref(&set)),
                plain,
                "`{set}`: the documented default is not the default"
            );
            tried.push(set);
        }
    }
    assert!(tried.len() >= 20, "only {} documented defaults found: {tried:?}", tried.len());
}

#[test]
fn the_docs_example_is_the_shipped_default_scene() {
    let docs = std::fs::read_to_string(docs_file()).unwrap();
    let shipped = format!("```toml\n{}```", super::DEFAULT_SCENE);
    assert!(
        docs.contains(&shipped),
        "docs/scenes.md's example is not scenes/hanging.toml as shipped; paste it in:\n{shipped}"
    );
}
