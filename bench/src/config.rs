//! The runner's configuration: one serde struct per stage, TOML presets, `key.path=value`
//! overrides and per-family override tables.
//!
//! A preset file holds the top-level keys `backend` and `families`, one table per stage
//! (`[data]`, `[model]`, `[reptile]`, `[adapt]`, `[rmpc]`, `[fmpc]`, `[mac]`, `[reference]`,
//! `[test]`, `[checkpoints]`, `[posture]`, `[plot]`, `[slurm]`) shared by every family, and optional
//! `[overrides.<family>.<stage>]` tables with the values that differ for one family (the paper's
//! hyperparameters differ per environment). A family's configuration is the stage tables, then
//! its override tables merged over them, then the command line's `--set` assignments (which win
//! over both).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::slurm::SlurmConfig;
use super::{RunnerError, RunnerResult};
use mac_rl::data::CollectConfig;
use mac_rl::meta::ReptileConfig;
use mac_rl::model::{AdaptConfig, ModelConfig};
use mac_rl::planner::{CemConfig, MacConfig, ShootingConfig};
use mac_rl::policy::SacConfig;

/// A meta-test method of Table I.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// REPTILE-trained plain MLP + random-shooting MPC.
    Rmpc,
    /// FAMLE ENN + random-shooting MPC.
    Fmpc,
    /// FAMLE ENN + the paper's Meta Adaptation Controller as the released code runs it
    /// ([`MacConfig::paper`], configured by `[mac_paper]`).
    MacPaper,
    /// FAMLE ENN + our Meta Adaptation Controller (`[mac]`: delta similarity, reward weight,
    /// reference-centred candidates, std floor; README "Deviations from the paper").
    Mac,
    /// The family's reference policy acting alone on the test tasks: no model, no planner, no
    /// adaptation. Not a method of the paper: the bar MAC, which follows the reference, has to
    /// clear. Off by default (`test.methods`).
    Reference,
}

impl Method {
    /// The methods of the paper's Table I in the table's column order (the default
    /// `test.methods`).
    pub const TABLE: [Method; 4] = [Method::Rmpc, Method::Fmpc, Method::MacPaper, Method::Mac];

    /// Every method in column order: Table I's, then the reference alone.
    pub const ALL: [Method; 5] = [
        Method::Rmpc,
        Method::Fmpc,
        Method::MacPaper,
        Method::Mac,
        Method::Reference,
    ];

    /// Lower-case name used in files and configs ("rmpc").
    pub fn as_str(self) -> &'static str {
        match self {
            Method::Rmpc => "rmpc",
            Method::Fmpc => "fmpc",
            Method::MacPaper => "mac_paper",
            Method::Mac => "mac",
            Method::Reference => "reference",
        }
    }

    /// Column title ("RMPC").
    pub fn label(self) -> &'static str {
        match self {
            Method::Rmpc => "RMPC",
            Method::Fmpc => "FMPC",
            Method::MacPaper => "MAC (paper)",
            Method::Mac => "MAC",
            Method::Reference => "Reference alone",
        }
    }

    /// Whether the method runs on the ENN.
    pub fn uses_enn(self) -> bool {
        matches!(self, Method::Fmpc | Method::MacPaper | Method::Mac)
    }

    /// Whether the method runs on the plain MLP.
    pub fn uses_mlp(self) -> bool {
        matches!(self, Method::Rmpc)
    }

    /// Whether the method needs the family's reference policy (the reference stage).
    pub fn uses_reference(self) -> bool {
        matches!(self, Method::Mac | Method::MacPaper | Method::Reference)
    }

    /// Whether the method starts from the reference task's embedding (the MAC methods), so the
    /// reference task must be a training task.
    pub fn uses_reference_embedding(self) -> bool {
        matches!(self, Method::Mac | Method::MacPaper)
    }
}

impl std::str::FromStr for Method {
    type Err = RunnerError;

    /// Parses the lower-case name ([`Method::as_str`]).
    fn from_str(s: &str) -> RunnerResult<Self> {
        Method::ALL
            .into_iter()
            .find(|m| m.as_str() == s)
            .ok_or_else(|| {
                RunnerError::Config(format!(
                    "unknown method `{s}` (known: {})",
                    Method::ALL.map(Method::as_str).join(", ")
                ))
            })
    }
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.label())
    }
}

/// Where MAC's reference policy comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ReferenceKind {
    /// SAC trained on the family's reference task (or loaded from [`ReferenceConfig::load`]).
    #[default]
    Sac,
    /// The backend's hand-written controller ([`super::EnvFactory::builtin_reference`]).
    Builtin,
}

