//! The committed run summaries (`results/`) and the pages generated from them.
//!
//! Every figure the README and `docs/` publish comes from here, never typed by hand:
//! - [`publish`] copies the small summary of a finished run folder — `table.json` (the rows with
//!   their per-seed figures, intervals and paired differences, and the stages' wall times) and
//!   `manifest.json` (commit, CPU, threads, command, preset hash, seeds, configuration) — into
//!   `results/<preset>/<split>/<family>/`, one folder per family, no model files;
//! - [`load`] reads that tree back;
//! - [`generated_pages`] renders the blocks between `<!-- generated:NAME begin -->` and
//!   `<!-- generated:NAME end -->` markers of `README.md` (`headline`, and `fresh-clone` from
//!   [`super::fresh_clone`]), `docs/results.md`
//!   (`results`), `docs/deviations.md` (`deviations`, and `ablation` from [`super::ablation`]),
//!   `docs/analysis/quick-preset.md`
//!   (`quick-tuning`) and `docs/performance.md` (`performance`, from the benchmark summaries
//!   of [`super::performance`]) and `backends/rapier/README.md` (`urdf-corpus` and
//!   `urdf-speed`, from [`super::corpus`]); `mac-bench docs` writes them, and a
//!   test fails when the committed pages differ from what this renders.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::report::{INTERPRETATION, TableRow, markdown};
use super::store::{self, ensure_dir, write_json, write_text};
use super::{Method, RunnerError, RunnerResult, StageRecord};

/// `table.json` as the reports write it.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TableFile {
    /// Format version.
    pub format: u32,
    /// How the figures count (the report's interpretation note).
    #[serde(default)]
    pub interpretation: String,
    /// One row per family.
    pub rows: Vec<TableRow>,
    /// Every stage, with its wall time.
    #[serde(default)]
    pub stages: Vec<StageRecord>,
}

/// One published summary: a preset's run of one family on one split.
#[derive(Debug, Clone)]
pub struct Published {
    /// Preset name (`quick`, `cpu`).
    pub preset: String,
    /// `test` or `validation`.
    pub split: String,
    /// Family name.
    pub family: String,
    /// Its table (one row) and stages.
    pub table: TableFile,
    /// The run's manifest.
    pub manifest: serde_json::Value,
}

impl Published {
    /// The summary's folder under the results root.
    pub fn folder(&self, root: &Path) -> PathBuf {
        root.join(&self.preset).join(&self.split).join(&self.family)
    }

    /// A manifest field by JSON pointer (`/provenance/git_commit`), as text.
    fn field(&self, pointer: &str) -> Option<String> {
        let v = self.manifest.pointer(pointer)?;
        Some(v.as_str().map_or_else(|| v.to_string(), str::to_string))
    }

    /// One line saying where the figures come from: commit, date, CPU, threads, command.
    pub fn provenance_line(&self) -> String {
        let commit = self
            .field("/provenance/git_commit")
            .map_or("unknown commit".into(), |c| {
                format!("`{}`", &c[..c.len().min(7)])
            });
        let dirty = match self.manifest.pointer("/provenance/git_dirty") {
            Some(serde_json::Value::Bool(true)) => " (with uncommitted changes)",
            _ => "",
        };
        let date = self
            .manifest
            .get("created_unix_seconds")
            .and_then(serde_json::Value::as_u64)
            .map_or("unknown date".into(), date_of);
        let cpu = self
            .field("/provenance/cpu_model")
            .unwrap_or_else(|| "unknown CPU".into());
        let isa = self
            .field("/provenance/isa")
            .map_or(String::new(), |i| format!(", {i}"));
        let threads = self
            .field("/provenance/threads")
            .or_else(|| self.field("/available_parallelism"))
            .unwrap_or_else(|| "?".into());
        let work: f64 = self.table.stages.iter().map(|s| s.work_seconds).sum();
        let command = self
            .manifest
            .pointer("/provenance/command")
            .and_then(serde_json::Value::as_array)
            .map(|a| {
                let args: Vec<String> = a
                    .iter()
                    .skip(1)
                    .filter_map(|x| x.as_str().map(str::to_string))
                    .collect();
                format!("`mac-bench {}`", args.join(" "))
            })
            .unwrap_or_default();
        format!(
            "Commit {commit}{dirty}, {date}, {cpu}{isa}, {threads} threads; {:.1} min of stage \
             work; {command}.",
            work / 60.0
        )
    }
}

