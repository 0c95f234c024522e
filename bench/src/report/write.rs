//! Writing a run folder's reports: the tables, per-step rewards, plots and the provenance
//! manifest.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Serialize;

use super::{
    FamilyOutcome, INTERPRETATION, REPORT_FORMAT, TableRow, TaskRecord, markdown, rewards_csv,
    table_csv, table_row,
};
use crate::paper::title;
use crate::pipeline::StageRecord;
use crate::plot::{Bar, plot_bars, plot_promises, plot_rewards};
use crate::stats::bootstrap_sum;
use crate::store::{derive_seed, ensure_dir, write_json, write_text};
use crate::{EnvFactory, EpisodeResult, FamilyConfig, Method, Provenance, RunConfig, RunnerResult};

/// Every seed a family's run used.
#[derive(Debug, Clone, Serialize)]
struct SeedRecord {
    data_base: u64,
    data_per_task: Vec<u64>,
    model_init: u64,
    reptile: u64,
    planner_base: BTreeMap<String, u64>,
    env: Vec<u64>,
    episodes: Vec<(String, usize, u64, u64)>,
}

#[derive(Debug, Clone, Serialize)]
struct FamilyManifest<'a> {
    name: &'a str,
    title: String,
    task: &'a str,
    config: &'a FamilyConfig,
    reference_index: Option<usize>,
    seeds: SeedRecord,
    /// Hashes of the robot models as compiled after each task's perturbation.
    train: &'a [TaskRecord],
    test: &'a [TaskRecord],
    reference: &'a TaskRecord,
    stage_keys: &'a BTreeMap<String, String>,
}

#[derive(Debug, Clone, Serialize)]
struct Manifest<'a> {
    format: u32,
    created_unix_seconds: u64,
    mac_rl_version: &'static str,
    backend: &'a str,
    backend_versions: Vec<(String, String)>,
    provenance: &'a Provenance,
    available_parallelism: usize,
    config_toml: String,
    interpretation: &'static str,
    families: Vec<FamilyManifest<'a>>,
    stages: &'a [StageRecord],
    outputs: Vec<String>,
}

/// Writes tables, per-step rewards, plots and the manifest into `out`; returns the Markdown table.
pub fn write_reports(
    out: &Path,
    outcomes: &[FamilyOutcome],
    stages: &[StageRecord],
    factory: &dyn EnvFactory,
    provenance: &Provenance,
    cfg: &RunConfig,
) -> RunnerResult<String> {
    let rows: Vec<TableRow> = outcomes.iter().map(table_row).collect();
    let md = markdown(&rows, stages);
    let mut outputs = vec![
        "table.md".to_string(),
        "table.csv".into(),
        "table.json".into(),
        "config.toml".into(),
    ];
    write_text(&out.join("table.md"), &md)?;
    write_text(&out.join("table.csv"), &table_csv(&rows))?;
    #[derive(Serialize)]
    struct TableJson<'a> {
        format: u32,
        interpretation: &'static str,
        rows: &'a [TableRow],
        stages: &'a [StageRecord],
    }
    write_json(
        &out.join("table.json"),
        &TableJson {
            format: REPORT_FORMAT,
            interpretation: INTERPRETATION,
            rows: &rows,
            stages,
        },
    )?;
    ensure_dir(&out.join("rewards"))?;
    ensure_dir(&out.join("plots"))?;
    let mut families = Vec::new();
    for (o, row) in outcomes.iter().zip(&rows) {
        let rel = format!("rewards/{}.csv", o.name);
        write_text(&out.join(&rel), &rewards_csv(o))?;
        outputs.push(rel);
        for &t in &o.tasks {
            let rel = format!("plots/{}-task{t}.svg", o.name);
            let name = o.test.get(t).map_or("", |r| r.name.as_str());
            let caption = format!(
                "{} — test task {t} ({name}): reward per step, mean over {} seeds, {}-step moving average",
                title(&o.name),
                o.config.test.seeds,
                o.config.plot.smooth
            );
            let series: Vec<(Method, Vec<f64>)> = o
                .episodes
                .iter()
                .map(|(m, eps)| (*m, seed_mean(eps, t, o.config.test.steps_per_task)))
                .collect();
            plot_rewards(&out.join(&rel), &caption, &series, o.config.plot.smooth)?;
            outputs.push(rel);
        }
        outputs.extend(write_summary_plots(out, o, row)?);
        let c = &o.config;
        let mut planner_base = BTreeMap::new();
        planner_base.insert("rmpc".to_string(), c.rmpc.seed);
        planner_base.insert("fmpc".to_string(), c.fmpc.seed);
        planner_base.insert("mac".to_string(), c.mac.seed);
        families.push(FamilyManifest {
            name: &o.name,
            title: title(&o.name),
            task: &o.task_name,
            config: c,
            reference_index: o.reference_index,
            seeds: SeedRecord {
                data_base: c.data.seed,
                data_per_task: (0..o.train.len() as u64)
                    .map(|i| derive_seed(c.data.seed, &[i]))
                    .collect(),
                model_init: c.model.seed,
                reptile: c.reptile.seed,
                planner_base,
                env: c.test.env_seeds(),
                episodes: o
                    .episodes
                    .values()
                    .flatten()
                    .map(|e| {
                        (
                            e.method.as_str().to_string(),
                            e.task,
                            e.seed,
                            e.planner_seed,
                        )
                    })
                    .collect(),
            },
            train: &o.train,
            test: &o.test,
            reference: &o.reference,
            stage_keys: &o.stage_keys,
        });
    }
    outputs.push("manifest.json".into());
    outputs.push("index.html".into());
    let manifest = Manifest {
        format: REPORT_FORMAT,
        created_unix_seconds: std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs()),
        mac_rl_version: env!("CARGO_PKG_VERSION"),
        backend: factory.backend(),
        backend_versions: factory.versions(),
        provenance,
        available_parallelism: std::thread::available_parallelism().map_or(1, |n| n.get()),
        config_toml: cfg.to_toml()?,
        interpretation: INTERPRETATION,
        families,
        stages,
        outputs,
    };
    write_json(&out.join("manifest.json"), &manifest)?;
    write_page(out)?;
    Ok(md)
}

