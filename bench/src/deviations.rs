//! Where a preset departs from the authors' settings, field by field, and why.
//!
//! The authors' settings are the `paper` preset (`presets/paper.toml`). For every family both
//! presets run, [`deviations`] resolves the two configurations, flattens them to dotted TOML
//! keys (`reptile.inner_lr`) and lists every key whose value differs. The reason for each comes
//! from one file of reasons keyed by field (`presets/reasons.toml`, [`Reasons`]), so a table
//! built from it cannot go stale: a new difference without a reason shows as "no reason given",
//! and a test refuses shipped presets with such rows.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use serde::Deserialize;

use super::{RunConfig, RunnerError, RunnerResult};

/// Why each field of a preset differs from the paper preset. In the file, a table `[all]` of
/// `"section.field" = "reason"` applies to every preset, and a table named after a preset
/// (`[cpu]`) applies to that one and wins over `[all]`. A key `"<family>:section.field"` is a
/// reason for one family only and wins over the plain key.
// No `deny_unknown_fields`: serde does not support it beside `flatten`.
#[derive(Debug, Clone, Default, Deserialize)]
pub struct Reasons {
    /// Reasons for every preset.
    #[serde(default)]
    all: BTreeMap<String, String>,
    /// Reasons per preset name.
    #[serde(flatten)]
    presets: BTreeMap<String, BTreeMap<String, String>>,
}

impl Reasons {
    /// Reads the reasons from TOML text (`source` names it in errors).
    pub fn from_toml(text: &str, source: &str) -> RunnerResult<Self> {
        toml::from_str(text).map_err(|e| RunnerError::Config(format!("{source}: {e}")))
    }

    /// The reason `preset` differs in `field` for `family`, if one is written down.
    pub fn reason(&self, preset: &str, family: &str, field: &str) -> Option<&str> {
        let family_key = format!("{family}:{field}");
        let own = self.presets.get(preset);
        [own, Some(&self.all)]
            .into_iter()
            .flatten()
            .find_map(|t| t.get(&family_key).or_else(|| t.get(field)))
            .map(String::as_str)
    }
}

/// One field in which a preset differs from the paper preset.
#[derive(Debug, Clone, PartialEq)]
pub struct Deviation {
    /// The families it holds for (every family both presets run, when it is the same in all).
    pub families: Vec<String>,
    /// Dotted key (`reptile.inner_lr`).
    pub field: String,
    /// The paper preset's value, as TOML (`–` when it does not set it).
    pub paper: String,
    /// This preset's value.
    pub ours: String,
    /// Why, from [`Reasons`].
    pub reason: Option<String>,
}

/// Fields that say how a run is computed or stored, not what it computes.
const NOT_SETTINGS: [&str; 3] = ["checkpoints.", "slurm.", "plot."];

/// Every field in which `preset` (named `name` for the reasons) differs from `paper`, over the
/// families both run, in field order; a difference shared by all those families is one row.
pub fn deviations(
    name: &str,
    preset: &RunConfig,
    paper: &RunConfig,
    reasons: &Reasons,
) -> RunnerResult<Vec<Deviation>> {
    let families: Vec<&String> = preset
        .families
        .iter()
        .filter(|f| paper.families.contains(f))
        .collect();
    // field -> (paper, ours) -> families
    let mut diffs: BTreeMap<String, BTreeMap<(String, String), Vec<String>>> = BTreeMap::new();
    for family in &families {
        let ours = flatten(&preset.resolve(family)?.to_toml()?)?;
        let theirs = flatten(&paper.resolve(family)?.to_toml()?)?;
        let keys: std::collections::BTreeSet<&String> = ours.keys().chain(theirs.keys()).collect();
        for key in keys {
            if NOT_SETTINGS.iter().any(|p| key.starts_with(p)) {
                continue;
            }
            let (a, b) = (theirs.get(key), ours.get(key));
            if a != b {
                let show = |v: Option<&String>| v.cloned().unwrap_or_else(|| "–".into());
                diffs
                    .entry(key.clone())
                    .or_default()
                    .entry((show(a), show(b)))
                    .or_default()
                    .push((*family).clone());
            }
        }
    }
    let mut out = Vec::new();
    for (field, by_value) in diffs {
        for ((paper_value, ours), fams) in by_value {
            let reason = fams
                .iter()
                .find_map(|f| reasons.reason(name, f, &field))
                .map(str::to_string);
            out.push(Deviation {
                families: fams,
                field: field.clone(),
                paper: paper_value,
                ours,
                reason,
            });
        }
    }
    Ok(out)
}

/// A resolved configuration's TOML as `dotted.key -> value` (values in TOML syntax).
fn flatten(text: &str) -> RunnerResult<BTreeMap<String, String>> {
    let table: toml::Table = text
        .parse()
        .map_err(|e| RunnerError::Config(format!("resolved configuration: {e}")))?;
    let mut out = BTreeMap::new();
    walk("", &table, &mut out);
    Ok(out)
}

fn walk(prefix: &str, table: &toml::Table, out: &mut BTreeMap<String, String>) {
    for (k, v) in table {
        let key = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            toml::Value::Table(t) => walk(&key, t, out),
            // Settings held as f32 come back widened (0.10000000149011612): show the f32.
            toml::Value::Float(x) if f64::from(*x as f32) == *x => {
                out.insert(key, format!("{}", *x as f32));
            }
            other => {
                out.insert(key, other.to_string());
            }
        }
    }
}

