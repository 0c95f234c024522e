//! The Meta Adaptation Controller (paper Alg. 3).
//!
//! At each horizon step MAC asks the reference policy what it would do in every imagined state,
//! predicts where that would lead *in the reference task* (meta model `θ*` with the reference
//! embedding `h_ref`), samples candidate actions, predicts where they lead *in the current task*
//! (the adapted `φ_test, h_test`), and scores each candidate by the cosine similarity of the two
//! next states plus a weighted predicted reward. The `elites` best rows survive and the whole
//! population is refilled from them (a beam search), so every row stays one coherent action
//! sequence from the current state — unlike the released code, which re-sorts actions per step.
//! The first action of the best sequence is executed and the sampling distribution moves towards
//! the elites (an exponential moving average), shifted one step for the next control step.
//!
//! Reference predictions are computed once per distinct parent state (one state at the first
//! step, `elites` states after), not once per row, which keeps the cost near one model pass of
//! the population per horizon step.

use std::sync::Arc;

use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use super::{PlanError, Planner, check_observation, top_k};
use crate::model::{Context, DynamicsModel, NeuralModel};
use crate::policy::Policy;
use crate::task::Task;

/// The space in which predicted and reference next states are compared.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Similarity {
    /// Cosine of the raw state vectors (the paper's wording).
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

/// MAC settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MacConfig {
    /// Candidate rows per horizon step. Default 1024 (the paper: 8192).
    pub population: usize,
    /// `η`: planning horizon. Default 10.
    pub horizon: usize,
    /// `ε`: rows kept per horizon step. Default 64 (the paper: 512 of 8192).
    pub elites: usize,
    /// Weight of the predicted reward against the similarity (in [−1, 1]) in the score.
    /// Default 0.1.
    pub reward_weight: f32,
    /// Discount of later horizon steps in the score. Default 0.99.
    pub discount: f32,
    /// Comparison space. Default `Delta`.
    pub similarity: Similarity,
    /// EMA rate of the sampling distribution towards the elites. Default 0.1 (the paper's code).
    pub ema: f32,
    /// Initial standard deviation as a fraction of the action half-range. Default 0.5.
    pub init_std: f32,
    /// Floor of the standard deviation (same unit). Default 0.05.
    pub min_std: f32,
    /// Fraction of rows sampled around their own reference action instead of the distribution
    /// mean. Default 0.25.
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
            ema: 0.1,
            init_std: 0.5,
            min_std: 0.05,
            reference_fraction: 0.25,
            seed: 0,
        }
    }
}

/// Statistics of the last plan, for logging.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct MacStats {
    /// Mean per-step similarity of the chosen sequence.
    pub similarity: f32,
    /// Predicted discounted reward of the chosen sequence.
    pub reward: f32,
}

/// The Meta Adaptation Controller.
pub struct Mac {
    cfg: MacConfig,
    task: Arc<dyn Task>,
    policy: Arc<dyn Policy>,
    reference: Context,
    state_scale: Option<(Vec<f32>, Vec<f32>)>,
    delta_scale: Option<Vec<f32>>,
    rng: StdRng,
    low: Vec<f32>,
    high: Vec<f32>,
    mean: Vec<f32>,
    std: Vec<f32>,
    stats: MacStats,
    best: Vec<f32>,
}

impl Mac {
    /// MAC with reference policy `policy`, whose behaviour in the reference task is predicted with
    /// `reference` (the meta model `θ*` frozen with the reference embedding).
    pub fn new(
        cfg: MacConfig,
        task: Arc<dyn Task>,
        policy: Arc<dyn Policy>,
        reference: Context,
    ) -> Result<Self, PlanError> {
        if cfg.population == 0 || cfg.horizon == 0 {
            return Err(PlanError::Config(
                "population and horizon must be positive".into(),
            ));
        }
        if cfg.elites == 0 || cfg.elites > cfg.population {
            return Err(PlanError::Config(format!(
                "elites must be in 1..={} (the population), got {}",
                cfg.population, cfg.elites
            )));
        }
        if !(0.0..=1.0).contains(&cfg.reference_fraction) || !(0.0..=1.0).contains(&cfg.ema) {
            return Err(PlanError::Config(
                "reference_fraction and ema must be in [0, 1]".into(),
            ));
        }
        if policy.observation_dim() != task.observation_dim()
            || policy.action_dim() != task.action_dim()
        {
            return Err(PlanError::Config(format!(
                "reference policy maps {} → {} but the task has {} observations and {} actions",
                policy.observation_dim(),
                policy.action_dim(),
                task.observation_dim(),
                task.action_dim()
            )));
        }
        let (low, high) = task.action_bounds();
        Ok(Self {
            rng: StdRng::seed_from_u64(cfg.seed),
            low: low.iter().map(|&v| v as f32).collect(),
            high: high.iter().map(|&v| v as f32).collect(),
            mean: Vec::new(),
            std: Vec::new(),
            cfg,
            task,
            policy,
            reference,
            state_scale: None,
            delta_scale: None,
            stats: MacStats::default(),
            best: Vec::new(),
        })
    }

