//! The ablation of our MAC's extras in `docs/deviations.md`, rendered from published runs: the
//! `quick` preset's own summaries of a family (every extra on) against variants published as
//! `ablation-<change>`, each a run of the MAC method alone with one `[mac]` field changed and the
//! preset's cache (the same data, models and reference). Each variant's change is read from its
//! manifest's configuration, not from its name; its total is paired by seed with the preset's
//! MAC on the same split.

use std::fmt::Write as _;

use super::report::markdown::with_interval;
use super::results::Published;
use super::{Method, RunConfig};

/// The `[mac]` settings a run resolved for `family`, through the runner's own resolution of
/// presets (defaults, the family's overrides, `--set`), as a TOML table; empty when the
/// manifest holds no configuration that loads.
fn mac_table(p: &Published, family: &str) -> toml::Table {
    p.manifest
        .get("config_toml")
        .and_then(serde_json::Value::as_str)
        .and_then(|t| RunConfig::from_toml(t, "a published manifest").ok())
        .and_then(|c| c.resolve(family).ok())
        .and_then(|f| toml::Table::try_from(&f.mac).ok())
        .unwrap_or_default()
}

/// Short text of a TOML value: floats as the shortest decimal of their `f32` (the planner's
/// precision), so `0.10000000149011612` reads `0.1`.
fn short(v: &toml::Value) -> String {
    match v {
        toml::Value::Float(x) => format!("{}", *x as f32),
        toml::Value::String(s) => format!("\"{s}\""),
        other => other.to_string(),
    }
}

/// The `[mac]` fields in which `variant` differs from `base`, as `` `field` = value `` (the
/// variant's value), comma-separated; `None` when it differs in none.
fn change(variant: &Published, base: &Published, family: &str) -> Option<String> {
    let (v, b) = (mac_table(variant, family), mac_table(base, family));
    let mut keys: Vec<&String> = v.keys().chain(b.keys()).collect();
    keys.sort();
    keys.dedup();
    let parts: Vec<String> = keys
        .into_iter()
        .filter(|k| v.get(*k) != b.get(*k))
        .map(|k| {
            let value = v.get(k).map_or("unset".into(), short);
            format!("`{k}` = {value}")
        })
        .collect();
    (!parts.is_empty()).then(|| parts.join(", "))
}