/// The deviations as a Markdown table, one row per field and value of this preset: where the
/// paper's value differs by family, the paper cell lists each value with its families.
/// `all_families` are the families both presets run ("every family" when a row holds for all).
pub fn markdown(rows: &[Deviation], all_families: &[String]) -> String {
    let mut s =
        String::from("| field | families | paper | this preset | why |\n|---|---|---|---|---|\n");
    let mut i = 0;
    while i < rows.len() {
        // Rows of one field with the same value of ours are one line.
        let mut j = i + 1;
        while j < rows.len() && rows[j].field == rows[i].field && rows[j].ours == rows[i].ours {
            j += 1;
        }
        let group = &rows[i..j];
        let mut fams: Vec<&String> = group.iter().flat_map(|d| &d.families).collect();
        fams.sort_by_key(|f| all_families.iter().position(|a| a == *f));
        let fams_cell = if fams.len() == all_families.len() && all_families.len() > 1 {
            "every family".to_string()
        } else {
            fams.iter()
                .map(|f| f.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        };
        let paper_cell = if group.len() == 1 {
            format!("`{}`", cell(&group[0].paper))
        } else {
            group
                .iter()
                .map(|d| format!("`{}` ({})", cell(&d.paper), d.families.join(", ")))
                .collect::<Vec<_>>()
                .join("; ")
        };
        let mut reasons: Vec<&str> = group
            .iter()
            .map(|d| d.reason.as_deref().unwrap_or("**no reason given**"))
            .collect();
        reasons.dedup();
        let _ = writeln!(
            s,
            "| `{}` | {fams_cell} | {paper_cell} | `{}` | {} |",
            group[0].field,
            cell(&group[0].ours),
            reasons.join(" ")
        );
        i = j;
    }
    s
}

/// The deviations of the shipped `quick` and `cpu` presets from `presets/paper.toml`, one table
/// each, for the deviations page.
pub fn shipped_presets_block(repo: &std::path::Path) -> RunnerResult<String> {
    let read = |rel: &str| {
        let path = repo.join(rel);
        std::fs::read_to_string(&path).map_err(|e| RunnerError::File {
            path,
            message: e.to_string(),
        })
    };
    let reasons = Reasons::from_toml(&read("presets/reasons.toml")?, "presets/reasons.toml")?;
    let paper = RunConfig::from_toml(&read("presets/paper.toml")?, "presets/paper.toml")?;
    let mut s = String::new();
    for name in ["quick", "cpu"] {
        let rel = format!("presets/{name}.toml");
        let preset = RunConfig::from_toml(&read(&rel)?, &rel)?;
        let rows = deviations(name, &preset, &paper, &reasons)?;
        let families: Vec<String> = preset
            .families
            .iter()
            .filter(|f| paper.families.contains(f))
            .cloned()
            .collect();
        let _ = writeln!(
            s,
            "### `{name}` (`{rel}`)\n\nGenerated by `mac-bench deviations --preset {name}`.\n\n{}",
            markdown(&rows, &families)
        );
    }
    Ok(s)
}

/// A value fit for a table cell (pipes escaped).
fn cell(v: &str) -> String {
    v.replace('|', "\\|")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config(text: &str) -> RunConfig {
        RunConfig::from_toml(text, "test").expect("valid preset")
    }

    #[test]
    fn a_differing_field_is_listed_once_with_its_reason() {
        let paper =
            config("backend = \"toy\"\nfamilies = [\"toy\"]\n[reptile]\niterations = 100\n");
        let ours = config("backend = \"toy\"\nfamilies = [\"toy\"]\n[reptile]\niterations = 10\n");
        let reasons = Reasons::from_toml(
            "[all]\n\"reptile.iterations\" = \"the budget\"\n[cpu]\n\"reptile.iterations\" = \"cpu's own\"\n",
            "test",
        )
        .expect("valid reasons");
        let rows = deviations("quick", &ours, &paper, &reasons).expect("resolves");
        assert_eq!(rows.len(), 1, "{rows:?}");
        assert_eq!(rows[0].field, "reptile.iterations");
        assert_eq!(
            (rows[0].paper.as_str(), rows[0].ours.as_str()),
            ("100", "10")
        );
        assert_eq!(rows[0].reason.as_deref(), Some("the budget"));
        let cpu = deviations("cpu", &ours, &paper, &reasons).expect("resolves");
        assert_eq!(cpu[0].reason.as_deref(), Some("cpu's own"));
        assert!(
            deviations("quick", &paper, &paper, &reasons)
                .expect("resolves")
                .is_empty()
        );
    }

    #[test]
    fn a_field_without_a_reason_says_so() {
        let paper = config("backend = \"toy\"\nfamilies = [\"toy\"]\n");
        let ours = config("backend = \"toy\"\nfamilies = [\"toy\"]\n[adapt]\nsteps = 3\n");
        let rows = deviations("quick", &ours, &paper, &Reasons::default()).expect("resolves");
        assert_eq!(rows.len(), 1);
        assert!(rows[0].reason.is_none());
        assert!(markdown(&rows, &["toy".into()]).contains("**no reason given**"));
    }

    #[test]
    fn a_family_key_wins_over_the_plain_key() {
        let r = Reasons::from_toml(
            "[all]\n\"test.seeds\" = \"plain\"\n\"ant_gravity:test.seeds\" = \"eight tasks\"\n",
            "test",
        )
        .expect("valid");
        assert_eq!(
            r.reason("cpu", "ant_gravity", "test.seeds"),
            Some("eight tasks")
        );
        assert_eq!(r.reason("cpu", "ant_disabled", "test.seeds"), Some("plain"));
        assert_eq!(r.reason("cpu", "ant_disabled", "test.steps"), None);
    }
}
