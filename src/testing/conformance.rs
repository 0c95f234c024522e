//! The conformance suite every backend runs on its own engine: [`check_physics`],
//! [`check_environment`] (what Gymnasium's env checker does for Python envs) and
//! [`check_reward_batch`]. Each panics with a message naming the broken rule.

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

use crate::env::{ControlEnv, EnvError, Environment};
use crate::physics::{Physics, PhysicsError, Snapshot, TaskParams};

fn assert_close(a: &[f64], b: &[f64], tol: f64, what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: lengths differ");
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            (x - y).abs() <= tol * (1.0 + x.abs().max(y.abs())),
            "{what}: component {i} differs: {x} vs {y}"
        );
    }
}

/// Checks the [`Physics`] contract on instances made by `make`:
/// positive timestep, `reset` returns to `qpos0` at rest, control validation (length, NaN),
/// stepping keeps the state finite and advances time, snapshot → step → restore → step is
/// reproducible, and the nominal `apply` succeeds.
pub fn check_physics<P: Physics>(mut make: impl FnMut() -> P) {
    let mut p = make();
    let name = p.backend();
    assert!(p.timestep() > 0.0, "{name}: timestep must be positive");
    p.apply(&TaskParams::nominal())
        .unwrap_or_else(|e| panic!("{name}: nominal apply failed: {e}"));
    p.reset().expect("reset");
    assert_close(&p.qpos(), &p.qpos0(), 1e-9, "qpos after reset");
    assert!(
        p.qvel().iter().all(|v| *v == 0.0),
        "{name}: qvel after reset must be zero"
    );
    assert!(p.time().abs() < 1e-12, "{name}: time after reset must be 0");
    let nu = p.n_actuators();
    assert!(
        matches!(
            p.set_control(&vec![0.0; nu + 1]),
            Err(PhysicsError::Length { .. })
        ),
        "{name}: a control of the wrong length must be a Length error"
    );
    if nu > 0 {
        let mut bad = vec![0.0; nu];
        bad[nu - 1] = f64::NAN;
        assert!(
            matches!(p.set_control(&bad), Err(PhysicsError::NonFinite { .. })),
            "{name}: a NaN control must be a NonFinite error"
        );
    }
    let (nq, nv) = (p.qpos().len(), p.qvel().len());
    let mut rng = StdRng::seed_from_u64(3);
    let ctrl: Vec<f64> = (0..nu).map(|_| rng.random_range(-1.0..1.0)).collect();
    p.set_control(&ctrl).expect("set_control");
    p.step(3).expect("step");
    assert!(p.time() > 0.0, "{name}: time must advance");
    assert_eq!(p.qpos().len(), nq, "{name}: qpos length changed");
    assert_eq!(p.qvel().len(), nv, "{name}: qvel length changed");
    assert!(p.qpos().iter().chain(&p.qvel()).all(|v| v.is_finite()));
    let snap = p.snapshot();
    let t0 = p.time();
    let ctrl2: Vec<f64> = (0..nu).map(|_| rng.random_range(-1.0..1.0)).collect();
    p.set_control(&ctrl2).expect("set_control");
    p.step(10).expect("step");
    let (q1, v1) = (p.qpos(), p.qvel());
    p.restore(&snap).expect("restore");
    assert!(
        (p.time() - t0).abs() < 1e-12,
        "{name}: restore must restore time"
    );
    p.set_control(&ctrl2).expect("set_control");
    p.step(10).expect("step");
    assert_close(&p.qpos(), &q1, 1e-9, "qpos after snapshot/restore replay");
    assert_close(&p.qvel(), &v1, 1e-9, "qvel after snapshot/restore replay");
    let mut other = make();
    let foreign = Snapshot::new(0u8);
    assert!(
        matches!(other.restore(&foreign), Err(PhysicsError::ForeignSnapshot)),
        "{name}: a foreign snapshot must be refused"
    );
}

