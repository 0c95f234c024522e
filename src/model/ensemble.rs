//! [`Ensemble`]: K dynamics models behind one [`DynamicsModel`], the model half of PETS (Chua et
//! al. 2018) against model exploitation.
//!
//! Members are trained on bootstrapped copies of the training data (each task's transitions
//! drawn with replacement), so they agree where the data is dense and disagree where it is
//! thin: exactly the states a planner reaches by exploiting a single model's errors. How a
//! population moves through the horizon is the [`Propagation`]; under [`Propagation::TsInf`]
//! the planners' shared scoring ([`crate::planner::sequence_returns`]) rolls every candidate out
//! once per member and scores `mean − κ·std` of the members' returns.
//!
//! Each control step every member adapts from the same window (its own embedding choice and
//! gradient steps), the members in parallel. Members may carry Gaussian heads
//! ([`ModelConfig::gaussian`]); the disagreement [`Ensemble::mean_and_std`] reports is the
//! members' (epistemic) spread. Propagation uses each member's mean, or, with
//! [`EnsembleConfig::sample`], a draw from its Gaussian head (PETS's trajectory sampling, the
//! noise a hash of the row so that predictions stay pure functions of their rows).

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::{Context, DynamicsModel, MemberRollouts, ModelConfig, ModelError, NeuralModel, Window};
use crate::data::Dataset;
use crate::meta::{Progress, ReptileConfig, reptile_train};

/// How an [`Ensemble`] propagates a population through the horizon (mbrl-lib's
/// "expectation", "random_model" and "fixed_model").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Propagation {
    /// Every row is predicted by every member and the members' mean is the next state.
    #[default]
    Expectation,
    /// Each row goes through one member, drawn afresh at every step (TS1). The draw is a hash
    /// of the row's bits and the ensemble's seed, so a row's prediction still depends on that
    /// row alone (the [`DynamicsModel`] contract), and planners may split populations freely.
    Ts1,
    /// Each candidate is rolled out once per member with the member fixed over the horizon
    /// (TS∞); the planners' scoring takes `mean − κ·std` of the members' returns (see
    /// [`EnsembleConfig::kappa`]). A plain `predict` call gives the expectation.
    TsInf,
}

/// Settings of an [`Ensemble`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EnsembleConfig {
    /// Number of members K. Default 5 (PETS).
    pub members: usize,
    /// Propagation through the horizon. Default expectation.
    pub propagation: Propagation,
    /// Pessimism κ of the TS∞ score `mean − κ·std` over the members' returns (0: their mean,
    /// PETS). Only [`Propagation::TsInf`] uses it. Default 0.
    pub kappa: f32,
    /// Train each member on a bootstrapped copy of the data (else all on the same data, the
    /// members differing only by their initialisation and minibatches). Default true.
    pub bootstrap: bool,
    /// Seed of the bootstrap draws, of TS1's member choice and of the draws of `sample`.
    /// Default 0.
    pub seed: u64,
    /// Each member predicts a draw from its Gaussian head instead of its mean (PETS's
    /// trajectory sampling: aleatoric noise in every particle); needs members with Gaussian
    /// heads ([`ModelConfig::gaussian`]). [`Ensemble::new`] and [`Ensemble::join`] set it on
    /// their members; [`Ensemble::from_members`] takes its members as they are. Default false.
    pub sample: bool,
}

impl Default for EnsembleConfig {
    fn default() -> Self {
        Self {
            members: 5,
            propagation: Propagation::Expectation,
            kappa: 0.0,
            bootstrap: true,
            seed: 0,
            sample: false,
        }
    }
}

impl EnsembleConfig {
    /// Most members an ensemble may have: TS1 draws them from 16 hash bits, and beyond a few
    /// dozen the cost grows with no gain reported in the literature.
    pub const MAX_MEMBERS: usize = 64;

    /// Checks the settings.
    pub fn validate(&self) -> Result<(), ModelError> {
        if self.members == 0 || self.members > Self::MAX_MEMBERS {
            return Err(ModelError::Config(format!(
                "an ensemble needs 1 to {} members, not {}",
                Self::MAX_MEMBERS,
                self.members
            )));
        }
        if !self.kappa.is_finite() || self.kappa < 0.0 {
            return Err(ModelError::Config(format!(
                "ensemble kappa must be finite and non-negative, not {}",
                self.kappa
            )));
        }
        Ok(())
    }
}

