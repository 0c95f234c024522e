//! The reports: Table I beside the paper's numbers (Markdown, CSV, JSON), per-step rewards,
//! plots and the provenance manifest.
//!
//! # How the table counts
//! The paper's Table I gives, per environment, the number of test tasks `j`, the environment
//! steps `j × 500 × 5` and one "total reward during meta-testing" per method. We read that figure
//! as the sum of the rewards of **all** those steps: every test task, every one of the 5 seeds,
//! 500 control steps each. Our headline number is computed the same way. Seeds are the
//! independent unit: for every seed `k` the total `T_k` over all test tasks' steps run with it;
//! the interval of the total is a 95 % percentile bootstrap of `Σ T_k` over seeds
//! ([`crate::stats`]), paired differences of two methods resample the per-seed differences of
//! the same (task, seed) episodes, and the CSV and JSON also give the per-seed figures.
//!
//! This file holds the figures ([`table_row`]: a family's outcome into one row of the table);
//! `markdown` writes `table.md`, `csv` the CSV files, `html` the run folder's `index.html` and
//! `write` the run folder's reports and manifest.

mod csv;
pub mod html;
pub(crate) mod markdown;
mod write;

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::metatest::{PostureCounts, Promises};
use super::paper::{paper_row, title};
use super::stats::{Interval, PairedDifference, bootstrap_sum, paired_difference};
use super::store::derive_seed;
use super::{EpisodeResult, FamilyConfig, Method, Split};
use mac_rl::physics::TaskParams;

pub use csv::{rewards_csv, table_csv};
pub use markdown::{INTERPRETATION, markdown};
pub use write::{write_page, write_reports};

/// Format version of `table.json` and `manifest.json`.
pub const REPORT_FORMAT: u32 = 1;

/// A meta-task as run: name, perturbation and the hash of the compiled model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaskRecord {
    /// Meta-task name.
    pub name: String,
    /// Its perturbations.
    pub params: TaskParams,
    /// Hash of the robot model as compiled after the perturbation (hex).
    pub model_hash: String,
}

/// Everything one family's run produced.
#[derive(Debug, Clone)]
pub struct FamilyOutcome {
    /// Family name.
    pub name: String,
    /// Its resolved configuration.
    pub config: FamilyConfig,
    /// Task name.
    pub task_name: String,
    /// Training tasks.
    pub train: Vec<TaskRecord>,
    /// Test tasks.
    pub test: Vec<TaskRecord>,
    /// Reference task.
    pub reference: TaskRecord,
    /// Index of the reference task among the training tasks.
    pub reference_index: Option<usize>,
    /// Test tasks run (indices).
    pub tasks: Vec<usize>,
    /// Episodes per method.
    pub episodes: BTreeMap<Method, Vec<EpisodeResult>>,
    /// Whether the episodes carry posture data.
    pub has_posture: bool,
    /// Stage name → key.
    pub stage_keys: BTreeMap<String, String>,
}

impl FamilyOutcome {
    /// Sets [`FamilyOutcome::has_posture`] from the episodes.
    pub fn with_posture_flag(mut self) -> Self {
        self.has_posture = self.episodes.values().flatten().any(|e| !e.up_z.is_empty());
        self
    }

    /// Environment steps per method: tasks × seeds × steps.
    pub fn env_steps(&self) -> usize {
        self.tasks.len() * self.config.test.seeds * self.config.test.steps_per_task
    }
}

/// One method's figures in one family.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MethodStats {
    /// Method.
    pub method: Method,
    /// Sum of the rewards of all steps (all tasks, seeds and steps): the table's figure.
    pub total: f64,
    /// `seeds × std` of the per-seed totals (the older spread on the table's scale; kept in the
    /// files for comparison, no longer printed: [`MethodStats::interval`] is the statistic).
    pub std: f64,
    /// 95 % percentile-bootstrap interval of the total over seeds ([`crate::stats`]); `None`
    /// with fewer than [`crate::stats::MIN_SEEDS_FOR_INTERVAL`] seeds.
    #[serde(default)]
    pub interval: Option<Interval>,
    /// Total per test task run (all seeds), in the order of [`TableRow::task_names`].
    #[serde(default)]
    pub per_task: Vec<f64>,
    /// Per-seed totals over all test tasks, in seed order.
    pub per_seed: Vec<f64>,
    /// Mean per-seed total.
    pub per_seed_mean: f64,
    /// Sample standard deviation of the per-seed totals.
    pub per_seed_std: f64,
    /// Mean reward per step.
    pub per_step: f64,
    /// The paper's figure, if it has one.
    pub paper: Option<f64>,
    /// Episodes counted.
    pub episodes: usize,
    /// Environment resets inside the runs (falls or time limits).
    pub resets: usize,
    /// Of those, falls (terminations).
    pub terminations: usize,
    /// Upside-down / rolling steps, for robots with a posture probe.
    pub posture: Option<PostureCounts>,
    /// The same per test task, in the order of [`TableRow::task_names`], with the first step
    /// upside down of each seed (empty without a probe, and in summaries written before it).
    #[serde(default)]
    pub per_task_posture: Vec<TaskPosture>,
    /// The adapted model's predicted reward of the executed steps against the obtained one,
    /// when every episode recorded its predictions.
    #[serde(default)]
    pub promises: Option<Promises>,
}