/// The reference-policy stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ReferenceConfig {
    /// Source of the policy. Default `sac`.
    pub kind: ReferenceKind,
    /// A folder saved by SAC ([`mac_rl::policy::Sac::save`]) to use instead of training one.
    /// A relative path is read from the working directory; `mac-bench` falls back to the
    /// repository root when nothing is there (the shipped `references/`). Default none.
    pub load: Option<PathBuf>,
    /// SAC training length in environment steps of the reference task. Default 100 000
    /// (the authors trained about 2.8 M).
    pub steps: usize,
    /// SAC hyperparameters (the paper's: `[256, 256]`, lr 3e-4, batch 256, γ 0.99, τ 0.005).
    pub sac: SacConfig,
    /// Whether SAC checkpoints include the replay buffer (exact resume; larger files).
    /// Default true.
    pub save_replay: bool,
    /// Deterministic evaluation episodes of the trained policy in the reference task, reported
    /// in the manifest and the stage table. Default 3.
    pub eval_episodes: usize,
    /// Step cap of an evaluation episode. Default 1000.
    pub eval_max_steps: usize,
}

impl Default for ReferenceConfig {
    fn default() -> Self {
        Self {
            kind: ReferenceKind::Sac,
            load: None,
            steps: 100_000,
            sac: SacConfig::default(),
            save_replay: true,
            eval_episodes: 3,
            eval_max_steps: 1000,
        }
    }
}

/// Training data from a policy's rollouts with exploration noise, added to every training task's
/// random-action data ([`mac_rl::data::collect_policy`]). Off by default: the paper's models see
/// random actions only, which never make the cheetah run (README, "Why the baselines flip the
/// cheetah").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PolicyDataConfig {
    /// A folder saved by SAC (found as [`ReferenceConfig::load`] is) whose
    /// policy drives the rollouts. Needed when `rollouts > 0`. Its files are part of the data
    /// stage's key, so replacing the policy recomputes the data.
    pub policy: Option<PathBuf>,
    /// Rollouts per training task, each `data.rollout_len` steps long. Default 0 (off).
    pub rollouts: usize,
    /// Standard deviation of the Gaussian noise added to each action component, as a share of
    /// the action half-range. Default 0.3.
    pub noise: f64,
}

impl Default for PolicyDataConfig {
    fn default() -> Self {
        Self {
            policy: None,
            rollouts: 0,
            noise: 0.3,
        }
    }
}

/// Data aggregation (off by default): after meta-training, rounds of the model's own planner
/// (RMPC's for the MLP, FMPC's for the ENN, adapting online as in a meta-test) on every
/// training task; each round's transitions join that task's data and REPTILE goes on. The paper
/// samples meta-training data "with roll-outs from f_θ or by taking random actions"; random
/// actions rarely turn a cheetah over, so a model trained on them alone does not know how a
/// cheetah on its back moves, which the planners then reach (README, "Why the baselines flip
/// the cheetah").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AggregateConfig {
    /// Rounds of collection and training. Default 0 (off).
    pub rounds: usize,
    /// Planner rollouts per training task and round. Default 4.
    pub rollouts: usize,
    /// Control steps per rollout (fewer when the episode ends). Default 250.
    pub rollout_len: usize,
    /// Times each collected transition is added to its task's data, so that a few thousand
    /// planner steps are not drowned by 10⁵ random ones in REPTILE's minibatches. Default 5.
    pub repeat: usize,
    /// REPTILE iterations after each round (the outer step size restarts its decay). Default
    /// 3000.
    pub iterations: usize,
    /// Seed of the rollouts' resets and planners (derived per round and task). Default 0.
    pub seed: u64,
}

impl Default for AggregateConfig {
    fn default() -> Self {
        Self {
            rounds: 0,
            rollouts: 4,
            rollout_len: 250,
            repeat: 5,
            iterations: 3000,
            seed: 0,
        }
    }
}

/// The meta-test protocol.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TestConfig {
    /// Control steps per test task and seed. Default 500 (the paper: a new task every 500 steps).
    pub steps_per_task: usize,
    /// Environment seeds per test task. Default 5 (the paper).
    pub seeds: usize,
    /// Seed of the first run; run `k` uses environment seed `seed + k`. Default 0.
    pub seed: u64,
    /// Methods to run, in column order. Default `["rmpc", "fmpc", "mac_paper", "mac"]`; add
    /// `"reference"` for the reference policy alone.
    pub methods: Vec<Method>,
    /// Indices of the test tasks to run; empty runs all of them. Default empty.
    pub tasks: Vec<usize>,
}

