//! Reading a case: TOML with file:line:col errors, `--set key.path=value` overrides, then the
//! checks of `validate.rs`.

use super::{validate::validate, Case, LoadedCase};
use std::path::Path;

/// Reads, overrides and validates a case. Errors are one or two lines naming the file and key.
pub fn load(path: &Path, sets: &[String]) -> Result<LoadedCase, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("{}: cannot read case file: {e}", path.display()))?;
    load_str(&text, path, sets)
}

/// As [`load`], from text.
pub fn load_str(text: &str, path: &Path, sets: &[String]) -> Result<LoadedCase, String> {
    let file = path.display();
    let mut table: toml::Table = text.parse().map_err(|e: toml::de::Error| {
        let (line, col) = e.span().map(|s| line_col(text, s.start)).unwrap_or((0, 0));
        format!("{file}:{line}:{col}: {}", e.message())
    })?;
    for s in sets {
        apply_set(&mut table, s)?;
    }
    let value = toml::Value::Table(table.clone());
    let mut case: Case = serde_path_to_error::deserialize(value).map_err(|e| {
        let key = e.path().to_string();
        let msg = e.inner().message().to_string();
        let at = locate(text, &key, &msg)
            .map(|(l, c)| format!(":{l}:{c}"))
            .unwrap_or_default();
        if key == "." || key.is_empty() {
            format!("{file}{at}: {msg}")
        } else {
            format!("{file}{at}: key `{key}`: {msg}")
        }
    })?;
    if case.name.is_empty() {
        case.name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
    }
    validate(&case).map_err(|e| format!("{file}: {e}"))?;
    let dir = path
        .parent()
        .map(|p| {
            if p.as_os_str().is_empty() {
                Path::new(".")
            } else {
                p
            }
        })
        .unwrap_or(Path::new("."))
        .to_path_buf();
    let effective_toml = toml::to_string(&case).unwrap_or_default();
    Ok(LoadedCase {
        case,
        path: path.to_path_buf(),
        dir,
        effective_toml,
    })
}

fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let col = before.rfind('\n').map(|p| offset - p).unwrap_or(offset + 1);
    (line, col)
}

/// Best-effort line:col of the key an error is about (the unknown key itself, or the last path
/// segment), so value errors point into the file.
fn locate(text: &str, key: &str, msg: &str) -> Option<(usize, usize)> {
    let name = msg
        .strip_prefix("unknown field `")
        .and_then(|r| r.split('`').next())
        .map(|s| s.to_string())
        .or_else(|| key.rsplit('.').next().map(|s| s.to_string()))?;
    let mut offset = 0;
    for (n, line) in text.lines().enumerate() {
        let t = line.trim_start();
        if t.starts_with(&name) && t[name.len()..].trim_start().starts_with('=') {
            return Some((n + 1, line.len() - t.len() + 1));
        }
        offset += line.len() + 1;
    }
    let _ = offset;
    None
}

/// Applies one `key.path=value` override; the value is read as TOML, or as a string if that fails.
pub fn apply_set(table: &mut toml::Table, set: &str) -> Result<(), String> {
    let (key, raw) = set
        .split_once('=')
        .ok_or_else(|| format!("--set `{set}`: expected KEY=VALUE"))?;
    let key = key.trim();
    if key.is_empty() || key.split('.').any(|k| k.is_empty()) {
        return Err(format!("--set `{set}`: empty key segment"));
    }
    let value = parse_value(raw.trim());
    let parts: Vec<&str> = key.split('.').collect();
    let mut t = table;
    for p in &parts[..parts.len() - 1] {
        let entry = t
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        t = entry
            .as_table_mut()
            .ok_or_else(|| format!("--set {key}: `{p}` is not a table"))?;
    }
    t.insert(parts[parts.len() - 1].to_string(), value);
    Ok(())
}

/// Parses a `--set` value: TOML scalar/array/inline table, else a bare string.
pub fn parse_value(raw: &str) -> toml::Value {
    match format!("v = {raw}").parse::<toml::Table>() {
        Ok(mut t) => t.remove("v").unwrap_or(toml::Value::String(raw.into())),
        Err(_) => toml::Value::String(raw.into()),
    }
}
