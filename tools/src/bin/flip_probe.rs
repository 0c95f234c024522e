//! Flip probe (issue 11): why FMPC turns the HalfCheetah onto its back. It measures how often
//! random-action data (the models' training data; actions held for the preset's `data.hold`
//! steps) has the torso upside down, in every mode, then runs one
//! FMPC episode of the quick preset's ENN on a HalfCheetah-disabled test task and compares, at
//! every step, what the adapted model predicts for the executed action with what happens, split
//! by upright and flipped torso. Last, it asks whether the model can *rank* the candidates
//! random shooting draws: from states of that episode, the predicted returns of a population
//! against their returns under the true dynamics ([`PhysicsOracle`]), for the adapted ENN and
//! for the same ENN without the gradient steps (the chosen embedding on the meta weights, which
//! is what the released code's planner uses).
//!
//! `cargo run --release --manifest-path tools/Cargo.toml --bin flip_probe -- <run folder's cache>
//! [steps] [preset] [key=value ...] [model.safetensors]` (the cache of a HalfCheetah-disabled run
//! of that preset, default `quick`). Arguments with `=` override the preset as `--set` does (for
//! example `fmpc.population=1000`); a `.safetensors` argument is the ENN to probe instead of the
//! cache's, such as a REPTILE checkpoint (`partial-*.safetensors`), to follow the ranking over
//! training. The word `oracle` (or `oracle:<family>`, for example `oracle:ant_disabled`) instead
//! runs the preset's FMPC planner on the true dynamics ([`PhysicsOracle`]) for `steps` steps on
//! each test task and reports when the torso first turns over and what the robot earns upright and
//! on its back (no model, so the cache is not read: pass `-`). It separates what the planner does
//! from what a learned model adds. FMPC's planner is the preset's, so `fmpc.cem.iterations=5` (with
//! `fmpc.population` the rows per iteration) probes CEM instead of random shooting. The word
//! `reference:<family>` runs the family's reference policy (the preset's `reference.load`) alone,
//! five seeds of `steps` steps on the reference task and on each test task, and reports its return
//! and how often the torso is upside down: what MAC follows on each task.

use std::path::{Path, PathBuf};

