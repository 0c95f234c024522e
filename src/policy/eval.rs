//! [`evaluate`]: total reward of a [`Policy`] over seeded episodes of an [`Environment`].

use super::Policy;
use crate::env::{EnvError, Environment};

/// Errors of [`evaluate`].
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// The environment failed.
    #[error(transparent)]
    Env(#[from] EnvError),
    /// The policy was made for other dimensions.
    #[error(
        "the policy maps {policy_obs} observations to {policy_act} actions, the environment has \
         {env_obs} and {env_act}"
    )]
    Dimensions {
        /// Policy observation length.
        policy_obs: usize,
        /// Policy action length.
        policy_act: usize,
        /// Environment observation length.
        env_obs: usize,
        /// Environment action length.
        env_act: usize,
    },
}

/// Runs `episodes` episodes of `policy` on `env` and returns each one's total reward.
///
/// Episode `i` starts from `env.reset(Some(seed + i))`, so the same seed gives the same start
/// states; an episode ends when the environment terminates or truncates it, or after
/// `max_steps` steps.
pub fn evaluate<P, E>(
    policy: &P,
    env: &mut E,
    episodes: usize,
    seed: u64,
    max_steps: usize,
) -> Result<Vec<f64>, EvalError>
where
    P: Policy + ?Sized,
    E: Environment + ?Sized,
{
    if policy.observation_dim() != env.observation_dim() || policy.action_dim() != env.action_dim()
    {
        return Err(EvalError::Dimensions {
            policy_obs: policy.observation_dim(),
            policy_act: policy.action_dim(),
            env_obs: env.observation_dim(),
            env_act: env.action_dim(),
        });
    }
    let mut returns = Vec::with_capacity(episodes);
    for i in 0..episodes {
        let mut obs = env.reset(Some(seed.wrapping_add(i as u64)))?;
        let mut total = 0.0;
        for _ in 0..max_steps {
            let st = env.step(&policy.act(&obs))?;
            total += st.reward;
            if st.done() {
                break;
            }
            obs = st.obs;
        }
        returns.push(total);
    }
    Ok(returns)
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use super::*;
    use crate::physics::TaskParams;
    use crate::policy::FnPolicy;
    use crate::testing::{ToyRun, toy_env};

    #[test]
    fn closure_controller_runs_and_dimensions_are_checked() {
        let mut env = toy_env(Arc::new(ToyRun), &TaskParams::nominal()).unwrap();
        let forward = FnPolicy::new(2, 2, |_: &[f64]| vec![1.0, 0.0]);
        let idle = FnPolicy::new(2, 2, |_: &[f64]| vec![0.0, 0.0]);
        let r = evaluate(&forward, &mut env, 2, 0, 1000).unwrap();
        let r0 = evaluate(&idle, &mut env, 2, 0, 1000).unwrap();
        assert_eq!(r.len(), 2);
        assert!(r[0] > r0[0] + 100.0, "{r:?} vs {r0:?}");
        let wrong = FnPolicy::new(3, 2, |_: &[f64]| vec![0.0, 0.0]);
        assert!(matches!(
            evaluate(&wrong, &mut env, 1, 0, 10),
            Err(EvalError::Dimensions { .. })
        ));
    }
}