/// Copies the summary of the finished run folder `run` into `results_root/<name>/<split>/<family>/`
/// for each of its families; returns the folders written. Refuses a folder whose report is
/// missing or that lists missing work.
pub fn publish(run: &Path, results_root: &Path, name: &str) -> RunnerResult<Vec<PathBuf>> {
    if run.join("missing.txt").is_file() {
        return Err(RunnerError::Config(format!(
            "{}: the run is incomplete (missing.txt); finish it before publishing",
            run.display()
        )));
    }
    let table: TableFile = read_json(&run.join("table.json"))?;
    let manifest: serde_json::Value = read_json(&run.join("manifest.json"))?;
    let mut written = Vec::new();
    for row in &table.rows {
        let one = Published {
            preset: name.to_string(),
            split: row.split.as_str().to_string(),
            family: row.family.clone(),
            table: TableFile {
                format: table.format,
                interpretation: table.interpretation.clone(),
                rows: vec![row.clone()],
                stages: table
                    .stages
                    .iter()
                    .filter(|s| s.family == row.family)
                    .cloned()
                    .collect(),
            },
            manifest: manifest.clone(),
        };
        let dir = one.folder(results_root);
        ensure_dir(&dir)?;
        write_json(&dir.join("table.json"), &one.table)?;
        write_json(&dir.join("manifest.json"), &one.manifest)?;
        written.push(dir);
    }
    Ok(written)
}

/// A JSON file that must exist.
fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> RunnerResult<T> {
    store::read_json(path)?.ok_or_else(|| RunnerError::File {
        path: path.to_path_buf(),
        message: "missing (is this a finished run folder?)".into(),
    })
}

/// Every summary under `results_root` (`<preset>/<split>/<family>/table.json`), ordered by
/// preset (`quick`, `cpu`, then by name), split (test first) and the paper's family order.
pub fn load(results_root: &Path) -> RunnerResult<Vec<Published>> {
    let mut out = Vec::new();
    for preset in sorted_dirs(results_root)? {
        // Benchmark summaries, not run summaries (see `performance`).
        if preset == "performance" {
            continue;
        }
        for split in sorted_dirs(&results_root.join(&preset))? {
            for family in sorted_dirs(&results_root.join(&preset).join(&split))? {
                let dir = results_root.join(&preset).join(&split).join(&family);
                // A folder with only tuning steps (`steps/`) has no summary of its own yet.
                if !dir.join("table.json").is_file() {
                    continue;
                }
                out.push(Published {
                    table: read_json(&dir.join("table.json"))?,
                    manifest: read_json(&dir.join("manifest.json"))?,
                    preset: preset.clone(),
                    split: split.clone(),
                    family,
                });
            }
        }
    }
    let preset_rank = |p: &str| match p {
        "quick" => (0, String::new()),
        "cpu" => (1, String::new()),
        other => (2, other.to_string()),
    };
    let family_rank = |f: &str| {
        super::config::PAPER_FAMILIES
            .iter()
            .position(|x| *x == f)
            .unwrap_or(usize::MAX)
    };
    out.sort_by(|a, b| {
        (
            preset_rank(&a.preset),
            a.split != "test",
            family_rank(&a.family),
            &a.family,
        )
            .cmp(&(
                preset_rank(&b.preset),
                b.split != "test",
                family_rank(&b.family),
                &b.family,
            ))
    });
    Ok(out)
}

fn sorted_dirs(dir: &Path) -> RunnerResult<Vec<String>> {
    if !dir.is_dir() {
        return Ok(Vec::new());
    }
    let entries = std::fs::read_dir(dir).map_err(|e| RunnerError::File {
        path: dir.to_path_buf(),
        message: e.to_string(),
    })?;
    let mut names: Vec<String> = entries
        .flatten()
        .filter(|e| e.path().is_dir())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    Ok(names)
}