/// A method's posture on one test task, over all its seeds.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TaskPosture {
    /// Steps of the task's episodes.
    pub steps: usize,
    /// Their upside-down and rolling steps.
    pub counts: PostureCounts,
    /// Per seed, in seed order: the first step after which the torso was upside down (`None`
    /// when it never was).
    pub first_upside_down: Vec<Option<usize>>,
}

/// One row of the table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TableRow {
    /// Family name.
    pub family: String,
    /// Display name.
    pub title: String,
    /// Test tasks run.
    pub tasks: usize,
    /// Environment steps per method.
    pub env_steps: usize,
    /// The paper's environment steps, if it has the row.
    pub paper_env_steps: Option<usize>,
    /// Per method, in column order.
    pub methods: Vec<MethodStats>,
    /// Which episodes: the published test split or the validation split.
    #[serde(default)]
    pub split: Split,
    /// Names of the test tasks run, in the order of [`MethodStats::per_task`].
    #[serde(default)]
    pub task_names: Vec<String>,
    /// Seeds behind every interval of the row.
    #[serde(default)]
    pub seeds: usize,
    /// Paired differences of methods on the same (task, seed) episodes ([`PAIRS`]).
    #[serde(default)]
    pub paired: Vec<Paired>,
    /// MAC ≥ FMPC (the paper: everywhere), when both ran.
    pub mac_ge_fmpc: Option<bool>,
    /// MAC > RMPC (the paper: everywhere except Ant-gravity), when both ran.
    pub mac_gt_rmpc: Option<bool>,
    /// MAC (paper) ≥ FMPC, when both ran.
    pub mac_paper_ge_fmpc: Option<bool>,
    /// MAC (paper) > RMPC, when both ran.
    pub mac_paper_gt_rmpc: Option<bool>,
}

/// A paired difference `a − b` of two methods of a row.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Paired {
    /// The method whose total comes first.
    pub a: Method,
    /// The method subtracted.
    pub b: Method,
    /// The difference, its interval and verdict.
    pub difference: PairedDifference,
}

/// The paired differences every table gives, when both methods ran: the paper's claims (MAC
/// over both baselines, FMPC over RMPC), the paper's MAC likewise, and each MAC against the
/// reference it follows; beyond the paper, each ensemble method against its single-network
/// self, and MAC against FMPC on the ensemble.
pub const PAIRS: [(Method, Method); 10] = [
    (Method::Mac, Method::Fmpc),
    (Method::Mac, Method::Rmpc),
    (Method::MacPaper, Method::Fmpc),
    (Method::MacPaper, Method::Rmpc),
    (Method::Fmpc, Method::Rmpc),
    (Method::Mac, Method::Reference),
    (Method::MacPaper, Method::Reference),
    (Method::FmpcEnsemble, Method::Fmpc),
    (Method::MacEnsemble, Method::Mac),
    (Method::MacEnsemble, Method::FmpcEnsemble),
];

impl TableRow {
    /// The paired difference `a − b`, when both ran.
    pub fn paired(&self, a: Method, b: Method) -> Option<&PairedDifference> {
        self.paired
            .iter()
            .find(|p| p.a == a && p.b == b)
            .map(|p| &p.difference)
    }

    /// The paper's two orderings (≥ FMPC, > RMPC) for a MAC method.
    pub fn orderings(&self, mac: Method) -> (Option<bool>, Option<bool>) {
        match mac {
            Method::MacPaper => (self.mac_paper_ge_fmpc, self.mac_paper_gt_rmpc),
            _ => (self.mac_ge_fmpc, self.mac_gt_rmpc),
        }
    }
}

