//! Known dynamics as [`DynamicsModel`]s, for testing planners without learning: the exact toy
//! dynamics [`ToyModel`], two models behind one context switch ([`Switch`]), and a model from a
//! function of one transition ([`FnModel`]).

use crate::model::{Context, DynamicsModel, ModelError, Window};

use super::ToyParams;

/// The exact toy dynamics as a [`DynamicsModel`], for testing planners without learning.
///
/// States are the observations of [`ToyRun`](super::ToyRun) (`[vx, vy]`) or
/// [`ToyReach`](super::ToyReach) (`[x, y, vx, vy]`), chosen by `state_dim`. `adapt` ignores the
/// window.
#[derive(Debug, Clone)]
pub struct ToyModel {
    /// Dynamics parameters.
    pub params: ToyParams,
    /// 2 (velocity only) or 4 (position and velocity).
    pub state_dim: usize,
    /// Physics substeps per control step.
    pub substeps: usize,
    /// Physics step.
    pub timestep: f64,
}

impl ToyModel {
    /// The true dynamics of `params` at the toy tasks' control rate (5 × 0.01 s).
    pub fn new(params: ToyParams, state_dim: usize) -> Self {
        Self {
            params,
            state_dim,
            substeps: 5,
            timestep: 0.01,
        }
    }
}

impl DynamicsModel for ToyModel {
    fn state_dim(&self) -> usize {
        self.state_dim
    }
    fn action_dim(&self) -> usize {
        2
    }
    fn predict(
        &self,
        _ctx: &Context,
        states: &[f32],
        actions: &[f32],
        out: &mut [f32],
    ) -> Result<(), ModelError> {
        let sd = self.state_dim;
        predict_rows((sd, 2), states, actions, out, |s, a, o| {
            let (mut pos, mut vel) = if sd == 4 {
                ([s[0] as f64, s[1] as f64], [s[2] as f64, s[3] as f64])
            } else {
                ([0.0; 2], [s[0] as f64, s[1] as f64])
            };
            let u = [a[0] as f64, a[1] as f64];
            for _ in 0..self.substeps {
                self.params.substep(&mut pos, &mut vel, &u, self.timestep);
            }
            if sd == 4 {
                o.copy_from_slice(&[pos[0] as f32, pos[1] as f32, vel[0] as f32, vel[1] as f32]);
            } else {
                o.copy_from_slice(&[vel[0] as f32, vel[1] as f32]);
            }
        })
    }
    fn adapt(&self, _window: &Window) -> Result<Context, ModelError> {
        Ok(Context::default())
    }
}

/// Two dynamics behind one [`DynamicsModel`], told apart by the context: `reference` predicts for
/// [`Switch::reference_context`] (a context tagged `likely_task = Some(0)`, the reference task's
/// index), `current` for every other context. Planner tests use it to give MAC exact reference
/// predictions and a chosen model of the current task.
#[derive(Debug, Clone)]
pub struct Switch<R, C> {
    /// Dynamics of the reference task.
    pub reference: R,
    /// Dynamics the planner believes in for the current task.
    pub current: C,
}

impl<R, C> Switch<R, C> {
    /// The context that selects `reference`.
    pub fn reference_context() -> Context {
        Context {
            likely_task: Some(0),
            ..Context::default()
        }
    }
}

impl<R: DynamicsModel, C: DynamicsModel> DynamicsModel for Switch<R, C> {
    fn state_dim(&self) -> usize {
        self.current.state_dim()
    }
    fn action_dim(&self) -> usize {
        self.current.action_dim()
    }
    fn predict(
        &self,
        ctx: &Context,
        states: &[f32],
        actions: &[f32],
        out: &mut [f32],
    ) -> Result<(), ModelError> {
        if ctx.likely_task == Some(0) {
            self.reference.predict(ctx, states, actions, out)
        } else {
            self.current.predict(ctx, states, actions, out)
        }
    }
    fn adapt(&self, window: &Window) -> Result<Context, ModelError> {
        self.current.adapt(window)
    }
}

/// The prediction of one transition for [`FnModel`]: `f(state, action, next_state)`.
pub trait RowDynamics: Fn(&[f32], &[f32], &mut [f32]) + Send + Sync {}

impl<F: Fn(&[f32], &[f32], &mut [f32]) + Send + Sync> RowDynamics for F {}

/// A [`DynamicsModel`] from a function of one transition: `predict` calls
/// `f(state, action, next_state)` on each row (the context is not passed); `adapt` ignores the
/// window and returns the default context.
#[derive(Debug, Clone)]
pub struct FnModel<F> {
    state_dim: usize,
    action_dim: usize,
    f: F,
}

impl<F: Fn(&[f32], &[f32], &mut [f32]) + Send + Sync> FnModel<F> {
    /// A model of `state_dim` states and `action_dim` actions predicting by `f`.
    pub fn new(state_dim: usize, action_dim: usize, f: F) -> Self {
        Self {
            state_dim,
            action_dim,
            f,
        }
    }
}

impl<F: RowDynamics> DynamicsModel for FnModel<F> {
    fn state_dim(&self) -> usize {
        self.state_dim
    }
    fn action_dim(&self) -> usize {
        self.action_dim
    }
    fn predict(
        &self,
        _ctx: &Context,
        states: &[f32],
        actions: &[f32],
        out: &mut [f32],
    ) -> Result<(), ModelError> {
        let dims = (self.state_dim, self.action_dim);
        predict_rows(dims, states, actions, out, &self.f)
    }
    fn adapt(&self, _window: &Window) -> Result<Context, ModelError> {
        Ok(Context::default())
    }
}

/// Checks the buffers of a batched prediction of `(state_dim, action_dim)` rows, then predicts
/// each row by `row(state, action, next_state)`.
fn predict_rows(
    (sd, ad): (usize, usize),
    states: &[f32],
    actions: &[f32],
    out: &mut [f32],
    row: impl Fn(&[f32], &[f32], &mut [f32]),
) -> Result<(), ModelError> {
    crate::model::check_batch(sd, ad, states, actions, out)?;
    for ((s, a), o) in states
        .chunks_exact(sd)
        .zip(actions.chunks_exact(ad))
        .zip(out.chunks_exact_mut(sd))
    {
        row(s, a, o);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use super::*;
    use crate::env::Environment;
    use crate::testing::{ToyReach, toy_env, toy_family};

    #[test]
    fn toy_model_matches_toy_physics() {
        let fam = toy_family();
        let params = &fam.test[0].params;
        let mut env = toy_env(Arc::new(ToyReach::default()), params).unwrap();
        let model = ToyModel::new(ToyParams::from_task(params).unwrap(), 4);
        let mut obs = env.reset(Some(2)).unwrap();
        for k in 0..20 {
            let a = [((k as f64) * 0.3).sin(), 0.5];
            let step = env.step(&a).unwrap();
            let s: Vec<f32> = obs.iter().map(|&v| v as f32).collect();
            let mut out = [0.0f32; 4];
            model
                .predict(
                    &Context::default(),
                    &s,
                    &[a[0] as f32, a[1] as f32],
                    &mut out,
                )
                .unwrap();
            for (p, o) in out.iter().zip(&step.obs) {
                assert!((f64::from(*p) - o).abs() < 1e-5);
            }
            obs = step.obs;
        }
    }
}
