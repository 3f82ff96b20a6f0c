//! `--set key=value` overrides, written into the scenario document before it is parsed:
//! in place, so every other line keeps its number and an error still names the right line.
//! One override replaces a key it names no more: `failure[i].at_s` and
//! `failure[i].at_path_m` each remove the other from the entry (one places the failure).

use super::ScenarioError;

pub(super) fn apply_overrides(text: &str, origin: &str, overrides: &[String]) -> Result<String, ScenarioError> {
    if overrides.is_empty() {
        return Ok(text.to_string());
    }
    let mut doc: toml_edit::DocumentMut = text
        .parse()
        .map_err(|e: toml_edit::TomlError| ScenarioError::Parse { path: origin.into(), message: e.to_string() })?;
    for o in overrides {
        let (key, value) = o.split_once('=').ok_or_else(|| ScenarioError::Override(o.clone()))?;
        let parts: Vec<&str> = key.trim().split('.').collect();
        if parts.iter().any(|p| p.is_empty()) {
            return Err(ScenarioError::Override(o.clone()));
        }
        let value: toml_edit::Value = value
            .trim()
            .parse()
            .or_else(|_| {
                // A bare word is a string: `run.clock=realtime`.
                format!("\"{}\"", value.trim()).parse()
            })
            .map_err(|_| ScenarioError::Override(o.clone()))?;
        let mut table = doc.as_table_mut();
        for p in &parts[..parts.len() - 1] {
            // `failure[1]`: the second `[[failure]]` table (0-based, as the error messages
            // count), which must exist.
            if let Some((name, index)) = p.strip_suffix(']').and_then(|p| p.split_once('[')) {
                let index: usize = index.parse().map_err(|_| ScenarioError::Override(o.clone()))?;
                let n = table.get(name).and_then(|i| i.as_array_of_tables()).map_or(0, |a| a.len());
                table = table
                    .get_mut(name)
                    .and_then(|i| i.as_array_of_tables_mut())
                    .and_then(|a| a.get_mut(index))
                    .ok_or_else(|| ScenarioError::OverrideIndex { key: o.clone(), table: name.into(), len: n })?;
                continue;
            }
            let entry = table.entry(p).or_insert(toml_edit::Item::Table(toml_edit::Table::new()));
            table = entry.as_table_mut().ok_or_else(|| ScenarioError::Override(o.clone()))?;
        }
        let last = parts[parts.len() - 1];
        // A `[[failure]]` is placed by one of a time and a path position: setting one
        // replaces the other (`--set failure[1].at_path_m=0.55` moves a failure the file
        // places in time; in the file itself both together are refused).
        if parts.len() == 2 && parts[0].starts_with("failure[") {
            match last {
                "at_s" => drop(table.remove("at_path_m")),
                "at_path_m" => drop(table.remove("at_s")),
                _ => {}
            }
        }
        table.insert(last, toml_edit::Item::Value(value));
    }
    Ok(doc.to_string())
}
