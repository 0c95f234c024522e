//! Transitions, per-task datasets, and data collection: random actions ([`collect_random`]) or
//! a policy's actions with exploration noise ([`collect_policy`]).

use rand::Rng;
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::env::{EnvError, Environment};
use crate::policy::Policy;

/// One observed transition `(s, a, s')`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Transition {
    /// State before the action.
    pub state: Vec<f32>,
    /// Action taken.
    pub action: Vec<f32>,
    /// State after the action.
    pub next_state: Vec<f32>,
}

/// Transitions of one task, stored as flat row-major arrays.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Dataset {
    /// State length.
    pub state_dim: usize,
    /// Action length.
    pub action_dim: usize,
    /// `len × state_dim` states.
    pub states: Vec<f32>,
    /// `len × action_dim` actions.
    pub actions: Vec<f32>,
    /// `len × state_dim` next states.
    pub next_states: Vec<f32>,
}

impl Dataset {
    /// An empty dataset.
    pub fn new(state_dim: usize, action_dim: usize) -> Self {
        Self {
            state_dim,
            action_dim,
            ..Self::default()
        }
    }

    /// Number of transitions.
    pub fn len(&self) -> usize {
        self.states.len() / self.state_dim.max(1)
    }

    /// Whether there is no transition.
    pub fn is_empty(&self) -> bool {
        self.states.is_empty()
    }

    /// Appends a transition given in f64 (as environments produce them).
    pub fn push(&mut self, state: &[f64], action: &[f64], next_state: &[f64]) {
        debug_assert_eq!(state.len(), self.state_dim);
        debug_assert_eq!(action.len(), self.action_dim);
        self.states.extend(state.iter().map(|&v| v as f32));
        self.actions.extend(action.iter().map(|&v| v as f32));
        self.next_states
            .extend(next_state.iter().map(|&v| v as f32));
    }

    /// Appends a transition in f32.
    pub fn push_transition(&mut self, t: &Transition) {
        self.states.extend_from_slice(&t.state);
        self.actions.extend_from_slice(&t.action);
        self.next_states.extend_from_slice(&t.next_state);
    }

    /// Transition `i`.
    pub fn get(&self, i: usize) -> Transition {
        let (s, a) = (self.state_dim, self.action_dim);
        Transition {
            state: self.states[i * s..(i + 1) * s].to_vec(),
            action: self.actions[i * a..(i + 1) * a].to_vec(),
            next_state: self.next_states[i * s..(i + 1) * s].to_vec(),
        }
    }

    /// Appends all transitions of `other` (same dimensions).
    pub fn extend(&mut self, other: &Dataset) {
        self.states.extend_from_slice(&other.states);
        self.actions.extend_from_slice(&other.actions);
        self.next_states.extend_from_slice(&other.next_states);
    }

    /// Rows `idx` gathered into contiguous `(states, actions, next_states)` buffers.
    pub fn gather(&self, idx: &[usize]) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
        let (s, a) = (self.state_dim, self.action_dim);
        let mut st = Vec::with_capacity(idx.len() * s);
        let mut ac = Vec::with_capacity(idx.len() * a);
        let mut nx = Vec::with_capacity(idx.len() * s);
        for &i in idx {
            st.extend_from_slice(&self.states[i * s..(i + 1) * s]);
            ac.extend_from_slice(&self.actions[i * a..(i + 1) * a]);
            nx.extend_from_slice(&self.next_states[i * s..(i + 1) * s]);
        }
        (st, ac, nx)
    }
}

/// Settings of random-action data collection.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CollectConfig {
    /// Number of rollouts. Default 10.
    pub rollouts: usize,
    /// Control steps per rollout (a rollout also stops early when the episode ends). Default 200.
    pub rollout_len: usize,
    /// Seed of the action sampler and of the environment resets. Default 0.
    pub seed: u64,
    /// Control steps each uniform random action is held for ([`collect_random`] only). Default
    /// 1, a new action every step, as the paper's data (0 counts as 1). Held actions are
    /// coloured noise: they push the robot further from its rest posture (a HalfCheetah turns
    /// over far more often) than white noise, whose successive actions cancel.
    #[serde(skip_serializing_if = "is_one")]
    pub hold: usize,
}

// The default is not serialised, so configurations written before `hold` keep their keys.
fn is_one(v: &usize) -> bool {
    *v == 1
}

impl CollectConfig {
    /// The environment seed of rollout `r`'s reset.
    pub fn reset_seed(&self, r: usize) -> u64 {
        self.seed.wrapping_mul(1_000_003).wrapping_add(r as u64)
    }
}

impl Default for CollectConfig {
    fn default() -> Self {
        Self {
            rollouts: 10,
            rollout_len: 200,
            seed: 0,
            hold: 1,
        }
    }
}

