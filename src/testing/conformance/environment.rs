//! The environment half of the conformance suite: [`check_environment`] (what Gymnasium's env
//! checker does for Python envs) and [`check_reward_batch`].

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

use super::ok;
use crate::env::{ControlEnv, EnvError, Environment};
use crate::physics::Physics;

/// Checks the [`Environment`] contract (Gymnasium's env checker): seeded reset determinism,
/// observation shape and finiteness, action validation that leaves the environment usable,
/// `step` before `reset` refused, and the end of an episode: zero actions from `reset(Some(1))`
/// must end it (terminated or truncated, never both) within `max_steps` steps (pick a
/// `max_steps` past the task's time limit, or a task with a short one), after which `step` is
/// refused until the next reset.
pub fn check_environment<E: Environment>(mut make: impl FnMut() -> E, max_steps: usize) {
    let mut env = make();
    let name = env.name();
    let name = name.as_str();
    let od = env.observation_dim();
    let ad = env.action_dim();
    ensure!(
        name,
        matches!(env.step(&vec![0.0; ad]), Err(EnvError::NeedsReset(_))),
        "step before reset must be refused"
    );
    let rollout = |env: &mut E, seed: u64, n: usize| -> Vec<(Vec<f64>, f64)> {
        let mut rng = StdRng::seed_from_u64(99);
        let space = env.action_space().clone();
        let mut out = vec![(ok(name, env.reset(Some(seed)), "reset"), 0.0)];
        for _ in 0..n {
            let a: Vec<f64> = space
                .low
                .iter()
                .zip(&space.high)
                .map(|(l, h)| rng.random_range(*l..=*h))
                .collect();
            let s = ok(name, env.step(&a), "step");
            let done = s.done();
            out.push((s.obs, s.reward));
            if done {
                break;
            }
        }
        out
    };
    let a = rollout(&mut env, 11, 20);
    let b = rollout(&mut env, 11, 20);
    ensure!(
        name,
        a == b,
        "same seed and actions must give the same trajectory"
    );
    let mut fresh = make();
    let c = rollout(&mut fresh, 11, 20);
    ensure!(
        name,
        a == c,
        "a fresh environment with the same seed must give the same trajectory"
    );
    for (obs, r) in &a {
        ensure!(
            name,
            obs.len() == od,
            "observation length {} must equal observation_dim {od}",
            obs.len()
        );
        ensure!(
            name,
            obs.iter().all(|v| v.is_finite()),
            "observations must be finite"
        );
        ensure!(name, r.is_finite(), "rewards must be finite");
    }

    let obs = ok(name, env.reset(Some(5)), "reset");
    ensure!(
        name,
        matches!(
            env.step(&vec![0.0; ad + 1]),
            Err(EnvError::ActionLength { .. })
        ),
        "a wrong-length action must be an ActionLength error"
    );
    let mut nan = vec![0.0; ad];
    nan[0] = f64::NAN;
    ensure!(
        name,
        matches!(
            env.step(&nan),
            Err(EnvError::NonFiniteAction { index: 0, .. })
        ),
        "a NaN action must be a NonFiniteAction error"
    );
    let mut inf = vec![0.0; ad];
    inf[ad - 1] = f64::INFINITY;
    ensure!(
        name,
        matches!(env.step(&inf), Err(EnvError::NonFiniteAction { .. })),
        "an infinite action must be a NonFiniteAction error"
    );
    ok(
        name,
        env.step(&vec![0.0; ad]),
        "a valid step after refused ones",
    );
    let obs_again = ok(name, env.reset(Some(5)), "reset");
    ensure!(
        name,
        obs == obs_again,
        "refused actions must not consume randomness"
    );

    ok(name, env.reset(Some(1)), "reset");
    let mut ended = false;
    for _ in 0..max_steps {
        let s = ok(name, env.step(&vec![0.0; ad]), "step");
        ensure!(
            name,
            !(s.terminated && s.truncated),
            "terminated and truncated must not both be set"
        );
        if s.done() {
            ended = true;
            break;
        }
    }
    ensure!(
        name,
        ended,
        "no episode ended within max_steps = {max_steps} zero-action steps: give a max_steps past \
         the task's time limit (or a task with a shorter one)"
    );
    ensure!(
        name,
        matches!(env.step(&vec![0.0; ad]), Err(EnvError::NeedsReset(_))),
        "stepping after the episode ended must be refused until reset"
    );
    ok(name, env.reset(None), "reset after the end");
    ok(name, env.step(&vec![0.0; ad]), "step after reset");
}

/// Checks that `Task::reward_batch` on real transitions of `env` (stored in f32, as the
/// learning core stores them) equals the environment's reward within `tol` relative to
/// `1 + |r|`, and that `terminated_batch` agrees with `terminated`.
pub fn check_reward_batch<P: Physics>(env: &mut ControlEnv<P>, steps: usize, seed: u64, tol: f64) {
    let name = env.name();
    let name = name.as_str();
    let task = env.task().clone();
    let space = env.action_space().clone();
    let mut rng = StdRng::seed_from_u64(seed);
    let mut obs = ok(name, env.reset(Some(seed)), "reset");
    let (mut s, mut a, mut s2, mut r, mut t) = (vec![], vec![], vec![], vec![], vec![]);
    for _ in 0..steps {
        let act: Vec<f64> = space
            .low
            .iter()
            .zip(&space.high)
            .map(|(l, h)| rng.random_range(*l..=*h))
            .collect();
        let step = ok(name, env.step(&act), "step");
        s.extend(obs.iter().map(|&v| v as f32));
        a.extend(act.iter().map(|&v| v as f32));
        s2.extend(step.obs.iter().map(|&v| v as f32));
        r.push(step.reward);
        t.push(step.terminated);
        if step.done() {
            obs = ok(name, env.reset(None), "reset");
        } else {
            obs = step.obs;
        }
    }
    let mut rb = vec![0.0f32; r.len()];
    task.reward_batch(&s, &a, &s2, &mut rb);
    for (i, (x, y)) in r.iter().zip(&rb).enumerate() {
        let y = f64::from(*y);
        ensure!(
            name,
            (x - y).abs() <= tol * (1.0 + x.abs()),
            "reward_batch row {i}: {y} vs environment {x}"
        );
    }
    let mut tb = vec![false; t.len()];
    task.terminated_batch(&s2, &mut tb);
    ensure!(
        name,
        t == tb,
        "terminated_batch must agree with the environment"
    );
}
