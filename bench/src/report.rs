//! The reports: Table I beside the paper's numbers (Markdown, CSV, JSON), per-step rewards,
//! plots and the provenance manifest.
//!
//! # How the table counts
//! The paper's Table I gives, per environment, the number of test tasks `j`, the environment
//! steps `j × 500 × 5` and one "total reward during meta-testing" per method. We read that figure
//! as the sum of the rewards of **all** those steps: every test task, every one of the 5 seeds,
//! 500 control steps each. Our headline number is computed the same way. For the spread we take,
//! for every seed `k`, the total `T_k` over all test tasks' steps run with that seed, scale it to
//! the table (`seeds × T_k`, what the table would show if every seed behaved like seed `k`) and
//! report the mean ± sample standard deviation of those: the mean equals the sum over all steps,
//! and the deviation is `seeds × std(T_k)`. The CSV and JSON also give the per-seed figures.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::config::PAPER_FAMILIES;
use super::metatest::{PostureCounts, Promises};
use super::paper::{paper_row, title};
use super::pipeline::StageRecord;
use super::plot::plot_rewards;
use super::store::{derive_seed, ensure_dir, write_json, write_text};
use super::{EnvFactory, EpisodeResult, FamilyConfig, Method, Provenance, RunConfig, RunnerResult};
use mac_rl::physics::TaskParams;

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
    /// `seeds × std` of the per-seed totals (the spread on the table's scale).
    pub std: f64,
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
    /// The adapted model's predicted reward of the executed steps against the obtained one,
    /// when every episode recorded its predictions.
    #[serde(default)]
    pub promises: Option<Promises>,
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
    /// MAC ≥ FMPC (the paper: everywhere), when both ran.
    pub mac_ge_fmpc: Option<bool>,
    /// MAC > RMPC (the paper: everywhere except Ant-gravity), when both ran.
    pub mac_gt_rmpc: Option<bool>,
    /// MAC (paper) ≥ FMPC, when both ran.
    pub mac_paper_ge_fmpc: Option<bool>,
    /// MAC (paper) > RMPC, when both ran.
    pub mac_paper_gt_rmpc: Option<bool>,
}

impl TableRow {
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
        let promises = eps.iter().try_fold(Promises::default(), |mut acc, e| {
            acc.merge(&e.promises(&o.config.posture)?);
            Some(acc)
        });
        methods.push(MethodStats {
            method,
            total,
            std: n * sd,
            per_seed_mean: m,
            per_seed_std: sd,
            per_seed,
            per_step: total / steps.max(1) as f64,
            paper: paper.and_then(|p| p.total(method)),
            episodes: eps.len(),
            resets: eps.iter().map(|e| e.resets.len()).sum(),
            terminations: eps.iter().map(|e| e.terminations).sum(),
            posture,
            promises,
        });
    }
    methods.sort_by_key(|m| m.method);
    let get = |m: Method| methods.iter().find(|s| s.method == m).map(|s| s.total);
    let (r, f, mac) = (get(Method::Rmpc), get(Method::Fmpc), get(Method::Mac));
    let paper_mac = get(Method::MacPaper);
    TableRow {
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

fn fmt_num(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.0}")
    } else {
        "–".into()
    }
}

fn yes_no(b: Option<bool>) -> &'static str {
    match b {
        Some(true) => "yes",
        Some(false) => "no",
        None => "–",
    }
}

/// One cell of the ordering table: yes / no, marked when the MAC method `mac` and `other` differ
/// by less than the larger of their spreads, so a reader does not take noise for an ordering.
fn ordering_cell(row: &TableRow, holds: Option<bool>, mac: Method, other: Method) -> String {
    let stats = |m: Method| row.methods.iter().find(|s| s.method == m);
    let close = stats(mac)
        .zip(stats(other))
        .is_some_and(|(a, b)| (a.total - b.total).abs() < a.std.max(b.std));
    let word = yes_no(holds);
    if close && holds.is_some() {
        format!("{word} (within the spread)")
    } else {
        word.to_string()
    }
}

/// The interpretation note printed under every table.
pub const INTERPRETATION: &str = "Total reward during meta-testing, summed over every step of \
every test task and seed (the paper's reading: env steps = tasks × steps × seeds). Ours: that \
sum ± the standard deviation over seeds of the per-seed totals scaled by the number of seeds \
(the spread of what the table would show if every seed behaved like that one). A new task every \
`steps_per_task` control steps, online adaptation every step; when the robot falls the \
environment is reset and the run continues until all steps are done.";

