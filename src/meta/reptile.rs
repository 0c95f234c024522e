//! REPTILE (Nichol et al.) over per-task datasets, paper Alg. 1: for each iteration one task,
//! `k` SGD steps from `(θ, h_i)`, then `θ ← θ + α(φ − θ)` (the embedding row `h_i` moves the same
//! way, since only row `i` received gradients).

use rand::Rng;
use rand::SeedableRng;
use rand::rngs::StdRng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::data::Dataset;
use crate::model::{ModelError, NeuralModel, Prepared};
use crate::nn::{Grads, Mlp, SgdMomentum, Tape};

/// How the task of each iteration is chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TaskOrder {
    /// Iteration `t` trains task `t mod n` (the released code).
    #[default]
    RoundRobin,
    /// A uniformly drawn task.
    Random,
}

/// REPTILE meta-training settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ReptileConfig {
    /// Meta-iterations. Default 1000 (the paper: 100 000).
    pub iterations: usize,
    /// `k`: inner SGD steps per iteration. Default 20.
    pub inner_steps: usize,
    /// `β`: inner learning rate. Default 0.003.
    pub inner_lr: f64,
    /// Inner SGD momentum. Default 0.9.
    pub momentum: f64,
    /// Inner minibatch size. Default 32.
    pub batch_size: usize,
    /// `α` at the first iteration; it decays linearly to `final_outer_lr`. Default 0.5.
    pub outer_lr: f64,
    /// `α` at the last iteration. Default 0.
    pub final_outer_lr: f64,
    /// Task order. Default round robin.
    pub task_order: TaskOrder,
    /// Seed of minibatch and task sampling. Default 0.
    pub seed: u64,
    /// Tasks per meta-iteration (batched REPTILE, Nichol et al.): their inner loops run in
    /// parallel from the same `θ` and the outer step moves `θ` by `α` times the mean of their
    /// updates. Default 1, the paper's serial algorithm; results do not depend on the number
    /// of threads either way.
    pub meta_batch: usize,
}

impl Default for ReptileConfig {
    fn default() -> Self {
        Self {
            iterations: 1000,
            inner_steps: 20,
            inner_lr: 0.003,
            momentum: 0.9,
            batch_size: 32,
            outer_lr: 0.5,
            final_outer_lr: 0.0,
            task_order: TaskOrder::RoundRobin,
            seed: 0,
            meta_batch: 1,
        }
    }
}

impl ReptileConfig {
    /// `α` at iteration `t` (linear decay).
    pub fn outer_lr_at(&self, t: usize) -> f64 {
        let frac = if self.iterations > 1 {
            t as f64 / (self.iterations - 1) as f64
        } else {
            0.0
        };
        self.outer_lr + (self.final_outer_lr - self.outer_lr) * frac
    }
}

/// Progress of meta-training, reported after every iteration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    /// Iterations done (1-based).
    pub iteration: usize,
    /// Total iterations.
    pub iterations: usize,
    /// Task trained in this iteration.
    pub task: usize,
    /// Mean inner-loop loss of this iteration.
    pub loss: f32,
}