/// A seed for member `k` derived from `seed` (splitmix64), so that member 1 of seed 0 is not
/// member 0 of seed 1.
pub fn member_seed(seed: u64, k: usize) -> u64 {
    let mut z = seed
        ^ (k as u64)
            .wrapping_add(1)
            .wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Each task's transitions drawn `len` times with replacement (the same count as the task
/// has), from a generator seeded by `seed` and the task index.
pub fn bootstrap(data: &[Dataset], seed: u64) -> Vec<Dataset> {
    data.iter()
        .enumerate()
        .map(|(i, d)| {
            let mut rng = StdRng::seed_from_u64(member_seed(seed, i));
            let n = d.len();
            let idx: Vec<usize> = (0..n).map(|_| rng.random_range(0..n)).collect();
            let (states, actions, next_states) = d.gather(&idx);
            Dataset {
                state_dim: d.state_dim,
                action_dim: d.action_dim,
                states,
                actions,
                next_states,
            }
        })
        .collect()
}

/// K dynamics models behind one [`DynamicsModel`]: see the module documentation.
///
/// Members are usually [`NeuralModel`]s (ENNs or MLPs, built and trained by
/// [`Ensemble::new`] and [`Ensemble::train`]); any models of equal state and action lengths
/// can be joined with [`Ensemble::from_members`] (known dynamics beside learned ones, or
/// hand-written members in tests).
#[derive(Debug, Clone)]
pub struct Ensemble<M = NeuralModel> {
    members: Vec<M>,
    config: EnsembleConfig,
}

impl<M: DynamicsModel> Ensemble<M> {
    /// Joins `members` (as many as `config.members`, of equal state and action lengths).
    pub fn from_members(members: Vec<M>, config: EnsembleConfig) -> Result<Self, ModelError> {
        config.validate()?;
        if members.len() != config.members {
            return Err(ModelError::Config(format!(
                "{} members given for an ensemble of {}",
                members.len(),
                config.members
            )));
        }
        let dims = (members[0].state_dim(), members[0].action_dim());
        if let Some(k) = members
            .iter()
            .position(|m| (m.state_dim(), m.action_dim()) != dims)
        {
            return Err(ModelError::Config(format!(
                "member {k} predicts {}-long states from {}-long actions, member 0 {}/{}",
                members[k].state_dim(),
                members[k].action_dim(),
                dims.0,
                dims.1
            )));
        }
        Ok(Self { members, config })
    }

    /// The members.
    pub fn members(&self) -> &[M] {
        &self.members
    }

    /// The members, mutable (to change their adaptation settings, for example).
    pub fn members_mut(&mut self) -> &mut [M] {
        &mut self.members
    }

    /// The settings.
    pub fn config(&self) -> &EnsembleConfig {
        &self.config
    }

    /// Sets the propagation and κ (planning choices: the trained members stay).
    pub fn set_propagation(
        &mut self,
        propagation: Propagation,
        kappa: f32,
    ) -> Result<(), ModelError> {
        let config = EnsembleConfig {
            propagation,
            kappa,
            ..self.config.clone()
        };
        config.validate()?;
        self.config = config;
        Ok(())
    }

    fn member_context<'c>(&self, ctx: &'c Context, k: usize) -> Result<&'c Context, ModelError> {
        if ctx.members.len() != self.members.len() {
            return Err(ModelError::Context(format!(
                "the context holds {} member contexts for an ensemble of {}: build it with \
                 the ensemble's adapt()",
                ctx.members.len(),
                self.members.len()
            )));
        }
        Ok(&ctx.members[k])
    }

    /// Every member's prediction: `out` is `K × n × state_dim`, member-major.
    pub fn predict_all(
        &self,
        ctx: &Context,
        states: &[f32],
        actions: &[f32],
        out: &mut [f32],
    ) -> Result<(), ModelError> {
        let sd = self.state_dim();
        let n = states.len() / sd.max(1);
        let expected = self.members.len() * n * sd;
        if out.len() != expected {
            return Err(ModelError::Shape {
                what: "out",
                expected,
                got: out.len(),
            });
        }
        for (k, chunk) in out
            .chunks_exact_mut(n * sd)
            .enumerate()
            .take(self.members.len())
        {
            self.predict_member(ctx, k, states, actions, chunk)?;
        }
        Ok(())
    }

    /// Every member's prediction into a fresh member-major buffer (returned) and their mean
    /// into `mean` (`n × state_dim`, checked by the caller).
    fn members_mean(
        &self,
        ctx: &Context,
        states: &[f32],
        actions: &[f32],
        mean: &mut [f32],
    ) -> Result<Vec<f32>, ModelError> {
        let len = mean.len();
        let mut all = vec![0.0f32; self.members.len() * len];
        self.predict_all(ctx, states, actions, &mut all)?;
        let k = self.members.len() as f32;
        for (j, m) in mean.iter_mut().enumerate() {
            *m = all.iter().skip(j).step_by(len).sum::<f32>() / k;
        }
        Ok(all)
    }

    /// The members' mean and standard deviation (over members, per component) of the next
    /// state: the ensemble's disagreement, large where the training data was thin.
    pub fn mean_and_std(
        &self,
        ctx: &Context,
        states: &[f32],
        actions: &[f32],
        mean: &mut [f32],
        std: &mut [f32],
    ) -> Result<(), ModelError> {
        super::check_batch(self.state_dim(), self.action_dim(), states, actions, mean)?;
        if std.len() != mean.len() {
            return Err(ModelError::Shape {
                what: "std",
                expected: mean.len(),
                got: std.len(),
            });
        }
        let len = mean.len();
        let all = self.members_mean(ctx, states, actions, mean)?;
        let k = self.members.len() as f32;
        for j in 0..len {
            let m = mean[j];
            let v = all
                .iter()
                .skip(j)
                .step_by(len)
                .map(|x| (x - m) * (x - m))
                .sum::<f32>()
                / k;
            std[j] = v.sqrt();
        }
        Ok(())
    }

    /// TS1's member for the row `(state, action)`: a hash of its bits and the seed.
    fn ts1_member(&self, state: &[f32], action: &[f32]) -> usize {
        let mut h = self.config.seed ^ 0x51_7CC1_B727_220A;
        for v in state.iter().chain(action) {
            h = (h ^ u64::from(v.to_bits())).wrapping_mul(0x0000_0100_0000_01B3);
            h ^= h >> 29;
        }
        (member_seed(h, 0) % self.members.len() as u64) as usize
    }

    fn predict_ts1(
        &self,
        ctx: &Context,
        states: &[f32],
        actions: &[f32],
        out: &mut [f32],
    ) -> Result<(), ModelError> {
        let (sd, ad) = (self.state_dim(), self.action_dim());
        let n = states.len() / sd;
        let mut rows: Vec<Vec<usize>> = vec![Vec::new(); self.members.len()];
        for i in 0..n {
            let k = self.ts1_member(
                &states[i * sd..(i + 1) * sd],
                &actions[i * ad..(i + 1) * ad],
            );
            rows[k].push(i);
        }
        for (k, idx) in rows.iter().enumerate().filter(|(_, idx)| !idx.is_empty()) {
            let gather = |src: &[f32], d: usize| -> Vec<f32> {
                idx.iter()
                    .flat_map(|&i| src[i * d..(i + 1) * d].iter().copied())
                    .collect()
            };
            let (s, a) = (gather(states, sd), gather(actions, ad));
            let mut o = vec![0.0f32; idx.len() * sd];
            self.predict_member(ctx, k, &s, &a, &mut o)?;
            for (j, &i) in idx.iter().enumerate() {
                out[i * sd..(i + 1) * sd].copy_from_slice(&o[j * sd..(j + 1) * sd]);
            }
        }
        Ok(())
    }
}