    /// MAC for a meta-trained ENN: the reference context is `model` frozen with the embedding of
    /// training task `reference_task`, and the similarity uses the model's statistics.
    pub fn for_model(
        cfg: MacConfig,
        task: Arc<dyn Task>,
        policy: Arc<dyn Policy>,
        model: &NeuralModel,
        reference_task: usize,
    ) -> Result<Self, PlanError> {
        let reference = model.task_context(reference_task)?;
        let (m, s) = model.state_stats();
        let (_, ds) = model.delta_stats();
        Ok(Self::new(cfg, task, policy, reference)?.with_scales(m, s, ds))
    }

    /// Sets the state mean/std and delta std used by the `Standardized` and `Delta` similarities
    /// (without them, both fall back to unit scales).
    pub fn with_scales(
        mut self,
        state_mean: Vec<f32>,
        state_std: Vec<f32>,
        delta_std: Vec<f32>,
    ) -> Self {
        self.state_scale = Some((state_mean, state_std));
        self.delta_scale = Some(delta_std);
        self
    }

    /// Statistics of the last plan.
    pub fn stats(&self) -> MacStats {
        self.stats
    }

    /// The whole action sequence (`horizon × action_dim`) whose first action the last plan
    /// returned.
    pub fn last_sequence(&self) -> &[f32] {
        &self.best
    }

    /// Cosine similarity of rows `a` and `b` (both predicted from state `s`) in the configured space.
    fn similarity(&self, s: &[f32], a: &[f32], b: &[f32]) -> f32 {
        let (mut dot, mut na, mut nb) = (0.0f32, 0.0f32, 0.0f32);
        for k in 0..a.len() {
            let (x, y) = match self.cfg.similarity {
                Similarity::Raw => (a[k], b[k]),
                Similarity::Standardized => match &self.state_scale {
                    Some((m, sd)) => ((a[k] - m[k]) / sd[k], (b[k] - m[k]) / sd[k]),
                    None => (a[k], b[k]),
                },
                Similarity::Delta => {
                    let d = self.delta_scale.as_ref().map_or(1.0, |d| d[k]);
                    ((a[k] - s[k]) / d, (b[k] - s[k]) / d)
                }
            };
            dot += x * y;
            na += x * x;
            nb += y * y;
        }
        let denom = (na * nb).sqrt();
        if denom > 1e-12 { dot / denom } else { 1.0 }
    }
}

