//! The Meta Adaptation Controller (paper Alg. 3), in two configurations of one planner.
//!
//! At each horizon step MAC asks the reference policy what it would do in every imagined state,
//! predicts where that would lead *in the reference task* (meta model `θ*` with the reference
//! embedding `h_ref`), samples candidate actions, predicts where they lead *in the current task*
//! (the adapted `φ_test, h_test`), and compares the two next states by a cosine similarity. The
//! `elites` best rows survive and the whole population is refilled from them (a beam search), so
//! every row stays one coherent action sequence from the current state — unlike the released
//! code, which re-sorts actions per step so the executed action does not belong to the sequence
//! that scored best. The first action of the best sequence is executed.
//!
//! - [`MacConfig::default`] ("MAC", ours): cosine of the standardised predicted *changes*
//!   ([`Similarity::Delta`]), score `Σ_t γ^t (sim_t + 0.1 r_t)` ([`Ranking::Score`]), candidates
//!   from a per-step Gaussian that follows the elites with a std floor, a quarter of them centred
//!   on each row's own reference action ([`Sampler::Gaussian`]). None of these extras is in the
//!   paper or the released code; the README's ablation switches each off.
//! - [`MacConfig::paper`] ("MAC (paper)"): cosine of the raw next states, the ε most similar rows
//!   kept at every step and the final pick by summed similarity with the predicted reward breaking
//!   ties ([`Ranking::Similarity`]), candidates from a PERT distribution on the action range
//!   around a moving average of the mean reference action ([`Sampler::Pert`]), as the released
//!   code does (docs/paper.md).
//!
//! In both, a row the task declares terminated ranks below the rows that live longer, and a NaN
//! prediction ranks last ([`Standing`]).
//!
//! Reference predictions are computed once per distinct parent state (one state at the first
//! step, `elites` states after), not once per row, which keeps the cost near one model pass of
//! the population per horizon step.

use std::sync::Arc;

use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Beta, Distribution, StandardNormal};

use super::{PlanError, Planner, Standing, check_observation, top_k};
use crate::model::{Context, DynamicsModel, Ensemble, NeuralModel};
use crate::policy::Policy;
use crate::task::Task;

mod config;