impl Ensemble<NeuralModel> {
    /// K freshly initialised members for `n_tasks` training tasks, member `k` initialised from
    /// [`member_seed`]`(model.seed, k)`.
    pub fn new(
        state_dim: usize,
        action_dim: usize,
        n_tasks: usize,
        model: &ModelConfig,
        config: EnsembleConfig,
    ) -> Result<Self, ModelError> {
        config.validate()?;
        let members = (0..config.members)
            .map(|k| {
                let cfg = ModelConfig {
                    seed: member_seed(model.seed, k),
                    ..model.clone()
                };
                NeuralModel::new(state_dim, action_dim, n_tasks, cfg)
            })
            .collect::<Result<Vec<_>, _>>()?;
        Self::join(members, config)
    }

    /// Joins trained `members` as [`Ensemble::from_members`] does and sets their sampling as
    /// `config.sample` asks (member `k` draws with its own seed, so members holding the same
    /// row draw independently); `sample` with a member that has no Gaussian head is an error.
    pub fn join(mut members: Vec<NeuralModel>, config: EnsembleConfig) -> Result<Self, ModelError> {
        for (k, m) in members.iter_mut().enumerate() {
            let seed = config
                .sample
                .then(|| member_seed(config.seed ^ 0x5A3D_1E0F_77C4_9B21, k));
            m.set_sampling(seed)
                .map_err(|e| ModelError::Config(format!("ensemble.sample, member {k}: {e}")))?;
        }
        Self::from_members(members, config)
    }