/// Meta-trains `model` on `data[i]` = transitions of training task `i`, iterations
/// `start..cfg.iterations` (pass `start > 0` to resume a checkpoint: sampling depends only on
/// the seed and the iteration index, so a resumed run equals an uninterrupted one).
///
/// The normaliser is fitted on all data first if it has seen none. Returns the mean inner loss
/// of every iteration run. `progress` may return `false` to stop early (the model then holds the
/// result of the last finished iteration). A non-finite inner loss, weight or embedding stops
/// training with [`ModelError::Diverged`], before that iteration's outer step.
pub fn reptile_train(
    model: &mut NeuralModel,
    data: &[Dataset],
    cfg: &ReptileConfig,
    start: usize,
    mut progress: impl FnMut(&NeuralModel, Progress) -> bool,
) -> Result<Vec<f32>, ModelError> {
    if data.is_empty() || data.iter().any(|d| d.is_empty()) {
        return Err(ModelError::NoData(
            "every training task needs transitions".into(),
        ));
    }
    if model.has_embeddings() && data.len() != model.n_tasks() {
        return Err(ModelError::Config(format!(
            "{} datasets for a model with {} task embeddings",
            data.len(),
            model.n_tasks()
        )));
    }
    if cfg.batch_size == 0 || cfg.inner_steps == 0 || cfg.meta_batch == 0 {
        return Err(ModelError::Config(
            "batch_size, inner_steps and meta_batch must be positive".into(),
        ));
    }
    if model.normalizer().input.count() == 0.0 {
        model.update_normalizer(data);
    }
    let prepared: Vec<Prepared> = data.iter().map(|d| model.prepare(d)).collect();
    let b = cfg.meta_batch;
    let mut workers: Vec<Inner> = (0..b).map(|_| Inner::new(model, cfg, b > 1)).collect();
    let d = model.embedding_dim();
    let mut losses = Vec::with_capacity(cfg.iterations.saturating_sub(start));
    for t in start..cfg.iterations {
        // The task and minibatches of slot j of iteration t depend only on (seed, t, j).
        let jobs: Vec<(usize, StdRng)> = (0..b)
            .map(|j| {
                let mut rng = StdRng::seed_from_u64(slot_seed(cfg.seed, t, j));
                let task = match cfg.task_order {
                    TaskOrder::RoundRobin => (t * b + j) % data.len(),
                    TaskOrder::Random => rng.random_range(0..data.len()),
                };
                (task, rng)
            })
            .collect();
        let theta: &NeuralModel = model;
        let run = |w: &mut Inner, (task, rng): (usize, StdRng)| {
            let h = theta.task_embedding(if d > 0 { task } else { 0 })?;
            Ok::<f32, ModelError>(w.run(theta, h, &prepared[task], cfg, rng))
        };
        let inner: Vec<f32> = if b == 1 {
            vec![run(&mut workers[0], jobs[0].clone())?]
        } else {
            workers
                .par_iter_mut()
                .zip(jobs.clone())
                .map(|(w, job)| run(w, job))
                .collect::<Result<_, _>>()?
        };
        // A NaN would spread to θ and every later iteration: stop before the outer step, so
        // the model (and the caller's latest checkpoint) stays finite.
        let finite = |v: &[f32]| v.iter().all(|x| x.is_finite());
        let bad = inner
            .iter()
            .zip(&workers)
            .zip(&jobs)
            .find(|((l, w), _)| !l.is_finite() || !finite(w.phi.params()) || !finite(&w.h));
        if let Some(((&loss, _), &(task, _))) = bad {
            return Err(ModelError::Diverged {
                iteration: t,
                task,
                loss,
            });
        }
        // θ ← θ + α·mean_j(φ_j − θ); each task's embedding row moves by α times the mean of
        // its own slots' updates.
        let alpha = cfg.outer_lr_at(t) as f32;
        let theta = model.net_mut().params_mut();
        if b == 1 {
            for (th, phi) in theta.iter_mut().zip(workers[0].phi.params()) {
                *th += alpha * (phi - *th);
            }
        } else {
            for (i, th) in theta.iter_mut().enumerate() {
                let mean = workers.iter().map(|w| w.phi.params()[i]).sum::<f32>() / b as f32;
                *th += alpha * (mean - *th);
            }
        }
        let n_tasks = model.n_tasks();
        if d > 0 {
            let emb = model.embeddings_mut();
            let mut delta = vec![0.0f32; emb.len()];
            let mut counts = vec![0usize; n_tasks];
            for (w, &(task, _)) in workers.iter().zip(&jobs) {
                for (k, v) in w.h.iter().enumerate() {
                    delta[task * d + k] += v - emb[task * d + k];
                }
                counts[task] += 1;
            }
            for (task, &c) in counts.iter().enumerate() {
                if c > 0 {
                    for k in 0..d {
                        emb[task * d + k] += alpha * delta[task * d + k] / c as f32;
                    }
                }
            }
        }
        let loss = inner.iter().sum::<f32>() / b as f32;
        losses.push(loss);
        let keep_going = progress(
            model,
            Progress {
                iteration: t + 1,
                iterations: cfg.iterations,
                task: jobs[0].0,
                loss,
            },
        );
        if !keep_going {
            break;
        }
    }
    Ok(losses)
}