impl Default for TestConfig {
    fn default() -> Self {
        Self {
            steps_per_task: 500,
            seeds: 5,
            seed: 0,
            methods: Method::TABLE.to_vec(),
            tasks: Vec::new(),
        }
    }
}

impl TestConfig {
    /// The environment seeds of the runs.
    pub fn env_seeds(&self) -> Vec<u64> {
        (0..self.seeds as u64)
            .map(|k| self.seed.wrapping_add(k))
            .collect()
    }
}

/// How often long stages save their progress (does not change results, so not part of the
/// stage keys).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CheckpointConfig {
    /// REPTILE checkpoint period in iterations; 0 saves only the final model. Default 200.
    pub reptile_every: usize,
    /// SAC checkpoint period in environment steps; 0 saves only the final policy. Default 10 000.
    pub sac_every: usize,
    /// Keeps every REPTILE checkpoint (`partial-<iteration>.safetensors` with its `.json`), also
    /// once the stage is done, instead of the latest only, so that a model can be probed over
    /// its training (the `flip_probe` example takes such a file). Default false.
    pub keep_reptile: bool,
}

impl Default for CheckpointConfig {
    fn default() -> Self {
        Self {
            reptile_every: 200,
            sac_every: 10_000,
            keep_reptile: false,
        }
    }
}

/// Thresholds of the upside-down / rolling count (applied when the table is made, so changing
/// them needs no rerun).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PostureConfig {
    /// A step counts as upside down when the torso's up axis has a world z component below this.
    /// Default 0 (tilted past 90°).
    pub upside_down_below: f64,
    /// A step counts as rolling when the torso turns about horizontal axes faster than this
    /// (rad/s). Default 4.
    pub rolling_rate: f64,
}

impl Default for PostureConfig {
    fn default() -> Self {
        Self {
            upside_down_below: 0.0,
            rolling_rate: 4.0,
        }
    }
}

/// Plot settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlotConfig {
    /// Width of the centred moving average drawn over the seed-mean reward (1 = raw). Default 10.
    pub smooth: usize,
}

impl Default for PlotConfig {
    fn default() -> Self {
        Self { smooth: 10 }
    }
}

/// The planner of RMPC or FMPC: the paper's random shooting, or CEM when the `cem` table is
/// given (`[fmpc.cem]`, or `--set fmpc.cem.iterations=5`). `population` is the number of
/// sequences the model scores per iteration, so CEM costs `population × iterations` model
/// rows per step against random shooting's `population`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MpcConfig {
    /// Sequences per iteration. Default 1024 (the paper: 4096).
    pub population: usize,
    /// Planning horizon. Default 10.
    pub horizon: usize,
    /// Reward discount per step. Default 0.99.
    pub discount: f32,
    /// Base of the planner's seeds (one per task and seed). Default 0.
    pub seed: u64,
    /// CEM's refinement; `None` (the default) is random shooting.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cem: Option<MpcCem>,
}

impl Default for MpcConfig {
    fn default() -> Self {
        let s = ShootingConfig::default();
        Self {
            population: s.population,
            horizon: s.horizon,
            discount: s.discount,
            seed: s.seed,
            cem: None,
        }
    }
}

/// CEM's settings beyond those it shares with random shooting (see [`CemConfig`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MpcCem {
    /// Refinement iterations per control step. Default 5.
    pub iterations: usize,
    /// Elites per iteration. Default a tenth of the population (at least 1) when unset.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub elites: Option<usize>,
    /// Weight of the old distribution in the update. Default 0.1.
    pub alpha: f32,
    /// Initial standard deviation as a fraction of the action half-range. Default 0.5.
    pub init_std: f32,
    /// Start from the previous plan shifted by one step. Default true.
    pub warm_start: bool,
}

impl Default for MpcCem {
    fn default() -> Self {
        let c = CemConfig::default();
        Self {
            iterations: c.iterations,
            elites: None,
            alpha: c.alpha,
            init_std: c.init_std,
            warm_start: c.warm_start,
        }
    }
}

/// The planner an [`MpcConfig`] builds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum MpcPlanner {
    /// Random shooting (the paper's RMPC and FMPC).
    Shooting(ShootingConfig),
    /// The cross-entropy method.
    Cem(CemConfig),
}

