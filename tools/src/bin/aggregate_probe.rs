//! Aggregation probe (issue 11): does data from the planner's own rollouts teach a model the states
//! random actions rarely visit (a cheetah on its back)? The paper samples meta-training data "with
//! roll-outs from f_θ or by taking random actions". This probe takes a run's cached model and data,
//! then for each round: runs the preset's planner for that model (RMPC's for the MLP, FMPC's for
//! the ENN, with online adaptation as in a meta-test) on every training task, appends those
//! transitions to the task's data (repeated `dup` times, so that they are not lost among the random
//! ones), continues REPTILE for `iterations` more iterations, and scores the planner with the new
//! model on every test task, five seeds of the preset's steps (the runner's protocol; the table's
//! figure is the sum over seeds).
//!
//! The runner's `[aggregate]` stage now runs these rounds itself (`aggregate.rounds`,
//! `rollouts`, `rollout_len`, `repeat`, `iterations`), with its own seeds, and meta-tests the
//! last round's model only; what the probe adds is the score after every round in one pass.
//!
//! `cargo run --release --manifest-path tools/Cargo.toml --bin aggregate_probe -- <cache>
//! <family> <mlp|enn> <out folder> [preset] [key=value ...]`, with `rounds=`, `rollouts=`,
//! `len=`, `dup=`, `iterations=`, `eval0=true` (also score the cached model first) and
//! `eval_from=k` (score only from round k on) among the `key=value` arguments; the others
//! override the preset as `--set` does. Defaults: 1 round of 4 rollouts × 250 steps per
//! training task, dup 5, 3000 iterations.

use std::path::{Path, PathBuf};

use anyhow::{Context as _, Result, bail};
use mac_bench::{ConfigLoader, EnvFactory, FamilyConfig, MpcConfig, backends, load_dataset};
use mac_rl::agent::Agent;
use mac_rl::data::Dataset;
use mac_rl::meta::reptile_train;
use mac_rl::model::NeuralModel;
use rayon::prelude::*;

struct Probe {
    rounds: usize,
    rollouts: usize,
    len: usize,
    dup: usize,
    iterations: usize,
    eval0: bool,
    eval_from: usize,
}

fn stage(dir: &Path, prefix: &str) -> Result<PathBuf> {
    std::fs::read_dir(dir)?
        .flatten()
        .map(|e| e.path())
        .find(|p| {
            p.file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with(prefix))
        })
        .with_context(|| format!("no {prefix}* stage in {}", dir.display()))
}

/// Share of steps with the torso upside down, and the mean reward per step, of some rollouts.
struct Tally {
    steps: usize,
    down: usize,
    reward: f64,
}

/// One rollout of `steps` control steps of the planner `mpc` with `model` adapted online, from
/// a reset with `seed`; the transitions go into `out` when given.
#[allow(clippy::too_many_arguments)]
fn rollout(
    factory: &dyn EnvFactory,
    family: &str,
    fc: &FamilyConfig,
    mpc: &MpcConfig,
    model: &NeuralModel,
    params: &mac_rl::physics::TaskParams,
    seed: u64,
    steps: usize,
    mut out: Option<&mut Dataset>,
) -> Result<Tally> {
    let spec = factory.family(family)?;
    let mut planner = mpc.build(seed.wrapping_mul(7919).wrapping_add(1), spec.task.clone())?;
    let mut env = factory.make(family, params)?.env;
    let mut agent = Agent::with_window(model, planner.as_mut(), fc.adapt.window);
    let mut obs = env.reset(Some(seed))?;
    let mut tally = Tally {
        steps: 0,
        down: 0,
        reward: 0.0,
    };
    for _ in 0..steps {
        let (a, _) = agent.act(&obs)?;
        let s = env.step(&a)?;
        agent.observe(&obs, &a, &s.obs);
        if let Some(d) = out.as_deref_mut() {
            d.push(&obs, &a, &s.obs);
        }
        tally.steps += 1;
        tally.reward += s.reward;
        tally.down += usize::from(
            factory
                .posture(family, &s.obs)
                .is_some_and(|p| p.up_z < 0.0),
        );
        obs = if s.terminated || s.truncated {
            env.reset(None)?
        } else {
            s.obs
        };
    }
    Ok(tally)
}

