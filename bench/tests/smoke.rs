//! The whole benchmark pipeline on the toy family at a tiny scale: the files it writes, the
//! table's shape, and that interrupted runs resume (REPTILE from its checkpoint, the meta-test
//! from the last finished episode) to the same result as an uninterrupted run, while a rerun of a
//! finished run reuses every stage.

#![allow(clippy::unwrap_used)] // test helpers: a failure should panic with its message

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use mac_bench::{
    ConfigLoader, Observer, Provenance, Run, RunConfig, RunSummary, RunnerError, Silent,
    StageProgress, StageStatus, ToyFactory, run,
};

const TINY: &str = r#"
backend = "toy"
families = ["toy"]
[data]
rollouts = 3
rollout_len = 40
[model]
hidden = [16, 16]
embedding_dim = 2
[reptile]
iterations = 30
inner_steps = 3
inner_lr = 0.01
[adapt]
window = 8
steps = 2
[rmpc]
population = 64
horizon = 3
[fmpc]
population = 64
horizon = 3
[mac]
population = 64
horizon = 3
elites = 8
[reference]
kind = "builtin"
[test]
steps_per_task = 20
seeds = 2
methods = ["rmpc", "fmpc", "mac"]   # MAC (paper) runs in the MuJoCo pipeline test
[checkpoints]
reptile_every = 10
"#;

fn config() -> RunConfig {
    RunConfig::from_toml(TINY, "tiny").unwrap()
}

/// The tiny configuration with `sets` applied in order (`--set` syntax).
fn tiny(sets: &[&str]) -> RunConfig {
    let mut l = ConfigLoader::from_toml(TINY, "tiny").unwrap();
    for s in sets {
        l.set(s).unwrap();
    }
    l.build().unwrap()
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mac-rl-smoke-{name}-{}", std::process::id()));
    std::fs::remove_dir_all(&d).ok();
    d
}

fn go(cfg: &RunConfig, out: &Path, observer: &dyn Observer) -> Result<RunSummary, RunnerError> {
    run(&Run {
        config: cfg,
        factory: &ToyFactory,
        out_dir: out.to_path_buf(),
        cache_dir: None,
        observer,
        provenance: Provenance::default(),
    })
}

/// Asks to stop once a stage whose label contains `label` has started and `interrupted` has
/// been asked `after` more times.
/// Interrupts the run after `after` polls once a stage whose label contains `label` has
/// started. Stages run side by side on rayon's threads; [`StopIn::own_thread`] counts only the
/// polls of the thread that opened the stage (a REPTILE stage polls from the one thread it
/// runs on), so the interruption falls on the same iteration whatever runs beside it.
struct StopIn {
    label: &'static str,
    after: usize,
    own_thread: bool,
    state: Mutex<(Option<std::thread::ThreadId>, usize)>,
}

impl StopIn {
    fn new(label: &'static str, after: usize) -> Self {
        Self {
            label,
            after,
            own_thread: false,
            state: Mutex::new((None, 0)),
        }
    }

    fn own_thread(label: &'static str, after: usize) -> Self {
        Self {
            own_thread: true,
            ..Self::new(label, after)
        }
    }
}

struct NoBar;
impl StageProgress for NoBar {
    fn set(&self, _done: u64) {}
}

impl Observer for StopIn {
    fn stage(&self, label: &str, _total: u64) -> Box<dyn StageProgress + '_> {
        let mut s = self.state.lock().unwrap();
        if label.contains(self.label) && s.0.is_none() {
            s.0 = Some(std::thread::current().id());
        }
        Box::new(NoBar)
    }
    fn interrupted(&self) -> bool {
        let mut s = self.state.lock().unwrap();
        let counts = match s.0 {
            Some(id) => !self.own_thread || id == std::thread::current().id(),
            None => false,
        };
        if counts {
            s.1 += 1;
        }
        s.0.is_some() && s.1 > self.after
    }
}