impl MpcConfig {
    /// The planner's settings with sampler seed `seed`.
    pub fn planner(&self, seed: u64) -> MpcPlanner {
        match &self.cem {
            None => MpcPlanner::Shooting(ShootingConfig {
                population: self.population,
                horizon: self.horizon,
                discount: self.discount,
                seed,
            }),
            Some(c) => MpcPlanner::Cem(CemConfig {
                population: self.population,
                horizon: self.horizon,
                iterations: c.iterations,
                elites: c.elites.unwrap_or((self.population / 10).max(1)),
                alpha: c.alpha,
                init_std: c.init_std,
                discount: self.discount,
                warm_start: c.warm_start,
                seed,
            }),
        }
    }

    /// The planner itself, scoring with `task`'s reward, sampler seed `seed`.
    pub fn build(
        &self,
        seed: u64,
        task: std::sync::Arc<dyn mac_rl::task::Task>,
    ) -> Result<Box<dyn mac_rl::planner::Planner>, mac_rl::planner::PlanError> {
        Ok(match self.planner(seed) {
            MpcPlanner::Shooting(c) => Box::new(mac_rl::planner::RandomShooting::new(c, task)?),
            MpcPlanner::Cem(c) => Box::new(mac_rl::planner::Cem::new(c, task)?),
        })
    }

    /// Model rows scored per control step (population × CEM iterations).
    pub fn rows_per_step(&self) -> usize {
        self.population * self.cem.as_ref().map_or(1, |c| c.iterations)
    }
}

/// Everything one family's run depends on: one struct per stage.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FamilyConfig {
    /// Random-action data per meta-training task. The seed of task `i` is derived from
    /// `data.seed` and `i`.
    pub data: CollectConfig,
    /// Policy rollouts added to the random-action data (off by default).
    pub policy_data: PolicyDataConfig,
    /// Planner rollouts on the training tasks after meta-training (off by default).
    pub aggregate: AggregateConfig,
    /// The ENN (FMPC, MAC); the RMPC model is the same with `embedding_dim = 0`. Leave
    /// `model.adapt` unset: meta-test adaptation is `[adapt]`.
    pub model: ModelConfig,
    /// REPTILE meta-training (both models).
    pub reptile: ReptileConfig,
    /// Online adaptation during meta-testing (window `o`, steps, learning rate, selection).
    pub adapt: AdaptConfig,
    /// RMPC's planner (random shooting, or CEM with `[rmpc.cem]`).
    pub rmpc: MpcConfig,
    /// FMPC's planner (random shooting, or CEM with `[fmpc.cem]`).
    pub fmpc: MpcConfig,
    /// MAC, ours (defaults [`MacConfig::default`]).
    pub mac: MacConfig,
    /// MAC (paper): the fields not given keep [`MacConfig::paper`]'s values.
    pub mac_paper: MacPaperConfig,
    /// MAC's reference policy.
    pub reference: ReferenceConfig,
    /// The meta-test protocol.
    pub test: TestConfig,
    /// Checkpoint periods.
    pub checkpoints: CheckpointConfig,
    /// Upside-down / rolling thresholds.
    pub posture: PostureConfig,
    /// Plots.
    pub plot: PlotConfig,
    /// Cluster resources of each stage (`mac-bench slurm`); results do not depend on them.
    pub slurm: SlurmConfig,
}

impl FamilyConfig {
    /// The configuration as TOML (without the unused `model.adapt`).
    pub fn to_toml(&self) -> RunnerResult<String> {
        let mut t = to_table(self)?;
        if let Some(m) = t.get_mut("model").and_then(toml::Value::as_table_mut) {
            m.remove("adapt");
        }
        toml::to_string(&t).map_err(|e| RunnerError::Config(e.to_string()))
    }
}

/// The configuration of "MAC (paper)": a [`MacConfig`] whose unset fields default to
/// [`MacConfig::paper`] (not to ours), so `[mac_paper]` needs only the scale (population,
/// horizon, elites).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(transparent)]
pub struct MacPaperConfig(pub MacConfig);

impl Default for MacPaperConfig {
    fn default() -> Self {
        Self(MacConfig::paper())
    }
}

impl<'de> Deserialize<'de> for MacPaperConfig {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        let over = toml::Table::deserialize(d)?;
        let mut base = to_table(&MacConfig::paper()).map_err(D::Error::custom)?;
        merge(&mut base, &over);
        toml::Value::Table(base)
            .try_into()
            .map(Self)
            .map_err(D::Error::custom)
    }
}

impl FamilyConfig {
    /// The planner settings of an MPC method (`None` for the others).
    pub fn mpc_config(&self, method: Method) -> Option<&MpcConfig> {
        match method {
            Method::Rmpc => Some(&self.rmpc),
            Method::Fmpc => Some(&self.fmpc),
            Method::Mac | Method::MacPaper | Method::Reference => None,
        }
    }