/// The seed of slot `j` of iteration `t` (slot 0 keeps the serial algorithm's seeds).
fn slot_seed(seed: u64, t: usize, j: usize) -> u64 {
    let s = seed ^ (t as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    if j == 0 {
        s
    } else {
        s ^ (j as u64)
            .wrapping_mul(0xD1B5_4A32_D192_ED03)
            .rotate_left(17)
    }
}

/// One inner loop's buffers: `φ`, `h`, their momentum, the tape and a minibatch.
struct Inner {
    phi: Mlp,
    h: Vec<f32>,
    opt: SgdMomentum,
    opt_h: SgdMomentum,
    tape: Tape,
    x: Vec<f32>,
    y: Vec<f32>,
    dout: Vec<f32>,
    idx: Vec<usize>,
}

impl Inner {
    fn new(model: &NeuralModel, cfg: &ReptileConfig, parallel_slots: bool) -> Self {
        let net = model.net();
        let (lr, mu) = (cfg.inner_lr as f32, cfg.momentum as f32);
        // Targets are state deltas; a Gaussian head outputs twice as many columns.
        let (sd, out) = (
            crate::model::DynamicsModel::state_dim(model),
            net.output_dim(),
        );
        let din = net.input_dim() - model.embedding_dim();
        let tape = if parallel_slots {
            // The slots already fill the cores.
            Tape::new().single_threaded()
        } else {
            Tape::new()
        };
        Self {
            phi: net.clone(),
            h: vec![0.0; model.embedding_dim()],
            opt: SgdMomentum::new(net.n_params(), lr, mu),
            opt_h: SgdMomentum::new(model.embedding_dim(), lr, mu),
            tape,
            x: vec![0.0; cfg.batch_size * din],
            y: vec![0.0; cfg.batch_size * sd],
            dout: vec![0.0; cfg.batch_size * out],
            idx: vec![0; cfg.batch_size],
        }
    }

    /// `k` SGD-with-momentum steps from `(θ, h)` on `data`; returns the mean minibatch loss
    /// (each measured before its step).
    fn run(
        &mut self,
        theta: &NeuralModel,
        h: &[f32],
        data: &Prepared,
        cfg: &ReptileConfig,
        mut rng: StdRng,
    ) -> f32 {
        self.phi.params_mut().copy_from_slice(theta.net().params());
        self.h.copy_from_slice(h);
        self.opt.reset();
        self.opt_h.reset();
        let n = cfg.batch_size;
        let mut sum = 0.0f32;
        for _ in 0..cfg.inner_steps {
            for i in self.idx.iter_mut() {
                *i = rng.random_range(0..data.rows as u32) as usize;
            }
            data.gather(&self.idx, &mut self.x, &mut self.y);
            let pred = self.tape.forward(&self.phi, &self.x, n, &self.h);
            sum += theta.loss_of(pred, &self.y, Some(&mut self.dout));
            let keep = self.opt.momentum;
            let has_h = !self.h.is_empty();
            self.tape.backward(
                &self.phi,
                &self.x,
                &self.h,
                &self.dout,
                Grads {
                    params: Some(self.opt.velocity_mut()),
                    tail: has_h.then_some(self.opt_h.velocity_mut()),
                    input: None,
                    keep,
                },
            );
            self.opt.apply(self.phi.params_mut());
            if has_h {
                self.opt_h.apply(&mut self.h);
            }
        }
        sum / cfg.inner_steps as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outer_lr_decays_linearly() {
        let cfg = ReptileConfig {
            iterations: 11,
            outer_lr: 1.0,
            final_outer_lr: 0.0,
            ..ReptileConfig::default()
        };
        assert!((cfg.outer_lr_at(0) - 1.0).abs() < 1e-12);
        assert!((cfg.outer_lr_at(5) - 0.5).abs() < 1e-12);
        assert!(cfg.outer_lr_at(10).abs() < 1e-12);
    }

    #[test]
    fn a_diverging_inner_loop_stops_with_an_error_and_a_finite_model() {
        use crate::model::ModelConfig;
        use crate::testing::{ToyRun, toy_datasets, toy_family};
        let fam = toy_family();
        let data = toy_datasets(std::sync::Arc::new(ToyRun), &fam, 2, 30, 1).unwrap();
        let new_model = || {
            let cfg = ModelConfig {
                hidden: vec![16, 16],
                embedding_dim: 2,
                ..ModelConfig::default()
            };
            NeuralModel::new(2, 2, fam.train.len(), cfg).unwrap()
        };
        let run = |inner_lr: f64, model: &mut NeuralModel| {
            let cfg = ReptileConfig {
                iterations: 20,
                inner_steps: 10,
                inner_lr,
                ..ReptileConfig::default()
            };
            reptile_train(model, &data, &cfg, 0, |_, _| true)
        };
        let mut stable = new_model();
        assert_eq!(run(0.003, &mut stable).unwrap().len(), 20);
        let mut model = new_model();
        match run(1e4, &mut model) {
            Err(ModelError::Diverged { iteration, .. }) => assert!(iteration < 20),
            other => panic!("expected Diverged, got {other:?}"),
        }
        assert!(model.net().params().iter().all(|v| v.is_finite()));
        assert!(model.embeddings().iter().flatten().all(|v| v.is_finite()));
    }
}
