//! Flip probe (issue 11): why FMPC turns the HalfCheetah onto its back. It measures how often
//! random-action data (the models' only training data) has the torso upside down, then runs one
//! FMPC episode of the quick preset's ENN on a HalfCheetah-disabled test task and compares, at
//! every step, what the adapted model predicts for the executed action with what happens, split
//! by upright and flipped torso.
//!
//! `cargo run --release -p mac-bench --example flip_probe -- <run folder's cache> [steps]`
//! (the cache of a quick-preset HalfCheetah-disabled run).

use std::path::{Path, PathBuf};

use anyhow::{Context as _, Result, bail};
use mac_bench::{ConfigLoader, EnvFactory, backends};
use mac_rl::agent::Agent;
use mac_rl::model::{DynamicsModel, NeuralModel};
use mac_rl::planner::{RandomShooting, ShootingConfig};
use mac_rl::policy::{Policy, SacPolicy};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

const FAMILY: &str = "half_cheetah_disabled";

#[derive(Default)]
struct Split {
    steps: usize,
    real: f64,
    predicted: f64,
    abs_err: f64,
    state_err: f64,
}

impl Split {
    fn line(&self, name: &str) -> String {
        let n = self.steps.max(1) as f64;
        format!(
            "{name}: {} steps; reward per step real {:.2}, predicted {:.2}, |error| {:.2}; \
             next-state error {:.2} (RMS, in delta std units)",
            self.steps,
            self.real / n,
            self.predicted / n,
            self.abs_err / n,
            (self.state_err / n).sqrt()
        )
    }
}

