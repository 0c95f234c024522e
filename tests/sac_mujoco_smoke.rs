//! SAC trains on the MuJoCo HalfCheetah and Ant reference tasks (a short smoke run through
//! warm-up into updates), and the saved policy reloads with the same actions.

use std::ops::ControlFlow;

use mac_mujoco::robots;
use mac_rl::env::Environment;
use mac_rl::policy::{Policy, Sac, SacConfig, SacPolicy, TrainConfig};
use mac_rl::task::paper::benchmark;

#[test]
fn sac_runs_on_the_mujoco_reference_tasks() {
    for (name, masked) in [
        ("half_cheetah_disabled", vec![0]),
        ("ant_disabled", vec![0, 1]),
    ] {
        let bench = benchmark(name).expect("benchmark");
        let mut env =
            robots::benchmark_env(&bench, &bench.family.reference.params).expect("environment");
        let cfg = SacConfig {
            hidden: vec![32, 32],
            batch_size: 32,
            warmup_steps: 150,
            masked_observations: masked,
            ..SacConfig::default()
        };
        let dir = std::env::temp_dir().join(format!("mac-rl-sac-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let mut sac = Sac::for_env(&env, cfg).expect("sac");
        let tc = TrainConfig {
            total_steps: 300,
            checkpoint_dir: Some(dir.clone()),
            ..TrainConfig::default()
        };
        sac.train(&mut env, &tc, |_| ControlFlow::Continue(()))
            .expect("train");
        // One update after each step from the end of warm-up (step 150) on.
        assert_eq!(sac.updates(), 151, "{name}");
        let u = sac.last_update().expect("updates ran");
        assert!(
            u.critic_loss.is_finite() && u.actor_loss.is_finite(),
            "{name}: {u:?}"
        );

        let live = sac.policy().expect("policy");
        let loaded = SacPolicy::load(&dir).expect("load");
        let obs = env.reset(Some(1)).expect("reset");
        let a = loaded.act(&obs);
        assert_eq!(a, live.act(&obs), "{name}");
        assert_eq!(a.len(), env.action_dim());
        assert!(
            a.iter().all(|v| v.is_finite() && v.abs() <= 1.0),
            "{name}: {a:?}"
        );
        env.step(&a).expect("the loaded policy's action is valid");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
