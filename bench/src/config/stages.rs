//! One serde struct per stage of a family's run, and [`FamilyConfig`] holding them all.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use super::loader::merge;
use super::{Method, to_table};
use crate::slurm::SlurmConfig;
use crate::{RunnerError, RunnerResult};
use mac_rl::data::CollectConfig;
use mac_rl::meta::ReptileConfig;
use mac_rl::model::{AdaptConfig, EnsembleConfig, ModelConfig};
use mac_rl::planner::{CemConfig, IcemConfig, MacConfig, MppiConfig, ShootingConfig};
use mac_rl::policy::SacConfig;

/// Where MAC's reference policy comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ReferenceKind {
    /// SAC trained on the family's reference task (or loaded from [`ReferenceConfig::load`]).
    #[default]
    Sac,
    /// The backend's hand-written controller ([`crate::EnvFactory::builtin_reference`]).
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

/// Which episodes a meta-test runs.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Split {
    /// The published episodes: the family's test tasks under seeds `seed + k`.
    #[default]
    Test,
    /// Episodes for choosing settings, never published as results: the test tasks under seeds
    /// disjoint from the test split's (`VALIDATION_SEED_OFFSET + seed + k`), then the family's
    /// own validation tasks where its task distribution has some.
    Validation,
}

impl Split {
    /// Its name in configurations and folder names.
    pub fn as_str(self) -> &'static str {
        match self {
            Split::Test => "test",
            Split::Validation => "validation",
        }
    }
}

/// Added to the environment seeds of the validation split: far above any seed a test split
/// uses (validation refuses `test.seed` values that would reach it).
pub const VALIDATION_SEED_OFFSET: u64 = 1 << 32;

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
    /// Indices of the test tasks to run; empty runs all of them. Default empty. Under the
    /// validation split the family's validation tasks follow its test tasks in this numbering.
    pub tasks: Vec<usize>,
    /// `test` (the published episodes) or `validation` (for choosing settings). Default `test`.
    pub split: Split,
}

impl Default for TestConfig {
    fn default() -> Self {
        Self {
            steps_per_task: 500,
            seeds: 5,
            seed: 0,
            methods: Method::TABLE.to_vec(),
            tasks: Vec::new(),
            split: Split::Test,
        }
    }
}

impl TestConfig {
    /// The environment seeds of the runs.
    pub fn env_seeds(&self) -> Vec<u64> {
        let base = match self.split {
            Split::Test => self.seed,
            Split::Validation => self.seed.wrapping_add(VALIDATION_SEED_OFFSET),
        };
        (0..self.seeds as u64)
            .map(|k| base.wrapping_add(k))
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
    /// its training (`tools/`'s `flip_probe` takes such a file). Default false.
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

/// How the reports draw and summarise (no stage depends on it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlotConfig {
    /// Width of the centred moving average drawn over the seed-mean reward (1 = raw). Default 10.
    pub smooth: usize,
    /// Seed of the bootstrap resampling behind the tables' intervals. Default 0.
    pub bootstrap_seed: u64,
}

impl Default for PlotConfig {
    fn default() -> Self {
        Self {
            smooth: 10,
            bootstrap_seed: 0,
        }
    }
}

/// The planner of RMPC or FMPC: the paper's random shooting, or CEM, MPPI or iCEM when its
/// table is given (`[fmpc.cem]`, `[fmpc.mppi]`, `[fmpc.icem]`, or `--set
/// fmpc.icem.iterations=3`; at most one). `population` is the number of sequences the model
/// scores per iteration (iCEM: in its first iteration), so CEM and MPPI cost `population ×
/// iterations` model rows per step against random shooting's `population`.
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
    /// MPPI instead of random shooting.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mppi: Option<MpcMppi>,
    /// iCEM instead of random shooting.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub icem: Option<MpcIcem>,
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
            mppi: None,
            icem: None,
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

/// MPPI's settings beyond those it shares with random shooting (see [`MppiConfig`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MpcMppi {
    /// Weighted-average updates per control step. Default 1.
    pub iterations: usize,
    /// Temperature λ, in units of the predicted discounted return. Default 1.0.
    pub lambda: f32,
    /// Perturbation standard deviation as a fraction of the action half-range. Default 0.5.
    pub noise_std: f32,
    /// Weight of the old plan in the update. Default 0.
    pub alpha: f32,
    /// Start from the previous plan shifted by one step. Default true.
    pub warm_start: bool,
}

impl Default for MpcMppi {
    fn default() -> Self {
        let c = MppiConfig::default();
        Self {
            iterations: c.iterations,
            lambda: c.lambda,
            noise_std: c.noise_std,
            alpha: c.alpha,
            warm_start: c.warm_start,
        }
    }
}

/// iCEM's settings beyond those it shares with random shooting (see [`IcemConfig`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MpcIcem {
    /// Refinement iterations per control step. Default 3.
    pub iterations: usize,
    /// Elites per iteration. Default a tenth of the population (at least 1) when unset.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub elites: Option<usize>,
    /// Exponent β of the coloured noise (0 white). Default 2.0.
    pub noise_beta: f32,
    /// Population shrink factor per iteration. Default 1.25.
    pub decay: f32,
    /// Fraction of the elites kept across iterations and control steps. Default 0.3.
    pub keep_elites: f32,
    /// Weight of the old distribution in the update. Default 0.1.
    pub alpha: f32,
    /// Initial standard deviation as a fraction of the action half-range. Default 0.5.
    pub init_std: f32,
    /// Start from the previous plan shifted by one step. Default true.
    pub warm_start: bool,
}