    /// The MAC settings of a MAC method (`None` for the others).
    pub fn mac_config(&self, method: Method) -> Option<&MacConfig> {
        match method {
            Method::Mac => Some(&self.mac),
            Method::MacPaper => Some(&self.mac_paper.0),
            Method::Rmpc | Method::Fmpc | Method::Reference => None,
        }
    }
}

fn check(ok: bool, field: &str, why: impl std::fmt::Display) -> Result<(), String> {
    if ok {
        Ok(())
    } else {
        Err(format!("{field}: {why}"))
    }
}

fn positive_finite(x: f64) -> bool {
    x.is_finite() && x > 0.0
}

impl FamilyConfig {
    /// Checks every value the stages cannot work with; the error names the field.
    pub fn validate(&self) -> Result<(), String> {
        let d = &self.data;
        check(d.rollouts > 0, "data.rollouts", "must be at least 1")?;
        check(d.rollout_len > 0, "data.rollout_len", "must be at least 1")?;
        check(d.hold > 0, "data.hold", "must be at least 1")?;
        let m = &self.model;
        check(
            !m.hidden.is_empty(),
            "model.hidden",
            "needs at least one layer",
        )?;
        check(
            !m.hidden.contains(&0),
            "model.hidden",
            "layer widths must be positive",
        )?;
        check(
            m.embedding_dim > 0,
            "model.embedding_dim",
            "must be at least 1 (it is the ENN of FMPC and MAC; RMPC uses no embedding)",
        )?;
        check(
            m.adapt == AdaptConfig::default(),
            "model.adapt",
            "is not used by the runner; put meta-test adaptation settings in [adapt]",
        )?;
        let r = &self.reptile;
        check(r.iterations > 0, "reptile.iterations", "must be at least 1")?;
        check(
            r.inner_steps > 0,
            "reptile.inner_steps",
            "must be at least 1",
        )?;
        check(r.batch_size > 0, "reptile.batch_size", "must be at least 1")?;
        check(
            positive_finite(r.inner_lr),
            "reptile.inner_lr",
            "must be positive",
        )?;
        check(
            (0.0..1.0).contains(&r.momentum),
            "reptile.momentum",
            "must be in [0, 1)",
        )?;
        check(
            r.outer_lr > 0.0 && r.outer_lr <= 1.0,
            "reptile.outer_lr",
            "must be in (0, 1]",
        )?;
        check(
            (0.0..=1.0).contains(&r.final_outer_lr),
            "reptile.final_outer_lr",
            "must be in [0, 1]",
        )?;
        let a = &self.adapt;
        check(a.window > 0, "adapt.window", "must be at least 1")?;
        check(
            a.steps == 0 || positive_finite(a.lr),
            "adapt.lr",
            "must be positive",
        )?;
        for (name, s) in [("rmpc", &self.rmpc), ("fmpc", &self.fmpc)] {
            check(
                s.population > 0,
                &format!("{name}.population"),
                "must be at least 1",
            )?;
            check(
                s.horizon > 0,
                &format!("{name}.horizon"),
                "must be at least 1",
            )?;
            check(
                s.discount > 0.0 && s.discount <= 1.0,
                &format!("{name}.discount"),
                "must be in (0, 1]",
            )?;
            if let Some(c) = &s.cem {
                check(
                    c.iterations > 0,
                    &format!("{name}.cem.iterations"),
                    "must be at least 1",
                )?;
                let elites = c.elites.unwrap_or(1);
                check(
                    elites >= 1 && elites <= s.population,
                    &format!("{name}.cem.elites"),
                    format!(
                        "must be between 1 and {name}.population ({}), got {elites}",
                        s.population
                    ),
                )?;
                check(
                    (0.0..1.0).contains(&c.alpha),
                    &format!("{name}.cem.alpha"),
                    "must be in [0, 1)",
                )?;
                check(
                    positive_finite(f64::from(c.init_std)),
                    &format!("{name}.cem.init_std"),
                    "must be positive",
                )?;
            }
        }
        for (name, mac) in [("mac", &self.mac), ("mac_paper", &self.mac_paper.0)] {
            check(
                mac.population > 0,
                &format!("{name}.population"),
                "must be at least 1",
            )?;
            check(
                mac.horizon > 0,
                &format!("{name}.horizon"),
                "must be at least 1",
            )?;
            check(
                mac.elites >= 1 && mac.elites <= mac.population,
                &format!("{name}.elites"),
                format!(
                    "must be between 1 and {name}.population ({}), got {}",
                    mac.population, mac.elites
                ),
            )?;
            check(
                (0.0..=1.0).contains(&mac.ema),
                &format!("{name}.ema"),
                "must be in [0, 1]",
            )?;
            check(
                (0.0..=1.0).contains(&mac.reference_fraction),
                &format!("{name}.reference_fraction"),
                "must be in [0, 1]",
            )?;
            check(
                mac.discount > 0.0 && mac.discount <= 1.0,
                &format!("{name}.discount"),
                "must be in (0, 1]",
            )?;
        }
        let pd = &self.policy_data;
        check(
            pd.rollouts == 0 || pd.policy.is_some(),
            "policy_data.policy",
            "must name a SAC folder when policy_data.rollouts > 0",
        )?;
        check(
            pd.noise.is_finite() && pd.noise >= 0.0,
            "policy_data.noise",
            "must be finite and at least 0",
        )?;
        let ag = &self.aggregate;
        if ag.rounds > 0 {
            for (v, field) in [
                (ag.rollouts, "aggregate.rollouts"),
                (ag.rollout_len, "aggregate.rollout_len"),
                (ag.repeat, "aggregate.repeat"),
                (ag.iterations, "aggregate.iterations"),
            ] {
                check(v > 0, field, "must be at least 1 when aggregate.rounds > 0")?;
            }
        }
        let rf = &self.reference;
        check(
            rf.kind != ReferenceKind::Sac || rf.load.is_some() || rf.steps > 0,
            "reference.steps",
            "must be at least 1 to train SAC (or set reference.load)",
        )?;
        rf.sac
            .validate()
            .map_err(|e| format!("reference.sac: {e}"))?;
        let t = &self.test;
        check(
            t.steps_per_task > 0,
            "test.steps_per_task",
            "must be at least 1",
        )?;
        check(t.seeds > 0, "test.seeds", "must be at least 1")?;
        check(
            !t.methods.is_empty(),
            "test.methods",
            "needs at least one method",
        )?;
        let mut seen = t.methods.clone();
        seen.sort();
        seen.dedup();
        check(
            seen.len() == t.methods.len(),
            "test.methods",
            "lists a method twice",
        )?;
        check(
            positive_finite(self.posture.rolling_rate),
            "posture.rolling_rate",
            "must be positive",
        )?;
        check(self.plot.smooth > 0, "plot.smooth", "must be at least 1")?;
        self.slurm.validate()?;
        Ok(())
    }
}