/// The planner with `model` on every test task, five seeds: the sum over seeds of each seed's
/// total over the test tasks, as Table I counts, and the share of steps upside down.
fn score(
    factory: &dyn EnvFactory,
    family: &str,
    fc: &FamilyConfig,
    mpc: &MpcConfig,
    model: &NeuralModel,
    label: &str,
) -> Result<()> {
    let spec = factory.family(family)?;
    let jobs: Vec<(usize, u64)> = (0..spec.family.test.len())
        .flat_map(|t| (0..5).map(move |s| (t, s)))
        .collect();
    let runs = jobs
        .par_iter()
        .map(|&(t, s)| {
            let p = &spec.family.test[t].params;
            rollout(
                factory,
                family,
                fc,
                mpc,
                model,
                p,
                s,
                fc.test.steps_per_task,
                None,
            )
            .map(|r| (s, r))
        })
        .collect::<Result<Vec<_>>>()?;
    let mut per_seed = [0.0f64; 5];
    let (mut down, mut steps) = (0, 0);
    for (s, r) in &runs {
        per_seed[*s as usize] += r.reward;
        down += r.down;
        steps += r.steps;
    }
    let total: f64 = per_seed.iter().sum();
    let mean = total / 5.0;
    let spread = (per_seed.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / 5.0).sqrt();
    println!(
        "{label}: table figure {total:.0} ± {:.0} (per seed {:?}); upside down {:.1} % of {steps} steps",
        5.0 * spread,
        per_seed.map(|x| x.round()),
        100.0 * down as f64 / steps.max(1) as f64
    );
    Ok(())
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 5 {
        bail!("usage: aggregate_probe <cache> <family> <mlp|enn> <out> [preset] [key=value ...]");
    }
    let (cache, family, kind, out) = (
        PathBuf::from(&args[1]),
        args[2].as_str(),
        args[3].as_str(),
        PathBuf::from(&args[4]),
    );
    let mut rest = args.iter().skip(5).peekable();
    let name = match rest.peek() {
        Some(s) if !s.contains('=') => rest.next().map_or("cpu", String::as_str),
        _ => "cpu",
    };
    let preset = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../presets/{name}.toml"));
    let mut loader = ConfigLoader::from_file(&preset)?;
    let mut p = Probe {
        rounds: 1,
        rollouts: 4,
        len: 250,
        dup: 5,
        iterations: 3000,
        eval0: false,
        eval_from: 1,
    };
    for kv in rest {
        let (k, v) = kv.split_once('=').context("expected key=value")?;
        match k {
            "rounds" => p.rounds = v.parse()?,
            "rollouts" => p.rollouts = v.parse()?,
            "len" => p.len = v.parse()?,
            "dup" => p.dup = v.parse()?,
            "iterations" => p.iterations = v.parse()?,
            "eval0" => p.eval0 = v.parse()?,
            "eval_from" => p.eval_from = v.parse()?,
            _ => loader.set(kv)?,
        }
    }
    let config = loader.build()?;
    let fc = config.resolve(family)?;
    let mpc = match kind {
        "mlp" => fc.rmpc.clone(),
        "enn" => fc.fmpc.clone(),
        _ => bail!("{kind}: expected mlp or enn"),
    };
    let factory = backends::mujoco();
    let spec = factory.family(family)?;
    let (sd, ad) = (spec.task.observation_dim(), spec.task.action_dim());
    let fam_dir = cache.join(family);
    let mut model =
        NeuralModel::load(&stage(&fam_dir, &format!("model-{kind}-"))?.join("model.safetensors"))?;
    *model.adapt_config_mut() = fc.adapt.clone();
    let data_dir = stage(&fam_dir, "data-")?;
    let mut data = (0..spec.family.train.len())
        .map(|i| {
            Ok(load_dataset(
                &data_dir.join(format!("task{i}.safetensors")),
                sd,
                ad,
            )?)
        })
        .collect::<Result<Vec<_>>>()?;
    std::fs::create_dir_all(&out)?;
    let method = if kind == "mlp" { "RMPC" } else { "FMPC" };
    if p.eval0 {
        score(
            &factory,
            family,
            &fc,
            &mpc,
            &model,
            &format!("{method}, cached model"),
        )?;
    }
    for round in 1..=p.rounds {
        let t0 = std::time::Instant::now();
        let jobs: Vec<(usize, usize)> = (0..spec.family.train.len())
            .flat_map(|i| (0..p.rollouts).map(move |r| (i, r)))
            .collect();
        let collected = jobs
            .par_iter()
            .map(|&(i, r)| {
                let mut d = Dataset::new(sd, ad);
                let seed = (round * 1000 + i * 100 + r) as u64;
                let params = &spec.family.train[i].params;
                let t = rollout(
                    &factory,
                    family,
                    &fc,
                    &mpc,
                    &model,
                    params,
                    seed,
                    p.len,
                    Some(&mut d),
                )?;
                Ok((i, d, t))
            })
            .collect::<Result<Vec<_>>>()?;
        let (mut down, mut steps, mut reward) = (0, 0, 0.0);
        for (i, d, t) in &collected {
            for _ in 0..p.dup {
                data[*i].extend(d);
            }
            down += t.down;
            steps += t.steps;
            reward += t.reward;
        }
        println!(
            "round {round}: {steps} planner steps on the training tasks in {:.0} s, {:.2} per step, \
             upside down {:.1} %; data per task now {:?}",
            t0.elapsed().as_secs_f64(),
            reward / steps.max(1) as f64,
            100.0 * down as f64 / steps.max(1) as f64,
            data.iter().map(Dataset::len).collect::<Vec<_>>()
        );
        let t0 = std::time::Instant::now();
        let mut cfg = fc.reptile.clone();
        cfg.iterations = p.iterations;
        let losses = reptile_train(&mut model, &data, &cfg, 0, |_, _| true)?;
        let tail = &losses[losses.len().saturating_sub(100)..];
        println!(
            "round {round}: {} REPTILE iterations in {:.0} s, final inner loss {:.4}",
            p.iterations,
            t0.elapsed().as_secs_f64(),
            tail.iter().sum::<f32>() / tail.len().max(1) as f32
        );
        model.save(&out.join(format!("{kind}-round{round}.safetensors")))?;
        if round >= p.eval_from {
            let label = format!("{method}, round {round}");
            score(&factory, family, &fc, &mpc, &model, &label)?;
        }
    }
    Ok(())
}
