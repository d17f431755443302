//! The keys serde accepts in each table, asked of the derived `Deserialize` itself (so nothing lists them
//! twice): the scene reference checks the schema's fields against them, and an unknown key that belongs to
//! another table gets a hint that the table's header is missing.

use super::schema;
use serde::Deserialize;

/// The error [`Probe`] stops with: the fields a struct's `Deserialize` asked for.
#[derive(Debug)]
struct Asked(Vec<&'static str>);

impl std::fmt::Display for Asked {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:?}", self.0)
    }
}

impl std::error::Error for Asked {}

impl serde::de::Error for Asked {
    fn custom<T: std::fmt::Display>(_: T) -> Self {
        Asked(Vec::new())
    }
}

/// A deserializer that holds nothing: a derived `Deserialize` of a struct hands it the struct's field names
/// (after `rename`s), which it returns as its error.
struct Probe;

impl<'de> serde::Deserializer<'de> for Probe {
    type Error = Asked;
    fn deserialize_any<V: serde::de::Visitor<'de>>(self, _: V) -> Result<V::Value, Asked> {
        Err(Asked(Vec::new()))
    }
    fn deserialize_struct<V: serde::de::Visitor<'de>>(
        self,
        _: &'static str,
        fields: &'static [&'static str],
        _: V,
    ) -> Result<V::Value, Asked> {
        Err(Asked(fields.to_vec()))
    }
    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes byte_buf option unit
        unit_struct newtype_struct seq tuple tuple_struct map enum identifier ignored_any
    }
}

/// The keys serde accepts in a table of type `T`.
pub fn accepted<T: for<'de> Deserialize<'de>>() -> Vec<&'static str> {
    T::deserialize(Probe).err().expect("a struct").0
}

/// The top-level tables whose keys a misplaced key may be: their name and the keys they accept.
fn top_tables() -> [(&'static str, Vec<&'static str>); 4] {
    [
        ("cloth", accepted::<schema::ClothSection>()),
        ("simulation", accepted::<schema::SimulationSection>()),
        ("wind", accepted::<schema::WindSection>()),
        ("self_collision", accepted::<schema::SelfCollisionSection>()),
    ]
}

/// A hint for the unknown key `key` (`simulation.material`, `material`): when its last part is a key of
/// exactly one other top-level table, that table's header is probably missing above it (keys written after
/// `[simulation]` land in `[simulation]`).
pub fn missing_header(key: &str) -> Option<String> {
    let (table, field) = key.rsplit_once('.').unwrap_or(("", key));
    let table = table.split('[').next().unwrap_or(table);
    let owners: Vec<&str> =
        top_tables().into_iter().filter(|(name, keys)| *name != table && keys.contains(&field)).map(|t| t.0).collect();
    match owners[..] {
        [owner] => {
            let here = if table.is_empty() { "at the top of the file".to_owned() } else { format!("in [{table}]") };
            Some(format!(
                "`{field}` is a key of [{owner}], not {here}: is the `[{owner}]` table header missing above it?"
            ))
        }
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cloth_key_in_another_table_points_at_the_missing_header() {
        let hint = missing_header("simulation.material").unwrap();
        assert!(hint.contains("the `[cloth]` table header missing"), "{hint}");
        assert!(missing_header("mesh").unwrap().contains("at the top of the file"));
        assert_eq!(missing_header("cloth.materiel"), None, "a misspelt key is not a misplaced one");
        assert_eq!(missing_header("simulation.substep"), None);
    }
}
