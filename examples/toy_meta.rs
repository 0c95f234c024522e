//! Meta-trains on the toy point-mass family and compares RMPC, FMPC and MAC on its unseen tasks.
//!
//! ```text
//! cargo run --release --example toy_meta -- --iterations 800 --steps 100
//! ```
//! The toy robot is a point mass whose actuator gains, signs and drag change per task; the task
//! rewards running in +x, and the reference controller runs diagonally. RMPC and FMPC maximise
//! reward; MAC reproduces the reference gait in the new dynamics while still moving forward.

use std::sync::Arc;

use anyhow::Result;
use clap::Parser;
use indicatif::{ProgressBar, ProgressStyle};
use mac_rl::prelude::*;
use mac_rl::testing::{ToyRun, cosine, toy_datasets, toy_env, toy_family, toy_reference_policy};

#[derive(Parser, Debug)]
#[command(about = "Meta-train on the toy family and compare RMPC, FMPC and MAC")]
struct Args {
    /// REPTILE meta-iterations.
    #[arg(long, default_value_t = 800)]
    iterations: usize,
    /// Control steps per test task.
    #[arg(long, default_value_t = 100)]
    steps: usize,
    /// Master seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

fn bar(len: u64, msg: &str) -> ProgressBar {
    let pb = ProgressBar::new(len);
    pb.set_style(
        ProgressStyle::with_template(
            "{msg:>14} [{bar:40}] {pos}/{len} {elapsed_precise} eta {eta}",
        )
        .expect("static template")
        .progress_chars("=> "),
    );
    pb.set_message(msg.to_string());
    pb
}

fn train(data: &[Dataset], embedding_dim: usize, args: &Args, name: &str) -> Result<NeuralModel> {
    let cfg = ModelConfig {
        hidden: vec![64, 64],
        embedding_dim,
        seed: args.seed,
        adapt: AdaptConfig {
            window: 16,
            steps: 10,
            lr: 1e-3,
            ..AdaptConfig::default()
        },
        ..ModelConfig::default()
    };
    let mut model = NeuralModel::new(2, 2, data.len(), cfg)?;
    let rc = ReptileConfig {
        iterations: args.iterations,
        inner_steps: 10,
        inner_lr: 0.01,
        outer_lr: 0.5,
        seed: args.seed,
        ..ReptileConfig::default()
    };
    let pb = bar(rc.iterations as u64, name);
    reptile_train(&mut model, data, &rc, 0, |_, p| {
        pb.set_position(p.iteration as u64);
        true
    })?;
    pb.finish();
    Ok(model)
}

fn main() -> Result<()> {
    let args = Args::parse();
    let fam = toy_family();
    let task: Arc<dyn Task> = Arc::new(ToyRun);
    let data = toy_datasets(task.clone(), &fam, 16, 100, args.seed)?;
    let mlp = train(&data, 0, &args, "REPTILE MLP")?;
    let enn = train(&data, 4, &args, "REPTILE ENN")?;
    let policy = Arc::new(toy_reference_policy());

    // The behaviour MAC should reproduce: the reference controller in the reference task.
    let mut env = toy_env(task.clone(), &fam.reference.params)?;
    let mut obs = env.reset(Some(args.seed))?;
    let mut reference = Vec::new();
    for _ in 0..args.steps {
        obs = env.step(&policy.act(&obs))?.obs;
        reference.push(obs.clone());
    }

    println!("\n| test task | method | total reward | similarity to reference |");
    println!("|---|---|---:|---:|");
    for mt in &fam.test {
        for method in ["RMPC", "FMPC", "MAC"] {
            let shooting = ShootingConfig {
                population: 512,
                horizon: 6,
                seed: args.seed,
                ..ShootingConfig::default()
            };
            let (model, mut planner): (&NeuralModel, Box<dyn Planner>) = match method {
                "RMPC" => (&mlp, Box::new(RandomShooting::new(shooting, task.clone())?)),
                "FMPC" => (&enn, Box::new(RandomShooting::new(shooting, task.clone())?)),
                _ => {
                    let cfg = MacConfig {
                        population: 512,
                        horizon: 6,
                        elites: 32,
                        seed: args.seed,
                        ..MacConfig::default()
                    };
                    let reference_task = fam.reference_index().unwrap_or(0);
                    (
                        &enn,
                        Box::new(Mac::for_model(
                            cfg,
                            task.clone(),
                            policy.clone(),
                            &enn,
                            reference_task,
                        )?),
                    )
                }
            };
            let mut env = toy_env(task.clone(), &mt.params)?;
            let obs = env.reset(Some(args.seed))?;
            let mut agent = Agent::new(model, planner.as_mut());
            let recs = agent.run(&mut env, obs, args.steps, |_| {})?;
            let reward: f64 = recs.iter().map(|r| r.reward).sum();
            let sim = recs
                .iter()
                .skip(1)
                .zip(&reference)
                .map(|(r, s)| cosine(&r.obs, s))
                .sum::<f64>()
                / (recs.len().saturating_sub(1)).max(1) as f64;
            println!("| {} | {method} | {reward:.1} | {sim:.3} |", mt.name);
        }
    }
    Ok(())
}