pub use config::{MacConfig, Ranking, Sampler, Similarity};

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
    /// Gaussian: per-step means (`horizon × action_dim`); PERT: the mode (`action_dim`).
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
        if let Sampler::Pert { lambda, keep } = cfg.sampler
            && !(lambda > 0.0 && lambda.is_finite() && (0.0..=1.0).contains(&keep))
        {
            return Err(PlanError::Config(format!(
                "the PERT sampler needs lambda > 0 and keep in [0, 1], got {lambda} and {keep}"
            )));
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

    /// MAC for an [`Ensemble`] of meta-trained ENNs: the reference context holds every member
    /// frozen with its own embedding of training task `reference_task`, so each candidate's
    /// reference outcome is predicted as the ensemble predicts (its propagation); the
    /// similarity uses the members' mean statistics.
    pub fn for_ensemble(
        cfg: MacConfig,
        task: Arc<dyn Task>,
        policy: Arc<dyn Policy>,
        model: &Ensemble,
        reference_task: usize,
    ) -> Result<Self, PlanError> {
        let reference = model.task_context(reference_task)?;
        let members = model.members();
        let mean_of = |f: &dyn Fn(&NeuralModel) -> Vec<f32>| -> Vec<f32> {
            let mut acc = f(&members[0]);
            for m in &members[1..] {
                for (a, x) in acc.iter_mut().zip(f(m)) {
                    *a += x;
                }
            }
            let n = members.len() as f32;
            acc.iter_mut().for_each(|a| *a /= n);
            acc
        };
        let m = mean_of(&|x| x.state_stats().0);
        let s = mean_of(&|x| x.state_stats().1);
        let ds = mean_of(&|x| x.delta_stats().1);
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

    /// Cosine similarity of rows `a` and `b` (both predicted from state `s`) in the configured
    /// space: NaN when either holds a NaN or an infinity (so the row ranks last), 0 when either
    /// is zero (nothing to compare, as the released code's `CosineSimilarity`).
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
        if !(dot.is_finite() && denom.is_finite()) {
            f32::NAN
        } else if denom > 1e-12 {
            dot / denom
        } else {
            0.0
        }
    }

    /// The PERT distributions of the action components around the current mode.
    fn pert(&self, lambda: f32) -> Result<Vec<Beta<f32>>, PlanError> {
        (0..self.low.len())
            .map(|k| {
                let (lo, hi) = (self.low[k], self.high[k]);
                let r = (hi - lo).max(f32::MIN_POSITIVE);
                let m = self.mean[k].clamp(lo, hi);
                Beta::new(1.0 + lambda * (m - lo) / r, 1.0 + lambda * (hi - m) / r)
                    .map_err(|e| PlanError::Config(format!("PERT around mode {m}: {e}")))
            })
            .collect()
    }

    /// Moves the PERT mode towards `target` (kept when `target` is not finite).
    fn move_mode(&mut self, keep: f32, target: &[f32]) {
        if target.iter().all(|v| v.is_finite()) {
            for (m, t) in self.mean.iter_mut().zip(target) {
                *m = keep * *m + (1.0 - keep) * t;
            }
        }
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
        let mut step_sim = vec![0.0f32; n];
        let mut score = vec![0.0f32; n];
        let mut sim_sum = vec![0.0f32; n];
        let mut rew_sum = vec![0.0f32; n];
        let mut lived = vec![0usize; n];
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
            for i in 0..n {
                let p = parent[i];
                states[i * sd..(i + 1) * sd].copy_from_slice(&unique[p * sd..(p + 1) * sd]);
            }
            // Candidate actions.
            match self.cfg.sampler {
                Sampler::Gaussian => {
                    if self.mean.len() != h * ad {
                        // First call: centre on the reference action at the start state.
                        self.mean = a_ref[..ad].iter().copied().cycle().take(h * ad).collect();
                        self.std = (0..h * ad)
                            .map(|j| self.cfg.init_std * half[j % ad])
                            .collect();
                    }
                    for i in 0..n {
                        let p = parent[i];
                        for k in 0..ad {
                            let centre = if i < n_ref {
                                a_ref[p * ad + k]
                            } else {
                                self.mean[t * ad + k]
                            };
                            let z: f32 = StandardNormal.sample(&mut self.rng);
                            acts[i * ad + k] = (centre + self.std[t * ad + k] * z)
                                .clamp(self.low[k], self.high[k]);
                        }
                    }
                }
                Sampler::Pert { lambda, keep } => {
                    if self.mean.len() != ad {
                        // The released code starts from a zero mode.
                        self.mean = vec![0.0; ad];
                    }
                    // The mean reference action over the rows (each parent weighted by its rows).
                    let mut mean_ref = vec![0.0f32; ad];
                    for &p in &parent {
                        for k in 0..ad {
                            mean_ref[k] += a_ref[p * ad + k] / n as f32;
                        }
                    }
                    self.move_mode(keep, &mean_ref);
                    let dists = self.pert(lambda)?;
                    for i in 0..n {
                        for (k, d) in dists.iter().enumerate() {
                            let (lo, hi) = (self.low[k], self.high[k]);
                            acts[i * ad + k] = lo + (hi - lo) * d.sample(&mut self.rng);
                        }
                    }
                }
            }
            model.predict(ctx, &states, &acts, &mut next)?;
            self.task.reward_batch(&states, &acts, &next, &mut rewards);
            self.task.terminated_batch(&next, &mut term);
            for i in 0..n {
                hist[(i * h + t) * ad..(i * h + t + 1) * ad]
                    .copy_from_slice(&acts[i * ad..(i + 1) * ad]);
                if !alive[i] {
                    // Fell earlier: ranks below the living rows by `lived`.
                    step_sim[i] = f32::NEG_INFINITY;
                    continue;
                }
                let p = parent[i];
                let sim = self.similarity(
                    &states[i * sd..(i + 1) * sd],
                    &next[i * sd..(i + 1) * sd],
                    &s_ref[p * sd..(p + 1) * sd],
                );
                step_sim[i] = sim;
                sim_sum[i] += sim;
                rew_sum[i] += g * rewards[i];
                score[i] += g * (sim + self.cfg.reward_weight * rewards[i]);
                alive[i] = !term[i];
                lived[i] += usize::from(alive[i]);
            }
            g *= self.cfg.discount;
            let standings: Vec<Standing> = (0..n)
                .map(|i| match self.cfg.ranking {
                    Ranking::Score => Standing {
                        lived: lived[i],
                        score: score[i],
                        tie: 0.0,
                    },
                    Ranking::Similarity => Standing {
                        lived: lived[i],
                        score: step_sim[i],
                        tie: rew_sum[i],
                    },
                })
                .collect();
            elites = top_k(&standings, eps);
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
                    lived.clone(),
                );
                for i in 0..n {
                    let j = i % elites.len();
                    let e = elites[j];
                    parent[i] = j;
                    score[i] = old.0[e];
                    sim_sum[i] = old.1[e];
                    rew_sum[i] = old.2[e];
                    alive[i] = old.3[e];
                    lived[i] = old.5[e];
                    hist[i * h * ad..(i * h + t + 1) * ad]
                        .copy_from_slice(&old.4[e * h * ad..(e * h + t + 1) * ad]);
                }
            }
        }
        if self.cfg.ranking == Ranking::Similarity {
            // The executed sequence: the highest summed similarity, the reward breaking ties.
            let standings: Vec<Standing> = (0..n)
                .map(|i| Standing {
                    lived: lived[i],
                    score: sim_sum[i],
                    tie: rew_sum[i],
                })
                .collect();
            elites = top_k(&standings, eps);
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

        match self.cfg.sampler {
            Sampler::Pert { keep, .. } => {
                // Towards the elites' mean action of the next control step (the released code).
                let step = usize::from(h > 1);
                let k = elites.len() as f32;
                let target: Vec<f32> = (0..ad)
                    .map(|c| {
                        elites
                            .iter()
                            .map(|&e| hist[(e * h + step) * ad + c])
                            .sum::<f32>()
                            / k
                    })
                    .collect();
                self.move_mode(keep, &target);
            }
            Sampler::Gaussian => self.follow_elites(&elites, &hist, &half),
        }
        Ok(action)
    }

    fn reset(&mut self) {
        self.mean.clear();
        self.std.clear();
    }
}

