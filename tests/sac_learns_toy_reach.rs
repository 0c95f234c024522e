//! SAC with a fixed seed learns the toy goal-reaching task within a small step budget, and a
//! uniform random policy stays far below the threshold.

use std::ops::ControlFlow;
use std::sync::{Arc, Mutex};

use mac_rl::physics::TaskParams;
use mac_rl::policy::{Policy, Sac, SacConfig, TrainConfig, TrainEvent, evaluate};
use mac_rl::testing::{ToyReach, toy_env};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// Uniform random actions in `[-1, 1]²` (interior mutability: `Policy::act` takes `&self`).
struct RandomPolicy(Mutex<StdRng>);

impl Policy for RandomPolicy {
    fn observation_dim(&self) -> usize {
        4
    }
    fn action_dim(&self) -> usize {
        2
    }
    fn act(&self, _obs: &[f64]) -> Vec<f64> {
        let mut rng = self.0.lock().expect("rng lock");
        (0..2).map(|_| rng.random_range(-1.0..=1.0)).collect()
    }
}

/// Mean return over 10 evaluation episodes of 100 steps.
const THRESHOLD: f64 = -40.0;

#[test]
fn sac_reaches_the_goal_and_random_does_not() {
    // Tiny networks gain nothing from threads; results are identical for any thread count.
    // SAFETY: this binary's only test sets the variable before rayon starts a thread or reads
    // the environment, and the harness's main thread does not touch it meanwhile.
    unsafe { std::env::set_var("RAYON_NUM_THREADS", "1") };
    let task = Arc::new(ToyReach::default());
    let mut env = toy_env(task, &TaskParams::nominal()).expect("env");

    let random = RandomPolicy(Mutex::new(StdRng::seed_from_u64(1)));
    let r = evaluate(&random, &mut env, 10, 1000, 200).expect("eval");
    let random_mean = r.iter().sum::<f64>() / r.len() as f64;

    let cfg = SacConfig {
        hidden: vec![64, 64],
        batch_size: 128,
        warmup_steps: 1000,
        actor_lr: 1e-3,
        critic_lr: 1e-3,
        alpha_lr: 1e-3,
        seed: 7,
        ..SacConfig::default()
    };
    let mut sac = Sac::for_env(&env, cfg).expect("sac");
    // About 20 s in the test profile; the evaluation reaches about −14 by step 5000.
    let steps = 6000;
    let tc = TrainConfig {
        total_steps: steps,
        eval_every: 1000,
        eval_episodes: 5,
        ..TrainConfig::default()
    };
    let t0 = std::time::Instant::now();
    sac.train(&mut env, &tc, |e| {
        if let TrainEvent::Eval(r) = e {
            eprintln!(
                "step {} eval {:.1} ({:.1}s)",
                r.step,
                r.mean_return,
                t0.elapsed().as_secs_f64()
            );
        }
        ControlFlow::Continue(())
    })
    .expect("train");
    let policy = sac.policy().expect("policy");
    let r = evaluate(&policy, &mut env, 10, 1000, 200).expect("eval");
    let sac_mean = r.iter().sum::<f64>() / r.len() as f64;
    eprintln!(
        "random {random_mean:.1}, SAC {sac_mean:.1}, {:.1}s",
        t0.elapsed().as_secs_f64()
    );
    assert!(
        random_mean < THRESHOLD - 30.0,
        "random policy scored {random_mean}"
    );
    assert!(
        sac_mean > THRESHOLD,
        "SAC scored {sac_mean} after {steps} steps"
    );
}