use anyhow::{Context as _, Result, bail};
use mac_bench::{ConfigLoader, EnvFactory, MpcConfig, backends, predicted_step};
use mac_rl::agent::Agent;
use mac_rl::data::{CollectConfig, collect_random};
use mac_rl::model::{Context, DynamicsModel, NeuralModel, PhysicsOracle};
use mac_rl::planner::{Standing, sequence_returns, top_k};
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
        bail!(
            "usage: flip_probe <cache folder | -> [steps] [preset] [oracle] [key=value ...] [model]"
        );
    };
    let steps: usize = args.get(2).map_or(Ok(200), |s| s.parse())?;
    let name = args.get(3).map_or("quick", String::as_str);
    let preset = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../presets/{name}.toml"));
    let mut loader = ConfigLoader::from_file(&preset)?;
    let mut model_file = None;
    let mut oracle = None;
    let mut reference = None;
    for extra in args.iter().skip(4) {
        if let Some(family) = extra.strip_prefix("reference:") {
            reference = Some(family.to_string());
        } else if extra == "oracle" {
            oracle = Some(FAMILY.to_string());
        } else if let Some(family) = extra.strip_prefix("oracle:") {
            oracle = Some(family.to_string());
        } else if extra.contains('=') {
            loader.set(extra)?;
        } else if extra.ends_with(".safetensors") {
            model_file = Some(PathBuf::from(extra));
        } else {
            bail!("{extra}: expected key=value or a .safetensors model");
        }
    }
    let config = loader.build()?;
    let factory = backends::mujoco();
    if let Some(family) = reference {
        let fc = config.resolve(&family)?;
        let dir = fc
            .reference
            .load
            .as_ref()
            .context("reference: the preset loads no reference for this family")?;
        let sac = SacPolicy::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(dir))?;
        return reference_episodes(&factory, &family, &sac, steps);
    }
    let probed = oracle.as_deref().unwrap_or(FAMILY);
    random_data_postures(&factory, probed, &config.resolve(probed)?.data)?;
    if let Some(family) = oracle {
        let fc = config.resolve(&family)?;
        return oracle_episodes(&factory, &family, &fc.fmpc, steps);
    }
    let fc = config.resolve(FAMILY)?;
    let spec = factory.family(FAMILY)?;

    // 2. One FMPC episode with the cached ENN and the preset's adaptation and planner.
    let enn_file = match model_file {
        Some(f) => f,
        None => stage(&cache, "model-enn-")?.join("model.safetensors"),
    };
    println!("ENN: {}", enn_file.display());
    let mut model = NeuralModel::load(&enn_file)?;
    *model.adapt_config_mut() = fc.adapt.clone();
    // The same ENN adapted as the released code's planner sees it: the chosen training
    // embedding and the meta weights, no gradient steps (its fine-tuning updates a stale copy).
    let mut unadapted = NeuralModel::load(&enn_file)?;
    *unadapted.adapt_config_mut() = fc.adapt.clone();
    unadapted.adapt_config_mut().steps = 0;
    let (_, delta_std) = model.delta_stats();
    let task = spec.task.clone();
    let mut planner = fc.fmpc.build(1, task.clone())?;
    let mt = &spec.family.test[0];
    let mut env = factory.make(FAMILY, &mt.params)?.env;
    let mut obs = env.reset(Some(0))?;
    let mut agent = Agent::with_window(&model, planner.as_mut(), fc.adapt.window);
    let mut postures = Postures::default();
    let mut trace: Vec<(Vec<f64>, Vec<f64>, Context, Context)> = Vec::new();
    for t in 0..steps {
        let (a, ctx) = agent.act(&obs)?;
        // Only every 10th state is ranked below.
        let ctx0 = if t % 10 == 0 {
            unadapted.adapt(agent.window())?
        } else {
            Context::default()
        };
        let s = env.step(&a)?;
        let (predicted, pred64) = predicted_step(&model, &ctx, task.as_ref(), &obs, &a)?;
        let state_err: f64 = pred64
            .iter()
            .zip(&s.obs)
            .zip(&delta_std)
            .map(|((p, r), d)| ((p - r) / f64::from(*d)).powi(2))
            .sum::<f64>()
            / obs.len() as f64;
        let split = postures.at(t, flipped(&factory, FAMILY, &s.obs));
        split.steps += 1;
        split.real += s.reward;
        split.predicted += predicted;
        split.abs_err += (predicted - s.reward).abs();
        split.state_err += state_err;
        agent.observe(&obs, &a, &s.obs);
        trace.push((obs.clone(), a.clone(), ctx, ctx0));
        obs = s.obs;
    }
    trace.push((
        obs.clone(),
        Vec::new(),
        Context::default(),
        Context::default(),
    ));
    println!(
        "FMPC on {} (seed 0, {steps} steps), first flipped at step {:?}",
        mt.name, postures.first_flip
    );
    println!("{}", postures.up.line("upright"));
    println!("{}", postures.down.line("upside down"));

    // 3. Open loop over the planning horizon: from each real state, the executed actions of the
    // next H steps through the model (adapted at that state) against the real forward progress.
    let h = fc.fmpc.horizon;
    let (mut pred_dx, mut real_dx, mut n) = (0.0, 0.0, 0usize);
    let (mut pred_up, mut real_up) = (0.0, 0.0);
    for t in 0..trace.len().saturating_sub(h + 1) {
        let (s0, _, ctx, _) = &trace[t];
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
    // The preset's shipped reference (a path from the workspace root), else the trained one.
    let sac_dir = match &fc.reference.load {
        Some(p) => Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(p),
        None => stage(&cache, "reference-")?.join("sac"),
    };
    let sac = SacPolicy::load(&sac_dir)?;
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

    // 5. Ranking: from every 10th state of the FMPC episode, the preset's population of uniform
    // random sequences scored by the adapted model and by the true dynamics of the test task.
    let oracle = oracle_for(FAMILY, &task, &mt.params)?;
    let (pop, disc, ad) = (fc.fmpc.population, fc.fmpc.discount, model.action_dim());
    let mut rng = StdRng::seed_from_u64(7);
    let mut rows = Vec::new();
    for (s0, _, ctx, ctx0) in trace.iter().step_by(10).take(steps / 10) {
        let s: Vec<f32> = s0.iter().map(|&x| x as f32).collect();
        let acts: Vec<f32> = (0..h * pop * ad)
            .map(|_| rng.random_range(-1.0f32..1.0))
            .collect();
        let standings = |m: &dyn DynamicsModel, c: &Context, h: usize| -> Result<Vec<Standing>> {
            let a = &acts[..h * pop * ad];
            Ok(sequence_returns(m, c, task.as_ref(), &s, a, h, disc)?)
        };
        let score = |m: &dyn DynamicsModel, c: &Context, h: usize| -> Result<Vec<f32>> {
            Ok(standings(m, c, h)?.iter().map(|r| r.score).collect())
        };
        // Shorter horizons: the first steps of the same sequences.
        let mut short = [0.0; 2];
        for (c, hh) in short.iter_mut().zip([1, 3]) {
            *c = spearman(
                &score(&model, ctx, hh)?,
                &score(&oracle, &Context::default(), hh)?,
            );
        }
        let ranked = standings(&model, ctx, h)?;
        let pred: Vec<f32> = ranked.iter().map(|r| r.score).collect();
        let truth = score(&oracle, &Context::default(), h)?;
        // The planner's own pick: NaN last, longer predicted lives first.
        let pick = top_k(&ranked, 1).first().copied().unwrap_or(0);
        let best = truth.iter().copied().fold(f32::MIN, f32::max);
        let mean = truth.iter().sum::<f32>() / pop as f32;
        let flipped = flipped(&factory, FAMILY, s0);
        let rho = spearman(&pred, &truth);
        let mut plain = [0.0; 3];
        for (c, hh) in plain.iter_mut().zip([1, 3, h]) {
            *c = spearman(
                &score(&unadapted, ctx0, hh)?,
                &score(&oracle, &Context::default(), hh)?,
            );
        }
        rows.push(Ranked {
            flipped,
            rho: [short[0], short[1], rho],
            unadapted: plain,
            pick: truth[pick],
            best,
            mean,
        });
    }
    println!(
        "ranking {pop} uniform sequences over H = {h} (discounted return; true = the test \
         task's dynamics):"
    );
    for (label, want) in [("upright", false), ("upside down", true)] {
        let sel: Vec<_> = rows.iter().filter(|r| r.flipped == want).collect();
        if sel.is_empty() {
            continue;
        }
        let n = sel.len() as f64;
        let avg = |f: fn(&&Ranked) -> f64| sel.iter().map(f).sum::<f64>() / n;
        println!(
            "  {label} ({n} states): rank correlation model vs truth over 1 / 3 / {h} steps \
             {:.2} / {:.2} / {:.2} (without the gradient steps {:.2} / {:.2} / {:.2}); true \
             return of the model's pick {:.2}, of the truly best {:.2}, population mean {:.2}",
            avg(|r| r.rho[0]),
            avg(|r| r.rho[1]),
            avg(|r| r.rho[2]),
            avg(|r| r.unadapted[0]),
            avg(|r| r.unadapted[1]),
            avg(|r| r.unadapted[2]),
            avg(|r| f64::from(r.pick)),
            avg(|r| f64::from(r.best)),
            avg(|r| f64::from(r.mean)),
        );
    }
    Ok(())
}