/// Writes `index.html` into the run folder `out` from the files the report wrote there (the
/// tables of `table.md`, the plots the manifest lists, the manifest) and the videos in
/// `videos/` (each contact sheet inline, its MP4 beside it). `mac-bench video` calls it again
/// after drawing, so the page shows the videos without a new report.
pub fn write_page(out: &Path) -> RunnerResult<()> {
    let read = |rel: &str| {
        let path = out.join(rel);
        std::fs::read(&path).map_err(|e| crate::RunnerError::File {
            path: path.clone(),
            message: e.to_string(),
        })
    };
    let text = |rel: &str| read(rel).map(|b| String::from_utf8_lossy(&b).into_owned());
    let md = text("table.md")?;
    let manifest_json = text("manifest.json")?;
    let manifest: serde_json::Value =
        serde_json::from_str(&manifest_json).map_err(|e| crate::RunnerError::File {
            path: out.join("manifest.json"),
            message: e.to_string(),
        })?;
    let mut plots = Vec::new();
    for rel in manifest["outputs"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|f| f.as_str())
        .filter(|f| f.ends_with(".svg"))
    {
        plots.push(super::html::PagePlot {
            file: rel.to_string(),
            svg: text(rel)?,
        });
    }
    // The totals and promise plots of each family first, then its reward curves.
    plots.sort_by_key(|p| !(p.file.ends_with("-totals.svg") || p.file.ends_with("-promise.svg")));
    let mut videos = Vec::new();
    if let Ok(entries) = std::fs::read_dir(out.join("videos")) {
        let mut sheets: Vec<String> = entries
            .filter_map(|e| e.ok()?.file_name().into_string().ok())
            .filter(|f| f.ends_with(".png"))
            .collect();
        sheets.sort();
        for sheet in sheets {
            let stem = sheet.trim_end_matches(".png");
            let mp4 = format!("videos/{stem}.mp4");
            videos.push(super::html::PageVideo {
                name: stem.to_string(),
                sheet_png: read(&format!("videos/{sheet}"))?,
                mp4: out.join(&mp4).is_file().then_some(mp4),
            });
        }
    }
    let titles: Vec<&str> = manifest["families"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|f| f["title"].as_str())
        .collect();
    write_text(
        &out.join("index.html"),
        &super::html::index_html(
            &format!("mac-bench: {}", titles.join(", ")),
            &md,
            &plots,
            &videos,
            &manifest_json,
        ),
    )
}

