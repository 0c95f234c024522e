//! The ground-truth dynamics of a physics engine as a [`DynamicsModel`]: the upper bound of what
//! a learned model can give a planner, and the tool to tell planner faults from model faults.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use rayon::prelude::*;

use super::{Context, DynamicsModel, ModelError, Window, check_batch};
use crate::env::{ControlEnv, Environment};
use crate::physics::{Physics, TaskParams};
use crate::task::Task;

/// Predicts `s' = f(s, a)` by putting a copy of the engine in state `s`, applying `a` for one
/// control period and observing. Rows are spread over one engine copy per rayon worker.
///
/// It works for tasks whose observation is the whole state `[qpos, qvel]` (HalfCheetah, Ant):
/// [`PhysicsOracle::new`] checks that and refuses other tasks (such as HalfCheetah-pier, whose
/// observation drops the blocks). Adaptation is a no-op: the oracle simulates the task it was
/// built for.
///
/// A row whose simulation diverges predicts "no change" (`s' = s`), so one exploding candidate
/// does not stop the planner; the number of such rows is kept in
/// [`PhysicsOracle::diverged_rows`].
pub struct PhysicsOracle<P: Physics> {
    /// One environment per worker: it derives the substeps, checks the actuator count, applies
    /// the perturbations and clamps actions exactly as the real environment does.
    engines: Vec<Mutex<ControlEnv<P>>>,
    task: Arc<dyn Task>,
    nq: usize,
    diverged: AtomicUsize,
}

impl<P: Physics> PhysicsOracle<P> {
    /// An oracle of `task` under `params`, with `copies` engines made by `make` (at least one;
    /// use the number of cores for speed).
    pub fn new(
        mut make: impl FnMut() -> P,
        task: Arc<dyn Task>,
        params: &TaskParams,
        copies: usize,
    ) -> Result<Self, ModelError> {
        let engines = (0..copies.max(1)).map(|_| make()).collect();
        Self::from_engines(engines, task, params)
    }