/// How often random-action data (the models' training data) has the torso upside down: ten
/// rollouts of 500 steps (fewer where a fall ends them) per training task of `family`,
/// actions held for the preset's `data.hold` steps.
fn random_data_postures(
    factory: &dyn EnvFactory,
    family: &str,
    data: &CollectConfig,
) -> Result<()> {
    let spec = factory.family(family)?;
    let (mut all_flipped, mut all) = (0, 0);
    for (i, mt) in spec.family.train.iter().enumerate() {
        let mut env = factory.make(family, &mt.params)?.env;
        let cfg = CollectConfig {
            rollouts: 10,
            rollout_len: 500,
            seed: i as u64,
            hold: data.hold,
        };
        let d = collect_random(env.as_mut(), &cfg, |_, _| {})?;
        let flipped = (0..d.len())
            .filter(|&j| {
                let obs: Vec<f64> = d.get(j).next_state.iter().map(|&v| f64::from(v)).collect();
                flipped(factory, family, &obs)
            })
            .count();
        println!(
            "random actions held {} steps, {}: torso upside down in {flipped} of {} steps",
            data.hold,
            mt.name,
            d.len()
        );
        (all_flipped, all) = (all_flipped + flipped, all + d.len());
    }
    println!(
        "random actions held {} steps: upside down in {:.1} % of {all} steps",
        data.hold,
        100.0 * all_flipped as f64 / all.max(1) as f64
    );
    Ok(())
}

/// The FMPC planner of the preset on the true dynamics of each test task of `family`, one
/// episode each (seed 0): when the torso first turns over, and the reward per step upright and
/// on its back. An episode that terminates (a fallen ant) stops there.
fn oracle_episodes(
    factory: &dyn EnvFactory,
    family: &str,
    cfg: &MpcConfig,
    steps: usize,
) -> Result<()> {
    let spec = factory.family(family)?;
    for mt in &spec.family.test {
        let oracle = oracle_for(family, &spec.task, &mt.params)?;
        let mut planner = cfg.build(1, spec.task.clone())?;
        let mut env = factory.make(family, &mt.params)?.env;
        let mut obs = env.reset(Some(0))?;
        let mut postures = Postures::default();
        for t in 0..steps {
            let a = planner.plan(&obs, &oracle, &Context::default())?;
            let s = env.step(&a)?;
            let split = postures.at(t, flipped(factory, family, &s.obs));
            split.steps += 1;
            split.real += s.reward;
            if s.terminated {
                break;
            }
            obs = s.obs;
        }
        let (up, down) = (&postures.up, &postures.down);
        let per_step = |p: &Split| p.real / p.steps.max(1) as f64;
        println!(
            "FMPC planner ({} x {}{}) on the true dynamics of {} (seed 0, {steps} steps): total \
             {:.1}, first flipped at step {:?}; upright {} steps, {:.2} per step; upside down \
             {} steps, {:.2} per step",
            cfg.population,
            cfg.horizon,
            cfg.cem.as_ref().map_or(String::new(), |c| format!(
                ", CEM {} iterations",
                c.iterations
            )),
            mt.name,
            up.real + down.real,
            postures.first_flip,
            up.steps,
            per_step(up),
            down.steps,
            per_step(down)
        );
    }
    Ok(())
}

