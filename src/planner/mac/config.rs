//! MAC's settings: the comparison space, the candidate sampler, the ranking and their defaults.

use serde::{Deserialize, Serialize};

/// The space in which predicted and reference next states are compared.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Similarity {
    /// Cosine of the raw state vectors (the paper and the released code).
    Raw,
    /// Cosine of the states standardised with the model's state statistics, so components with
    /// large units (positions) do not drown the rest.
    Standardized,
    /// Cosine of the predicted changes `s' − s`, standardised with the delta statistics. Both
    /// next states are predicted from the same `s`, and over one control step `s'` differs from
    /// `s` only a little, so cosines of whole states are all close to 1 and barely rank the
    /// candidates; their changes do.
    #[default]
    Delta,
}

/// How MAC draws its candidate actions.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind", deny_unknown_fields)]
pub enum Sampler {
    /// Ours: a Gaussian per horizon step, started on the reference action with std
    /// `init_std`, moved towards the elite sequences (rate `ema`) with a floor `min_std`, and
    /// shifted one step for the next control step; a `reference_fraction` of the rows is
    /// centred on their own reference action instead of the mean.
    #[default]
    Gaussian,
    /// The released code: at every horizon step, candidates from a PERT distribution (a scaled
    /// Beta) on the action range whose mode `m` is a moving average of the mean reference
    /// action, `m ← keep · m + (1 − keep) · mean(π_ref(S_t))`; after the plan, `m` moves the same
    /// way towards the elites' mean action of the next step. The Gaussian fields are unused.
    Pert {
        /// Shape λ: Beta(1 + λ (m − lo) / r, 1 + λ (hi − m) / r) on [lo, hi], r = hi − lo.
        /// Default 4.
        #[serde(default = "pert_lambda")]
        lambda: f32,
        /// Weight of the previous mode in the moving average (the released code's `alpha`).
        /// Default 0.1.
        #[serde(default = "pert_keep")]
        keep: f32,
    },
}

fn pert_lambda() -> f32 {
    4.0
}

fn pert_keep() -> f32 {
    0.1
}

/// How MAC ranks its rows (which survive each horizon step, which one is executed).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Ranking {
    /// Ours: the discounted score `Σ_t γ^t (sim_t + reward_weight · r_t)` so far, both for the
    /// elites of every step and for the executed sequence.
    #[default]
    Score,
    /// The paper and the released code: at every horizon step the ε rows whose next state is
    /// most similar to the reference one survive (the discounted predicted reward so far breaks
    /// ties); the executed sequence has the highest summed similarity, the discounted predicted
    /// reward breaking ties. `reward_weight` is unused.
    Similarity,
}

/// MAC settings. The defaults are ours ("MAC"); [`MacConfig::paper`] is the paper's ("MAC
/// (paper)").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MacConfig {
    /// Candidate rows per horizon step. Default 1024 (the paper: 8192).
    pub population: usize,
    /// `η`: planning horizon. Default 10.
    pub horizon: usize,
    /// `ε`: rows kept per horizon step. Default 64 (the paper: 512 of 8192).
    pub elites: usize,
    /// Weight of the predicted reward against the similarity (in [−1, 1]) in the score
    /// ([`Ranking::Score`] only). Default 0.1 (not in the paper).
    pub reward_weight: f32,
    /// Discount of later horizon steps in the score and the predicted reward. Default 0.99.
    pub discount: f32,
    /// Comparison space. Default `Delta` (the paper: `Raw`).
    pub similarity: Similarity,
    /// Candidate distribution. Default `Gaussian` (the released code: `Pert`).
    pub sampler: Sampler,
    /// Row ranking. Default `Score` (the paper: `Similarity`).
    pub ranking: Ranking,
    /// EMA rate of the Gaussian towards the elites. Default 0.1.
    pub ema: f32,
    /// Initial standard deviation of the Gaussian as a fraction of the action half-range.
    /// Default 0.5.
    pub init_std: f32,
    /// Floor of the Gaussian's standard deviation (same unit). Default 0.05 (not in the paper).
    pub min_std: f32,
    /// Fraction of the Gaussian's rows sampled around their own reference action instead of the
    /// distribution mean. Default 0.25 (not in the paper).
    pub reference_fraction: f32,
    /// Sampler seed. Default 0.
    pub seed: u64,
}

impl Default for MacConfig {
    fn default() -> Self {
        Self {
            population: 1024,
            horizon: 10,
            elites: 64,
            reward_weight: 0.1,
            discount: 0.99,
            similarity: Similarity::Delta,
            sampler: Sampler::Gaussian,
            ranking: Ranking::Score,
            ema: 0.1,
            init_std: 0.5,
            min_std: 0.05,
            reference_fraction: 0.25,
            seed: 0,
        }
    }
}

impl MacConfig {
    /// The paper's MAC as the released code runs it (docs/paper.md): raw-state cosine, PERT
    /// candidates (λ 4) around a moving average (keep 0.1) of the mean reference action, the ε
    /// most similar rows kept, the final pick by summed similarity then predicted reward; the
    /// other fields at their defaults (population, horizon and elites are set per preset).
    pub fn paper() -> Self {
        Self {
            similarity: Similarity::Raw,
            sampler: Sampler::Pert {
                lambda: pert_lambda(),
                keep: pert_keep(),
            },
            ranking: Ranking::Similarity,
            reward_weight: 0.0,
            reference_fraction: 0.0,
            min_std: 0.0,
            ..Self::default()
        }
    }
}