/// Collects transitions with actions drawn uniformly from the action space.
///
/// `progress` is called after each rollout with `(done, total)`.
pub fn collect_random<E: Environment + ?Sized>(
    env: &mut E,
    cfg: &CollectConfig,
    mut progress: impl FnMut(usize, usize),
) -> Result<Dataset, EnvError> {
    let hold = cfg.hold.max(1);
    let space = env.action_space().clone();
    rollouts(env, cfg, &mut progress, |t, _, action, rng| {
        if t % hold == 0 {
            for ((a, lo), hi) in action.iter_mut().zip(&space.low).zip(&space.high) {
                *a = rng.random_range(*lo..=*hi);
            }
        }
    })
}

/// The rollout loop both collectors share: `cfg.rollouts` seeded episodes of at most
/// `cfg.rollout_len` steps, `choose(t, obs, action, rng)` filling the action of step `t`.
fn rollouts<E: Environment + ?Sized>(
    env: &mut E,
    cfg: &CollectConfig,
    progress: &mut impl FnMut(usize, usize),
    mut choose: impl FnMut(usize, &[f64], &mut [f64], &mut StdRng),
) -> Result<Dataset, EnvError> {
    let mut rng = StdRng::seed_from_u64(cfg.seed);
    let ad = env.action_space().dim();
    let mut data = Dataset::new(env.observation_dim(), ad);
    let mut action = vec![0.0; ad];
    for r in 0..cfg.rollouts {
        let mut obs = env.reset(Some(cfg.reset_seed(r)))?;
        for t in 0..cfg.rollout_len {
            choose(t, &obs, &mut action, &mut rng);
            let step = env.step(&action)?;
            data.push(&obs, &action, &step.obs);
            if step.done() {
                break;
            }
            obs = step.obs;
        }
        progress(r + 1, cfg.rollouts);
    }
    Ok(data)
}

/// Collects transitions with a policy's actions plus Gaussian exploration noise.
///
/// Each action is `clip(π(s) + noise · (high − low) / 2 · ε)`, `ε ~ N(0, 1)` per component, so
/// `noise` is a share of the half-range. Why: random actions never make a robot run, so a model
/// trained on them alone has never seen the states and speeds of a gait; rollouts of a good
/// controller, perturbed, fill that gap (on-policy data in the sense of Nagabandi et al. 2018).
/// Fails with [`EnvError::ActionLength`] or [`EnvError::ObservationLength`] when the policy's
/// dimensions are not the environment's.
/// `progress` is called after each rollout with `(done, total)`.
pub fn collect_policy<E: Environment + ?Sized>(
    env: &mut E,
    policy: &dyn Policy,
    noise: f64,
    cfg: &CollectConfig,
    mut progress: impl FnMut(usize, usize),
) -> Result<Dataset, EnvError> {
    let space = env.action_space().clone();
    if policy.action_dim() != space.dim() {
        return Err(EnvError::ActionLength {
            expected: space.dim(),
            got: policy.action_dim(),
        });
    }
    if policy.observation_dim() != env.observation_dim() {
        return Err(EnvError::ObservationLength {
            expected: env.observation_dim(),
            got: policy.observation_dim(),
        });
    }
    rollouts(env, cfg, &mut progress, |_, obs, action, rng| {
        action.copy_from_slice(&policy.act(obs));
        for ((a, lo), hi) in action.iter_mut().zip(&space.low).zip(&space.high) {
            let eps: f64 = StandardNormal.sample(rng);
            *a = (*a + noise * 0.5 * (hi - lo) * eps).clamp(*lo, *hi);
        }
    })
}

/// Writes `bytes` to `path` atomically: a temporary file beside it, flushed, then renamed, so an
/// interrupted run never leaves a half-written file under the final name. On a failed write (a
/// full disk) the temporary file is removed and whatever `path` held stays as it was.
///
/// Fault injection for tests: with `MAC_RL_FAIL_WRITE=N` in the environment, the `N`-th call of
/// the process (counting from 1) writes half its bytes and then fails as a full disk would.
pub fn write_atomic(path: &std::path::Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::Write;
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)?;
    }
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(format!(".tmp{}", std::process::id()));
    let tmp = std::path::PathBuf::from(tmp);
    let written = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        if injected_failure() {
            f.write_all(&bytes[..bytes.len() / 2])?;
            return Err(std::io::Error::new(
                std::io::ErrorKind::StorageFull,
                "injected write failure (MAC_RL_FAIL_WRITE)",
            ));
        }
        f.write_all(bytes)?;
        f.sync_all()
    })();
    if let Err(e) = written {
        std::fs::remove_file(&tmp).ok();
        return Err(e);
    }
    std::fs::rename(&tmp, path)
}