impl Mac {
    /// Moves the Gaussian towards the elite sequences, then shifts it one step.
    fn follow_elites(&mut self, elites: &[usize], hist: &[f32], half: &[f32]) {
        let (h, ad) = (self.cfg.horizon, half.len());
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
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::{Switch, ToyModel, ToyParams, ToyRun, toy_family, toy_reference_policy};

    /// Regression for the released code's defect: it re-sorted actions at every horizon step,
    /// so the executed first action did not belong to the sequence that scored best. Here the
    /// chosen sequence, replayed through the model, must reproduce the score MAC reported, in
    /// both configurations.
    #[test]
    fn chosen_sequence_is_one_coherent_rollout() {
        let fam = toy_family();
        let params = ToyParams::from_task(&fam.test[0].params).unwrap();
        let both = Switch {
            reference: ToyModel::new(ToyParams::default(), 2),
            current: ToyModel::new(params, 2),
        };
        let ref_ctx = Switch::<ToyModel, ToyModel>::reference_context();
        let task: Arc<dyn Task> = Arc::new(ToyRun);
        let policy = Arc::new(toy_reference_policy());
        let ours = MacConfig {
            similarity: Similarity::Raw,
            ..MacConfig::default()
        };
        for base in [ours, MacConfig::paper()] {
            let cfg = MacConfig {
                population: 256,
                horizon: 5,
                elites: 16,
                seed: 1,
                ..base
            };
            let mut mac =
                Mac::new(cfg.clone(), task.clone(), policy.clone(), ref_ctx.clone()).unwrap();
            let obs = [0.3, -0.2];
            // A second plan too: the warm-started distribution must not break coherence.
            mac.plan(&obs, &both, &Context::default()).unwrap();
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
                "{:?}: {} vs {}",
                cfg.ranking,
                stats.similarity,
                sim / 5.0
            );
            assert!(
                (stats.reward - rew).abs() < 1e-3,
                "{:?}: {} vs {rew}",
                cfg.ranking,
                stats.reward
            );
        }
    }

    #[test]
    fn similarity_of_nan_is_nan_and_of_zero_is_zero() {
        let task: Arc<dyn Task> = Arc::new(ToyRun);
        let policy = Arc::new(toy_reference_policy());
        for similarity in [Similarity::Raw, Similarity::Standardized, Similarity::Delta] {
            let cfg = MacConfig {
                similarity,
                ..MacConfig::default()
            };
            let mac = Mac::new(cfg, task.clone(), policy.clone(), Context::default())
                .unwrap()
                .with_scales(vec![0.0; 2], vec![1.0; 2], vec![1.0; 2]);
            let s = [0.0, 0.0];
            assert!(mac.similarity(&s, &[f32::NAN, 1.0], &[1.0, 1.0]).is_nan());
            assert!(
                mac.similarity(&s, &[1.0, 1.0], &[f32::INFINITY, 0.0])
                    .is_nan()
            );
            assert_eq!(mac.similarity(&s, &[0.0, 0.0], &[1.0, 1.0]), 0.0);
            assert!((mac.similarity(&s, &[2.0, 0.0], &[1.0, 0.0]) - 1.0).abs() < 1e-6);
        }
    }

    #[test]
    fn pert_candidates_centre_on_the_moving_mode() {
        let task: Arc<dyn Task> = Arc::new(ToyRun);
        let policy = Arc::new(toy_reference_policy());
        let mut mac = Mac::new(MacConfig::paper(), task, policy, Context::default()).unwrap();
        mac.mean = vec![0.0, 0.0];
        mac.move_mode(0.1, &[0.5, -1.0]);
        assert_eq!(mac.mean, vec![0.45, -0.9]);
        mac.move_mode(0.1, &[f32::NAN, 0.0]);
        assert_eq!(mac.mean, vec![0.45, -0.9], "a NaN target leaves the mode");
        // PERT on [−1, 1] with mode m has mean (−1 + 4m + 1) / 6 and stays in range.
        let d = mac.pert(4.0).unwrap();
        let mut rng = StdRng::seed_from_u64(3);
        for (k, m) in [0.45f32, -0.9].into_iter().enumerate() {
            let xs: Vec<f32> = (0..20_000)
                .map(|_| -1.0 + 2.0 * d[k].sample(&mut rng))
                .collect();
            assert!(xs.iter().all(|x| (-1.0..=1.0).contains(x)));
            let mean = xs.iter().sum::<f32>() / xs.len() as f32;
            assert!((mean - 4.0 * m / 6.0).abs() < 0.02, "mode {m}: mean {mean}");
        }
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