/// The four families of the paper's Table I, in its row order.
pub const PAPER_FAMILIES: [&str; 4] = [
    "ant_gravity",
    "ant_disabled",
    "half_cheetah_disabled",
    "half_cheetah_pier",
];

/// Stage fields that name files a run reads: [`RunConfig::rebase_input_paths`] rewrites them.
const INPUT_PATHS: [[&str; 2]; 2] = [["reference", "load"], ["policy_data", "policy"]];

/// Top-level keys that are not stage tables.
const TOP_KEYS: [&str; 3] = ["backend", "families", "overrides"];

/// A whole run: backend, families, the stage settings they share and per-family overrides.
#[derive(Debug, Clone, PartialEq)]
pub struct RunConfig {
    /// Backend name ("mujoco", "rapier", "toy"). Default "mujoco".
    pub backend: String,
    /// Families to run, in table order. Default the paper's four.
    pub families: Vec<String>,
    /// Stage settings shared by every family.
    pub defaults: FamilyConfig,
    /// Per-family stage tables merged over [`RunConfig::defaults`].
    pub overrides: BTreeMap<String, toml::Table>,
    /// `--set` assignments to stage fields, re-applied over each family's overrides.
    sets: Vec<(Vec<String>, toml::Value)>,
}

impl Default for RunConfig {
    fn default() -> Self {
        Self {
            backend: "mujoco".into(),
            families: PAPER_FAMILIES.iter().map(|s| s.to_string()).collect(),
            defaults: FamilyConfig::default(),
            overrides: BTreeMap::new(),
            sets: Vec::new(),
        }
    }
}

impl RunConfig {
    /// Parses a preset; `source` names it in error messages.
    pub fn from_toml(text: &str, source: &str) -> RunnerResult<Self> {
        ConfigLoader::from_toml(text, source)?.build()
    }