/// The reference policy alone on the reference task (the first training task) and on each test
/// task of `family`, five seeds each: mean return and the share of steps upside down. An
/// episode that terminates stops there.
fn reference_episodes(
    factory: &dyn EnvFactory,
    family: &str,
    sac: &SacPolicy,
    steps: usize,
) -> Result<()> {
    let spec = factory.family(family)?;
    for mt in spec.family.train.iter().take(1).chain(&spec.family.test) {
        let mut env = factory.make(family, &mt.params)?.env;
        let (mut total, mut down, mut lived) = (Vec::new(), 0usize, 0usize);
        for seed in 0..5 {
            let mut obs = env.reset(Some(seed))?;
            let mut ret = 0.0;
            for _ in 0..steps {
                let s = env.step(&sac.act(&obs))?;
                ret += s.reward;
                lived += 1;
                down += usize::from(flipped(factory, family, &s.obs));
                if s.terminated {
                    break;
                }
                obs = s.obs;
            }
            total.push(ret);
        }
        let mean = total.iter().sum::<f64>() / total.len() as f64;
        let each: Vec<String> = total.iter().map(|r| format!("{r:.0}")).collect();
        println!(
            "reference policy alone on {} ({steps} steps, seeds 0-4): return {mean:.1} ({}); \
             upside down in {:.1} % of {lived} steps",
            mt.name,
            each.join(", "),
            100.0 * down as f64 / lived.max(1) as f64
        );
    }
    Ok(())
}

/// Steps split by the torso's posture, and the first step it was upside down.
#[derive(Default)]
struct Postures {
    up: Split,
    down: Split,
    first_flip: Option<usize>,
}

impl Postures {
    /// The split that step `t` belongs to.
    fn at(&mut self, t: usize, flipped: bool) -> &mut Split {
        if flipped && self.first_flip.is_none() {
            self.first_flip = Some(t);
        }
        if flipped {
            &mut self.down
        } else {
            &mut self.up
        }
    }
}

/// Whether `obs` has the torso upside down.
fn flipped(factory: &dyn EnvFactory, family: &str, obs: &[f64]) -> bool {
    factory.posture(family, obs).is_some_and(|p| p.up_z < 0.0)
}

/// The true dynamics of a test task of `family`, one engine per thread.
fn oracle_for(
    family: &str,
    task: &std::sync::Arc<dyn mac_rl::task::Task>,
    params: &mac_rl::physics::TaskParams,
) -> Result<PhysicsOracle<mac_mujoco::MujocoPhysics>> {
    let bench = mac_rl::task::paper::benchmark(family).context("benchmark")?;
    Ok(PhysicsOracle::new(
        || mac_mujoco::robots::load(bench.robot).expect("robot"),
        task.clone(),
        params,
        rayon::current_num_threads(),
    )?)
}

/// One ranked state of the FMPC episode.
struct Ranked {
    /// Torso upside down.
    flipped: bool,
    /// Rank correlation of the adapted model's scores with the truth over 1, 3 and H steps.
    rho: [f64; 3],
    /// The same for the meta weights with the chosen embedding (no gradient steps).
    unadapted: [f64; 3],
    /// True return of the model's pick.
    pick: f32,
    /// True return of the truly best sequence.
    best: f32,
    /// Mean true return of the population.
    mean: f32,
}

/// Spearman's rank correlation (ties broken by index: the scores are continuous).
fn spearman(a: &[f32], b: &[f32]) -> f64 {
    let ranks = |v: &[f32]| {
        let mut idx: Vec<usize> = (0..v.len()).collect();
        idx.sort_by(|&i, &j| v[i].total_cmp(&v[j]));
        let mut r = vec![0.0f64; v.len()];
        for (k, &i) in idx.iter().enumerate() {
            r[i] = k as f64;
        }
        r
    };
    let (ra, rb) = (ranks(a), ranks(b));
    let m = (a.len() as f64 - 1.0) / 2.0;
    let cov: f64 = ra.iter().zip(&rb).map(|(x, y)| (x - m) * (y - m)).sum();
    let var: f64 = ra.iter().map(|x| (x - m).powi(2)).sum();
    cov / var
}