/// `YYYY-MM-DD` of a Unix time (UTC), by the days-from-civil inverse.
pub(crate) fn date_of(secs: u64) -> String {
    let days = (secs / 86_400) as i64 + 719_468;
    let era = days.div_euclid(146_097);
    let doe = days.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!("{year:04}-{month:02}-{day:02}")
}

/// The files of `dir` whose names end in `.ext`, sorted by path, with their text (none when
/// `dir` does not exist): the saved comparisons the oracle and parity blocks render.
pub fn saved_files(dir: &Path, ext: &str) -> RunnerResult<Vec<(PathBuf, String)>> {
    let mut files: Vec<PathBuf> = match std::fs::read_dir(dir) {
        Ok(entries) => entries
            .flatten()
            .map(|e| e.path())
            .filter(|p| p.extension().is_some_and(|x| x == ext))
            .collect(),
        Err(_) => Vec::new(),
    };
    files.sort();
    files
        .into_iter()
        .map(|path| {
            let text = std::fs::read_to_string(&path).map_err(|e| RunnerError::File {
                path: path.clone(),
                message: e.to_string(),
            })?;
            Ok((path, text))
        })
        .collect()
}

/// The README's headline: the published test-split rows of the `quick` and `cpu` presets, each
/// total with its interval, the ordering verdicts and where the figures come from.
pub fn headline(all: &[Published]) -> String {
    let shown: Vec<&Published> = all
        .iter()
        .filter(|p| p.split == "test" && (p.preset == "quick" || p.preset == "cpu"))
        .collect();
    if shown.is_empty() {
        return "No run summary is published yet (`results/` is empty).\n".into();
    }
    let mut s = String::from(
        "Total reward during meta-testing (every test task × seed × 500 steps), ours with its 95 % \
         bootstrap interval over seeds, beside the paper's Table I:\n\n\
         | preset | Environment | RMPC | FMPC | MAC (paper) | MAC | reference alone | paper RMPC / FMPC / MAC | MAC > both baselines |\n\
         |---|---|---|---|---|---|---|---|---|\n",
    );
    for p in &shown {
        for r in &p.table.rows {
            let paper = super::paper::paper_row(&r.family).map_or("–".into(), |q| {
                let f = |m: Method| q.total(m).map_or("–".into(), |x| format!("{x:.0}"));
                format!(
                    "{} / {} / {}",
                    f(Method::Rmpc),
                    f(Method::Fmpc),
                    f(Method::Mac)
                )
            });
            let verdict = |a: Method| {
                let v = |b: Method| r.paired(a, b).map(|d| d.verdict.word());
                match (v(Method::Fmpc), v(Method::Rmpc)) {
                    (Some(f), Some(g)) if f == g => f.to_string(),
                    (Some(f), Some(g)) => format!("FMPC: {f}, RMPC: {g}"),
                    _ => "–".into(),
                }
            };
            let _ = writeln!(
                s,
                "| `{}` | {} ({} seeds) | {} | {paper} | MAC: {}; MAC (paper): {} |",
                p.preset,
                r.title,
                r.seeds,
                r.total_cells(),
                verdict(Method::Mac),
                verdict(Method::MacPaper),
            );
        }
    }
    let _ = writeln!(s);
    for p in &shown {
        let _ = writeln!(s, "- `{}`, {}: {}", p.preset, p.family, p.provenance_line());
    }
    s
}