    /// The resolved configuration of `family`: defaults, its overrides, then `--set` values.
    pub fn resolve(&self, family: &str) -> RunnerResult<FamilyConfig> {
        let mut table = to_table(&self.defaults)?;
        if let Some(over) = self.overrides.get(family) {
            merge(&mut table, over);
        }
        for (path, value) in &self.sets {
            insert(&mut table, path, value.clone())
                .map_err(|e| RunnerError::Config(format!("--set {}: {e}", path.join("."))))?;
        }
        let cfg: FamilyConfig = table
            .try_into()
            .map_err(|e| RunnerError::Config(format!("[overrides.{family}]: {e}")))?;
        cfg.validate()
            .map_err(|e| RunnerError::Config(format!("family {family}: {e}")))?;
        Ok(cfg)
    }

    /// The configuration as a preset file (overrides that `--set` superseded are dropped, so
    /// loading it back resolves every family the same way).
    pub fn to_toml(&self) -> RunnerResult<String> {
        let mut doc = toml::Table::new();
        doc.insert("backend".into(), toml::Value::String(self.backend.clone()));
        doc.insert(
            "families".into(),
            toml::Value::Array(
                self.families
                    .iter()
                    .map(|f| toml::Value::String(f.clone()))
                    .collect(),
            ),
        );
        for (k, mut v) in to_table(&self.defaults)? {
            if k == "model"
                && let Some(t) = v.as_table_mut()
            {
                // Always the default (validated): meta-test adaptation is `[adapt]`.
                t.remove("adapt");
            }
            doc.insert(k, v);
        }
        let mut overrides = toml::Table::new();
        for (family, table) in &self.overrides {
            let mut t = table.clone();
            for (path, _) in &self.sets {
                remove(&mut t, path);
            }
            if !t.is_empty() {
                overrides.insert(family.clone(), toml::Value::Table(t));
            }
        }
        if !overrides.is_empty() {
            doc.insert("overrides".into(), toml::Value::Table(overrides));
        }
        toml::to_string(&doc).map_err(|e| RunnerError::Config(e.to_string()))
    }

    /// Rewrites the paths of the files a run reads (`reference.load` and `policy_data.policy`,
    /// in the shared settings, every family's overrides and the `--set` values) for which
    /// `rebase` returns a new path; the others stay as they are. `mac-bench` uses it to find
    /// the shipped `references/` from any working directory.
    pub fn rebase_input_paths(&mut self, rebase: impl Fn(&Path) -> Option<PathBuf>) {
        let fix = |p: &mut Option<PathBuf>| {
            if let Some(new) = p.as_deref().and_then(&rebase) {
                *p = Some(new);
            }
        };
        fix(&mut self.defaults.reference.load);
        fix(&mut self.defaults.policy_data.policy);
        let rebase_value = |v: &mut toml::Value| {
            if let toml::Value::String(s) = v
                && let Some(new) = rebase(Path::new(s.as_str()))
                && let Some(text) = new.to_str()
            {
                *s = text.to_string();
            }
        };
        for table in self.overrides.values_mut() {
            for key in INPUT_PATHS {
                if let Some(v) = table
                    .get_mut(key[0])
                    .and_then(toml::Value::as_table_mut)
                    .and_then(|t| t.get_mut(key[1]))
                {
                    rebase_value(v);
                }
            }
        }
        for (path, value) in &mut self.sets {
            if INPUT_PATHS
                .iter()
                .any(|k| path.iter().map(String::as_str).eq(k.iter().copied()))
            {
                rebase_value(value);
            }
        }
    }

    /// Checks the top level and every family's resolved configuration.
    pub fn validate(&self) -> RunnerResult<()> {
        if self.backend.is_empty() {
            return Err(RunnerError::Config("backend: must not be empty".into()));
        }
        if self.families.is_empty() {
            return Err(RunnerError::Config(
                "families: needs at least one family".into(),
            ));
        }
        let mut seen = std::collections::BTreeSet::new();
        for f in &self.families {
            if !seen.insert(f) {
                return Err(RunnerError::Config(format!(
                    "families: `{f}` is listed twice"
                )));
            }
        }
        for f in self.families.iter().chain(self.overrides.keys()) {
            self.resolve(f)?;
        }
        Ok(())
    }
}