fn status(summary: &RunSummary, stage: &str) -> StageStatus {
    summary
        .stages
        .iter()
        .find(|s| s.stage == stage)
        .unwrap_or_else(|| panic!("no stage {stage} in {:?}", summary.stages))
        .status
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn pipeline_writes_the_table_and_resumes() {
    let cfg = config();

    // Reference: one uninterrupted run.
    let fresh = temp_dir("fresh");
    let s = go(&cfg, &fresh, &Silent).unwrap();
    assert_eq!(s.episodes_computed, 3 * 2 * 2);
    for st in &s.stages {
        let want = if st.stage == "reference" {
            StageStatus::Loaded
        } else {
            StageStatus::Computed
        };
        assert_eq!(st.status, want, "{st:?}");
    }
    for f in [
        "table.md",
        "table.csv",
        "table.json",
        "manifest.json",
        "config.toml",
        "rewards/toy.csv",
        "plots/toy-task0.svg",
        "plots/toy-task1.svg",
        "plots/toy-totals.svg",
        "plots/toy-promise.svg",
        "index.html",
    ] {
        assert!(fresh.join(f).is_file(), "missing {f}");
    }
    // Table shape: header + one line per method; env steps = 2 tasks × 20 steps × 2 seeds.
    let csv = read(&fresh.join("table.csv"));
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 4, "{csv}");
    for (line, m) in lines[1..].iter().zip(["rmpc", "fmpc", "mac"]) {
        let cols: Vec<&str> = line.split(',').collect();
        assert_eq!(&cols[..5], &["toy", "toy", "2", "80", m], "{line}");
        let total: f64 = cols[5].parse().unwrap();
        assert!(total.is_finite() && total != 0.0, "{line}");
    }
    let table: serde_json::Value = serde_json::from_str(&read(&fresh.join("table.json"))).unwrap();
    let row = &table["rows"][0];
    assert_eq!(row["env_steps"], 80);
    assert_eq!(row["methods"].as_array().unwrap().len(), 3);
    assert_eq!(row["methods"][0]["per_seed"].as_array().unwrap().len(), 2);
    // The total is the sum of the per-step rewards file.
    let rewards = read(&fresh.join("rewards/toy.csv"));
    assert_eq!(rewards.lines().count(), 1 + 3 * 2 * 2 * 20);
    let mac_sum: f64 = rewards
        .lines()
        .skip(1)
        .filter(|l| l.split(',').nth(1) == Some("mac"))
        .map(|l| l.rsplit(',').nth(5).unwrap().parse::<f64>().unwrap())
        .sum();
    let mac_total = row["methods"][2]["total"].as_f64().unwrap();
    assert!((mac_sum - mac_total).abs() < 1e-6 * mac_total.abs().max(1.0));
    // The last column is the model's promise for the step: a finite number on every line.
    assert!(
        rewards
            .lines()
            .next()
            .unwrap()
            .ends_with(",predicted_reward")
    );
    assert!(rewards.lines().skip(1).all(|l| {
        l.rsplit(',')
            .next()
            .and_then(|v| v.parse::<f64>().ok())
            .is_some_and(f64::is_finite)
    }));
    let md = read(&fresh.join("table.md"));
    assert!(md.contains("| toy | 2 | 80 |"), "{md}");
    assert!(md.contains("Reward per step: predicted"), "{md}");
    assert!(read(&fresh.join("plots/toy-task0.svg")).contains("<svg"));
    // The totals: both tasks and all of them, a bar per method in each (and one in the legend).
    let totals = read(&fresh.join("plots/toy-totals.svg"));
    assert!(totals.contains("all test tasks"), "{totals}");
    assert_eq!(
        totals.matches("fill=\"#2CA02C\"").count(),
        3 + 1,
        "MAC's bars"
    );
    // The promise: a point per step of every model-based method (3 × 80 < the cap).
    let promise = read(&fresh.join("plots/toy-promise.svg"));
    assert_eq!(
        promise.matches("<circle").count(),
        3 * 80 + 3,
        "points and legend"
    );
    let manifest: serde_json::Value =
        serde_json::from_str(&read(&fresh.join("manifest.json"))).unwrap();
    let fam = &manifest["families"][0];
    assert_eq!(fam["test"].as_array().unwrap().len(), 2);
    assert_eq!(fam["test"][0]["model_hash"].as_str().unwrap().len(), 16);
    assert_eq!(fam["seeds"]["env"], serde_json::json!([0, 1]));

    // A rerun reuses everything and gives the same table.
    let again = go(&cfg, &fresh, &Silent).unwrap();
    assert_eq!(again.episodes_computed, 0);
    assert_eq!(again.episodes_reused, 12);
    assert!(
        again
            .stages
            .iter()
            .all(|s| matches!(s.status, StageStatus::Reused | StageStatus::Loaded)),
        "{:?}",
        again.stages
    );
    assert_eq!(read(&fresh.join("table.csv")), csv);

    // Interrupted in the middle of REPTILE, then in the middle of the FMPC meta-test.
    let resumed = temp_dir("resumed");
    let err = go(&cfg, &resumed, &StopIn::own_thread("REPTILE MLP", 14)).unwrap_err();
    assert!(matches!(err, RunnerError::Interrupted), "{err}");
    let err = go(&cfg, &resumed, &StopIn::new("meta-test FMPC", 1)).unwrap_err();
    assert!(matches!(err, RunnerError::Interrupted), "{err}");
    let s = go(&cfg, &resumed, &Silent).unwrap();
    assert_eq!(status(&s, "data"), StageStatus::Reused);
    assert_eq!(status(&s, "model mlp"), StageStatus::Reused);
    assert_eq!(status(&s, "meta-test rmpc"), StageStatus::Reused);
    assert_eq!(status(&s, "meta-test fmpc"), StageStatus::Resumed);
    assert_eq!(status(&s, "meta-test mac"), StageStatus::Computed);
    assert_eq!(s.episodes_reused, 4 + 1);
    assert_eq!(s.episodes_computed, 3 + 4);
    // Resuming changed nothing: the same numbers as the uninterrupted run.
    assert_eq!(read(&resumed.join("table.csv")), csv);

    // A changed MAC setting reruns only MAC's meta-test.
    let s = go(&tiny(&["mac.horizon=2"]), &fresh, &Silent).unwrap();
    assert_eq!(status(&s, "meta-test fmpc"), StageStatus::Reused);
    assert_eq!(status(&s, "meta-test mac"), StageStatus::Computed);
    assert_eq!(s.episodes_computed, 4);

    // CEM for FMPC is a new planner: only FMPC's meta-test reruns, to other numbers.
    let s = go(&tiny(&["fmpc.cem.iterations=2"]), &fresh, &Silent).unwrap();
    assert_eq!(status(&s, "meta-test rmpc"), StageStatus::Reused);
    assert_eq!(status(&s, "meta-test fmpc"), StageStatus::Computed);
    assert_eq!(status(&s, "meta-test mac"), StageStatus::Reused);
    assert_eq!(s.episodes_computed, 4);
    assert_ne!(read(&fresh.join("table.csv")), csv);

    std::fs::remove_dir_all(&fresh).ok();
    std::fs::remove_dir_all(&resumed).ok();
}

