//! The library in one screen: meta-train an ENN with REPTILE on the toy point-mass family, build
//! MAC with the reference controller, and run it on a task it never trained on.
//!
//! ```text
//! cargo run --release --example quickstart
//! ```
//! The lines between `README:begin` and `README:end` are the README's "Using the library"
//! snippet, verbatim (`tests/readme_snippet.rs` checks it); `cargo test --example quickstart`
//! runs the whole program as a test.

use std::sync::Arc;

use anyhow::Result;
use mac_rl::prelude::*;
use mac_rl::testing::{ToyRun, toy_datasets, toy_env, toy_family, toy_reference_policy};

/// Trains, plans and runs as the README shows; returns the total reward on the held-out task.
fn run() -> Result<f64> {
    // README:begin
    // The task (reward) and a family of dynamics: training, test and reference tasks.
    let task: Arc<dyn Task> = Arc::new(ToyRun);
    let family = toy_family();
    // One random-action Dataset per training task (mac_rl::data::collect_random).
    let data = toy_datasets(task.clone(), &family, 8, 100, 0)?;
    let model_cfg = ModelConfig {
        hidden: vec![32, 32],
        embedding_dim: 4,
        seed: 0,
        ..ModelConfig::default()
    };
    let mut enn = NeuralModel::new(2, 2, data.len(), model_cfg)?;
    let reptile_cfg = ReptileConfig {
        iterations: 300,
        inner_steps: 10,
        inner_lr: 0.01,
        seed: 0,
        ..ReptileConfig::default()
    };
    reptile_train(&mut enn, &data, &reptile_cfg, 0, |_, _| true)?;
    // MAC plans to reproduce what the reference policy does in the reference task.
    let policy = Arc::new(toy_reference_policy());
    let reference = family.reference_index().unwrap_or(0);
    let mac_cfg = MacConfig {
        population: 256,
        horizon: 6,
        seed: 0,
        ..MacConfig::default()
    };
    let mut mac = Mac::for_model(mac_cfg, task.clone(), policy, &enn, reference)?;
    // A held-out task: the agent adapts the ENN online from its last transitions.
    let mut env = toy_env(task, &family.test[0].params)?;
    let obs = env.reset(Some(0))?;
    let mut agent = Agent::new(&enn, &mut mac);
    let records = agent.run(&mut env, obs, 100, |_| {})?;
    let total_reward: f64 = records.iter().map(|r| r.reward).sum();
    // README:end
    Ok(total_reward)
}

fn main() -> Result<()> {
    let total_reward = run()?;
    println!("total reward on the held-out toy task: {total_reward:.2}");
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The program runs end to end, and MAC moves the point mass forward (+x) on the held-out
    /// task: random actions average no forward velocity and pay the action cost, a negative total.
    #[test]
    fn runs_and_moves_forward() -> Result<()> {
        let total_reward = run()?;
        assert!(total_reward.is_finite());
        assert!(total_reward > 0.0, "total reward {total_reward}");
        Ok(())
    }
}