/// The folder of the stage whose name starts with `prefix` in the family's cache.
fn stage(cache: &Path, prefix: &str) -> Result<PathBuf> {
    std::fs::read_dir(cache.join(FAMILY))?
        .flatten()
        .map(|e| e.path())
        .find(|p| {
            p.file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with(prefix))
        })
        .with_context(|| format!("no {prefix}* stage in {}", cache.display()))
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let Some(cache) = args.get(1).map(PathBuf::from) else {
        bail!("usage: flip_probe <cache folder> [steps]");
    };
    let steps: usize = args.get(2).map_or(Ok(200), |s| s.parse())?;
    let preset = Path::new(env!("CARGO_MANIFEST_DIR")).join("../presets/quick.toml");
    let fc = ConfigLoader::from_file(&preset)?.build()?.resolve(FAMILY)?;
    let factory = backends::mujoco();
    let spec = factory.family(FAMILY)?;

    // 1. Random actions: how often is the torso upside down in the training data?
    let mut rng = StdRng::seed_from_u64(0);
    for mt in &spec.family.train {
        let mut env = factory.make(FAMILY, &mt.params)?.env;
        let (mut flipped, mut total) = (0, 0);
        for r in 0..10 {
            env.reset(Some(r))?;
            for _ in 0..500 {
                let a: Vec<f64> = (0..6).map(|_| rng.random_range(-1.0..1.0)).collect();
                let s = env.step(&a)?;
                total += 1;
                let up = factory.posture(FAMILY, &s.obs).map_or(1.0, |p| p.up_z);
                flipped += usize::from(up < 0.0);
            }
        }
        println!(
            "random actions, {}: torso upside down in {flipped} of {total} steps",
            mt.name
        );
    }

    // 2. One FMPC episode with the cached ENN and the preset's adaptation and planner.
    let enn = stage(&cache, "model-enn-")?;
    let mut model = NeuralModel::load(&enn.join("model.safetensors"))?;
    *model.adapt_config_mut() = fc.adapt.clone();
    let (_, delta_std) = model.delta_stats();
    let task = spec.task.clone();
    let mut planner = RandomShooting::new(
        ShootingConfig {
            seed: 1,
            ..fc.fmpc.clone()
        },
        task.clone(),
    )?;
    let mt = &spec.family.test[0];
    let mut env = factory.make(FAMILY, &mt.params)?.env;
    let mut obs = env.reset(Some(0))?;
    let mut agent = Agent::new(&model, &mut planner, fc.adapt.window);
    let (mut up, mut down) = (Split::default(), Split::default());
    let mut first_flip = None;
    let mut trace: Vec<(Vec<f64>, Vec<f64>, mac_rl::model::Context)> = Vec::new();
    for t in 0..steps {
        let (a, ctx) = agent.act(&obs)?;
        let s = env.step(&a)?;
        let f = |v: &[f64]| v.iter().map(|&x| x as f32).collect::<Vec<f32>>();
        let mut pred = vec![0.0f32; obs.len()];
        model.predict(&ctx, &f(&obs), &f(&a), &mut pred)?;
        let pred64: Vec<f64> = pred.iter().map(|&x| f64::from(x)).collect();
        let predicted = task.reward(&obs, &a, &pred64);
        let state_err: f64 = pred64
            .iter()
            .zip(&s.obs)
            .zip(&delta_std)
            .map(|((p, r), d)| ((p - r) / f64::from(*d)).powi(2))
            .sum::<f64>()
            / obs.len() as f64;
        let flipped = factory
            .posture(FAMILY, &s.obs)
            .is_some_and(|p| p.up_z < 0.0);
        if flipped && first_flip.is_none() {
            first_flip = Some(t);
        }
        let split = if flipped { &mut down } else { &mut up };
        split.steps += 1;
        split.real += s.reward;
        split.predicted += predicted;
        split.abs_err += (predicted - s.reward).abs();
        split.state_err += state_err;
        agent.observe(&obs, &a, &s.obs);
        trace.push((obs.clone(), a.clone(), ctx));
        obs = s.obs;
    }
    trace.push((obs.clone(), Vec::new(), mac_rl::model::Context::default()));
    println!(
        "FMPC on {} (seed 0, {steps} steps), first flipped at step {first_flip:?}",
        mt.name
    );
    println!("{}", up.line("upright"));
    println!("{}", down.line("upside down"));

    // 3. Open loop over the planning horizon: from each real state, the executed actions of the
    // next H steps through the model (adapted at that state) against the real forward progress.
    let h = fc.fmpc.horizon;
    let (mut pred_dx, mut real_dx, mut n) = (0.0, 0.0, 0usize);
    let (mut pred_up, mut real_up) = (0.0, 0.0);
    for t in 0..trace.len().saturating_sub(h + 1) {
        let (s0, _, ctx) = &trace[t];
        let mut s: Vec<f32> = s0.iter().map(|&x| x as f32).collect();
        for k in 0..h {
            let a: Vec<f32> = trace[t + k].1.iter().map(|&x| x as f32).collect();
            let mut next = vec![0.0f32; s.len()];
            model.predict(ctx, &s, &a, &mut next)?;
            s = next;
        }
        let real = &trace[t + h].0;
        pred_dx += f64::from(s[0]) - s0[0];
        real_dx += real[0] - s0[0];
        pred_up += f64::from(s[2]).cos();
        real_up += real[2].cos();
        n += 1;
    }
    let n = n.max(1) as f64;
    println!(
        "open loop over H = {h}: forward progress predicted {:.3} m, real {:.3} m; torso up_z \
         after H predicted {:.2}, real {:.2} (means over {n} start states)",
        pred_dx / n,
        real_dx / n,
        pred_up / n,
        real_up / n
    );

    // 4. The SAC reference's running gait in the nominal task: can the model predict running?
    let sac_dir = stage(&cache, "reference-")?;
    let sac = SacPolicy::load(&sac_dir.join("sac"))?;
    let mut env = factory.make(FAMILY, &spec.family.train[0].params)?.env;
    let mut obs = env.reset(Some(0))?;
    let mut run = vec![obs.clone()];
    let mut acts = Vec::new();
    for _ in 0..200 {
        let a = sac.act(&obs);
        obs = env.step(&a)?.obs;
        acts.push(a);
        run.push(obs.clone());
    }
    let ctx = model.task_context(0)?;
    let (mut pred_dx, mut real_dx, mut n) = (0.0, 0.0, 0usize);
    for t in 50..run.len() - h {
        let mut s: Vec<f32> = run[t].iter().map(|&x| x as f32).collect();
        for a in &acts[t..t + h] {
            let a: Vec<f32> = a.iter().map(|&x| x as f32).collect();
            let mut next = vec![0.0f32; s.len()];
            model.predict(&ctx, &s, &a, &mut next)?;
            s = next;
        }
        pred_dx += f64::from(s[0]) - run[t][0];
        real_dx += run[t + h][0] - run[t][0];
        n += 1;
    }
    let n = n as f64;
    println!(
        "SAC gait, nominal task, open loop over H = {h}: forward progress predicted {:.3} m, \
         real {:.3} m (means over {n} start states after step 50)",
        pred_dx / n,
        real_dx / n
    );
    Ok(())
}