impl Default for MpcIcem {
    fn default() -> Self {
        let c = IcemConfig::default();
        Self {
            iterations: c.iterations,
            elites: None,
            noise_beta: c.noise_beta,
            decay: c.decay,
            keep_elites: c.keep_elites,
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
    /// Model-predictive path integral control.
    Mppi(MppiConfig),
    /// The improved cross-entropy method.
    Icem(IcemConfig),
}

impl MpcConfig {
    /// The planner's settings with sampler seed `seed` (when several tables are given, which
    /// [`FamilyConfig::validate`] refuses, CEM's wins, then MPPI's).
    pub fn planner(&self, seed: u64) -> MpcPlanner {
        let elites = |e: Option<usize>| e.unwrap_or((self.population / 10).max(1));
        if let (None, Some(m)) = (&self.cem, &self.mppi) {
            return MpcPlanner::Mppi(MppiConfig {
                population: self.population,
                horizon: self.horizon,
                iterations: m.iterations,
                lambda: m.lambda,
                noise_std: m.noise_std,
                alpha: m.alpha,
                discount: self.discount,
                warm_start: m.warm_start,
                seed,
            });
        }
        if let (None, None, Some(c)) = (&self.cem, &self.mppi, &self.icem) {
            return MpcPlanner::Icem(IcemConfig {
                population: self.population,
                horizon: self.horizon,
                iterations: c.iterations,
                elites: elites(c.elites),
                noise_beta: c.noise_beta,
                decay: c.decay,
                keep_elites: c.keep_elites,
                alpha: c.alpha,
                init_std: c.init_std,
                discount: self.discount,
                warm_start: c.warm_start,
                seed,
            });
        }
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
                elites: elites(c.elites),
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
            MpcPlanner::Mppi(c) => Box::new(mac_rl::planner::Mppi::new(c, task)?),
            MpcPlanner::Icem(c) => Box::new(mac_rl::planner::Icem::new(c, task)?),
        })
    }

    /// Model rows scored per control step (iCEM: at most).
    pub fn rows_per_step(&self) -> usize {
        match self.planner(0) {
            MpcPlanner::Shooting(_) => self.population,
            MpcPlanner::Cem(c) => c.population * c.iterations,
            MpcPlanner::Mppi(c) => c.rows_per_step(),
            MpcPlanner::Icem(c) => c.rows_per_step(),
        }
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
    /// The ensemble FMPC's planner (beyond the paper); unset: FMPC's (`[fmpc]`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fmpc_ensemble: Option<MpcConfig>,
    /// The ensemble of the methods beyond the paper (members, propagation, pessimism,
    /// bootstrap); unset: [`EnsembleConfig::default`]. Each member is the ENN of `[model]`
    /// meta-trained by `[reptile]` with seeds derived from the member's index.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ensemble: Option<EnsembleConfig>,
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
    /// Training on another engine than the meta-test's (sim-to-sim transfer; off by default).
    #[serde(skip_serializing_if = "TransferConfig::is_off")]
    pub transfer: TransferConfig,
}

/// Sim-to-sim transfer: every training stage (random and policy rollouts, aggregation rounds,
/// SAC training of the reference) runs on `train_backend`, the meta-test on the run's backend.
/// A model meta-trained on one engine's data then adapts online on the other engine's test
/// tasks; a loaded reference (`reference.load`) is used as it is.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TransferConfig {
    /// The training engine (`mujoco`, `rapier`); unset: the run's backend.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub train_backend: Option<String>,
}

impl TransferConfig {
    /// Whether training runs on the meta-test's engine.
    pub fn is_off(&self) -> bool {
        self.train_backend.is_none()
    }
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
    /// The ensemble settings (`[ensemble]`, or their defaults).
    pub fn ensemble_config(&self) -> EnsembleConfig {
        self.ensemble.clone().unwrap_or_default()
    }

    /// The planner settings of an MPC method (`None` for the others).
    pub fn mpc_config(&self, method: Method) -> Option<&MpcConfig> {
        match method {
            Method::Rmpc => Some(&self.rmpc),
            Method::Fmpc => Some(&self.fmpc),
            Method::FmpcEnsemble => Some(self.fmpc_ensemble.as_ref().unwrap_or(&self.fmpc)),
            Method::Mac | Method::MacPaper | Method::Reference | Method::MacEnsemble => None,
        }
    }

    /// The MAC settings of a MAC method (`None` for the others).
    pub fn mac_config(&self, method: Method) -> Option<&MacConfig> {
        match method {
            Method::Mac | Method::MacEnsemble => Some(&self.mac),
            Method::MacPaper => Some(&self.mac_paper.0),
            Method::Rmpc | Method::Fmpc | Method::Reference | Method::FmpcEnsemble => None,
        }
    }
}