    /// The context of training task `task` for every member: each member frozen with its own
    /// embedding of that task ([`NeuralModel::task_context`]), as [`Ensemble`]'s `adapt`
    /// would hold them.
    pub fn task_context(&self, task: usize) -> Result<Context, ModelError> {
        let members = self
            .members
            .iter()
            .map(|m| m.task_context(task))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Context {
            likely_task: Some(task),
            members,
            ..Context::default()
        })
    }

    /// The data member `k` trains on: a bootstrap of `data` (seeded by the ensemble's seed and
    /// `k`) when [`EnsembleConfig::bootstrap`] is set, else `data` itself.
    pub fn member_data(&self, data: &[Dataset], k: usize) -> Vec<Dataset> {
        if self.config.bootstrap {
            bootstrap(data, member_seed(self.config.seed, k))
        } else {
            data.to_vec()
        }
    }

    /// The REPTILE settings of member `k`: `cfg` with its seed derived by [`member_seed`].
    pub fn member_reptile(cfg: &ReptileConfig, k: usize) -> ReptileConfig {
        ReptileConfig {
            seed: member_seed(cfg.seed, k),
            ..cfg.clone()
        }
    }

    /// Meta-trains every member with REPTILE on its own data ([`Ensemble::member_data`]), the
    /// members side by side on rayon's threads; each member's result depends on its seeds
    /// only, not on the thread count. `progress(k, p)` reports member `k`'s iterations and
    /// may return `false` to stop that member. Returns each member's inner losses.
    pub fn train(
        &mut self,
        data: &[Dataset],
        cfg: &ReptileConfig,
        progress: impl Fn(usize, Progress) -> bool + Sync,
    ) -> Result<Vec<Vec<f32>>, ModelError> {
        let sets: Vec<Vec<Dataset>> = (0..self.members.len())
            .map(|k| self.member_data(data, k))
            .collect();
        self.members
            .par_iter_mut()
            .zip(sets)
            .enumerate()
            .map(|(k, (m, d))| {
                reptile_train(m, &d, &Self::member_reptile(cfg, k), 0, |_, p| {
                    progress(k, p)
                })
            })
            .collect()
    }
}

impl<M: DynamicsModel> DynamicsModel for Ensemble<M> {
    fn state_dim(&self) -> usize {
        self.members[0].state_dim()
    }

    fn action_dim(&self) -> usize {
        self.members[0].action_dim()
    }

    fn adapt_window(&self) -> usize {
        self.members
            .iter()
            .map(|m| m.adapt_window())
            .max()
            .unwrap_or(1)
    }

    fn predict(
        &self,
        ctx: &Context,
        states: &[f32],
        actions: &[f32],
        out: &mut [f32],
    ) -> Result<(), ModelError> {
        super::check_batch(self.state_dim(), self.action_dim(), states, actions, out)?;
        match self.config.propagation {
            Propagation::Ts1 => self.predict_ts1(ctx, states, actions, out),
            Propagation::Expectation | Propagation::TsInf => {
                self.members_mean(ctx, states, actions, out)?;
                Ok(())
            }
        }
    }