/// The table as Markdown.
pub fn markdown(rows: &[TableRow], stages: &[StageRecord]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# Table I — total reward during meta-testing (ours, then the paper's)\n"
    );
    let methods: Vec<Method> = Method::ALL
        .into_iter()
        .filter(|m| {
            rows.iter()
                .any(|r| r.methods.iter().any(|x| x.method == *m))
        })
        .collect();
    // The paper has one MAC: both MAC columns of ours compare with it, shown once.
    let paper_methods: Vec<Method> = methods
        .iter()
        .copied()
        .filter(|m| *m != Method::MacPaper || !methods.contains(&Method::Mac))
        .filter(|m| *m != Method::Reference)
        .collect();
    let _ = write!(s, "| Environment | tasks | env steps |");
    for m in &methods {
        let _ = write!(s, " {m} |");
    }
    for m in &paper_methods {
        let name = if *m == Method::MacPaper {
            Method::Mac
        } else {
            *m
        };
        let _ = write!(s, " paper {name} |");
    }
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "|{}",
        "---|".repeat(3 + methods.len() + paper_methods.len())
    );
    for r in rows {
        let steps = match r.paper_env_steps {
            Some(p) if p != r.env_steps => format!("{} (paper {p})", r.env_steps),
            _ => r.env_steps.to_string(),
        };
        let _ = write!(s, "| {} | {} | {steps} |", r.title, r.tasks);
        for m in &methods {
            match r.methods.iter().find(|x| x.method == *m) {
                Some(x) => {
                    let _ = write!(s, " {} ± {} |", fmt_num(x.total), fmt_num(x.std));
                }
                None => s.push_str(" – |"),
            }
        }
        for m in &paper_methods {
            let p = r
                .methods
                .iter()
                .find(|x| x.method == *m)
                .and_then(|x| x.paper)
                .or_else(|| paper_row(&r.family).and_then(|p| p.total(*m)));
            let _ = write!(s, " {} |", p.map_or("–".into(), fmt_num));
        }
        let _ = writeln!(s);
    }
    let _ = writeln!(s, "\n{INTERPRETATION}");
    if rows.iter().any(|r| r.family == PAPER_FAMILIES[0]) {
        let _ = writeln!(
            s,
            "\nPaper footnote (Ant-gravity, RMPC): the robot jumps and rolls, which earns high reward."
        );
    }

    let with_posture: Vec<&TableRow> = rows
        .iter()
        .filter(|r| r.methods.iter().any(|m| m.posture.is_some()))
        .collect();
    if !with_posture.is_empty() {
        let _ = writeln!(
            s,
            "\n## Steps with the torso upside down or rolling (of env steps)\n"
        );
        let _ = write!(s, "| Environment |");
        for m in &methods {
            let _ = write!(s, " {m} |");
        }
        let _ = writeln!(s);
        let _ = writeln!(s, "|{}", "---|".repeat(1 + methods.len()));
        for r in with_posture {
            let _ = write!(s, "| {} |", r.title);
            for m in &methods {
                match r
                    .methods
                    .iter()
                    .find(|x| x.method == *m)
                    .and_then(|x| x.posture)
                {
                    Some(p) => {
                        let pct = 100.0 * p.either as f64 / r.env_steps.max(1) as f64;
                        let _ = write!(
                            s,
                            " {} ({pct:.1} %; upside down {}, rolling {}) |",
                            p.either, p.upside_down, p.rolling
                        );
                    }
                    None => s.push_str(" – |"),
                }
            }
            let _ = writeln!(s);
        }
    }

    let promised: Vec<(&TableRow, &MethodStats, Promises)> = rows
        .iter()
        .flat_map(|r| r.methods.iter().map(move |m| (r, m)))
        .filter_map(|(r, m)| Some((r, m, m.promises?)))
        .collect();
    if !promised.is_empty() {
        let _ = writeln!(
            s,
            "\n## Reward per step: predicted by the adapted model when planned / obtained\n\n\
             Where the prediction exceeds what the step earned, the planner is exploiting the \
             model's errors.\n\n\
             | Environment | method | upright steps | predicted | obtained | upside-down or rolling \
             steps | predicted | obtained |\n|---|---|---|---|---|---|---|---|"
        );
        let per = |x: f64, n: usize| {
            if n == 0 {
                "–".to_string()
            } else {
                format!("{:.3}", x / n as f64)
            }
        };
        for (r, m, p) in promised {
            let (u, f) = (p.upright, p.flipped);
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {} | {} | {} |",
                r.title,
                m.method,
                u.steps,
                per(u.predicted, u.steps),
                per(u.obtained, u.steps),
                f.steps,
                per(f.predicted, f.steps),
                per(f.obtained, f.steps)
            );
        }
    }

    let macs: Vec<Method> = [Method::MacPaper, Method::Mac]
        .into_iter()
        .filter(|m| methods.contains(m))
        .collect();
    // Without a MAC column there is no ordering to check (a run of the baselines alone).
    if !macs.is_empty() {
        let _ = write!(s, "\n## The paper's ordering\n\n| Environment |");
        for m in &macs {
            let _ = write!(s, " {m} ≥ FMPC | {m} > RMPC (paper: not on Ant-gravity) |");
        }
        let _ = writeln!(s, "\n|{}", "---|".repeat(1 + 2 * macs.len()));
        for r in rows {
            let _ = write!(s, "| {} |", r.title);
            for &m in &macs {
                let (ge_fmpc, gt_rmpc) = r.orderings(m);
                let _ = write!(
                    s,
                    " {} | {} |",
                    ordering_cell(r, ge_fmpc, m, Method::Fmpc),
                    ordering_cell(r, gt_rmpc, m, Method::Rmpc)
                );
            }
            let _ = writeln!(s);
        }
    }

    // MAC follows its reference: what the reference earns alone is the bar MAC has to clear.
    if methods.contains(&Method::Reference) && !macs.is_empty() {
        let _ = write!(
            s,
            "\n## MAC against its reference alone\n\n| Environment | reference alone |"
        );
        for m in &macs {
            let _ = write!(s, " {m} | {m} / reference alone |");
        }
        let _ = writeln!(s, "\n|{}", "---|".repeat(2 + 2 * macs.len()));
        for r in rows {
            let total = |m: Method| r.methods.iter().find(|x| x.method == m).map(|x| x.total);
            let reference = total(Method::Reference);
            let _ = write!(
                s,
                "| {} | {} |",
                r.title,
                reference.map_or("–".into(), fmt_num)
            );
            for &m in &macs {
                let ratio = match (total(m), reference) {
                    (Some(a), Some(b)) if b.abs() > 0.0 => format!("{:.0} %", 100.0 * a / b),
                    _ => "–".into(),
                };
                let _ = write!(s, " {} | {ratio} |", total(m).map_or("–".into(), fmt_num));
            }
            let _ = writeln!(s);
        }
    }

    if !stages.is_empty() {
        let _ = writeln!(
            s,
            "\n## Wall time per stage\n\n| Environment | stage | status | work (s) | this run (s) | result |\n|---|---|---|---|---|---|"
        );
        for st in stages {
            let _ = writeln!(
                s,
                "| {} | {} | {:?} | {:.1} | {:.1} | {} |",
                title(&st.family),
                st.stage,
                st.status,
                st.work_seconds,
                st.seconds,
                st.detail
            );
        }
    }
    s
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// The table as CSV, one line per (family, method).
pub fn table_csv(rows: &[TableRow]) -> String {
    let mut s = String::from(
        "family,title,tasks,env_steps,method,total,std,per_seed_mean,per_seed_std,per_step,\
         paper_total,paper_env_steps,episodes,resets,terminations,upside_down_steps,\
         rolling_steps,upside_down_or_rolling_steps\n",
    );
    let opt = |x: Option<String>| x.unwrap_or_default();
    for r in rows {
        for m in &r.methods {
            let p = m.posture;
            let _ = writeln!(
                s,
                "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
                r.family,
                csv_field(&r.title),
                r.tasks,
                r.env_steps,
                m.method.as_str(),
                m.total,
                m.std,
                m.per_seed_mean,
                m.per_seed_std,
                m.per_step,
                opt(m.paper.map(|x| x.to_string())),
                opt(r.paper_env_steps.map(|x| x.to_string())),
                m.episodes,
                m.resets,
                m.terminations,
                opt(p.map(|p| p.upside_down.to_string())),
                opt(p.map(|p| p.rolling.to_string())),
                opt(p.map(|p| p.either.to_string())),
            );
        }
    }
    s
}