fn mean_std(xs: &[f64]) -> (f64, f64) {
    let n = xs.len() as f64;
    if xs.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let m = xs.iter().sum::<f64>() / n;
    let v = if xs.len() > 1 {
        xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)
    } else {
        0.0
    };
    (m, v.sqrt())
}

/// The first step (0-based) after which the episode's torso was upside down, if it ever was.
/// (Here rather than on [`EpisodeResult`]: the meta-test's sources key its cached episodes,
/// and a report needs no new episodes.)
fn first_upside_down(e: &EpisodeResult, cfg: &crate::PostureConfig) -> Option<usize> {
    e.up_z
        .iter()
        .position(|&u| f64::from(u) < cfg.upside_down_below)
}

/// The posture of the episodes of task `task`, with the first flip of each seed in `seeds`.
fn task_posture(
    eps: &[EpisodeResult],
    task: usize,
    seeds: &[u64],
    cfg: &crate::PostureConfig,
) -> TaskPosture {
    let mine: Vec<&EpisodeResult> = eps.iter().filter(|e| e.task == task).collect();
    let mut out = TaskPosture::default();
    for e in &mine {
        out.steps += e.rewards.len();
        if let Some(p) = e.posture_counts(cfg) {
            out.counts.upside_down += p.upside_down;
            out.counts.rolling += p.rolling;
            out.counts.either += p.either;
        }
    }
    out.first_upside_down = seeds
        .iter()
        .map(|s| {
            mine.iter()
                .filter(|e| e.seed == *s)
                .find_map(|e| first_upside_down(e, cfg))
        })
        .collect();
    out
}