    fn adapt(&self, window: &Window) -> Result<Context, ModelError> {
        let members: Vec<Context> = self
            .members
            .par_iter()
            .map(|m| m.adapt(window))
            .collect::<Result<_, _>>()?;
        let mean = |f: fn(&Context) -> Option<f32>| -> Option<f32> {
            let v: Vec<f32> = members.iter().filter_map(f).collect();
            (!v.is_empty()).then(|| v.iter().sum::<f32>() / v.len() as f32)
        };
        Ok(Context {
            loss_before: mean(|c| c.loss_before),
            loss_after: mean(|c| c.loss_after),
            members,
            ..Context::default()
        })
    }

    fn member_rollouts(&self) -> Option<MemberRollouts> {
        (self.config.propagation == Propagation::TsInf).then_some(MemberRollouts {
            members: self.members.len(),
            kappa: self.config.kappa,
        })
    }

    fn predict_member(
        &self,
        ctx: &Context,
        member: usize,
        states: &[f32],
        actions: &[f32],
        out: &mut [f32],
    ) -> Result<(), ModelError> {
        let m = self.members.get(member).ok_or_else(|| {
            ModelError::Context(format!(
                "member {member} of an ensemble of {}",
                self.members.len()
            ))
        })?;
        m.predict(self.member_context(ctx, member)?, states, actions, out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::FnModel;

    fn constant(v: f32, sd: usize) -> FnModel<impl crate::testing::RowDynamics + Clone> {
        FnModel::new(sd, 1, move |_s: &[f32], _a: &[f32], o: &mut [f32]| {
            o.fill(v)
        })
    }

    #[test]
    fn bad_settings_and_members_are_errors() {
        for (members, kappa) in [(0, 0.0), (65, 0.0), (2, -1.0), (2, f32::NAN)] {
            let cfg = EnsembleConfig {
                members,
                kappa,
                ..EnsembleConfig::default()
            };
            assert!(cfg.validate().is_err(), "{members} {kappa}");
        }
        let cfg = |members| EnsembleConfig {
            members,
            ..EnsembleConfig::default()
        };
        assert!(Ensemble::from_members(vec![constant(1.0, 2)], cfg(2)).is_err());
        let mixed = vec![constant(1.0, 2), constant(1.0, 3)];
        assert!(Ensemble::from_members(mixed, cfg(2)).is_err());
        // A context from a single model is refused, not indexed.
        let ens = Ensemble::from_members(vec![constant(1.0, 2), constant(3.0, 2)], cfg(2)).unwrap();
        let mut out = [0.0f32; 2];
        let single = Context::default();
        assert!(ens.predict(&single, &[0.0, 0.0], &[0.0], &mut out).is_err());
        assert!(
            ens.predict_member(&single, 5, &[0.0, 0.0], &[0.0], &mut out)
                .is_err()
        );
        let ctx = ens.adapt(&Window::new(4)).unwrap();
        ens.predict(&ctx, &[0.0, 0.0], &[0.0], &mut out).unwrap();
        assert_eq!(out, [2.0, 2.0]);
        let (mut mean, mut std) = ([0.0f32; 2], [0.0f32; 2]);
        ens.mean_and_std(&ctx, &[0.0, 0.0], &[0.0], &mut mean, &mut std)
            .unwrap();
        assert_eq!((mean, std), ([2.0, 2.0], [1.0, 1.0]));
        assert!(
            ens.predict(&ctx, &[0.0, 0.0], &[0.0, 1.0], &mut out)
                .is_err()
        );
    }

    #[test]
    fn bootstraps_keep_sizes_differ_between_seeds_and_repeat_for_one() {
        let mut d = Dataset::new(1, 1);
        for i in 0..50 {
            let x = f64::from(i);
            d.push(&[x], &[0.0], &[x + 1.0]);
        }
        let a = bootstrap(std::slice::from_ref(&d), 1);
        assert_eq!(a[0].len(), 50);
        assert_eq!(
            a[0].states,
            bootstrap(std::slice::from_ref(&d), 1)[0].states
        );
        assert_ne!(
            a[0].states,
            bootstrap(std::slice::from_ref(&d), 2)[0].states
        );
        // Transitions stay whole: each next state is its state plus one.
        for (s, n) in a[0].states.iter().zip(&a[0].next_states) {
            assert_eq!(*n, s + 1.0);
        }
        assert_ne!(member_seed(0, 1), member_seed(1, 0));
    }
}