/// The ablation table of `family`: per split (validation first), the preset's MAC, each
/// `ablation-*` variant's MAC with its paired difference from it, the paper's MAC and the
/// baselines for scale; then where each run comes from.
pub fn ablation_block(all: &[Published], preset: &str, family: &str) -> String {
    let mut s = String::new();
    let mut sources: Vec<&Published> = Vec::new();
    for split in ["validation", "test"] {
        let Some(base) = all
            .iter()
            .find(|p| p.preset == preset && p.split == split && p.family == family)
        else {
            continue;
        };
        let Some(row) = base.table.rows.first() else {
            continue;
        };
        let mut variants: Vec<&Published> = all
            .iter()
            .filter(|p| p.preset.starts_with("ablation-") && p.split == split && p.family == family)
            .collect();
        if variants.is_empty() {
            continue;
        }
        variants.sort_by_key(|p| p.preset.clone());
        if s.is_empty() {
            let _ = writeln!(
                s,
                "| {} split, {} ({} seeds) | total reward | upside down or rolling | − the preset's MAC, paired by seed |\n|---|---|---|---|",
                split, row.title, row.seeds
            );
        } else {
            let _ = writeln!(
                s,
                "| **{} split**, {} ({} seeds) | | | |",
                split, row.title, row.seeds
            );
        }
        let flipped = |r: &super::report::TableRow, m: Method| {
            r.flipped_percent(m)
                .map_or("–".into(), |x| format!("{x:.1} %"))
        };
        let base_mac = row.methods.iter().find(|m| m.method == Method::Mac);
        let _ = writeln!(
            s,
            "| MAC, ours (every extra, `{preset}`) | **{}** | {} | |",
            row.total_cell(Method::Mac),
            flipped(row, Method::Mac)
        );
        sources.push(base);
        for v in variants {
            let Some(vr) = v.table.rows.first() else {
                continue;
            };
            let Some(vm) = vr.methods.iter().find(|m| m.method == Method::Mac) else {
                continue;
            };
            let label = change(v, base, family).unwrap_or_else(|| "no `[mac]` change".into());
            // Seeded by the run's name, so the page regenerates to the same interval.
            let seed = 300 + v.preset.bytes().map(u64::from).sum::<u64>();
            let diff = base_mac
                .and_then(|b| super::stats::paired_difference(&vm.per_seed, &b.per_seed, seed))
                .map_or("–".into(), |d| {
                    format!(
                        "{} ({})",
                        d.verdict.word(),
                        with_interval(d.total, d.interval)
                    )
                });
            let _ = writeln!(
                s,
                "| with {label} (`{}`) | {} | {} | {diff} |",
                v.preset,
                vr.total_cell(Method::Mac),
                flipped(vr, Method::Mac)
            );
            sources.push(v);
        }
        for (m, name) in [
            (Method::MacPaper, "MAC (paper)"),
            (Method::Fmpc, "FMPC, for scale"),
            (Method::Rmpc, "RMPC, for scale"),
        ] {
            let _ = writeln!(
                s,
                "| {name} | {} | {} | |",
                row.total_cell(m),
                flipped(row, m)
            );
        }
    }
    if s.is_empty() {
        return format!("No `ablation-*` run of {family} is published yet.\n");
    }
    s.push('\n');
    for p in sources {
        let _ = writeln!(
            s,
            "- `{}`, {} split: {} (`results/{}/{}/{}/`)",
            p.preset,
            p.split,
            p.provenance_line(),
            p.preset,
            p.split,
            p.family
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::fixtures::{row_of, stats};
    use crate::results::TableFile;
    use crate::stats::Verdict;

    /// A published summary of family `f` whose configuration has the `[mac]` table `mac`.
    fn run(preset: &str, split: &str, mac: &str, methods: Vec<(Method, [f64; 5])>) -> Published {
        let mut row = row_of(methods.iter().map(|(m, s)| stats(*m, s)).collect());
        row.family = "f".into();
        Published {
            preset: preset.into(),
            split: split.into(),
            family: "f".into(),
            table: TableFile {
                format: 1,
                interpretation: String::new(),
                rows: vec![row],
                stages: Vec::new(),
            },
            manifest: serde_json::json!({ "config_toml": format!("[mac]\n{mac}\n") }),
        }
    }

    #[test]
    fn a_variant_is_labelled_by_its_changed_field_and_paired_with_the_preset() {
        let base = run(
            "quick",
            "validation",
            "reference_fraction = 0.25\nreward_weight = 0.10000000149011612",
            vec![
                (Method::Mac, [100.0, 110.0, 120.0, 130.0, 140.0]),
                (Method::MacPaper, [50.0; 5]),
                (Method::Fmpc, [10.0; 5]),
                (Method::Rmpc, [5.0; 5]),
            ],
        );
        let off = run(
            "ablation-fraction-0",
            "validation",
            "reference_fraction = 0.0\nreward_weight = 0.10000000149011612",
            vec![(Method::Mac, [0.0, 10.0, 20.0, 30.0, 40.0])],
        );
        // Another split's variant is not paired with this split's preset run.
        let other = run(
            "ablation-weight-0",
            "test",
            "reference_fraction = 0.25\nreward_weight = 0.0",
            vec![(Method::Mac, [1.0; 5])],
        );
        let block = ablation_block(&[base, off, other], "quick", "f");
        assert!(
            block.contains("| validation split, F (5 seeds) |"),
            "{block}"
        );
        assert!(
            block.contains("| with `reference_fraction` = 0 (`ablation-fraction-0`) | "),
            "{block}"
        );
        // Every seed 100 lower: the paired difference is −500 and resolved.
        let line = block
            .lines()
            .find(|l| l.contains("ablation-fraction-0"))
            .unwrap();
        assert!(line.contains("-500"), "{line}");
        assert!(line.contains(Verdict::Fails.word()), "{line}");
        assert!(!block.contains("test split"), "{block}");
        assert!(!block.contains("reward_weight"), "{block}");
        assert!(block.contains("| MAC (paper) | 250"), "{block}");
        assert!(ablation_block(&[], "quick", "f").starts_with("No `ablation-*` run"));
    }
}