/// Checks the [`Environment`] contract (Gymnasium's env checker):
/// seeded reset determinism, observation shape and finiteness, action validation that leaves
/// the environment usable, `step` before `reset` refused, and `terminated`/`truncated`
/// behaviour (never both, time limit honoured, no step after the end without a reset).
pub fn check_environment<E: Environment>(mut make: impl FnMut() -> E, max_steps: usize) {
    let mut env = make();
    let od = env.observation_dim();
    let ad = env.action_dim();
    assert!(
        matches!(env.step(&vec![0.0; ad]), Err(EnvError::NeedsReset(_))),
        "step before reset must be refused"
    );
    let rollout = |env: &mut E, seed: u64, n: usize| -> Vec<(Vec<f64>, f64)> {
        let mut rng = StdRng::seed_from_u64(99);
        let space = env.action_space().clone();
        let mut out = vec![(env.reset(Some(seed)).expect("reset"), 0.0)];
        for _ in 0..n {
            let a: Vec<f64> = space
                .low
                .iter()
                .zip(&space.high)
                .map(|(l, h)| rng.random_range(*l..=*h))
                .collect();
            let s = env.step(&a).expect("step");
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
    assert_eq!(a, b, "same seed and actions must give the same trajectory");
    let mut fresh = make();
    let c = rollout(&mut fresh, 11, 20);
    assert_eq!(
        a, c,
        "a fresh environment with the same seed must give the same trajectory"
    );
    for (obs, r) in &a {
        assert_eq!(
            obs.len(),
            od,
            "observation length must equal observation_dim"
        );
        assert!(
            obs.iter().all(|v| v.is_finite()),
            "observations must be finite"
        );
        assert!(r.is_finite(), "rewards must be finite");
    }

    let obs = env.reset(Some(5)).expect("reset");
    assert!(
        matches!(
            env.step(&vec![0.0; ad + 1]),
            Err(EnvError::ActionLength { .. })
        ),
        "a wrong-length action must be an ActionLength error"
    );
    let mut nan = vec![0.0; ad];
    nan[0] = f64::NAN;
    assert!(
        matches!(
            env.step(&nan),
            Err(EnvError::NonFiniteAction { index: 0, .. })
        ),
        "a NaN action must be a NonFiniteAction error"
    );
    let mut inf = vec![0.0; ad];
    inf[ad - 1] = f64::INFINITY;
    assert!(matches!(
        env.step(&inf),
        Err(EnvError::NonFiniteAction { .. })
    ));
    let s = env
        .step(&vec![0.0; ad])
        .expect("a valid step after refused ones must work");
    let obs_again = env.reset(Some(5)).expect("reset");
    assert_eq!(
        obs, obs_again,
        "refused actions must not consume randomness"
    );
    let _ = s;

    env.reset(Some(1)).expect("reset");
    let mut steps = 0;
    let mut last = None;
    while steps < max_steps {
        let s = env.step(&vec![0.0; ad]).expect("step");
        steps += 1;
        assert!(
            !(s.terminated && s.truncated),
            "terminated and truncated must not both be set"
        );
        if s.done() {
            last = Some(s);
            break;
        }
    }
    if let Some(s) = last {
        let _ = s;
        assert!(
            matches!(env.step(&vec![0.0; ad]), Err(EnvError::NeedsReset(_))),
            "stepping after the episode ended must be refused until reset"
        );
        env.reset(None).expect("reset after the end");
        env.step(&vec![0.0; ad]).expect("step after reset");
    }
}

/// Checks that `Task::reward_batch` on real transitions of `env` (stored in f32, as the
/// learning core stores them) equals the environment's reward within `tol` relative to
/// `1 + |r|`, and that `terminated_batch` agrees with `terminated`.
pub fn check_reward_batch<P: Physics>(env: &mut ControlEnv<P>, steps: usize, seed: u64, tol: f64) {
    let task = env.task().clone();
    let space = env.action_space().clone();
    let mut rng = StdRng::seed_from_u64(seed);
    let mut obs = env.reset(Some(seed)).expect("reset");
    let (mut s, mut a, mut s2, mut r, mut t) = (vec![], vec![], vec![], vec![], vec![]);
    for _ in 0..steps {
        let act: Vec<f64> = space
            .low
            .iter()
            .zip(&space.high)
            .map(|(l, h)| rng.random_range(*l..=*h))
            .collect();
        let step = env.step(&act).expect("step");
        s.extend(obs.iter().map(|&v| v as f32));
        a.extend(act.iter().map(|&v| v as f32));
        s2.extend(step.obs.iter().map(|&v| v as f32));
        r.push(step.reward);
        t.push(step.terminated);
        if step.done() {
            obs = env.reset(None).expect("reset");
        } else {
            obs = step.obs;
        }
    }
    let mut rb = vec![0.0f32; r.len()];
    task.reward_batch(&s, &a, &s2, &mut rb);
    for (i, (x, y)) in r.iter().zip(&rb).enumerate() {
        let y = f64::from(*y);
        assert!(
            (x - y).abs() <= tol * (1.0 + x.abs()),
            "reward_batch row {i}: {y} vs environment {x}"
        );
    }
    let mut tb = vec![false; t.len()];
    task.terminated_batch(&s2, &mut tb);
    assert_eq!(t, tb, "terminated_batch must agree with the environment");
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use super::*;
    use crate::testing::{ToyPhysics, ToyReach, ToyRun, toy_env, toy_family};

    #[test]
    fn toy_physics_conforms() {
        check_physics(ToyPhysics::default);
    }

    #[test]
    fn toy_environments_conform() {
        let fam = toy_family();
        for mt in fam.train.iter().chain(&fam.test) {
            check_environment(|| toy_env(Arc::new(ToyRun), &mt.params).expect("env"), 500);
            check_environment(
                || toy_env(Arc::new(ToyReach::default()), &mt.params).expect("env"),
                500,
            );
        }
    }

    #[test]
    fn reward_batch_matches_environment() {
        let mut env = toy_env(Arc::new(ToyReach::default()), &TaskParams::nominal()).unwrap();
        check_reward_batch(&mut env, 300, 4, 1e-5);
        let mut env = toy_env(Arc::new(ToyRun), &toy_family().test[0].params).unwrap();
        check_reward_batch(&mut env, 300, 4, 1e-5);
    }
}
