//! A soak of the meta-test loop: a million control steps of online adaptation and planning on
//! HalfCheetah-disabled on both engines, resident memory sampled every 100 000 steps; it must
//! stay flat within 2 % after the first sample (allocator warm-up). Small networks and planners
//! keep it to minutes, the loop is the one every meta-test runs. Ignored in `make test` (it
//! takes 10-20 minutes); run it alone:
//!
//! ```text
//! cargo test --release -p mac-bench --test soak -- --ignored --nocapture
//! ```
//! Optional: `SOAK_STEPS=200000` for a shorter run.

#![allow(clippy::unwrap_used)] // test helpers: a failure should panic with its message

use mac_bench::EnvFactory;
use mac_rl::prelude::*;

/// Resident set size of this process in bytes (`/proc/self/statm`).
fn rss() -> u64 {
    let statm = std::fs::read_to_string("/proc/self/statm").unwrap();
    let pages: u64 = statm.split_whitespace().nth(1).unwrap().parse().unwrap();
    pages * 4096
}

fn soak(factory: &dyn EnvFactory, steps: usize) -> Vec<(usize, u64)> {
    let family = "half_cheetah_disabled";
    let spec = factory.family(family).unwrap();
    let params = &spec.family.test[0].params;
    let mut env = factory.make(family, params).unwrap().env;
    let (sd, ad) = (env.observation_dim(), env.action_space().low.len());
    let model_cfg = ModelConfig {
        hidden: vec![16, 16],
        embedding_dim: 2,
        seed: 0,
        adapt: AdaptConfig {
            window: 8,
            steps: 1,
            lr: 1e-4,
            ..AdaptConfig::default()
        },
        ..ModelConfig::default()
    };
    let model = NeuralModel::new(sd, ad, spec.family.train.len(), model_cfg).unwrap();
    let cem = CemConfig {
        population: 16,
        horizon: 2,
        iterations: 2,
        elites: 4,
        seed: 0,
        ..CemConfig::default()
    };
    let mut planner = Cem::new(cem, spec.task.clone()).unwrap();
    let mut agent = Agent::new(&model, &mut planner);
    let mut obs = env.reset(Some(0)).unwrap();
    let mut samples = Vec::new();
    for t in 0..steps {
        if t % 100_000 == 0 {
            samples.push((t, rss()));
        }
        let (action, _) = agent.act(&obs).unwrap();
        match env.step(&action) {
            Ok(s) if !s.done() => {
                agent.observe(&obs, &action, &s.obs);
                obs = s.obs;
            }
            _ => obs = env.reset(None).unwrap(),
        }
    }
    samples.push((steps, rss()));
    samples
}

#[test]
#[ignore = "a soak of 10-20 minutes; run it alone with --ignored"]
fn memory_stays_flat_over_a_million_control_steps() {
    let steps: usize = std::env::var("SOAK_STEPS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1_000_000);
    let factories: [(&str, Box<dyn EnvFactory>); 2] = [
        ("mujoco", Box::new(mac_bench::backends::mujoco())),
        ("rapier", Box::new(mac_bench::backends::rapier())),
    ];
    for (name, factory) in factories {
        let start = std::time::Instant::now();
        let samples = soak(factory.as_ref(), steps);
        let mib: Vec<String> = samples
            .iter()
            .map(|(t, b)| format!("{t}: {:.2}", *b as f64 / (1 << 20) as f64))
            .collect();
        eprintln!(
            "{name}: {steps} control steps in {:.0} s; resident MiB at step {}",
            start.elapsed().as_secs_f64(),
            mib.join(", ")
        );
        let after_warm_up = &samples[1.min(samples.len() - 1)..];
        let base = after_warm_up[0].1 as f64;
        for &(t, b) in after_warm_up {
            let growth = b as f64 / base - 1.0;
            assert!(
                growth.abs() <= 0.02,
                "{name}: resident memory at step {t} is {:+.1} % of step {}'s",
                100.0 * growth,
                after_warm_up[0].0
            );
        }
    }
}