impl Planner for Mac {
    fn plan(
        &mut self,
        obs: &[f64],
        model: &dyn DynamicsModel,
        ctx: &Context,
    ) -> Result<Vec<f64>, PlanError> {
        check_observation(obs, model.state_dim())?;
        let (n, h, ad, sd) = (
            self.cfg.population,
            self.cfg.horizon,
            model.action_dim(),
            model.state_dim(),
        );
        let eps = self.cfg.elites;
        let o: Vec<f32> = obs.iter().map(|&v| v as f32).collect();

        // Distinct parent states and each row's parent.
        let mut unique: Vec<f32> = o.clone();
        let mut parent: Vec<usize> = vec![0; n];
        let mut states = vec![0.0f32; n * sd];
        let mut next = vec![0.0f32; n * sd];
        let mut acts = vec![0.0f32; n * ad];
        let mut rewards = vec![0.0f32; n];
        let mut term = vec![false; n];
        let mut score = vec![0.0f32; n];
        let mut sim_sum = vec![0.0f32; n];
        let mut rew_sum = vec![0.0f32; n];
        let mut alive = vec![true; n];
        let mut hist = vec![0.0f32; n * h * ad];
        let mut elites: Vec<usize> = Vec::new();

        let half: Vec<f32> = self
            .low
            .iter()
            .zip(&self.high)
            .map(|(l, hi)| 0.5 * (hi - l))
            .collect();
        let n_ref = ((n as f32) * self.cfg.reference_fraction).round() as usize;
        let mut g = 1.0f32;
        for t in 0..h {
            // Reference behaviour from each distinct parent state.
            let m = unique.len() / sd;
            let mut a_ref = vec![0.0f32; m * ad];
            self.policy.act_batch(&unique, &mut a_ref);
            for (a, k) in a_ref.iter_mut().zip((0..ad).cycle()) {
                *a = a.clamp(self.low[k], self.high[k]);
            }
            let mut s_ref = vec![0.0f32; m * sd];
            model.predict(&self.reference, &unique, &a_ref, &mut s_ref)?;
            if self.mean.len() != h * ad {
                // First call: centre the distribution on the reference action at the start state.
                self.mean = a_ref[..ad].iter().copied().cycle().take(h * ad).collect();
                self.std = (0..h * ad)
                    .map(|j| self.cfg.init_std * half[j % ad])
                    .collect();
            }
            // Candidate actions.
            for i in 0..n {
                let p = parent[i];
                states[i * sd..(i + 1) * sd].copy_from_slice(&unique[p * sd..(p + 1) * sd]);
                for k in 0..ad {
                    let centre = if i < n_ref {
                        a_ref[p * ad + k]
                    } else {
                        self.mean[t * ad + k]
                    };
                    let z: f32 = StandardNormal.sample(&mut self.rng);
                    acts[i * ad + k] =
                        (centre + self.std[t * ad + k] * z).clamp(self.low[k], self.high[k]);
                }
            }
            model.predict(ctx, &states, &acts, &mut next)?;
            self.task.reward_batch(&states, &acts, &next, &mut rewards);
            self.task.terminated_batch(&next, &mut term);
            for i in 0..n {
                hist[(i * h + t) * ad..(i * h + t + 1) * ad]
                    .copy_from_slice(&acts[i * ad..(i + 1) * ad]);
                if !alive[i] {
                    continue;
                }
                let p = parent[i];
                let sim = self.similarity(
                    &states[i * sd..(i + 1) * sd],
                    &next[i * sd..(i + 1) * sd],
                    &s_ref[p * sd..(p + 1) * sd],
                );
                sim_sum[i] += sim;
                rew_sum[i] += g * rewards[i];
                score[i] += g * (sim + self.cfg.reward_weight * rewards[i]);
                alive[i] = !term[i];
            }
            g *= self.cfg.discount;
            elites = top_k(&score, eps);
            if t + 1 < h {
                // Refill the population from the elites, carrying their whole history.
                unique = elites
                    .iter()
                    .flat_map(|&e| next[e * sd..(e + 1) * sd].iter().copied())
                    .collect();
                let old = (
                    score.clone(),
                    sim_sum.clone(),
                    rew_sum.clone(),
                    alive.clone(),
                    hist.clone(),
                );
                for i in 0..n {
                    let j = i % elites.len();
                    let e = elites[j];
                    parent[i] = j;
                    score[i] = old.0[e];
                    sim_sum[i] = old.1[e];
                    rew_sum[i] = old.2[e];
                    alive[i] = old.3[e];
                    hist[i * h * ad..(i * h + t + 1) * ad]
                        .copy_from_slice(&old.4[e * h * ad..(e * h + t + 1) * ad]);
                }
            }
        }
        let best = elites[0];
        self.stats = MacStats {
            similarity: sim_sum[best] / h as f32,
            reward: rew_sum[best],
        };
        self.best = hist[best * h * ad..(best + 1) * h * ad].to_vec();
        let action: Vec<f64> = hist[best * h * ad..best * h * ad + ad]
            .iter()
            .map(|&v| f64::from(v))
            .collect();

        // Move the sampling distribution towards the elite sequences, then shift it one step.
        let k = elites.len() as f32;
        let a = self.cfg.ema;
        for j in 0..h * ad {
            let vals = elites.iter().map(|&e| hist[e * h * ad + j]);
            let mu = vals.clone().sum::<f32>() / k;
            let var = vals.map(|v| (v - mu) * (v - mu)).sum::<f32>() / k;
            self.mean[j] = (1.0 - a) * self.mean[j] + a * mu;
            self.std[j] =
                ((1.0 - a) * self.std[j] + a * var.sqrt()).max(self.cfg.min_std * half[j % ad]);
        }
        self.mean.rotate_left(ad);
        self.std.rotate_left(ad);
        let lm = h * ad - ad;
        if h > 1 {
            // The new last step repeats the one before it.
            let (prev_m, prev_s) = (
                self.mean[lm - ad..lm].to_vec(),
                self.std[lm - ad..lm].to_vec(),
            );
            self.mean[lm..].copy_from_slice(&prev_m);
            self.std[lm..].copy_from_slice(&prev_s);
        }
        Ok(action)
    }