/// The "Beyond the paper" table: every published row of the `beyond` preset and of its
/// variants published as `beyond-<change>` (per family, validation split first), the ensemble
/// methods beside their single-network selves, each total with its interval, the share of
/// steps upside down or rolling, the paired verdicts of the ensemble against the single
/// network, and the paper's FMPC for the family.
pub fn beyond_block(all: &[Published]) -> String {
    // The preset's own runs, and variants published under `beyond-<change>` (validation
    // evidence for a setting).
    let mut shown: Vec<&Published> = all
        .iter()
        .filter(|p| p.preset == "beyond" || p.preset.starts_with("beyond-"))
        .collect();
    if shown.is_empty() {
        return "No `beyond` run summary is published yet.\n".into();
    }
    shown.sort_by_key(|p| (p.family.clone(), p.split != "validation", p.preset.clone()));
    let methods = [
        Method::Fmpc,
        Method::FmpcEnsemble,
        Method::Mac,
        Method::MacEnsemble,
        Method::Reference,
    ];
    let mut s = String::from(
        "| run | split | Environment | FMPC | FMPC ensemble | MAC | MAC ensemble | reference alone | \
         upside down or rolling: FMPC / FMPC ensemble / MAC / MAC ensemble | FMPC ensemble > \
         FMPC | MAC ensemble > MAC | paper FMPC |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for p in &shown {
        for r in &p.table.rows {
            let cells: Vec<String> = methods.iter().map(|m| r.total_cell(*m)).collect();
            let flipped: Vec<String> = methods[..4]
                .iter()
                .map(|m| {
                    r.flipped_percent(*m)
                        .map_or("–".into(), |x| format!("{x:.1} %"))
                })
                .collect();
            let verdict = |a: Method, b: Method| {
                r.paired(a, b).map_or("–".into(), |d| {
                    format!(
                        "{} ({})",
                        d.verdict.word(),
                        super::report::markdown::with_interval(d.total, d.interval)
                    )
                })
            };
            let paper = super::paper::paper_row(&r.family)
                .and_then(|q| q.total(Method::Fmpc))
                .map_or("–".into(), |x| format!("{x:.0}"));
            let _ = writeln!(
                s,
                "| `{}` | {} | {} ({} seeds) | {} | {} | {} | {} | {paper} |",
                p.preset,
                p.split,
                r.title,
                r.seeds,
                cells.join(" | "),
                flipped.join(" / "),
                verdict(Method::FmpcEnsemble, Method::Fmpc),
                verdict(Method::MacEnsemble, Method::Mac),
            );
        }
    }
    let _ = writeln!(s);
    s.push_str(&variant_differences(&shown));
    for p in &shown {
        let _ = writeln!(
            s,
            "- `{}`, {} split, {}: {} (`results/{}/{}/{}/`)",
            p.preset,
            p.split,
            p.family,
            p.provenance_line(),
            p.preset,
            p.split,
            p.family
        );
    }
    s
}

/// The runs of one split and family against each other, paired by seed (the later-made run −
/// the earlier), for every method both ran whose per-seed totals differ: the evidence a setting
/// of the preset was chosen on (κ, sampling, a planner). A comparison with a run whose totals
/// for the method equal one already listed is left out. Empty when no pair has such a method.
fn variant_differences(shown: &[&Published]) -> String {
    let made = |p: &Published| p.manifest["created_unix_seconds"].as_u64().unwrap_or(0);
    let mut runs: Vec<&Published> = shown.to_vec();
    runs.sort_by_key(|p| (made(p), p.preset.clone()));
    let mut s = String::new();
    for (j, late) in runs.iter().enumerate() {
        let Some(lr) = late.table.rows.first() else {
            continue;
        };
        for m in &lr.methods {
            let mut against: Vec<&[f64]> = Vec::new();
            for early in &runs[..j] {
                if (early.split.as_str(), early.family.as_str())
                    != (late.split.as_str(), late.family.as_str())
                {
                    continue;
                }
                let Some(b) = early
                    .table
                    .rows
                    .first()
                    .and_then(|r| r.methods.iter().find(|b| b.method == m.method))
                else {
                    continue;
                };
                if b.per_seed == m.per_seed || against.contains(&b.per_seed.as_slice()) {
                    continue;
                }
                against.push(&b.per_seed);
                // Seeded by the method, so a page regenerates to the same intervals.
                let Some(d) = super::stats::paired_difference(
                    &m.per_seed,
                    &b.per_seed,
                    200 + m.method as u64,
                ) else {
                    continue;
                };
                if s.is_empty() {
                    s.push_str(
                        "Runs of the same split against each other, paired by seed (the later \
                         run − the earlier; 95 % bootstrap interval over seeds), for the \
                         methods whose totals differ:\n\n\
                         | later run − earlier run | split | Environment | method | difference |\n\
                         |---|---|---|---|---|\n",
                    );
                }
                let _ = writeln!(
                    s,
                    "| `{}` − `{}` | {} | {} | {} | {} ({}) |",
                    late.preset,
                    early.preset,
                    late.split,
                    lr.title,
                    m.method.label(),
                    d.verdict.word(),
                    super::report::markdown::with_interval(d.total, d.interval)
                );
            }
        }
    }
    if !s.is_empty() {
        s.push('\n');
    }
    s
}

