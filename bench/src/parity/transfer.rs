//! Sim-to-sim transfer as a table: the quick preset's Table I row with every training stage on
//! one engine and the meta-test on the other (`[transfer] train_backend`), beside the rows
//! trained and tested on one engine.

use std::fmt::Write as _;
use std::path::Path;

use crate::report::markdown::with_interval;
use crate::results::TableFile;
use crate::store::read_json;
use crate::{Method, RunnerResult};

/// The engines, in the table's order.
const ENGINES: [&str; 2] = ["mujoco", "rapier"];

/// The folder of the summary trained on `train` and tested on `test`: the quick preset's own
/// summary when both are MuJoCo (the preset's home), else `sim2sim/<train>-<test>/`.
fn summary_dir(results: &Path, train: &str, test: &str, family: &str) -> std::path::PathBuf {
    if (train, test) == ("mujoco", "mujoco") {
        results.join("quick/test").join(family)
    } else {
        results
            .join("sim2sim")
            .join(format!("{train}-{test}"))
            .join("test")
            .join(family)
    }
}

/// The published summary in `dir` (its table and the short commit it was run at), if any.
fn summary(dir: &Path) -> RunnerResult<Option<(TableFile, String)>> {
    let Some(table) = read_json::<TableFile>(&dir.join("table.json"))? else {
        return Ok(None);
    };
    let manifest: serde_json::Value = read_json(&dir.join("manifest.json"))?.unwrap_or_default();
    let commit = manifest["provenance"]["git_commit"]
        .as_str()
        .map_or("unknown".to_string(), |c| c.chars().take(7).collect());
    Ok(Some((table, commit)))
}

/// The generated block of docs/backends.md: for each family with a crossed summary in
/// `results/sim2sim/`, one row per (training engine, meta-test engine) saved.
pub fn transfer_block(results: &Path) -> RunnerResult<String> {
    let mut families: Vec<String> = Vec::new();
    for dir in std::fs::read_dir(results.join("sim2sim"))
        .into_iter()
        .flatten()
        .flatten()
    {
        for fam in std::fs::read_dir(dir.path().join("test"))
            .into_iter()
            .flatten()
            .flatten()
        {
            let name = fam.file_name().to_string_lossy().into_owned();
            if !families.contains(&name) {
                families.push(name);
            }
        }
    }
    families.sort();
    if families.is_empty() {
        return Ok("No crossed run is published yet (`results/sim2sim/`).\n".into());
    }
    let mut out = String::new();
    for family in families {
        let _ = writeln!(
            out,
            "#### {}\n\n| trained on → meta-tested on | RMPC | FMPC | MAC (paper) | MAC | \
             reference alone | upside down or rolling: FMPC, MAC | commit |\n|---|---|---|---|---|---|---|---|",
            crate::paper::title(&family)
        );
        for train in ENGINES {
            for test in ENGINES {
                let dir = summary_dir(results, train, test, &family);
                let Some((table, commit)) = summary(&dir)? else {
                    continue;
                };
                let Some(row) = table.rows.first() else {
                    continue;
                };
                let flipped = |m: Method| {
                    row.flipped_percent(m)
                        .map_or("–".to_string(), |x| format!("{x:.1} %"))
                };
                let _ = writeln!(
                    out,
                    "| {train} → {test} | {} | {}, {} | `{commit}` |",
                    row.total_cells(),
                    flipped(Method::Fmpc),
                    flipped(Method::Mac),
                );
            }
        }
        out.push('\n');
        out.push_str(&policy_rows(results, &family)?);
    }
    Ok(out)
}

/// The reference policy alone across the engines: SAC trained on MuJoCo (the shipped
/// reference, read from the rows above) and SAC trained on Rapier at the quick preset's budget
/// (`sim2sim/sac-rapier-<tested>/`), each on both engines.
fn policy_rows(results: &Path, family: &str) -> RunnerResult<String> {
    let mut rows = String::new();
    for train in ENGINES {
        for test in ENGINES {
            let dir = if train == "mujoco" {
                summary_dir(results, train, test, family)
            } else {
                summary_dir(results, &format!("sac-{train}"), test, family)
            };
            let Some((table, commit)) = summary(&dir)? else {
                continue;
            };
            let Some(s) = table
                .rows
                .first()
                .and_then(|r| r.methods.iter().find(|s| s.method == Method::Reference))
            else {
                continue;
            };
            let env_steps = table.rows.first().map_or(1, |r| r.env_steps.max(1));
            let posture = s.posture.map_or("–".to_string(), |p| {
                format!("{:.1} %", 100.0 * p.upside_down as f64 / env_steps as f64)
            });
            let _ = writeln!(
                rows,
                "| {train} | {test} | {} | {posture} | `{commit}` |",
                with_interval(s.total, s.interval)
            );
        }
    }
    if rows.is_empty() {
        return Ok(String::new());
    }
    Ok(format!(
        "The reference policy alone (SAC, deterministic actions), trained on one engine and run \
         on each:\n\n| SAC trained on | run on | total | upside down | commit |\n|---|---|---|---|---|\n\
         {rows}\n"
    ))
}
