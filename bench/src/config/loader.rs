//! Reading a run's configuration: a preset's TOML, `key.path=value` assignments, and the table
//! merge that lays a family's overrides over the shared stage tables.

use std::path::Path;

use super::RunConfig;
use crate::{RunnerError, RunnerResult};

/// Top-level keys that are not stage tables.
const TOP_KEYS: [&str; 3] = ["backend", "families", "overrides"];

/// Builds a [`RunConfig`] from a preset plus command-line assignments.
#[derive(Debug, Clone)]
pub struct ConfigLoader {
    doc: toml::Table,
    source: String,
    sets: Vec<(Vec<String>, toml::Value)>,
}

impl ConfigLoader {
    /// An empty preset (all defaults).
    pub fn new() -> Self {
        Self {
            doc: toml::Table::new(),
            source: "<defaults>".into(),
            sets: Vec::new(),
        }
    }

    /// A preset given as TOML text; `source` names it in error messages.
    pub fn from_toml(text: &str, source: &str) -> RunnerResult<Self> {
        let doc: toml::Table = text
            .parse()
            .map_err(|e| RunnerError::Config(format!("{source}: {e}")))?;
        Ok(Self {
            doc,
            source: source.to_string(),
            sets: Vec::new(),
        })
    }

    /// A preset file.
    pub fn from_file(path: &Path) -> RunnerResult<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| RunnerError::File {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        Self::from_toml(&text, &path.display().to_string())
    }

    /// Applies `key.path=value`; the value is read as TOML (`300`, `0.5`, `true`, `[200, 200]`,
    /// `"text"`), and as a plain string if it is not valid TOML (`backend=toy`).
    pub fn set(&mut self, assignment: &str) -> RunnerResult<()> {
        let (key, raw) = assignment.split_once('=').ok_or_else(|| {
            RunnerError::Config(format!(
                "--set {assignment}: expected key.path=value (e.g. reptile.iterations=300)"
            ))
        })?;
        let path: Vec<String> = key
            .trim()
            .split('.')
            .map(|s| s.trim().to_string())
            .collect();
        if path.iter().any(|p| p.is_empty()) {
            return Err(RunnerError::Config(format!(
                "--set {assignment}: empty key segment"
            )));
        }
        let raw = raw.trim();
        let value = match format!("v = {raw}").parse::<toml::Table>() {
            Ok(mut t) => t
                .remove("v")
                .unwrap_or_else(|| toml::Value::String(raw.into())),
            Err(_) => toml::Value::String(raw.into()),
        };
        insert(&mut self.doc, &path, value.clone())
            .map_err(|e| RunnerError::Config(format!("--set {assignment}: {e}")))?;
        if !TOP_KEYS.contains(&path[0].as_str()) {
            self.sets.push((path, value));
        }
        Ok(())
    }

    /// The configuration, validated.
    pub fn build(&self) -> RunnerResult<RunConfig> {
        let src = &self.source;
        let mut doc = self.doc.clone();
        let mut cfg = RunConfig::default();
        if let Some(v) = doc.remove("backend") {
            cfg.backend = v
                .as_str()
                .ok_or_else(|| RunnerError::Config(format!("{src}: backend must be a string")))?
                .to_string();
        }
        if let Some(v) = doc.remove("families") {
            let list = v.as_array().ok_or_else(|| {
                RunnerError::Config(format!("{src}: families must be a list of names"))
            })?;
            cfg.families = list
                .iter()
                .map(|x| {
                    x.as_str().map(str::to_string).ok_or_else(|| {
                        RunnerError::Config(format!("{src}: families must be a list of names"))
                    })
                })
                .collect::<RunnerResult<_>>()?;
        }
        if let Some(v) = doc.remove("overrides") {
            let toml::Value::Table(t) = v else {
                return Err(RunnerError::Config(format!(
                    "{src}: overrides must be a table of family tables"
                )));
            };
            for (family, over) in t {
                let toml::Value::Table(over) = over else {
                    return Err(RunnerError::Config(format!(
                        "{src}: overrides.{family} must be a table of stage tables"
                    )));
                };
                cfg.overrides.insert(family, over);
            }
        }
        cfg.defaults = doc.try_into().map_err(|e| {
            RunnerError::Config(format!(
                "{src}: {e}(top-level keys besides the stage tables: backend, families, overrides)"
            ))
        })?;
        cfg.sets = self.sets.clone();
        cfg.validate()?;
        Ok(cfg)
    }
}

impl Default for ConfigLoader {
    fn default() -> Self {
        Self::new()
    }
}

/// Merges `over` into `base`: tables recursively, anything else replaced.
pub(super) fn merge(base: &mut toml::Table, over: &toml::Table) {
    for (k, v) in over {
        match (base.get_mut(k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            _ => {
                base.insert(k.clone(), v.clone());
            }
        }
    }
}

/// Sets `path` in `table`, creating intermediate tables.
pub(super) fn insert(
    table: &mut toml::Table,
    path: &[String],
    value: toml::Value,
) -> Result<(), String> {
    let (last, parents) = path.split_last().ok_or("empty key")?;
    let mut t = table;
    for (i, p) in parents.iter().enumerate() {
        let entry = t
            .entry(p.clone())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        t = entry
            .as_table_mut()
            .ok_or_else(|| format!("`{}` is not a table", path[..=i].join(".")))?;
    }
    t.insert(last.clone(), value);
    Ok(())
}

/// Removes `path` from `table` if present.
pub(super) fn remove(table: &mut toml::Table, path: &[String]) {
    let Some((last, parents)) = path.split_last() else {
        return;
    };
    let mut t = table;
    for p in parents {
        match t.get_mut(p).and_then(toml::Value::as_table_mut) {
            Some(next) => t = next,
            None => return,
        }
    }
    t.remove(last);
}