/// The results page: every published summary, preset by preset, with its full report.
pub fn results_page(all: &[Published]) -> String {
    let mut s = String::new();
    if all.is_empty() {
        s.push_str("No run summary is published yet.\n");
        return s;
    }
    let _ = writeln!(s, "How the figures count: {INTERPRETATION}\n");
    for p in all {
        let _ = writeln!(
            s,
            "## `{}` preset, {} split: {}\n\n{}\n\nSummary: `results/{}/{}/{}/`.\n",
            p.preset,
            p.split,
            p.table
                .rows
                .first()
                .map_or(p.family.as_str(), |r| r.title.as_str()),
            p.provenance_line(),
            p.preset,
            p.split,
            p.family
        );
        let md = markdown(&p.table.rows, &p.table.stages);
        // The report's own title and interpretation are said once above: demote its headings
        // under this section and drop the repeated note.
        for line in md.lines().skip(1) {
            if line == INTERPRETATION {
                continue;
            }
            if let Some(rest) = line.strip_prefix("## ") {
                let _ = writeln!(s, "### {rest}");
            } else {
                let _ = writeln!(s, "{line}");
            }
        }
        s.push('\n');
    }
    s
}

/// One tuning step (`steps.toml` beside the step folders).
#[derive(Debug, Clone, Deserialize)]
struct Step {
    name: String,
    #[serde(default)]
    from: Option<String>,
    change: String,
}

#[derive(Debug, Clone, Deserialize)]
struct Steps {
    step: Vec<Step>,
}

/// The table of the tuning steps under `dir` (`steps.toml` and a folder per step holding its
/// `table.json`): each step's totals with their bootstrap intervals and posture shares.
pub fn steps_table(dir: &Path) -> RunnerResult<String> {
    let path = dir.join("steps.toml");
    let text = std::fs::read_to_string(&path).map_err(|e| RunnerError::File {
        path: path.clone(),
        message: e.to_string(),
    })?;
    let steps: Steps = toml::from_str(&text).map_err(|e| RunnerError::File {
        path: path.clone(),
        message: e.to_string(),
    })?;
    let methods = [
        Method::Rmpc,
        Method::Fmpc,
        Method::MacPaper,
        Method::Mac,
        Method::Reference,
    ];
    let mut s = String::from(
        "| step | change | RMPC | FMPC | MAC (paper) | MAC | reference alone | upside down or rolling: RMPC / FMPC / MAC (paper) / MAC |\n\
         |---|---|---|---|---|---|---|---|\n",
    );
    for step in &steps.step {
        let table: TableFile = read_json(&dir.join(&step.name).join("table.json"))?;
        let row = table.rows.first().ok_or_else(|| RunnerError::File {
            path: dir.join(&step.name),
            message: "a table without rows".into(),
        })?;
        let change = match &step.from {
            Some(f) => format!("{f} {}", step.change),
            None => step.change.clone(),
        };
        let _ = write!(s, "| {} | {change} |", step.name);
        for m in methods {
            let cell = row
                .methods
                .iter()
                .find(|x| x.method == m)
                .map_or("–".into(), |x| {
                    // The run's own interval; files written before it was stored get one here.
                    let interval = x
                        .interval
                        .or_else(|| super::stats::bootstrap_sum(&x.per_seed, m as u64));
                    match interval {
                        Some(i) => format!("{:.0} [{:.0}, {:.0}]", x.total, i.lo, i.hi),
                        None => format!("{:.0}", x.total),
                    }
                });
            let _ = write!(s, " {cell} |");
        }
        let share = |m: Method| {
            row.flipped_percent(m)
                .map_or("–".into(), |x| format!("{x:.0} %"))
        };
        let _ = writeln!(
            s,
            " {} / {} / {} / {} |",
            share(Method::Rmpc),
            share(Method::Fmpc),
            share(Method::MacPaper),
            share(Method::Mac)
        );
    }
    Ok(s)
}