    fn reset(&mut self) {
        self.mean.clear();
        self.std.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::{ToyModel, ToyParams, ToyRun, toy_family, toy_reference_policy};

    /// Regression for the released code's defect: it re-sorted actions at every horizon step,
    /// so the executed first action did not belong to the sequence that scored best. Here the
    /// chosen sequence, replayed through the model, must reproduce the score MAC reported.
    #[test]
    fn chosen_sequence_is_one_coherent_rollout() {
        let fam = toy_family();
        let params = ToyParams::from_task(&fam.test[0].params).unwrap();
        let model = ToyModel::new(params, 2);
        let reference = ToyModel::new(ToyParams::default(), 2);
        let task: Arc<dyn Task> = Arc::new(ToyRun);
        let cfg = MacConfig {
            population: 256,
            horizon: 5,
            elites: 16,
            similarity: Similarity::Raw,
            seed: 1,
            ..MacConfig::default()
        };
        // Reference predictions through a second true model: wrap it as the reference context by
        // running MAC with a model that dispatches on the context's `likely_task` tag.
        struct Two(ToyModel, ToyModel);
        impl DynamicsModel for Two {
            fn state_dim(&self) -> usize {
                2
            }
            fn action_dim(&self) -> usize {
                2
            }
            fn predict(
                &self,
                ctx: &Context,
                s: &[f32],
                a: &[f32],
                out: &mut [f32],
            ) -> Result<(), crate::model::ModelError> {
                if ctx.likely_task == Some(0) {
                    self.1.predict(ctx, s, a, out)
                } else {
                    self.0.predict(ctx, s, a, out)
                }
            }
            fn adapt(&self, _: &crate::model::Window) -> Result<Context, crate::model::ModelError> {
                Ok(Context::default())
            }
        }
        let both = Two(model.clone(), reference);
        let ref_ctx = Context {
            likely_task: Some(0),
            ..Context::default()
        };
        let policy = Arc::new(toy_reference_policy());
        let mut mac = Mac::new(cfg.clone(), task.clone(), policy.clone(), ref_ctx.clone()).unwrap();
        let obs = [0.3, -0.2];
        let first = mac.plan(&obs, &both, &Context::default()).unwrap();
        let seq = mac.last_sequence().to_vec();
        assert_eq!(seq.len(), 5 * 2);
        assert_eq!(first, vec![f64::from(seq[0]), f64::from(seq[1])]);
        // Replay the sequence.
        let mut s = vec![obs[0] as f32, obs[1] as f32];
        let (mut sim, mut rew, mut g) = (0.0f32, 0.0f32, 1.0f32);
        for t in 0..5 {
            let a = &seq[t * 2..t * 2 + 2];
            let mut a_ref = [0.0f32; 2];
            policy.act_batch(&s, &mut a_ref);
            let mut s_ref = [0.0f32; 2];
            both.predict(&ref_ctx, &s, &a_ref, &mut s_ref).unwrap();
            let mut s2 = [0.0f32; 2];
            both.predict(&Context::default(), &s, a, &mut s2).unwrap();
            let mut r = [0.0f32];
            task.reward_batch(&s, a, &s2, &mut r);
            sim += mac.similarity(&s, &s2, &s_ref);
            rew += g * r[0];
            g *= cfg.discount;
            s = s2.to_vec();
        }
        let stats = mac.stats();
        assert!(
            (stats.similarity - sim / 5.0).abs() < 1e-4,
            "{} vs {}",
            stats.similarity,
            sim / 5.0
        );
        assert!(
            (stats.reward - rew).abs() < 1e-3,
            "{} vs {rew}",
            stats.reward
        );
    }

    #[test]
    fn bad_configs_are_errors() {
        let task: Arc<dyn Task> = Arc::new(ToyRun);
        let policy = Arc::new(toy_reference_policy());
        let cfg = MacConfig {
            population: 8,
            elites: 9,
            ..MacConfig::default()
        };
        assert!(Mac::new(cfg, task.clone(), policy.clone(), Context::default()).is_err());
        let wrong = Arc::new(crate::policy::FnPolicy::new(3, 2, |_: &[f64]| {
            vec![0.0, 0.0]
        }));
        assert!(Mac::new(MacConfig::default(), task, wrong, Context::default()).is_err());
    }
}