fn to_table<T: Serialize>(v: &T) -> RunnerResult<toml::Table> {
    toml::Table::try_from(v).map_err(|e| RunnerError::Config(format!("serialising: {e}")))
}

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
fn merge(base: &mut toml::Table, over: &toml::Table) {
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
fn insert(table: &mut toml::Table, path: &[String], value: toml::Value) -> Result<(), String> {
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
fn remove(table: &mut toml::Table, path: &[String]) {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_round_trip() {
        let cfg = RunConfig::default();
        cfg.validate().expect("defaults are valid");
        let text = cfg.to_toml().expect("serialise");
        let back = RunConfig::from_toml(&text, "round trip").expect("parse");
        assert_eq!(back, cfg);
    }

    #[test]
    fn mpc_is_random_shooting_unless_cem_is_given() {
        // Without `cem` the planner and its stage key are exactly the old ShootingConfig.
        let plain = MpcConfig::default();
        assert_eq!(
            plain.planner(7),
            MpcPlanner::Shooting(ShootingConfig {
                seed: 7,
                ..ShootingConfig::default()
            })
        );
        assert!(!toml::to_string(&plain).unwrap().contains("cem"));
        let mut l = ConfigLoader::new();
        l.set("fmpc.population=300").unwrap();
        l.set("fmpc.cem.iterations=3").unwrap();
        let f = l.build().unwrap().resolve("toy").unwrap().fmpc;
        assert_eq!(f.rows_per_step(), 900);
        let MpcPlanner::Cem(c) = f.planner(1) else {
            panic!("expected CEM")
        };
        assert_eq!((c.population, c.iterations, c.elites), (300, 3, 30));
    }

    #[test]
    fn overrides_apply_per_family_and_sets_win() {
        let text = r#"
            families = ["a", "b"]
            [reptile]
            iterations = 50
            [overrides.a.reptile]
            iterations = 70
            inner_steps = 3
        "#;
        let cfg = RunConfig::from_toml(text, "t").unwrap();
        assert_eq!(cfg.resolve("a").unwrap().reptile.iterations, 70);
        assert_eq!(cfg.resolve("a").unwrap().reptile.inner_steps, 3);
        assert_eq!(cfg.resolve("b").unwrap().reptile.iterations, 50);

        let mut l = ConfigLoader::from_toml(text, "t").unwrap();
        l.set("reptile.iterations=9").unwrap();
        l.set("backend=toy").unwrap();
        l.set("overrides.b.mac.horizon=3").unwrap();
        let cfg = l.build().unwrap();
        assert_eq!(cfg.backend, "toy");
        assert_eq!(cfg.resolve("a").unwrap().reptile.iterations, 9);
        assert_eq!(cfg.resolve("a").unwrap().reptile.inner_steps, 3);
        assert_eq!(cfg.resolve("b").unwrap().mac.horizon, 3);
        // Written out and read back, every family resolves the same way.
        let back = RunConfig::from_toml(&cfg.to_toml().unwrap(), "back").unwrap();
        for f in ["a", "b"] {
            assert_eq!(back.resolve(f).unwrap(), cfg.resolve(f).unwrap());
        }
    }

    #[test]
    fn input_paths_are_rebased_wherever_they_are_set() {
        let text = r#"
            families = ["a", "b", "c"]
            [reference]
            load = "refs/shared"
            [overrides.a.reference]
            load = "refs/a"
            [overrides.a.policy_data]
            policy = "refs/a"
            rollouts = 2
            [overrides.b.reference]
            load = "/elsewhere/b"
        "#;
        let mut loader = ConfigLoader::from_toml(text, "t").unwrap();
        loader.set("policy_data.policy=refs/set").unwrap();
        let mut cfg = loader.build().unwrap();
        // Only paths under `refs/` move; an absolute one is left alone.
        cfg.rebase_input_paths(|p| p.starts_with("refs").then(|| Path::new("/root").join(p)));
        let a = cfg.resolve("a").unwrap();
        assert_eq!(a.reference.load.as_deref(), Some(Path::new("/root/refs/a")));
        // `--set` wins over the override, and was rebased too.
        assert_eq!(
            a.policy_data.policy.as_deref(),
            Some(Path::new("/root/refs/set"))
        );
        let b = cfg.resolve("b").unwrap();
        assert_eq!(b.reference.load.as_deref(), Some(Path::new("/elsewhere/b")));
        let c = cfg.resolve("c").unwrap();
        assert_eq!(
            c.reference.load.as_deref(),
            Some(Path::new("/root/refs/shared"))
        );
    }

    #[test]
    fn set_values_are_toml_or_strings() {
        let mut l = ConfigLoader::new();
        l.set("model.hidden=[32, 16]").unwrap();
        l.set("model.activation=silu").unwrap();
        l.set("test.methods=[\"mac\"]").unwrap();
        let cfg = l.build().unwrap();
        assert_eq!(cfg.defaults.model.hidden, vec![32, 16]);
        assert_eq!(cfg.defaults.test.methods, vec![Method::Mac]);
        assert!(l.set("no_equals_sign").is_err());
        assert!(l.set("a..b=1").is_err());
    }
}
