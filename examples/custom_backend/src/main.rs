//! Meta-trains an ENN on the pendulum family of the template backend and compares MAC with the
//! reference alone and FMPC on its held-out tasks.
//!
//! ```text
//! cargo run --release -p mac-custom-backend -- [--iterations N] [--seed S]
//! ```

use anyhow::{Context as _, Result, bail};
use mac_custom_backend::{RunConfig, run};

fn main() -> Result<()> {
    let mut cfg = RunConfig::default();
    let mut args = std::env::args().skip(1);
    while let Some(flag) = args.next() {
        let value = args
            .next()
            .with_context(|| format!("{flag} needs a value"))?;
        match flag.as_str() {
            "--iterations" => cfg.iterations = value.parse().context("--iterations")?,
            "--seed" => cfg.seed = value.parse().context("--seed")?,
            "--similarity" => {
                cfg.similarity = match value.as_str() {
                    "raw" => mac_rl::planner::Similarity::Raw,
                    "standardized" => mac_rl::planner::Similarity::Standardized,
                    "delta" => mac_rl::planner::Similarity::Delta,
                    v => bail!("--similarity {v}: raw, standardized or delta"),
                }
            }
            "--reward-weight" => cfg.reward_weight = value.parse().context("--reward-weight")?,
            other => bail!("unknown option {other} (known: --iterations N, --seed S)"),
        }
    }
    let report = run(&cfg, |stage| eprintln!("{stage}…")).map_err(|e| anyhow::anyhow!("{e}"))?;
    println!("| test task | method | total reward over 100 steps |");
    println!("|---|---|---:|");
    for (task, method, total) in &report.rows {
        println!("| {task} | {method} | {total:.2} |");
    }
    Ok(())
}