/// Per-step rewards of every episode of a family as CSV, with the training embedding the
/// adaptation of each step started from (`embedding`, −1 for the MLP: the one actually used,
/// whatever `adapt.selection` says).
pub fn rewards_csv(o: &FamilyOutcome) -> String {
    let mut s = String::from(
        "family,method,task,task_name,seed,planner_seed,step,reward,env_reset,up_z,tilt_rate,embedding,predicted_reward\n",
    );
    for eps in o.episodes.values() {
        for e in eps {
            let name = csv_field(&e.task_name);
            for (t, r) in e.rewards.iter().enumerate() {
                let reset = u8::from(e.resets.contains(&t));
                let (u, w) = match (e.up_z.get(t), e.tilt_rate.get(t)) {
                    (Some(u), Some(w)) => (u.to_string(), w.to_string()),
                    _ => (String::new(), String::new()),
                };
                let emb = e.likely_task.get(t).map_or(String::new(), i32::to_string);
                let pred = e
                    .predicted_rewards
                    .get(t)
                    .map_or(String::new(), f64::to_string);
                let _ = writeln!(
                    s,
                    "{},{},{},{name},{},{},{t},{r},{reset},{u},{w},{emb},{pred}",
                    e.family,
                    e.method.as_str(),
                    e.task,
                    e.seed,
                    e.planner_seed
                );
            }
        }
    }
    s
}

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
    for o in outcomes {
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
    Ok(md)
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_std_of_seeds() {
        let (m, s) = mean_std(&[1.0, 2.0, 3.0]);
        assert!((m - 2.0).abs() < 1e-12 && (s - 1.0).abs() < 1e-12);
        assert_eq!(mean_std(&[4.0]), (4.0, 0.0));
    }

    /// A method's figures with only the total and its spread set.
    fn stats(method: Method, total: f64, std: f64) -> MethodStats {
        MethodStats {
            method,
            total,
            std,
            per_seed: Vec::new(),
            per_seed_mean: 0.0,
            per_seed_std: 0.0,
            per_step: 0.0,
            paper: None,
            episodes: 5,
            resets: 0,
            terminations: 0,
            posture: None,
            promises: None,
        }
    }

    /// A row of one environment with the given methods and no ordering computed.
    fn row_of(methods: Vec<MethodStats>) -> TableRow {
        TableRow {
            family: "f".into(),
            title: "F".into(),
            tasks: 1,
            env_steps: 2500,
            paper_env_steps: None,
            methods,
            mac_ge_fmpc: None,
            mac_gt_rmpc: None,
            mac_paper_ge_fmpc: None,
            mac_paper_gt_rmpc: None,
        }
    }

    #[test]
    fn orderings_within_the_spread_are_marked() {
        let row = TableRow {
            mac_ge_fmpc: Some(true),
            mac_gt_rmpc: Some(true),
            ..row_of(vec![
                stats(Method::Rmpc, 114.0, 80.0),
                stats(Method::Fmpc, -400.0, 100.0),
                stats(Method::Mac, 134.0, 61.0),
            ])
        };
        let cell = |holds, other| ordering_cell(&row, holds, Method::Mac, other);
        assert_eq!(
            cell(row.mac_gt_rmpc, Method::Rmpc),
            "yes (within the spread)"
        );
        assert_eq!(cell(row.mac_ge_fmpc, Method::Fmpc), "yes");
        assert_eq!(cell(None, Method::Fmpc), "–");
    }

    #[test]
    fn the_ordering_section_needs_a_mac_column() {
        let baselines = row_of(vec![stats(Method::Fmpc, 2029.0, 137.0)]);
        let text = markdown(&[baselines], &[]);
        assert!(text.contains("2029 ± 137"), "{text}");
        assert!(!text.contains("The paper's ordering"), "{text}");
        let with_mac = row_of(vec![
            stats(Method::Fmpc, 2029.0, 137.0),
            stats(Method::Mac, 9000.0, 500.0),
        ]);
        let text = markdown(&[with_mac], &[]);
        assert!(text.contains("## The paper's ordering"), "{text}");
        assert!(text.contains("MAC ≥ FMPC"), "{text}");
    }

    #[test]
    fn the_reference_alone_has_a_column_but_no_paper_figure() {
        let row = row_of(vec![
            stats(Method::Fmpc, 2029.0, 137.0),
            stats(Method::Mac, 9000.0, 500.0),
            stats(Method::Reference, 12000.0, 300.0),
        ]);
        let text = markdown(&[row], &[]);
        let header = text
            .lines()
            .find(|l| l.starts_with("| Environment | tasks"))
            .unwrap();
        assert!(header.contains("| Reference alone |"), "{header}");
        assert!(!header.contains("paper Reference"), "{header}");
        assert!(text.contains("12000 ± 300"), "{text}");
        assert!(
            text.contains("## MAC against its reference alone"),
            "{text}"
        );
        assert!(text.contains("| F | 12000 | 9000 | 75 % |"), "{text}");
        // Without a MAC column there is nothing to compare with it.
        let alone = row_of(vec![stats(Method::Reference, 12000.0, 300.0)]);
        assert!(!markdown(&[alone], &[]).contains("against its reference"));
    }

    #[test]
    fn csv_quotes_commas() {
        assert_eq!(csv_field("a, b"), "\"a, b\"");
        assert_eq!(csv_field("plain"), "plain");
    }
}