/// The MLP's REPTILE stage folder in the toy run's cache.
fn mlp_stage(out: &Path) -> PathBuf {
    stage_dir(out, "model-mlp-")
}

/// The cache folder of the toy stage whose name starts with `prefix` in run folder `out`.
fn stage_dir(out: &Path, prefix: &str) -> PathBuf {
    std::fs::read_dir(out.join("cache/toy"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|d| d.file_name().unwrap().to_string_lossy().starts_with(prefix))
        .unwrap()
}

#[test]
fn an_interrupted_reptile_run_resumes_from_its_checkpoint() {
    let cfg = config();
    let out = temp_dir("reptile");
    let err = go(&cfg, &out, &StopIn::own_thread("REPTILE MLP", 14)).unwrap_err();
    assert!(matches!(err, RunnerError::Interrupted));
    // The checkpoint of the last finished iteration is on disk.
    let mlp = mlp_stage(&out);
    let partial: Vec<String> = std::fs::read_dir(&mlp)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with("partial-") && n.ends_with(".safetensors"))
        .collect();
    assert_eq!(partial, vec!["partial-000000015.safetensors".to_string()]);
    let s = go(&tiny(&["test.methods=[\"rmpc\"]"]), &out, &Silent).unwrap();
    assert_eq!(status(&s, "model mlp"), StageStatus::Resumed);
    assert!(s.stages.iter().all(|st| st.stage != "model enn"));
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn keep_reptile_leaves_every_checkpoint_beside_the_final_model() {
    let cfg = tiny(&["test.methods=[\"rmpc\"]", "checkpoints.keep_reptile=true"]);
    let out = temp_dir("keep");
    let s = go(&cfg, &out, &Silent).unwrap();
    assert_eq!(status(&s, "model mlp"), StageStatus::Computed);
    let mlp = mlp_stage(&out);
    let mut files: Vec<String> = std::fs::read_dir(&mlp)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".safetensors"))
        .collect();
    files.sort();
    // 30 iterations saved every 10: the two intermediate ones stay, the final is the model.
    assert_eq!(
        files,
        vec![
            "model.safetensors".to_string(),
            "partial-000000010.safetensors".to_string(),
            "partial-000000020.safetensors".to_string(),
        ]
    );
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn the_sac_reference_stage_trains_resumes_and_is_reused() {
    let cfg = tiny(&[
        "reference.kind=\"sac\"",
        "reference.steps=300",
        "reference.eval_episodes=1",
        "reference.eval_max_steps=50",
        "reference.sac.warmup_steps=100",
        "reference.sac.hidden=[16, 16]",
        "reference.sac.batch_size=32",
        "reference.sac.buffer_capacity=1000",
        "checkpoints.sac_every=100",
        "test.methods=[\"mac\"]",
        "test.seeds=1",
    ]);
    let out = temp_dir("sac");
    let err = go(&cfg, &out, &StopIn::new("SAC reference", 150)).unwrap_err();
    assert!(matches!(err, RunnerError::Interrupted), "{err}");
    let s = go(&cfg, &out, &Silent).unwrap();
    assert_eq!(status(&s, "reference"), StageStatus::Resumed);
    let detail = &s
        .stages
        .iter()
        .find(|s| s.stage == "reference")
        .unwrap()
        .detail;
    assert!(detail.contains("SAC 300 steps"), "{detail}");
    assert_eq!(s.episodes_computed, 2);
    let s = go(&cfg, &out, &Silent).unwrap();
    assert_eq!(status(&s, "reference"), StageStatus::Reused);
    assert_eq!(s.episodes_computed, 0);
    // The trained policy loaded as a shipped one: its key is its files, so the preset's SAC
    // training fields, which do not shape a loaded policy, recompute nothing.
    let trained = stage_dir(&out, "reference-").join("sac");
    let load = format!("reference.load={:?}", trained.display().to_string());
    let loaded = |batch: &str| {
        let mut sets = vec![
            "reference.kind=\"sac\"",
            "test.methods=[\"mac\"]",
            "test.seeds=1",
            load.as_str(),
        ];
        sets.push(batch);
        tiny(&sets)
    };
    let s = go(&loaded("reference.sac.batch_size=32"), &out, &Silent).unwrap();
    assert_eq!(status(&s, "reference"), StageStatus::Loaded);
    let key = |s: &RunSummary| {
        s.stages
            .iter()
            .find(|st| st.stage == "meta-test mac")
            .map(|st| st.key.clone())
            .unwrap()
    };
    let first = key(&s);
    let s = go(&loaded("reference.sac.batch_size=16"), &out, &Silent).unwrap();
    assert_eq!(key(&s), first, "a SAC training field changed MAC's key");
    assert_eq!(status(&s, "meta-test mac"), StageStatus::Reused);
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn the_reference_alone_runs_without_a_model_and_ignores_the_adaptation() {
    let with = |extra: &[&str]| {
        let mut sets = vec!["test.methods=[\"mac\", \"reference\"]"];
        sets.extend_from_slice(extra);
        tiny(&sets)
    };
    let out = temp_dir("reference-alone");
    let s = go(&with(&[]), &out, &Silent).unwrap();
    assert_eq!(status(&s, "meta-test reference"), StageStatus::Computed);
    assert!(
        s.stages.iter().all(|st| st.stage != "model mlp"),
        "{:?}",
        s.stages
    );
    assert_eq!(s.episodes_computed, 2 * 2 * 2);
    let dir = stage_dir(&out, "metatest-reference-");
    let ep: serde_json::Value = serde_json::from_str(&read(&dir.join("task1-seed0.json"))).unwrap();
    assert_eq!(ep["rewards"].as_array().unwrap().len(), 20);
    // No model: nothing was predicted, no embedding chosen.
    assert!(ep["predicted_rewards"].as_array().unwrap().is_empty());
    assert!(ep["likely_task"].as_array().unwrap().is_empty());
    let md = read(&out.join("table.md"));
    assert!(md.contains("| Reference alone |"), "{md}");
    assert!(md.contains("## MAC against its reference alone"), "{md}");
    let table: serde_json::Value = serde_json::from_str(&read(&out.join("table.json"))).unwrap();
    let methods = table["rows"][0]["methods"].as_array().unwrap();
    let (mac, alone) = (&methods[0], &methods[1]);
    assert_eq!(alone["method"], "reference");
    assert!(alone["paper"].is_null());
    // The same policy, one with a model that adapts and a planner around it: other rewards.
    assert_ne!(mac["total"], alone["total"]);
    // The adaptation shapes MAC's episodes, not the reference's.
    let s = go(&with(&["adapt.steps=3"]), &out, &Silent).unwrap();
    assert_eq!(status(&s, "meta-test mac"), StageStatus::Computed);
    assert_eq!(status(&s, "meta-test reference"), StageStatus::Reused);
    // The reference alone on its own needs neither data nor a model.
    let s = go(&with(&["test.methods=[\"reference\"]"]), &out, &Silent).unwrap();
    let stages: Vec<&str> = s.stages.iter().map(|st| st.stage.as_str()).collect();
    assert_eq!(stages, ["reference", "meta-test reference"]);
    assert_eq!(status(&s, "meta-test reference"), StageStatus::Reused);
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn parallel_episodes_give_the_results_of_a_sequential_run() {
    let cfg = config();
    let (one, two) = (temp_dir("one-thread"), temp_dir("two-threads"));
    let pool = |n| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap()
    };
    pool(1).install(|| go(&cfg, &one, &Silent)).unwrap();
    pool(2).install(|| go(&cfg, &two, &Silent)).unwrap();
    assert_eq!(
        read(&one.join("rewards/toy.csv")),
        read(&two.join("rewards/toy.csv"))
    );
    assert_eq!(read(&one.join("table.csv")), read(&two.join("table.csv")));
    std::fs::remove_dir_all(&one).ok();
    std::fs::remove_dir_all(&two).ok();
}

/// The files of the ENN stage of run folder `out`, sorted.
fn enn_files(out: &Path) -> (PathBuf, Vec<String>) {
    let dir = stage_dir(out, "model-enn-");
    let mut files: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    files.sort();
    (dir, files)
}

#[test]
fn aggregation_trains_on_planner_rollouts_and_resumes_after_an_interruption() {
    let with = |extra: &[&str]| {
        let mut sets = vec!["test.methods=[\"fmpc\"]"];
        sets.extend_from_slice(extra);
        tiny(&sets)
    };
    let agg = [
        "aggregate.rounds=2",
        "aggregate.rollouts=1",
        "aggregate.rollout_len=10",
        "aggregate.repeat=2",
        "aggregate.iterations=5",
    ];
    let plain_out = temp_dir("agg-plain");
    go(&with(&[]), &plain_out, &Silent).unwrap();
    let (plain_dir, _) = enn_files(&plain_out);

    let whole = temp_dir("agg-whole");
    let s = go(&with(&agg), &whole, &Silent).unwrap();
    assert_eq!(status(&s, "model enn"), StageStatus::Computed);
    let (dir, files) = enn_files(&whole);
    assert_ne!(
        dir.file_name(),
        plain_dir.file_name(),
        "aggregation keys the model"
    );
    // Six training tasks: each round's rollouts per task, and each round's model.
    for r in 1..=2 {
        for i in 0..6 {
            assert!(
                files.contains(&format!("round{r}-task{i}.safetensors")),
                "{files:?}"
            );
        }
        assert!(
            files.contains(&format!("round-{r:04}.safetensors")),
            "{files:?}"
        );
    }
    let losses: serde_json::Value = serde_json::from_str(&read(&dir.join("losses.json"))).unwrap();
    assert_eq!(losses["losses"].as_array().unwrap().len(), 30 + 2 * 5);
    assert_ne!(
        std::fs::read(dir.join("model.safetensors")).unwrap(),
        std::fs::read(plain_dir.join("model.safetensors")).unwrap(),
        "the rounds trained the model further"
    );

    // Stopped in round 1's training (after its six collections), then resumed: the same model
    // and the same table as the uninterrupted run.
    let cut = temp_dir("agg-cut");
    let err = go(&with(&agg), &cut, &StopIn::own_thread("aggregate ENN", 8)).unwrap_err();
    assert!(matches!(err, RunnerError::Interrupted), "{err:?}");
    let (_, partial) = enn_files(&cut);
    assert!(
        partial.contains(&"round-0000.safetensors".to_string()),
        "{partial:?}"
    );
    assert!(
        partial.contains(&"round1-task5.safetensors".to_string()),
        "{partial:?}"
    );
    assert!(
        !partial.contains(&"round-0001.safetensors".to_string()),
        "{partial:?}"
    );
    let s = go(&with(&agg), &cut, &Silent).unwrap();
    assert_eq!(status(&s, "model enn"), StageStatus::Resumed);
    let (cut_dir, _) = enn_files(&cut);
    assert_eq!(
        std::fs::read(cut_dir.join("model.safetensors")).unwrap(),
        std::fs::read(dir.join("model.safetensors")).unwrap()
    );
    assert_eq!(read(&cut.join("table.csv")), read(&whole.join("table.csv")));
    for d in [plain_out, whole, cut] {
        std::fs::remove_dir_all(&d).ok();
    }
}