/// Whether this call of [`write_atomic`] is the one `MAC_RL_FAIL_WRITE` asks to fail.
fn injected_failure() -> bool {
    use std::sync::OnceLock;
    use std::sync::atomic::{AtomicUsize, Ordering};
    static TARGET: OnceLock<Option<usize>> = OnceLock::new();
    static CALLS: AtomicUsize = AtomicUsize::new(0);
    let target = *TARGET.get_or_init(|| {
        std::env::var("MAC_RL_FAIL_WRITE")
            .ok()
            .and_then(|v| v.parse().ok())
    });
    target.is_some_and(|n| CALLS.fetch_add(1, Ordering::Relaxed) + 1 == n)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gather_picks_rows() {
        let mut d = Dataset::new(2, 1);
        d.push(&[0.0, 1.0], &[0.5], &[1.0, 2.0]);
        d.push(&[3.0, 4.0], &[-0.5], &[5.0, 6.0]);
        assert_eq!(d.len(), 2);
        let (s, a, n) = d.gather(&[1, 0]);
        assert_eq!(s, vec![3.0, 4.0, 0.0, 1.0]);
        assert_eq!(a, vec![-0.5, 0.5]);
        assert_eq!(n, vec![5.0, 6.0, 1.0, 2.0]);
        assert_eq!(d.get(1).next_state, vec![5.0, 6.0]);
    }

    /// A toy environment on nominal parameters.
    fn nominal_toy_env() -> impl Environment {
        let params = crate::physics::TaskParams::nominal();
        crate::testing::toy_env(std::sync::Arc::new(crate::testing::ToyRun), &params).expect("env")
    }

    /// `hold` repeats each random action for that many steps, starting again at every
    /// rollout; hold 1 is the white-noise data the default gives, draw for draw.
    #[test]
    fn held_random_actions_repeat_within_each_rollout() {
        let mut env = nominal_toy_env();
        let cfg = CollectConfig {
            rollouts: 2,
            rollout_len: 10,
            seed: 3,
            hold: 4,
        };
        let d = collect_random(&mut env, &cfg, |_, _| {}).expect("collect");
        assert_eq!(d.len(), 20, "the toy episode outlasts 10 steps");
        let a = |i: usize| d.get(i).action;
        for r in 0..2 {
            for t in 0..10 {
                let same = a(r * 10 + t) == a(r * 10 + t - t % 4);
                assert!(same, "rollout {r} step {t} is not its block's action");
            }
            assert_ne!(a(r * 10 + 3), a(r * 10 + 4), "a new draw every 4 steps");
        }
        // The second rollout starts a block of its own (step 10 is no continuation of 8-9).
        assert_ne!(a(9), a(10));
        let white = CollectConfig {
            hold: 1,
            ..cfg.clone()
        };
        let plain = CollectConfig {
            rollouts: 2,
            rollout_len: 10,
            seed: 3,
            ..CollectConfig::default()
        };
        let w = collect_random(&mut env, &white, |_, _| {}).expect("collect");
        assert_eq!(
            w,
            collect_random(&mut env, &plain, |_, _| {}).expect("collect")
        );
        assert_ne!(w.get(0).action, w.get(1).action);
        // The default is left out of the serialised form, so older stage keys still match.
        assert!(!toml::to_string(&plain).expect("toml").contains("hold"));
    }

    /// Policy rollouts reach the states the policy drives to (the toy reference runs at
    /// velocity (1.5, 1.5)), which random actions do not; noise 0 reproduces the policy's
    /// actions; a seed gives the same data twice; a policy of the wrong size is an error.
    #[test]
    fn policy_rollouts_cover_the_policy_states() {
        use crate::testing::toy_reference_policy;
        let mut env = nominal_toy_env();
        let cfg = CollectConfig {
            rollouts: 3,
            rollout_len: 60,
            seed: 4,
            ..CollectConfig::default()
        };
        let policy = toy_reference_policy();
        let fast = |d: &Dataset| {
            (0..d.len())
                .filter(|&i| d.get(i).next_state.iter().all(|v| *v > 1.2))
                .count() as f64
                / d.len() as f64
        };
        let random = collect_random(&mut env, &cfg, |_, _| {}).expect("random");
        let noisy = collect_policy(&mut env, &policy, 0.3, &cfg, |_, _| {}).expect("policy");
        assert_eq!(noisy.len(), 180);
        assert!(
            fast(&noisy) > 0.5 && fast(&random) < 0.05,
            "share of steps faster than 1.2 in both axes: policy {}, random {}",
            fast(&noisy),
            fast(&random)
        );
        let again = collect_policy(&mut env, &policy, 0.3, &cfg, |_, _| {}).expect("policy");
        assert_eq!(noisy, again);
        let exact = collect_policy(&mut env, &policy, 0.0, &cfg, |_, _| {}).expect("policy");
        for i in 0..exact.len() {
            let t = exact.get(i);
            let state: Vec<f64> = t.state.iter().map(|&v| f64::from(v)).collect();
            let want = crate::policy::Policy::act(&policy, &state);
            // Stored in f32: the policy read the f64 state.
            for (a, w) in t.action.iter().zip(want) {
                assert!((f64::from(*a) - w).abs() < 1e-5, "step {i}: {a} vs {w}");
            }
        }
        let wide = crate::policy::FnPolicy::new(3, 2, |_: &[f64]| vec![0.0, 0.0]);
        assert!(matches!(
            collect_policy(&mut env, &wide, 0.3, &cfg, |_, _| {}),
            Err(EnvError::ObservationLength {
                expected: 2,
                got: 3
            })
        ));
    }
}