/// `text` with the block between `<!-- generated:NAME begin -->` and
/// `<!-- generated:NAME end -->` replaced by `body`; an error names the page and the marker
/// when either is missing.
pub fn replace_block(text: &str, name: &str, body: &str, page: &str) -> RunnerResult<String> {
    let begin = format!("<!-- generated:{name} begin -->");
    let end = format!("<!-- generated:{name} end -->");
    let missing = |m: &str| RunnerError::Config(format!("{page}: no `{m}` marker"));
    let b = text.find(&begin).ok_or_else(|| missing(&begin))? + begin.len();
    let e = text[b..].find(&end).ok_or_else(|| missing(&end))? + b;
    let body = body.trim_end();
    Ok(format!("{}\n{body}\n{}", &text[..b], &text[e..]))
}

/// The quick preset's tuning steps of every family that has some (`<family>/steps/` under
/// `validation_root`): HalfCheetah-disabled first (the family `make run` runs), then the others
/// in the paper's order, each under its own heading.
pub fn quick_tuning_block(validation_root: &Path) -> RunnerResult<String> {
    let mut families: Vec<&str> = vec!["half_cheetah_disabled"];
    families.extend(
        super::config::PAPER_FAMILIES
            .iter()
            .copied()
            .filter(|f| *f != "half_cheetah_disabled"),
    );
    let mut s = String::new();
    for family in families {
        let dir = validation_root.join(family).join("steps");
        if !dir.join("steps.toml").is_file() {
            continue;
        }
        let _ = writeln!(
            s,
            "### {}\n\n{}",
            super::paper::title(family),
            steps_table(&dir)?
        );
    }
    Ok(s)
}

/// The pages with their generated blocks rendered from `repo/results` and the shipped presets:
/// `(path relative to repo, new text)` for `README.md` (the headline, and the fresh-clone
/// records of [`super::fresh_clone`]), `docs/results.md`,
/// `docs/deviations.md`, `docs/analysis/quick-preset.md`, `docs/performance.md`,
/// `backends/rapier/README.md` (the URDF corpus of [`super::corpus`]) and
/// `docs/analysis/planners.md` (the planners on the true dynamics of [`super::oracle`]) and
/// `docs/backends.md` (one robot on both engines, [`super::parity`]).
pub fn generated_pages(repo: &Path) -> RunnerResult<Vec<(PathBuf, String)>> {
    let all = load(&repo.join("results"))?;
    let read = |rel: &str| {
        std::fs::read_to_string(repo.join(rel)).map_err(|e| RunnerError::File {
            path: repo.join(rel),
            message: e.to_string(),
        })
    };
    let mut pages: Vec<(PathBuf, String)> = Vec::new();
    for (rel, name, body) in [
        ("README.md", "headline", headline(&all)),
        (
            "README.md",
            "fresh-clone",
            super::fresh_clone::page_block(&repo.join("results/fresh-clone"))?,
        ),
        ("docs/results.md", "results", results_page(&all)),
        (
            "docs/deviations.md",
            "deviations",
            super::deviations::shipped_presets_block(repo)?,
        ),
        (
            "docs/deviations.md",
            "ablation",
            super::ablation::ablation_block(&all, "quick", "half_cheetah_disabled"),
        ),
        (
            "docs/analysis/quick-preset.md",
            "quick-tuning",
            quick_tuning_block(&repo.join("results/quick/validation"))?,
        ),
        (
            "docs/performance.md",
            "performance",
            super::performance::page_block(&super::performance::load(&repo.join("results"))?),
        ),
        (
            "backends/rapier/README.md",
            "urdf-corpus",
            super::corpus::page_block(&repo.join("results/urdf-corpus"))?,
        ),
        (
            "backends/rapier/README.md",
            "urdf-speed",
            super::corpus::speed_block(&repo.join("results/urdf-speed"))?,
        ),
        ("docs/analysis/beyond.md", "beyond", beyond_block(&all)),
        (
            "docs/analysis/planners.md",
            "oracle",
            super::oracle::page_block(&repo.join("results/oracle"))?,
        ),
        (
            "docs/backends.md",
            "parity",
            super::parity::page_block(&repo.join("results/parity"))?,
        ),
        (
            "docs/backends.md",
            "sim2sim",
            super::parity::transfer::transfer_block(&repo.join("results"))?,
        ),
    ] {
        // A page with several blocks takes them one after the other.
        match pages.iter_mut().find(|(p, _)| p == Path::new(rel)) {
            Some((_, text)) => *text = replace_block(text, name, &body, rel)?,
            None => {
                let text = replace_block(&read(rel)?, name, &body, rel)?;
                pages.push((PathBuf::from(rel), text));
            }
        }
    }
    Ok(pages)
}