    /// An oracle of `task` under `params` over the given engines (one per worker; at least
    /// one), for engines whose loading can fail.
    pub fn from_engines(
        engines: Vec<P>,
        task: Arc<dyn Task>,
        params: &TaskParams,
    ) -> Result<Self, ModelError> {
        if engines.is_empty() {
            return Err(ModelError::Config("oracle: no engine given".into()));
        }
        let engines = engines
            .into_iter()
            .map(|p| {
                ControlEnv::with_params(p, task.clone(), params.clone())
                    .map(Mutex::new)
                    .map_err(|e| ModelError::Config(format!("oracle engine: {e}")))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let nq = {
            let env = engines[0].lock().map_err(|_| poisoned())?;
            let p = env.physics();
            let (q, v) = (p.qpos(), p.qvel());
            let obs = task
                .observe(p)
                .map_err(|e| ModelError::Config(format!("oracle engine: {e}")))?;
            let full: Vec<f64> = q.iter().chain(&v).copied().collect();
            if obs != full {
                return Err(ModelError::Config(format!(
                    "task {} observes {} values that are not [qpos, qvel] ({} values): the \
                     oracle needs the observation to be the whole state",
                    task.name(),
                    obs.len(),
                    full.len()
                )));
            }
            q.len()
        };
        Ok(Self {
            engines,
            task,
            nq,
            diverged: AtomicUsize::new(0),
        })
    }

    /// Rows whose simulation diverged so far (predicted as "no change").
    pub fn diverged_rows(&self) -> usize {
        self.diverged.load(Ordering::Relaxed)
    }

    fn step_rows(&self, env: &mut ControlEnv<P>, states: &[f32], actions: &[f32], out: &mut [f32]) {
        let (sd, ad) = (env.observation_dim(), env.action_dim());
        let (n_substeps, task) = (env.n_substeps(), self.task.as_ref());
        let (mut s, mut a) = (vec![0.0f64; sd], vec![0.0f64; ad]);
        for ((si, ai), oi) in states
            .chunks_exact(sd)
            .zip(actions.chunks_exact(ad))
            .zip(out.chunks_exact_mut(sd))
        {
            s.iter_mut().zip(si).for_each(|(d, v)| *d = f64::from(*v));
            a.iter_mut().zip(ai).for_each(|(d, v)| *d = f64::from(*v));
            env.action_space().clamp(&mut a);
            let p = env.physics_mut();
            let next = p
                .set_state(&s[..self.nq], &s[self.nq..])
                .and_then(|()| p.set_control(&task.control(&a)))
                .and_then(|()| p.step(n_substeps))
                .and_then(|()| task.observe(p));
            match next {
                Ok(o) if o.iter().all(|v| v.is_finite()) => {
                    oi.iter_mut().zip(&o).for_each(|(d, v)| *d = *v as f32);
                }
                _ => {
                    oi.copy_from_slice(si);
                    self.diverged.fetch_add(1, Ordering::Relaxed);
                }
            }
        }
    }
}

fn poisoned() -> ModelError {
    ModelError::Context("an oracle engine lock was poisoned by a panic".into())
}

impl<P: Physics> DynamicsModel for PhysicsOracle<P> {
    fn state_dim(&self) -> usize {
        self.task.observation_dim()
    }

    fn action_dim(&self) -> usize {
        self.task.action_dim()
    }

    fn predict(
        &self,
        _ctx: &Context,
        states: &[f32],
        actions: &[f32],
        out: &mut [f32],
    ) -> Result<(), ModelError> {
        let (sd, ad) = (self.state_dim(), self.action_dim());
        let n = check_batch(sd, ad, states, actions, out)?;
        let per = n.div_ceil(self.engines.len()).max(1);
        out.par_chunks_mut(per * sd)
            .zip(states.par_chunks(per * sd))
            .zip(actions.par_chunks(per * ad))
            .zip(&self.engines)
            .try_for_each(|(((o, s), a), engine)| {
                let mut engine = engine.lock().map_err(|_| poisoned())?;
                self.step_rows(&mut engine, s, a, o);
                Ok(())
            })
    }

    fn adapt(&self, _window: &Window) -> Result<Context, ModelError> {
        Ok(Context::default())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::Environment;
    use crate::physics::Perturbation;
    use crate::testing::{ToyPhysics, ToyReach, ToyRun, toy_env};

    #[test]
    fn oracle_predicts_what_the_environment_does() {
        let task: Arc<dyn Task> = Arc::new(ToyReach::default());
        let params = TaskParams::nominal().with(Perturbation::ActuatorGain {
            index: 0,
            gain: -1.0,
        });
        let oracle = PhysicsOracle::new(ToyPhysics::default, task.clone(), &params, 3).unwrap();
        let mut env = toy_env(task, &params).unwrap();
        let mut obs = env.reset(Some(4)).unwrap();
        let (mut states, mut actions, mut want) = (Vec::new(), Vec::new(), Vec::new());
        for k in 0..10 {
            let a = [0.3 * f64::from(k % 3) - 0.3, 0.8];
            let step = env.step(&a).unwrap();
            states.extend(obs.iter().map(|&v| v as f32));
            actions.extend(a.iter().map(|&v| v as f32));
            want.extend(step.obs.iter().map(|&v| v as f32));
            obs = step.obs;
        }
        let mut out = vec![0.0; want.len()];
        oracle
            .predict(&Context::default(), &states, &actions, &mut out)
            .unwrap();
        for (o, w) in out.iter().zip(&want) {
            assert!((o - w).abs() < 1e-5, "{o} vs {w}");
        }
        assert_eq!(oracle.diverged_rows(), 0);
        assert!(matches!(
            oracle.predict(&Context::default(), &states, &actions[1..], &mut out),
            Err(ModelError::Shape { .. })
        ));
    }

    #[test]
    fn oracle_refuses_partial_observations() {
        let task: Arc<dyn Task> = Arc::new(ToyRun);
        let err = PhysicsOracle::new(ToyPhysics::default, task, &TaskParams::nominal(), 1);
        assert!(matches!(err, Err(ModelError::Config(m)) if m.contains("whole state")));
    }
}