/// The family's bar and promise plots (`plots/<family>-totals.svg`, `-promise.svg`); returns
/// the files written, relative to `out`.
fn write_summary_plots(out: &Path, o: &FamilyOutcome, row: &TableRow) -> RunnerResult<Vec<String>> {
    let mut written = Vec::new();
    let seed = o.config.plot.bootstrap_seed;
    // Each test task's total over seeds, then all tasks: the figure Table I shows.
    // With one test task its bar would repeat the total's.
    let tasks: &[usize] = if o.tasks.len() > 1 { &o.tasks } else { &[] };
    let mut groups: Vec<String> = tasks
        .iter()
        .map(|&t| {
            o.test
                .get(t)
                .map_or(format!("task {t}"), |r| r.name.clone())
        })
        .collect();
    groups.push("all test tasks".into());
    let mut bars = Vec::new();
    let mut marks = Vec::new();
    let paper = crate::paper::paper_row(&o.name);
    for (j, (m, eps)) in o.episodes.iter().enumerate() {
        let totals_of = |task: usize| -> Vec<f64> {
            // Per seed: the total of that task's episode(s) with that seed.
            let mut by_seed: BTreeMap<u64, f64> = BTreeMap::new();
            for e in eps.iter().filter(|e| e.task == task) {
                *by_seed.entry(e.seed).or_default() += e.total();
            }
            by_seed.into_values().collect()
        };
        let bar = |per_seed: Vec<f64>, k: u64| {
            let interval = bootstrap_sum(&per_seed, derive_seed(seed, &[*m as u64, 1000 + k]))
                .map(|i| (i.lo, i.hi));
            Bar {
                value: per_seed.iter().sum(),
                interval,
            }
        };
        let mut v: Vec<Bar> = tasks.iter().map(|&t| bar(totals_of(t), t as u64)).collect();
        // The total and its interval as the table gives them.
        v.push(match row.methods.iter().find(|x| x.method == *m) {
            Some(x) => Bar {
                value: x.total,
                interval: x.interval.map(|i| (i.lo, i.hi)),
            },
            None => Bar {
                value: eps.iter().map(EpisodeResult::total).sum(),
                interval: None,
            },
        });
        if let Some(x) = paper.and_then(|p| p.total(*m)) {
            marks.push((tasks.len(), j, x));
        }
        bars.push((*m, v));
    }
    let rel = format!("plots/{}-totals.svg", o.name);
    let caption = format!(
        "{}: total reward per test task and in all, {} seeds (whiskers: 95 % bootstrap; ticks: \
         the paper)",
        title(&o.name),
        o.config.test.seeds
    );
    plot_bars(
        &out.join(&rel),
        &caption,
        "total reward",
        &groups,
        &bars,
        &marks,
    )?;
    written.push(rel);
    // Predicted against obtained reward of every executed step, for the model-based methods.
    let series: Vec<(Method, Vec<(f64, f64)>)> = o
        .episodes
        .iter()
        .filter(|(_, eps)| eps.iter().any(|e| !e.predicted_rewards.is_empty()))
        .map(|(m, eps)| {
            let pairs = eps
                .iter()
                .flat_map(|e| {
                    e.predicted_rewards
                        .iter()
                        .copied()
                        .zip(e.rewards.iter().copied())
                })
                .collect();
            (*m, pairs)
        })
        .collect();
    if !series.is_empty() {
        let rel = format!("plots/{}-promise.svg", o.name);
        let caption = format!(
            "{}: reward per step, predicted by the adapted model when planned, against earned",
            title(&o.name)
        );
        plot_promises(&out.join(&rel), &caption, &series)?;
        written.push(rel);
    }
    Ok(written)
}

/// Mean over seeds of the per-step reward of test task `task`.
fn seed_mean(eps: &[EpisodeResult], task: usize, steps: usize) -> Vec<f64> {
    let runs: Vec<&EpisodeResult> = eps.iter().filter(|e| e.task == task).collect();
    (0..steps)
        .map(|t| {
            let v: Vec<f64> = runs
                .iter()
                .filter_map(|e| e.rewards.get(t).copied())
                .collect();
            v.iter().sum::<f64>() / v.len().max(1) as f64
        })
        .collect()
}