/// Writes the generated pages into `repo`; returns those that changed.
pub fn write_pages(repo: &Path) -> RunnerResult<Vec<PathBuf>> {
    let mut changed = Vec::new();
    for (rel, text) in generated_pages(repo)? {
        let path = repo.join(&rel);
        if std::fs::read_to_string(&path).ok().as_deref() != Some(text.as_str()) {
            write_text(&path, &text)?;
            changed.push(rel);
        }
    }
    Ok(changed)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::MethodStats;

    /// A published validation summary of `family` with `methods`, made at `made`.
    fn published(preset: &str, family: &str, made: u64, methods: Vec<MethodStats>) -> Published {
        let mut row = crate::report::fixtures::row_of(methods);
        row.family = family.into();
        Published {
            preset: preset.into(),
            split: "validation".into(),
            family: family.into(),
            table: TableFile {
                format: 1,
                interpretation: String::new(),
                rows: vec![row],
                stages: Vec::new(),
            },
            manifest: serde_json::json!({ "created_unix_seconds": made }),
        }
    }

    #[test]
    fn runs_are_compared_later_minus_earlier_on_the_methods_a_change_moved() {
        use crate::report::fixtures::stats;
        let fmpc = stats(Method::Fmpc, &[10.0, 11.0, 12.0, 13.0, 14.0]);
        let k0 = published(
            "beyond-kappa0",
            "f",
            1,
            vec![fmpc.clone(), stats(Method::FmpcEnsemble, &[5.0; 5])],
        );
        // Made later: the same FMPC (not compared), a better ensemble.
        let k1 = published(
            "beyond-kappa1",
            "f",
            2,
            vec![fmpc.clone(), stats(Method::FmpcEnsemble, &[9.0; 5])],
        );
        // Another planner for FMPC, made last; another family is never compared.
        let icem = published(
            "beyond-icem",
            "f",
            3,
            vec![stats(Method::Fmpc, &[11.0, 12.0, 13.0, 14.0, 15.0])],
        );
        let other = published(
            "beyond-sample",
            "g",
            4,
            vec![stats(Method::FmpcEnsemble, &[1.0; 5])],
        );
        let s = variant_differences(&[&icem, &other, &k1, &k0]);
        let rows: Vec<&str> = s.lines().filter(|l| l.starts_with("| `")).collect();
        assert_eq!(rows.len(), 2, "{s}");
        assert!(
            rows[0].starts_with("| `beyond-kappa1` − `beyond-kappa0` |")
                && rows[0].contains("FMPC ensemble | holds (20 [20, 20])"),
            "{}",
            rows[0]
        );
        // iCEM against the FMPC both earlier runs share: listed once.
        assert!(
            rows[1].starts_with("| `beyond-icem` − `beyond-kappa0` |")
                && rows[1].contains("| FMPC | holds (5 [5, 5])"),
            "{}",
            rows[1]
        );
        assert!(variant_differences(&[&k0, &other]).is_empty());
    }

    #[test]
    fn dates_are_civil_dates() {
        assert_eq!(date_of(0), "1970-01-01");
        assert_eq!(date_of(951_782_400), "2000-02-29");
        assert_eq!(date_of(1_797_638_400), "2026-12-19");
    }

    #[test]
    fn a_block_is_replaced_between_its_markers_only() {
        let page = "a\n<!-- generated:x begin -->\nold\n<!-- generated:x end -->\nb\n";
        let new = replace_block(page, "x", "new\n", "p").expect("markers");
        assert_eq!(
            new,
            "a\n<!-- generated:x begin -->\nnew\n<!-- generated:x end -->\nb\n"
        );
        assert_eq!(replace_block(&new, "x", "new", "p").expect("again"), new);
        let err = replace_block("no markers", "x", "y", "page.md").unwrap_err();
        assert!(err.to_string().contains("page.md"), "{err}");
    }
}
