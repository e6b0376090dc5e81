//! The `--set key=value` override mechanism: a dotted (or indexed) path into the scene's TOML
//! table and a TOML value, applied before the scene is deserialized again.

use super::Scene;
use crate::error::{SceneError, SceneErrors};

impl Scene {
    /// Apply `key=value` overrides and re-validate the shape of the scene.
    pub fn with_overrides(&self, sets: &[String]) -> Result<Scene, SceneErrors> {
        let mut table = self.to_table();
        for s in sets {
            apply_override(&mut table, s).map_err(|e| SceneErrors(vec![e]))?;
        }
        Scene::from_table(table)
    }
}

/// Apply one `path=value` override to a TOML table. Paths are dotted; array elements are
/// addressed by index (`materials.0.density` or `materials[0].density`). The value is parsed
/// as TOML (so `2`, `1e-3`, `"gimp"`, `[0, -9.8, 0]`, `{ type = "wall" }` all work); a bare
/// word is taken as a string.
pub fn apply_override(table: &mut toml::Table, set: &str) -> Result<(), SceneError> {
    let (path, raw) = set
        .split_once('=')
        .ok_or_else(|| SceneError::new(set, "expected key=value"))?;
    let path = path.trim().replace('[', ".").replace(']', "");
    let raw = raw.trim();
    let value: toml::Value = match toml::from_str::<toml::Table>(&format!("v = {raw}")) {
        Ok(mut t) => t.remove("v").unwrap(),
        Err(_) => toml::Value::String(raw.to_string()),
    };
    let keys: Vec<&str> = path.split('.').filter(|k| !k.is_empty()).collect();
    if keys.is_empty() {
        return Err(SceneError::new(set, "empty key"));
    }
    let mut root = toml::Value::Table(std::mem::take(table));
    let result = set_path(&mut root, &keys, value, &path);
    if let toml::Value::Table(t) = root {
        *table = t;
    }
    result
}

fn set_path(
    cur: &mut toml::Value,
    keys: &[&str],
    value: toml::Value,
    path: &str,
) -> Result<(), SceneError> {
    let (k, rest) = (keys[0], &keys[1..]);
    let slot: &mut toml::Value = match cur {
        toml::Value::Table(t) => {
            if rest.is_empty() {
                t.insert(k.to_string(), value);
                return Ok(());
            }
            t.get_mut(k)
                .ok_or_else(|| SceneError::new(path, format!("unknown key `{k}`")))?
        }
        toml::Value::Array(a) => {
            let i: usize = k
                .parse()
                .map_err(|_| SceneError::new(path, format!("`{k}` is not an array index")))?;
            let len = a.len();
            let slot = a
                .get_mut(i)
                .ok_or_else(|| SceneError::new(path, format!("index {i} out of range 0..{len}")))?;
            if rest.is_empty() {
                *slot = value;
                return Ok(());
            }
            slot
        }
        _ => {
            return Err(SceneError::new(
                path,
                format!("`{k}` is inside a value, not a table"),
            ));
        }
    };
    set_path(slot, rest, value, path)
}