/// The table row of a family.
pub fn table_row(o: &FamilyOutcome) -> TableRow {
    let seeds = o.config.test.env_seeds();
    let paper = paper_row(&o.name);
    let mut methods = Vec::new();
    for (&method, eps) in &o.episodes {
        let per_seed: Vec<f64> = seeds
            .iter()
            .map(|s| {
                eps.iter()
                    .filter(|e| e.seed == *s)
                    .map(EpisodeResult::total)
                    .sum()
            })
            .collect();
        let (m, sd) = mean_std(&per_seed);
        let per_task: Vec<f64> = o
            .tasks
            .iter()
            .map(|t| {
                eps.iter()
                    .filter(|e| e.task == *t)
                    .map(EpisodeResult::total)
                    .sum()
            })
            .collect();
        let interval = bootstrap_sum(
            &per_seed,
            derive_seed(o.config.plot.bootstrap_seed, &[method as u64]),
        );
        let n = per_seed.len() as f64;
        let steps: usize = eps.iter().map(|e| e.rewards.len()).sum();
        let total: f64 = eps.iter().map(EpisodeResult::total).sum();
        let posture = if o.has_posture {
            let mut c = PostureCounts::default();
            for e in eps {
                if let Some(p) = e.posture_counts(&o.config.posture) {
                    c.upside_down += p.upside_down;
                    c.rolling += p.rolling;
                    c.either += p.either;
                }
            }
            Some(c)
        } else {
            None
        };
        let per_task_posture = if o.has_posture {
            o.tasks
                .iter()
                .map(|t| task_posture(eps, *t, &seeds, &o.config.posture))
                .collect()
        } else {
            Vec::new()
        };
        let promises = eps.iter().try_fold(Promises::default(), |mut acc, e| {
            acc.merge(&e.promises(&o.config.posture)?);
            Some(acc)
        });
        methods.push(MethodStats {
            method,
            total,
            std: n * sd,
            interval,
            per_task,
            per_seed_mean: m,
            per_seed_std: sd,
            per_seed,
            per_step: total / steps.max(1) as f64,
            paper: paper.and_then(|p| p.total(method)),
            episodes: eps.len(),
            resets: eps.iter().map(|e| e.resets.len()).sum(),
            terminations: eps.iter().map(|e| e.terminations).sum(),
            posture,
            per_task_posture,
            promises,
        });
    }
    methods.sort_by_key(|m| m.method);
    let get = |m: Method| methods.iter().find(|s| s.method == m).map(|s| s.total);
    let (r, f, mac) = (get(Method::Rmpc), get(Method::Fmpc), get(Method::Mac));
    let paper_mac = get(Method::MacPaper);
    let seeds_of = |m: Method| methods.iter().find(|s| s.method == m).map(|s| &s.per_seed);
    let paired = PAIRS
        .iter()
        .enumerate()
        .filter_map(|(i, &(a, b))| {
            let seed = derive_seed(o.config.plot.bootstrap_seed, &[100 + i as u64]);
            let difference = paired_difference(seeds_of(a)?, seeds_of(b)?, seed)?;
            Some(Paired { a, b, difference })
        })
        .collect();
    TableRow {
        split: o.config.test.split,
        task_names: o
            .tasks
            .iter()
            .map(|t| {
                o.test
                    .get(*t)
                    .map_or_else(|| format!("task {t}"), |r| r.name.clone())
            })
            .collect(),
        seeds: seeds.len(),
        paired,
        family: o.name.clone(),
        title: title(&o.name),
        tasks: o.tasks.len(),
        env_steps: o.env_steps(),
        paper_env_steps: paper.map(|p| p.env_steps),
        mac_ge_fmpc: mac.zip(f).map(|(a, b)| a >= b),
        mac_gt_rmpc: mac.zip(r).map(|(a, b)| a > b),
        mac_paper_ge_fmpc: paper_mac.zip(f).map(|(a, b)| a >= b),
        mac_paper_gt_rmpc: paper_mac.zip(r).map(|(a, b)| a > b),
        methods,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_flip_is_the_first_step_upside_down() {
        let ep = |up_z: Vec<f32>| EpisodeResult {
            family: "f".into(),
            method: Method::Mac,
            task: 0,
            task_name: "t".into(),
            seed: 0,
            planner_seed: 0,
            model_hash: String::new(),
            rewards: vec![0.0; up_z.len()],
            resets: Vec::new(),
            terminations: 0,
            tilt_rate: vec![0.0; up_z.len()],
            up_z,
            likely_task: Vec::new(),
            predicted_rewards: Vec::new(),
            divergences: Vec::new(),
            actions: Vec::new(),
            seconds: 0.0,
        };
        let cfg = crate::PostureConfig::default();
        assert_eq!(
            first_upside_down(&ep(vec![0.9, 0.2, -0.5, 0.8]), &cfg),
            Some(2)
        );
        assert_eq!(first_upside_down(&ep(vec![0.9, 0.2]), &cfg), None);
    }

    #[test]
    fn mean_std_of_seeds() {
        let (m, s) = mean_std(&[1.0, 2.0, 3.0]);
        assert!((m - 2.0).abs() < 1e-12 && (s - 1.0).abs() < 1e-12);
        assert_eq!(mean_std(&[4.0]), (4.0, 0.0));
    }
}

/// Rows and method figures for the tests of the reports and of the published pages.
#[cfg(test)]
pub(crate) mod fixtures {
    use super::{MethodStats, PAIRS, Paired, TableRow};
    use crate::Method;
    use crate::config::Split;
    use crate::stats::paired_difference;

    /// A method's figures with only the total and the per-seed totals set (the interval follows
    /// from those when there are enough seeds).
    pub(crate) fn stats(method: Method, per_seed: &[f64]) -> MethodStats {
        MethodStats {
            method,
            total: per_seed.iter().sum(),
            std: 0.0,
            interval: crate::stats::bootstrap_sum(per_seed, 0),
            per_task: Vec::new(),
            per_seed: per_seed.to_vec(),
            per_seed_mean: 0.0,
            per_seed_std: 0.0,
            per_step: 0.0,
            paper: None,
            episodes: 5,
            resets: 0,
            terminations: 0,
            posture: None,
            per_task_posture: Vec::new(),
            promises: None,
        }
    }

    /// A row of one environment with the given methods and their paired differences.
    pub(crate) fn row_of(methods: Vec<MethodStats>) -> TableRow {
        let paired = PAIRS
            .iter()
            .filter_map(|&(a, b)| {
                let find = |m: Method| methods.iter().find(|x| x.method == m);
                let difference = paired_difference(&find(a)?.per_seed, &find(b)?.per_seed, 0)?;
                Some(Paired { a, b, difference })
            })
            .collect();
        TableRow {
            family: "f".into(),
            title: "F".into(),
            tasks: 1,
            env_steps: 2500,
            paper_env_steps: None,
            split: Split::Test,
            task_names: vec!["t".into()],
            seeds: methods.first().map_or(0, |m| m.per_seed.len()),
            paired,
            methods,
            mac_ge_fmpc: None,
            mac_gt_rmpc: None,
            mac_paper_ge_fmpc: None,
            mac_paper_gt_rmpc: None,
        }
    }
}
